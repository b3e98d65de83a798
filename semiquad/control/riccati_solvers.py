"""Solvers of the periodic Riccati equation (64) (section 5.2); the problem is in
:mod:`semiquad.control.riccati_problem`, the flows in :mod:`semiquad.control.riccati_flow`.

* :func:`solve_one_shot`: the one-shot generator method ([8, Algorithm 1]). The monodromy Psi of the
  Hamiltonian system (eqs. 67-70) from the Magnus step maps; its ordered real Schur form gives the stable
  invariant subspace at t = 0 (m multipliers inside the unit circle). That subspace is then carried
  *backward* over the period (the direction in which it is dominant, :func:`backward_sweeps`) and
  swept again until it repeats, so round-off in the monodromy or in the steps is damped, never
  amplified; P = Y X^-1 at every grid time.
* :func:`solve_orthogonal`: the same backward sweeps from a random subspace (no monodromy formed):
  robust where the multipliers spread over so many decades that the Schur form of the product loses
  the stable subspace.
* :func:`solve_backward`: eq. (64) integrated backwards in time (scipy DOP853) period after period
  from P(T) = 0 until P(0) repeats: the baseline.
* :func:`solve_periodic_riccati`: the one-shot method, or orthogonal iteration where the one-shot
  refuses; the result's ``fallback`` says so.

Each solver pins BLAS to one thread while it runs (:func:`semiquad.blas.single_threaded_blas`): its
matrices are a few dozen rows, where OpenBLAS's threads cost more than they save.
"""

from __future__ import annotations

import time

import numpy as np
import numpy.typing as npt
from scipy.integrate import solve_ivp
from scipy.linalg import schur

from semiquad.blas import single_threaded_blas
from semiquad.control.riccati_flow import (
    backward_sweeps,
    finish_solution,
    hamiltonian,
    magnus_exponentials,
    product,
    riccati_from_subspaces,
    symplectic_inverse,
    uniform_grid,
)
from semiquad.control.riccati_problem import (
    NoStabilizingSolutionError,
    PeriodicRiccatiSolution,
    PeriodicSystem,
    RiccatiError,
    check_weights,
    riccati_rhs,
)


def _step_maps(system: PeriodicSystem, Q, R, steps: int):
    t = uniform_grid(system.period, steps)
    E = magnus_exponentials(hamiltonian(system, Q, np.linalg.inv(R)), t)
    return t, E, symplectic_inverse(E)


@single_threaded_blas()
def solve_one_shot(
    system: PeriodicSystem,
    Q: npt.ArrayLike | None = None,
    R: npt.ArrayLike | None = None,
    *,
    steps: int = 400,
    circle_tol: float = 1e-6,
    max_condition: float = 1e10,
    tol: float = 1e-13,
    max_periods: int = 20,
) -> PeriodicRiccatiSolution:
    """The stabilising T-periodic solution of eq. (64) by the one-shot generator method (section 5.2).

    Args:
        system: the periodic system (e.g. :class:`semiquad.control.transverse.TransverseLinearization`).
        Q, R: weights (m, m) >= 0 and (p, p) > 0; ``None``: :func:`transverse_weights`.
        steps: Magnus steps per period (uniform); the grid of the result has steps + 1 points.
        circle_tol: multipliers with | |mu| - 1 | below this count as on the unit circle.
        max_condition: largest acceptable condition number of X(t) in P = Y X^-1.
        tol, max_periods: the backward sweeps from the Schur basis stop when the subspace at t = 0
            repeats to ``tol`` (usually after 1-3 sweeps; the count is the result's ``periods``).

    Raises:
        NoStabilizingSolutionError: the monodromy does not have exactly m multipliers strictly inside the
            unit circle (an uncontrollable mode on the circle), or its Schur form cannot separate them
            (too ill-conditioned: use :func:`solve_orthogonal`), or X(t) is singular (an uncontrollable
            unstable mode, or Q too small to see it), with the multipliers in the message.
    """
    Q, R, m, p = check_weights(system, Q, R)
    tic = time.perf_counter()
    t, E, Einv = _step_maps(system, Q, R, steps)
    Psi = product(E)
    if not np.all(np.isfinite(Psi)):  # the Hamiltonian flow over one period overflowed double precision
        raise NoStabilizingSolutionError(
            "the Hamiltonian monodromy overflowed over one period (its growth exceeds double precision): "
            "the one-shot method cannot form it; use solve_orthogonal", np.array([np.inf], dtype=complex))
    _, Z, sdim = schur(Psi, output="real", sort="iuc")
    mu = np.linalg.eigvals(Psi).astype(np.complex128)
    mu = mu[np.argsort(np.abs(mu))]
    on_circle = np.abs(np.abs(mu) - 1.0) < circle_tol
    inside = int(np.sum(np.abs(mu) < 1 - circle_tol))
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
            "use solve_orthogonal",
            mu,
        )
    Ws, periods, _ = backward_sweeps(Einv, Z[:, :m], tol=tol, max_periods=max_periods)
    P = riccati_from_subspaces(t, Ws, mu, max_condition)
    return finish_solution(system, "one-shot", t, P, Q, R, tic, mu.astype(complex), periods, steps)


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
def solve_periodic_riccati(
    system: PeriodicSystem, Q: npt.ArrayLike | None = None, R: npt.ArrayLike | None = None, *, steps: int = 400
) -> PeriodicRiccatiSolution:
    """The one-shot method (section 5.2), or backward orthogonal iteration where the one-shot refuses;
    then the result's ``fallback`` holds the one-shot's message. A system with no stabilising
    solution raises the one-shot's error."""
    try:
        return solve_one_shot(system, Q, R, steps=steps)
    except NoStabilizingSolutionError as first:
        try:
            sol = solve_orthogonal(system, Q, R, steps=steps)
        except NoStabilizingSolutionError:
            raise first from None
        return _with_fallback(sol, f"one-shot refused: {first}")


def _with_fallback(sol: PeriodicRiccatiSolution, why: str) -> PeriodicRiccatiSolution:
    from dataclasses import replace

    return replace(sol, fallback=why)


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
