"""The library's exception hierarchy.

Every error the library raises on purpose derives from :class:`SemiQuadError`. Subclasses also derive
from the matching built-in (``ValueError``, ``RuntimeError``) so callers can catch either.
"""

from __future__ import annotations


class SemiQuadError(Exception):
    """Root of every error raised on purpose by :mod:`semiquad`."""


class ParameterError(SemiQuadError, ValueError):
    """A robot parameter file or value is missing, malformed or unphysical."""


class ModelError(SemiQuadError, ValueError):
    """Inputs to the model have the wrong shape or are not finite."""


class CodegenError(SemiQuadError, RuntimeError):
    """Generating or loading the compiled numeric model failed."""
