"""Thesis section 6 and Figures 13-15 with the SHIPPED defaults (no weights passed anywhere).

Each test fails if the claim does not hold for what a new user gets from design_controller(...)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.control.closed_loop import simulate, start_state
from semiquad.control.controller import design_controller
from semiquad.control.riccati import DEFAULT_WEIGHTS
from semiquad.control.tuning import tune_weights
from semiquad.vhc.gait import thesis_sets


@pytest.fixture(scope="module")
def shipped(semiquad_robot):
    return design_controller(semiquad_robot, thesis_sets()["C1"], 2.895)


def _offset(n, j, a):
    o = np.zeros(n)
    o[j] = a
    return o


def test_figure_13_small_offset_converges(shipped):
    o = shipped.orbit
    q0, dq0 = start_state(o, q_offset=_offset(o.cs.n, 1, 0.05))
    run = simulate(o, shipped, q0, dq0, periods=4, samples_per_period=60)
    assert run.status == "ok", run.summary
    y = [p.max_abs_y for p in run.periods]
    d = [p.end_distance for p in run.periods]
    assert all(b < a for a, b in zip(y, y[1:]))
    assert d[-1] < 1e-3 * float(o.distance(q0, dq0))


def test_figures_14_15_one_radian_on_q2_converges_within_four_periods(shipped):
    """'very close to the desired one within 3-4 periods': max|y| < 1e-2 by the 4th period of C1 on the
    projection schedule, and it keeps contracting afterwards."""
    o = shipped.orbit
    run = simulate(o, shipped, *start_state(o, q_offset=_offset(o.cs.n, 1, 1.0)), periods=5, samples_per_period=60)
    assert run.status == "ok", run.summary
    y = [p.max_abs_y for p in run.periods]
    assert len(y) == 5
    assert min(y[:4]) < 1e-2
    assert all(b < 0.5 * a for a, b in zip(y[1:], y[2:]))  # keeps contracting
    assert run.periods[-1].end_abs_I < 1e-6


def test_time_schedule_from_one_radian_is_reported_honestly(shipped):
    """The thesis's clock schedule from 1 rad on q2 (measured: the phase drifts and the torque blows
    up after the first period): never reported as 'ok' with a frozen state."""
    o = shipped.orbit
    run = simulate(o, shipped.with_schedule("time"), *start_state(o, q_offset=_offset(o.cs.n, 1, 1.0)), periods=4,
                   samples_per_period=60)
    if run.status == "ok":
        y = [p.max_abs_y for p in run.periods]
        assert y[-1] < y[0]
    else:
        assert run.status == "diverged" and run.reason


def test_shipped_weights_are_the_tuning_result(semiquad_robot):
    """The documented procedure picks DEFAULT_WEIGHTS (on the neighbourhood of the shipped r)."""
    res = tune_weights(semiquad_robot, thesis_sets()["C1"], 2.895, r=(0.3, 0.1, 0.03), periods=4)
    assert res.weights() == DEFAULT_WEIGHTS
    by_r = {c.r: c for c in res.candidates}
    assert not np.isfinite(by_r[0.3].score)  # a heavier input weight does not meet Figure 14


def test_large_region_of_attraction_except_for_the_first_link(shipped):
    """Section 6: 'a fairly large area-of-attraction. With the exception of disturbances to the first
    link, q1 = theta, SemiQuad has an impressive capability to catch up with the periodic motion.'
    Measured (docs/control.md's table, C1): no q1 offset of 0.19 rad of either sign converges, while
    each of q2..q5 has an offset of at least 0.38 rad that does."""
    from semiquad.control.region import converged_starts

    o = shipped.orbit
    n = o.cs.n
    q_rest, dq_rest = o.state(0.0)
    offsets = [(0, 0.19), (0, -0.19), (1, 1.5), (2, 0.38), (3, -0.75), (4, 1.5), (4, -1.5)]
    q0 = np.array([q_rest + _offset(n, j, a) for j, a in offsets])
    ok, dist = converged_starts(o, shipped, q0, np.broadcast_to(dq_rest, q0.shape), periods=4.0, tol=1e-2)
    assert not ok[0] and not ok[1], dist[:2]
    assert ok[2:].all(), dict(zip(offsets[2:], dist[2:]))


@pytest.mark.slow
def test_the_first_link_exception_holds_on_c2_too(semiquad_robot):
    """docs/control.md's C2 table: no q1 offset of 0.19 rad of either sign converges on C2 either, while
    dq4 and dq5 converge at 1.5 rad/s of either sign (shipped controller of the gait's C2 segment)."""
    from semiquad.control.region import converged_starts
    from semiquad.vhc.gait import compute_gait, thesis_balanced_gait

    seg = next(s for s in compute_gait(semiquad_robot, thesis_balanced_gait(), samples=101).segments
               if s.label == "C2")
    ctl = design_controller(seg.robot, seg.constraints, float(seg.swing.theta0))
    o = ctl.orbit
    n = o.cs.n
    q_rest, dq_rest = o.state(0.0)
    q0 = np.array([q_rest + _offset(n, 0, 0.19), q_rest + _offset(n, 0, -0.19)] + [q_rest] * 4)
    dq0 = np.array([dq_rest, dq_rest] + [dq_rest + _offset(n, j, a) for j in (3, 4) for a in (1.5, -1.5)])
    ok, dist = converged_starts(o, ctl, q0, dq0, periods=4.0, tol=1e-2)
    assert not ok[0] and not ok[1], dist[:2]
    assert ok[2:].all(), dist[2:]
