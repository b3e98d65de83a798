"""The MuJoCo walk loop's speed work leaves its results as they were (issue 15): the contact forces
from MuJoCo's arrays equal ``mj_contactForce`` per contact, and whole walks equal the frozen
pre-change loop (tests/_mujoco_walk_reference.py) run in the same process."""

from __future__ import annotations

import threading

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from _mujoco_walk_reference import ReferencePlant, walk_mujoco_reference  # noqa: E402

from semiquad.engine import MujocoPlant, Push, walk_mujoco  # noqa: E402
from semiquad.engine.mujoco_walk import start_state  # noqa: E402
from semiquad.walk import design_walk  # noqa: E402


@pytest.fixture(scope="module")
def plan():
    return design_walk()


def _contact_force_world(plant: MujocoPlant, i: int) -> np.ndarray:
    """Contact i's force on its foot in world axes (x, y, z) from ``mj_contactForce``."""
    f6 = np.zeros(6)
    mujoco.mj_contactForce(plant.model, plant.data, i, f6)
    w = plant.data.contact.frame[i].reshape(3, 3).T @ f6[:3]
    return -w if w[2] < 0 else w


def test_contact_forces_equal_mj_contact_force(plan, semiquad_robot):
    """Both feet put down and the robot left to settle (zero torque), then pushed and driven: at every
    sample each contact's force from the arrays equals mj_contactForce's, and the feet's sums equal
    the per-contact loop's (1e-12 N); on a floor of two tiles meeting under the front foot that foot
    has two contacts."""
    X, _ = start_state(plan, semiquad_robot.params, clearance=0.0)
    probe = MujocoPlant(semiquad_robot.params)
    probe.reset(X, np.zeros(7))
    xf = float(probe.feet()[1, 0])
    for tiles in (None, [(-1.0, xf, 0.0), (xf, 1.0, 0.0)]):
        plant = MujocoPlant(semiquad_robot.params, terrain=tiles)
        ref = ReferencePlant(semiquad_robot.params, terrain=tiles)
        for p in (plant, ref):
            p.reset(X, np.zeros(7))
        loaded = most = 0
        for k in range(200):
            u = np.zeros(4) if k < 100 else np.array([3.0, -2.0, 1.0, -4.0])
            for p in (plant, ref):
                p.advance(u, 1e-3, 20.0 if 100 <= k < 110 else 0.0)
            per = plant.contact_forces()
            assert per.shape == (plant.data.ncon, 3)
            for i in range(plant.data.ncon):
                np.testing.assert_allclose(per[i], _contact_force_world(plant, i), rtol=0, atol=1e-12)
            Fh, Ff = plant.foot_forces()
            Rh, Rf = ref.foot_forces()
            np.testing.assert_allclose(np.concatenate([Fh, Ff]), np.concatenate([Rh, Rf]), rtol=0, atol=1e-12)
            loaded += (Rh[1] > 1.0) and (Rf[1] > 1.0)
            most = max(most, plant.data.ncon)
        assert loaded > 20  # both feet carried load (the shipped pose tips back onto the hind foot)
        assert most == (2 if tiles is None else 3)


class _StopAfter(threading.Event):
    def __init__(self, n: int):
        super().__init__()
        self.n = n

    def is_set(self) -> bool:
        self.n -= 1
        return self.n < 0


def _assert_same_walk(a, b, tol: float = 0.0) -> None:
    """The same walk; tol 0: bit for bit (the optimised loop does the same float operations)."""
    assert (a.status, a.reason, a.touchdowns, a.sim_time) == (b.status, b.reason, b.touchdowns, b.sim_time)
    assert np.array_equal(a.t, b.t) and np.array_equal(a.phase, b.phase)
    for name in ("X", "u", "F_hind", "F_front"):
        np.testing.assert_allclose(getattr(a, name), getattr(b, name), rtol=0, atol=tol, err_msg=name)
    assert len(a.steps) == len(b.steps)
    for s, r in zip(a.steps, b.steps):
        np.testing.assert_allclose(np.hstack([v for v in s[2:] if not isinstance(v, str)]),
                                   np.hstack([v for v in r[2:] if not isinstance(v, str)]), rtol=0, atol=tol)


def test_the_nominal_walk_is_the_reference_loops(plan):
    """Two steps of the shipped walk (a hind- and a front-stance single support, touchdowns,
    double-support plans and control) at every 1 ms sample: the same status, reason, phases, step
    records and time series as the pre-change loop, bit for bit (without the lead-in tracker, which
    the pre-change loop did not have)."""
    warm = dict(plan.ds_warm_starts)
    a = walk_mujoco(plan, 2, record_dt=1e-3, warm_starts=dict(warm), lead_in=0.0)
    b = walk_mujoco_reference(plan, 2, record_dt=1e-3, warm_starts=dict(warm))
    assert a.status == "ok" and len(a.steps) == 2 and a.steps[1].stance == "front"
    _assert_same_walk(a, b)


def test_noise_delay_and_a_push_are_the_reference_loops(plan):
    """Sensor noise (seeded), the one-sample delay and a push: the first 1.0 s as the pre-change loop."""
    kw = dict(noise=1e-3, delay=True, seed=3, push=Push(0.2, 0.3), record_dt=2e-3)
    a = walk_mujoco(plan, 1, cancel=_StopAfter(9), lead_in=0.0, **kw)
    b = walk_mujoco_reference(plan, 1, cancel=_StopAfter(9), **kw)
    assert a.status == "cancelled" and a.sim_time == pytest.approx(1.0, abs=2e-3)
    _assert_same_walk(a, b)


def test_stance_floats_are_the_numpy_coordinates_bit_for_bit():
    """The loop's plain-float stance coordinates (eq. 29, renumbered for the front stance, q_1 on the
    orbit's branch) equal stance_coordinates + on_branch exactly, for both stances and any turn."""
    from semiquad.engine.mujoco_walk import stance_floats
    from semiquad.walk.stance import on_branch, stance_coordinates

    rng = np.random.default_rng(5)
    for _ in range(3000):
        X, dX = rng.normal(0.0, 3.0, 7), rng.normal(0.0, 5.0, 7)
        theta0 = float(rng.normal(0.0, 4.0))
        for stance in ("hind", "front"):
            q, dq = stance_coordinates(X, dX, stance)
            qf, dqf = stance_floats(X.tolist(), dX.tolist(), stance, theta0)
            assert np.array_equal(on_branch(q, theta0), qf) and np.array_equal(dq, dqf)
