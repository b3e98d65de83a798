"""Double support on the closed chain (semiquad.walk.double_support.controller)."""

from __future__ import annotations

import numpy as np
import pytest
from _distribute_reference import active_set_qp, reference_distribute
from scipy.optimize import minimize

import semiquad as sq
from semiquad.model.floating import FloatingModel, floating_from_pinned
from semiquad.vhc.gait import compute_gait, thesis_balanced_gait
from semiquad.walk.double_support.closed_chain import (
    DoubleSupportError,
    feet_jacobian,
    feet_positions,
    floating_from_points,
    project_to_chain,
)
from semiquad.walk.double_support.controller import DoubleSupportController, simulate_double_support
from semiquad.walk.double_support.force_distribution import cone_qp, distribute
from semiquad.walk.double_support.kernel import kernel
from semiquad.walk.double_support.reconfiguration import plan_reconfiguration
from semiquad.walk.impact import cone_margin, impact

MU = 0.6


@pytest.fixture(scope="module")
def setup():
    robot = sq.Robot.load()
    model = FloatingModel(robot.params)
    gait = compute_gait(robot, thesis_balanced_gait(), samples=61)
    X0 = floating_from_pinned(robot, gait.segments[1].profile.q[-1])  # C2 touchdown
    # the hind step's start, in world points
    Xg = floating_from_points(robot, gait.segment_points(2, gait.segments[2].profile.q[0], 0.0))
    return robot, model, X0, Xg


@pytest.fixture(scope="module")
def nominal_run(setup):
    _, model, X0, Xg = setup
    plan = plan_reconfiguration(model, X0, Xg, duration=3.0)
    ctrl = DoubleSupportController(model, plan)
    # the controller's mechanics on the straight reference; its motion sinks the hind knee (no ground
    # here: tests/test_walk_ground.py has the ground and the reference that keeps off it)
    return plan, ctrl, simulate_double_support(ctrl, X0, np.zeros(7), dt=4e-3, ground_tolerance=np.inf)


def _chain_state(model, X0, rng):
    X = project_to_chain(
        model, X0 + np.concatenate([[0, 0], rng.normal(0, 0.05, 5)]), feet_positions(model, X0)
    )
    Z = np.linalg.svd(feet_jacobian(model, X))[2][4:].T
    return X, Z @ rng.normal(0, 0.5, 3)


def test_floating_from_points_roundtrip(setup):
    robot, model, X0, _ = setup
    rng = np.random.default_rng(5)
    for _ in range(5):
        X = X0 + rng.normal(0, 0.3, 7)
        P = model.joint_positions(X)
        X2 = floating_from_points(robot, P)
        np.testing.assert_allclose(model.joint_positions(X2), P, atol=1e-12)
        np.testing.assert_allclose(np.angle(np.exp(1j * (X2[2:] - X[2:]))), 0.0, atol=1e-12)


def test_goal_is_the_mirror_image_of_touchdown(setup):
    """The hind step starts from the mirror image of the touchdown pose about the feet's midpoint."""
    _, model, X0, Xg = setup
    P0, Pg = model.joint_positions(X0), model.joint_positions(Xg)
    d = P0[5, 0] + P0[0, 0]
    np.testing.assert_allclose(Pg[:, 0], d - P0[::-1, 0], atol=1e-5)
    np.testing.assert_allclose(Pg[:, 1], P0[::-1, 1], atol=1e-5)


def test_projection_holds_feet(setup):
    _, model, X0, _ = setup
    rng = np.random.default_rng(6)
    feet = feet_positions(model, X0)
    X = project_to_chain(model, X0 + rng.normal(0, 0.1, 7), feet)
    np.testing.assert_allclose(feet_positions(model, X), feet, atol=1e-10)
    np.testing.assert_allclose(project_to_chain(model, X, feet), X, atol=1e-12)


def test_distribute_is_closed_chain_inverse_dynamics(setup):
    _, model, X0, _ = setup
    rng = np.random.default_rng(7)
    for _ in range(4):
        X, dX = _chain_state(model, X0, rng)
        ddXc = rng.normal(0, 2.0, 7)
        cmd, ddX = distribute(model, X, dX, ddXc, mu=MU, margin=-np.inf)
        assert not cmd.relaxed
        sol = model.solve(X, dX, cmd.u, contact="double")  # the plant's contact solve
        np.testing.assert_allclose(sol.ddX, ddX, atol=1e-8)
        np.testing.assert_allclose(sol.F_hind, cmd.F_hind, atol=1e-7)
        np.testing.assert_allclose(sol.F_front, cmd.F_front, atol=1e-7)
        # ddX is the M-nearest consistent acceleration: (ddX - ddXc) is M-orthogonal to the chain's motions
        Z = np.linalg.svd(feet_jacobian(model, X))[2][4:].T
        np.testing.assert_allclose(Z.T @ model.mass_matrix(X) @ (ddX - ddXc), 0.0, atol=1e-8)
        # the internal force maximizes the smaller cone margin: no squeeze along n does better
        # equal and opposite horizontal forces (the feet are at one height)
        n = np.array([1.0, 0.0, -1.0, 0.0])
        F = np.concatenate([cmd.F_hind, cmd.F_front])
        best = min(cmd.margin_hind, cmd.margin_front)
        for z in np.linspace(-5, 5, 201):
            G = F + z * n
            assert min(cone_margin(G[:2], MU), cone_margin(G[2:], MU)) <= best + 1e-3


def test_cone_qp_matches_slsqp_and_the_enumerated_active_sets():
    rng = np.random.default_rng(9)
    for _ in range(10):
        A = rng.normal(size=(4, 4))
        W = A @ A.T + 0.1 * np.eye(4)
        xc = rng.normal(size=4)
        C = rng.normal(size=(4, 4))
        d = C @ rng.normal(size=4) - rng.uniform(0, 1, 4)  # feasible by construction
        x = cone_qp(W, xc, C, d)
        ref = minimize(
            lambda y, W=W, xc=xc: (y - xc) @ W @ (y - xc),
            np.zeros(4),
            method="SLSQP",
            constraints=[{"type": "ineq", "fun": lambda y, C=C, d=d: C @ y - d}],
            options={"ftol": 1e-12, "maxiter": 200},
        )
        assert np.all(C @ x - d >= -1e-9)
        np.testing.assert_allclose((x - xc) @ W @ (x - xc), ref.fun, rtol=1e-5, atol=1e-8)
        np.testing.assert_allclose(x, active_set_qp(W, xc, C, d), rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize("compiled", [True, False])
def test_distribute_matches_the_enumerated_active_sets(setup, compiled):
    """DAQP and the factorizations (numpy, or the compiled kernel) give the pre-DAQP distribution's
    torques, reactions and accelerations to 1e-9 (relative to max(1, size)) on random closed-chain
    states, most with the cone rows active (large commanded accelerations, margins up to 1 N)."""
    _, model, X0, _ = setup
    if compiled and kernel(model) is None:
        pytest.skip("no C compiler: no compiled kernel")
    rng = np.random.default_rng(3)
    relaxed = 0
    for _ in range(200):
        X, dX = _chain_state(model, X0, rng)
        ddXc = rng.normal(0, rng.choice([0.5, 3.0, 20.0]), 7)
        margin = float(rng.choice([0.0, 0.15, 0.3, 1.0]))
        cmd, ddX = distribute(model, X, dX, ddXc, mu=MU, margin=margin, compiled=compiled)
        u, F, ddX_ref, rel = reference_distribute(model, X, dX, ddXc, mu=MU, margin=margin)
        assert cmd.relaxed == rel
        relaxed += rel
        for got, ref in ((cmd.u, u), (np.concatenate([cmd.F_hind, cmd.F_front]), F), (ddX, ddX_ref)):
            assert np.max(np.abs(got - ref)) <= 1e-9 * max(1.0, float(np.max(np.abs(ref))))
        if rel:  # the QP keeps both feet at least at the margin where it can
            assert min(cmd.margin_hind, cmd.margin_front) >= margin - 1e-7 or np.isclose(
                min(cmd.margin_hind, cmd.margin_front), min(cone_margin(F[:2], MU), cone_margin(F[2:], MU))
            )
    assert 50 <= relaxed <= 190  # both branches are exercised


def test_compiled_double_support_runs_the_numpy_steps(setup, nominal_run):
    """The compiled distribution and RK4 step give the numpy path's run to round-off."""
    _, model, X0, _ = setup
    plan, ctrl, run = nominal_run
    if kernel(model) is None:
        pytest.skip("no C compiler: no compiled kernel")
    slow = simulate_double_support(
        DoubleSupportController(model, plan, compiled=False), X0, np.zeros(7), dt=4e-3, compiled=False,
        ground_tolerance=np.inf,
    )
    assert slow.end == run.end and slow.status == run.status and len(slow.t) == len(run.t)
    for a, b in ((slow.X, run.X), (slow.dX, run.dX), (slow.u, run.u), (slow.F_hind, run.F_hind)):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-9 * max(1.0, float(np.max(np.abs(b)))))
    np.testing.assert_array_equal(slow.relaxed, run.relaxed)


def test_nominal_double_support_keeps_forces_in_cone(nominal_run):
    plan, ctrl, run = nominal_run
    assert run.status == "ok"
    # the plant's reactions (not the controller's prediction) stay in the cone with the margin asked
    assert run.margin_hind.min() >= ctrl.margin - 1e-6
    assert run.margin_front.min() >= ctrl.margin - 1e-6
    assert run.foot_drift.max() < 1e-6
    # lift-off: the hind foot unloads late in the plan, close to the goal
    assert run.end == "liftoff"
    assert run.t[-1] > 0.6 * plan.duration
    assert MU * run.F_hind[-1, 1] - abs(run.F_hind[-1, 0]) <= ctrl.margin + 1e-3
    late = run.t > 0.5 * plan.duration
    assert run.tracking_error[late].max() < 0.02
    e = run.X[-1] - plan.X_goal
    e[2:] = np.angle(np.exp(1j * e[2:]))
    assert np.abs(e).max() < 0.4


def test_double_support_after_a_real_impact(setup):
    """A perturbed, moving touchdown: rigid impact with both feet held, then the closed chain from the
    post-impact state to the goal nearest the new feet."""
    robot, model, _, Xg = setup
    rng = np.random.default_rng(10)
    q_td = np.array([2.79, 0.29, 2.65, 0.09, 0.09]) + rng.normal(0, 0.01, 5)  # near C2's touchdown
    J = robot.joint_jacobians(q_td)[5]
    # the front foot lands at 0.2 m/s
    dq = np.linalg.lstsq(J, np.array([0.05, -0.2]), rcond=None)[0]
    X, dXm = floating_from_pinned(robot, q_td, dq)
    imp = impact(model, X, dXm)
    np.testing.assert_allclose(feet_jacobian(model, X) @ imp.dX_plus, 0.0, atol=1e-10)
    plan = plan_reconfiguration(model, X, Xg, duration=3.0)
    ctrl = DoubleSupportController(model, plan)
    run = simulate_double_support(ctrl, X, imp.dX_plus, dt=4e-3, ground_tolerance=np.inf)
    assert run.status == "ok"
    assert min(run.margin_hind.min(), run.margin_front.min()) >= ctrl.margin - 1e-6
    assert run.end == "liftoff"
    assert run.tracking_error[run.t > 0.5 * plan.duration].max() < 0.05


def test_bad_inputs(setup):
    robot, model, X0, Xg = setup
    with pytest.raises(DoubleSupportError, match="duration"):
        plan_reconfiguration(model, X0, Xg, duration=0.0)
    with pytest.raises(DoubleSupportError, match=r"expected shape \(6, 2\)"):
        floating_from_points(robot, np.zeros((5, 2)))
    plan = plan_reconfiguration(model, X0, Xg, duration=3.0, samples=11)
    with pytest.raises(DoubleSupportError, match="lifting"):
        ctrl = DoubleSupportController(model, plan)
        simulate_double_support(ctrl, X0, np.zeros(7), lifting="left")  # type: ignore[arg-type]


@pytest.mark.parametrize("compiled", [True, False])
def test_distribute_keeps_the_torques_within_the_motors_limits(setup, compiled):
    """With tau_max the command never asks more of a motor; it is still the plant's closed-chain inverse
    dynamics (the contact solve gives its acceleration and reactions), its cones keep the margin where
    a command can, and loose limits change nothing (inactive constraints: the same optimum)."""
    _, model, X0, _ = setup
    rng = np.random.default_rng(11)
    tight = 0
    for _ in range(12):
        X, dX = _chain_state(model, X0, rng)
        ddXc = rng.normal(0, 3.0, 7)
        free, ddX_free = distribute(model, X, dX, ddXc, mu=MU, margin=0.1, compiled=compiled)
        loose, ddX_loose = distribute(model, X, dX, ddXc, mu=MU, margin=0.1, compiled=compiled,
                                      tau_max=np.full(4, 1e6))
        np.testing.assert_allclose(loose.u, free.u, atol=1e-9)
        np.testing.assert_allclose(ddX_loose, ddX_free, atol=1e-9)
        tau = 0.8 * np.abs(free.u).max() * np.ones(4)  # the largest torque 20 % beyond the limit
        cmd, ddX = distribute(model, X, dX, ddXc, mu=MU, margin=0.1, compiled=compiled, tau_max=tau)
        sol = model.solve(X, dX, cmd.u, contact="double")
        np.testing.assert_allclose(sol.ddX, ddX, atol=1e-7)
        np.testing.assert_allclose(np.r_[sol.F_hind, sol.F_front], np.r_[cmd.F_hind, cmd.F_front], atol=1e-6)
        if np.all(np.abs(cmd.u) <= tau + 1e-7):
            tight += 1
            assert min(cmd.margin_hind, cmd.margin_front) >= 0.1 - 1e-6
    assert tight >= 6  # most of these limits can be met with the cones kept
