"""What a step optimisation optimises (thesis section 4.2.2): the problem, its free parameters, bounds.

See :mod:`semiquad.synthesis.optimize` for the criteria, the constraints and the search.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from typing import Literal, cast

from semiquad.errors import SynthesisError
from semiquad.vhc.constraints import ConstraintSet, linear_constraints
from semiquad.vhc.gait import C1_DEFINITION

CRITERIA = ("max_speed_sum", "impact_speed", "reach", "step_length", "com_margin")


#: A step problem is ill-posed (unknown criterion, missing step length, bad bounds). (the
#: SynthesisError stage's class itself)
OptimizeError = SynthesisError


@dataclass(frozen=True)
class StepProblem:
    """What to optimise (see the module docstring).

    Attributes:
        kind: 'leap' or 'balanced'. second: 'linear' or 'cubic'.
        criteria: weights of the criteria, e.g. ``{"max_speed_sum": 1.0, "impact_speed": 10.0}``.
        target_step_length: the target of the ``step_length`` criterion [m].
        step_length: the cubic's explicit step length (swing foot advance) [m]; required for cubic.
        end_theta, end_q2, end_q3: the cubic's end configuration; None = free within the bounds.
        switch_bounds: bounds of s (1 = switch at C1's turning point).
        slope_bounds: bounds of the linear set's slopes K [rad/rad].
        end_bounds: ((theta lo, hi), (q2 lo, hi), (q3 lo, hi)) for free end values [rad].
        bend_bounds: bounds of the cubic's deviations from the straight line [rad].
        c1, c1_theta0: the fixed elevating set and its start from rest [rad].
        mu: friction coefficient of the feasibility checks.
        min_com_margin: if set, the centre of mass must lie at least this far inside the two feet,
            horizontally, at the step's start and at its touchdown (both feet down there) [m]; see
            :func:`~semiquad.synthesis.optimize.com_margin`. None: not constrained.
        min_joint_height: if set, every joint point between the feet (knees, hips) stays at least
            this high above the ground along the whole step [m]. None: not constrained.
    """

    kind: Literal["leap", "balanced"] = "leap"
    second: Literal["linear", "cubic"] = "linear"
    criteria: Mapping[str, float] = field(default_factory=lambda: {"max_speed_sum": 1.0})
    target_step_length: float | None = None
    step_length: float | None = None
    end_theta: float | None = None
    end_q2: float | None = None
    end_q3: float | None = None
    switch_bounds: tuple[float, float] = (0.5, 1.0)
    slope_bounds: tuple[float, float] = (-12.0, 12.0)
    end_bounds: tuple[tuple[float, float], ...] = ((2.70, 2.90), (0.0, 0.6), (2.3, 2.9))
    bend_bounds: tuple[float, float] = (-0.15, 0.15)
    # gait.py types the definition dict[str, object]
    c1: ConstraintSet = field(default_factory=lambda: linear_constraints(**C1_DEFINITION,
                                                                         name="C1"))
    c1_theta0: float = cast(float, C1_DEFINITION["theta0"])
    mu: float = 0.6
    min_com_margin: float | None = None
    min_joint_height: float | None = None

    def __post_init__(self):
        if self.kind not in ("leap", "balanced"):
            raise OptimizeError(f"kind: expected 'leap' or 'balanced', found {self.kind!r}")
        if self.second not in ("linear", "cubic"):
            raise OptimizeError(f"second: expected 'linear' or 'cubic', found {self.second!r}")
        if not self.criteria:
            raise OptimizeError(f"criteria: expected at least one of {CRITERIA}")
        for k, w in self.criteria.items():
            if k not in CRITERIA:
                raise OptimizeError(f"criteria: unknown criterion {k!r}; expected one of {CRITERIA}")
            if not (math.isfinite(w) and w >= 0):
                raise OptimizeError(f"criteria[{k!r}]: expected a weight >= 0, found {w!r}")
        if "step_length" in self.criteria and self.target_step_length is None:
            raise OptimizeError("criterion 'step_length' needs target_step_length [m]")
        if self.second == "cubic" and self.step_length is None:
            raise OptimizeError("second = 'cubic' needs the explicit step_length [m]")
        lo, hi = self.switch_bounds
        if not (0.0 < lo <= hi <= 1.0):
            raise OptimizeError(f"switch_bounds: expected 0 < lo <= hi <= 1, found {self.switch_bounds}")

    def names(self) -> list[str]:
        """The free parameters in the order of x."""
        out = ["switch"]
        if self.second == "linear":
            return out + [f"K_q{i}" for i in range(2, self.c1.n + 1)]
        for nm, v in (("end_theta", self.end_theta), ("end_q2", self.end_q2), ("end_q3", self.end_q3)):
            if v is None:
                out.append(nm)
        return out + [f"bend{k}_q{i}" for i in range(2, self.c1.n + 1) for k in (1, 2)]

    def bounds(self) -> list[tuple[float, float]]:
        b = [_pair(self.switch_bounds)]
        if self.second == "linear":
            return b + [_pair(self.slope_bounds)] * (self.c1.n - 1)
        for j, v in enumerate((self.end_theta, self.end_q2, self.end_q3)):
            if v is None:
                b.append(_pair(self.end_bounds[j]))
        return b + [_pair(self.bend_bounds)] * (2 * (self.c1.n - 1))

    @property
    def cubic_step_length(self) -> float:
        """The explicit step length of the cubic second set [m] (OptimizeError when it is not given)."""
        if self.step_length is None:
            raise OptimizeError("second = 'cubic' needs the explicit step_length [m]")
        return float(self.step_length)


def _pair(bounds: tuple[float, float]) -> tuple[float, float]:
    """(lo, hi) as a tuple (bounds read from a file may be lists)."""
    lo, hi = bounds
    return (lo, hi)
