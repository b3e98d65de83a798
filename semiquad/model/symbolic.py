"""Symbolic Euler-Lagrange derivation (sympy) of the planar models, thesis sections 1.1 and 2.

Two models, both symbolic in the physical parameters so one derivation serves every robot of a size:

* ``pinned``: an n-link planar serial chain pinned at its first, unactuated joint (SemiQuad's single
  support phase for n = 5). Absolute angles, eq. (25) for any n: a_1 = q_1, a_k = a_{k-1} - q_k.
  Link k runs from joint point P_{k-1} to P_k = P_{k-1} + l_k e(a_k), e(a) = [cos a, sin a]; its COM is
  at P_{k-1} + c_k e(a_k) (c_k from the chain's convention; eq. 26 is the n = 5 case, see
  :attr:`semiquad.model.params.RobotParams.com_distance`).
* ``floating``: SemiQuad's original 7-DOF model of section 2.2, generalized coordinates
  [x, y, alpha, qh1..qh4] (torso centre = midpoint of the hips, torso angle alpha, four joint angles),
  related to the pinned coordinates by eq. (29).

Kinetic energy, eq. (27): K = 1/2 sum m_k |dp_k|^2 + 1/2 sum Iy_k da_k^2 + 1/2 sum r_k dq_k^2 with the
rotor term r_k = Ia_{k-1} N^N_exponent. Potential energy, eq. (28): V = sum m_k g p_k,y.
M is the Hessian of K in dq (section 1.1.3), C comes from the Christoffel symbols of the first kind
(eq. 6, with the sign the errata give), G = dV/dq (eq. 7).

Nothing here simplifies with ``sympy.simplify``: the pinned chain's |dp|^2 is written directly in the
combined form sum_jk c_j c_k da_j da_k cos(a_j - a_k) (the identity Maple's ``combine(trig)`` reaches),
which keeps every expression short and the derivation fast.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cache

import sympy as sp


@dataclass(frozen=True)
class FunctionSpec:
    """One numeric function to generate.

    ``args`` names the state arguments ('q', 'dq'; every function also takes the parameter vector
    'p'); ``shape`` is the per-state output shape; ``exprs`` lists the entries in C order.
    ``symmetric`` marks a square output whose lower triangle mirrors the upper one.
    """

    name: str
    args: tuple[str, ...]
    shape: tuple[int, ...]
    exprs: tuple[sp.Expr, ...]
    doc: str
    symmetric: bool = False
    parts: tuple[tuple[str, tuple[int, ...]], ...] = ()  # a fused output: named blocks in order


def fused_spec(name: str, args: tuple[str, ...], blocks, doc: str) -> FunctionSpec:
    """One flat output made of named blocks ``(label, shape, exprs)`` for one CSE pass over all."""
    exprs = tuple(e for _, _, ex in blocks for e in ex)
    parts = tuple((label, tuple(shape)) for label, shape, _ in blocks)
    return FunctionSpec(name, args, (len(exprs),), exprs, doc, parts=parts)


def velocity_term(coms_jac, coms_jdot, m) -> sp.Matrix:
    """C(q, dq) dq = sum_k m_k J_k^T (dJ_k/dt dq) in closed form (no Christoffel matrix).

    Valid when every absolute link angle is affine in q (constant rotational Jacobians) and the rotor
    terms of eq. (27) are constant, as in both models here: then d/dt(M dq) - dK/dq reduces to the
    translational velocity products of the link COMs. J_k (2, ndof), dJ_k/dt dq (2,).
    """
    h = sp.zeros(coms_jac[0].shape[1], 1)
    for J, jd, mk in zip(coms_jac, coms_jdot, m):
        h += mk * J.T * jd
    return h


@dataclass(frozen=True)
class ModelSymbols:
    q: tuple[sp.Symbol, ...]
    dq: tuple[sp.Symbol, ...]
    params: tuple[sp.Symbol, ...]  # in the order of RobotParams.vector()


def pinned_symbols(n: int, ndof: int | None = None) -> ModelSymbols:
    ndof = n if ndof is None else ndof
    q = sp.symbols(f"q1:{ndof + 1}", real=True)
    dq = sp.symbols(f"dq1:{ndof + 1}", real=True)
    l = sp.symbols(f"l1:{n + 1}", positive=True)
    c = sp.symbols(f"c1:{n + 1}", nonnegative=True)
    m = sp.symbols(f"m1:{n + 1}", positive=True)
    Iy = sp.symbols(f"I1:{n + 1}", nonnegative=True)
    r = sp.symbols(f"r2:{n + 1}", nonnegative=True)
    g = sp.Symbol("g", nonnegative=True)
    return ModelSymbols(tuple(q), tuple(dq), (*l, *c, *m, *Iy, *r, g))


def _split(n: int, params: tuple[sp.Symbol, ...]):
    l, c, m, Iy = (params[i * n : (i + 1) * n] for i in range(4))
    r = params[4 * n : 5 * n - 1]
    g = params[5 * n - 1]
    return l, c, m, Iy, r, g


def absolute_angles(q) -> list[sp.Expr]:
    """Eq. (25) for any n: a_1 = q_1, a_k = a_{k-1} - q_k."""
    a = [q[0]]
    for qk in q[1:]:
        a.append(a[-1] - qk)
    return a


def _e(a):
    return sp.Matrix([sp.cos(a), sp.sin(a)])


def chain_points(a, l, c):
    """Joint points P_0..P_n (P_0 = 0, the stance foot) and link COMs p_1..p_n (eq. 26)."""
    P = [sp.zeros(2, 1)]
    coms = []
    for k in range(len(a)):
        coms.append(P[k] + c[k] * _e(a[k]))
        P.append(P[k] + l[k] * _e(a[k]))
    return P, coms


def _christoffel(M: sp.Matrix, q, dq) -> sp.Matrix:
    """Eq. (6): C_kj = sum_i 1/2 (dM_kj/dq_i + dM_ki/dq_j - dM_ij/dq_k) dq_i."""
    n = M.shape[0]
    dM = [M.diff(qi) for qi in q]
    C = sp.zeros(n, n)
    for k in range(n):
        for j in range(n):
            C[k, j] = sum(
                sp.Rational(1, 2) * (dM[i][k, j] + dM[j][k, i] - dM[k][i, j]) * dq[i]
                for i in range(n)
            )
    return C


def _flat(mat) -> tuple[sp.Expr, ...]:
    return tuple(sp.Matrix(mat).reshape(1, len(mat)).tolist()[0]) if hasattr(mat, "shape") else tuple(mat)


def _time_derivative(expr: sp.Matrix, q, dq) -> sp.Matrix:
    return expr.jacobian(q) * sp.Matrix(dq)


def _jacobians(pts, q, dq):
    """Jacobians (2, n) of planar points and their velocity products (dJ/dt) dq (2, 1)."""
    jac = [p.jacobian(q) for p in pts]
    return jac, [_time_derivative(J * sp.Matrix(dq), q, dq) for J in jac]


def _point_specs(prefix: str, what: str, pts, q, dq) -> list[FunctionSpec]:
    """Positions, Jacobians and the velocity product Jdot dq of a list of planar points."""
    k = len(pts)
    n = len(q)
    jac, jdot = _jacobians(pts, q, dq)
    return [
        FunctionSpec(
            f"{prefix}_positions",
            ("q",),
            (k, 2),
            tuple(e for p in pts for e in p),
            f"{what} in the sagittal plane, shape (..., {k}, 2) [m].",
        ),
        FunctionSpec(
            f"{prefix}_jacobians",
            ("q",),
            (k, 2, n),
            tuple(e for J in jac for e in J),
            f"Jacobians d{prefix}/dq of the {what}, shape (..., {k}, 2, {n}).",
        ),
        FunctionSpec(
            f"{prefix}_jacobian_dot_dq",
            ("q", "dq"),
            (k, 2),
            tuple(e for v in jdot for e in v),
            f"Velocity products (dJ/dt) dq of the {what}, shape (..., {k}, 2) [m/s^2].",
        ),
    ]


def _dynamics_specs(K, V, q, dq, ndof) -> tuple[list[FunctionSpec], sp.Matrix, sp.Matrix]:
    """The separate dynamics functions, and M and G for the fused ones."""
    M = sp.hessian(K, dq)
    C = _christoffel(M, q, dq)
    G = sp.Matrix([V]).jacobian(q).T
    n = ndof
    dM = [M.diff(qi) for qi in q]
    specs = [
        FunctionSpec("kinetic_energy", ("q", "dq"), (), (K,), "Kinetic energy, eq. (27) [J]."),
        FunctionSpec("potential_energy", ("q",), (), (V,), "Potential energy, eq. (28) [J]."),
        FunctionSpec(
            "mass_matrix", ("q",), (n, n), _flat(M), "Mass matrix M(q), Hessian of eq. (27).", True
        ),
        FunctionSpec("coriolis", ("q", "dq"), (n, n), _flat(C), "Coriolis matrix C(q, dq), eq. (6)."),

        FunctionSpec("gravity", ("q",), (n,), _flat(G), "Gravity vector G(q) = dV/dq, eq. (7)."),
        FunctionSpec(
            "mass_matrix_derivative",
            ("q",),
            (n, n, n),
            tuple(e for d in dM for e in d),
            "Partial derivatives dM/dq_k stacked on the first axis, shape (..., n, n, n).",
        ),
        FunctionSpec(
            "gravity_jacobian",
            ("q",),
            (n, n),
            _flat(G.jacobian(q)),
            "dG/dq (the Hessian of V), shape (..., n, n).",
            True,
        ),
    ]
    return specs, M, G


def _w(l, c, k, i):
    """Lever of absolute angle a_i in the COM of link k (eq. 26): l_i before link k, c_k on it."""
    return l[i] if i < k else (c[k] if i == k else 0)


def derive_pinned(n: int) -> list[FunctionSpec]:
    """All functions of the n-link pinned chain (see module docstring)."""
    s = pinned_symbols(n)
    q, dq = s.q, s.dq
    l, c, m, Iy, r, g = _split(n, s.params)
    a = absolute_angles(q)
    da = absolute_angles(dq)  # eq. (25) is linear, so the rates obey the same map
    P, coms = chain_points(a, l, c)

    # |dp_k|^2 with p_k = sum_{j<k} l_j e(a_j) + c_k e(a_k), in the combined form
    # sum_ij w_i w_j da_i da_j cos(a_i - a_j).
    K = sp.Integer(0)
    for k in range(n):
        w = [l[j] for j in range(k)] + [c[k]]
        v2 = sum(
            w[i] * w[j] * da[i] * da[j] * (sp.cos(a[i] - a[j]) if i != j else 1)
            for i in range(k + 1)
            for j in range(k + 1)
        )
        K += sp.Rational(1, 2) * m[k] * v2 + sp.Rational(1, 2) * Iy[k] * da[k] ** 2
    for k in range(1, n):
        K += sp.Rational(1, 2) * r[k - 1] * dq[k] ** 2
    V = sum(m[k] * g * coms[k][1] for k in range(n))

    specs, M, G = _dynamics_specs(K, V, q, dq, n)
    # The velocity term C dq in closed form (equal to the Christoffel form, eq. 6, and much shorter):
    # with W_ij = sum_k m_k w^k_i w^k_j, the absolute-angle equations carry
    # h^a_i = sum_j W_ij sin(a_i - a_j) da_j^2, and h^q = T' h^a for a = T q (eq. 25; the rotor term
    # is constant in q and adds nothing).
    W = [[sum(m[k] * _w(l, c, k, i) * _w(l, c, k, j) for k in range(max(i, j), n)) for j in range(n)]
         for i in range(n)]
    ha = [sum(W[i][j] * sp.sin(a[i] - a[j]) * da[j] ** 2 for j in range(n) if j != i) for i in range(n)]
    T = sp.Matrix(n, n, lambda i, j: 1 if j == 0 else (-1 if 1 <= j <= i else 0))
    hq = T.T * sp.Matrix(ha)
    specs.append(FunctionSpec("coriolis_times_dq", ("q", "dq"), (n,), _flat(hq),
                              "Velocity term C(q, dq) dq, eq. (6), in closed form [N m]."))
    specs += _point_specs("joint", "joint points P_0 (stance foot) .. P_n (swing foot)", P, q, dq)
    specs += _point_specs("link_com", "link centres of mass", coms, q, dq)
    specs.append(fused_spec(
        "dynamics_terms", ("q", "dq"),
        [("M", (n, n), _flat(M)), ("Cdq", (n,), _flat(hq)), ("G", (n,), _flat(G))],
        "M(q), C(q, dq) dq and G(q) of eq. (4) for one state, fused.",
    ))
    # what a motion profile needs besides eq. (13) (semiquad.vhc.profile): the swing foot P_n and its
    # Jacobian, the total COM, and the linear momentum's Jacobian sum_k m_k J_k with its velocity
    # product sum_k m_k (dJ_k/dt) dq (the stance force of eq. 8 is their rate plus the weight)
    Jc, Jcd = _jacobians(coms, q, dq)
    msum = sum(m)
    mom = sum((m[k] * coms[k] for k in range(n)), sp.zeros(2, 1))
    Jmom = sum((m[k] * Jc[k] for k in range(n)), sp.zeros(2, n))
    Jdmom = sum((m[k] * Jcd[k] for k in range(n)), sp.zeros(2, 1))
    specs.append(fused_spec(
        "curve_kinematics", ("q", "dq"),
        [("foot", (2,), _flat(P[n])), ("Jfoot", (2, n), _flat(P[n].jacobian(q))), ("com", (2,), _flat(mom / msum)),
         ("Jmom", (2, n), _flat(Jmom)), ("Jdmom", (2,), _flat(Jdmom))],
        "Swing foot P_n (2) [m] and dP_n/dq (2, n), total COM (2) [m], sum_k m_k J_k (2, n) [kg m] and "
        "sum_k m_k (dJ_k/dt) dq (2) [kg m/s^2] for one state, fused.",
    ))
    return specs


# --- SemiQuad's 7-DOF floating-base model (section 2.2) -------------------------------------------

FLOATING_COORDINATES = ("x", "y", "alpha", "qh1", "qh2", "qh3", "qh4")


def pinned_from_floating(alpha, qh) -> list[sp.Expr]:
    """Eq. (29): q1 = alpha + qh1 + qh2, q_{k+1} = qh_k - pi."""
    return [alpha + qh[0] + qh[1]] + [qk - sp.pi for qk in qh]


def derive_floating() -> list[FunctionSpec]:
    """SemiQuad's 7-DOF model: coordinates [x, y, alpha, qh1..qh4], two foot contacts (eq. 23)."""
    n = 5
    s = pinned_symbols(n, ndof=7)
    X = s.q  # x, y, alpha, qh1..qh4
    dX = s.dq
    l, c, m, Iy, r, g = _split(n, s.params)
    qp = pinned_from_floating(X[2], X[3:])
    a = absolute_angles(qp)
    P, coms = chain_points(a, l, c)
    centre = (P[2] + P[3]) / 2  # the torso centre: midpoint of the hips
    shift = sp.Matrix([X[0], X[1]]) - centre
    Pf = [p + shift for p in P]
    comsf = [p + shift for p in coms]
    da = [sum(sp.diff(ak, xi) * dxi for xi, dxi in zip(X, dX)) for ak in a]
    dqh = dX[3:]
    K = sp.Integer(0)
    for k in range(n):
        v = comsf[k].jacobian(X) * sp.Matrix(dX)
        K += sp.Rational(1, 2) * m[k] * (v[0] ** 2 + v[1] ** 2) + sp.Rational(1, 2) * Iy[k] * da[k] ** 2
    for k in range(4):
        K += sp.Rational(1, 2) * r[k] * dqh[k] ** 2
    V = sum(m[k] * g * comsf[k][1] for k in range(n))
    specs, M, G = _dynamics_specs(K, V, X, dX, 7)
    specs += _point_specs("joint", "joint points, hind foot P_0 .. front foot P_5", Pf, X, dX)
    specs += _point_specs("link_com", "link centres of mass", comsf, X, dX)
    Jc, Jcd = _jacobians(comsf, X, dX)
    h = velocity_term(Jc, Jcd, m) + G
    Jf, Jfd = _jacobians([Pf[0], Pf[5]], X, dX)
    specs.append(fused_spec(
        "step_terms", ("q", "dq"),
        [("M", (7, 7), _flat(M)), ("h", (7,), _flat(h)),
         ("J", (2, 2, 7), tuple(e for J in Jf for e in J)), ("Jd", (2, 2), tuple(e for v in Jfd for e in v))],
        "M(X), h = C dX + G, the feet's Jacobians [P_0, P_5] and (dJ/dt) dX for one state, fused.",
    ))
    return specs


def derive(kind: str, n: int) -> list[FunctionSpec]:
    """Every function of a model kind and size (derived once per process)."""
    return list(_derive(kind, n))


@cache
def _derive(kind: str, n: int) -> tuple[FunctionSpec, ...]:
    return tuple(_derive_list(kind, n))


def _derive_list(kind: str, n: int) -> list[FunctionSpec]:
    if kind == "pinned":
        return derive_pinned(n)
    if kind == "floating":
        if n != 5:
            raise ValueError(f"the floating-base model is SemiQuad's (n = 5); found n = {n}")
        return derive_floating()
    raise ValueError(f"unknown model kind {kind!r}; expected 'pinned' or 'floating'")
