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

from semiquad.errors import SemiQuadError
from semiquad.model.params import RobotParams
from semiquad.model.robot import Robot
from semiquad.parallel import run_tasks
from semiquad.progress import Progress, report
from semiquad.vhc.constraints import ConstraintError, ConstraintSet, linear_constraints
from semiquad.vhc.feasibility import check_profile
from semiquad.vhc.gait import C1_DEFINITION
from semiquad.vhc.profile import profile
from semiquad.vhc.reduced import ReducedDynamicsError, half_swing

MARGINS = ("contact", "friction", "clearance", "joint range", "joint speed", "torque")
COLUMNS = ("oscillates", "period", "turning", "half_period") + tuple("margin_" + m.replace(" ", "_") for m in MARGINS)


#: most designs one sweep tabulates (a grid's product of axis sizes, or a sample's n)
MAX_DESIGNS = 1_000_000


class SweepError(SemiQuadError, ValueError):
    """A sweep is ill-posed (unknown parameter, empty axis, bad executor)."""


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


def evaluate_designs(
    params: RobotParams, base: Mapping[str, Any], names: Sequence[str], designs: npt.ArrayLike,
    search: float = 0.6, mu: float = 0.6,
) -> tuple[NDArray[np.float64], list[str]]:
    """Rows (m, len(COLUMNS)) and error messages ('' if none) for designs (m, k); runs in a worker."""
    robot = _robot(params)
    D = np.atleast_2d(np.asarray(designs, dtype=float))
    out = np.full((D.shape[0], len(COLUMNS)), np.nan)
    errors = []
    for r, vals in enumerate(D):
        try:
            d = _definition(base, names, vals)
            cs = linear_constraints(**d)
            sw = half_swing(robot, cs, d["theta0"], search=search)
        except (ReducedDynamicsError, ConstraintError) as e:
            errors.append(str(e))
            continue
        osc = sw.end == "turning"
        out[r, 0] = 1.0 if osc else 0.0
        out[r, 1] = 2.0 * sw.duration if osc else np.nan
        out[r, 2] = sw.theta_end if osc else np.nan
        out[r, 3] = sw.duration
        if osc:  # margins of a motion that never turns back judge no gait: NaN (issue 16)
            rep = check_profile(profile(robot, cs, sw), robot.params.limits, mu=mu)
            got = {c.name: c.margin for c in rep.checks}
            for j, m in enumerate(MARGINS):
                v = got.get(m, np.nan)
                out[r, 4 + j] = v if math.isfinite(v) else np.nan
        errors.append("")
    return out, errors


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

    def column(self, name: str) -> NDArray[np.float64]:
        """A parameter's or a result column's values, shape (m,)."""
        if name in self.names:
            return self.designs[:, self.names.index(name)]
        if name in COLUMNS:
            return self.values[:, COLUMNS.index(name)]
        raise SweepError(f"unknown column {name!r}; expected one of {list(self.names) + list(COLUMNS)}")

    @property
    def feasible(self) -> NDArray[np.bool_]:
        """Oscillates and every margin >= 0, shape (m,)."""
        M = self.values[:, 4:]
        return (self.values[:, 0] == 1.0) & np.all(np.nan_to_num(M, nan=-1.0) >= 0, axis=1)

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
) -> SweepTable:
    """Evaluate designs (m, len(names)) of linear constraints (see the module docstring).

    Args:
        base: the definition the designs modify (default C1, eq. 37).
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
    D = np.atleast_2d(np.asarray(designs, dtype=float))
    if D.ndim != 2 or D.shape[1] != len(names):
        raise SweepError(f"designs: expected shape (m, {len(names)}), found {D.shape}")
    m = D.shape[0]
    pieces = [(a, min(a + chunk, m)) for a in range(0, m, max(1, chunk))]
    values = np.full((m, len(COLUMNS)), np.nan)
    errors = ["not run"] * m
    args = (robot.params, base, names)
    complete = True

    def store(i: int, res: Any) -> None:
        lo, hi = pieces[i]
        values[lo:hi], errors[lo:hi] = res[0], res[1]
        report(progress, hi / m, f"{hi}/{m} designs")

    tasks = [(*args, D[lo:hi], search, mu) for lo, hi in pieces]
    complete = run_tasks(evaluate_designs, tasks, store, executor=executor, workers=workers, cancel=cancel,
                         error=SweepError)
    return SweepTable(names, D, values, tuple(errors), base, complete)


