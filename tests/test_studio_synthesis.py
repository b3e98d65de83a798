"""The Sweep and Optimise tabs driven headless through their GUI handles (small jobs run to the end)."""

from __future__ import annotations

import contextlib
import dataclasses
import threading
from pathlib import Path

import numpy as np
import pytest

import semiquad as sq
from semiquad.synthesis.optimize import OptimizeError
from semiquad.vhc.gaitfile import load_gait
from studio import heatmap
from studio.app import Studio

TIMEOUT = 120.0


@pytest.fixture(scope="module")
def studio(tmp_path_factory):
    s = Studio(sq.Robot.load(), load_gait(), port=0, autosave=tmp_path_factory.mktemp("state") / "session.json",
               coalesce=0.0, with_controller=False)
    assert s.wait_idle(TIMEOUT)
    yield s
    s.close()


@pytest.fixture
def fresh(studio):
    studio.reset()
    assert studio.wait_idle(TIMEOUT)
    return studio


@contextlib.contextmanager
def progress_seen(task, pick):
    """The task's progress reports, each as ``pick(fraction, message)``, while the block runs."""
    seen: list = []
    report = task._on_progress
    task._on_progress = lambda f, m: (seen.append(pick(f, m)), report(f, m))
    try:
        yield seen
    finally:
        task._on_progress = report


def run_sweep(s: Studio, points: int) -> None:
    sp = s.sweep_panel
    sp.points.value = points
    assert sp.start_sweep()


def test_sweep_3x3_heat_map_and_cell_load_is_one_undoable_edit(fresh):
    sp = fresh.sweep_panel
    sp.set.value, sp.x.value, sp.y.value = "C1", "theta0", "thetap"
    run_sweep(fresh, 3)
    assert sp.task.wait(TIMEOUT)
    assert sp.run is not None and sp.run.table.complete and len(sp.run.table.errors) == 9
    assert "9/9 designs" in sp.info.content
    img = np.asarray(sp.image.image)
    assert img.ndim == 3 and img.shape[2] == 3 and img.shape[0] > 200 and img.shape[1] > 300  # a labelled plot
    xs, ys, _, idx = sp.slice()
    osc, _ = sp.masks(idx)
    before = fresh.state.design
    for j, i in zip(*np.nonzero(~osc)):  # a cell without a turning point loads nothing
        sp.cell_x.value, sp.cell_y.value = int(i), int(j)
        assert not sp.load_cell() and "does not oscillate" in sp.info.content
        assert fresh.state.design == before
    j, i = (int(v) for v in np.argwhere(osc)[-1])
    sp.cell_x.value, sp.cell_y.value = i, j
    assert sp.load_cell()
    d = fresh.state.design
    assert d.value("C1.theta0") == pytest.approx(xs[i]) and d.value("C1.thetap") == pytest.approx(ys[j])
    assert sp.x_lo.value <= xs[i] <= sp.x_hi.value
    assert fresh.gui_design.inputs["C1.theta0"].value == pytest.approx(xs[i])  # the sliders follow
    assert sp.scene_map.handle is not None  # the map holds the loaded design: it stays
    fresh.undo()
    assert fresh.state.design == before
    assert sp.scene_map.handle is None and sp.scene_map.labels == []  # stale after another change: cleared
    sp.value.value = "feasible"
    _, _, Z, _ = sp.slice()
    assert set(np.unique(Z[np.isfinite(Z)])) <= {0.0, 1.0}
    for value in ("period", "margin_contact", "feasible"):  # no oscillation: no colour under any value
        sp.value.value = value
        colors = np.asarray(sp.scene_map.handle.batched_colors).reshape(3, 3, 3)
        other = (np.arange(3)[None, :] != sp.cell_x.value) | (np.arange(3)[:, None] != sp.cell_y.value)
        assert np.all(colors[~osc & other] == np.array(heatmap.NAN_RGB))


def test_sweep_refuses_one_parameter_twice(fresh):
    sp = fresh.sweep_panel
    sp.x.value = sp.y.value = "thetap"
    assert not sp.start_sweep()
    assert "refused" in sp.info.content
    sp.x.value = "theta0"


def test_sweep_cancel_keeps_the_rows_so_far(fresh):
    sp = fresh.sweep_panel
    sp.x.value, sp.y.value = "theta0", "phi0_q2"
    run_sweep(fresh, 25)
    sp.task.cancel()  # what the Cancel button does
    assert sp.task.wait(TIMEOUT)
    t = sp.run.table
    assert not t.complete and "cancelled" in sp.info.content
    assert 0 < sum(e != "not run" for e in t.errors) < 625


def test_newer_sweep_drops_the_older(fresh):
    sp = fresh.sweep_panel
    sp.x.value, sp.y.value = "theta0", "thetap"
    run_sweep(fresh, 25)
    run_sweep(fresh, 3)
    assert sp.task.wait(TIMEOUT)
    assert len(sp.run.table.errors) == 9 and sp.run.table.complete


def test_optimisation_of_two_generations_loads_as_one_undoable_edit(fresh):
    op = fresh.optimize_panel
    op.maxiter.value, op.popsize.value = 2, 3
    assert op.start_run()
    assert op.task.wait(TIMEOUT)
    res = op.result
    assert res is not None and res.iterations == 2 and not res.interrupted
    assert "best score" in op.info.content and not op.load.disabled
    before = fresh.state.design
    assert op.load_result()
    assert fresh.wait_idle(TIMEOUT)
    assert fresh.state.design != before and fresh.good is not None
    assert fresh.state.design.segments[-1].until == "touchdown"
    # one verdict: the loaded optimum (feasible: the thesis-like start is in the first population)
    # passes the Checks list
    assert res.feasible and fresh.state.design.step == "leap"
    assert not fresh.good.gait.report.failures, fresh.good.gait.report.text()
    assert ", 0 failed" in fresh.gui_plots.feasibility.content
    fresh.undo()
    assert fresh.state.design == before
    assert fresh.wait_idle(TIMEOUT)


def test_optimisation_stop_keeps_the_best_so_far(fresh):
    op = fresh.optimize_panel
    op.maxiter.value, op.popsize.value = 200, 3
    assert op.start_run()
    op.task.cancel()
    assert op.task.wait(TIMEOUT)
    assert op.result.interrupted and op.result.iterations < 200
    assert "stopped" in op.info.content and np.isfinite(op.result.score)


def test_optimisation_refusals_leave_the_state_unchanged(fresh):
    op = fresh.optimize_panel
    for h in op.weights.values():
        h.value = 0.0
    assert not op.start_run() and "refused" in op.info.content
    op.weights["max_speed_sum"].value = 1.0

    class Unbuildable:
        score = float("inf")

        def document(self):
            raise OptimizeError("no design could be built: clearance")

    op.result = Unbuildable()
    before, rev = fresh.state.design, fresh.state.revision
    assert not op.load_result()
    assert fresh.state.design == before and fresh.state.revision == rev
    assert "refused" in op.info.content and "refused" not in fresh.status[0]  # the tab's message, not the global line


RECORDINGS = Path(__file__).resolve().parents[1] / "assets" / "recordings"


@pytest.mark.parametrize("name", ["vhc_smooth.npz", "pd_step_7dof.csv"])
def test_recording_fit_chart_and_load_as_gait(fresh, name):
    rp = fresh.recording_panel
    ok, _ = rp.submit(name, (RECORDINGS / name).read_bytes())
    assert ok and rp.task.wait(TIMEOUT)
    assert rp.fit is not None and len(rp.fit.segments) >= 1
    assert "| q1 |" in rp.errors.content and "reduced dynamics within" in rp.info.content
    data = [np.asarray(a) for a in rp.chart.data]
    n = fresh.robot.n
    assert len(data) == 1 + 2 * n and np.isfinite(data[1 + n]).any()  # the reduced q is drawn
    assert not rp.load.disabled
    before = fresh.state.design
    assert rp.load_fit()
    d = fresh.state.design
    assert not d.sets and [f[0] for f in d.fixed_sets] == [s.constraints.name for s in rp.fit.segments]
    assert fresh.wait_idle(TIMEOUT) and fresh.good is not None and not fresh.stale
    assert not fresh.gui_design.inputs.get("C1.theta0")  # polynomial sets: no sliders
    fresh.undo()
    assert fresh.state.design == before
    assert "C1.theta0" in fresh.gui_design.inputs


@pytest.mark.parametrize("name, content, reason", [
    ("big.csv", b"t,q1\n" + b"0" * 1_000_001, "over the 1 MB limit"),
    ("motion.txt", b"t,q1\n", "expected a .csv or .npz"),
    ("bad.csv", b"t,q1,q2,q3,q4,q5\n0,1,2,3,4,5\n0.1,1,abc,3,4,5\n", "line 3, column 3 (q2)"),
    ("bad.npz", b"PK not a zip", "bad.npz"),
])
def test_bad_recordings_are_refused_with_the_reason(fresh, name, content, reason):
    rp = fresh.recording_panel
    before, rev, fit = fresh.state.design, fresh.state.revision, rp.fit
    ok, msg = rp.submit(name, content)
    assert rp.task.wait(TIMEOUT)
    assert reason in rp.info.content and rp.info.content.startswith("recording refused")
    assert "Traceback" not in rp.info.content
    assert fresh.state.design == before and fresh.state.revision == rev and rp.fit is fit


def test_walk_of_one_step_plays_in_the_scene_with_the_step_table(fresh):
    """A real walk: the controllers' design (~4 s) and one step on the full dynamics (~5 s)."""
    wp = fresh.walk_panel
    wp.steps.value, wp.perturbation.value = 1, 0.0
    with progress_seen(wp.task, lambda f, m: m) as seen:
        assert wp.start_walk()
        assert wp.task.wait(TIMEOUT)
    assert any("step 1 of 1" in m for m in seen)
    res = wp.result
    assert res is not None and len(res.steps) == 1 and res.status == "ok", wp.info.content
    assert "| 1 | hind |" in wp.table.content
    assert "max torque [N m]" in wp.table.content and f"| {res.steps[0].max_torque:.1f} |" in wp.table.content
    assert res.steps[0].max_torque <= 20.0 + 1e-9  # the robot file's motor limit
    assert abs(res.steps[0].step_length - res.steps[0].nominal_step_length) < 0.01
    # the default controller is the hybrid one of the whole cycle, and the page says so
    assert wp.controller.value == "hybrid (whole cycle)" and "cycle multipliers" in wp.info.content
    k, length = wp.chart.data[0], wp.chart.data[1]
    assert list(k) == [1.0] and length[0] == pytest.approx(100 * res.steps[0].step_length)
    play = fresh.gui_play
    play.source.value = "walk"
    assert play.time.max == pytest.approx(round(wp.track.duration, 2))
    play.time.value = 0.0
    start = fresh.scene.pose.copy()
    play.time.value = round(0.9 * wp.track.duration, 2)
    moved = fresh.scene.pose
    assert np.allclose(start, wp.track.points_at(0.0)) and not np.allclose(start, moved)
    assert moved[-1, 0] > start[-1, 0] + 0.03  # the front foot has stepped forward
    play.source.value = "gait"
    assert play.time.max == pytest.approx(round(fresh.good.gait.period, 2))


def test_walk_cancel_and_newer_run(fresh, monkeypatch):
    """Cancel and supersede, with a stand-in simulation that runs until its cancel event is set, as
    the library's does between segments (the controllers' design is the real one, cached)."""
    wp = fresh.walk_panel
    entered = threading.Event()

    def endless(plan, steps, *, cancel, **kw):
        entered.set()
        while not cancel.wait(0.005):  # set by Cancel, or by a newer run superseding this one
            pass
        return dataclasses.replace(_fake_walk(), status="cancelled")

    kept = wp.result
    monkeypatch.setattr(wp, "simulate", endless)
    assert wp.start_walk()
    assert entered.wait(TIMEOUT)
    wp.task.cancel()  # what the Cancel button does
    assert wp.task.wait(TIMEOUT)
    assert "cancelled" in wp.info.content and wp.result is kept
    entered.clear()
    assert wp.start_walk()
    assert entered.wait(TIMEOUT)
    monkeypatch.setattr(wp, "simulate", lambda plan, steps, **kw: _fake_walk())
    assert wp.start_walk()  # supersedes the endless run
    assert wp.task.wait(TIMEOUT)
    assert wp.result is not None and wp.result.reason == "a fake walk" and wp.track.duration == 1.0
    assert "fake" in wp.table.content
    assert np.all(np.isnan(wp.chart.data[1]))  # no steps: the chart does not keep the last walk's


def _fake_walk():
    from semiquad.walk import WalkResult

    t = np.linspace(0.0, 1.0, 5)
    P = np.zeros((5, 6, 2))
    P[:, :, 0] = np.linspace(0, 0.3, 6)
    z = np.zeros
    return WalkResult((), "failed", "a fake walk", t, z((5, 7)), z((5, 7)), z((5, 4)), z((5, 2)), z((5, 2)),
                      np.array(["C1"] * 5), P)


def test_sweep_with_dead_worker_processes_is_diagnosed_and_recovers(fresh, monkeypatch):
    import concurrent.futures as cf

    sp = fresh.sweep_panel

    class Broken:
        def submit(self, *a, **k):
            raise cf.process.BrokenProcessPool("a child process terminated abruptly")

    monkeypatch.setattr(sp, "_executor", lambda: Broken())
    sp.x.value, sp.y.value = "theta0", "thetap"
    run_sweep(fresh, 3)
    assert sp.task.wait(TIMEOUT)
    assert "worker processes died" in sp.info.content and "Traceback" not in sp.info.content
    monkeypatch.undo()
    run_sweep(fresh, 3)
    assert sp.task.wait(TIMEOUT) and "9/9 designs" in sp.info.content


def test_clicking_a_scene_cell_loads_its_design(fresh):
    """The heat map in the scene: a click on instance k loads cell (k % a, k // a)."""
    from types import SimpleNamespace

    sp = fresh.sweep_panel
    sp.set.value, sp.x.value, sp.y.value = "C1", "theta0", "thetap"
    run_sweep(fresh, 3)
    assert sp.task.wait(TIMEOUT)
    assert sp.scene_map.shape == (3, 3)
    colors = np.asarray(sp.scene_map.handle.batched_colors)
    assert colors.shape == (9, 3)
    xs, ys, _, idx = sp.slice()
    before = fresh.state.design
    osc, _ = sp.masks(idx)
    j, i = (int(v) for v in np.argwhere(osc)[-1])
    sp.scene_map.click(SimpleNamespace(instance_index=j * 3 + i))  # row j, column i
    assert (sp.cell_x.value, sp.cell_y.value) == (i, j)
    d = fresh.state.design
    assert d.value("C1.theta0") == pytest.approx(xs[i]) and d.value("C1.thetap") == pytest.approx(ys[j])
    sp.scene_map.click(SimpleNamespace(instance_index=None))  # a click that names no cell: ignored
    assert fresh.state.design == d
    fresh.undo()
    assert fresh.state.design == before


@pytest.mark.slow
def test_region_of_attraction_of_the_chosen_set(fresh):
    """The Control tab's table: the chosen set's transverse controller and PD, per coordinate and sign,
    computed in the background with progress; q1 fails and q5 passes at 1.5 rad (the thesis's 'with
    the exception of disturbances to the first link', docs/control.md), and a cancel keeps the table."""
    rp = fresh.region_panel
    rp.bisections = 0  # one batched run per controller: is the largest offset (1.5) converging?
    with progress_seen(rp.task, lambda f, m: f) as seen:
        assert rp.compute()
        assert rp.task.wait(TIMEOUT)
    assert seen and seen == sorted(seen) and seen[-1] > 0.9
    md = rp.info.content
    assert "**C1**" in md and "| offset | C1 transverse | C1 PD |" in md, md
    rows = {r.split("|")[1].strip(): [c.strip() for c in r.split("|")[2:4]] for r in md.splitlines()
            if r.startswith("| q") or r.startswith("| dq")}
    assert list(rows) == [f"q{i}" for i in range(1, 6)] + [f"dq{i}" for i in range(1, 6)]
    assert rows["q1"][0] == "+0 / -0" and rows["q5"][0] == "+1.5 / -1.5"
    table = rp.markdown
    assert rp.compute()
    rp.task.cancel()
    assert rp.task.wait(TIMEOUT)
    assert rp.info.content.startswith("cancelled") and rp.markdown == table and table in rp.info.content


def test_region_of_attraction_is_refused_without_a_gait(fresh, monkeypatch):
    rp = fresh.region_panel
    monkeypatch.setattr(fresh, "stale", True)
    before = rp.info.content
    assert not rp.compute()
    assert rp.info.content.startswith("refused") and rp.info.content != before and not rp.task.running


def test_walk_in_mujoco_plays_with_its_measured_forces(fresh):
    """Engine 'MuJoCo': the same plan walked by walk_mujoco (the real one, one step), its status and
    reason on the tab, and a track whose drawn force is MuJoCo's contact force at the feet's centre
    of pressure."""
    wp = fresh.walk_panel
    wp.steps.value, wp.perturbation.value = 1, 0.0
    wp.engine.value = "MuJoCo (compliant contacts)"
    try:
        assert wp.start_walk()
        assert wp.task.wait(TIMEOUT)
    finally:
        wp.engine.value = "own 7-DOF model"
    res = wp.mujoco_result
    assert res is not None and wp.result is None, wp.info.content
    assert "in MuJoCo" in wp.info.content and res.status in wp.info.content and res.reason in wp.info.content
    assert "Each step walked in MuJoCo**" in wp.table.content and "| missed landings |" in wp.table.content
    rows = [line for line in wp.table.content.splitlines() if line.startswith("| ") and line[2].isdigit()]
    assert len(rows) == len(res.steps)
    for line, s in zip(rows, res.steps):
        assert line.endswith(f"| {s.missed_landings}{' (reached down)' if s.reached else ''} |"), line
    tr = wp.track
    assert tr.duration == pytest.approx(res.t[-1] - res.t[0])
    k = len(res.t) // 2
    com, stance, F = tr.overlays_at(float(res.t[k] - res.t[0]))
    np.testing.assert_allclose(F, res.F_hind[k] + res.F_front[k], atol=1e-9)
    P = wp.track.points_at(float(res.t[k] - res.t[0]))
    lo, hi = sorted((P[0, 0], P[-1, 0]))
    assert lo - 1e-9 <= stance[0] <= hi + 1e-9
    play = fresh.gui_play
    play.source.value = "walk"
    assert play.time.max == pytest.approx(round(tr.duration, 2))
    play.source.value = "gait"


def test_walk_options_of_the_other_engine_are_refused(fresh):
    """A perturbation of the start is the own model's, noise and delay MuJoCo's: asking for the other
    engine's option is refused with what to do, and nothing starts."""
    wp = fresh.walk_panel
    try:
        wp.engine.value, wp.perturbation.value = "MuJoCo (compliant contacts)", 0.01
        assert not wp.start_walk() and "own model only" in wp.info.content and not wp.task.running
        wp.engine.value, wp.perturbation.value, wp.delay.value = "own 7-DOF model", 0.0, True
        assert not wp.start_walk() and "MuJoCo only" in wp.info.content and not wp.task.running
    finally:
        wp.engine.value, wp.perturbation.value, wp.delay.value = "own 7-DOF model", 0.0, False


def test_a_region_table_of_an_older_design_says_so(fresh):
    rp = fresh.region_panel
    rp.markdown, rp.info.content = "**C1** table", "**C1** table"
    fresh.edit("R", 0.5)
    assert fresh.wait_idle(TIMEOUT)
    assert rp.info.content.startswith("(older design") and rp.markdown in rp.info.content


def test_the_optimise_tab_offers_every_criterion_of_the_library(fresh):
    from semiquad.synthesis.step_problem import CRITERIA

    assert tuple(fresh.optimize_panel.weights) == CRITERIA and "com_margin" in CRITERIA


def test_the_landing_aim_reaches_the_walks_plan(fresh, monkeypatch):
    """The Walk tab's landing aim [mm] and its direction design the plan with that depth [m] and
    direction (a new plan when either changes), for either engine."""
    wp = fresh.walk_panel
    seen = []
    monkeypatch.setattr(wp, "simulate", lambda plan, steps, **kw: (
        seen.append((plan.landing_depth, plan.landing_direction)), _fake_walk())[1])
    try:
        for mm, aim in ((0.0, "knee"), (2.0, "knee"), (2.0, "vertical (hip and knee)")):
            wp.landing.value = mm
            wp.aim.value = aim
            assert wp.start_walk()
            assert wp.task.wait(TIMEOUT)
    finally:
        wp.landing.value = 0.0
        wp.aim.value = "knee"
    assert seen == [(0.0, "knee"), (0.002, "knee"), (0.002, "vertical")]


def test_the_robustness_check_runs_the_gait_on_mismatched_robots(fresh):
    """Walk tab, "Check robots": the shipped gait on 10 robots at +-0.5 % with its constraints held
    exactly; the summary and the chart are the library's study (sorted by the first landing's gap)."""
    from semiquad.engine.ideal_study import ideal_tracking_study

    ip = fresh.walk_panel.ideal
    ip.spread.value, ip.robots.value = 0.5, 10
    with progress_seen(ip.task, lambda f, m: m) as seen:
        assert ip.start_check()
        assert ip.task.wait(TIMEOUT)
    assert any("robot 10 of 10" in m for m in seen)
    rep = ip.report
    assert rep is not None and rep["samples"] == 10 and rep["settings"]["size"] == 0.005
    assert "**10 robots at +-0.5 %**" in ip.info.content
    assert "switched and landed on **0 of 10** robots" in ip.info.content
    direct = ideal_tracking_study(10, size=0.005, robot=fresh.robot, nominal=fresh.good.gait)
    gaps = sorted(1e3 * r["landing_gaps_m"][0] for r in direct["rows"] if r["landing_gaps_m"])
    shown = np.array(ip.chart.data[1])
    assert len(shown) == 10 and np.allclose(shown[: len(gaps)], gaps) and np.all(np.isnan(shown[len(gaps):]))


def test_the_robustness_check_cancels_and_reports_errors_without_a_traceback(fresh, monkeypatch):
    from semiquad.engine.mujoco_plant import EngineError
    from semiquad.progress import check_cancel

    ip = fresh.walk_panel.ideal
    entered = threading.Event()

    def endless(n, *, cancel, **kw):
        entered.set()
        while not cancel.wait(0.005):
            pass
        check_cancel(cancel)

    monkeypatch.setattr(ip, "study", endless)
    assert ip.start_check()
    assert entered.wait(TIMEOUT)
    ip.task.cancel()
    assert ip.task.wait(TIMEOUT)
    assert ip.info.content.startswith("check cancelled") and ip.stop.disabled

    def broken(n, **kw):
        raise EngineError("n: expected a whole number >= 1, found 0")

    monkeypatch.setattr(ip, "study", broken)
    assert ip.start_check() and ip.task.wait(TIMEOUT)
    assert ip.info.content == "check diagnosis: n: expected a whole number >= 1, found 0"
    assert "Traceback" not in ip.info.content


def test_a_failed_walk_says_where_with_steps_counted_from_1_like_its_table():
    from types import SimpleNamespace

    from semiquad.status import Where
    from studio.walk_panel import outcome

    res = SimpleNamespace(status="fell", reason="the stance foot lifted", where=Where(1.25, 0, "C1"))
    assert outcome(res).startswith("fell in ") and "step 1" in outcome(res) and "step 0" not in outcome(res)
    assert outcome(SimpleNamespace(status="ok", reason="2 steps walked", where=Where())) == "ok: 2 steps walked"
