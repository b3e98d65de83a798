"""What a MuJoCo walk is given (a push) and returns: per-step numbers, the run's status, and a time series.

Units: t [s], lengths [m], angles [rad], speeds [m/s], forces [N], torques [N m].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

Status = Literal["ok", "fell", "slipped", "diverged", "cancelled"]
PUSH_DURATION = 0.05  # [s]: a push's impulse is spread over this long


@dataclass(frozen=True)
class Push:
    """A horizontal impulse [N s] on the platform, starting at time t [s] (over PUSH_DURATION)."""

    t: float
    impulse: float


class MujocoStep(NamedTuple):
    """One step in MuJoCo: single support from t_start, touchdown (measured contact) at t_touchdown,
    double support to t_end (the next step's single support starts there) [s].

    step_length: the swing foot's advance (true foot points) and its nominal value [m];
    stance_slip: largest horizontal drift of the stance foot during the single support, and of
    either foot during the double support, from where it stood when the phase began [m];
    max_friction_ratio: largest |Fx|/Fy of a loaded foot (Fy > 1 N); max_torque: largest |u| applied
    (after saturation) [N m]; saturated: share of control samples with a saturated torque;
    impact_speed: the swing foot's speed at touchdown [m/s]; x_perp_touchdown: |x_perp|_inf at
    touchdown for the last segment's orbit, from the measurement; segment_switches: the times of
    the in-step constraint switches [s]; missed_landings: how often the swing foot turned back above
    the ground before it landed; reached: whether it then reached down
    (:class:`semiquad.walk.missed_landing.MissedLanding`); lead_in: how long the lead-in tracker ran
    in the double support [s] (longer than the walk's ``lead_in`` while the landed foot was off the
    ground, :class:`semiquad.walk.lead_in_tracker.LeadIn`). Build with keywords.
    """

    index: int  # type: ignore[assignment]  # shadows tuple.index: the step table's first column
    stance: str
    t_start: float
    t_touchdown: float
    t_end: float
    step_length: float
    nominal_step_length: float
    stance_slip: float
    max_friction_ratio: float
    max_torque: float
    saturated: float
    impact_speed: float
    x_perp_touchdown: float
    segment_switches: tuple[float, ...]
    missed_landings: int = 0
    reached: bool = False
    lead_in: float = 0.0


@dataclass(frozen=True, eq=False)
class MujocoWalkResult:
    """A walk in MuJoCo.

    Attributes:
        steps: completed steps (touchdown and double support done).
        status: 'ok', 'fell', 'slipped', 'diverged' or 'cancelled'; reason: what happened, when.
        t (k,), X (k, 7) true state, u (k, 4) applied torques, F_hind, F_front (k, 2) measured
        reactions, phase (k,) labels ('SS C1', 'DS', ...): samples every ``record_dt``.
        sim_time: simulated time [s]; wall_time: the run's wall-clock time [s]; settings: the run's
        arguments (rate, noise, delay, seed, ...); touchdowns: touchdowns reached (a step whose
        double support then failed counts too). timing: where the wall time went [s]: the control
        samples of the single supports ('single_support_sim' simulated, '..._wall' wall-clock), of the
        double supports without their plans ('double_support_sim', '..._wall'), and the double-support
        plans at the touchdowns ('double_support_planning_wall', SLSQP).
    """

    steps: tuple[MujocoStep, ...]
    status: Status
    reason: str
    t: NDArray[np.float64] = field(repr=False)
    X: NDArray[np.float64] = field(repr=False)
    u: NDArray[np.float64] = field(repr=False)
    F_hind: NDArray[np.float64] = field(repr=False)
    F_front: NDArray[np.float64] = field(repr=False)
    phase: NDArray[np.str_] = field(repr=False)
    sim_time: float = 0.0
    wall_time: float = 0.0
    settings: dict[str, Any] = field(default_factory=dict)
    touchdowns: int = 0
    timing: dict[str, float] = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("inf")

    def phase_real_time_factor(self, phase: Literal["single", "double"]) -> float:
        """Simulated seconds per wall-clock second of the single or the double supports' control samples
        (the double-support plans left out: :attr:`timing`), nan if the walk had none."""
        key = f"{phase}_support"
        sim, wall = self.timing.get(f"{key}_sim", 0.0), self.timing.get(f"{key}_wall", 0.0)
        return sim / wall if sim > 0 and wall > 0 else float("nan")

    def steady_step_length_error(self, skip: int = 2) -> float:
        """Largest |step length - nominal| over the steps after the first ``skip`` [m] (nan if none)."""
        s = self.steps[skip:]
        return float(max(abs(r.step_length - r.nominal_step_length) for r in s)) if s else float("nan")

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: status, reason, settings, timing and per-step numbers."""
        return {
            "status": self.status,
            "reason": self.reason,
            "settings": self.settings,
            "sim_time_s": self.sim_time,
            "wall_time_s": self.wall_time,
            "real_time_factor": self.real_time_factor,
            "timing_s": self.timing,
            "touchdowns": self.touchdowns,
            "steady_step_length_error_m": self.steady_step_length_error(),
            "steps": [
                {k: (list(v) if isinstance(v, tuple) else (float(v) if isinstance(v, (float, np.floating)) else v))
                 for k, v in r._asdict().items()}
                for r in self.steps
            ],
        }


class StepStats:
    """A step's running statistics (the fields of :class:`MujocoStep` that are maxima or shares over its
    control samples): slip [m], fr (|Fx|/Fy of a loaded foot), umax [N m], sat (saturated samples), k
    (samples). ``tau_max``: the motors' limits (4,) [N m] or None; ``loaded``: a foot carries load
    above this normal force [N]."""

    def __init__(self, tau_max: NDArray[np.float64] | None, loaded: float):
        self.slip = self.fr = self.umax = 0.0
        self.sat = self.k = 0
        self.loaded = loaded
        self.tau_sat = None if tau_max is None else (tau_max - 1e-12).tolist()  # a torque this large is saturated
        self.tau_uniform = self.tau_sat is not None and len(set(self.tau_sat)) == 1

    def add(self, drift: float, F_hind: NDArray[np.float64], F_front: NDArray[np.float64],
            u: NDArray[np.float64]) -> None:
        """One sample: the supporting feet's slide [m], the measured reactions (2,) [N], the applied torques (4,)."""
        self.slip = max(self.slip, drift)
        for F in (F_hind.tolist(), F_front.tolist()):
            if F[1] > self.loaded:
                self.fr = max(self.fr, abs(F[0]) / F[1])
        ul = u.tolist()
        finite = math.isfinite(sum(ul))
        big = max(map(abs, ul)) if finite else float(np.max(np.abs(u)))  # np.max's NaN, which max() drops
        self.umax = max(self.umax, big)
        self.k += 1
        sat = self.tau_sat
        if sat is not None and (big >= sat[0] if finite and self.tau_uniform else
                                any(abs(a) >= b for a, b in zip(ul, sat))):
            self.sat += 1

    def fields(self) -> dict[str, float]:
        """The step record's fields: stance_slip, max_friction_ratio, max_torque, saturated."""
        return dict(stance_slip=self.slip, max_friction_ratio=self.fr, max_torque=self.umax,
                    saturated=self.sat / max(self.k, 1))


class Recorder:
    """The time series of a MuJoCo walk, one row per kept sample (the fields of :class:`MujocoWalkResult`)."""

    def __init__(self) -> None:
        self.rows: dict[str, list] = {k: [] for k in ("t", "X", "u", "Fh", "Ff", "ph")}

    def add(self, t: float, X: NDArray[np.float64], u: NDArray[np.float64], F_hind: NDArray[np.float64],
            F_front: NDArray[np.float64], phase: str) -> None:
        """One row: time [s], the true X (7,), the applied torques (4,) [N m], the measured reactions
        (2,) [N] and the phase's label."""
        r = self.rows
        for k, v in (("t", t), ("X", X), ("u", u), ("Fh", F_hind), ("Ff", F_front), ("ph", phase)):
            r[k].append(v)

    def arrays(self) -> dict[str, NDArray]:
        """t, X, u, F_hind, F_front, phase as arrays (keyword arguments of MujocoWalkResult)."""
        r = self.rows
        return dict(t=np.array(r["t"]), X=np.array(r["X"]).reshape(-1, 7), u=np.array(r["u"]).reshape(-1, 4),
                    F_hind=np.array(r["Fh"]).reshape(-1, 2), F_front=np.array(r["Ff"]).reshape(-1, 2),
                    phase=np.array(r["ph"], dtype=str))
