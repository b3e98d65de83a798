"""Virtual holonomic constraints q = Phi(theta) (thesis sections 1.2 and 4.2).

General form, eqs. (10)-(11): every coordinate is a polynomial in the phase variable theta,
q_i = Phi_i(theta), dq_i = Phi_i'(theta) dtheta. The thesis's choice theta = q1 (section 4.1) is the
special case Phi_1(theta) = theta. Coefficients are stored highest power first (numpy.polyval order),
shape (n, order + 1), angles in [rad].

The linear constraints of eq. (36) come from an initial configuration (theta0, phi0) and a midpoint
configuration (thetap, phip): phi_i(theta) = K_i (theta - thetap) + phip_i with
K_i = (phi0_i - phip_i) / (theta0 - thetap), exactly the thesis's procedure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Literal, overload

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import ConstraintError


def _finite_vector(x, name: str, length: int | None = None) -> NDArray[np.float64]:
    a = np.asarray(x, dtype=float)
    if a.ndim != 1:
        raise ConstraintError(f"{name}: expected a vector, found shape {a.shape}")
    if length is not None and a.shape[0] != length:
        raise ConstraintError(f"{name}: expected {length} values, found {a.shape[0]}")
    if not np.all(np.isfinite(a)):
        raise ConstraintError(f"{name}: expected finite values, found {a.tolist()}")
    return a


def _finite_scalar(x, name: str) -> float:
    try:
        v = float(x)
    except (TypeError, ValueError):
        raise ConstraintError(f"{name}: expected a number, found {x!r}") from None
    if not math.isfinite(v):
        raise ConstraintError(f"{name}: expected a finite number, found {v!r}")
    return v


@dataclass(frozen=True, eq=False)
class ConstraintSet:
    """One set of constraints q = Phi(theta).

    Attributes:
        coeffs: polynomial coefficients, shape (n, order + 1), highest power first (read-only).
        phase: ``"q1"`` when Phi_1(theta) = theta (theta is the stance ankle angle), else ``"general"``.
        definition: how the set was built: ``{"kind": "linear", "theta0", "phi0", "thetap", "phip"}``
            or ``{"kind": "polynomial"}``; kept for files and the studio's sliders.
        name: a label (``"C1"``).
    """

    coeffs: NDArray[np.float64]
    phase: Literal["q1", "general"] = "q1"
    definition: Any = None
    name: str = ""
    _d1: NDArray[np.float64] = field(init=False, repr=False)  # Phi' coefficients, set by __post_init__
    _d2: NDArray[np.float64] = field(init=False, repr=False)  # Phi''

    def __post_init__(self):
        c = np.array(self.coeffs, dtype=float)
        if c.ndim != 2 or c.shape[0] < 2 or c.shape[1] < 1:
            raise ConstraintError(f"coeffs: expected shape (n >= 2, order + 1), found {c.shape}")
        if not np.all(np.isfinite(c)):
            raise ConstraintError("coeffs: expected finite values")
        if self.phase not in ("q1", "general"):
            raise ConstraintError(f"phase: expected 'q1' or 'general', found {self.phase!r}")
        if self.phase == "q1":
            ident = np.zeros(c.shape[1])
            if c.shape[1] >= 2:
                ident[-2] = 1.0
            if c.shape[1] < 2 or float(np.max(np.abs(c[0] - ident))) > 1e-14:
                raise ConstraintError("phase 'q1' requires Phi_1(theta) = theta (row 0 = [..., 0, 1, 0])")
        c.setflags(write=False)
        object.__setattr__(self, "coeffs", c)
        d1 = _derivative(c)
        object.__setattr__(self, "_d1", d1)
        object.__setattr__(self, "_d2", _derivative(d1))

    @property
    def n(self) -> int:
        return int(self.coeffs.shape[0])

    @property
    def order(self) -> int:
        return int(self.coeffs.shape[1] - 1)

    def q(self, theta: npt.ArrayLike) -> NDArray[np.float64]:
        """Phi(theta), shape (..., n) [rad]."""
        return _polyval(self.coeffs, theta)

    def dq_dtheta(self, theta: npt.ArrayLike) -> NDArray[np.float64]:
        """Phi'(theta), shape (..., n)."""
        return _polyval(self._d1, theta)

    def d2q_dtheta2(self, theta: npt.ArrayLike) -> NDArray[np.float64]:
        """Phi''(theta), shape (..., n)."""
        return _polyval(self._d2, theta)

    @overload
    def state(
        self, theta: npt.ArrayLike, dtheta: npt.ArrayLike, ddtheta: None = None
    ) -> tuple[NDArray[np.float64], NDArray[np.float64]]: ...
    @overload
    def state(
        self, theta: npt.ArrayLike, dtheta: npt.ArrayLike, ddtheta: npt.ArrayLike
    ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]: ...
    def state(
        self, theta: npt.ArrayLike, dtheta: npt.ArrayLike, ddtheta: npt.ArrayLike | None = None
    ) -> tuple[NDArray[np.float64], ...]:
        """(q, dq, ddq) on the constraint manifold, eq. (11); ddq needs ddtheta."""
        theta = np.asarray(theta, dtype=float)
        dtheta = np.asarray(dtheta, dtype=float)[..., None]
        d1 = self.dq_dtheta(theta)
        q = self.q(theta)
        dq = d1 * dtheta
        if ddtheta is None:
            return q, dq
        ddq = d1 * np.asarray(ddtheta, dtype=float)[..., None] + self.d2q_dtheta2(theta) * dtheta**2
        return q, dq, ddq

    def __eq__(self, other: object) -> bool:
        """Equal by content: coefficients, phase, definition and name."""
        if not isinstance(other, ConstraintSet):
            return NotImplemented
        return (
            self.phase == other.phase
            and self.name == other.name
            and self.definition == other.definition
            and self.coeffs.shape == other.coeffs.shape
            and bool(np.array_equal(self.coeffs, other.coeffs))
        )

    def __hash__(self) -> int:
        return hash((self.phase, self.name, self.coeffs.shape, self.coeffs.tobytes()))

    def with_name(self, name: str) -> ConstraintSet:
        return ConstraintSet(self.coeffs, self.phase, self.definition, name)

    def __repr__(self) -> str:
        kind = (self.definition or {}).get("kind", "polynomial")
        return f"ConstraintSet({self.name!r}, n={self.n}, order={self.order}, {kind})"


def _derivative(c: NDArray[np.float64]) -> NDArray[np.float64]:
    """Coefficients of the derivative of every row of c (highest power first), shape (n, max(1, m - 1));
    a constant row gives [0] (as ``np.polyder`` row by row, padded)."""
    m = c.shape[1]
    if m < 2:
        return np.zeros((c.shape[0], 1))
    return c[:, :-1] * np.arange(m - 1, 0, -1, dtype=float)


def _polyval(c: NDArray[np.float64], theta) -> NDArray[np.float64]:
    """Every row of c (highest power first) at theta, shape theta.shape + (rows,), by Horner."""
    t = np.asarray(theta, dtype=float)
    if c.shape[1] == 1:
        out = np.empty(t.shape + (c.shape[0],))
        out[...] = c[:, 0]
        return out
    tt = t[..., None]
    out = c[:, 0] * tt + c[:, 1]
    for k in range(2, c.shape[1]):
        out = out * tt + c[:, k]
    return out


def linear_constraints(
    theta0: float, phi0: npt.ArrayLike, thetap: float, phip: npt.ArrayLike, *, name: str = ""
) -> ConstraintSet:
    """Eq. (36) from the initial (theta0, phi0) and midpoint (thetap, phip) configurations.

    ``phi0`` and ``phip`` hold q2..qn (n-1 values each); theta = q1.

    Raises:
        ConstraintError: theta0 == thetap, lengths differ, or a value is not finite.
    """
    theta0 = _finite_scalar(theta0, "theta0")
    thetap = _finite_scalar(thetap, "thetap")
    phi0 = _finite_vector(phi0, "phi0")
    phip = _finite_vector(phip, "phip", phi0.shape[0])
    if phi0.shape[0] < 1:
        raise ConstraintError("phi0: expected at least one actuated joint")
    if theta0 == thetap:
        raise ConstraintError(f"theta0 and thetap must differ (both are {theta0}): the line is undefined")
    K = (phi0 - phip) / (theta0 - thetap)
    PQ = np.column_stack([K, phip - K * thetap])
    coeffs = np.vstack([[1.0, 0.0], PQ])
    definition = {
        "kind": "linear",
        "theta0": theta0,
        "phi0": phi0.tolist(),
        "thetap": thetap,
        "phip": phip.tolist(),
    }
    return ConstraintSet(coeffs, "q1", definition, name)


def polynomial_constraints(
    coeffs: npt.ArrayLike, *, phase: Literal["q1", "general"] = "q1", name: str = ""
) -> ConstraintSet:
    """Polynomial constraints of any order, highest power first.

    With ``phase="q1"`` give the n-1 rows of q2..qn (theta = q1 is prepended); with
    ``phase="general"`` give all n rows of eq. (10).
    """
    c = np.atleast_2d(np.asarray(coeffs, dtype=float))
    if phase == "q1":
        ident = np.zeros(max(c.shape[1], 2))
        ident[-2] = 1.0
        if c.shape[1] < 2:
            c = np.column_stack([np.zeros(c.shape[0]), c])
        c = np.vstack([ident, c])
    return ConstraintSet(c, phase, {"kind": "polynomial"}, name)


def _compose_affine(row: NDArray[np.float64], a: float, b: float) -> NDArray[np.float64]:
    """Coefficients of p(a x + b) for p given highest power first (same length)."""
    deg = len(row) - 1
    out = np.zeros(deg + 1)  # lowest power first while accumulating
    power = np.array([1.0])  # (a x + b)^k, lowest power first
    for k in range(deg + 1):
        out[: len(power)] += row[deg - k] * power
        power = np.convolve(power, [b, a])
    return out[::-1]


def mirror(cs: ConstraintSet, *, name: str | None = None) -> ConstraintSet:
    """Reflection about the vertical axis (section 4.2.3): every absolute angle a -> pi - a.

    In coordinates q1 -> pi - q1 and q_i -> -q_i (i >= 2); the stance becomes the other foot. With
    theta' = pi - theta the mirrored set is Phi'_1(theta') = pi - Phi_1(pi - theta'),
    Phi'_i(theta') = -Phi_i(pi - theta'). The phase stays q1 when it was.

    Use the mirrored set with :func:`hind_step_robot`'s model.
    """
    c = -np.array([_compose_affine(r, -1.0, math.pi) for r in cs.coeffs])
    c[0, -1] += math.pi
    if cs.phase == "q1":  # clean the identity row of round-off
        c[0] = 0.0
        c[0, -2] = 1.0
    d = cs.definition
    if d and d.get("kind") == "linear":
        d = {
            "kind": "linear",
            "theta0": math.pi - d["theta0"],
            "phi0": [-v for v in d["phi0"]],
            "thetap": math.pi - d["thetap"],
            "phip": [-v for v in d["phip"]],
            "mirrored": True,
        }
    return ConstraintSet(c, cs.phase, d, cs.name + "m" if name is None else name)


def mirror_configuration(q: npt.ArrayLike) -> NDArray[np.float64]:
    """q -> [pi - q1, -q2, ..., -qn] (also its own inverse)."""
    q = np.array(q, dtype=float)
    q[..., 0] = np.pi - q[..., 0]
    q[..., 1:] = -q[..., 1:]
    return q
