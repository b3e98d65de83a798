"""What an identification fits: free parameters with priors and bounds, the motions, the targets.

:mod:`semiquad.synthesis.identify_targets` reads these from a target file;
:mod:`semiquad.synthesis.identify` fits them.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from typing import Literal

import numpy as np

from semiquad.errors import SynthesisError
from semiquad.model.params import Limits
from semiquad.vhc.constraints import ConstraintSet

ParamKind = Literal["length", "com", "mass", "gyration"]
TargetKind = Literal["period", "turning", "period_sum", "foot_height", "friction", "total_mass"]


#: A target file is malformed, or an identification cannot be run as asked. (the SynthesisError stage's
#: class itself)
IdentifyError = SynthesisError


@dataclass(frozen=True)
class ParameterSpec:
    """One identified (or fixed) quantity, tied over ``links`` (0-based here, 1-based in files)."""

    name: str
    kind: ParamKind
    links: tuple[int, ...]
    prior: float
    prior_sigma: float | None  # None: fixed at ``prior``
    bounds: tuple[float, float]
    reason: str = ""

    @property
    def free(self) -> bool:
        return self.prior_sigma is not None


@dataclass(frozen=True)
class MotionSpec:
    """A motion of set ``set`` from rest at ``theta0`` [rad] or where motion ``after`` turns."""

    name: str
    set: str
    theta0: float | None
    after: str | None
    search: float = 0.6  # how far to look for the turning point [rad]


@dataclass(frozen=True)
class TargetSpec:
    """One fact (or prior) the fit aims at; residual (model - value) / sigma, accepted within tolerance."""

    name: str
    kind: TargetKind
    value: float
    tolerance: float
    sigma: float
    role: Literal["fact", "prior"] = "fact"
    reason: str = ""
    motion: str | None = None
    motions: tuple[str, ...] = ()
    set: str | None = None
    theta: float | None = None
    at: Literal["start", "end"] | None = None
    intersection: tuple[str, str] | None = None
    mu: float | None = None


@dataclass(frozen=True)
class FitOptions:
    """The ``[fit]`` table; bounds in :data:`FIT_BOUNDS`."""

    starts: int = 6
    seed: int = 0
    max_nfev: int = 30  # iterations of each start
    polish_nfev: int = 200  # iterations polishing the best start
    spread: float = 0.7  # std of the random starts, in prior sigmas
    diff_step: float = 1e-6  # relative finite-difference step of least_squares


#: (lowest, highest) of each [fit] value, the command line's --starts etc. included; spread and
#: diff_step must also be > 0 (a spread of 0 repeats the first start, a step of 0 divides by zero)
FIT_BOUNDS: dict[str, tuple[float, float]] = {
    "starts": (1, 1000), "seed": (0, 2**32 - 1), "max_nfev": (1, 100_000), "polish_nfev": (0, 100_000),
    "spread": (0.0, 10.0), "diff_step": (0.0, 0.1),
}


@dataclass(frozen=True, eq=False)
class IdentifyProblem:
    """A validated target file."""

    name: str
    g: float
    N: float
    N_exponent: float
    Ia: np.ndarray  # (n-1,) [kg m^2], read-only
    s_from_end: tuple[bool, ...]
    limits: Limits
    sets: Mapping[str, ConstraintSet]
    motions: Mapping[str, MotionSpec]  # in dependency order
    parameters: tuple[ParameterSpec, ...]
    targets: tuple[TargetSpec, ...]
    fit: FitOptions
    source: str = "<memory>"
    text_hash: str = ""

    @property
    def n(self) -> int:
        return len(self.s_from_end)

    @property
    def free(self) -> tuple[ParameterSpec, ...]:
        return tuple(p for p in self.parameters if p.free)
