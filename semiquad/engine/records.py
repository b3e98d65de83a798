"""What a MuJoCo walk is given beyond the plan: a push on the platform.

(What it returns is every plant's :class:`semiquad.walk.records.WalkResult`.)

Units: t [s], impulses [N s].
"""

from __future__ import annotations

from dataclasses import dataclass

PUSH_DURATION = 0.05  # [s]: a push's impulse is spread over this long


@dataclass(frozen=True)
class Push:
    """A horizontal impulse [N s] on the platform, starting at time t [s] (over PUSH_DURATION)."""

    t: float
    impulse: float
