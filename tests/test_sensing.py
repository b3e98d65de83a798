"""What the walk's controller is given each sample (semiquad.engine.sensing): delay and torque bookkeeping."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.engine.mujoco_plant import Measurement
from semiquad.engine.sensing import Sensors


class _Plant:
    """Sample k measures X = k (every entry), dX = 10 k, at t = k ms."""

    def __init__(self):
        self.k = 0

    def measure(self, rng=None, noise=0.0, velocity_noise=0.0):
        k = self.k
        self.k += 1
        return Measurement(1e-3 * k, np.full(7, float(k)), np.full(7, 10.0 * k), np.zeros(2), np.zeros(2))


class _Spy:
    """Records each update's measurement, torques and flags; returns the measurement."""

    def __init__(self):
        self.calls = []

    def update(self, X, dX, applied, contact, ahead=None, contact_ahead=None, predict=True):
        self.calls.append((float(X[0]), None if applied is None else float(applied[0]),
                           None if ahead is None else float(ahead[0]), predict))
        return np.asarray(X), np.asarray(dX)


def _run(delay, estimator, samples=5):
    plant = _Plant()
    first = plant.measure()
    s = Sensors(plant, np.random.default_rng(0), 0.0, 0.0, delay, estimator, first)
    seen, since = [], []
    for k in range(samples):
        _, meas = s.sample("hind")
        seen.append(float(meas.X[0]))
        since.append(float(s.since()[0]))
        s.applied(np.full(4, 100.0 + k))  # the torque of period k
    return seen, since


@pytest.mark.parametrize("delay", [False, True])
def test_the_estimator_gets_each_measurement_with_the_torque_that_led_to_it(delay):
    """Without the delay the measurement at k follows period k-1's torque; with it, the measurement
    is sample k-1's (the start's twice: no prediction between those two), the torque that led to it
    period k-2's, and the one to carry it to the present period k-1's."""
    spy = _Spy()
    seen, since = _run(delay, spy)
    calls = spy.calls
    if not delay:
        assert seen == [1.0, 2.0, 3.0, 4.0, 5.0]
        assert [c[1] for c in calls[1:]] == [100.0, 101.0, 102.0, 103.0]
        assert all(c[2] is None and c[3] for c in calls)
    else:
        assert seen == [0.0, 1.0, 2.0, 3.0, 4.0]  # the start (t = 0), then sample 0 (t = 0 too), ...
        assert [c[3] for c in calls] == [False, False, True, True, True]  # sample 1: the same instant
        assert [c[2] for c in calls] == [None, 100.0, 101.0, 102.0, 103.0]  # carried by the last torque
        assert [c[1] for c in calls[2:]] == [100.0, 101.0, 102.0]  # led to the measured instant
    # the observer's torque since the previous seen instant: the last period's, since the estimate is
    # of the present one even with the delay
    assert since == [0.0, 100.0, 101.0, 102.0, 103.0]


def test_without_an_estimator_the_delay_hands_over_the_previous_sample():
    seen, since = _run(True, None)
    assert seen == [0.0, 1.0, 2.0, 3.0, 4.0]
    assert since == [0.0, 0.0, 100.0, 101.0, 102.0]  # the raw late measurement: the period before the last
    seen, since = _run(False, None)
    assert seen == [1.0, 2.0, 3.0, 4.0, 5.0] and since == [0.0, 100.0, 101.0, 102.0, 103.0]
