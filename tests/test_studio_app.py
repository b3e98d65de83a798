"""The studio's pipeline driven headless through its GUI handles (assigning .value runs callbacks)."""

from __future__ import annotations

import io
import json

import numpy as np
import pytest

import semiquad as sq
from semiquad.vhc.gaitfile import load_gait
from studio.__main__ import is_local, main
from studio.app import Studio
from studio.state import read_session

TIMEOUT = 120.0


@pytest.fixture(scope="module")
def robot() -> sq.Robot:
    return sq.Robot.load()


@pytest.fixture(scope="module")
def studio(robot, tmp_path_factory):
    s = Studio(robot, load_gait(), port=0, autosave=tmp_path_factory.mktemp("state") / "session.json",
               coalesce=0.0, with_controller=False)
    assert s.wait_idle(TIMEOUT)
    yield s
    s.close()


@pytest.fixture(scope="module")
def shipped() -> bytes:
    from semiquad.vhc.gaitfile import DEFAULT_GAIT

    return DEFAULT_GAIT.read_bytes()


@pytest.fixture
def fresh(studio, shipped):
    """The module's studio back at the shipped gait, idle."""
    if studio.state.loaded != studio._initial:
        assert studio.load_upload("thesis_balanced.json", shipped).ok
    studio.reset()
    assert studio.wait_idle(TIMEOUT)
    assert studio.state.design == studio.state.loaded
    return studio


def chart(s: Studio, name: str) -> tuple[np.ndarray, ...]:
    return tuple(np.array(a) for a in s.gui_plots.charts[name].data)


def pose(s: Studio) -> np.ndarray:
    return np.array([h.wxyz for h in s.scene.links] + [s.scene.root.position], dtype=object)


def same(a, b) -> bool:
    return len(a) == len(b) and all(np.array_equal(x, y, equal_nan=True) for x, y in zip(a, b))


def test_startup_publishes_every_plot(fresh):
    assert fresh.good is not None and not fresh.stale
    for name in ("portrait", "alpha", "beta", "gamma", "forces", "friction", "torques", "swing"):
        data = chart(fresh, name)
        assert len(data) >= 2 and np.isfinite(data[1]).any(), name
    assert fresh.neighbours and all(len(v) > 0 for v in fresh.neighbours.values())
    assert 'class="sq-check"' in fresh.gui_plots.feasibility.content
    assert abs(fresh.good.gait.period - 4.78) < 0.05


def test_one_slider_per_value(fresh):
    inputs = fresh.all_inputs()
    assert set(inputs) == set(fresh.state.design.keys())
    h = inputs["C1.phi0.2"]
    assert h.step <= 1e-3


def test_edit_changes_plots_and_robot_pose(fresh):
    before_plot = chart(fresh, "portrait")
    before_torque = chart(fresh, "torques")
    fresh.show_time(0.0)
    before_pose = [np.array(h.wxyz) for h in fresh.scene.links]
    fresh.all_inputs()["C1.phi0.0"].value = 0.56  # runs the callback synchronously
    assert fresh.wait_idle(TIMEOUT)
    assert fresh.state.design.value("C1.phi0.0") == 0.56
    assert fresh.good.design.value("C1.phi0.0") == 0.56
    assert not same(chart(fresh, "portrait"), before_plot)
    assert not same(chart(fresh, "torques"), before_torque)
    after_pose = [np.array(h.wxyz) for h in fresh.scene.links]
    assert not all(np.allclose(a, b) for a, b in zip(before_pose, after_pose))


def test_bad_edit_reports_and_keeps_last_good(fresh):
    good = fresh.good
    before = chart(fresh, "portrait")
    fresh.all_inputs()["C1.thetap"].value = fresh.state.design.value("C1.theta0")  # eq. 36 undefined
    assert fresh.wait_idle(TIMEOUT)
    assert fresh.stale and fresh.good is good
    msg, kind = fresh.status
    assert kind == "error" and "theta0 and thetap must differ" in msg and "stale" in msg
    assert "Traceback" not in fresh.gui_status.html.content
    assert same(chart(fresh, "portrait"), before)
    assert "stale" in fresh.gui_plots.feasibility.content


def test_no_oscillation_is_diagnosed(fresh):
    fresh.edit("C1.theta0", 3.15)
    assert fresh.wait_idle(TIMEOUT)
    msg, kind = fresh.status
    assert kind == "error" and "diagnosis" in msg and fresh.stale


def test_undo_restores_values_and_plots(fresh):
    before = chart(fresh, "portrait")
    fresh.all_inputs()["C2.phip.1"].value = 2.15
    assert fresh.wait_idle(TIMEOUT)
    assert not same(chart(fresh, "portrait"), before)
    fresh.gui_history.undo.value = True  # a click
    assert fresh.wait_idle(TIMEOUT)
    assert fresh.all_inputs()["C2.phip.1"].value == pytest.approx(2.1)
    assert fresh.state.design == fresh.state.loaded
    assert same(chart(fresh, "portrait"), before)
    fresh.redo()
    assert fresh.wait_idle(TIMEOUT)
    assert fresh.all_inputs()["C2.phip.1"].value == 2.15


def test_switching_surface_at_theta(fresh):
    fresh.all_inputs()["seg0.until"].value = "theta"
    assert not fresh.all_inputs()["seg0.theta_switch"].disabled
    fresh.all_inputs()["seg0.theta_switch"].value = 2.905
    assert fresh.wait_idle(TIMEOUT)
    assert fresh.published == fresh.state.revision
    if fresh.good.design == fresh.state.design:
        assert fresh.good.gait.segments[0].swing.end == "switch"
        assert fresh.good.gait.segments[0].swing.theta_end == pytest.approx(2.905)
    else:  # switching early with speed left can make a later segment fail: a diagnosis, not a crash
        assert fresh.stale and "segment" in fresh.status[0]


def test_every_edit_is_autosaved(fresh):
    fresh.edit("mu", 0.42)
    s = read_session(fresh.state._autosave)
    assert s is not None and s.design == fresh.state.design


def test_restore_offer_round_trip(robot, tmp_path):
    path = tmp_path / "session.json"
    a = Studio(robot, load_gait(), port=0, autosave=path, coalesce=0.0, with_controller=False)
    try:
        a.edit("C1.phi0.3", 0.6)
        edited = a.state.design
    finally:
        a.close()
    b = Studio(robot, load_gait(), port=0, autosave=path, restore="ask", coalesce=0.0, with_controller=False)
    try:
        assert b.state.design == b.state.loaded  # only offered
        _, yes, _ = b.gui_status.restore_folder
        yes.value = True  # click "Restore it"
        assert b.wait_idle(TIMEOUT)
        assert b.state.design == edited
        assert b.all_inputs()["C1.phi0.3"].value == 0.6
        assert b.good.design == edited
    finally:
        b.close()


@pytest.mark.parametrize("content, reason", [
    (b"{" + b" " * 1_000_001 + b"}", "over the 1 MB limit"),
    (b"\x89PNG not json", "not valid JSON"),
    (json.dumps({"schema": "semiquad.gait", "schema_version": 1, "sets": []}).encode(), "non-empty list"),
    (b'{"schema": "semiquad.gait", "schema_version": 99}', "newer schema"),
])
def test_bad_uploads_leave_the_state_exactly_as_it_was(fresh, content, reason):
    fresh.edit("C1.theta0", 2.896)
    assert fresh.wait_idle(TIMEOUT)
    design, rev, good = fresh.state.design, fresh.state.revision, fresh.good
    saved = fresh.state._autosave.read_bytes()
    res = fresh.load_upload("bad.json", content)
    assert not res.ok and reason in res.message
    assert fresh.state.design is design and fresh.state.revision == rev and fresh.good is good
    assert fresh.state._autosave.read_bytes() == saved
    # the refusal is the Files tab's message; the global line keeps the current design's state
    assert "refused" in fresh.gui_files.message.content and 'data-kind="error"' in fresh.gui_files.message.content
    assert "refused" not in fresh.status[0]


def test_upload_of_wrong_robot_size_is_refused(fresh):
    doc = json.loads(fresh.export_gait())
    doc["robot"]["links"] = 3
    res = fresh.load_upload("three.json", json.dumps(doc).encode())
    assert not res.ok


def test_export_reimports_to_the_same_state(fresh):
    fresh.edit("C2.phi0.2", 0.1)
    fresh.edit("seg2.until", "theta")
    assert fresh.wait_idle(TIMEOUT)
    exported = fresh.export_gait()
    design = fresh.state.design
    fresh.reset()
    assert fresh.wait_idle(TIMEOUT)
    res = fresh.load_upload("exported.json", exported)
    assert res.ok, res.message
    assert fresh.wait_idle(TIMEOUT)
    assert fresh.state.design == design
    assert fresh.export_gait() == exported


def test_inconsistent_library_result_is_diagnosed_not_drawn(fresh):
    good = fresh.good
    fresh.edit("C2.phi0.2", 0.1)
    fresh.edit("seg2.until", "theta")  # C1m then starts 1.5e-6 rad before its turning point
    assert fresh.wait_idle(TIMEOUT)
    if not fresh.stale:  # fixed in the library: the published motion must then be consistent
        assert np.isclose(fresh.good.gait.segments[-1].profile.t[-1], fresh.good.gait.period)
    else:
        assert fresh.good is good and "segment 3" in fresh.status[0]


def test_motion_downloads(fresh):
    csv = fresh.export_motion("csv").decode()
    header = csv.splitlines()[0].split(",")
    assert header[:4] == ["t", "segment", "theta", "dtheta"]
    table = np.loadtxt(io.StringIO(csv), delimiter=",", skiprows=1)
    assert table.shape[1] == len(header) and np.isclose(table[-1, 0], fresh.good.gait.period)
    from scipy.io import loadmat

    m = loadmat(io.BytesIO(fresh.export_motion("mat")))
    assert "q" in m and m["q"].shape[1] == 5


def test_playback_moves_the_robot(fresh):
    fresh.gui_play.time.value = 0.0
    p0 = np.array(fresh.scene.root.position)
    fresh.gui_play.time.value = 3.5  # the hind step: stance on the front foot, the hind foot lifts
    assert not np.allclose(np.array(fresh.scene.root.position), p0)
    fresh.gui_play.playing.value = True
    assert fresh.gui_play.time.disabled
    fresh.gui_play.playing.value = False
    assert not fresh.gui_play.time.disabled


def test_controller_panel_is_clean_when_disabled(fresh):
    assert "controller disabled" in fresh.gui_plots.controller_note.content
    fresh.gui_play.source.value = "closed loop"
    assert "no closed-loop run" in fresh.gui_play.note.content and "no closed-loop" not in fresh.status[0]
    fresh.gui_play.source.value = "gait"
    assert fresh.gui_play.note.content == ""


def test_controller_fills_in_when_available(robot):
    from studio.controller import unavailable_reason

    if unavailable_reason() is not None:
        pytest.skip(unavailable_reason())
    s = Studio(robot, load_gait(), port=0, autosave=None, coalesce=0.0)
    try:
        assert s.wait_idle(300)
        assert s.control is not None and s.control.duration > 0 and s.control.set_name == "C1"
        assert "Floquet multipliers" in s.gui_plots.multipliers.content
        # the Control tab offers every set of the gait, mirrored ones included; choosing one reruns it
        choice = s.gui_ctrl.set_choice
        assert tuple(choice.options) == ("C1", "C2", "C2m", "C1m")
        choice.value = "C2m"
        assert s.wait_idle(300)
        assert s.control.set_name == "C2m" and "C2m" in s.gui_ctrl.info.content
        assert max(abs(m) for m in s.control.multipliers) < 1
        choice.value = "C1"
        assert s.wait_idle(300) and s.control.set_name == "C1"
        conv = chart(s, "convergence")
        assert np.isfinite(conv[1]).any() and conv[1][-1] < conv[1][0]  # |x_perp| decays
        # closed-loop playback moves the robot along the run
        s.gui_play.source.value = "closed loop"
        s.gui_play.time.value = 0.0
        p0 = [np.array(h.wxyz) for h in s.scene.links]
        s.gui_play.time.value = 0.5 * s.control.duration
        assert not all(np.allclose(a, b) for a, b in zip(p0, [np.array(h.wxyz) for h in s.scene.links]))
        s.gui_play.source.value = "gait"
        before = s.gui_plots.multipliers.content
        # a newer edit drops the stale background work: what is shown is the newest design's
        s.edit("R", 2.0)
        s.edit("R", 3.0)
        assert s.wait_idle(300)
        assert s.slow_published == s.state.revision
        assert s.gui_plots.multipliers.content != before  # recomputed for R = 3
    finally:
        s.close()


def test_cli_fails_before_serving(tmp_path, capsys):
    assert main([str(tmp_path / "missing.json")]) == 2
    assert "no such gait file" in capsys.readouterr().err
    bad = tmp_path / "bad.json"
    bad.write_text("{nope")
    assert main([str(bad)]) == 2
    assert "not valid JSON" in capsys.readouterr().err
    assert main(["--robot", str(tmp_path / "none.toml")]) == 2


def test_local_hosts():
    assert is_local("127.0.0.1") and is_local("localhost") and is_local("::1")
    assert not is_local("0.0.0.0") and not is_local("192.168.1.2")


def test_controller_missing_is_reported_cleanly(robot, monkeypatch):
    from studio import controller

    monkeypatch.setattr(controller, "MODULES", controller.MODULES + ("semiquad.not_written_yet",))
    s = Studio(robot, load_gait(), port=0, autosave=None, coalesce=0.0)
    try:
        assert s.wait_idle(TIMEOUT)
        note = s.gui_plots.controller_note.content
        assert "controller not available" in note and "semiquad.not_written_yet" in note
        assert s.control is None and s.status[1] == "ok"
    finally:
        s.close()


def test_upload_of_another_structure_rebuilds_the_sliders(fresh, shipped):
    doc = json.loads(shipped)
    doc["sets"] = doc["sets"][:1]
    doc["segments"] = doc["segments"][:1]
    doc["name"] = "C1 alone"
    res = fresh.load_upload("c1.json", json.dumps(doc).encode())
    assert res.ok, res.message
    assert fresh.wait_idle(TIMEOUT)
    # the load's line stays readable in front of the recomputed result's
    assert fresh.status[0].startswith("loaded C1 alone from c1.json; gait period ")
    fresh.edit("C1.phip.0", 0.32)
    assert fresh.wait_idle(TIMEOUT) and fresh.status[0].startswith("gait period ")  # said once only
    keys = set(fresh.all_inputs())
    assert "C1.theta0" in keys and not any(k.startswith("C2.") for k in keys) and "seg0.until" not in keys
    assert fresh.good.design.name == "C1 alone" and not fresh.stale
    fresh.all_inputs()["C1.phip.0"].value = 0.31
    assert fresh.wait_idle(TIMEOUT)
    assert fresh.good.design.value("C1.phip.0") == 0.31
    fresh.undo()
    fresh.undo()
    fresh.undo()  # back across the upload: the two-set sliders return
    assert fresh.wait_idle(TIMEOUT)
    assert "C2.theta0" in fresh.all_inputs()


def test_a_downloaded_gait_finds_its_robot_from_any_folder(fresh, tmp_path):
    """Issue 16: the download names the shipped robot by its content hash (and name), not by a path
    relative to where the studio's gait came from; a robot found nowhere gets a clear message."""
    import dataclasses

    from semiquad.model.params import DEFAULT_ROBOT
    from semiquad.vhc.gaitfile import file_sha256, loads_gait, resolve_robot_path, robot_not_found

    saved = tmp_path / "deep" / "folder" / "my_gait.json"
    saved.parent.mkdir(parents=True)
    saved.write_bytes(fresh.export_gait())
    doc = loads_gait(saved.read_bytes(), source=str(saved))
    assert doc.robot_file is None and doc.robot_sha256 == file_sha256(DEFAULT_ROBOT)
    assert doc.robot_name == "SemiQuad"
    assert resolve_robot_path(doc, saved) == DEFAULT_ROBOT.resolve()
    other = dataclasses.replace(doc, robot_file="../robots/mine.toml", robot_sha256="0" * 64)
    missing = resolve_robot_path(other, saved)
    assert missing is not None and not missing.exists()
    msg = robot_not_found(other, missing)
    assert "'SemiQuad'" in msg and "000000000000" in msg and str(missing) in msg and "--robot" in msg


def test_arrow_key_presses_of_one_slider_are_one_undo_step(robot):
    """Issue 16, item 11: 20 presses of an arrow key (each edit within 1 s of the previous) undo as one step."""
    s = Studio(robot, load_gait(), host="127.0.0.1", port=0, autosave=None, coalesce=1.0, with_controller=False)
    try:
        assert s.wait_idle(TIMEOUT)
        h = s.gui_design.inputs["C1.theta0"]
        before = s.state.design
        for k in range(1, 21):
            s._on_edit("C1.theta0", round(2.895 + 0.001 * k, 6))  # as the page's callbacks do
        assert s.state.design.value("C1.theta0") == pytest.approx(2.915)
        s.edit("C1.thetap", 2.87)  # another control: its own step
        s.undo()
        s.undo()
        assert s.state.design == before and not s.state.can_undo()
        assert float(h.min) == pytest.approx(round(float(h.min), 3))  # range labels at the step's precision
    finally:
        s.close()


def test_track_overlays_match_the_library(robot):
    """The walk's overlays from points alone: the COM equals Robot.com of the pose (eq. 26, an
    independent computation), a still track's reaction is the weight, and the stance foot is the lower one."""
    from studio.tracks import centre_of_mass, make_track

    rng = np.random.default_rng(3)
    q = np.array([2.9, 0.5, 2.6, -0.4, 0.3]) + 0.05 * rng.standard_normal((6, 5))
    P = robot.joint_positions(q)
    np.testing.assert_allclose(centre_of_mass(robot.params, P), robot.com(q), atol=1e-12)
    t = np.linspace(0.0, 1.0, 6)
    still = make_track(robot.params, t, np.repeat(P[:1], 6, axis=0))
    M = float(np.sum(robot.params.m))
    np.testing.assert_allclose(still.force, np.tile([0.0, M * robot.params.g], (6, 1)), atol=1e-9)
    lifted = P[:1].copy()
    lifted[0, 0, 1], lifted[0, -1, 1] = 0.02, 0.0  # the hind foot up: the front foot carries the robot
    tr = make_track(robot.params, t[:2], np.repeat(lifted, 2, axis=0))
    np.testing.assert_allclose(tr.stance[0], lifted[0, -1])


def test_measured_track_draws_the_contact_force_at_the_centre_of_pressure(robot):
    """An engine's measured forces: the drawn force is their sum, at the normal-force-weighted foot
    position (each foot alone when only it carries load, the lower foot when neither does)."""
    from studio.tracks import measured_track

    P = np.zeros((4, 6, 2))
    P[:, 0] = [0.0, 0.0]
    P[:, -1] = [0.4, 0.0]
    P[3, 0, 1] = 0.01  # sample 3: hind foot up, nothing loaded: the lower (front) foot
    Fh = np.array([[1.0, 30.0], [0.0, 0.0], [2.0, 60.0], [0.0, 0.0]])
    Ff = np.array([[-1.0, 10.0], [0.5, 40.0], [0.0, 0.2], [0.0, 0.0]])
    tr = measured_track(robot.params, np.arange(4.0), P, Fh, Ff)
    np.testing.assert_allclose(tr.force, Fh + Ff)
    np.testing.assert_allclose(tr.stance[:, 0], [0.4 * 10 / 40, 0.4, 0.4 * 0.2 / 60.2, 0.4])
    np.testing.assert_allclose(tr.stance[:, 1], 0.0)


def test_portrait_field_and_time_cursor(fresh):
    """The portrait's arrows follow eq. (12): slope d(dtheta)/d(theta) = ddtheta / dtheta with
    ddtheta = -(beta dtheta^2 + gamma) / alpha; the time charts' cursor is a vertical line at t."""
    from studio import plot_extras, plots

    fast = fresh.good
    pd = plots.portrait(fast)
    lo, hi = pd.scales["x"]["range"]
    arrows = plots.field_arrows(fast, float(fast.theta[0]), float(fast.theta[-1]), pd.scales["y"]["range"][1])
    assert len(arrows) >= 20
    a_, b_, g_ = fast.abg["C1"][:3]
    for (x0, y0), (x1, y1) in arrows:
        th, dth = 0.5 * (x0 + x1), 0.5 * (y0 + y1)
        a, b, g = (np.interp(th, fast.theta, c) for c in (a_, b_, g_))
        dd = -(b * dth**2 + g) / a
        assert np.sign(x1 - x0) == np.sign(dth) or abs(dth) < 1e-9
        assert (y1 - y0) / (x1 - x0) == pytest.approx(dd / dth, rel=1e-6)
    c = plot_extras.with_cursor(plots.forces(fast), 1.0)
    x, now = c.data[0], c.data[-1]
    k = np.flatnonzero(np.isfinite(now))
    assert list(x[k]) == [1.0, 1.0] and list(now[k]) == c.scales["y"]["range"]
    assert c.series[-1]["label"] == "now" and np.all(np.diff(x) >= 0)
    hidden = plot_extras.with_cursor(plots.forces(fast), None)
    assert np.all(np.isnan(hidden.data[-1]))
