"""The comparison study: every controller through the same closed loop, and ``semiquad compare --quick``."""

from __future__ import annotations

import json

import numpy as np
import pytest

from semiquad.cli import main
from semiquad.compare.study import CONTROLLERS, OnPlant, design, period_map_multipliers, rate, sampled_runs
from semiquad.control.closed_loop import simulate, start_state
from semiquad.errors import ControlError
from semiquad.vhc.gait import compute_gait, thesis_balanced_gait


@pytest.fixture(scope="module")
def c1(semiquad_robot):
    return compute_gait(semiquad_robot, thesis_balanced_gait(), samples=101).segments[0]


@pytest.mark.parametrize("kind", CONTROLLERS)
def test_every_controller_holds_the_orbit_from_its_rest_point(c1, kind):
    ctl, orbit = design(kind, c1.robot, c1.constraints, float(c1.swing.theta0))
    run = simulate(orbit, ctl, *orbit.state(0.0), periods=1.0)
    assert run.status == "ok", run.reason
    assert run.distance.max() < 1e-3


def test_on_plant_with_the_design_robot_is_the_same_loop(c1):
    ctl, orbit = design("transverse", c1.robot, c1.constraints, float(c1.swing.theta0))
    q0, dq0 = start_state(orbit, q_offset=np.array([0.0, 0.05, 0.0, 0.0, 0.0]))
    a = simulate(orbit, ctl, q0, dq0, periods=0.5, rtol=1e-10, atol=1e-12)
    b = simulate(orbit, OnPlant(ctl), q0, dq0, periods=0.5, rtol=1e-10, atol=1e-12)
    np.testing.assert_allclose(a.q, b.q, atol=1e-7)


def test_period_map_multipliers_match_the_transverse_design(c1):
    """The full loop's multipliers by finite differences: the tangent's 1 plus the transverse design's
    2n-1 multipliers of A - B K (eqs. 63-67), computed by a different route."""
    ctl, orbit = design("transverse", c1.robot, c1.constraints, float(c1.swing.theta0))
    mu = period_map_multipliers(orbit, ctl)
    assert np.min(np.abs(mu - 1.0)) < 1e-4
    np.testing.assert_allclose(rate(mu, True), np.abs(ctl.riccati.multipliers).max(), rtol=0.05)


def test_sampled_runs_without_noise_stay_on_the_orbit(c1):
    ctl, orbit = design("io_linearization", c1.robot, c1.constraints, float(c1.swing.theta0))
    q0, dq0 = orbit.state(0.0)
    alive, worst = sampled_runs(orbit, ctl, q0[None], dq0[None], np.zeros(1), periods=0.5, control_period=4e-3)
    assert alive.all() and worst[0] < 1e-2  # the 4 ms hold alone moves I a little, and nothing restores it


def test_unknown_controller_is_refused(c1):
    with pytest.raises(ControlError, match="expected one of"):
        design("mpc", c1.robot, c1.constraints, 2.9)


@pytest.mark.slow
def test_compare_quick_writes_the_table_and_figures(tmp_path):
    out = tmp_path / "cmp"
    assert main(["compare", "--quick", str(out)]) == 0
    res = json.loads((out / "results.json").read_text())
    rows = res["sets"]["C1"]["controllers"]
    assert set(rows) == set(CONTROLLERS)
    table = (out / "table.md").read_text()
    for row in rows.values():
        assert row["label"] in table
        assert row["reference"]["status"] == "ok"
        assert np.isfinite(row["rate"]) and row["call_time"]["one_thread"] > 0
    for name in ("compare_distance.png", "compare_torque.png", "compare_roa.png", "compare_multipliers.png"):
        assert (out / name).stat().st_size > 1000
    assert "/proc/loadavg" in table
