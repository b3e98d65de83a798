"""The model-based state estimator of a walk fed by noisy, delayed sensors (semiquad.estimation.state_estimator)."""

from __future__ import annotations

import numpy as np
import pytest
from scipy.linalg import solve_discrete_are

from semiquad.engine import walk_mujoco
from semiquad.engine.start import start_state
from semiquad.estimation.state_estimator import EstimatorError, StateEstimator
from semiquad.walk import design_walk

DT = 1e-3
MODE = "hind"  # the synthetic runs stand on the hind foot


@pytest.fixture(scope="module")
def plan():
    return design_walk()


def _holding_torque(model, X, dX):
    """The torque (4,) that comes closest to rest at (X, dX) on the stance foot (least squares of
    ddX(u) = ddX(0) + A u = 0; the unactuated ankle still tips, slowly)."""
    a0 = model.solve(X, dX, np.zeros(4), MODE).ddX
    A = np.column_stack([model.solve(X, dX, e, MODE).ddX - a0 for e in np.eye(4)])
    return -np.linalg.lstsq(A, a0, rcond=None)[0]


def _truth(model, X, dX, u, bias, steps):
    """States k = 0..steps of the discretized model (the filter's own) with a constant acceleration error."""
    Xs, dXs = [X], [dX]
    for _ in range(steps):
        a = model.solve(X, dX, u, MODE).ddX + bias
        X, dX = X + DT * dX + 0.5 * DT * DT * a, dX + DT * a
        Xs.append(X)
        dXs.append(dX)
    return np.array(Xs), np.array(dXs)


def test_the_covariance_settles_on_the_steady_state_kalman_filters(plan):
    """The filter's 3 x 3 covariance recursion (one prediction, one update per sample) settles on the
    posterior of scipy's discrete algebraic Riccati solution for the same F, Q, H, R; the gain used
    from then on is that solution's."""
    est = StateEstimator(plan.model, DT, noise=1e-3, velocity_noise=1e-2)
    X, dX = start_state(plan, plan.robot.params)
    n = 0
    while not est._settled and n < 5000:
        est.update(X, dX, np.zeros(4), "hind")
        n += 1
    assert 300 < n < 5000  # measured: 1263 samples
    H = np.hstack([np.eye(2), np.zeros((2, 1))])
    Pp = solve_discrete_are(est.F.T, H.T, est.Q["single"], est.R)
    P = Pp - Pp @ H.T @ np.linalg.solve(H @ Pp @ H.T + est.R, H @ Pp)
    assert np.allclose(est.P, P, rtol=1e-5, atol=1e-18)  # measured: 5.7e-7
    M = est.F @ est.P @ est.F.T + est.Q["single"]  # the recursion's next gain, from its own covariance
    K = M @ H.T @ np.linalg.inv(H @ M @ H.T + est.R)
    assert np.allclose(est._steady["single"], K, rtol=1e-5)  # measured: 3e-8


def test_on_the_models_own_motion_it_removes_most_of_the_noise_and_learns_the_bias(plan):
    """The robot on its stance foot under a fixed torque (1.5 s) with a constant acceleration error of
    0.2 rad/s^2 on each coordinate: after 0.8 s the estimate's errors are a fraction of the sensors'
    noise (measured: X 8e-5 against 1e-3, dX 3.7e-3 against 1e-2), and by the end the filter has
    learned the bias (measured 0.095-0.21 per coordinate, 0.18 on average)."""
    model = plan.model
    X0, dX0 = start_state(plan, plan.robot.params)
    u = _holding_torque(model, X0, dX0)
    bias = np.full(7, 0.2)
    Xs, dXs = _truth(model, X0, dX0, u, bias, 1500)
    rng = np.random.default_rng(3)
    est = StateEstimator(model, DT, noise=1e-3, velocity_noise=1e-2)
    ex, ev = [], []
    for k in range(len(Xs)):
        X, dX = est.update(Xs[k] + rng.normal(0, 1e-3, 7), dXs[k] + rng.normal(0, 1e-2, 7), u, MODE)
        if k >= 800:
            ex.append(X - Xs[k])
            ev.append(dX - dXs[k])
    assert np.std(ex) < 0.25e-3 and np.std(ev) < 0.5e-2
    assert np.abs(np.mean(ex)) < 1e-4 and np.abs(np.mean(ev)) < 1e-3
    assert abs(np.mean(est.bias) - 0.2) < 0.04 and np.all(est.bias > 0.08) and np.all(est.bias < 0.3)


def test_with_a_delay_the_estimate_is_carried_to_the_present(plan):
    """Fed the previous sample's measurement and the torque applied since, the estimate follows the
    present state; without the torque since (ahead=None) it lags by a sample, dX by ~ h a."""
    model = plan.model
    X0, dX0 = start_state(plan, plan.robot.params)
    Xs, dXs = _truth(model, X0, dX0, np.zeros(4), np.zeros(7), 600)
    rng = np.random.default_rng(4)
    est = StateEstimator(model, DT, noise=1e-4, velocity_noise=1e-3)
    lag = StateEstimator(model, DT, noise=1e-4, velocity_noise=1e-3)
    now, late = [], []
    for k in range(1, len(Xs)):
        zx, zv = Xs[k - 1] + rng.normal(0, 1e-4, 7), dXs[k - 1] + rng.normal(0, 1e-3, 7)
        _, dX = est.update(zx, zv, np.zeros(4), MODE, ahead=np.zeros(4))
        _, dXl = lag.update(zx, zv, np.zeros(4), MODE)
        if k >= 300:
            now.append(dX - dXs[k])
            late.append(dXl - dXs[k])
    assert np.abs(np.mean(now, axis=0)).max() < 0.3 * np.abs(np.mean(late, axis=0)).max()


def test_bad_settings_are_refused(plan):
    for kw in (dict(noise=0.0), dict(velocity_noise=-1.0), dict(accel_noise=float("nan")), dict(bias_noise=0.0)):
        args = dict(noise=1e-3, velocity_noise=1e-2) | kw
        with pytest.raises(EstimatorError):
            StateEstimator(plan.model, DT, **args)
    with pytest.raises(EstimatorError):
        StateEstimator(plan.model, 0.0, noise=1e-3, velocity_noise=1e-2)


def test_in_mujoco_the_estimate_of_the_single_support_is_several_times_closer_than_the_sensors(plan, monkeypatch):
    """Noise 1e-3 rad (1e-2 rad/s) with the one-sample delay, the first step's single support (2.3 s)
    in MuJoCo: the stance chain's theta and dtheta fed to the controller against the plant's true
    present state. Measured: theta errors 1.5e-4 rad against the raw measurement's 1.7e-3, dtheta
    2.5e-3 rad/s against 1.7e-2 (the present raw measurement, without the delay). Whether a noisy walk goes on
    is chaotic (docs/mujoco.md, "Sensor noise"); this is what the walks rest on."""
    import semiquad.engine.sensing as sensing

    rows = []
    original = sensing.Sensors.sample

    def sample(self, contact):
        now, seen = original(self, contact)
        X, dX = self.plant.state()
        if contact == "hind":
            rows.append((np.dot(THETA, X), np.dot(THETA, dX), np.dot(THETA, seen.X), np.dot(THETA, seen.dX),
                         np.dot(THETA, self.prev.X), np.dot(THETA, self.prev.dX)))
        return now, seen

    THETA = np.array([0, 0, 1, 1, 1, 0, 0], dtype=float)  # the hind stance's theta (eq. 29)
    monkeypatch.setattr(sensing.Sensors, "sample", sample)
    res = walk_mujoco(plan, 1, noise=1e-3, delay=True, seed=0, record_dt=1.0)
    assert res.settings["estimate"] is True and len(res.touchdowns) == 1
    r = np.array(rows)
    assert len(r) > 2000
    est_th, est_dth = np.std(r[:, 2] - r[:, 0]), np.std(r[:, 3] - r[:, 1])
    raw_th, raw_dth = np.std(r[:, 4] - r[:, 0]), np.std(r[:, 5] - r[:, 1])
    assert raw_th > 1.5e-3 and raw_dth > 1.5e-2  # sqrt(3) x the noise on each entry
    assert est_th < 0.15 * raw_th and est_dth < 0.25 * raw_dth, (est_th, raw_th, est_dth, raw_dth)  # 0.09, 0.15
