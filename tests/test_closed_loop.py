"""Closed loop on the full dynamics (sections 5.3, 6): contraction, constraints held, PD comparison."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.control.closed_loop import simulate, start_state
from semiquad.control.controller import ClosedLoopError, design_controller
from semiquad.control.pd import ConstraintPD
from semiquad.control.region import region_of_attraction
from semiquad.vhc.gait import thesis_sets


@pytest.fixture(scope="module")
def controller(semiquad_robot):
    return design_controller(semiquad_robot, thesis_sets()["C1"], 2.895, steps=200, samples=400)


def test_closed_loop_acceleration_is_the_robot_dynamics(semiquad_robot, controller, rng):
    o = controller.orbit
    q, dq = o.state(rng.uniform(0, o.period, 4))
    q = q + rng.normal(0, 0.05, q.shape)
    u, ddq = controller.closed_loop(np.zeros(4), q, dq)
    np.testing.assert_allclose(ddq, semiquad_robot.forward_dynamics(q, dq, u), rtol=1e-10, atol=1e-10)


def test_contracts_from_small_offset(controller):
    o = controller.orbit
    q0, dq0 = start_state(o, q_offset=np.r_[0.0, 0.03, -0.02, 0.0, 0.01])
    run = simulate(o, controller, q0, dq0, periods=3, samples_per_period=60)
    assert run.status == "ok"
    d = [p.end_distance for p in run.periods]
    I = [p.max_abs_I for p in run.periods]
    y = [p.max_abs_y for p in run.periods]
    start = float(o.distance(q0, dq0))
    assert d[0] < start and d[1] < d[0]
    assert d[2] < 2e-5  # at the floor of Orbit.distance (chord error of its 512 samples)
    assert I[2] < I[1] < I[0]
    assert y[2] < y[1] < y[0]
    # constraints held: after the first period |y| stays far below the initial offset
    assert y[1] < 0.1 * 0.03


def test_pd_holds_constraints_but_not_the_orbit(semiquad_robot, controller):
    """Section 6: PD keeps y small, but I (the orbit's amplitude) is not restored."""
    o = controller.orbit
    q0, dq0 = start_state(o, dq_offset=np.r_[0.01, 0.0, 0.0, 0.0, 0.0])
    pd = ConstraintPD(semiquad_robot, o.cs, kp=25.0, kd=10.0)
    runs = {c.name: simulate(o, c, q0, dq0, periods=3, samples_per_period=60) for c in (controller, pd)}
    tl, p = runs[controller.name], runs[pd.name]
    assert p.periods[-1].max_abs_y < 1e-3  # constraints held
    assert p.periods[-1].end_abs_I > 0.5 * abs(p.I[0])  # I not restored
    assert tl.periods[-1].end_abs_I < 0.1 * abs(tl.I[0])
    assert tl.periods[-1].max_distance < 0.5 * p.periods[-1].max_distance


def test_region_of_attraction_is_seeded(controller):
    kw = dict(samples=4, amplitude=0.02, scan=(0.02,), joints=[1], periods=2.0, tol=5e-2, seed=3)
    a = region_of_attraction(controller.orbit, controller, **kw)
    b = region_of_attraction(controller.orbit, controller, **kw)
    np.testing.assert_array_equal(a.offsets, b.offsets)
    assert a.fraction == b.fraction
    assert a.safe_offset.shape == (5,) and np.isnan(a.safe_offset[0]) and a.safe_offset[1] == 0.02


def test_bad_schedule_raises(controller):
    with pytest.raises(ClosedLoopError, match="'time' or 'projection'"):
        controller.with_schedule("clock")


# --- honest status: every way of diverging is reported, never 'ok' ---------------------------------


class _Zero:
    """No torque: the robot falls."""

    name = "zero torque"

    def __init__(self, n):
        self.n = n

    def torque(self, t, q, dq):
        return np.zeros(np.shape(q)[:-1] + (self.n - 1,))


def _assert_diverged(run, words):
    assert run.status == "diverged", run.summary
    assert words in run.reason
    assert run.summary.startswith("diverged: ")
    # the samples end before the divergence; periods only complete ones
    assert run.t.size == 0 or run.t[-1] <= float(run.reason.rsplit("t = ", 1)[1].split(" s")[0]) + 1e-9
    # where: the last sample of the motion (semiquad.status)
    assert run.where.t == (float(run.t[-1]) if run.t.size else 0.0) and run.where.step is None


def test_leaving_the_theta_range_is_diverged(semiquad_robot, controller):
    o = controller.orbit
    run = simulate(o, _Zero(semiquad_robot.n), *start_state(o), periods=2, samples_per_period=40)
    _assert_diverged(run, "theta range")
    assert run.t[-1] < 2 * o.period
    assert len(run.periods) < 2


def test_non_finite_state_is_diverged(controller):
    o = controller.orbit
    q0, dq0 = start_state(o)
    dq0 = dq0.copy()
    dq0[2] = np.nan
    run = simulate(o, controller, q0, dq0, periods=1, samples_per_period=20)
    _assert_diverged(run, "non-finite")
    assert run.t.size == 0 and run.periods == ()


def test_speed_beyond_the_bound_is_diverged(controller):
    from semiquad.control.closed_loop import Limits

    o = controller.orbit
    q0, dq0 = start_state(o, q_offset=np.r_[0.0, 0.03, 0.0, 0.0, 0.0])
    run = simulate(o, controller, q0, dq0, periods=1, samples_per_period=40, limits=Limits(speed=0.05))
    _assert_diverged(run, "speed")
    assert np.abs(run.dq).max() < 0.05


def test_effort_beyond_the_bound_is_diverged(controller):
    from semiquad.control.closed_loop import Limits

    o = controller.orbit
    q0, dq0 = start_state(o, q_offset=np.r_[0.0, 0.03, 0.0, 0.0, 0.0])
    free = simulate(o, controller, q0, dq0, periods=1, samples_per_period=40)
    u = np.abs(free.u).max(axis=1)
    bound = 0.5 * (u[0] + u.max())  # reached after the start
    run = simulate(o, controller, q0, dq0, periods=1, samples_per_period=40, limits=Limits(effort=bound))
    _assert_diverged(run, "torque")
    assert 0 < run.t.size < free.t.size and np.abs(run.u).max() < bound


def test_batch_reports_each_start(semiquad_robot, controller):
    from semiquad.control.closed_loop import simulate_batch

    o = controller.orbit
    q0, dq0 = start_state(o, q_offset=np.r_[0.0, 0.02, 0.0, 0.0, 0.0])
    bad = dq0.copy()
    bad[0] = np.inf
    run = simulate_batch(o, controller, np.stack([q0, q0]), np.stack([dq0, bad]), periods=1, samples_per_period=10)
    assert run.status == ("ok", "diverged") and run.reason[0] == "" and "non-finite" in run.reason[1]
    assert run.valid[0] == run.t.size and run.valid[1] == 0


def test_a_run_with_progress_is_the_same_run_and_stops_between_pieces(controller):
    """The run goes a quarter period at a time (the library's convention): the same motion as one
    solve_ivp over the whole run to the integrator's tolerance, a report per piece, and a set cancel
    stops it there."""
    import threading

    from scipy.integrate import solve_ivp

    from semiquad.control.closed_loop import closed_loop_rhs
    from semiquad.progress import Cancelled

    o = controller.orbit
    q0, dq0 = start_state(o, q_offset=[0.0, 0.05, 0.0, 0.0, 0.0])
    rhs = closed_loop_rhs(o.robot, controller, *o.theta_range, 1, speed_limit=50.0)
    t = np.linspace(0.0, o.period, 41)
    whole = solve_ivp(rhs, (0.0, o.period), np.r_[q0, dq0], method="DOP853", rtol=1e-7, atol=1e-9, t_eval=t)
    seen: list[float] = []
    pieces = simulate(controller.orbit, controller, q0, dq0, periods=1.0, samples_per_period=40,
                      progress=lambda f, m: seen.append(f), cancel=threading.Event())
    np.testing.assert_allclose(pieces.t, whole.t, atol=1e-12)
    np.testing.assert_allclose(pieces.q, whole.y[:5].T, atol=1e-5)
    assert seen == pytest.approx([0.25, 0.5, 0.75, 1.0]) and pieces.status == "ok"
    stop = threading.Event()
    with pytest.raises(Cancelled):
        simulate(controller.orbit, controller, q0, dq0, periods=1.0, cancel=stop,
                 progress=lambda f, m: stop.set())  # cancelled after the first quarter period


class _ChattersAbove:
    """The transverse controller, except that a start whose q2 is above ``q2`` gets a bang-bang torque
    -U sign(dq2) on the first motor: a sliding mode on dq2 = 0 that no step size resolves."""

    name = "chatters"

    def __init__(self, controller, q2):
        self.c, self.q2 = controller, q2

    def torque(self, t, q, dq):
        u = np.array(self.c.torque(t, q, dq), dtype=float)
        bang = np.asarray(q)[..., 1] > self.q2
        u[bang] = 0.0
        u[bang, 0] = -200.0 * np.sign(np.asarray(dq)[bang, 1])
        return u


def test_a_start_that_stalls_the_integrator_fails_alone(controller):
    """A chattering start spends the evaluation budget: it ends 'failed' with the reason, its samples stop
    where it was frozen, and the other start of the batch runs as it would alone."""
    from semiquad.control.closed_loop import Limits, simulate_batch

    o = controller.orbit
    q_rest = o.state(0.0)[0]
    chat = _ChattersAbove(controller, q_rest[1] + 0.5)
    (qa, dqa), (qb, dqb) = (start_state(o, q_offset=[0.0, d, 0.0, 0.0, 0.0]) for d in (0.8, 0.02))
    limits = Limits(evaluations=3000)
    run = simulate_batch(o, chat, np.stack([qa, qb]), np.stack([dqa, dqb]), periods=0.5, samples_per_period=40,
                         limits=limits)
    assert run.status == ("failed", "ok"), run.reason
    assert "stalled" in run.reason[0] and "3000" in run.reason[0]
    assert run.valid[0] < run.t.size and run.valid[1] == run.t.size
    alone = simulate(o, chat, qb, dqb, periods=0.5, samples_per_period=40, limits=limits)
    np.testing.assert_allclose(run.q[:, 1], alone.q, atol=1e-6)
    single = simulate(o, chat, qa, dqa, periods=0.5, samples_per_period=40, limits=limits)
    assert single.status == "failed" and "stalled" in single.reason and not single.summary.startswith("ok")
