"""Periodic Riccati solvers (section 5.2): residuals, periodicity, agreement, errors."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_continuous_are

from semiquad.control.riccati import (
    NoStabilizingSolutionError,
    RiccatiError,
    closed_loop_multipliers,
    solve_backward,
    solve_one_shot,
    solve_periodic_riccati,
    transverse_weights,
)
from semiquad.control.transverse import transverse_linearization
from semiquad.errors import SemiQuadError
from semiquad.vhc.gait import thesis_sets
from semiquad.vhc.orbit import periodic_orbit


class Sampled:
    """A periodic system given by functions of t (vectorized)."""

    def __init__(self, period, A, B):
        self.period, self._A, self._B = period, A, B

    def A(self, t):
        return self._A(np.atleast_1d(np.asarray(t, float)))

    def B(self, t):
        return self._B(np.atleast_1d(np.asarray(t, float)))


@pytest.fixture(scope="module")
def c1_lin(semiquad_robot):
    return transverse_linearization(periodic_orbit(semiquad_robot, thesis_sets()["C1"], 2.895), samples=400)


@pytest.fixture(scope="module")
def c1_one_shot(c1_lin):
    return solve_one_shot(c1_lin, steps=300)


def test_time_invariant_case_is_the_algebraic_riccati_solution(rng):
    m, p = 4, 2
    A0 = rng.normal(size=(m, m)) - 1.5 * np.eye(m)  # the backward baseline converges in a few periods
    B0 = rng.normal(size=(m, p))
    Q = np.diag(rng.uniform(0.5, 2.0, m))
    R = np.diag(rng.uniform(0.5, 2.0, p))
    sys_ = Sampled(2.0, lambda t: np.broadcast_to(A0, t.shape + A0.shape), lambda t: np.broadcast_to(B0, t.shape + B0.shape))
    P_are = solve_continuous_are(A0, B0, Q, R)
    for sol in (solve_one_shot(sys_, Q, R, steps=100), solve_backward(sys_, Q, R, steps=100)):
        np.testing.assert_allclose(sol.P, np.broadcast_to(P_are, sol.P.shape), rtol=1e-6, atol=1e-8)
        mu = np.exp(np.linalg.eigvals(A0 - B0 @ np.linalg.solve(R, B0.T @ P_are)) * 2.0)
        np.testing.assert_allclose(np.sort(np.abs(sol.multipliers)), np.sort(np.abs(mu)), rtol=1e-5)


def test_one_shot_on_c1(c1_lin, c1_one_shot):
    s = c1_one_shot
    m = c1_lin.n_states
    assert s.residual < 1e-4
    assert s.periodicity < 1e-6
    assert s.multipliers.shape == (m,)
    assert np.all(np.abs(s.multipliers) < 1.0)
    # the Hamiltonian's stable multipliers are the closed loop's (section 5.2)
    inside = np.sort(np.abs(s.hamiltonian_multipliers))[:m]
    np.testing.assert_allclose(np.sort(np.abs(s.multipliers)), inside, rtol=1e-3)
    # symplectic monodromy: multipliers come in pairs mu, 1/mu
    h = np.sort(np.abs(s.hamiltonian_multipliers))
    np.testing.assert_allclose(h[:m] * h[::-1][:m], 1.0, rtol=1e-6)
    # P symmetric positive definite along the period
    np.testing.assert_allclose(s.P, np.swapaxes(s.P, 1, 2), atol=1e-9 * np.abs(s.P).max())
    assert np.linalg.eigvalsh(s.P).min() > 0


def test_solvers_agree_on_c1(c1_lin, c1_one_shot):
    b = solve_backward(c1_lin, steps=300)
    assert b.residual < 1e-4 and b.periodicity < 1e-6
    scale = np.abs(c1_one_shot.P).max(axis=(1, 2))[:, None, None]
    np.testing.assert_allclose(b.P / scale, c1_one_shot.P / scale, atol=1e-6)
    np.testing.assert_allclose(np.abs(b.multipliers), np.abs(c1_one_shot.multipliers), rtol=1e-4)


def test_gain_interpolation_and_multipliers(c1_lin, c1_one_shot):
    K = c1_one_shot.gain(c1_one_shot.t[:5])
    np.testing.assert_allclose(K, c1_one_shot.K[:5], atol=1e-10 * np.abs(c1_one_shot.K).max())
    mu = closed_loop_multipliers(c1_lin, c1_one_shot.gain, steps=600)
    np.testing.assert_allclose(np.abs(mu), np.abs(c1_one_shot.multipliers), rtol=1e-4)


def _modified(lin, first_row_A, zero_b1=True):
    def A(t):
        a = lin.A(t).copy()
        a[..., 0, :] = first_row_A
        return a

    def B(t):
        b = lin.B(t).copy()
        if zero_b1:
            b[..., 0, :] = 0.0
        return b

    return Sampled(lin.period, A, B)


def test_uncontrollable_neutral_mode_raises(c1_lin):
    """I decoupled from y and v: its multiplier 1 stays on the unit circle."""
    sys_ = _modified(c1_lin, np.zeros(c1_lin.n_states))
    with pytest.raises(NoStabilizingSolutionError, match="multipliers") as e:
        solve_one_shot(sys_, steps=100)
    assert isinstance(e.value, SemiQuadError) and isinstance(e.value, RuntimeError)
    assert np.any(np.isclose(np.abs(e.value.multipliers), 1.0, atol=1e-6))


def test_uncontrollable_unstable_mode_raises(c1_lin):
    row = np.zeros(c1_lin.n_states)
    row[0] = 0.5  # I' = 0.5 I: unstable and out of reach of v
    with pytest.raises(NoStabilizingSolutionError, match="singular"):
        solve_one_shot(_modified(c1_lin, row), steps=100)


def test_weight_shapes_are_checked(c1_lin):
    Q, R = transverse_weights(5)
    with pytest.raises(RiccatiError, match=r"Q; expected \(9, 9\) but found \(8, 8\)"):
        solve_one_shot(c1_lin, Q[:8, :8], R)
    with pytest.raises(RiccatiError, match="positive definite"):
        solve_one_shot(c1_lin, Q, -R)


def test_orthogonal_iteration_agrees_on_c1_and_rescues_c2(semiquad_robot, c1_lin, c1_one_shot):
    """Backward orthogonal iteration: the same P as the one-shot on C1; on C2, whose monodromy spreads
    over ~44 decades, the one-shot refuses, naming lost precision as the cause, and the iteration
    matches backward integration of eq. (64)."""
    from semiquad.control.riccati import solve_orthogonal
    from semiquad.vhc import reduced as rd

    orth = solve_orthogonal(c1_lin, steps=len(c1_one_shot.t) - 1)
    np.testing.assert_allclose(orth.P, c1_one_shot.P, rtol=1e-6, atol=1e-6 * np.abs(c1_one_shot.P).max())
    assert np.all(np.abs(orth.multipliers) < 1)
    c1 = thesis_sets()["C1"]
    turn = rd.half_swing(semiquad_robot, c1, 2.895).theta_end
    lin2 = transverse_linearization(periodic_orbit(semiquad_robot, thesis_sets()["C2"], turn), samples=400)
    # C2's monodromy reaches |mu| ~ 8e43: its stable multipliers (~1e-44) are below round-off, and the
    # one-shot says that this is lost precision, not a missing solution
    with pytest.raises(NoStabilizingSolutionError, match="lost the stable multipliers to round-off") as refused:
        solve_periodic_riccati(lin2, method="one_shot")
    assert np.abs(refused.value.multipliers).max() > 1e30
    robust = solve_periodic_riccati(lin2)
    # a fallback is never silent, and it carries the one-shot's reason
    assert robust.method == "orthogonal iteration" and "lost precision" in robust.fallback
    back = solve_backward(lin2)
    np.testing.assert_allclose(robust.P[0], back.P[0], rtol=1e-5, atol=1e-5 * np.abs(back.P[0]).max())
    assert np.all(np.abs(robust.multipliers) < 1) and robust.residual < 1e-5


def test_one_entry_point_runs_each_method_and_refuses_unknown_ones(c1_lin, c1_one_shot):
    """solve_periodic_riccati(method=...): 'one_shot', 'orthogonal' and 'backward' give the same P(t) over
    the whole period on C1 (each against the one-shot); an unknown method or options for 'auto' are refused."""
    steps = len(c1_one_shot.t) - 1
    for method, name in (("one_shot", "one-shot"), ("orthogonal", "orthogonal iteration"), ("backward", "backward")):
        sol = solve_periodic_riccati(c1_lin, method=method, steps=steps)
        assert sol.method == name and sol.fallback is None
        np.testing.assert_allclose(sol.P, c1_one_shot.P, rtol=1e-5, atol=1e-5 * np.abs(c1_one_shot.P).max())
    with pytest.raises(RiccatiError, match=r"method: expected one of \('auto', 'one_shot', 'orthogonal', 'backward'\)"):
        solve_periodic_riccati(c1_lin, method="schur")  # type: ignore[arg-type]
    with pytest.raises(RiccatiError, match="takes no options"):
        solve_periodic_riccati(c1_lin, tol=1e-9)


def test_sweeps_that_stall_at_round_off_say_so(c1_lin):
    """Asked for a subspace gap below what double precision resolves, orthogonal iteration stops with a
    message that names lost precision, not a multiplier on the unit circle."""
    with pytest.raises(NoStabilizingSolutionError, match="stalled at round-off") as e:
        solve_periodic_riccati(c1_lin, method="orthogonal", steps=100, tol=1e-30, max_periods=12)
    assert "on or near the unit circle" not in str(e.value)


def test_the_default_one_shot_picks_its_steps_for_the_requested_accuracy(c1_lin):
    """steps=None: the one-shot method doubles its grid from 100 steps until its own error estimate
    (sixth-order Magnus: max |P_N - P_N/2| / 63, relative) is at most 1e-10; checked against a
    1600-step solution at every common grid time over the whole period, and refused where no grid up
    to max_steps can meet the accuracy asked."""
    auto = solve_periodic_riccati(c1_lin)
    assert auto.method == "one-shot" and auto.error_estimate is not None and auto.error_estimate <= 1e-10
    ref = solve_one_shot(c1_lin, steps=1600)
    k = 1600 // (len(auto.t) - 1)
    np.testing.assert_allclose(auto.t, ref.t[::k], rtol=0, atol=1e-12)
    err = np.max(np.abs(auto.P - ref.P[::k])) / np.abs(ref.P).max()
    assert err < 2e-10, err  # the accuracy asked, and the reference's own ~1.5e-11
    assert solve_one_shot(c1_lin, steps=100).error_estimate is None  # a grid given: no estimate
    with pytest.raises(RiccatiError, match="no grid of at most 200 steps meets rtol = 1e-16"):
        solve_one_shot(c1_lin, rtol=1e-16, max_steps=200)
