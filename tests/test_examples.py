"""The examples/ scripts run (short settings, in a temporary folder) and do what they say."""

from __future__ import annotations

import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parent.parent
EX = ROOT / "examples"


def run(tmp_path, script, *args) -> str:
    env = dict(os.environ, PYTHONPATH=str(ROOT) + os.pathsep + os.environ.get("PYTHONPATH", ""))
    p = subprocess.run([sys.executable, str(EX / script), *args], cwd=tmp_path, env=env, capture_output=True,
                       text=True, timeout=300)
    assert p.returncode == 0, p.stderr
    return p.stdout


def test_design_then_orbit(tmp_path):
    robot = ROOT / "assets" / "robots" / "kneed_walker.toml"
    out = run(tmp_path, "design_constraint_set.py", str(robot), "-o", "kw.json")
    assert "mirrored step not offered" in out and (tmp_path / "kw.json").exists()
    out = run(tmp_path, "compute_orbit.py", "kw.json")
    assert "Kneed walker, set S1: period" in out


def test_run_controller_converges(tmp_path):
    out = run(tmp_path, "run_controller.py", "--periods", "3", "--steps", "200", "--samples", "400")
    ys = [float(line.split("max |y| ")[1].split()[0]) for line in out.splitlines() if "max |y|" in line]
    assert len(ys) == 3 and ys[2] < ys[1] < ys[0]


def test_export_matlab(tmp_path):
    from scipy.io import loadmat

    run(tmp_path, "export_matlab.py", "-o", "m.mat")
    m = loadmat(tmp_path / "m.mat")
    assert m["q"].shape[1] == 3 and np.all(np.diff(m["t"].ravel()) >= 0)
    np.testing.assert_allclose(m["q"][:, 0], m["q1"].ravel())


@pytest.mark.parametrize("script", sorted(p.name for p in EX.glob("*.py")))
def test_every_example_is_tested(script):
    assert script in Path(__file__).read_text(encoding="utf-8")


def test_robot_info(tmp_path):
    out = run(tmp_path, "robot_info.py")
    assert "SemiQuad: 5 links" in out and "M(q) symmetric: True" in out


def test_equilibria_of_c1(tmp_path):
    out = run(tmp_path, "equilibria.py")
    assert "C1: 2 equilibria" in out and "centre (stable)" in out and "saddle (unstable)" in out


def test_general_integral_stays_at_zero(tmp_path):
    out = run(tmp_path, "general_integral.py")
    closed, timed = (float(line.split("turns at ")[1].split()[0]) for line in out.splitlines()[:2])
    assert abs(closed - timed) < 1e-6
    assert float(out.split("max |I| along the integrated motion: ")[1].split()[0]) < 1e-8


def test_transverse_linearization(tmp_path):
    out = run(tmp_path, "transverse_linearization.py", "--samples", "200")
    assert "x_perp has 9 states, v has 4 inputs" in out and "open-loop |multipliers|" in out


def test_periodic_riccati(tmp_path):
    out = run(tmp_path, "periodic_riccati.py", "--steps", "60")
    mult = [float(m) for m in out.split("closed-loop |multipliers|: ")[1].splitlines()[0].split(", ")]
    assert len(mult) == 9 and max(mult) < 1 and "positive definite: True" in out


def test_gait_is_feasible(tmp_path):
    out = run(tmp_path, "gait.py")
    assert "period 4.7799 s" in out and "0 failed: feasible" in out


def test_walk_on_the_own_model(tmp_path):
    out = run(tmp_path, "walk_own_model.py", "--steps", "2")
    assert "status ok, 2 steps" in out and "jumps ('switch', 'step', 'switch', 'step')" in out


def test_walk_in_mujoco(tmp_path):
    out = run(tmp_path, "walk_mujoco.py", "--steps", "1")
    assert out.startswith("status ok") and "step 0: length" in out


def test_export_models(tmp_path):
    out = run(tmp_path, "export_models.py", "-o", "models")
    assert float(out.split("max difference ")[1]) < 1e-10
    assert {p.name for p in (tmp_path / "models").iterdir()} == {"pinned.xml", "floating.xml", "robot.urdf"}


def test_sweep(tmp_path):
    out = run(tmp_path, "sweep.py", "--points", "2")
    assert "4 designs of theta0, phi0_q2" in out


def test_ideal_tracking(tmp_path):
    out = run(tmp_path, "ideal_tracking.py", "--samples", "3")
    assert "of 3 robots switch and land every step" in out and out.count("  robot ") == 3


def test_reparameterize_recording(tmp_path):
    out = run(tmp_path, "reparameterize_recording.py", "-o", "fit.json")
    assert "2 segment(s)" in out and (tmp_path / "fit.json").exists()
    from semiquad.vhc.gaitfile import load_gait

    assert len(load_gait(tmp_path / "fit.json").gait.segments) == 2
