"""Robot parameter files (TOML) for a planar serial chain pinned at its first, unactuated joint.

The file format (all lengths [m], masses [kg], inertias [kg m^2], gravity [m/s^2])::

    [robot]
    name = "SemiQuad"
    provenance = "where these numbers come from"
    g = 9.81              # gravity
    N = 50.0              # gear ratio
    N_exponent = 1        # motor term of eq. (27): Ia * N**N_exponent * dq^2 / 2 (2 = reflected inertia)

    [links]               # one entry per link, stance foot first; n = len(l)
    l  = [...]            # link lengths l_i
    s  = [...]            # COM distances s_i, measured as the thesis does (see `s_from_end`)
    s_from_end = [...]    # optional; true: COM at (l_i - s_i) from the link's first joint (eq. 26,
                          # links 1-2 of SemiQuad); false: at s_i. Default: the thesis's convention
                          # for n = 5, false for every link otherwise.
    m  = [...]            # masses m_i
    Iy = [...]            # link inertias about the COM, Iy_i

    [motors]
    Ia = [...]            # rotor inertias Ia_1..Ia_{n-1} of the actuated joints q_2..q_n

    [limits]              # optional, used by feasibility checks
    q_min = [...]; q_max = [...]   # joint ranges [rad], n entries
    dq_max = [...]                 # joint speed limits [rad/s], n entries
    tau_max = [...]                # torque limits [N m], n-1 entries (actuated joints)

:func:`load_params` validates every field before anything is computed and raises one
:class:`~semiquad.errors.ParameterError` naming the field and the file. Unknown sections and keys
are refused (the nearest valid name is suggested: a misspelt ``[limit]`` would otherwise drop every
limit check silently). Physical bounds (a value outside is refused, not clipped):

==========================  ====================================================================
file                        at most 1 MiB (:data:`semiquad.inputs.MAX_ROBOT_BYTES`), nesting <= 32
links n                     2 <= n <= 12 (:data:`MAX_LINKS`; the symbolic derivation grows fast)
l [m]                       0 < l <= 100
s [m]                       0 <= s <= l (the COM inside its link)
m [kg]                      0 < m <= 1e4
Iy [kg m^2]                 0 <= Iy <= m l^2 (radius of gyration sqrt(Iy/m) no larger than the link)
Ia [kg m^2]                 0 <= Ia <= 1, and the reflected Ia N^N_exponent <= 1e6
N [-], N_exponent [-]       0 < N <= 1e4, 0 <= N_exponent <= 3
g [m/s^2]                   0 < g <= 100
limits                      |q_min|, |q_max| <= 4 pi rad, 0 < dq_max <= 1e3 rad/s, 0 < tau_max <= 1e5 N m
==========================  ====================================================================
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad import inputs
from semiquad.errors import ParameterError

ASSETS = Path(__file__).resolve().parents[2] / "assets"
DEFAULT_ROBOT = ASSETS / "robots" / "semiquad.toml"

#: The thesis's COM convention for SemiQuad (eq. 26): links 1 and 2 (the stance leg, walked from the
#: foot up) have their COM at l - s from their first joint; links 3-5 at s.
THESIS_S_FROM_END = (True, True, False, False, False)

#: the most links a robot file may have
MAX_LINKS = 12
#: physical bounds (lower, upper) of the scalar fields, see the module docstring
MAX_LENGTH = 100.0  # [m]
MAX_MASS = 1e4  # [kg]
MAX_ROTOR_INERTIA = 1.0  # [kg m^2], Ia
MAX_REFLECTED_INERTIA = 1e6  # [kg m^2], Ia N^N_exponent
MAX_GEAR_RATIO = 1e4
MAX_N_EXPONENT = 3.0
MAX_GRAVITY = 100.0  # [m/s^2]
MAX_JOINT_ANGLE = 4 * math.pi  # [rad]
MAX_JOINT_SPEED = 1e3  # [rad/s]
MAX_TORQUE = 1e5  # [N m]

SECTIONS = {
    "robot": ("name", "provenance", "g", "N", "N_exponent"),
    "links": ("l", "s", "s_from_end", "m", "Iy"),
    "motors": ("Ia",),
    "limits": ("q_min", "q_max", "dq_max", "tau_max"),
}


def frozen_array(a: npt.ArrayLike) -> NDArray[np.float64]:
    a = np.array(a, dtype=float)
    a.setflags(write=False)
    return a


@dataclass(frozen=True)
class Limits:
    """Optional joint, speed and torque limits; ``None`` where the file gives none."""

    q_min: NDArray[np.float64] | None = None  # (n,) [rad]
    q_max: NDArray[np.float64] | None = None  # (n,) [rad]
    dq_max: NDArray[np.float64] | None = None  # (n,) [rad/s]
    tau_max: NDArray[np.float64] | None = None  # (n-1,) [N m]


@dataclass(frozen=True)
class RobotParams:
    """Validated parameters of an n-link planar chain (arrays are read-only).

    Attributes:
        l: link lengths, shape (n,) [m].
        s: COM distances as written in the file (thesis convention), shape (n,) [m].
        s_from_end: per link, whether the COM lies at ``l - s`` from the link's first joint.
        m: masses, shape (n,) [kg].
        Iy: link inertias about the COM, shape (n,) [kg m^2].
        Ia: rotor inertias of joints 2..n, shape (n-1,) [kg m^2].
        N: gear ratio [-]; N_exponent: exponent of N in the motor term of eq. (27).
        g: gravity [m/s^2].
    """

    name: str
    l: NDArray[np.float64]
    s: NDArray[np.float64]
    s_from_end: tuple[bool, ...]
    m: NDArray[np.float64]
    Iy: NDArray[np.float64]
    Ia: NDArray[np.float64]
    N: float
    N_exponent: float
    g: float
    provenance: str = ""
    limits: Limits = field(default_factory=Limits)
    source: str = "<memory>"

    @property
    def n(self) -> int:
        """Number of links (= degrees of freedom of the pinned chain)."""
        return int(self.l.shape[0])

    @property
    def com_distance(self) -> NDArray[np.float64]:
        """Distance c_i of each COM from its link's first joint in chain order, shape (n,) [m]."""
        c = np.where(np.array(self.s_from_end), self.l - self.s, self.s)
        return frozen_array(c)

    @property
    def rotor_inertia(self) -> NDArray[np.float64]:
        """Effective joint-space rotor inertia Ia_i * N**N_exponent, shape (n-1,) [kg m^2]."""
        return frozen_array(self.Ia * self.N**self.N_exponent)

    @property
    def total_mass(self) -> float:
        return float(np.sum(self.m))

    def vector(self) -> NDArray[np.float64]:
        """The flat parameter vector the compiled model takes: [l, c, m, Iy, Ia*N^k, g]."""
        return np.concatenate(
            [self.l, self.com_distance, self.m, self.Iy, self.rotor_inertia, [self.g]]
        )

    def to_dict(self) -> dict[str, Any]:
        """The parameters as the nested mapping a TOML file holds."""
        d: dict[str, Any] = {
            "robot": {
                "name": self.name,
                "provenance": self.provenance,
                "g": self.g,
                "N": self.N,
                "N_exponent": self.N_exponent,
            },
            "links": {
                "l": self.l.tolist(),
                "s": self.s.tolist(),
                "s_from_end": list(self.s_from_end),
                "m": self.m.tolist(),
                "Iy": self.Iy.tolist(),
            },
            "motors": {"Ia": self.Ia.tolist()},
        }
        lim = {k: getattr(self.limits, k) for k in ("q_min", "q_max", "dq_max", "tau_max")}
        lim = {k: v.tolist() for k, v in lim.items() if v is not None}
        if lim:
            d["limits"] = lim
        return d

    def content_hash(self) -> str:
        """SHA-256 of the physical parameters (not of the file's comments or provenance)."""
        h = hashlib.sha256(np.ascontiguousarray(self.vector()).tobytes())
        h.update(repr(self.s_from_end).encode())
        return h.hexdigest()


def _fail(source: str, fieldname: str, message: str) -> ParameterError:
    return ParameterError(f"{source}: field '{fieldname}': {message}")


def _number(tbl: Mapping[str, Any], section: str, key: str, source: str) -> float:
    name = f"{section}.{key}"
    if key not in tbl:
        raise _fail(source, name, "is missing (expected a number)")
    v = tbl[key]
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise _fail(source, name, f"expected a number, found {type(v).__name__} {v!r}")
    if not math.isfinite(v):
        raise _fail(source, name, f"expected a finite number, found {v!r}")
    return float(v)


def _array(
    tbl: Mapping[str, Any], section: str, key: str, length: int | None, source: str
) -> NDArray[np.float64]:
    name = f"{section}.{key}"
    if key not in tbl:
        raise _fail(source, name, "is missing (expected an array of numbers)")
    v = tbl[key]
    if not isinstance(v, list):
        raise _fail(source, name, f"expected an array of numbers, found {type(v).__name__} {v!r}")
    for i, x in enumerate(v):
        if isinstance(x, bool) or not isinstance(x, (int, float)):
            raise _fail(source, f"{name}[{i}]", f"expected a number, found {x!r}")
        if not math.isfinite(x):
            raise _fail(source, f"{name}[{i}]", f"expected a finite number, found {x!r}")
    if length is not None and len(v) != length:
        raise _fail(source, name, f"expected {length} entries, found {len(v)}")
    return np.array(v, dtype=float)


def _check(cond: NDArray[np.bool_], source: str, name: str, values: NDArray[np.float64], rule: str):
    bad = np.flatnonzero(~cond)
    if bad.size:
        i = int(bad[0])
        raise _fail(source, f"{name}[{i}]", f"expected {rule}, found {float(values[i])!r}")


def params_from_dict(data: Mapping[str, Any], source: str = "<memory>") -> RobotParams:
    """Validate a parsed parameter mapping and build :class:`RobotParams`.

    Raises:
        ParameterError: naming the first field at fault and ``source``.
    """
    if not isinstance(data, Mapping):
        raise ParameterError(f"{source}: expected a table of sections, found {type(data).__name__}")
    inputs.walk(data, source=source, error=ParameterError)  # a dict from code or an import: text, depth, finite
    for key in data:
        if key not in SECTIONS:
            raise _fail(source, key, inputs.unknown_key_message(key, SECTIONS, "section"))
    for section in ("robot", "links", "motors"):
        if not isinstance(data.get(section), dict):
            raise _fail(source, section, "is missing (expected a table [" + section + "])")
    for section, keys in SECTIONS.items():
        for key in data[section] if isinstance(data.get(section), dict) else ():
            if key not in keys:
                raise _fail(source, f"{section}.{key}", inputs.unknown_key_message(key, keys))
    robot, links, motors = data["robot"], data["links"], data["motors"]
    l = _array(links, "links", "l", None, source)
    n = l.shape[0]
    if n < 2:
        raise _fail(source, "links.l", f"expected at least 2 links, found {n}")
    if n > MAX_LINKS:
        raise _fail(source, "links.l", f"expected at most {MAX_LINKS} links, found {n} (the symbolic model of "
                                       "a longer chain takes minutes to derive)")
    s = _array(links, "links", "s", n, source)
    m = _array(links, "links", "m", n, source)
    Iy = _array(links, "links", "Iy", n, source)
    Ia = _array(motors, "motors", "Ia", n - 1, source)
    if "s_from_end" in links:
        sfe = links["s_from_end"]
        if not isinstance(sfe, list) or not all(isinstance(x, bool) for x in sfe):
            raise _fail(source, "links.s_from_end", f"expected an array of booleans, found {sfe!r}")
        if len(sfe) != n:
            raise _fail(source, "links.s_from_end", f"expected {n} entries, found {len(sfe)}")
        s_from_end = tuple(sfe)
    else:
        s_from_end = THESIS_S_FROM_END if n == 5 else (False,) * n
    g = _number(robot, "robot", "g", source)
    N = _number(robot, "robot", "N", source)
    N_exponent = _number(robot, "robot", "N_exponent", source)
    _check(l > 0, source, "links.l", l, "a length > 0")
    _check(l <= MAX_LENGTH, source, "links.l", l, f"a length <= {MAX_LENGTH:g} m")
    _check(m > 0, source, "links.m", m, "a mass > 0")
    _check(m <= MAX_MASS, source, "links.m", m, f"a mass <= {MAX_MASS:g} kg")
    _check(Iy >= 0, source, "links.Iy", Iy, "an inertia >= 0")
    _check(Iy <= m * l**2, source, "links.Iy", Iy,
           "Iy <= m l^2 (a radius of gyration sqrt(Iy/m) no larger than the link; here at most "
           + ", ".join(f"{v:.4g}" for v in m * l**2) + " kg m^2)")
    _check(Ia >= 0, source, "motors.Ia", Ia, "an inertia >= 0")
    _check(Ia <= MAX_ROTOR_INERTIA, source, "motors.Ia", Ia, f"a rotor inertia <= {MAX_ROTOR_INERTIA:g} kg m^2")
    _check((s >= 0) & (s <= l), source, "links.s", s, "0 <= s <= l (the COM inside its link)")
    if N <= 0:
        raise _fail(source, "robot.N", f"expected a gear ratio > 0, found {N!r}")
    if N > MAX_GEAR_RATIO:
        raise _fail(source, "robot.N", f"expected a gear ratio <= {MAX_GEAR_RATIO:g}, found {N!r}")
    if not 0 <= N_exponent <= MAX_N_EXPONENT:
        raise _fail(source, "robot.N_exponent",
                    f"expected 0 <= N_exponent <= {MAX_N_EXPONENT:g} (1: eq. 27 as printed, 2: reflected "
                    f"inertia), found {N_exponent!r}")
    reflected = Ia * N**N_exponent
    _check(reflected <= MAX_REFLECTED_INERTIA, source, "motors.Ia", Ia,
           f"a reflected inertia Ia N^N_exponent <= {MAX_REFLECTED_INERTIA:g} kg m^2")
    # the last joint turns the last link only: with its COM on that joint, no inertia of its own and
    # no rotor, nothing moves with it and the mass matrix is singular at every configuration (every
    # other joint moves a mass at least a link length away, as every l > 0 and m > 0)
    c_last = l[-1] - s[-1] if s_from_end[-1] else s[-1]
    last = Iy[-1] + m[-1] * c_last**2 + reflected[-1]
    if not last > 1e-12 * float(np.sum(m)) * float(np.sum(l)) ** 2:
        raise _fail(source, "links", f"link {n} (the last): expected it to add inertia to the mass matrix (a COM "
                                     "off its joint, Iy > 0 or a rotor Ia > 0), found its COM on the joint "
                                     f"(c = {c_last:.3g} m), Iy = {Iy[-1]:.3g} and Ia = {Ia[-1]:.3g}: the mass "
                                     "matrix would be singular")
    if not 0 < g <= MAX_GRAVITY:
        raise _fail(source, "robot.g", f"expected gravity 0 < g <= {MAX_GRAVITY:g} m/s^2 (the reduced dynamics "
                                       f"need gravity to move), found {g!r}")
    name = robot.get("name", "robot")
    provenance = robot.get("provenance", "")
    if not isinstance(name, str):
        raise _fail(source, "robot.name", f"expected a string, found {name!r}")
    if not isinstance(provenance, str):
        raise _fail(source, "robot.provenance", f"expected a string, found {provenance!r}")

    limits = Limits()
    if "limits" in data:
        lt = data["limits"]
        if not isinstance(lt, dict):
            raise _fail(source, "limits", f"expected a table, found {lt!r}")
        sizes = {"q_min": n, "q_max": n, "dq_max": n, "tau_max": n - 1}
        unknown = sorted(set(lt) - set(sizes))
        if unknown:
            raise _fail(source, f"limits.{unknown[0]}", inputs.unknown_key_message(unknown[0], sizes))
        vals = {k: frozen_array(_array(lt, "limits", k, sz, source)) for k, sz in sizes.items() if k in lt}
        for k, top, unit in (("dq_max", MAX_JOINT_SPEED, "rad/s"), ("tau_max", MAX_TORQUE, "N m")):
            if k in vals:
                _check(vals[k] > 0, source, f"limits.{k}", vals[k], "a limit > 0")
                _check(vals[k] <= top, source, f"limits.{k}", vals[k], f"a limit <= {top:g} {unit}")
        for k in ("q_min", "q_max"):
            if k in vals:
                _check(np.abs(vals[k]) <= MAX_JOINT_ANGLE, source, f"limits.{k}", vals[k],
                       f"an angle within +-{MAX_JOINT_ANGLE:.4g} rad (4 pi)")
        if "q_min" in vals and "q_max" in vals:
            _check(vals["q_min"] < vals["q_max"], source, "limits.q_min", vals["q_min"], "q_min < q_max")
        limits = Limits(**vals)

    return RobotParams(
        name=name,
        l=frozen_array(l),
        s=frozen_array(s),
        s_from_end=s_from_end,
        m=frozen_array(m),
        Iy=frozen_array(Iy),
        Ia=frozen_array(Ia),
        N=N,
        N_exponent=N_exponent,
        g=g,
        provenance=provenance,
        limits=limits,
        source=source,
    )


def load_params(path: str | Path | None = None) -> RobotParams:
    """Load and validate a robot parameter file; ``None`` loads the shipped SemiQuad default.

    Raises:
        ParameterError: the file is missing, not TOML, or a field is missing or invalid.
    """
    p = Path(path) if path is not None else DEFAULT_ROBOT
    raw = inputs.read_bytes(p, limit=inputs.MAX_ROBOT_BYTES, what="robot file", error=ParameterError)
    data = inputs.loads_toml(raw, source=str(p), error=ParameterError)
    return params_from_dict(data, source=str(p))


def dumps_params(params: RobotParams, header: str = "") -> str:
    """Serialise parameters as TOML (comment lines of ``header`` first)."""
    import tomli_w

    lines = "".join(f"# {h}\n" if h else "#\n" for h in header.splitlines())
    return lines + tomli_w.dumps(params.to_dict())
