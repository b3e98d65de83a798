"""The phase speed fed to the controller from noisy velocities (semiquad.estimation.noisy_speed)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.estimation.noisy_speed import THETA_ROWS, theta_speed_variance, unbiased_speed
from semiquad.walk import design_walk
from semiquad.walk.stance import stance_floats


@pytest.mark.parametrize("stance", ["hind", "front"])
def test_the_theta_rows_are_the_stance_maps_speed(stance):
    """dtheta of eq. (29) (and its reversed chain) is THETA_ROWS . dX for any X, dX."""
    rng = np.random.default_rng(1)
    for _ in range(5):
        X, dX = rng.normal(size=7), rng.normal(size=7)
        _, dq = stance_floats(X.tolist(), dX.tolist(), stance, 2.9)
        assert dq[0] == pytest.approx(float(np.dot(THETA_ROWS[stance], dX)), abs=1e-12)
    assert theta_speed_variance(stance, 1e-3) == pytest.approx(3e-6)


def test_the_unbiased_square_has_the_true_mean_and_keeps_dy():
    """Over many noisy samples the mean of dtheta'^2 is dtheta^2 (the raw square is dtheta^2 + var);
    dy = dq_{2..n} - Phi'_{2..n} dtheta is the measured one; a zero variance changes nothing."""
    plan = design_walk()
    orb = plan.controllers[1].orbit
    theta, true = 2.85, 0.03
    tangent = orb.cs.dq_dtheta(theta)
    sd = 0.01
    rng = np.random.default_rng(0)
    raw, fixed = [], []
    for e in rng.normal(0.0, sd, 40000):
        dq = (tangent * (true + e) + np.array([0, 0.01, -0.02, 0.03, 0.0])).tolist()
        out = unbiased_speed(dq, sd * sd, tangent)
        raw.append(dq[0] ** 2)
        fixed.append(out[0] ** 2)
        dy_in = np.array(dq[1:]) - tangent[1:] * dq[0]
        dy_out = np.array(out[1:]) - tangent[1:] * out[0]
        np.testing.assert_allclose(dy_out, dy_in, atol=1e-15)
    se = 4 * true * sd / np.sqrt(len(raw)) + 3 * sd * sd / np.sqrt(len(raw))
    assert np.mean(raw) - true**2 == pytest.approx(sd * sd, abs=4 * se)
    assert abs(np.mean(fixed) - true**2) < 4 * se
    dq = [0.02, 0.1, 0.2, 0.3, 0.4]
    assert unbiased_speed(dq, 0.0, tangent) == dq


def test_at_rest_the_clamp_leaves_half_the_bias():
    """dtheta = 0 (a turning point): the mean of dtheta'^2 is 2 phi(1) var = 0.484 var, not 0 (the raw
    square's mean: var). At dtheta = sd the clamp's bias is 0.3 var (the raw: var); at 3 sd, nothing."""
    tangent = np.array([1.0, 2.0, -1.0, 0.5, 0.3])
    sd, rng = 0.01, np.random.default_rng(2)
    for k, lo, hi in ((0, 0.46, 0.51), (1, 0.25, 0.36), (3, -0.05, 0.05)):
        e = rng.normal(0.0, sd, 40000)
        fed = np.array([unbiased_speed([k * sd + x, 0.0, 0.0, 0.0, 0.0], sd * sd, tangent)[0] for x in e])
        bias = np.mean(fed**2) / (sd * sd) - k * k
        assert lo < bias < hi, (k, bias)
