"""The double support's lead-in plan: its fast constraint Jacobian against finite differences, and the
plan it returns against an independent check of every sample (issue 14)."""

from __future__ import annotations

import numpy as np
import pytest

from semiquad.model.floating import floating_from_pinned
from semiquad.walk import design_walk
from semiquad.walk.cycle import holdable_start
from semiquad.walk.double_support.closed_chain import (
    DoubleSupportError,
    feet_positions,
    project_to_chain,
    project_to_chain_batch,
)
from semiquad.walk.double_support.feasible_reference import lead_in_basis, plan_feasible_reconfiguration
from semiquad.walk.double_support.force_distribution import distribute, feasible_acceleration
from semiquad.walk.double_support.lead_in import LeadInConstraints, margins
from semiquad.walk.double_support.reconfiguration import phi, straight_path, time_law
from semiquad.walk.simulate import walk_from

T, SAMPLES, LEAD, ORDER, MARGIN, CLEARANCE = 4.5, 91, 1.5, 4, 0.1, 0.005


@pytest.fixture(scope="module")
def touchdown():
    """(plan, X at the first touchdown on the ground, the next step's holdable goal)."""
    plan = design_walk()
    q0, dq0 = plan.gait.segments[0].profile.q[0], plan.gait.segments[0].profile.dq[0]
    X, dX = floating_from_pinned(plan.robot, q0, dq0)
    _, (X, _) = walk_from(plan, X, dX, n_steps=1, final_ds=False)
    m = plan.model
    feet = feet_positions(m, X)
    feet[1] = feet[3] = 0.0
    X = project_to_chain(m, X, feet)
    return plan, X, holdable_start(plan.cycle, 1, feet)


@pytest.fixture(scope="module")
def problem(touchdown):
    """The lead-in constraints of that double support, built as the planner builds them."""
    plan, X0, goal = touchdown
    m, mu = plan.model, plan.mu
    _, Xg_p, path = straight_path(m, X0, goal)
    t = np.linspace(0.0, T, SAMPLES)
    base = path(time_law(t / T)) + feasible_acceleration(m, Xg_p, mu=mu)[None, :] * phi(T - t, 0.3)[:, None]
    return LeadInConstraints(m, t, base, lead_in_basis(t, LEAD, ORDER), X0, Xg_p, feet_positions(m, X0), mu=mu,
                             margin=MARGIN, clearance=CLEARANCE)


@pytest.fixture(scope="module")
def planned(touchdown):
    plan, X0, goal = touchdown
    return plan_feasible_reconfiguration(plan.model, X0, goal, duration=T, mu=plan.mu)


def test_batched_projection_and_its_tangents(problem):
    """Every row of the batched projection is project_to_chain's answer, and its tangents along the
    joint angles are central differences of project_to_chain itself (forward mode through the
    Gauss-Newton steps, not the null-space projector: the guesses are up to 0.45 off the chain)."""
    m, feet = problem.model, problem.feet
    rng = np.random.default_rng(3)
    G = problem.base[1:-1:8].copy()
    G[:, 2:] += rng.normal(0.0, 0.3, (len(G), 5))
    E = np.zeros((len(G), 7, 5))
    E[:, 2:, :] = np.eye(5)
    X, Tg = project_to_chain_batch(m, G, feet, E)
    assert Tg is not None
    h = 1e-6
    for g, x, tg in zip(G, X, Tg):
        np.testing.assert_allclose(x, project_to_chain(m, g, feet), atol=1e-12)
        for j in range(5):
            e = np.zeros(7)
            e[2 + j] = h
            fd = (project_to_chain(m, g + e, feet) - project_to_chain(m, g - e, feet)) / (2 * h)
            np.testing.assert_allclose(tg[:, j], fd, atol=1e-7)
        np.testing.assert_allclose(m.feet_jacobian(x) @ tg, 0.0, atol=1e-10)  # tangent to the chain


def test_compiled_margins_are_the_distribution_margins(problem):
    rng = np.random.default_rng(4)
    X = problem.poses(np.zeros(5 * ORDER))[0][::10]
    dX, ddX = rng.normal(0, 0.5, X.shape), rng.normal(0, 3.0, X.shape)
    ref = [distribute(problem.model, *s, mu=problem.mu, margin=-1e300, compiled=False)[0] for s in zip(X, dX, ddX)]
    np.testing.assert_allclose(margins(problem.model, X, dX, ddX, problem.mu),
                               [(c.margin_hind, c.margin_front) for c in ref], rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("where", ["initial guess", "planned"])
def test_constraint_jacobian_equals_finite_differences(problem, planned, where):
    """dg/dc (projection tangents, spline matrices, per-sample margin derivatives) against central
    differences of g itself, at the planner's initial guess and at its answer."""
    c = planned.coefficients.ravel() if where == "planned" else np.full(5 * ORDER, 0.05)
    J = problem.jacobian(c)
    h = 1e-6
    fd = np.empty_like(J)
    for j in range(c.size):
        e = np.zeros_like(c)
        e[j] = h
        fd[:, j] = (problem.values(c + e) - problem.values(c - e)) / (2 * h)
    assert J.shape == (2 * SAMPLES + 4 * (SAMPLES - 2), 5 * ORDER)
    np.testing.assert_allclose(J, fd, atol=1e-5 * np.abs(fd).max())


def test_the_plan_meets_every_constraint_at_every_sample(touchdown, planned):
    """Checked independently of the planner's own g: the returned spline at all 91 knots, both feet
    held, the numpy force distribution's cone margins >= 90 % of the margin asked for, every joint
    (feet excluded) >= 90 % of the clearance, and the reported least values are those."""
    plan, X0, _ = touchdown
    m = plan.model
    t = np.linspace(0.0, T, SAMPLES)
    X, dX, ddX = (np.array(a) for a in zip(*(planned.plan.reference(min(tk, T - 1e-12)) for tk in t)))
    np.testing.assert_allclose(feet_positions(m, X), np.broadcast_to(planned.plan.feet, (SAMPLES, 4)), atol=1e-9)
    cmds = [distribute(m, *s, mu=plan.mu, margin=-1e300, compiled=False)[0] for s in zip(X, dX, ddX)]
    fm = min(min(c.margin_hind, c.margin_front) for c in cmds)
    cl = m.joint_positions(X[1:-1])[:, 1:-1, 1].min()
    assert fm >= 0.9 * MARGIN and cl >= 0.9 * CLEARANCE
    assert fm == pytest.approx(planned.force_margin, abs=1e-6)
    assert cl == pytest.approx(planned.clearance, abs=1e-10)


def test_a_margin_the_goal_cannot_hold_is_refused(touchdown):
    """The goal pose is held at rest with normal forces >= f_min = 0.6 N (cone margin mu f_min =
    0.36 N), which no lead-in changes: 1 N is refused with the least margin found."""
    plan, X0, goal = touchdown
    with pytest.raises(DoubleSupportError, match="least force margin"):
        plan_feasible_reconfiguration(plan.model, X0, goal, duration=T, mu=plan.mu, margin=1.0)


def _front_margins(plan, fr, t):
    X, dX, ddX = (np.array(a) for a in zip(*(fr.plan.reference(min(tk, T - 1e-12)) for tk in t)))
    return np.array([distribute(plan.model, *s, mu=plan.mu, margin=-1e300, compiled=False)[0].margin_front
                     for s in zip(X, dX, ddX)])


def test_the_landing_foot_can_be_asked_for_a_load_after_a_ramp(touchdown, planned):
    """landing=1 (the front foot, just landed), landing_margin 1 N from t = 0.3 s: checked at every
    knot from 0.3 s to the end with the numpy distribution, >= 90 % of 1 N; the plan without it lets
    the front foot fall to ~0.1-0.2 N there (so this fails without the option)."""
    plan, X0, goal = touchdown
    fr = plan_feasible_reconfiguration(plan.model, X0, goal, duration=T, mu=plan.mu, landing=1,
                                       landing_margin=1.0, ramp=0.3, max_iterations=200)
    t = np.linspace(0.0, T, SAMPLES)
    t = t[t >= 0.3]
    assert _front_margins(plan, fr, t).min() >= 0.9
    assert _front_margins(plan, planned, t).min() < 0.5
    assert fr.force_margin >= 0.9 * MARGIN


def test_a_landing_load_the_dynamics_cannot_give_is_refused(touchdown):
    """3 N on the front foot 0.3 s after a touchdown with the centre of mass 8.6 mm behind the hind
    foot (static share m g x_com / l ~ 0 N, l = 0.51 m) is more than the lead-in can borrow."""
    plan, X0, goal = touchdown
    with pytest.raises(DoubleSupportError, match="landing foot 3"):
        plan_feasible_reconfiguration(plan.model, X0, goal, duration=T, mu=plan.mu, landing=1,
                                      landing_margin=3.0, ramp=0.3, max_iterations=200)


def test_a_singular_projection_or_bad_margin_is_a_double_support_diagnosis(touchdown, monkeypatch):
    """Linear algebra that fails inside the planner (a singular feet Jacobian) reaches the caller as
    DoubleSupportError, the walk's diagnosis, never as numpy's LinAlgError; a margin of 0 is refused."""
    import semiquad.walk.double_support.lead_in as lead_in

    plan, X0, goal = touchdown
    with pytest.raises(DoubleSupportError, match="margin, clearance"):
        plan_feasible_reconfiguration(plan.model, X0, goal, duration=T, mu=plan.mu, margin=0.0)

    def singular(*a, **k):
        raise np.linalg.LinAlgError("Singular matrix")

    monkeypatch.setattr(lead_in, "project_to_chain_batch", singular)
    with pytest.raises(DoubleSupportError, match="full-rank feet Jacobian"):
        plan_feasible_reconfiguration(plan.model, X0, goal, duration=T, mu=plan.mu)
