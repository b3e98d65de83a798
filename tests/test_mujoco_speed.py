"""The MuJoCo walk loop's fast paths equal the plain ones (issue 15): the contact forces from MuJoCo's
arrays equal ``mj_contactForce`` per contact, the feet's from the MJCF's contact sensors equal their
sums, the sensors' knee, hip and foot points and the shins' rotation equal MuJoCo's body and site
frames, and the plain-float stance coordinates equal
numpy's bit for bit. (The whole loop was checked bit for bit against a frozen copy of the loop before
its speed work when that work landed, commit 35757b4; the loop has changed on purpose since: the
lead-in tracker and the slide check.)"""

from __future__ import annotations

import math

import numpy as np
import pytest

mujoco = pytest.importorskip("mujoco")

from semiquad.engine import MujocoPlant  # noqa: E402
from semiquad.engine.start import start_state  # noqa: E402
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
        plant.reset(X, np.zeros(7))
        loaded = most = 0
        for k in range(200):
            u = np.zeros(4) if k < 100 else np.array([3.0, -2.0, 1.0, -4.0])
            plant.advance(u, 1e-3, 20.0 if 100 <= k < 110 else 0.0)
            per = plant.contact_forces()
            assert per.shape == (plant.data.ncon, 3)
            for i in range(plant.data.ncon):
                np.testing.assert_allclose(per[i], _contact_force_world(plant, i), rtol=0, atol=1e-12)
            Fh, Ff = plant.foot_forces()
            Rh, Rf = _foot_forces_per_contact(plant)
            np.testing.assert_allclose(np.concatenate([Fh, Ff]), np.concatenate([Rh, Rf]), rtol=0, atol=1e-12)
            loaded += (Rh[1] > 1.0) and (Rf[1] > 1.0)
            most = max(most, plant.data.ncon)
        assert loaded > 20  # both feet carried load (the shipped pose tips back onto the hind foot)
        assert most == (2 if tiles is None else 3)


def test_sensor_readout_equals_the_frames(plan, semiquad_robot):
    """lowest_joint and feet_rolling (read from the MJCF's sensors) equal what MuJoCo's body and
    site frames give (xpos of the shins' and thighs' origins, site_xpos of the feet, atan2 of the
    shins' xmat), exactly, along a driven fall with contacts made and broken."""
    X, _ = start_state(plan, semiquad_robot.params)
    plant = MujocoPlant(semiquad_robot.params)
    plant.reset(X, np.zeros(7))
    m, d = plant.model, plant.data
    bodies = [m.body(b).id for b in ("hind_shin", "hind_thigh", "front_thigh", "front_shin")]
    sites = [m.site(f).id for f in ("hind_foot", "front_foot")]
    low = []
    for k in range(400):
        plant.advance(np.array([3.0, -2.0, 1.0, -4.0]) * np.sin(k / 40.0), 1e-3)
        assert plant.lowest_joint() == min(d.xpos[b, 2] for b in bodies)
        xh, bh, xf, bf = plant.feet_rolling()
        assert (xh, xf) == (d.site_xpos[sites[0], 0], d.site_xpos[sites[1], 0])
        for beta, b in ((bh, bodies[0]), (bf, bodies[3])):
            assert beta == math.atan2(d.xmat[b, 2], d.xmat[b, 0])
        low.append(plant.lowest_joint())
    assert max(low) - min(low) > 0.01  # the pose moved


def _foot_forces_per_contact(plant: MujocoPlant) -> tuple[np.ndarray, np.ndarray]:
    """Each foot's reaction (x, y) summed over its contacts from ``mj_contactForce`` (the plain path)."""
    feet = (plant.model.geom("hind_foot").id, plant.model.geom("front_foot").id)
    out = [np.zeros(2), np.zeros(2)]
    for i in range(plant.data.ncon):
        c = plant.data.contact[i]
        for k, g in enumerate(feet):
            if g in (c.geom1, c.geom2):
                w = _contact_force_world(plant, i)
                out[k] += w[[0, 2]]
    return out[0], out[1]


def test_stance_floats_are_the_numpy_coordinates_bit_for_bit():
    """The loop's plain-float stance coordinates (eq. 29, renumbered for the front stance, q_1 on the
    orbit's branch) equal stance_coordinates + on_branch exactly, for both stances and any turn."""
    from semiquad.walk.stance import on_branch, stance_coordinates, stance_floats

    rng = np.random.default_rng(5)
    for _ in range(3000):
        X, dX = rng.normal(0.0, 3.0, 7), rng.normal(0.0, 5.0, 7)
        theta0 = float(rng.normal(0.0, 4.0))
        for stance in ("hind", "front"):
            q, dq = stance_coordinates(X, dX, stance)
            qf, dqf = stance_floats(X.tolist(), dX.tolist(), stance, theta0)
            assert np.array_equal(on_branch(q, theta0), qf) and np.array_equal(dq, dqf)
