"""The library's exception hierarchy: one root, one class per stage of the thesis's chain.

Every error the library raises on purpose derives from :class:`SemiQuadError`, and from the stage
it happened in::

    SemiQuadError
    ├── InputError          a file, a value or an option the user gave is malformed (semiquad.inputs, the CLI)
    ├── ModelError          the robot model: shapes, non-finite values (semiquad.model)
    │   ├── ParameterError  a robot file or parameter is missing, malformed or unphysical
    │   └── CodegenError    generating or loading the compiled model failed
    ├── ConstraintError     constraint sets, reduced dynamics, gaits and gait files (semiquad.vhc)
    ├── ControlError        transverse linearization, Riccati, the controller (semiquad.control)
    │   └── NoStabilizingSolutionError   with the multipliers behind the decision
    ├── WalkError           the walk: cycle, impact, landing aim, double support (semiquad.walk)
    ├── EstimationError     state estimate, observers (semiquad.estimation)
    ├── EngineError         MuJoCo missing, a plant that cannot be built or run (semiquad.engine)
    ├── SynthesisError      recordings, reparameterisation, optimisation, sweeps, identification
    └── Cancelled           long work stopped on request (semiquad.progress)

A stage class also derives from ``ValueError`` and ``RuntimeError``, so that code written against
the built-ins catches it either way. Some modules name their stage's class by what they do
(``RiccatiError``, ``DoubleSupportError``, ``GaitFileError``, ...): those names are the stage's class
itself, not subclasses. Messages say what was expected and what was found.
"""

from __future__ import annotations

import numpy as np
from numpy.typing import NDArray


class SemiQuadError(Exception):
    """Root of every error raised on purpose by :mod:`semiquad`."""


class InputError(SemiQuadError, ValueError):
    """A file, a value or an option given by the user is malformed or out of range."""


class ModelError(SemiQuadError, ValueError):
    """Inputs to the model have the wrong shape or are not finite."""


class ParameterError(ModelError):
    """A robot parameter file or value is missing, malformed or unphysical."""


class CodegenError(ModelError, RuntimeError):
    """Generating or loading the compiled numeric model failed."""


class ConstraintError(SemiQuadError, ValueError, RuntimeError):
    """The constraint-set stage: constraint sets, the reduced dynamics, gaits and gait files."""


class ControlError(SemiQuadError, ValueError, RuntimeError):
    """The control stage: transverse linearization, the periodic Riccati equation, the controller."""


class NoStabilizingSolutionError(ControlError):
    """No stabilising periodic solution exists (or it cannot be computed reliably).

    Attributes:
        multipliers: the monodromy multipliers behind the decision (Hamiltonian or closed loop).
    """

    def __init__(self, message: str, multipliers: NDArray[np.complex128]):
        listed = ", ".join(f"{abs(z):.6g}" + (f"∠{np.angle(z):+.3f}" if abs(z.imag) > 1e-12 else "")
                           for z in multipliers)
        super().__init__(f"{message}; multipliers |mu| (∠arg): [{listed}]")
        self.multipliers = np.asarray(multipliers)


class WalkError(SemiQuadError, ValueError, RuntimeError):
    """The walk stage: the gait cycle, the impact, the landing aim, the double support, a walk's inputs."""


class EstimationError(SemiQuadError, ValueError, RuntimeError):
    """The estimation stage: the state estimate and the observers of a measured plant."""


class EngineError(SemiQuadError, ValueError, RuntimeError):
    """MuJoCo is missing, or a plant cannot be built or run."""


class SynthesisError(SemiQuadError, ValueError, RuntimeError):
    """Synthesis: recordings, reparameterisation, step optimisation, sweeps, identification."""
