"""Autosave per design: one file per robot and port, the robot recorded in it, and a --restore yes that
cannot restore says why (the terminal's log and the page's status line)."""

from __future__ import annotations

import json
import logging
from pathlib import Path

import semiquad as sq
from semiquad.vhc.gaitfile import SHIPPED_ROBOTS, file_sha256, load_gait
from studio.state import default_autosave_path, read_session

ACROBOT = SHIPPED_ROBOTS / "acrobot.toml"


def studio_on(robot_path: Path | None, autosave: Path, restore: str = "no"):
    from studio.__main__ import _from_scratch
    from studio.app import Studio

    robot = sq.Robot.load(robot_path)
    doc = load_gait() if robot_path is None else _from_scratch(robot, robot_path)
    return Studio(robot, doc, robot_path=robot_path, host="127.0.0.1", port=0, autosave=autosave,
                  restore=restore, with_controller=False, coalesce=0.0)  # type: ignore[arg-type]


def test_studios_on_other_robots_or_ports_autosave_to_different_files(monkeypatch, tmp_path):
    monkeypatch.setenv("SEMIQUAD_STUDIO_STATE", str(tmp_path))
    semi, acro = file_sha256(sq.model.params.DEFAULT_ROBOT), file_sha256(ACROBOT)
    paths = {default_autosave_path(semi, 8080), default_autosave_path(acro, 8081), default_autosave_path(semi, 8082)}
    assert len(paths) == 3 and all(p.parent == tmp_path for p in paths)


def test_the_autosave_records_the_robot_and_another_robots_session_is_not_restored(tmp_path, caplog):
    shared = tmp_path / "session.json"  # one file given to both studios (--autosave): still no mix-up
    s = studio_on(None, shared)
    try:
        assert s.wait_idle(120)
        s.edit("mu", 0.7)
        saved = read_session(shared)
        assert saved is not None and saved.robot_sha256 == file_sha256(sq.model.params.DEFAULT_ROBOT)
        assert Path(saved.robot_path).name == "semiquad.toml"
    finally:
        s.close()
    a = studio_on(ACROBOT, shared)
    try:
        assert a.wait_idle(120)
        a.edit("mu", 0.55)
    finally:
        a.close()
    assert json.loads(shared.read_text())["robot"]["sha256"] == file_sha256(ACROBOT)
    with caplog.at_level(logging.WARNING):
        s = studio_on(None, shared, restore="yes")
    try:
        assert s.wait_idle(120)
        assert s.state.design == s.state.loaded  # the acrobot's set is not put on SemiQuad
        assert "nothing restored: the autosave at" in s.status[0] and "another robot" in s.status[0]
        assert "acrobot.toml" in s.status[0]
        assert any("nothing restored" in r.getMessage() and "another robot" in r.getMessage()
                   for r in caplog.records)
    finally:
        s.close()


def test_restore_yes_without_an_autosave_says_so(tmp_path):
    s = studio_on(None, tmp_path / "none.json", restore="yes")
    try:
        assert s.wait_idle(120)
        assert "nothing restored: no autosaved session at" in s.status[0]
    finally:
        s.close()
