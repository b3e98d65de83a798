"""Reduced dynamics, eq. (12): two independent solutions, general integral, equilibria, events."""

from __future__ import annotations

import numpy as np
import pytest

import semiquad as sq
from semiquad.vhc import reduced as rd
from semiquad.vhc.constraints import polynomial_constraints
from semiquad.vhc.gait import thesis_sets


@pytest.fixture(scope="module")
def sets():
    return thesis_sets()


def test_abg_is_row_one_of_the_full_dynamics(semiquad_robot, sets, rng):
    """alpha ddtheta + beta dtheta^2 + gamma equals the unactuated row of M ddq + C dq + G."""
    cs = sets["C1"]
    th = rng.uniform(2.85, 2.95, 6)
    dth = rng.uniform(-0.5, 0.5, 6)
    ddth = rng.uniform(-1, 1, 6)
    q, dq, ddq = cs.state(th, dth, ddth)
    full = semiquad_robot.inverse_dynamics(q, dq, ddq)
    c = rd.coefficients(semiquad_robot, cs, th)
    np.testing.assert_allclose(c.alpha * ddth[:, None] + c.beta * dth[:, None] ** 2 + c.gamma, full,
                               rtol=1e-10, atol=1e-10)


def test_period_two_ways(semiquad_robot, sets):
    """Closed form (eqs. 21-22 + quadrature) vs time integration: turning point and period to 1e-6."""
    cs = sets["C1"]
    sw = rd.half_swing(semiquad_robot, cs, 2.895)
    assert sw.end == "turning"
    m = rd.integrate(semiquad_robot, cs, 2.895, 0.0, stop_at=("turning",), turning_count=2)
    assert m.end == "turning"
    t_turn = m.events["turning"]
    assert len(t_turn) == 2
    T_ivp = t_turn[1]
    assert abs(T_ivp - sw.period) / sw.period < 1e-6
    # the first turning point: theta there from a second integration stopping at it
    m1 = rd.integrate(semiquad_robot, cs, 2.895, 0.0, stop_at=("turning",), turning_count=1)
    assert abs(m1.theta[-1] - sw.theta_end) < 1e-6
    assert abs(m1.t[-1] - sw.duration) / sw.duration < 1e-6
    # returns to rest at theta0 after a full period (rocking along the same path)
    assert abs(m.theta[-1] - 2.895) < 1e-7


def test_polynomial_set_two_ways(semiquad_robot, sets):
    """A cubic perturbation of C1: still the two methods agree."""
    c = sets["C1"].coeffs
    cubic = np.zeros((5, 4))
    cubic[:, 2:] = c
    cubic[1:, 0] = [0.5, -0.3, 0.2, 0.1]
    cubic[1:, 1] = -3 * 2.9 * cubic[1:, 0]  # keep it near C1 around theta = 2.9
    cubic[1:, 2] += 3 * 2.9**2 * cubic[1:, 0]
    cubic[1:, 3] -= 2.9**3 * cubic[1:, 0]
    cs = polynomial_constraints(cubic[1:])
    sw = rd.half_swing(semiquad_robot, cs, 2.895)
    if sw.end != "turning":
        pytest.skip("this cubic does not oscillate on the shipped robot")
    m = rd.integrate(semiquad_robot, cs, 2.895, stop_at=("turning",), turning_count=1)
    assert abs(m.t[-1] - sw.duration) / sw.duration < 1e-6


def test_general_integral_zero_along_solutions(semiquad_robot, sets, rng):
    for name in ("C1", "C2"):
        cs = sets[name]
        for _ in range(4):
            th0 = rng.uniform(2.86, 2.93)
            dth0 = rng.uniform(-0.05, 0.05)
            m = rd.integrate(semiquad_robot, cs, th0, dth0, t_max=1.5, stop_at=())
            I = rd.general_integral(semiquad_robot, cs, m.theta, m.dtheta, th0, dth0)
            scale = max(np.max(m.dtheta**2), 1e-6)
            assert np.max(np.abs(I)) / scale < 1e-6, (name, th0, dth0)


def test_general_integral_grows_under_disturbance(semiquad_robot, sets):
    cs = sets["C1"]
    m0 = rd.integrate(semiquad_robot, cs, 2.895, t_max=0.8, stop_at=())
    m = rd.integrate(semiquad_robot, cs, 2.895, t_max=0.8, stop_at=(), disturbance=lambda t, th, dth: 0.05)
    I0 = rd.general_integral(semiquad_robot, cs, m0.theta, m0.dtheta, 2.895, 0.0)
    I = rd.general_integral(semiquad_robot, cs, m.theta, m.dtheta, 2.895, 0.0)
    scale = np.max(m0.dtheta**2)
    assert np.max(np.abs(I0)) < 1e-6 * scale
    assert np.abs(I[-1]) > 1e-2 * scale
    assert np.abs(I[-1]) > np.abs(I[len(I) // 2])  # it keeps growing


def test_equilibria_and_stability(semiquad_robot, sets):
    cs = sets["C1"]
    eqs = rd.equilibria(semiquad_robot, cs, 2.85, 2.98)
    assert eqs, "C1 must have an equilibrium inside its oscillation"
    sw = rd.half_swing(semiquad_robot, cs, 2.895)
    inside = [e for e in eqs if 2.895 < e.theta < sw.theta_end]
    assert len(inside) == 1 and inside[0].stable
    for e in eqs:
        _, _, g = rd.coefficients(semiquad_robot, cs, e.theta).unactuated
        assert abs(g) < 1e-9
        # eq. (35) by finite differences of gamma/alpha
        h = 1e-5

        def f(t):
            alpha, _, gamma = rd.coefficients(semiquad_robot, cs, t).unactuated
            return gamma / alpha

        assert ((f(e.theta + h) - f(e.theta - h)) > 0) == e.stable
    # released at the equilibrium the robot does not move
    with pytest.raises(rd.ReducedDynamicsError, match="equilibrium"):
        rd.half_swing(semiquad_robot, cs, inside[0].theta)


def _singular_set(robot, theta_c=1.5, q2_c=0.8):
    """A line q2 = k (theta - theta_c) + q2_c with alpha = M11 + k M12 = 0 at theta_c."""
    M = robot.mass_matrix([theta_c, q2_c])
    k = -M[0, 0] / M[0, 1]
    return polynomial_constraints([[k, q2_c - k * theta_c]])


def test_singular_alpha_is_diagnosed():
    """A 2-link chain whose constraint makes alpha change sign: both solvers stop naming theta."""
    from _support import chain_dict

    from semiquad.model.params import params_from_dict

    robot = sq.Robot(params_from_dict(chain_dict(2, seed=4)))
    for q2_c in np.linspace(0.2, 2.8, 27):  # find a crossing (not a tangency) of alpha = 0
        cs = _singular_set(robot, q2_c=q2_c)
        a, _, _ = rd.coefficients(robot, cs, np.array([1.4, 1.5, 1.6])).unactuated
        if a[0] * a[2] < 0:
            break
    assert abs(a[1]) < 1e-12 and a[0] * a[2] < 0
    # start on the side from which the motion heads for theta_c
    starts = [th0 for th0 in (1.45, 1.55) if np.sign(rd.acceleration(robot, cs, th0, 0.0)) == np.sign(1.5 - th0)]
    assert starts
    import re

    for solve in (lambda: rd.half_swing(robot, cs, starts[0], search=0.2),
                  lambda: rd.integrate(robot, cs, starts[0], t_max=5.0)):
        with pytest.raises(rd.ReducedDynamicsError, match=r"alpha\(theta\) vanishes at theta = ") as e:
            solve()
        theta = float(re.search(r"theta = ([0-9.]+)", str(e.value)).group(1))
        assert abs(theta - 1.5) < 1e-3


def test_touchdown_and_switch_events(semiquad_robot, sets):
    cs = sets["C2"]
    sw1 = rd.half_swing(semiquad_robot, sets["C1"], 2.895)
    m = rd.integrate(semiquad_robot, cs, sw1.theta_end, stop_at=("switch",), theta_switch=2.85)
    assert m.end == "switch" and abs(m.theta[-1] - 2.85) < 1e-9
    sw = rd.half_swing(semiquad_robot, cs, sw1.theta_end, theta_switch=2.85)
    assert sw.end == "switch" and abs(sw.theta_end - 2.85) < 1e-12
    assert abs(sw.duration - m.t[-1]) / m.t[-1] < 1e-6


def test_wrong_size_set_is_refused(semiquad_robot):
    with pytest.raises(rd.ReducedDynamicsError, match="has 3 coordinates, the robot 5"):
        rd.coefficients(semiquad_robot, polynomial_constraints([[1.0, 0.0], [0.0, 1.0]]), 2.9)


def test_switch_just_short_of_a_turning_point(semiquad_robot, sets):
    """A segment that starts with speed just before its turning point (a switching surface placed
    there): finite, consistent sample times and the same duration as time integration."""
    cs = sets["C1"]
    full = rd.half_swing(semiquad_robot, cs, 2.895)
    th_s = full.theta_end - 2e-6
    first = rd.half_swing(semiquad_robot, cs, 2.895, theta_switch=th_s)
    assert first.end == "switch"
    rest = rd.half_swing(semiquad_robot, cs, th_s, float(first.dtheta[-1]))
    assert rest.end == "turning" and rest.duration < 0.05
    assert np.all(np.isfinite(rest.t)) and rest.t[-1] == rest.duration
    m = rd.integrate(semiquad_robot, cs, th_s, float(first.dtheta[-1]), stop_at=("turning",))
    assert abs(m.t[-1] - rest.duration) < 1e-6 * full.duration
    assert abs(first.duration + rest.duration - full.duration) < 1e-6 * full.duration


# Constraint sets from scripts/search_inside_gait.py's parametrization (cubics q2..q5 of theta, rows
# highest power first) on which the closed form once disagreed with time integration because its
# 1e-3 rad splines did not resolve a = 2 beta / alpha (found while searching gaits with polynomial sets):
# alpha crosses zero 2 mrad past where the old closed form reported a turning point ...
_RUNS_INTO_ALPHA_ZERO = (2.7031351596704773, [
    [732.2597446887919, -6197.554353833368, 17478.347051391735, -16423.40764784412],
    [-593.0122294042925, 4994.244238750202, -14012.863119289972, 13100.927716918122],
    [1219.7482419877865, -10250.366841997715, 28703.96587233885, -26784.647898566345],
    [-267.70355095669026, 2269.5579208346317, -6421.201970419682, 6063.620882816045]])
# ... and three that turn within a few spline steps of the start (the last after 0.35 mrad, a third of
# one), where the old one turned (spuriously) after exactly one step, with half periods of 1e146 s on
# the first and the last (there the sums of the splines also ran from the far end of their window,
# where exp(A) ~ 1e100 swamped the values near theta0)
_TURNS_WITHIN_A_FEW_STEPS = [
    (2.5947813152350663, [
        [4039202.876548381, -31468022.87109319, 81718654.0765941, -70737695.82857054],
        [-4609917.655392593, 35971029.58224772, -93559980.09755552, 81115703.16053866],
        [-1819083.86272993, 14212474.281515172, -37013863.37977095, 32131936.624740947],
        [-6712361.673951715, 52355283.922751054, -136120576.38980398, 117968248.90742679]]),
    (2.609761532565302, [
        [-183048.5524530629, 1442138.6945074338, -3787205.7397227674, 3315141.602103996],
        [95789.9181476739, -754504.7694736099, 1980922.5836937083, -1733548.0886850697],
        [-112481.87617336286, 887069.2687085144, -2331788.44417292, 2043041.952983499],
        [297176.26792645094, -2341857.7787241433, 6151479.962038023, -5386061.668632333]]),
    (2.679044706029761, [
        [6138920.479717195, -49390639.88898239, 132457263.45915788, -118409182.63528278],
        [-16801254.13139978, 135220040.6466568, -362759476.9866098, 324395499.0352736],
        [4732278.5683548, -38092824.24414738, 102210433.33828601, -91416895.9690802],
        [-15369988.282269515, 123737114.81482333, -332051013.2326912, 297021584.3623095]]),
]


def test_no_turning_point_next_to_alpha_zero(semiquad_robot):
    """Where the motion runs into alpha = 0 (Y = dtheta^2 grows without bound), the closed form names
    the same theta as time integration rather than a turning point its splines made up."""
    import re

    theta0, rows = _RUNS_INTO_ALPHA_ZERO
    cs = polynomial_constraints(rows)
    found = []
    for solve in (lambda: rd.half_swing(semiquad_robot, cs, theta0),
                  lambda: rd.integrate(semiquad_robot, cs, theta0, t_max=5.0, stop_at=("turning",))):
        with pytest.raises(rd.ReducedDynamicsError, match=r"alpha\(theta\) vanishes at theta = ") as e:
            solve()
        found.append(float(re.search(r"theta = ([0-9.]+)", str(e.value)).group(1)))
    assert abs(found[0] - found[1]) < 1e-4
    assert abs(found[0] - theta0) > 0.08  # 84 mrad from the start


@pytest.mark.parametrize("case", range(len(_TURNS_WITHIN_A_FEW_STEPS)))
def test_turning_point_within_a_few_spline_steps(semiquad_robot, case):
    """A swing of 0.35-7 mrad on a set whose alpha and beta change by tens of % per 1e-3 rad step:
    turning point and half period as time integration's (the step is refined until resolved;
    measured: within 3e-11 rad and 1.4e-7 relative)."""
    theta0, rows = _TURNS_WITHIN_A_FEW_STEPS[case]
    cs = polynomial_constraints(rows)
    sw = rd.half_swing(semiquad_robot, cs, theta0)
    m = rd.integrate(semiquad_robot, cs, theta0, t_max=5.0, stop_at=("turning",))
    assert sw.end == "turning" and m.end == "turning"
    assert 3e-4 < abs(sw.theta_end - theta0) < 1e-2
    assert abs(sw.theta_end - m.theta[-1]) < 1e-8
    assert abs(sw.duration - m.t[-1]) < 1e-6 * m.t[-1]


def test_thesis_swings_keep_the_default_step(semiquad_robot, sets):
    """The refinement only acts where the default splines are unresolved; on the thesis sets the
    default 1e-3 rad step is already converged: a 4x finer one moves the turning point by < 2e-9 rad
    and the half period by < 1e-6 (measured 8.9e-10 rad and 1.1e-7 on C1)."""
    for name, th0 in (("C1", 2.895), ("C2", 2.79)):
        a = rd.half_swing(semiquad_robot, sets[name], th0)
        b = rd.half_swing(semiquad_robot, sets[name], th0, step=2.5e-4)
        assert a.end == b.end == "turning"
        assert abs(a.theta_end - b.theta_end) < 2e-9
        assert abs(a.duration - b.duration) < 1e-6 * a.duration
