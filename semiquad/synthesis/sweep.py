"""Sweeps of the design space of linear constraints (thesis sections 4.2 and 4.2.3).

A sweep varies some of the parameters of eq. (36), ``theta0``, ``thetap``, ``phi0_q2`` .. ``phi0_qn``
and ``phip_q2`` .. ``phip_qn``, around a base definition (C1 of eq. 37 by default), on a grid
(:func:`grid`, the Cartesian product) or a seeded sample (:func:`sample`, Latin hypercube), and
tabulates for each design the motion from rest at theta0 (:func:`~semiquad.vhc.reduced.half_swing`):
whether it oscillates (a turning point within the search range), the period 2 T_half [s], the
turning point [rad], and the feasibility margins of :func:`~semiquad.vhc.feasibility.check_profile`
(contact [N], friction, clearance [m], joint range [rad], joint speed [rad/s], torque [N m]; > 0
satisfied). A design that cannot be solved (alpha vanishes, theta0 an equilibrium) gets NaNs and
its error message.

Given a whole ``gait`` and the name of the swept set in it, each design that oscillates is also
judged as the gait it makes (the set replaced, a first segment that starts at the set's theta0
moved with it) by :func:`~semiquad.vhc.gait.compute_gait`'s feasibility report, the one verdict of
the studio's Checks: column ``gait_failed`` counts its failed checks (NaN when not judged or when
the gait cannot be computed; then the error names why), :attr:`SweepTable.verdicts` names the first
failure, and :attr:`SweepTable.feasible` is that verdict.

The designs run in chunks on a concurrent.futures-style executor: a local process pool by default
(``workers`` processes, started by forkserver: never a fork of the caller's threads), any object
with ``submit(fn, *args) -> future`` (a ``concurrent.futures.Executor`` or a
``dask.distributed.Client``), or ``executor="serial"`` (in this process).
``progress(fraction, message)`` is called as chunks finish and ``cancel`` is looked at between them
(:mod:`semiquad.progress`); a cancelled sweep returns the rows it has, the rest NaN.
"""

from __future__ import annotations

import itertools
import math
import threading
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import SemiQuadError, SynthesisError
from semiquad.model.params import RobotParams
from semiquad.model.robot import Robot
from semiquad.parallel import run_tasks
from semiquad.progress import Progress, report
from semiquad.vhc.constraints import ConstraintError, ConstraintSet, linear_constraints
from semiquad.vhc.feasibility import check_profile
from semiquad.vhc.gait import C1_DEFINITION, Gait, compute_gait
from semiquad.vhc.profile import profile
from semiquad.vhc.reduced import ReducedDynamicsError, half_swing

MARGINS = ("contact", "friction", "clearance", "joint range", "joint speed", "torque")
COLUMNS = (("oscillates", "period", "turning", "half_period") + tuple("margin_" + m.replace(" ", "_") for m in MARGINS)
           + ("gait_failed",))
GAIT_SAMPLES = 81  # samples per segment of a judged gait: the studio's (the same checks, the same margins)


#: most designs one sweep tabulates (a grid's product of axis sizes, or a sample's n)
MAX_DESIGNS = 1_000_000

#: A sweep is ill-posed (unknown parameter, empty axis, bad executor). (the SynthesisError stage's
#: class itself)
SweepError = SynthesisError


def parameter_names(n: int = 5) -> tuple[str, ...]:
    """The names a sweep accepts for an n-link robot."""
    return ("theta0", "thetap") + tuple(f"{k}_q{i}" for k in ("phi0", "phip") for i in range(2, n + 1))


def _definition(base: Mapping[str, Any], names: Sequence[str], values: Sequence[float]) -> dict[str, Any]:
    d: dict[str, Any] = {"theta0": float(base["theta0"]), "thetap": float(base["thetap"]),
         "phi0": [float(v) for v in base["phi0"]], "phip": [float(v) for v in base["phip"]]}
    for nm, v in zip(names, values):
        if nm in ("theta0", "thetap"):
            d[nm] = float(v)
        else:
            key, q = nm.split("_q")
            d[key][int(q) - 2] = float(v)
    return d


def grid(axes: Mapping[str, npt.ArrayLike]) -> tuple[tuple[str, ...], NDArray[np.float64]]:
    """(names, designs (m, k)) of the Cartesian product of the axes, the last axis varying fastest."""
    names = tuple(axes)
    vals = [np.asarray(axes[k], dtype=float).ravel() for k in names]
    if not names or any(v.size == 0 for v in vals):
        raise SweepError("grid: expected at least one axis, each with at least one value")
    total = math.prod(v.size for v in vals)
    if total > MAX_DESIGNS:
        sizes = " x ".join(str(v.size) for v in vals)
        raise SweepError(f"grid: expected at most {MAX_DESIGNS} designs, found {sizes} = {total}")
    return names, np.array(list(itertools.product(*vals)), dtype=float).reshape(-1, len(names))


def sample(
    bounds: Mapping[str, tuple[float, float]], n: int, *, seed: int = 0
) -> tuple[tuple[str, ...], NDArray[np.float64]]:
    """(names, designs (n, k)): a seeded Latin hypercube sample within the bounds."""
    from scipy.stats import qmc

    names = tuple(bounds)
    if not names or not 1 <= n <= MAX_DESIGNS:
        raise SweepError(f"sample: expected at least one parameter and 1 <= n <= {MAX_DESIGNS}, found "
                         f"{len(names)} and {n}")
    lo = np.array([bounds[k][0] for k in names], dtype=float)
    hi = np.array([bounds[k][1] for k in names], dtype=float)
    if np.any(hi < lo):
        raise SweepError(f"sample: expected lo <= hi for every parameter, found {dict(bounds)}")
    u = qmc.LatinHypercube(d=len(names), seed=seed).random(n)
    return names, lo + u * (hi - lo)


_ROBOTS: dict[str, Robot] = {}


def _robot(params: RobotParams) -> Robot:
    key = params.content_hash()
    if key not in _ROBOTS:
        _ROBOTS[key] = Robot(params)
    return _ROBOTS[key]


def design_gait(gait: Gait, set_name: str, cs: ConstraintSet, base_theta0: float, theta0: float) -> Gait:
    """The gait with set ``set_name`` replaced by ``cs``; a first segment of that set that started at the
    base's theta0 starts at the design's ``theta0`` (as the studio's loaded design does)."""
    import dataclasses

    sets = dict(gait.sets)
    sets[set_name] = cs
    segs = list(gait.segments)
    s0 = segs[0]
    if s0.set == set_name and not s0.mirrored and s0.start_theta is not None and math.isclose(
            s0.start_theta, base_theta0, rel_tol=0, abs_tol=1e-9):
        segs[0] = dataclasses.replace(s0, start_theta=theta0)
    return dataclasses.replace(gait, sets=sets, segments=tuple(segs))


def _judge_gait(robot: Robot, gait: Gait) -> tuple[float, str, str]:
    """(failed checks, first failure, error) of a whole gait."""
    try:
        res = compute_gait(robot, gait, samples=GAIT_SAMPLES)
    except SemiQuadError as e:
        return np.nan, "", f"the whole gait cannot be computed: {e}"
    bad = res.report.failures
    first = f"{bad[0].where} {bad[0].name}: {bad[0].message}" if bad else ""
    return float(len(bad)), first, ""


def evaluate_designs(
    params: RobotParams, base: Mapping[str, Any], names: Sequence[str], designs: npt.ArrayLike,
    search: float = 0.6, mu: float = 0.6, gait: Gait | None = None, set_name: str = "",
) -> tuple[NDArray[np.float64], list[str], list[str]]:
    """Rows (m, len(COLUMNS)), error messages and verdicts ('' if none) for designs (m, k); runs in a worker."""
    robot = _robot(params)
    D = np.atleast_2d(np.asarray(designs, dtype=float))
    out = np.full((D.shape[0], len(COLUMNS)), np.nan)
    errors: list[str] = []
    verdicts: list[str] = []
    for r, vals in enumerate(D):
        try:
            d = _definition(base, names, vals)
            cs = linear_constraints(**d)
            sw = half_swing(robot, cs, d["theta0"], search=search)
        except (ReducedDynamicsError, ConstraintError) as e:
            errors.append(str(e))
            verdicts.append("")
            continue
        osc = sw.end == "turning"
        out[r, 0] = 1.0 if osc else 0.0
        out[r, 1] = 2.0 * sw.duration if osc else np.nan
        out[r, 2] = sw.theta_end if osc else np.nan
        out[r, 3] = sw.duration
        if osc:  # margins of a motion that never turns back judge no gait: NaN
            rep = check_profile(profile(robot, cs, sw), robot.params.limits, mu=mu)
            got = {c.name: c.margin for c in rep.checks}
            for j, m in enumerate(MARGINS):
                v = got.get(m, np.nan)
                out[r, 4 + j] = v if math.isfinite(v) else np.nan
        error, verdict = "", ""
        if osc and gait is not None:
            mine = linear_constraints(**d, name=gait.sets[set_name].name)
            g = design_gait(gait, set_name, mine, float(base["theta0"]), d["theta0"])
            out[r, COLUMNS.index("gait_failed")], verdict, error = _judge_gait(robot, g)
        errors.append(error)
        verdicts.append(verdict)
    return out, errors, verdicts


def csv_number(v: float, digits: int = 12) -> str:
    """A CSV cell: ``digits`` significant digits (the grid's linspace values print as typed, 2.9 rather
    than 2.9000000000000004), never '-0'; empty for NaN or an infinity."""
    v = float(v)
    if not math.isfinite(v):
        return ""
    s = f"{v:.{digits}g}"
    return "0" if s in ("-0", "0") else s


@dataclass(frozen=True)
class SweepTable:
    """The sweep's table: one row per design.

    Attributes:
        names: the swept parameters; designs: their values, shape (m, k).
        values: the columns of :data:`COLUMNS`, shape (m, len(COLUMNS)) (NaN where not applicable).
        errors: per design, why it could not be solved ('' if it could).
        base: the base definition (theta0, phi0, thetap, phip) the designs modify.
    """

    names: tuple[str, ...]
    designs: NDArray[np.float64] = field(repr=False)
    values: NDArray[np.float64] = field(repr=False)
    errors: tuple[str, ...] = field(repr=False)
    base: Mapping[str, Any] = field(repr=False)
    complete: bool = True
    verdicts: tuple[str, ...] = field(default=(), repr=False)  # per design, the whole gait's first failure
    judged: str = "swing"  # 'swing' (the set's swing from rest) or 'gait' (the whole gait's report)

    def column(self, name: str) -> NDArray[np.float64]:
        """A parameter's or a result column's values, shape (m,)."""
        if name in self.names:
            return self.designs[:, self.names.index(name)]
        if name in COLUMNS:
            return self.values[:, COLUMNS.index(name)]
        raise SweepError(f"unknown column {name!r}; expected one of {list(self.names) + list(COLUMNS)}")

    @property
    def feasible(self) -> NDArray[np.bool_]:
        """Per design, shape (m,): with a judged gait, the gait's report has no failure; else the set
        oscillates and every margin of its swing is >= 0."""
        osc = self.values[:, 0] == 1.0
        if self.judged == "gait":
            return osc & (self.column("gait_failed") == 0.0)
        M = self.values[:, 4:4 + len(MARGINS)]
        return osc & np.all(np.nan_to_num(M, nan=-1.0) >= 0, axis=1)

    def constraints(self, i: int, name: str = "") -> ConstraintSet:
        """Design i as a constraint set (for the studio: click a cell, load that design)."""
        return linear_constraints(**_definition(self.base, self.names, self.designs[i]), name=name)

    def slice2d(self, x: str, y: str, value: str, fixed: Mapping[str, float] | None = None):
        """A 2-D slice for a heat map: (xs (a,), ys (b,), Z (b, a), index (b, a) of the rows; -1 = none).

        Rows whose other parameters equal ``fixed`` (default: the first grid value of each) are used.
        """
        X, Y, V = self.column(x), self.column(y), self.column(value)
        sel = np.ones(len(X), dtype=bool)
        for nm in self.names:
            if nm in (x, y):
                continue
            target = (fixed or {}).get(nm, self.column(nm)[0])
            sel &= np.isclose(self.column(nm), target, rtol=0, atol=1e-12)
        xs, ys = np.unique(X[sel]), np.unique(Y[sel])
        Z = np.full((ys.size, xs.size), np.nan)
        idx = np.full((ys.size, xs.size), -1, dtype=int)
        for r in np.flatnonzero(sel):
            a, b = np.searchsorted(xs, X[r]), np.searchsorted(ys, Y[r])
            Z[b, a], idx[b, a] = V[r], r
        return xs, ys, Z, idx

    def to_csv(self) -> str:
        head = ",".join(list(self.names) + list(COLUMNS) + ["error"])
        lines = [head]
        for d, v, e in zip(self.designs, self.values, self.errors):
            cells = [csv_number(a) for a in d] + [csv_number(b) for b in v]
            lines.append(",".join(cells + ['"' + e.replace('"', "'") + '"' if e else ""]))
        return "\n".join(lines) + "\n"


def run_sweep(
    robot: Robot,
    names: Sequence[str],
    designs: npt.ArrayLike,
    *,
    base: Mapping[str, Any] | None = None,
    executor: Any = None,
    workers: int | None = None,
    chunk: int = 8,
    search: float = 0.6,
    mu: float = 0.6,
    progress: Progress | None = None,
    cancel: threading.Event | None = None,
    gait: Gait | None = None,
    set_name: str = "",
) -> SweepTable:
    """Evaluate designs (m, len(names)) of linear constraints (see the module docstring).

    Args:
        base: the definition the designs modify (default C1, eq. 37).
        gait, set_name: judge each design as this gait with set ``set_name`` replaced (the verdict of
            :attr:`SweepTable.feasible`); None: the set's swing from rest alone.
        executor: None (a local process pool of ``workers`` processes, created and shut down here),
            ``"serial"``, or an object with ``submit`` (concurrent.futures Executor, dask Client).
        chunk: designs per task.
    """
    base = dict(C1_DEFINITION if base is None else base)
    names = tuple(names)
    valid = parameter_names(robot.n)
    for nm in names:
        if nm not in valid:
            raise SweepError(f"unknown parameter {nm!r}; expected one of {list(valid)}")
    if gait is not None and set_name not in gait.sets:
        raise SweepError(f"set_name: expected one of the gait's sets {sorted(gait.sets)}, found {set_name!r}")
    D = np.atleast_2d(np.asarray(designs, dtype=float))
    if D.ndim != 2 or D.shape[1] != len(names):
        raise SweepError(f"designs: expected shape (m, {len(names)}), found {D.shape}")
    m = D.shape[0]
    pieces = [(a, min(a + chunk, m)) for a in range(0, m, max(1, chunk))]
    values = np.full((m, len(COLUMNS)), np.nan)
    errors = ["not run"] * m
    verdicts = [""] * m
    args = (robot.params, base, names)
    complete = True

    def store(i: int, res: Any) -> None:
        lo, hi = pieces[i]
        values[lo:hi], errors[lo:hi], verdicts[lo:hi] = res[0], res[1], res[2]
        report(progress, hi / m, f"{hi}/{m} designs")

    tasks = [(*args, D[lo:hi], search, mu, gait, set_name) for lo, hi in pieces]
    complete = run_tasks(evaluate_designs, tasks, store, executor=executor, workers=workers, cancel=cancel,
                         error=SweepError)
    return SweepTable(names, D, values, tuple(errors), base, complete, tuple(verdicts),
                      "gait" if gait is not None else "swing")


