"""What a walk returns on any plant: one step record, one set of per-step statistics, one result.

The own 7-DOF model and MuJoCo fill the same :class:`StepRecord`; a number a plant cannot give is
nan (the own model's rigid feet do not slide: ``stance_slip`` 0; MuJoCo has no impulse at touchdown:
``impulse_margin_*`` and ``energy_loss`` nan).

Units: t [s], lengths [m], angles [rad], speeds [m/s], forces [N], torques [N m], impulses [N s],
energy [J].
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, NamedTuple

import numpy as np
from numpy.typing import NDArray

from semiquad.status import NOWHERE, Status, Where
from semiquad.walk.stance import Stance

NAN = float("nan")


class StepRecord(NamedTuple):
    """Per-step numbers of a walk: single support from t_start, touchdown at t_touchdown, double
    support to t_end, where the next step's single support starts [s].

    - single_support_time and its nominal value [s]; segment_times: how long each designed segment of
      the step ran, nominal_segment_times: the design's (the half periods of their orbits) [s];
    - step_length: the swing foot's advance and its nominal value [m];
    - touchdown: 'ground' (the foot's height crossed zero, own model), 'turning' (set down at the last
      segment's turning point, own model), 'contact' (the measured normal force, MuJoCo); its height
      [m] and speed [m/s]; x_perp_touchdown: |x_perp|_inf there for the last segment's orbit;
    - impulse_margin_hind/front: mu Lambda_y - |Lambda_x| of the impact [N s]; energy_loss [J];
    - stance_margin: least single-support stance-force margin mu F_y - |F_x| [N]; ds_margin_hind/front:
      least double-support margins [N]; max_friction_ratio: largest |F_x|/F_y of a loaded foot;
      stance_slip: largest slide of a supporting foot [m];
    - liftoff_error: |X - goal|_inf where the double support hands over; max_torque: largest |u|
      applied [N m]; saturated: share of samples with a torque at its limit;
    - missed_landings: how often the swing foot turned back above the ground before it landed,
      reached: whether it then reached down (MuJoCo); lead_in: how long the lead-in tracker ran in the
      double support [s] (MuJoCo).

    Build it with keywords.
    """

    index: int  # type: ignore[assignment]  # shadows tuple.index: the step table's first column
    stance: Stance
    t_start: float
    t_touchdown: float
    t_end: float
    single_support_time: float
    nominal_single_support_time: float
    segment_times: tuple[float, ...]
    nominal_segment_times: tuple[float, ...]
    step_length: float
    nominal_step_length: float
    touchdown: str
    touchdown_height: float
    touchdown_speed: float
    x_perp_touchdown: float
    impulse_margin_hind: float = NAN
    impulse_margin_front: float = NAN
    energy_loss: float = NAN
    stance_margin: float = NAN
    ds_margin_hind: float = NAN
    ds_margin_front: float = NAN
    max_friction_ratio: float = NAN
    stance_slip: float = NAN
    liftoff_error: float = NAN
    max_torque: float = NAN
    saturated: float = NAN
    missed_landings: int = 0
    reached: bool = False
    lead_in: float = 0.0

    @property
    def segment_switches(self) -> tuple[float, ...]:
        """The times of the step's in-step constraint switches [s]."""
        return tuple(self.t_start + float(s) for s in np.cumsum(self.segment_times[:-1]))


@dataclass(frozen=True, eq=False)
class WalkResult:
    """A walk on one plant: per-step records, how it ended, and samples of the whole motion.

    Attributes:
        steps: one :class:`StepRecord` per completed step (touchdown and double support done).
        status, reason, where: how the walk ended (:mod:`semiquad.status`).
        t (k,), X (k, 7), dX (k, 7): samples of the plant's true state [s, m, rad]; u (k, 4): applied
            torques [N m]; F_hind, F_front (k, 2): the feet's reactions [N]; phase (k,): the segment
            label or 'DS'; points (k, n+1, 2): world joint positions on the controller's model [m].
        touchdowns: the pre-impact states (X, dX) of each touchdown, (s, 14).
        plant: which plant walked ('model', 'mujoco', ...); settings: the run's arguments.
        sim_time: simulated time [s]; wall_time: wall-clock time [s]; timing: where the wall time
            went per phase [s] ('single_support_sim', 'single_support_wall', 'double_support_sim',
            'double_support_wall', 'double_support_planning_wall').
    """

    steps: tuple[StepRecord, ...]
    status: Status
    reason: str
    t: NDArray[np.float64] = field(repr=False)
    X: NDArray[np.float64] = field(repr=False)
    dX: NDArray[np.float64] = field(repr=False)
    u: NDArray[np.float64] = field(repr=False)
    F_hind: NDArray[np.float64] = field(repr=False)
    F_front: NDArray[np.float64] = field(repr=False)
    phase: NDArray[np.str_] = field(repr=False)
    points: NDArray[np.float64] = field(repr=False)
    touchdowns: NDArray[np.float64] = field(default_factory=lambda: np.zeros((0, 14)), repr=False)
    where: Where = NOWHERE
    plant: str = "model"
    settings: dict[str, Any] = field(default_factory=dict)
    sim_time: float = 0.0
    wall_time: float = 0.0
    timing: dict[str, float] = field(default_factory=dict)

    @property
    def summary(self) -> str:
        """'ok', or 'fell: <reason>' (what the CLI and the studio print)."""
        return self.status if not self.reason else f"{self.status}: {self.reason}"

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        return self.sim_time / self.wall_time if self.wall_time > 0 else float("inf")

    def phase_real_time_factor(self, phase: Literal["single", "double"]) -> float:
        """Simulated seconds per wall-clock second of the single or the double supports (the
        double-support plans left out: :attr:`timing`), nan if the walk had none."""
        key = f"{phase}_support"
        sim, wall = self.timing.get(f"{key}_sim", 0.0), self.timing.get(f"{key}_wall", 0.0)
        return sim / wall if sim > 0 and wall > 0 else float("nan")

    def steady_step_length_error(self, skip: int = 2) -> float:
        """Largest |step length - nominal| over the steps after the first ``skip`` [m] (nan if none)."""
        s = self.steps[skip:]
        return float(max(abs(r.step_length - r.nominal_step_length) for r in s)) if s else float("nan")

    def table(self) -> list[dict[str, Any]]:
        """Per-step numbers as dicts (for a UI table or JSON)."""
        return [r._asdict() for r in self.steps]

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready summary: status, reason, where, settings, timing and per-step numbers."""
        return {
            "plant": self.plant,
            "status": self.status,
            "reason": self.reason,
            "where": self.where.to_dict(),
            "settings": self.settings,
            "sim_time_s": self.sim_time,
            "wall_time_s": self.wall_time,
            "real_time_factor": self.real_time_factor,
            "timing_s": self.timing,
            "touchdowns": len(self.touchdowns),
            "steady_step_length_error_m": self.steady_step_length_error(),
            "steps": [{k: _plain(v) for k, v in r._asdict().items()} for r in self.steps],
        }


def _plain(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_plain(x) for x in v]
    if isinstance(v, (float, np.floating)):
        return float(v)
    if isinstance(v, (np.integer, np.bool_)):
        return v.item()
    return v


class StepStats:
    """A step's running statistics over its samples, the same on every plant: the largest slide of a
    supporting foot [m], |F_x|/F_y of a loaded foot, |u| [N m], the share of saturated samples, and
    the least cone margins mu F_y - |F_x| of the stance foot in single support and of each foot in
    double support [N].

    Args:
        tau_max: the motors' limits (4,) [N m] or None; loaded: a foot carries load above this normal
            force [N]; mu: the friction coefficient.
    """

    def __init__(self, tau_max: NDArray[np.float64] | None, loaded: float, mu: float):
        self.slip = self.fr = self.umax = 0.0
        self.sat = self.k = 0
        self.loaded, self.mu = loaded, mu
        self.stance_margin = self.ds_hind = self.ds_front = math.inf
        self.tau_sat = None if tau_max is None else (np.asarray(tau_max) - 1e-12).tolist()
        self.tau_uniform = self.tau_sat is not None and len(set(self.tau_sat)) == 1

    def add(self, drift: float, F_hind: NDArray[np.float64], F_front: NDArray[np.float64],
            u: NDArray[np.float64]) -> None:
        """One sample: the supporting feet's slide [m], the reactions (2,) [N], the applied torques (4,)."""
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

    def add_batch(self, F_hind: NDArray[np.float64], F_front: NDArray[np.float64], u: NDArray[np.float64],
                  *, stance: Stance | None) -> None:
        """Samples (k, 2), (k, 2), (k, 4) of a rigid-footed plant (no slide); ``stance``: the single
        support's stance foot, None in double support (the cone margins it updates)."""
        for i in range(len(u)):
            self.add(0.0, F_hind[i], F_front[i], u[i])
        if not len(u):
            return
        mh = self.mu * F_hind[:, 1] - np.abs(F_hind[:, 0])
        mf = self.mu * F_front[:, 1] - np.abs(F_front[:, 0])
        if stance is None:
            self.ds_hind, self.ds_front = min(self.ds_hind, float(mh.min())), min(self.ds_front, float(mf.min()))
        else:
            self.stance_margin = min(self.stance_margin, float((mh if stance == "hind" else mf).min()))

    def add_margins(self, F_hind: NDArray[np.float64], F_front: NDArray[np.float64], stance: Stance | None) -> None:
        """The cone margins of one measured sample (2,), (2,) [N] (``stance`` as in :meth:`add_batch`)."""
        mh = self.mu * float(F_hind[1]) - abs(float(F_hind[0]))
        mf = self.mu * float(F_front[1]) - abs(float(F_front[0]))
        if stance is None:
            self.ds_hind, self.ds_front = min(self.ds_hind, mh), min(self.ds_front, mf)
        else:
            self.stance_margin = min(self.stance_margin, mh if stance == "hind" else mf)

    def fields(self) -> dict[str, float]:
        """The step record's fields: stance_slip, max_friction_ratio, max_torque, saturated and the margins."""
        return dict(stance_slip=self.slip, max_friction_ratio=self.fr, max_torque=self.umax,
                    saturated=self.sat / max(self.k, 1), stance_margin=self.stance_margin,
                    ds_margin_hind=self.ds_hind, ds_margin_front=self.ds_front)


class Trace:
    """The time series of a walk as it grows (the arrays of :class:`WalkResult`): phase by phase
    (:meth:`add`, a plant that integrates a phase at once) or sample by sample (:meth:`add_row`, a
    sampled plant's control loop: it only keeps references, converted once in :meth:`arrays`)."""

    def __init__(self, ndof: int = 7, nu: int = 4):
        self.nd, self.nu = ndof, nu
        self.parts: dict[str, list] = {k: [] for k in ("t", "X", "dX", "u", "Fh", "Ff", "ph")}
        self.rows: dict[str, list] = {k: [] for k in self.parts}

    def add_row(self, t: float, X: NDArray[np.float64], dX: NDArray[np.float64], u: NDArray[np.float64],
                F_hind: NDArray[np.float64], F_front: NDArray[np.float64], label: str) -> None:
        """One sample: t [s], X, dX (7,), u (4,), F_hind, F_front (2,), the phase's label."""
        r = self.rows
        for k, v in (("t", t), ("X", X), ("dX", dX), ("u", u), ("Fh", F_hind), ("Ff", F_front), ("ph", label)):
            r[k].append(v)

    def _flush_rows(self) -> None:
        r = self.rows
        if r["t"]:
            self.add(np.array(r["t"], float), np.array(r["X"], float), np.array(r["dX"], float),
                     np.array(r["u"], float), np.array(r["Fh"], float), np.array(r["Ff"], float),
                     np.array(r["ph"], dtype=str))
            self.rows = {k: [] for k in self.parts}

    def add(self, t: NDArray[np.float64], X: NDArray[np.float64], dX: NDArray[np.float64],
            u: NDArray[np.float64], F_hind: NDArray[np.float64], F_front: NDArray[np.float64],
            label: str | NDArray[np.str_]) -> None:
        """Samples of one phase: t (k,), X, dX (k, 7), u (k, 4), F_hind, F_front (k, 2), label(s)."""
        p = self.parts
        p["t"].append(np.asarray(t, float))
        p["X"].append(np.asarray(X, float).reshape(-1, self.nd))
        p["dX"].append(np.asarray(dX, float).reshape(-1, self.nd))
        p["u"].append(np.asarray(u, float).reshape(-1, self.nu))
        p["Fh"].append(np.asarray(F_hind, float).reshape(-1, 2))
        p["Ff"].append(np.asarray(F_front, float).reshape(-1, 2))
        p["ph"].append(np.full(len(t), label) if isinstance(label, str) else np.asarray(label, dtype=str))

    def arrays(self) -> dict[str, NDArray]:
        """t, X, dX, u, F_hind, F_front, phase (keyword arguments of :class:`WalkResult`)."""
        self._flush_rows()
        p = self.parts
        if not p["t"]:
            z = np.zeros
            return dict(t=z(0), X=z((0, self.nd)), dX=z((0, self.nd)), u=z((0, self.nu)), F_hind=z((0, 2)),
                        F_front=z((0, 2)), phase=np.zeros(0, dtype=str))
        return dict(t=np.concatenate(p["t"]), X=np.concatenate(p["X"]), dX=np.concatenate(p["dX"]),
                    u=np.concatenate(p["u"]), F_hind=np.concatenate(p["Fh"]), F_front=np.concatenate(p["Ff"]),
                    phase=np.concatenate(p["ph"]))
