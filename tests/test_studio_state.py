"""The studio's state pieces without a server: design edits, undo/redo, autosave, the worker."""

from __future__ import annotations

import json
import threading

import pytest

from semiquad.vhc.gaitfile import load_gait
from studio.design import Design, DesignError
from studio.state import StudioState, read_session, write_session
from studio.worker import LatestWorker


@pytest.fixture(scope="module")
def design() -> Design:
    return Design.from_document(load_gait())


def test_design_round_trips_the_shipped_gait(design):
    from semiquad.vhc.gaitfile import dumps_gait

    doc = load_gait()
    assert dumps_gait(design.to_document(doc.robot_file, doc.robot_sha256)) == dumps_gait(doc)
    assert Design.from_json(json.loads(json.dumps(design.to_json()))) == design


def test_design_keys_cover_every_slider(design):
    keys = design.keys()
    assert "C1.theta0" in keys and "C2.phip.3" in keys and "seg0.until" in keys and "mu" in keys
    assert len([k for k in keys if k.startswith("C1.phi0.")]) == design.n - 1


def test_design_edit_validation(design):
    with pytest.raises(DesignError, match="unknown key"):
        design.with_value("C9.theta0", 1.0)
    with pytest.raises(DesignError, match="finite"):
        design.with_value("C1.theta0", float("nan"))
    with pytest.raises(DesignError, match="'turning' or 'theta'"):
        design.with_value("seg0.until", "never")
    with pytest.raises(DesignError, match="> 0"):
        design.with_value("mu", 0.0)
    d2 = design.with_value("C1.phi0.1", 2.25)
    assert d2.value("C1.phi0.1") == 2.25 and design.value("C1.phi0.1") == 2.243


def test_malformed_session_is_refused():
    with pytest.raises(DesignError, match="malformed"):
        Design.from_json({"sets": [{"name": "C1"}]})


def test_undo_redo_reset(design):
    st = StudioState(design)
    assert not st.can_undo()
    st.edit("C1.theta0", 2.9)
    st.edit("mu", 0.5)
    assert st.design.mu == 0.5
    st.undo()
    assert st.design.mu == design.mu and st.design.value("C1.theta0") == 2.9
    st.redo()
    assert st.design.mu == 0.5
    st.reset()
    assert st.design == design
    st.undo()
    assert st.design.mu == 0.5
    assert st.edit("mu", 0.5) is None  # no change, no step


def test_slider_drag_coalesces_into_one_undo_step(design):
    st = StudioState(design, coalesce=1e6)
    for v in (2.89, 2.891, 2.892):
        st.edit("C1.theta0", v)
    st.undo()
    assert st.design == design


def test_bad_edit_leaves_state_unchanged(design):
    st = StudioState(design)
    rev = st.revision
    with pytest.raises(DesignError):
        st.edit("mu", -1)
    assert st.design is design and st.revision == rev


def test_autosave_round_trip_is_atomic(design, tmp_path):
    path = tmp_path / "state" / "session.json"
    st = StudioState(design, autosave=path, source="test")
    st.edit("C2.thetap", 2.905)
    s = read_session(path)
    assert s is not None and s.design == st.design and s.source == "test"
    assert [p.name for p in path.parent.iterdir()] == ["session.json"]  # no temporary files left


def test_unreadable_sessions_are_ignored(design, tmp_path):
    p = tmp_path / "session.json"
    assert read_session(p) is None
    p.write_text("{broken")
    assert read_session(p) is None
    p.write_text(json.dumps({"schema": "other"}))
    assert read_session(p) is None
    write_session(p, design, "x")
    assert read_session(p).design == design


def test_worker_runs_only_the_latest_job_in_order():
    ran: list[int] = []
    gate = threading.Event()
    started = threading.Event()

    def job(x: int, token) -> None:
        if x == 0:
            started.set()
            gate.wait(10)
        ran.append(x)

    w = LatestWorker(job)
    try:
        w.submit(0)
        assert started.wait(10)
        for x in range(1, 20):
            w.submit(x)
        gate.set()
        assert w.wait_idle(10)
        assert ran == [0, 19]
    finally:
        w.close()


def test_worker_token_goes_stale_on_a_newer_job():
    seen: list[bool] = []
    gate = threading.Event()
    started = threading.Event()

    def job(x: int, token) -> None:
        if x == 0:
            started.set()
            seen.append(token.cancel.is_set())
            gate.wait(10)
            seen.extend([token.current(), token.cancel.is_set()])

    w = LatestWorker(job)
    try:
        w.submit(0)
        assert started.wait(10)
        w.submit(1)
        gate.set()
        assert w.wait_idle(10)
        assert seen == [False, False, True]  # the newer job sets the running one's cancel event
    finally:
        w.close()


def test_worker_survives_a_failing_job():
    ran: list[int] = []

    def job(x: int, token) -> None:
        if x == 0:
            raise RuntimeError("boom")
        ran.append(x)

    w = LatestWorker(job)
    try:
        w.submit(0)
        assert w.wait_idle(10)
        w.submit(1)
        assert w.wait_idle(10)
        assert ran == [1]
    finally:
        w.close()


def test_grid_equilibria_match_the_library():
    import numpy as np

    import semiquad as sq
    from semiquad.vhc.reduced import coefficients, equilibria
    from studio.pipeline import grid_equilibria

    robot = sq.Robot.load()
    cs = load_gait().gait.sets["C1"]
    th = np.linspace(2.76, 2.94, 241)
    a, _, g = coefficients(robot, cs, th).unactuated
    ours = grid_equilibria(th, a, g)
    ref = equilibria(robot, cs, 2.76, 2.94)
    assert [e.stable for e in ours] == [e.stable for e in ref]
    np.testing.assert_allclose([e.theta for e in ours], [e.theta for e in ref], atol=1e-5)


def test_atomic_write_leaves_nothing_behind_on_failure(tmp_path, monkeypatch):
    import os

    from semiquad.atomic_write import atomic_write

    target = tmp_path / "out" / "file.json"
    atomic_write(target, "first", make_parents=True)
    assert target.read_text() == "first"

    def broken_replace(src, dst):
        raise OSError("disk full")

    monkeypatch.setattr(os, "replace", broken_replace)
    with pytest.raises(OSError, match="disk full"):
        atomic_write(target, b"second")
    assert target.read_text() == "first" and sorted(p.name for p in target.parent.iterdir()) == ["file.json"]


def test_the_mirrored_step_of_the_front_step_is_the_thesis_gait(semiquad_robot):
    """with_mirrored_step on the shipped gait's front step (C1 -> C2) gives back the shipped gait's
    segments and switching surfaces (theta_s at the turning points, mirrored: pi - 2.910006 = 0.231587)."""
    import dataclasses

    design = Design.from_document(load_gait(), semiquad_robot)
    front = dataclasses.replace(design, segments=design.segments[:2], switches=design.switches[:1])
    again = front.with_mirrored_step()
    assert again.segments == design.segments and again.switches == design.switches
    with pytest.raises(DesignError, match="already has|without one"):
        again.with_mirrored_step()
    more = front.with_set_added()
    assert [s.name for s in more.sets][-1] not in [s.name for s in front.sets]
    assert [s.set for s in more.segments] == ["C1", "C2", more.sets[-1].name]
    assert [w.segment for w in more.switches] == [0, 1]
