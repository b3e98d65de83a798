"""Target files for :mod:`semiquad.synthesis.identify`: what to fit, to which facts, with which priors.

A target file (TOML) holds, each entry with a ``reason`` saying where it comes from::

    [robot]            # what is not identified: name, g [m/s^2], N, N_exponent, Ia (n-1) [kg m^2],
                       # s_from_end (n booleans, the COM convention of eq. 26); optional [robot.limits]
    [fit]              # starts, seed, max_nfev, polish_nfev, spread (start scatter in prior sigmas), diff_step
    [sets.C1]          # linear constraint sets of eq. (36): theta0, phi0, thetap, phip [rad]
    [motions.C1]       # a motion of a set from rest: set, and theta0 [rad] or after = "<motion>"
                       # (start at rest where that motion turns: the switch at dtheta = 0)
    [[parameter]]      # one robot quantity, tied over ``links`` (1-based): kind, prior, and either
                       # prior_sigma + bounds (fitted) or fixed = true
    [[target]]         # one fact: kind, value, tolerance (or rel_tolerance), optional sigma, ...

Parameter kinds (every link needs each kind exactly once): ``length`` l [m]; ``com`` s / l, the
COM distance as the file convention measures it (:mod:`semiquad.model.params`) [-]; ``mass`` m [kg];
``gyration`` sqrt(Iy / m) / l, the radius of gyration about the COM over the length [-].

Target kinds: ``period`` (full period 2 x half swing of a motion [s]); ``turning`` (theta where a
motion turns [rad]; ``value`` or ``intersection = [set_a, set_b]``, the theta where two sets give
the same configuration in the least-squares sense); ``period_sum`` (sum of the periods of
``motions`` [s]); ``foot_height`` (swing foot height [m] in set ``set`` at ``theta``, or at the
``at = "start" | "end"`` of ``motion``); ``friction`` (stance force unilateral and
|Fx| / Fy <= ``mu`` along ``motions``); ``total_mass`` [kg]. Targets have ``role = "fact"``
(default) or ``"prior"`` (``total_mass`` defaults to prior); the identifiability report uses facts only.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np

from semiquad import inputs
from semiquad.model import params as _params
from semiquad.model.params import Limits, frozen_array
from semiquad.synthesis.identify_problem import (
    FIT_BOUNDS,
    FitOptions,
    IdentifyError,
    IdentifyProblem,
    MotionSpec,
    ParameterSpec,
    TargetSpec,
)
from semiquad.vhc.constraints import ConstraintError, ConstraintSet, linear_constraints

PARAM_KINDS: tuple[str, ...] = ("length", "com", "mass", "gyration")
TARGET_KINDS: tuple[str, ...] = ("period", "turning", "period_sum", "foot_height", "friction", "total_mass")
#: the physical range of each kind (the robot file's bounds, :mod:`semiquad.model.params`)
_HARD_BOUNDS = {"length": (0.0, _params.MAX_LENGTH), "com": (0.0, 1.0), "mass": (0.0, _params.MAX_MASS),
                "gyration": (0.0, 1.0)}
_SECTIONS = ("robot", "fit", "sets", "motions", "parameter", "target")
_ROBOT_KEYS = ("name", "g", "N", "N_exponent", "Ia", "s_from_end", "limits")


def _err(source: str, where: str, msg: str) -> IdentifyError:
    return IdentifyError(f"{source}: {where}: {msg}")


def _num(tbl: Mapping[str, Any], key: str, where: str, source: str, default: float | None = None) -> float:
    if key not in tbl:
        if default is not None:
            return default
        raise _err(source, f"{where}.{key}", "is missing (expected a number)")
    v = tbl[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
        raise _err(source, f"{where}.{key}", f"expected a finite number, found {v!r}")
    return float(v)


def _str(tbl: Mapping[str, Any], key: str, where: str, source: str, choices: tuple[str, ...] | None = None) -> str:
    v = tbl.get(key)
    if not isinstance(v, str):
        raise _err(source, f"{where}.{key}", f"expected a string, found {v!r}")
    if choices is not None and v not in choices:
        raise _err(source, f"{where}.{key}", f"expected one of {list(choices)}, found {v!r}")
    return v


def _nums(tbl: Mapping[str, Any], key: str, where: str, source: str, length: int | None = None) -> list[float]:
    v = tbl.get(key)
    ok = isinstance(v, list) and all(
        not isinstance(x, bool) and isinstance(x, (int, float)) and math.isfinite(x) for x in v
    )
    if not ok or not isinstance(v, list):
        raise _err(source, f"{where}.{key}", f"expected an array of finite numbers, found {v!r}")
    if length is not None and len(v) != length:
        raise _err(source, f"{where}.{key}", f"expected {length} entries, found {len(v)}")
    return [float(x) for x in v]


def _table(data: Mapping[str, Any], key: str, source: str) -> Mapping[str, Any]:
    v = data.get(key)
    if not isinstance(v, dict):
        raise _err(source, key, f"is missing or not a table (expected [{key}])")
    return v


def _parameter(i: int, d: Any, n: int, source: str) -> ParameterSpec:
    where = f"parameter[{i}]"
    if not isinstance(d, dict):
        raise _err(source, where, f"expected a table, found {d!r}")
    name = _str(d, "name", where, source)
    where = f"parameter[{i}] ({name})"
    kind = _str(d, "kind", where, source, PARAM_KINDS)
    links = d.get("links")
    if not (isinstance(links, list) and links and all(isinstance(k, int) and not isinstance(k, bool) for k in links)):
        raise _err(source, f"{where}.links", f"expected a non-empty array of link numbers 1..{n}, found {links!r}")
    if any(not 1 <= k <= n for k in links):
        raise _err(source, f"{where}.links", f"expected link numbers 1..{n}, found {links}")
    prior = _num(d, "prior", where, source)
    hard = _HARD_BOUNDS[kind]
    fixed = d.get("fixed", False)
    if not isinstance(fixed, bool):
        raise _err(source, f"{where}.fixed", f"expected true or false, found {fixed!r}")
    if fixed:
        sigma, bounds = None, (prior, prior)
    else:
        sigma = _num(d, "prior_sigma", where, source)
        if sigma <= 0:
            raise _err(source, f"{where}.prior_sigma", f"expected a number > 0, found {sigma!r}")
        b = _nums(d, "bounds", where, source, 2)
        if not b[0] < b[1]:
            raise _err(source, f"{where}.bounds", f"expected lower < upper, found {b}")
        if b[0] < hard[0] or b[1] > hard[1] or (kind in ("length", "mass") and b[0] <= 0):
            raise _err(source, f"{where}.bounds", f"expected bounds inside the physical range {hard} of a {kind}, found {b}")
        if not b[0] < prior < b[1]:
            raise _err(source, f"{where}.prior", f"expected a prior strictly inside bounds {b}, found {prior}")
        bounds = (b[0], b[1])
    if not hard[0] <= prior <= hard[1] or (kind in ("length", "mass") and prior <= 0):
        raise _err(source, f"{where}.prior", f"expected a {kind} in {hard}, found {prior}")
    reason = d.get("reason", "")
    if not isinstance(reason, str) or not reason.strip():
        raise _err(source, f"{where}.reason", "expected a non-empty string saying why this prior")
    return ParameterSpec(name, kind, tuple(k - 1 for k in links), prior, sigma, bounds, reason)  # type: ignore[arg-type]


def _target(i: int, d: Any, sets: Mapping[str, ConstraintSet], motions: Mapping[str, MotionSpec], source: str) -> TargetSpec:
    where = f"target[{i}]"
    if not isinstance(d, dict):
        raise _err(source, where, f"expected a table, found {d!r}")
    name = _str(d, "name", where, source)
    where = f"target[{i}] ({name})"
    kind = _str(d, "kind", where, source, TARGET_KINDS)

    def motion_ref(key: str, v: Any) -> str:
        if v not in motions:
            raise _err(source, f"{where}.{key}", f"unknown motion {v!r}; expected one of {sorted(motions)}")
        return v

    kw: dict[str, Any] = {}
    if kind in ("period", "turning"):
        kw["motion"] = motion_ref("motion", d.get("motion"))
    if kind in ("period_sum", "friction"):
        ms = d.get("motions")
        if not isinstance(ms, list) or not ms:
            raise _err(source, f"{where}.motions", f"expected a non-empty array of motion names, found {ms!r}")
        kw["motions"] = tuple(motion_ref("motions", m) for m in ms)
    if kind == "friction":
        kw["mu"] = _num(d, "mu", where, source)
        if kw["mu"] <= 0:
            raise _err(source, f"{where}.mu", f"expected a friction coefficient > 0, found {kw['mu']}")
        value = kw["mu"]
    elif kind == "turning" and "intersection" in d:
        xs = d["intersection"]
        if not (isinstance(xs, list) and len(xs) == 2 and all(x in sets for x in xs)):
            raise _err(source, f"{where}.intersection", f"expected two set names among {sorted(sets)}, found {xs!r}")
        kw["intersection"] = (xs[0], xs[1])
        value = set_intersection(sets[xs[0]], sets[xs[1]])
    else:
        value = _num(d, "value", where, source)
    if kind == "foot_height":
        if "motion" in d:
            kw["motion"] = motion_ref("motion", d["motion"])
            kw["at"] = _str(d, "at", where, source, ("start", "end"))
        else:
            kw["set"] = d.get("set")
            if kw["set"] not in sets:
                raise _err(source, f"{where}.set", f"expected a motion, or a set among {sorted(sets)}, found {kw['set']!r}")
            kw["theta"] = _num(d, "theta", where, source)
    if "tolerance" in d:
        tol = _num(d, "tolerance", where, source)
    elif "rel_tolerance" in d:
        tol = _num(d, "rel_tolerance", where, source) * abs(value)
    elif kind == "friction":
        tol = 0.0
    else:
        raise _err(source, where, "expected a 'tolerance' or 'rel_tolerance' (the acceptance)")
    if tol < 0 or (tol == 0 and kind != "friction"):
        raise _err(source, f"{where}.tolerance", f"expected a tolerance > 0, found {tol}")
    sigma = _num(d, "sigma", where, source, default=tol / 10 if tol > 0 else 0.01)
    if sigma <= 0:
        raise _err(source, f"{where}.sigma", f"expected a number > 0, found {sigma}")
    role = d.get("role", "prior" if kind == "total_mass" else "fact")
    if role not in ("fact", "prior"):
        raise _err(source, f"{where}.role", f"expected 'fact' or 'prior', found {role!r}")
    reason = d.get("reason", "")
    if not isinstance(reason, str) or not reason.strip():
        raise _err(source, f"{where}.reason", "expected a non-empty string citing the fact")
    return TargetSpec(name, kind, float(value), float(tol), float(sigma), role, reason, **kw)  # type: ignore[arg-type]


def set_intersection(a: ConstraintSet, b: ConstraintSet) -> float:
    """theta minimising sum_i (Phi_a,i(theta) - Phi_b,i(theta))^2 over the joints q2..qn [rad].

    For the thesis's C1 and C2 (eqs. 37-38) this is about 2.910: where C1 turns, so that switching
    to C2 at dtheta = 0 is continuous in configuration (section 4.2.3).
    """
    if a.n != b.n:
        raise IdentifyError(f"sets {a.name!r} and {b.name!r}: expected the same size, found {a.n} and {b.n}")
    width = max(a.coeffs.shape[1], b.coeffs.shape[1])
    pad = lambda c: np.pad(c, ((0, 0), (width - c.shape[1], 0)))  # noqa: E731
    diff = (pad(a.coeffs) - pad(b.coeffs))[1:]
    D = sum(np.polymul(r, r) for r in diff)
    D = np.atleast_1d(np.trim_zeros(np.asarray(D, dtype=float), "f"))
    if D.size < 3:
        raise IdentifyError(f"sets {a.name!r} and {b.name!r} never approach each other: no intersection")
    roots = np.roots(np.polyder(D))
    real = roots[np.abs(roots.imag) < 1e-9].real
    if real.size == 0:
        raise IdentifyError(f"sets {a.name!r} and {b.name!r}: no stationary point of their distance")
    return float(real[np.argmin(np.polyval(D, real))])


def problem_from_dict(data: Mapping[str, Any], source: str = "<memory>", text_hash: str = "") -> IdentifyProblem:
    """Validate a parsed target file; raises :class:`IdentifyError` naming the entry at fault."""
    inputs.check_keys(data, _SECTIONS, where=source, error=IdentifyError, what="section")
    robot = _table(data, "robot", source)
    inputs.check_keys(robot, _ROBOT_KEYS, where=f"{source}: [robot]", error=IdentifyError)
    sfe = robot.get("s_from_end")
    if not (isinstance(sfe, list) and len(sfe) >= 2 and all(isinstance(x, bool) for x in sfe)):
        raise _err(source, "robot.s_from_end", f"expected an array of >= 2 booleans (one per link), found {sfe!r}")
    n = len(sfe)
    Ia = _nums(robot, "Ia", "robot", source, n - 1)
    if n > _params.MAX_LINKS:
        raise _err(source, "robot.s_from_end", f"expected at most {_params.MAX_LINKS} links, found {n}")
    g, N, Nexp = (_num(robot, k, "robot", source) for k in ("g", "N", "N_exponent"))
    for key, v, hi in (("g", g, _params.MAX_GRAVITY), ("N", N, _params.MAX_GEAR_RATIO)):
        if not 0 < v <= hi:
            raise _err(source, f"robot.{key}", f"expected 0 < {key} <= {hi:g}, found {v!r}")
    if not 0 <= Nexp <= _params.MAX_N_EXPONENT:
        raise _err(source, "robot.N_exponent", f"expected 0 <= N_exponent <= {_params.MAX_N_EXPONENT:g}, found {Nexp!r}")
    limits = Limits()
    if "limits" in robot:
        lt = robot["limits"]
        sizes = {"q_min": n, "q_max": n, "dq_max": n, "tau_max": n - 1}
        if not isinstance(lt, dict) or set(lt) - set(sizes):
            raise _err(source, "robot.limits", f"expected a table with fields among {sorted(sizes)}, found {lt!r}")
        limits = Limits(**{k: frozen_array(_nums(lt, k, "robot.limits", source, sz)) for k, sz in sizes.items() if k in lt})

    fit_tbl = data.get("fit", {})
    if not isinstance(fit_tbl, dict):
        raise _err(source, "fit", f"expected a table, found {fit_tbl!r}")
    for k in ("starts", "seed", "max_nfev", "polish_nfev"):
        lo, hi = FIT_BOUNDS[k]
        v = fit_tbl.get(k)
        if k in fit_tbl and (not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi):
            raise _err(source, f"fit.{k}", f"expected an integer in {lo}..{hi}, found {v!r}")
    for k in ("spread", "diff_step"):
        lo, hi = FIT_BOUNDS[k]
        v = _num(fit_tbl, k, "fit", source, 1.0)
        if not lo < v <= hi:
            raise _err(source, f"fit.{k}", f"expected a number in ({lo:g}, {hi:g}], found {v!r}")
    fit = FitOptions(
        starts=fit_tbl.get("starts", FitOptions.starts),
        seed=fit_tbl.get("seed", FitOptions.seed),
        max_nfev=fit_tbl.get("max_nfev", FitOptions.max_nfev),
        polish_nfev=fit_tbl.get("polish_nfev", FitOptions.polish_nfev),
        spread=_num(fit_tbl, "spread", "fit", source, FitOptions.spread),
        diff_step=_num(fit_tbl, "diff_step", "fit", source, FitOptions.diff_step),
    )

    sets: dict[str, ConstraintSet] = {}
    for name, d in _table(data, "sets", source).items():
        where = f"sets.{name}"
        if not isinstance(d, dict):
            raise _err(source, where, f"expected a table (theta0, phi0, thetap, phip), found {d!r}")
        try:
            sets[name] = linear_constraints(
                _num(d, "theta0", where, source), _nums(d, "phi0", where, source, n - 1),
                _num(d, "thetap", where, source), _nums(d, "phip", where, source, n - 1), name=name,
            )
        except ConstraintError as e:
            raise _err(source, where, str(e)) from None

    motions: dict[str, MotionSpec] = {}
    pending = dict(_table(data, "motions", source))
    while pending:
        progressed = False
        for name, d in list(pending.items()):
            where = f"motions.{name}"
            if not isinstance(d, dict):
                raise _err(source, where, f"expected a table (set, theta0 or after), found {d!r}")
            if d.get("set") not in sets:
                raise _err(source, f"{where}.set", f"expected one of {sorted(sets)}, found {d.get('set')!r}")
            if ("theta0" in d) == ("after" in d):
                raise _err(source, where, "expected exactly one of theta0 (a start) or after (a motion)")
            after = d.get("after")
            if after is not None and after not in motions:
                if after not in pending or after == name:
                    raise _err(source, f"{where}.after", f"expected another motion among {sorted(set(pending) | set(motions) - {name})}, found {after!r}")
                continue
            theta0 = _num(d, "theta0", where, source) if "theta0" in d else None
            search = _num(d, "search", where, source, 0.6)
            motions[name] = MotionSpec(name, d["set"], theta0, after, search)
            del pending[name]
            progressed = True
        if not progressed:
            raise _err(source, "motions", f"the 'after' references form a cycle among {sorted(pending)}")

    plist = data.get("parameter")
    if not isinstance(plist, list) or not plist:
        raise _err(source, "parameter", "expected an array of tables [[parameter]]")
    params = tuple(_parameter(i, d, n, source) for i, d in enumerate(plist))
    names = [p.name for p in params]
    dup = sorted({x for x in names if names.count(x) > 1})
    if dup:
        raise _err(source, "parameter", f"expected unique names, found {dup[0]!r} twice")
    for kind in PARAM_KINDS:
        cover = [k for p in params if p.kind == kind for k in p.links]
        for link in range(n):
            c = cover.count(link)
            if c != 1:
                raise _err(source, "parameter", f"link {link + 1}'s {kind}: expected exactly one parameter, found {c}")
    if not any(p.free for p in params):
        raise _err(source, "parameter", "expected at least one fitted parameter (all are fixed)")

    tlist = data.get("target")
    if not isinstance(tlist, list) or not tlist:
        raise _err(source, "target", "expected an array of tables [[target]]")
    targets = tuple(_target(i, d, sets, motions, source) for i, d in enumerate(tlist))
    tn = [t.name for t in targets]
    dup = sorted({x for x in tn if tn.count(x) > 1})
    if dup:
        raise _err(source, "target", f"expected unique names, found {dup[0]!r} twice")
    return IdentifyProblem(
        name=str(robot.get("name", "robot")), g=g, N=N, N_exponent=Nexp, Ia=frozen_array(Ia),
        s_from_end=tuple(sfe), limits=limits, sets=sets, motions=motions, parameters=params,
        targets=targets, fit=fit, source=source, text_hash=text_hash,
    )


def load_problem(path: str | Path) -> IdentifyProblem:
    """Read and validate a target file (see the module docstring)."""
    import hashlib

    from semiquad import inputs

    p = Path(path)
    raw = inputs.read_bytes(p, limit=inputs.MAX_TARGETS_BYTES, what="target file", error=IdentifyError)
    data = inputs.loads_toml(raw, source=str(p), error=IdentifyError)
    return problem_from_dict(data, source=str(p), text_hash=hashlib.sha256(raw).hexdigest())
