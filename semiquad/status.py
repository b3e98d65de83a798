"""How a run of dynamics ended: one status model for the closed loop, the walk on any plant, the
robustness study's rows and the ideal-tracking study.

Every such result carries ``status`` (one of :data:`STATUSES`), ``reason`` (what happened, in words;
empty when 'ok') and ``where`` (:class:`Where`: the time, the step and the segment it happened in,
each None where it does not apply). Code and tests compare ``status``; ``reason`` is for people.

- 'ok': the designed behaviour happened: every step asked, every designed segment, every check;
- 'cancelled': stopped on request, the results so far kept;
- 'diverged': the state left its bounds (a speed over the limit, a non-finite state, the closed
  loop's error growing past its limits);
- 'fell': a knee or hip reached the ground, the stance foot left it, or no touchdown came;
- 'slipped': a supporting foot slid, or its reaction left the friction cone;
- 'skipped': a designed segment ran for no time (its end surface was behind the state it started
  from), so the step did not follow its design;
- 'failed': a designed phase could not be run (no double-support plan from the touchdown pose, the
  integrator stalled, theta left the orbit's range).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal, get_args

Status = Literal["ok", "cancelled", "diverged", "fell", "slipped", "skipped", "failed"]
STATUSES: tuple[str, ...] = get_args(Status)


@dataclass(frozen=True)
class Where:
    """Where a run's status was decided: time t [s], step (0-based index), segment label; None where
    it does not apply. ``str()`` gives the human form, steps counted from 1."""

    t: float | None = None
    step: int | None = None
    segment: str | None = None

    def __str__(self) -> str:
        parts = []
        if self.step is not None:
            parts.append(f"step {self.step + 1}")
        if self.segment is not None:
            parts.append(f"segment {self.segment}")
        if self.t is not None and math.isfinite(self.t):
            parts.append(f"t = {self.t:.3f} s")
        return ", ".join(parts)

    def to_dict(self) -> dict[str, float | int | str | None]:
        return {"t": self.t, "step": self.step, "segment": self.segment}


NOWHERE = Where()


def check_status(status: str) -> Status:
    """``status`` if it is one of :data:`STATUSES`; raises ValueError otherwise (a programming error)."""
    if status not in STATUSES:
        raise ValueError(f"status: expected one of {STATUSES}, found {status!r}")
    return status  # type: ignore[return-value]
