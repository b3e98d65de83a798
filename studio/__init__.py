"""SemiQuad Studio: tune gaits of underactuated walkers live in the browser (viser).

The studio only calls the :mod:`semiquad` library; the library never imports the studio or viser.
Start it with ``semiquad-studio [GAIT.json]`` or ``python -m studio``.
"""

from __future__ import annotations

__all__ = ["Design", "LatestWorker", "StudioState"]

from studio.design import Design
from studio.state import StudioState
from studio.worker import LatestWorker
