"""A robot without a gait opens a design from scratch; the studio computes and stabilises it."""

from __future__ import annotations

import json

import pytest

import semiquad as sq
from semiquad.model.params import ASSETS
from semiquad.vhc.gaitfile import file_sha256
from studio.__main__ import STARTER_Q_SCALE, _from_scratch
from studio.app import Studio

TIMEOUT = 180.0


@pytest.mark.parametrize("name", ["acrobot", "kneed_walker"])
def test_a_robot_without_a_gait_starts_from_scratch_and_is_stabilised(name, tmp_path):
    path = ASSETS / "robots" / f"{name}.toml"
    robot = sq.Robot.load(path)
    doc = _from_scratch(robot, path)
    assert list(doc.gait.sets) == ["S1"] and doc.gait.sets["S1"].n == robot.n
    s = Studio(robot, doc, robot_path=path, port=0, autosave=tmp_path / "session.json", coalesce=0.0,
               q_scale=STARTER_Q_SCALE)
    try:
        assert s.wait_idle(TIMEOUT)
        assert s.good is not None and not s.stale, s.status
        # sliders sized to the robot: theta0 and n-1 values of phi0 for the one set
        keys = [k for k in s.all_inputs() if k.startswith("S1.phi0.")]
        assert len(keys) == robot.n - 1
        ctrl = s.control
        assert ctrl is not None, s.gui_ctrl.info.content
        assert max(abs(m) for m in ctrl.multipliers) < 1.0  # a stabilising controller on the starter orbit
        assert ctrl.status == "ok", ctrl.status  # and its closed-loop run converges
        assert ctrl.xperp_norm[-1] < 0.5 * ctrl.xperp_norm[0]
        saved = json.loads(s.export_gait())["robot"]  # the saved gait records its robot
        assert saved["name"] == robot.params.name and saved["sha256"] == file_sha256(path)
    finally:
        s.close()


def test_the_cli_says_it_starts_from_scratch(capsys):
    path = ASSETS / "robots" / "acrobot.toml"
    _from_scratch(sq.Robot.load(path), path)
    assert "starting a design from scratch" in capsys.readouterr().err


def test_sets_and_the_mirrored_step_are_added_from_the_page(tmp_path):
    """From a starter design: 'Add a constraint set' (a copy of the line from the turning point) and,
    on a symmetric robot, 'Add the mirrored step' give a gait that computes with every check passing
    but the landing height (the starter rocks in the air: its steps never put the swing foot down);
    each is one undo step; a robot without the symmetry is not offered the mirrored step."""
    path = ASSETS / "robots" / "acrobot.toml"
    robot = sq.Robot.load(path)
    s = Studio(robot, _from_scratch(robot, path), robot_path=path, port=0, autosave=None, coalesce=0.0,
               with_controller=False)
    try:
        assert s.wait_idle(TIMEOUT)
        assert s.structure.add_set().ok and s.wait_idle(TIMEOUT)
        assert [x.name for x in s.state.design.sets] == ["S1", "S2"] and s.good is not None and not s.stale
        assert any(k.startswith("S2.phi0.") for k in s.all_inputs())  # sliders for the new set
        assert not s.structure.add_mirror_button.disabled  # the acrobot's equal links: symmetric
        assert s.structure.add_mirrored_step().ok and s.wait_idle(TIMEOUT)
        segs = s.state.design.segments
        assert [(g.set, g.mirrored) for g in segs] == [("S1", False), ("S2", False), ("S2", True), ("S1", True)]
        # every check passes but the steps' landings: the starter's swing foot never reaches the ground
        assert s.good is not None and {c.name for c in s.good.gait.report.failures} == {"landing height"}, \
            s.good.gait.report.text()
        assert s.structure.add_mirror_button.disabled  # once only
        assert not s.structure.add_mirrored_step().ok
        s.undo()
        s.undo()
        assert [x.name for x in s.state.design.sets] == ["S1"] and len(s.state.design.segments) == 1
    finally:
        s.close()
    walker = ASSETS / "robots" / "kneed_walker.toml"
    robot = sq.Robot.load(walker)
    s = Studio(robot, _from_scratch(robot, walker), robot_path=walker, port=0, autosave=None, with_controller=False)
    try:
        assert s.structure.add_mirror_button.disabled
        res = s.structure.add_mirrored_step()
        assert not res.ok and "not front-back symmetric" in res.message
    finally:
        s.close()


@pytest.mark.parametrize("name", ["acrobot", "kneed_walker"])
def test_the_terminal_and_the_status_line_agree_on_a_design_from_scratch(name, tmp_path):
    """`semiquad-studio --robot ROBOT.toml --no-autosave`: no SHA-256 warning about a gait nobody gave,
    and the period on the terminal is the status line's (the gait's), the rocking orbit's said as such."""
    import os
    import re
    import subprocess
    import sys

    path = ASSETS / "robots" / f"{name}.toml"
    env = {**os.environ, "SEMIQUAD_STUDIO_STATE": str(tmp_path)}
    proc = subprocess.Popen([sys.executable, "-m", "studio", "--robot", str(path), "--no-autosave", "--port", "0"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)
    try:
        lines = []
        for line in proc.stdout:  # type: ignore[union-attr]
            lines.append(line)
            if line.startswith("SemiQuad Studio:"):
                break
    finally:
        proc.terminate()
        _, err = proc.communicate(timeout=60)
    assert any(line.startswith("SemiQuad Studio:") for line in lines), (lines, err)
    assert "SHA-256" not in err and "differs from the robot file" not in err, err
    said = re.search(r"gait period (\d+\.\d+) s, half of the rocking orbit's (\d+\.\d+) s", err)
    assert said, err

    robot = sq.Robot.load(path)
    s = Studio(robot, _from_scratch(robot, path), robot_path=path, port=0, autosave=None, coalesce=0.0,
               with_controller=False)
    try:
        assert s.wait_idle(TIMEOUT)
        assert s.status[0].startswith(f"gait period {said.group(1)} s"), (s.status, said.group(0))
    finally:
        s.close()
