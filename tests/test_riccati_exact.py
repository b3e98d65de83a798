"""Every periodic Riccati solver against exact solutions: a constant system in rotating coordinates
(tests/_riccati_exact.py), whose periodic solution is S(t) P_care S(t)' at every time."""

from __future__ import annotations

import numpy as np
import pytest
from _riccati_exact import exact_family, relative_error, rotated_problem

from semiquad.control.riccati import (
    solve_backward,
    solve_one_shot,
    solve_orthogonal,
    solve_periodic_riccati,
)
from semiquad.control.riccati_flow import hamiltonian, magnus_exponentials, symplectic_inverse

FAMILY = exact_family()
# the fast rotation (k = 12 over T = 1 s: 75 rad/s) needs a finer grid for sixth-order Magnus
STEPS = {pb.name: (1200 if "fast" in pb.name else 600) for pb in FAMILY}
SOLVERS = {
    "one-shot": lambda pb, n: solve_one_shot(pb, pb.Q, pb.R, steps=n),
    "orthogonal": lambda pb, n: solve_orthogonal(pb, pb.Q, pb.R, steps=n),
    "backward": lambda pb, n: solve_backward(pb, pb.Q, pb.R, steps=n, rtol=1e-10, tol=1e-10, max_periods=100),
}


def test_the_family_is_exact():
    """The construction itself: S orthogonal and periodic, P_z solves eq. (64) (finite difference in t)."""
    for pb in FAMILY:
        S0, ST = pb.S(0.0), pb.S(pb.period)
        np.testing.assert_allclose(ST, S0, atol=1e-12)
        np.testing.assert_allclose(S0 @ S0.T, np.eye(len(S0)), atol=1e-12)
        t = np.linspace(0.1, 0.9, 5) * pb.period
        h = 1e-4 * pb.period / max(pb.freqs)
        dP = (pb.exact_P(t + h) - pb.exact_P(t - h)) / (2 * h)
        P, A, B = pb.exact_P(t), pb.A(t), pb.B(t)
        PB = P @ B
        res = dP + np.swapaxes(A, 1, 2) @ P + P @ A - PB @ np.linalg.solve(pb.R, np.swapaxes(PB, 1, 2)) + pb.Q
        assert np.abs(res).max() < 1e-5 * np.abs(P).max() * pb.omega * max(pb.freqs)


@pytest.mark.parametrize("method", list(SOLVERS))
@pytest.mark.parametrize("pb", FAMILY, ids=[pb.name for pb in FAMILY])
def test_every_method_meets_the_exact_solution_over_the_period(pb, method):
    sol = SOLVERS[method](pb, STEPS[pb.name])
    err = relative_error(sol.P, pb.exact_P(sol.t))
    assert err.shape == sol.t.shape
    assert err.max() <= 1e-8, f"{method} on {pb.name}: max error {err.max():.3g} at t = {sol.t[np.argmax(err)]:.3f}"
    np.testing.assert_allclose(np.abs(sol.multipliers), np.abs(pb.exact_multipliers()), rtol=1e-6)
    assert sol.fallback is None


def test_one_shot_error_does_not_grow_over_the_period():
    """The stable subspace carried backward: the error at t = T is no larger than at t = 0 (forward
    propagation grew it by orders of magnitude)."""
    pb = rotated_problem("unstable", 5, 2, 3.0, (1, 2), seed=11, instability=3.0)
    sol = solve_one_shot(pb, pb.Q, pb.R, steps=800)
    err = relative_error(sol.P, pb.exact_P(sol.t))
    assert err.max() <= 1e-8
    assert err[-1] <= 10 * err[0] + 1e-13


def test_fallback_is_reported():
    """Multipliers spread over ~30 decades: the one-shot's Schur form of the product refuses; the
    default solver falls back to orthogonal iteration, says so, and still meets the exact solution."""
    pb = rotated_problem("spread", 4, 2, 6.0, (1,), seed=7, instability=6.0)
    with pytest.raises(Exception, match="one-shot|ill-conditioned|expected"):
        solve_one_shot(pb, pb.Q, pb.R, steps=1200)
    sol = solve_periodic_riccati(pb, pb.Q, pb.R, steps=1200)
    assert sol.method == "orthogonal iteration"
    assert sol.fallback is not None and sol.fallback.startswith("one-shot refused")
    assert relative_error(sol.P, pb.exact_P(sol.t)).max() <= 1e-8


def test_magnus_step_maps_are_symplectic_and_sixth_order():
    pb = FAMILY[3]
    H = hamiltonian(pb, pb.Q, np.linalg.inv(pb.R))
    t = np.linspace(0.0, pb.period, 41)
    E = magnus_exponentials(H, t)
    m = pb.A0.shape[0]
    J = np.block([[np.zeros((m, m)), np.eye(m)], [-np.eye(m), np.zeros((m, m))]])
    np.testing.assert_allclose(np.swapaxes(E, 1, 2) @ J @ E, np.broadcast_to(J, E.shape), atol=1e-12)
    np.testing.assert_allclose(symplectic_inverse(E) @ E, np.broadcast_to(np.eye(2 * m), E.shape), atol=1e-11)
    # order: the one-period product on N and 2N steps against 8N steps
    def monodromy(N):
        Ek = magnus_exponentials(H, np.linspace(0.0, pb.period, N + 1))
        Phi = np.eye(2 * m)
        for e in Ek:
            Phi = e @ Phi
        return Phi

    ref = monodromy(640)
    e1 = np.abs(monodromy(40) - ref).max()
    e2 = np.abs(monodromy(80) - ref).max()
    assert 40 < e1 / e2 < 90  # 2^6 = 64
