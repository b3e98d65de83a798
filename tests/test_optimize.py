"""Step optimisation (thesis section 4.2.2): scores recomputed independently, constraints, progress."""

from __future__ import annotations

import threading

import numpy as np
import pytest

from semiquad.synthesis.optimize import OptimizeError, StepEvaluator, StepProblem, optimize_step
from semiquad.vhc.gait import compute_gait
from semiquad.vhc.gaitfile import dumps_gait, loads_gait
from semiquad.vhc.reduced import integrate


@pytest.fixture(scope="module")
def leap(semiquad_robot):
    calls = []
    res = optimize_step(semiquad_robot, StepProblem(), seed=1, maxiter=3, popsize=4,
                        progress=lambda f, m: calls.append((f, m)))
    return res, calls


def _max_speed_sum(result) -> float:
    return max(float(np.max(np.abs(s.profile.dq).sum(axis=1))) for s in result.segments)


def test_leap_improves_and_respects_constraints(semiquad_robot, leap):
    res, calls = leap
    assert res.feasible
    # the thesis-like start is worse than what the optimiser found (it is in the first population)
    ev = StepEvaluator(semiquad_robot, StepProblem())
    assert res.score < ev.evaluate(ev.thesis_x0()).score
    # recompute from the gait file alone: the score, touchdown, and the sanity checks by hand
    doc = loads_gait(dumps_gait(res.document()))
    g = compute_gait(semiquad_robot, doc.gait)
    assert res.score == pytest.approx(_max_speed_sum(g), rel=1e-9)
    assert g.segments[1].swing.end == "touchdown"
    lim = semiquad_robot.params.limits
    for s in g.segments:
        p = s.profile
        assert np.all(p.q >= lim.q_min) and np.all(p.q <= lim.q_max)
        assert np.all(np.abs(p.dq) <= lim.dq_max)
        assert np.all(p.swing_foot[:, 1] >= -1e-3)
        assert np.all(p.F[:, 1] > 0)
    # continuity at the switch, by construction of the linear set
    np.testing.assert_allclose(g.segments[0].profile.q[-1], g.segments[1].profile.q[0], atol=1e-9)


def test_progress_is_monotone(leap):
    res, calls = leap
    assert [f for f, _ in calls] == pytest.approx([1 / 3, 2 / 3, 1.0]) and res.iterations == 3
    best = [float(m.split("best score ")[1].split()[0]) for _, m in calls]
    assert all(b1 <= b0 for b0, b1 in zip(best, best[1:]))
    assert best[-1] == pytest.approx(res.score, rel=1e-5)  # printed to 6 digits


def test_seeded_and_interruptible(semiquad_robot, leap):
    res, _ = leap
    again = optimize_step(semiquad_robot, StepProblem(), seed=1, maxiter=3, popsize=4)
    np.testing.assert_array_equal(again.x, res.x)
    ev1 = threading.Event()  # set by the first progress report: the run stops after that iteration
    stop = optimize_step(semiquad_robot, StepProblem(), seed=1, maxiter=50, popsize=4,
                         progress=lambda f, m: ev1.set(), cancel=ev1)
    assert stop.interrupted and stop.iterations == 1 and stop.best.gait is not None
    ev = threading.Event()
    ev.set()
    cancelled = optimize_step(semiquad_robot, StepProblem(), seed=1, maxiter=50, popsize=4, cancel=ev)
    assert cancelled.interrupted and cancelled.evaluations == 0


def test_cubic_step_lands_at_the_explicit_step_length(semiquad_robot):
    L = 0.08
    prob = StepProblem(second="cubic", step_length=L, criteria={"impact_speed": 1.0}, end_theta=2.79)
    res = optimize_step(semiquad_robot, prob, seed=0, maxiter=2, popsize=3)
    assert res.feasible
    g = compute_gait(semiquad_robot, res.best.gait)
    assert g.step_lengths[0] == pytest.approx(L, abs=2e-3)
    assert res.score == pytest.approx(abs(g.segments[1].profile.swing_foot_velocity[-1, 1]), rel=1e-9)


def test_balanced_step_is_abortable(semiquad_robot):
    prob = StepProblem(kind="balanced", criteria={"max_speed_sum": 1.0})
    res = optimize_step(semiquad_robot, prob, seed=0, maxiter=2, popsize=3)
    assert res.feasible
    g = compute_gait(semiquad_robot, res.best.gait)
    seg = g.segments[1]
    # from rest at touchdown the second set rocks back towards the switch (time domain, independent)
    sol = integrate(semiquad_robot, seg.constraints, seg.swing.theta_end, 0.0, t_max=0.3, stop_at=())
    assert (sol.theta[-1] - seg.swing.theta_end) * seg.swing.direction < 0
    assert abs(seg.profile.swing_foot_velocity[-1]).max() <= 0.05


def test_problem_rules():
    with pytest.raises(OptimizeError, match="unknown criterion 'speed'"):
        StepProblem(criteria={"speed": 1.0})
    with pytest.raises(OptimizeError, match="needs target_step_length"):
        StepProblem(criteria={"step_length": 1.0})
    with pytest.raises(OptimizeError, match="needs the explicit step_length"):
        StepProblem(second="cubic")
    with pytest.raises(OptimizeError, match="kind: expected 'leap' or 'balanced'"):
        StepProblem(kind="hop")


def test_a_feasible_optimum_passes_the_gait_checks(semiquad_robot, leap):
    """One verdict (issue 16, item 5): the optimiser's 'feasible' is the gait report's verdict, carried
    by the saved file's step kind; the same design judged as a balanced step fails at touchdown."""
    import dataclasses

    res, _ = leap
    assert res.feasible
    doc = loads_gait(dumps_gait(res.document()))
    assert doc.gait.step == "leap"
    rep = compute_gait(semiquad_robot, doc.gait).report
    assert rep.ok, rep.text()
    touchdown = [c for c in rep.checks if c.name == "touchdown velocity"]
    assert touchdown and "leap" in touchdown[0].message
    as_balanced = compute_gait(semiquad_robot, dataclasses.replace(doc.gait, step="balanced")).report
    assert [c.name for c in as_balanced.failures] == ["touchdown velocity"]


def test_step_kind_is_optional_and_checked_in_the_file(semiquad_robot, leap):
    import json

    from semiquad.vhc.gaitfile import GaitFileError

    res, _ = leap
    d = json.loads(dumps_gait(res.document()))
    assert d["step"] == "leap"
    del d["step"]
    assert loads_gait(json.dumps(d)).gait.step == "balanced"  # files without the key: the old behaviour
    d["step"] = "hop"
    with pytest.raises(GaitFileError, match="'step' expected one of"):
        loads_gait(json.dumps(d))


def test_com_margin_criterion_and_constraint(semiquad_robot):
    """The COM margin (docs/mujoco.md): on the thesis design the COM is behind the stance foot at the
    start and at touchdown (outside the feet), recomputed here from the joint masses by hand; asked
    for >= 30 mm the design is infeasible and says why, while unconstrained it stays feasible."""
    from semiquad.synthesis.optimize import com_margin

    prob = StepProblem(kind="balanced", criteria={"com_margin": 1.0})
    ev = StepEvaluator(semiquad_robot, prob)
    e = ev.evaluate(ev.thesis_x0())
    assert e.feasible
    g = e.result
    r, p = semiquad_robot, semiquad_robot.params
    want = np.inf
    for q in (g.segments[0].profile.q[0], g.segments[1].profile.q[-1]):
        P = r.joint_positions(q)
        # the COM by hand: link k's COM on the segment P_k -> P_k+1 at c_k from P_k
        u = (P[1:] - P[:-1]) / p.l[:, None]
        xc = float(np.sum(p.m * (P[:-1, 0] + p.com_distance * u[:, 0])) / p.m.sum())
        want = min(want, xc - P[0, 0], P[-1, 0] - xc)
    assert com_margin(r, g.segments[0].profile.q[0], g.segments[1].profile.q[-1]) == pytest.approx(want, abs=1e-12)
    assert e.criteria["com_margin"] == pytest.approx(-want, abs=1e-12)
    assert e.score == pytest.approx(-want, abs=1e-12)
    assert -0.010 < want < -0.004  # behind the stance foot: -8.9 mm at touchdown
    strict = StepEvaluator(r, StepProblem(kind="balanced", min_com_margin=0.03))
    bad = strict.evaluate(strict.thesis_x0())
    assert not bad.feasible
    assert any("centre of mass" in m and "expected >= 30.0 mm" in m for m in bad.reasons)
    high = StepEvaluator(r, StepProblem(kind="balanced", min_joint_height=0.2)).evaluate(ev.thesis_x0())
    assert not high.feasible and any("knee or hip" in m for m in high.reasons)
    low = StepEvaluator(r, StepProblem(kind="balanced", min_joint_height=0.0)).evaluate(ev.thesis_x0())
    assert low.feasible
