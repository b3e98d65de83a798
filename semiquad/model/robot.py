"""The pinned n-link model of the single support phase (thesis section 2.3.1).

Equations of motion, eq. (4): M(q) ddq + C(q, dq) dq + G(q) = B u, with B = [0; I_{n-1}] (the first
joint, the stance ankle, is unactuated). Coordinates q [rad], shape (..., n); every method accepts a
single state or a batch and broadcasts over the leading axes. Positions are in the sagittal plane,
x forward and y up, with the stance foot at the origin [m].
"""

from __future__ import annotations

import math
from functools import cached_property
from pathlib import Path
from typing import NamedTuple

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray

from semiquad.errors import ModelError
from semiquad.model.codegen import load_model_module
from semiquad.model.compiled import CompiledModel, load_compiled
from semiquad.model.params import RobotParams, load_params


def as_state(x: npt.ArrayLike, n: int, name: str) -> NDArray[np.float64]:
    """``x`` as a float array of shape (..., n); raises ModelError naming ``name`` otherwise."""
    a = np.asarray(x, dtype=float)
    if a.ndim == 0 or a.shape[-1] != n:
        raise ModelError(f"{name}: expected shape (..., {n}), found {a.shape}")
    if a.ndim == 1 and math.isfinite(sum(a.tolist())):  # one state: a finite sum has finite terms
        return a
    if not np.all(np.isfinite(a)):
        raise ModelError(f"{name}: expected finite values, found {a[~np.isfinite(a)][:3]}")
    return a


class GeneratedCalls:
    """Calls a generated function, the one-state variant (``name_1``, plain floats) for 1-D inputs.

    ODE right-hand sides evaluate one state at a time; the float variant is several times faster there.
    """

    def __init__(self, gen, p: NDArray[np.float64]):
        self._gen = gen
        self._p = p
        self._pl = p.tolist()

    def __call__(self, name: str, *arrays: NDArray[np.float64]) -> NDArray[np.float64]:
        if all(a.ndim == 1 for a in arrays):
            r = getattr(self._gen, name + "_1")(*(a.tolist() for a in arrays), self._pl)
            return np.asarray(r)
        return getattr(self._gen, name)(*arrays, self._p)


class DynamicsTerms(NamedTuple):
    """M (..., n, n) [kg m^2], c = C(q, dq) dq (..., n) [N m] and G (..., n) [N m] of eq. (4)."""

    M: NDArray[np.float64]
    c: NDArray[np.float64]
    G: NDArray[np.float64]


class CurveTerms(NamedTuple):
    """What a motion profile needs at points q = Phi(theta) of a constraint set, each (..., n) or (..., 2):
    alpha, beta, gamma of eqs. (12)-(13); the swing foot [m] and its rate J_f Phi' [m/rad]; the total
    COM [m]; the linear momentum's J_m Phi' [kg m/rad] and J_m Phi'' + (dJ_m/dt)(Phi, Phi') Phi'
    [kg m/rad^2], J_m = sum_k m_k J_k. On the motion the swing foot moves at J_f Phi' dtheta and the
    stance force (eq. 8) is J_m Phi' ddtheta + (J_m Phi'' + dJ_m/dt Phi') dtheta^2 + m g e_y."""

    alpha: NDArray[np.float64]
    beta: NDArray[np.float64]
    gamma: NDArray[np.float64]
    foot: NDArray[np.float64]
    foot_rate: NDArray[np.float64]
    com: NDArray[np.float64]
    momentum_rate: NDArray[np.float64]
    momentum_curvature: NDArray[np.float64]


class Robot:
    """A planar serial chain pinned at its first, unactuated joint.

    Build with :meth:`Robot.load` (a TOML file, ``None`` for the shipped SemiQuad) or from
    :class:`~semiquad.model.params.RobotParams`. With ``compiled=True`` (default) one-state calls of
    :meth:`dynamics_terms` and :meth:`forward_dynamics` run the machine code of
    :mod:`semiquad.model.compiled` (built on first use; the numpy code where no C compiler exists).
    """

    def __init__(self, params: RobotParams, *, compiled: bool = True):
        self.params = params
        self.n = params.n
        self._p = params.vector()
        self._p.setflags(write=False)
        self._p_ptr = CompiledModel.pointer(self._p)  # the compiled calls read p here; self._p keeps it alive
        self._gen = load_model_module("pinned", self.n)
        self._call = GeneratedCalls(self._gen, self._p)
        self._want_compiled = compiled
        self._lib: CompiledModel | None | bool = False  # False: not looked up yet

    @property
    def compiled(self) -> CompiledModel | None:
        """The compiled model used for one-state calls, or None (numpy code)."""
        if self._lib is False:
            self._lib = load_compiled("pinned", self.n) if self._want_compiled else None
        return self._lib  # type: ignore[return-value]

    @classmethod
    def load(cls, path: str | Path | None = None) -> Robot:
        """Load and validate a robot file (``None``: ``assets/robots/semiquad.toml``)."""
        return cls(load_params(path))

    @classmethod
    def from_urdf(cls, path: str | Path, **kwargs) -> Robot:
        """A URDF planar chain (:func:`semiquad.model.urdf_import.read_urdf`; keyword arguments
        ``passive``, ``tip_link``, ``tip_length`` as there). Raises UrdfError naming the joint/link."""
        from semiquad.model.urdf_import import read_urdf

        return cls(read_urdf(path, **kwargs).params)

    def __repr__(self) -> str:
        return f"Robot({self.params.name!r}, n={self.n}, source={self.params.source!r})"

    # --- dynamics, eq. (4) -------------------------------------------------------------------------

    @cached_property
    def B(self) -> NDArray[np.float64]:
        """Input matrix [0; I_{n-1}], shape (n, n-1)."""
        B = np.vstack([np.zeros((1, self.n - 1)), np.eye(self.n - 1)])
        B.setflags(write=False)
        return B

    def _q(self, q):
        return as_state(q, self.n, "q")

    def mass_matrix(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """M(q), shape (..., n, n) [kg m^2]; symmetric positive definite."""
        return self._call("mass_matrix", self._q(q))

    def coriolis(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """C(q, dq) of eq. (6), shape (..., n, n); ``C @ dq`` is the velocity term."""
        return self._call("coriolis", self._q(q), as_state(dq, self.n, "dq"))

    def coriolis_times_dq(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """C(q, dq) dq, shape (..., n) [N m]."""
        return self._call("coriolis_times_dq", self._q(q), as_state(dq, self.n, "dq"))

    def gravity(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """G(q) = dV/dq, shape (..., n) [N m]."""
        return self._call("gravity", self._q(q))

    def mass_matrix_derivative(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """dM/dq_k, shape (..., n, n, n), index [k, i, j]."""
        return self._call("mass_matrix_derivative", self._q(q))

    def gravity_jacobian(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """dG/dq, shape (..., n, n)."""
        return self._call("gravity_jacobian", self._q(q))

    def dynamics_terms(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> DynamicsTerms:
        """M, C dq (closed form) and G of eq. (4) from one fused function; shapes in DynamicsTerms.

        One state (1-D q, dq) runs the compiled code when available, batches the numpy code.
        """
        q = self._q(q)
        dq = as_state(dq, self.n, "dq")
        n = self.n
        lib = self.compiled if q.ndim == 1 and dq.ndim == 1 else None
        flat = lib.terms(q, dq, self._p_ptr) if lib is not None else self._call("dynamics_terms", q, dq)
        b = flat.shape[:-1]
        return DynamicsTerms(flat[..., : n * n].reshape(b + (n, n)), flat[..., n * n : n * n + n],
                             flat[..., n * n + n :])

    def reduced_terms(self, q: npt.ArrayLike, d1: npt.ArrayLike, d2: npt.ArrayLike
                      ) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.float64]]:
        """alpha = M(q) d1, beta = M(q) d2 + C(q, d1) d1 and gamma = G(q) of eqs. (12)-(13), each of
        shape (..., n), with q = Phi(theta), d1 = Phi', d2 = Phi'' of a constraint set (each (..., n)).

        A batch runs the compiled code in one call when available, else the numpy code (same
        expressions)."""
        q = self._q(q)
        d1 = as_state(d1, self.n, "d1")
        d2 = as_state(d2, self.n, "d2")
        lib = self.compiled if q.ndim >= 1 and q.shape == d1.shape == d2.shape and q.size else None
        if lib is not None:
            n = self.n
            out = lib.reduced_terms(q.reshape(-1, n), d1.reshape(-1, n), d2.reshape(-1, n), self._p_ptr)
            out = out.reshape(q.shape[:-1] + (3, n))
            return out[..., 0, :], out[..., 1, :], out[..., 2, :]
        M = self.mass_matrix(q)
        alpha = np.einsum("...ij,...j->...i", M, d1)
        beta = np.einsum("...ij,...j->...i", M, d2) + self.coriolis_times_dq(q, d1)
        return alpha, beta, self.gravity(q)

    def curve_terms(self, q: npt.ArrayLike, d1: npt.ArrayLike, d2: npt.ArrayLike) -> CurveTerms:
        """The :class:`CurveTerms` at q = Phi(theta), d1 = Phi', d2 = Phi'' of a constraint set (each
        (..., n)): eqs. (12)-(13) and the kinematics a motion profile needs, from two fused functions.

        A batch runs the compiled code in one call when available, else the numpy code (same
        expressions)."""
        q = self._q(q)
        d1 = as_state(d1, self.n, "d1")
        d2 = as_state(d2, self.n, "d2")
        n = self.n
        lib = self.compiled if q.ndim >= 1 and q.shape == d1.shape == d2.shape and q.size else None
        if lib is not None:
            out = lib.curve_terms(q.reshape(-1, n), d1.reshape(-1, n), d2.reshape(-1, n), self._p_ptr)
            out = out.reshape(q.shape[:-1] + (3 * n + 10,))
            r = 3 * n
            return CurveTerms(out[..., :n], out[..., n:2 * n], out[..., 2 * n:r], out[..., r:r + 2],
                              out[..., r + 2:r + 4], out[..., r + 4:r + 6], out[..., r + 6:r + 8], out[..., r + 8:])
        flat = self._call("dynamics_terms", q, d1)  # M, C(q, d1) d1, G
        M = flat[..., : n * n].reshape(flat.shape[:-1] + (n, n))
        c, G = flat[..., n * n : n * n + n], flat[..., n * n + n :]
        kin = self._call("curve_kinematics", q, d1)
        Jf = kin[..., 2 : 2 + 2 * n].reshape(kin.shape[:-1] + (2, n))
        Jm = kin[..., 4 + 2 * n : 4 + 4 * n].reshape(kin.shape[:-1] + (2, n))
        mv = lambda A, x: np.einsum("...ij,...j->...i", A, x)  # noqa: E731
        return CurveTerms(mv(M, d1), mv(M, d2) + c, G, kin[..., :2], mv(Jf, d1), kin[..., 2 + 2 * n : 4 + 2 * n],
                          mv(Jm, d1), mv(Jm, d2) + kin[..., 4 + 4 * n :])

    def forward_dynamics(
        self, q: npt.ArrayLike, dq: npt.ArrayLike, u: npt.ArrayLike | None = None
    ) -> NDArray[np.float64]:
        """ddq = M^-1 (B u - C dq - G), shape (..., n) [rad/s^2]; ``u`` (..., n-1) [N m], None = 0."""
        q = self._q(q)
        dq = as_state(dq, self.n, "dq")
        if u is not None:
            u = as_state(u, self.n - 1, "u")
        if q.ndim == 1 and dq.ndim == 1 and (u is None or u.ndim == 1) and self.compiled is not None:
            ddq = self.compiled.solve(q, dq, u, self._p_ptr)
            if ddq is not None:
                return ddq
        rhs = -self.coriolis_times_dq(q, dq) - self.gravity(q)
        if u is not None:
            rhs = rhs + np.einsum("ij,...j->...i", self.B, u)
        return np.linalg.solve(self.mass_matrix(q), rhs[..., None])[..., 0]

    def inverse_dynamics(
        self, q: npt.ArrayLike, dq: npt.ArrayLike, ddq: npt.ArrayLike
    ) -> NDArray[np.float64]:
        """Generalized forces M ddq + C dq + G, shape (..., n); entry 0 is zero on a feasible motion."""
        ddq = as_state(ddq, self.n, "ddq")
        return (
            np.einsum("...ij,...j->...i", self.mass_matrix(q), ddq)
            + self.coriolis_times_dq(q, dq)
            + self.gravity(q)
        )

    # --- energy ------------------------------------------------------------------------------------

    def kinetic_energy(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """K of eq. (27), shape (...) [J]."""
        return self._call("kinetic_energy", self._q(q), as_state(dq, self.n, "dq"))

    def potential_energy(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """V of eq. (28), shape (...) [J]; zero with every COM at the stance foot's height."""
        return self._call("potential_energy", self._q(q))

    def energy(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """K + V, shape (...) [J]."""
        return self.kinetic_energy(q, dq) + self.potential_energy(q)

    # --- kinematics --------------------------------------------------------------------------------

    def joint_positions(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """The n+1 joint points from the stance foot (origin) to the swing foot, shape (..., n+1, 2)."""
        return self._call("joint_positions", self._q(q))

    def joint_jacobians(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """d(joint point)/dq, shape (..., n+1, 2, n)."""
        return self._call("joint_jacobians", self._q(q))

    def joint_jacobian_dot_dq(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """(d/dt J_i) dq of the joint points, shape (..., n+1, 2) [m/s^2]."""
        return self._call("joint_jacobian_dot_dq", self._q(q), as_state(dq, self.n, "dq"))

    def joint_velocities_cartesian(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """Velocities of the joint points, shape (..., n+1, 2) [m/s]."""
        return np.einsum("...kij,...j->...ki", self.joint_jacobians(q), as_state(dq, self.n, "dq"))

    def swing_foot(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """Swing foot position (the chain's end), shape (..., 2) [m]."""
        return self.joint_positions(q)[..., -1, :]

    def swing_foot_velocity(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """Swing foot velocity, shape (..., 2) [m/s]."""
        J = self.joint_jacobians(q)[..., -1, :, :]
        return np.einsum("...ij,...j->...i", J, as_state(dq, self.n, "dq"))

    def link_coms(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """Link centres of mass (eq. 26), shape (..., n, 2) [m]."""
        return self._call("link_com_positions", self._q(q))

    def link_com_jacobians(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """d(link COM)/dq, shape (..., n, 2, n)."""
        return self._call("link_com_jacobians", self._q(q))

    def link_com_jacobian_dot_dq(self, q: npt.ArrayLike, dq: npt.ArrayLike) -> NDArray[np.float64]:
        """(dJ/dt) dq of the link centres of mass, shape (..., n, 2) [m/s^2]."""
        return self._call("link_com_jacobian_dot_dq", self._q(q), as_state(dq, self.n, "dq"))

    def com(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """Total centre of mass, shape (..., 2) [m]."""
        m = self.params.m
        return np.einsum("k,...ki->...i", m, self.link_coms(q)) / m.sum()

    def com_jacobian(self, q: npt.ArrayLike) -> NDArray[np.float64]:
        """d(total COM)/dq, shape (..., 2, n)."""
        m = self.params.m
        return np.einsum("k,...kij->...ij", m, self.link_com_jacobians(q)) / m.sum()

    # --- contact -----------------------------------------------------------------------------------

    def stance_force(
        self, q: npt.ArrayLike, dq: npt.ArrayLike, ddq: npt.ArrayLike
    ) -> NDArray[np.float64]:
        """Ground reaction on the stance foot [Fx, Fy], shape (..., 2) [N].

        With the foot pinned (eq. 8) the reaction equals the rate of the total linear momentum plus
        the weight: F = sum_k m_k (J_k ddq + dJ_k/dt dq) + m g [0, 1].
        """
        q = self._q(q)
        dq = as_state(dq, self.n, "dq")
        ddq = as_state(ddq, self.n, "ddq")
        m = self.params.m
        acc = np.einsum("...kij,...j->...ki", self.link_com_jacobians(q), ddq)
        acc = acc + self._call("link_com_jacobian_dot_dq", q, dq)
        F = np.einsum("k,...ki->...i", m, acc)
        F[..., 1] += m.sum() * self.params.g
        return F

    @staticmethod
    def friction_ratio(F: npt.ArrayLike) -> NDArray[np.float64]:
        """|Fx| / Fy of a reaction force, shape (...); +inf where Fy <= 0 (no contact)."""
        F = np.asarray(F, dtype=float)
        Fy = F[..., 1]
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(Fy > 0, np.abs(F[..., 0]) / np.where(Fy > 0, Fy, 1.0), np.inf)

    # --- export ------------------------------------------------------------------------------------

    def to_mjcf(self) -> str:
        """MJCF of the planar chain (hinges about the sagittal normal, rotor inertia as armature)."""
        from semiquad.model.export import to_mjcf

        return to_mjcf(self.params)

    def to_urdf(self) -> str:
        """URDF of the planar chain (URDF has no armature; the rotor inertia is noted in a comment)."""
        from semiquad.model.export import to_urdf

        return to_urdf(self.params)
