"""The periodic Riccati differential equation of the transverse controller (thesis section 5.2).

For a T-periodic linear system x' = A(t) x + B(t) v (eq. 62) and weights Q >= 0, R > 0, the stabilising
T-periodic solution P(t) of eq. (64),

    -dP/dt = A' P + P A - P S P + Q,   S = B R^-1 B',

gives the gain K(t) = R^-1 B' P(t) of eqs. (61), (73). One entry point solves it,
:func:`solve_periodic_riccati` ``(system, Q, R, method=...)``, in the style of python-control's
``care(method=...)``:

* ``'one_shot'``: the one-shot generator method ([8, Algorithm 1]). The monodromy Psi of the
  Hamiltonian system (eqs. 67-70) from the Magnus step maps; its ordered real Schur form gives the
  stable invariant subspace at t = 0 (m multipliers inside the unit circle). That subspace is then
  carried *backward* over the period (the direction in which it is dominant,
  :func:`~semiquad.control.riccati_flow.backward_sweeps`) and swept again until it repeats, so
  round-off in the monodromy or in the steps is damped, never amplified; P = Y X^-1 at every grid time.
* ``'orthogonal'``: the same backward sweeps from a random subspace (no monodromy formed): robust where
  the multipliers spread over so many decades that the monodromy loses its stable multipliers to
  round-off.
* ``'backward'``: eq. (64) integrated backwards in time (scipy DOP853) period after period from
  P(T) = 0 until P(0) repeats: the baseline.
* ``'auto'`` (default): the one-shot method, or orthogonal iteration where the one-shot refuses; the
  result's ``fallback`` says why.

Every solution reports the residual of eq. (64) along the period, ||P(T) - P(0)|| / ||P(0)||, the
closed-loop Floquet multipliers of A - B K (by propagating the closed loop itself), the solve time,
the backward periods swept, and any fallback. Each method pins BLAS to one thread while it runs
(:func:`semiquad.blas.single_threaded_blas`): its matrices are a few dozen rows, where OpenBLAS's
threads cost more than they save.

The weights: :data:`DEFAULT_WEIGHTS` for one rocking orbit, :data:`WALK_WEIGHTS` for the walk's half
orbits (:func:`transverse_weights` builds Q and R from either).

One module because it is one problem with one entry point: the weights, eq. (64), the result and
the three methods share their checks and diagnostics (python-control keeps ``care(method=...)`` in
one ``mateqn.py`` for the same reason); the Hamiltonian flows they propagate are in
:mod:`semiquad.control.riccati_flow`.
"""

from __future__ import annotations

import time
from dataclasses import dataclass, field, replace
from typing import Literal

import numpy as np
import numpy.typing as npt
from numpy.typing import NDArray
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from scipy.linalg import schur

from semiquad.blas import single_threaded_blas
from semiquad.control.riccati_flow import (
    PeriodicSystem,
    backward_sweeps,
    closed_loop_multipliers,
    hamiltonian,
    magnus_exponentials,
    periodic_spline,
    product,
    symplectic_inverse,
    uniform_grid,
)
from semiquad.errors import ControlError, NoStabilizingSolutionError

#: The control stage's error (:class:`semiquad.errors.ControlError` itself).
RiccatiError = ControlError

Method = Literal["auto", "one_shot", "orthogonal", "backward"]
#: the accuracy the one-shot method's steps are chosen for by default, relative to max |P| over the period
DEFAULT_RTOL = 1e-10
AUTO_FIRST_STEPS = 100  # the first grid the accuracy-driven one-shot tries (its estimate compares 50)
FIXED_STEPS = 400  # orthogonal iteration's and backward integration's grid when none is given
METHODS: tuple[str, ...] = ("auto", "one_shot", "orthogonal", "backward")

@dataclass(frozen=True, eq=False)
class PeriodicRiccatiSolution:
    """The T-periodic solution of eq. (64) on a uniform grid.

    Attributes:
        method: 'one-shot', 'orthogonal iteration' or 'backward'.
        t: grid (N + 1,) [s], t[0] = 0, t[-1] = T.
        P: P(t) (N + 1, m, m), symmetric positive semi-definite.
        K: K(t) = R^-1 B' P (N + 1, p, m).
        Q, R: the weights (m, m), (p, p).
        multipliers: closed-loop Floquet multipliers of A - B K (m,), by propagating the closed loop.
        hamiltonian_multipliers: the monodromy's multipliers (2m,) (one-shot) or None.
        residual: max over the period of ||dP/dt + A'P + PA - PSP + Q||_F relative to the size of its terms.
        periodicity: ||P(T) - P(0)||_F / ||P(0)||_F.
        solve_time: wall time [s] of the solve (without the diagnostics).
        periods: backward periods swept (orthogonal iteration, one-shot refinement) or integrated (backward).
        fallback: None when ``method`` is the method asked for; otherwise why that method was refused
            (e.g. the one-shot's message) and the result comes from ``method`` instead.
        error_estimate: the estimated error of P over the period relative to max |P|, where the steps
            were chosen from a requested accuracy (:func:`solve_one_shot` with ``steps=None``), else None.
    """

    method: str
    t: NDArray[np.float64] = field(repr=False)
    P: NDArray[np.float64] = field(repr=False)
    K: NDArray[np.float64] = field(repr=False)
    Q: NDArray[np.float64] = field(repr=False)
    R: NDArray[np.float64] = field(repr=False)
    multipliers: NDArray[np.complex128]
    hamiltonian_multipliers: NDArray[np.complex128] | None
    residual: float
    periodicity: float
    solve_time: float
    periods: int = 1
    gain_spline: CubicSpline | None = field(default=None, repr=False)
    fallback: str | None = None
    error_estimate: float | None = None

    @property
    def period(self) -> float:
        return float(self.t[-1])

    def gain(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """K(t) by periodic cubic interpolation, shape t.shape + (p, m); t wrapped modulo T."""
        sp = self.gain_spline if self.gain_spline is not None else periodic_spline(self.t, self.K)
        return sp(np.mod(np.asarray(t, dtype=float), self.period))

    def cost_matrix(self, t: npt.ArrayLike) -> NDArray[np.float64]:
        """P(t) by periodic cubic interpolation, shape t.shape + (m, m)."""
        return periodic_spline(self.t, self.P)(np.mod(np.asarray(t, dtype=float), self.period))


# --- weights ----------------------------------------------------------------------------------------

#: The shipped weights of :func:`transverse_weights`, chosen by
#: :func:`semiquad.control.tuning.tune_weights` on C1 (see that module and docs/control.md).
DEFAULT_WEIGHTS: dict[str, float] = {"w_I": 1e4, "w_y": 10.0, "w_dy": 1.0, "r": 0.1}

#: The walk's weights (:func:`semiquad.walk.design_walk`, both its controllers): ten times
#: :data:`DEFAULT_WEIGHTS` on I and y, since each segment is only half an orbit and the double
#: support hands over a start some 0.1-0.2 rad off the gait's in y (its poses cannot be held at rest,
#: :func:`semiquad.walk.cycle.holdable_start`), which the half swing must absorb; r = 1, the input
#: weight the walk was measured with.
WALK_WEIGHTS: dict[str, float] = {"w_I": 1e5, "w_y": 1e3, "w_dy": 10.0, "r": 1.0}


def transverse_weights(
    n: int,
    *,
    w_I: float | None = None,
    w_y: float | None = None,
    w_dy: float | None = None,
    r: float | None = None,
) -> tuple[NDArray[np.float64], NDArray[np.float64]]:
    """Q (2n-1, 2n-1) and R (n-1, n-1) for x_perp = [I, y, dy] and v = ddy.

    Q = diag(w_I, w_y 1_{n-1}, w_dy 1_{n-1}), R = r 1_{n-1}; each weight left out takes its value in
    :data:`DEFAULT_WEIGHTS` (chosen by :func:`semiquad.control.tuning.tune_weights`). The general
    integral is small on the shipped C1 orbit (I ~ dtheta^2 ~ 5e-4 rad^2/s^2 at the orbit's largest
    speed), so it is weighted heavily, as section 6 says (errata: the weight on I in Q_c).
    """
    d = DEFAULT_WEIGHTS
    w_I = d["w_I"] if w_I is None else w_I
    w_y = d["w_y"] if w_y is None else w_y
    w_dy = d["w_dy"] if w_dy is None else w_dy
    r = d["r"] if r is None else r
    Q = np.diag(np.r_[w_I, np.full(n - 1, w_y), np.full(n - 1, w_dy)])
    return Q, r * np.eye(n - 1)


def check_weights(
    system: PeriodicSystem, Q: npt.ArrayLike | None, R: npt.ArrayLike | None
) -> tuple[NDArray[np.float64], NDArray[np.float64], int, int]:
    """(Q, R, m, p) checked against the system's sizes; ``None`` takes :func:`transverse_weights`."""
    A0 = np.asarray(system.A(np.zeros(1)))[0]
    B0 = np.asarray(system.B(np.zeros(1)))[0]
    m, p = B0.shape
    if A0.shape != (m, m):
        raise RiccatiError(f"A(t): expected shape ({m}, {m}) to match B(t) {B0.shape}, found {A0.shape}")
    if Q is None or R is None:
        if m % 2 != 1 or p != (m - 1) // 2:
            raise RiccatiError(f"no default weights for a system of {m} states and {p} inputs: give Q and R")
        Qd, Rd = transverse_weights(p + 1)
        Q = Qd if Q is None else Q
        R = Rd if R is None else R
    Q = np.asarray(Q, dtype=float)
    R = np.asarray(R, dtype=float)
    if Q.shape != (m, m):
        raise RiccatiError(f"Incompatible dimensions of Q; expected ({m}, {m}) but found {Q.shape}")
    if R.shape != (p, p):
        raise RiccatiError(f"Incompatible dimensions of R; expected ({p}, {p}) but found {R.shape}")
    if not np.allclose(Q, Q.T) or np.linalg.eigvalsh(0.5 * (Q + Q.T)).min() < -1e-12 * max(1.0, np.abs(Q).max()):
        raise RiccatiError("Q must be symmetric positive semi-definite")
    if not np.allclose(R, R.T) or np.linalg.eigvalsh(0.5 * (R + R.T)).min() <= 0:
        raise RiccatiError("R must be symmetric positive definite")
    return Q, R, m, p


# --- eq. (64) ---------------------------------------------------------------------------------------


def riccati_rhs(system, Q: NDArray[np.float64], R: NDArray[np.float64]):
    """dP/dt of eq. (64) as a ``solve_ivp`` right-hand side of the flattened P (m*m,).

    P is symmetrised before use: with P S P' for a non-symmetric P the antisymmetric part of P would
    follow -dW/dt = (A + S P)' W + W (A - S P), unstable backward in time, and round-off would grow
    into it over many backward periods.
    """
    m = Q.shape[0]
    Rinv = np.linalg.inv(R)

    def rhs(tt, x):
        P = x.reshape(m, m)
        P = 0.5 * (P + P.T)
        A = system.A(np.array([tt]))[0]
        B = system.B(np.array([tt]))[0]
        PB = P @ B
        return (-(A.T @ P + P @ A - PB @ Rinv @ PB.T + Q)).ravel()

    return rhs


def riccati_residual(
    system: PeriodicSystem, t: NDArray[np.float64], P: NDArray[np.float64], Q: NDArray[np.float64],
    R: NDArray[np.float64],
) -> float:
    """max_t ||dP/dt + A'P + PA - PSP + Q||_F / max_t (||A'P + PA||_F + ||PSP||_F + ||Q||_F), eq. (64).

    dP/dt and P between the grid points from a (not-a-knot) cubic spline through P(t_k): this checks the
    solution and its sampling together.
    """
    sp = CubicSpline(t, P, axis=0)
    tm = 0.5 * (t[1:] + t[:-1])
    Pm, dPm = sp(tm), sp(tm, 1)
    A, B = system.A(tm), system.B(tm)
    S = B @ np.linalg.solve(R, np.swapaxes(B, -1, -2))
    AP = np.swapaxes(A, -1, -2) @ Pm + Pm @ A
    PSP = Pm @ S @ Pm
    res = dPm + AP - PSP + Q
    fro = lambda X: np.sqrt((X**2).sum(axis=(-1, -2)))  # noqa: E731
    scale = (fro(AP) + fro(PSP) + fro(Q[None])).max()
    return float(fro(res).max() / scale)


# --- the methods ----------------------------------------------------------------------------------


def riccati_from_subspaces(
    t: NDArray[np.float64], Ws: NDArray[np.float64], mu: NDArray[np.complex128], max_condition: float
) -> NDArray[np.float64]:
    """P(t_k) = Y_k X_k^-1 (N+1, m, m) from the stable subspaces [X_k; Y_k] (2m, m) at the grid times.

    Raises NoStabilizingSolutionError where X is singular (an unstable mode out of reach, or unseen by Q)."""
    m = Ws.shape[-1]
    X, Y = Ws[:, :m], Ws[:, m:]
    cond = np.linalg.cond(X)
    bad = ~np.isfinite(cond) | (cond > max_condition)
    if np.any(bad):
        k = int(np.argmax(bad))
        raise NoStabilizingSolutionError(
            f"no stabilising periodic solution: X(t) in P = Y X^-1 is singular at t = {t[k]:.4g} s "
            f"(condition {cond[k]:.3g}): an unstable mode is uncontrollable or unobserved by Q",
            mu,
        )
    return np.swapaxes(np.linalg.solve(np.swapaxes(X, -1, -2), np.swapaxes(Y, -1, -2)), -1, -2)


def finish_solution(
    system: PeriodicSystem, method: str, t, P, Q, R, tic: float, hmult, periods: int, check_steps: int,
    fallback: str | None = None,
) -> PeriodicRiccatiSolution:
    """Symmetrise P, form K = R^-1 B' P, check that the closed loop is stable, and fill the diagnostics.

    Raises:
        NoStabilizingSolutionError: a closed-loop multiplier on or outside the unit circle.
    """
    P = 0.5 * (P + np.swapaxes(P, -1, -2))
    B = system.B(t)
    K = np.linalg.solve(R, np.swapaxes(B, -1, -2)) @ P
    solve_time = time.perf_counter() - tic
    Ks = periodic_spline(t, K)
    mult = closed_loop_multipliers(system, lambda tt: Ks(np.mod(tt, system.period)), steps=check_steps)
    if np.max(np.abs(mult)) >= 1.0:
        raise NoStabilizingSolutionError(
            f"the {method} solution does not stabilise the system: closed-loop multipliers up to "
            f"{np.max(np.abs(mult)):.3g} (expected all inside the unit circle)",
            mult,
        )
    periodicity = float(np.linalg.norm(P[-1] - P[0]) / np.linalg.norm(P[0]))
    residual = riccati_residual(system, t, P, Q, R)
    for a in (t, P, K, Q, R):
        a.setflags(write=False)
    return PeriodicRiccatiSolution(
        method, t, P, K, Q, R, mult, hmult, residual, periodicity, solve_time, periods, Ks, fallback
    )


def _step_maps(system: PeriodicSystem, Q, R, steps: int):
    t = uniform_grid(system.period, steps)
    E = magnus_exponentials(hamiltonian(system, Q, np.linalg.inv(R)), t)
    return t, E, symplectic_inverse(E)


def _one_shot_P(
    system: PeriodicSystem, Q: NDArray[np.float64], R: NDArray[np.float64], steps: int, circle_tol: float,
    max_condition: float, tol: float, max_periods: int,
) -> tuple[NDArray[np.float64], NDArray[np.float64], NDArray[np.complex128], int]:
    """The one-shot method's (t, P(t), Hamiltonian multipliers, backward sweeps) on ``steps`` steps,
    without the closed-loop diagnostics (:func:`solve_one_shot`)."""
    m = Q.shape[0]
    t, E, Einv = _step_maps(system, Q, R, steps)
    Psi = product(E)
    if not np.all(np.isfinite(Psi)):  # the Hamiltonian flow over one period overflowed double precision
        raise NoStabilizingSolutionError(
            "the Hamiltonian monodromy overflowed over one period (its growth exceeds double precision): "
            "the one-shot method cannot form it; use method='orthogonal'", np.array([np.inf], dtype=complex))
    _, Z, sdim = schur(Psi, output="real", sort="iuc")
    mu = np.linalg.eigvals(Psi).astype(np.complex128)
    mu = mu[np.argsort(np.abs(mu))]
    on_circle = np.abs(np.abs(mu) - 1.0) < circle_tol
    inside = int(np.sum(np.abs(mu) < 1 - circle_tol))
    largest = float(np.abs(mu).max())
    floor = np.finfo(float).eps * largest  # multipliers below this are round-off in Psi's eigenvalues
    if inside != m and 1.0 / largest < floor:  # Psi is symplectic: 1 / largest is one of its multipliers
        raise NoStabilizingSolutionError(
            f"the one-shot method lost the stable multipliers to round-off (lost precision, not a missing "
            f"solution): the Hamiltonian monodromy's largest multiplier is {largest:.3g}, so its reciprocal "
            f"{1.0 / largest:.3g}, a multiplier of the symplectic monodromy, lies below what its eigenvalues "
            f"resolve ({floor:.3g}, the largest times the machine epsilon); {inside} of the expected {m} "
            "inside the unit circle were resolved. Orthogonal iteration never forms the monodromy: "
            "use method='orthogonal' (method='auto' falls back to it)",
            mu,
        )
    if inside != m or np.any(on_circle):
        raise NoStabilizingSolutionError(
            f"no stabilising periodic solution: the Hamiltonian monodromy has {inside} multipliers inside "
            f"the unit circle and {int(on_circle.sum())} on it, expected {m} inside and none on it",
            mu,
        )
    if sdim != m:
        raise NoStabilizingSolutionError(
            f"the monodromy is too ill-conditioned for the one-shot method (multipliers from {np.abs(mu).min():.3g} "
            f"to {np.abs(mu).max():.3g}; the ordered Schur form found {sdim} inside instead of {m}): "
            "use method='orthogonal'",
            mu,
        )
    Ws, periods, _ = backward_sweeps(Einv, Z[:, :m], tol=tol, max_periods=max_periods)
    return t, riccati_from_subspaces(t, Ws, mu, max_condition), mu, periods




@single_threaded_blas()
def solve_one_shot(
    system: PeriodicSystem,
    Q: npt.ArrayLike | None = None,
    R: npt.ArrayLike | None = None,
    *,
    steps: int | None = None,
    rtol: float = DEFAULT_RTOL,
    max_steps: int = 3200,
    circle_tol: float = 1e-6,
    max_condition: float = 1e10,
    tol: float = 1e-13,
    max_periods: int = 20,
) -> PeriodicRiccatiSolution:
    """The stabilising T-periodic solution of eq. (64) by the one-shot generator method (section 5.2).

    Args:
        system: the periodic system (e.g. :class:`semiquad.control.transverse.TransverseLinearization`).
        Q, R: weights (m, m) >= 0 and (p, p) > 0; ``None``: :func:`transverse_weights`.
        steps: Magnus steps per period (uniform); the grid of the result has steps + 1 points. None
            (default): chosen from ``rtol``: the solve on N steps (N = 100, 200, ... up to
            ``max_steps``) is accepted when its error estimate, max |P_N - P_N/2| / max |P_N| / (2^6 - 1)
            on the common grid times (the Magnus integrator is of sixth order), is at most ``rtol``;
            the result's ``error_estimate`` holds it.
        rtol: the requested accuracy of P(t) over the period, relative to max |P| (``steps=None``).
        circle_tol: multipliers with | |mu| - 1 | below this count as on the unit circle.
        max_condition: largest acceptable condition number of X(t) in P = Y X^-1.
        tol, max_periods: the backward sweeps from the Schur basis stop when the subspace at t = 0
            repeats to ``tol`` (usually after 1-3 sweeps; the count is the result's ``periods``).

    Raises:
        NoStabilizingSolutionError: the monodromy's multipliers spread so far that the stable ones are
            lost to round-off (the message says so: lost precision), or it does not have exactly m
            multipliers strictly inside the unit circle (an uncontrollable mode on the circle), or its
            Schur form cannot separate them
            (too ill-conditioned: use :func:`solve_orthogonal`), or X(t) is singular (an uncontrollable
            unstable mode, or Q too small to see it), with the multipliers in the message.
        RiccatiError: ``steps=None`` and no N up to ``max_steps`` meets ``rtol``.
    """
    Q, R, m, p = check_weights(system, Q, R)
    tic = time.perf_counter()
    opts = (circle_tol, max_condition, tol, max_periods)
    if steps is not None:
        t, P, mu, periods = _one_shot_P(system, Q, R, steps, *opts)
        return finish_solution(system, "one-shot", t, P, Q, R, tic, mu.astype(complex), periods, steps)
    N = AUTO_FIRST_STEPS
    coarse = _one_shot_P(system, Q, R, N // 2, *opts)[1]
    while True:
        t, P, mu, periods = _one_shot_P(system, Q, R, N, *opts)
        estimate = float(np.max(np.abs(P[::2] - coarse)) / np.abs(P).max() / (2**6 - 1))
        if estimate <= rtol:
            sol = finish_solution(system, "one-shot", t, P, Q, R, tic, mu.astype(complex), periods, N)
            return replace(sol, error_estimate=estimate)
        if 2 * N > max_steps:
            raise RiccatiError(f"steps: no grid of at most {max_steps} steps meets rtol = {rtol:g} (the error "
                               f"estimate on {N} steps is {estimate:.3g}): give steps, or a larger max_steps")
        N, coarse = 2 * N, P


@single_threaded_blas()
def solve_orthogonal(
    system: PeriodicSystem,
    Q: npt.ArrayLike | None = None,
    R: npt.ArrayLike | None = None,
    *,
    steps: int = 400,
    tol: float = 1e-13,
    max_periods: int = 200,
    max_condition: float = 1e10,
    seed: int = 0,
) -> PeriodicRiccatiSolution:
    """The stabilising periodic solution of eq. (64) without forming the monodromy.

    The stable invariant subspace of the Hamiltonian monodromy is the dominant one of the flow run
    backwards in time. Orthogonal (subspace) iteration backwards over the step maps, with a QR
    factorisation after every step (:func:`semiquad.control.riccati_flow.backward_sweeps`), converges
    to it at the rate (largest stable multiplier)^2 per period and never multiplies more than one
    step's map, so it works when the multipliers spread over tens of decades. The last backward period
    gives [X(t); Y(t)] at every grid time, and P = Y X^-1.

    Raises:
        NoStabilizingSolutionError: no convergence within ``max_periods`` (a multiplier on or near the
            unit circle), or X(t) singular.
    """
    Q, R, m, p = check_weights(system, Q, R)
    tic = time.perf_counter()
    t, E, Einv = _step_maps(system, Q, R, steps)
    W0 = np.random.default_rng(seed).normal(size=(2 * m, m))
    Ws, periods, _ = backward_sweeps(Einv, W0, tol=tol, max_periods=max_periods, min_periods=2)
    P = riccati_from_subspaces(t, Ws, np.array([], dtype=complex), max_condition)
    return finish_solution(system, "orthogonal iteration", t, P, Q, R, tic, None, periods, steps)


@single_threaded_blas()
def solve_backward(
    system: PeriodicSystem,
    Q: npt.ArrayLike | None = None,
    R: npt.ArrayLike | None = None,
    *,
    steps: int = 400,
    tol: float = 1e-8,
    rtol: float = 1e-9,
    atol: float = 1e-12,
    max_periods: int = 50,
    P_T: npt.ArrayLike | None = None,
) -> PeriodicRiccatiSolution:
    """The periodic solution of eq. (64) by integrating it backwards in time until it repeats.

    From P(T) = ``P_T`` (default 0), eq. (64) is integrated from T to 0 (DOP853, ``rtol``, and an absolute
    tolerance of max(``atol``, 1e-3 rtol max|P|) with P from the period before, so entries of P passing
    through zero do not ask for more than round-off allows), then
    again from P(0) as the new P(T), until ||P_k(0) - P_{k-1}(0)|| <= tol ||P_k(0)||. The last period,
    sampled on the uniform grid of ``steps`` + 1 points, is the result. Backward in time the
    stabilising solution attracts the others, so the integration is stable.

    Raises:
        RiccatiError: no convergence within ``max_periods`` or the solution blows up.
    """
    Q, R, m, p = check_weights(system, Q, R)
    tic = time.perf_counter()
    T = system.period
    rhs = riccati_rhs(system, Q, R)
    t = uniform_grid(T, steps)
    P0 = np.zeros((m, m)) if P_T is None else np.asarray(P_T, dtype=float)
    prev = None
    for k in range(1, max_periods + 1):
        atol_k = max(atol, 1e-3 * rtol * float(np.abs(P0).max()))
        sol = solve_ivp(rhs, (T, 0.0), P0.ravel(), method="DOP853", rtol=rtol, atol=atol_k, t_eval=t[::-1])
        if sol.status != 0 or not np.all(np.isfinite(sol.y)):
            raise RiccatiError(f"backward integration of eq. (64) failed in period {k}: {sol.message}")
        P0 = sol.y[:, -1].reshape(m, m)
        if prev is not None and np.linalg.norm(P0 - prev) <= tol * np.linalg.norm(P0):
            P = sol.y.T[::-1].reshape(steps + 1, m, m)
            return finish_solution(system, "backward", t, P, Q, R, tic, None, k, steps)
        prev = P0
    raise RiccatiError(f"backward integration of eq. (64) did not become periodic in {max_periods} periods")


@single_threaded_blas()
def solve_periodic_riccati(
    system: PeriodicSystem,
    Q: npt.ArrayLike | None = None,
    R: npt.ArrayLike | None = None,
    *,
    method: Method = "auto",
    steps: int | None = None,
    **options: float,
) -> PeriodicRiccatiSolution:
    """The stabilising T-periodic solution of eq. (64) (module docstring).

    Args:
        system: the periodic system (e.g. :class:`semiquad.control.transverse.TransverseLinearization`).
        Q, R: weights (m, m) >= 0 and (p, p) > 0; ``None``: :func:`transverse_weights`.
        method: 'auto' (the one-shot method, or orthogonal iteration where it refuses, with the
            one-shot's message in the result's ``fallback``), 'one_shot', 'orthogonal' or 'backward'.
        steps: grid steps per period (uniform); the result's grid has steps + 1 points. None
            (default): the one-shot method chooses them for :data:`DEFAULT_RTOL` (its ``rtol`` option),
            orthogonal iteration and backward integration take 400.
        options: the method's own settings (:func:`solve_one_shot`, :func:`solve_orthogonal`,
            :func:`solve_backward`).

    Raises:
        RiccatiError: an unknown method, weights of the wrong size or sign.
        NoStabilizingSolutionError: no stabilising solution (with 'auto': the one-shot's error when
            orthogonal iteration fails too).
    """
    if method == "one_shot":
        return solve_one_shot(system, Q, R, steps=steps, **options)  # type: ignore[arg-type]
    fixed = FIXED_STEPS if steps is None else steps
    if method == "orthogonal":
        return solve_orthogonal(system, Q, R, steps=fixed, **options)  # type: ignore[arg-type]
    if method == "backward":
        return solve_backward(system, Q, R, steps=fixed, **options)  # type: ignore[arg-type]
    if method != "auto":
        raise RiccatiError(f"method: expected one of {METHODS}, found {method!r}")
    if options:
        raise RiccatiError(f"method 'auto' takes no options, found {sorted(options)}: name a method")
    try:
        return solve_one_shot(system, Q, R, steps=steps)
    except NoStabilizingSolutionError as first:
        try:
            sol = solve_orthogonal(system, Q, R, steps=fixed)
        except NoStabilizingSolutionError:
            raise first from None
        return replace(sol, fallback=f"one-shot refused: {first}")
