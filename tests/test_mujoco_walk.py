"""The walk in MuJoCo: saturation, phases from the measured contacts, the status values."""

from __future__ import annotations

import dataclasses
import threading

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from semiquad.engine import EngineError, MujocoPlant, Push, walk_mujoco  # noqa: E402
from semiquad.engine.mujoco_walk import LEAD_IN, LEAD_IN_MOST  # noqa: E402
from semiquad.engine.robustness import Sample, draw_samples, perturbed_params, terrain_tiles  # noqa: E402
from semiquad.engine.start import start_state  # noqa: E402
from semiquad.estimation import missed_landing  # noqa: E402
from semiquad.model.floating import FloatingModel  # noqa: E402
from semiquad.walk import design_walk, simulate_walk  # noqa: E402


@pytest.fixture(scope="module")
def plan():
    return design_walk()


def test_torques_saturate_at_the_robot_files_limits(semiquad_robot, plan):
    plant = MujocoPlant(semiquad_robot.params)
    plant.reset(*start_state(plan, semiquad_robot.params))
    u = plant.advance([100.0, -100.0, 5.0, -30.0], 1e-3)
    np.testing.assert_allclose(u, [20.0, -20.0, 5.0, -20.0])
    np.testing.assert_allclose(plant.data.actuator_force, [20.0, -20.0, 5.0, -20.0])


def test_measured_contact_forces_are_newtons_law(semiquad_robot, plan):
    """The feet's measured reactions (from MuJoCo's contacts) are the robot's mass times its COM
    acceleration plus its weight, for a robot put down on both feet and left to fall (zero torque)."""
    plant = MujocoPlant(semiquad_robot.params)
    X, _ = start_state(plan, semiquad_robot.params, clearance=0.0)
    plant.reset(X, np.zeros(7))
    plant.advance(np.zeros(4), 0.03)
    m_tot, g, dt = semiquad_robot.params.total_mass, semiquad_robot.params.g, plant.timestep
    fm = FloatingModel(semiquad_robot.params)
    p = semiquad_robot.params.m

    def com_velocity():
        X, dX = plant.state()
        return np.einsum("k,kij,j->i", p, fm.link_com_jacobians(X), dX) / m_tot

    v0 = com_velocity()
    plant.advance(np.zeros(4), dt)  # one timestep: the forces read now are the ones it used
    a = (com_velocity() - v0) / dt
    meas = plant.measure()
    F = meas.F_hind + meas.F_front
    assert meas.F_hind[1] > 1 and meas.F_front[1] > 1
    np.testing.assert_allclose(F, m_tot * (a + [0.0, g]), rtol=0, atol=2e-3 * m_tot * g)  # implicitfast: a within 0.1 %


def test_single_support_phases_come_from_the_contacts(plan):
    """The first single support in MuJoCo: lift-off at once, the C1 -> C2 switch and the touchdown
    from the measured swing-foot force, at the own model's times (2.395 s touchdown) and step length."""
    res = walk_mujoco(plan, 1, record_dt=1e-3)
    own = simulate_walk(plan, 1).steps[0]
    assert len(res.touchdowns) == 1
    ss = res.phase != "DS"
    t_td = res.t[np.flatnonzero(~ss)[0]]
    assert t_td == pytest.approx(own.t_touchdown, abs=0.05)  # the MuJoCo start lifts the foot 0.5 mm
    # before the touchdown the swing (front) foot carries nothing; after it, it is loaded
    assert np.all(res.F_front[(res.t > 0.05) & (res.t < t_td - 0.002), 1] < 0.05)
    assert res.F_front[np.flatnonzero(~ss)[0], 1] > 1.0
    switch = res.t[np.flatnonzero(res.phase == "SS C2")[0]]
    assert 0.3 < switch < t_td - 0.3


def test_status_values(plan, semiquad_robot, monkeypatch):
    """A large push makes it fall; on a floor of friction 0.02 a foot slides: 'slipped'; a robot whose
    motors (1 N m) cannot hold it up collapses: 'fell', a knee or hip on the ground."""
    import semiquad.engine.mujoco_walk as mw

    pushed = walk_mujoco(plan, 1, push=Push(0.3, -8.0))
    assert pushed.status in ("fell", "slipped") and pushed.where.step == 0 and pushed.reason
    assert pushed.steps == ()
    plant = mw.MujocoPlant
    monkeypatch.setattr(mw, "MujocoPlant", lambda params, **k: plant(params, **{**k, "mu": 0.02}))
    slippery = walk_mujoco(plan, 1)
    assert slippery.status == "slipped" and "slid" in slippery.reason
    monkeypatch.setattr(mw, "MujocoPlant", plant)
    params = semiquad_robot.params
    weak = dataclasses.replace(params, limits=dataclasses.replace(params.limits, tau_max=np.full(4, 1.0)))
    fallen = walk_mujoco(plan, 1, robot_mismatch=weak)
    assert fallen.status == "fell" and "knee or hip" in fallen.reason and fallen.steps == ()
    with pytest.raises(EngineError, match="rate"):
        walk_mujoco(plan, 1, rate=3000.0)


@pytest.mark.slow
def test_the_shipped_design_walks_20_steps_in_mujoco(plan):
    """Nominal robot at 1 kHz without noise: 20 steps 'ok', every designed segment of every step run
    (switched at the plant's measured turning point: each lasts between half and twice its designed
    duration; switching on the model's phase skipped C1 from the third step on), every step's length
    within 1 mm of the gait's, every torque within the motors' limits, every step's statistics
    recorded, and no joint below the ground. Every landed foot is down when the lead-in ends: no
    double support extends it (:class:`semiquad.walk.double_support.lead_in_tracker.LeadIn`)."""
    res = walk_mujoco(plan, 20)
    assert res.status == "ok", res.reason
    assert len(res.steps) == 20
    tau_max = np.asarray(plan.tau_max)
    for s in res.steps:
        assert len(s.segment_times) == len(s.nominal_segment_times) == 2, s
        for ran, designed in zip(s.segment_times, s.nominal_segment_times):
            assert 0.5 * designed < ran < 2.0 * designed, s
        assert abs(s.step_length - s.nominal_step_length) < 1e-3, s
        assert 15.0 < s.max_torque <= tau_max.max() + 1e-9, s
        assert 0.0 < s.max_friction_ratio <= plan.mu + 1e-6, s
        assert s.stance_slip < 5e-3
        assert s.lead_in == pytest.approx(LEAD_IN, abs=1.5e-3), s
    assert np.all(np.abs(res.u) <= tau_max + 1e-9)
    m = plan.model
    assert min(float(m.joint_positions(X)[1:-1, 1].min()) for X in res.X) > 0.0
    t_end = [s.t_end for s in res.steps]
    assert np.all(np.diff(t_end) > 0) and res.steps[-1].t_end == pytest.approx(res.sim_time, abs=2e-3)


def test_a_skipped_segment_is_a_named_status_never_ok(plan):
    """Switching on the model's projected phase (switch_on='phase'): after the second double support
    C1's projected phase already reads T/2 at its start, so C1 runs for no time. The walk ends
    'skipped' there, saying which segment and how long it ran, with the two steps before it kept."""
    res = walk_mujoco(plan, 6, switch_on="phase")
    assert res.status == "skipped", res.summary
    assert (res.where.step, res.where.segment) == (2, "C1") and "ran 0.000 s of its designed 1.033 s" in res.reason
    assert len(res.steps) == 2 and all(min(s.segment_times) > 0.5 for s in res.steps)
    with pytest.raises(EngineError, match="switch_on: expected 'turning' or 'phase'"):
        walk_mujoco(plan, 1, switch_on="time")  # type: ignore[arg-type]


def test_robustness_samples_are_seeded_and_physical(semiquad_robot):
    a = draw_samples(3, size=0.1, push=1.0, terrain=0.003, seed=4)
    b = draw_samples(3, size=0.1, push=1.0, terrain=0.003, seed=4)
    assert a == b
    p = perturbed_params(semiquad_robot.params, a[0])
    r = np.asarray(a[0].l)
    assert np.all(np.abs(r - 1) <= 0.02) and np.all(p.s <= p.l) and np.all(p.s >= 0)
    np.testing.assert_allclose(p.m / semiquad_robot.params.m, a[0].m)
    tiles = terrain_tiles(a[0])
    assert tiles is not None and any(h != 0 for _, _, h in tiles)
    assert all(h == 0 for x0, x1, h in tiles if x0 <= 0.0 < x1)


def test_a_sample_of_unit_factors_is_the_nominal_robot_and_walk(plan, semiquad_robot):
    """All factors 1.0: the plant's parameters are the nominal ones bit for bit, so its MuJoCo walk is
    the nominal walk exactly (the robustness study's mismatch path adds nothing of its own; and a
    walk does not leave its double-support plans in the plan for the next walk to start from)."""
    base = semiquad_robot.params
    one = Sample(0, (1.0,) * 5, (1.0,) * 5, (1.0,) * 5, (1.0,) * 5, None, 0.0)
    p = perturbed_params(base, one)
    for name in ("l", "s", "m", "Iy", "Ia"):
        assert np.array_equal(getattr(p, name), getattr(base, name)), name
    assert p.content_hash() == base.content_hash()
    nominal = walk_mujoco(plan, 1, record_dt=0.05)
    same = walk_mujoco(plan, 1, robot_mismatch=p, record_dt=0.05)
    assert (same.status, same.reason) == (nominal.status, nominal.reason)
    assert np.array_equal(same.X, nominal.X)


class _StopAfter(threading.Event):
    """A cancel event that is set from the n-th look on (the walk looks before each phase, and
    walk_mujoco every 0.1 s simulated within one)."""

    def __init__(self, n: int):
        super().__init__()
        self.n = n

    def is_set(self) -> bool:
        self.n -= 1
        return self.n < 0


def test_a_tiny_mismatch_gives_a_nearby_walk(plan, semiquad_robot):
    """Every mass, inertia, COM distance and length e = 1e-4 off: the first 1.5 s of single support
    stay near the nominal walk's and move away linearly in e (2e gives twice the deviation): the
    mismatch path is smooth (the COM distances' convention, s from the link's end on the hind leg,
    c = l - s, kept). The slow C1 rocking (its bowl is shallow) amplifies: ~20 rad per unit of e."""
    base = semiquad_robot.params
    nominal = walk_mujoco(plan, 1, record_dt=0.01, cancel=_StopAfter(17))
    dev = []
    for e in (1e-4, 2e-4):
        f = (1 + e, 1 - e, 1 + e, 1 - e, 1 + e)
        p = perturbed_params(base, Sample(0, f, f, f[::-1], f, None, 0.0))
        np.testing.assert_allclose(p.com_distance, base.com_distance * np.array(f[::-1]), rtol=1e-12)
        np.testing.assert_allclose(p.l, base.l * np.array(f), rtol=1e-15)
        near = walk_mujoco(plan, 1, robot_mismatch=p, record_dt=0.01, cancel=_StopAfter(17))
        assert near.status == "cancelled" and len(near.touchdowns) == 0
        k = min(len(near.t), len(nominal.t))
        assert np.array_equal(near.t[:k], nominal.t[:k]) and near.t[k - 1] >= 1.4
        dev.append(np.max(np.abs(near.X[:k] - nominal.X[:k])))
    assert dev[0] < 5e-3
    assert 1.6 < dev[1] / dev[0] < 2.4


@pytest.mark.slow
def test_with_noise_and_a_delay_the_lead_in_tracker_carries_the_double_supports(plan):
    """Sensor noise 1e-4 rad (1e-3 rad/s) and a one-sample delay, the shipped defaults (the controller
    reads the state estimate, :mod:`semiquad.estimation.state_estimator`): 20 steps 'ok'; the steady step
    length (the mean over steps 3-20) within 1 mm of the gait's, every step within 1.5 mm, 2.5 mm where
    the foot reached for the ground or followed a step that did
    (:class:`semiquad.estimation.missed_landing.MissedLanding`). Measured over 4 seeds: 'ok', steps within
    0.52-0.92 mm, steady 0.25-0.31 mm. On the raw sensors (``estimate=False``, with the unbiased
    dtheta^2 of :mod:`semiquad.estimation.noisy_speed` and the reach) over 8 seeds: 'ok', 0.71-0.96 mm
    (``scripts/missed_landings.py``); before those two, a foot that turned just above the ground three
    times stopped the walk (step 19 of seed 3 here, of seed 0 in CI).
    Without the lead-in tracker (``lead_in=0``) and with session 7's 5 mm of double-support
    clearance the delay alone makes the first double support fall: the closed-chain controller
    leaves the rotation about the old stance foot open-loop while the landed foot carries almost
    nothing (docs/mujoco.md). (With the 8 mm plans that one step survives.)"""
    res = walk_mujoco(plan, 20, noise=1e-4, delay=True)
    assert res.settings["estimate"] is True and res.settings["unbias_speed"] is False
    assert res.status == "ok", res.reason
    assert len(res.steps) == 20
    err = [s.step_length - s.nominal_step_length for s in res.steps]
    assert abs(np.mean(err[2:])) < 1e-3, err
    for i, s in enumerate(res.steps):
        near_reach = s.reached or (i > 0 and res.steps[i - 1].reached)
        assert abs(err[i]) < (2.5e-3 if near_reach else 1.5e-3), s
        assert s.reached == (s.missed_landings >= missed_landing.REACH_AFTER)
    bare = walk_mujoco(dataclasses.replace(plan, ds_clearance=0.005), 1, delay=True, lead_in=0.0)
    assert bare.status == "fell" and len(bare.touchdowns) == 1 and bare.steps == ()


@pytest.mark.slow
def test_noise_1e3_with_a_delay_walks_20_steps_within_1_mm(plan):
    """The issue's number, with the shipped defaults for noisy sensors (what ``semiquad walk --engine
    mujoco --steps 20 --noise 1e-3 --delay`` runs: the state estimate, the 1 mm vertical landing aim
    of :func:`semiquad.engine.sensing.noisy_landing`, the lead-in that waits for the landed foot,
    the return gains, 8 mm double-support clearance): 20 steps 'ok', the steady step length (mean of
    steps 3-20) within 1 mm of the gait's, every designed segment run, every slide under the limit.
    Measured on seeds 0-2 with the switch at the plant's turning point: 3 of 3 'ok', steady
    0.17-0.22 mm; the runs are chaotic (docs/mujoco.md, "Sensor noise"), so this checks seed 0 only
    (0.19 mm)."""
    from semiquad.engine.sensing import noisy_landing

    depth, direction = noisy_landing(1e-3, None, None, None)
    noisy = design_walk(landing_depth=depth, landing_direction=direction)
    res = walk_mujoco(noisy, 20, noise=1e-3, delay=True, seed=0)
    assert res.settings["estimate"] is True
    assert res.status == "ok", res.reason
    assert len(res.steps) == 20
    err = [s.step_length - s.nominal_step_length for s in res.steps]
    assert abs(np.mean(err[2:])) < 1e-3, err
    assert all(min(a / b for a, b in zip(s.segment_times, s.nominal_segment_times)) > 0.5 for s in res.steps)
    assert max(s.stance_slip for s in res.steps) < 5e-3
    assert LEAD_IN_MOST >= max(s.lead_in for s in res.steps) > LEAD_IN + 0.05  # a landed foot was in the air


def _landing_spot(plan, depth):
    """Ground tiles with the first step's landing spot (+-30 mm) ``depth`` [m] low."""
    X0, _ = start_state(plan, plan.robot.params)
    x = float(plan.model.joint_positions(X0)[-1, 0] + plan.gait.step_lengths[0])
    return [(-1.0, x - 0.03, 0.0), (x - 0.03, x + 0.03, -depth), (x + 0.03, 3.0, 0.0)]


def test_a_foot_that_misses_a_low_landing_spot_reaches_down(plan, monkeypatch):
    """The first step's landing spot 0.5 mm low: the swing foot turns above it twice, then reaches
    down and lands (measured 0.54 mm short, at 0.012 m/s) and the walk goes on; with the reach
    switched off it turns above it until the step's time is up: 'fell'."""
    terrain = _landing_spot(plan, 5e-4)
    res = walk_mujoco(plan, 2, terrain=terrain)
    assert res.status == "ok", res.reason
    first = res.steps[0]
    assert first.missed_landings == missed_landing.REACH_AFTER and first.reached
    assert abs(first.step_length - first.nominal_step_length) < 1e-3
    assert not res.steps[1].reached
    monkeypatch.setattr(missed_landing, "REACH_AFTER", 10**6)
    stuck = walk_mujoco(plan, 2, terrain=terrain)
    assert stuck.status == "fell" and "no touchdown" in stuck.reason and len(stuck.touchdowns) == 0


def test_a_slip_is_sliding_not_the_rolling_of_the_foot_spheres(plan, semiquad_robot):
    """Over the first double support the hind foot's centre moves ~4 mm while its shin turns: the
    2 mm sphere rolls (centre move = r x rotation to within 0.5 mm), and the slide the check measures
    stays under 1 mm."""
    import semiquad.engine.mujoco_walk as mw

    seen = {}
    orig = mw.MujocoWalkPlant._advance

    def advance(self, t, now, u, label, cancel):
        end = orig(self, t, now, u, label, cancel)
        if self.phase == "DS":
            if "a" not in seen:
                seen["a"] = self.plant.feet_rolling()
            seen["b"] = self.plant.feet_rolling()
            seen["slide"] = self.plant.slide(seen["a"])
        return end

    mw.MujocoWalkPlant._advance = advance
    try:
        res = walk_mujoco(plan, 1)
    finally:
        mw.MujocoWalkPlant._advance = orig
    assert res.status == "ok"
    a, b = seen["a"], seen["b"]
    moved = b[0] - a[0]
    rolled = 0.002 * (b[1] - a[1])
    assert abs(moved) > 3e-3 and abs(moved - rolled) < 5e-4
    assert abs(seen["slide"][0]) < 1e-3 and res.steps[0].stance_slip < 3e-3


def test_the_per_segment_controller_walks_in_mujoco_too():
    """``design_walk(controller='segments')`` (each segment's own rocking-orbit gain, section 5.2) in the
    same loop: 4 steps 'ok' within 1 mm of the gait's (measured: 20 steps, 0.54 mm)."""
    res = walk_mujoco(design_walk(controller="segments"), 4)
    assert res.status == "ok", res.reason
    assert all(abs(s.step_length - s.nominal_step_length) < 1e-3 for s in res.steps)


def test_the_unbiased_square_is_on_unless_the_plan_aims_its_landings(plan):
    """walk_mujoco(unbias_speed=None): on for the shipped plan, off for an aimed one and for a walk on the
    state estimate (the default with noise), as asked otherwise;
    on, it changes the controller's input (the first 0.1 s with noise 1e-4 end elsewhere), off with no
    noise it changes nothing."""
    def looks_once():  # the walk looks before the first segment, then after 100 samples
        return _StopAfter(1)  # ... where it ends 'cancelled' at 0.1 s

    aimed = design_walk(landing_depth=0.002)
    assert walk_mujoco(plan, 1, cancel=looks_once()).settings["unbias_speed"] is True
    assert walk_mujoco(aimed, 1, cancel=looks_once()).settings["unbias_speed"] is False
    assert walk_mujoco(aimed, 1, cancel=looks_once(), unbias_speed=True).settings["unbias_speed"] is True
    # it reads the estimate
    assert walk_mujoco(plan, 1, noise=1e-4, cancel=looks_once()).settings["unbias_speed"] is False
    on, off = (walk_mujoco(plan, 1, noise=1e-4, cancel=looks_once(), record_dt=1e-3, unbias_speed=u, estimate=False)
               for u in (True, False))
    assert on.status == off.status == "cancelled"
    assert np.max(np.abs(on.X[-1] - off.X[-1])) > 1e-9
    quiet = [walk_mujoco(plan, 1, cancel=looks_once(), record_dt=1e-3, unbias_speed=u).X for u in (True, False)]
    assert np.array_equal(*quiet)
