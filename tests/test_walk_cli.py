"""``semiquad walk`` (semiquad.cli.walk)."""

from __future__ import annotations

import json

from semiquad.cli import main


def test_walk_command_reports_the_hybrid_cycle_and_each_step(tmp_path, capsys):
    out = tmp_path / "walk.json"
    assert main(["walk", "--steps", "1", "--json", str(out)]) == 0
    text = capsys.readouterr().out
    assert "hybrid cycle multipliers" in text and "status: ok; 1 of 1 steps" in text
    rep = json.loads(out.read_text())
    assert rep["controller"] == "hybrid" and rep["status"] == "ok" and len(rep["steps"]) == 1
    assert max(rep["hybrid"]["multipliers_abs"]) < 1
    step = rep["steps"][0]
    assert abs(step["step_length"] - step["nominal_step_length"]) < 2e-3


def test_largest_survived_stops_at_the_first_failure_on_each_side():
    from semiquad.cli.walk import largest_survived

    rows = [
        {"joint": "q2", "offset": 0.05, "steps": 3},
        {"joint": "q2", "offset": 0.2, "steps": 3},  # beyond a failure: not counted
        {"joint": "q2", "offset": 0.1, "steps": 1},
        {"joint": "q2", "offset": -0.05, "steps": 3},
        {"joint": "q2", "offset": -0.1, "steps": 3},
        {"joint": "q3", "offset": 0.05, "steps": 0},
        {"joint": "q3", "offset": -0.05, "steps": 3},
        {"joint": "q4", "offset": 0.05, "steps": 0, "refused": True},  # below the ground: skipped
        {"joint": "q4", "offset": -0.05, "steps": 3},
    ]
    got = largest_survived(rows, 3)
    assert got["q2"] == (-0.1, 0.05) and got["q3"] == (-0.05, 0.0)
    assert got["q4"] == (-0.05, None)


def test_mujoco_walk_command_takes_the_lead_in_and_the_landing_aim(tmp_path, capsys):
    """`--engine mujoco --delay`: 'ok' with the default lead-in (the step records how long it ran);
    `--lead-in 0` reaches the walk (no tracker runs: each step's lead-in is 0; with session 7's 5 mm
    plans that walk fell in the first double support, with the 8 mm ones it survives one step);
    `--landing-depth` reaches the plan and the report."""
    out = tmp_path / "mj.json"
    assert main(["walk", "--engine", "mujoco", "--steps", "1", "--delay", "--landing-depth", "0.002",
                 "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["status"] == "ok" and rep["landing_depth"] == 0.002 and rep["settings"]["lead_in"] == 0.1
    assert all(s["lead_in"] >= 0.1 for s in rep["steps"])
    assert main(["walk", "--engine", "mujoco", "--steps", "1", "--delay", "--lead-in", "0",
                 "--json", str(out)]) in (0, 1)
    bare = json.loads(out.read_text())
    assert bare["settings"]["lead_in"] == 0.0 and all(s["lead_in"] == 0.0 for s in bare["steps"])
    assert "lead-in [s]" in capsys.readouterr().out


def test_a_noisy_mujoco_walk_defaults_to_the_estimate_and_a_vertical_aim(tmp_path):
    """`--noise` without the landing options: the controller reads the state estimate and the plan aims
    1 mm straight down (semiquad.engine.sensing.NOISY_LANDING_*); `--no-estimate` keeps the gait's
    touchdown (the vertical aim fails on the raw sensors, docs/mujoco.md); the options override both.
    The walks' outcomes are chaotic: only what they were given is asserted."""
    def walk(*extra):
        out = tmp_path / "w.json"
        assert main(["walk", "--engine", "mujoco", "--steps", "1", *extra, "--json", str(out)]) in (0, 1)
        rep = json.loads(out.read_text())
        return rep["estimate"], rep["settings"]["estimate"], rep["landing_depth"], rep["landing_direction"]

    assert walk("--noise", "1e-3", "--delay") == (True, True, 0.001, "vertical")
    assert walk("--noise", "1e-3", "--no-estimate") == (False, False, 0.0, "knee")
    assert walk("--noise", "1e-3", "--landing-depth", "0.002", "--landing-aim", "knee") == (True, True, 0.002, "knee")
    assert walk() == (False, False, 0.0, "knee")


def test_robustness_command_takes_the_landing_aim(tmp_path, capsys):
    """`semiquad robustness --landing-depth`: the study's walks use the aim, and its settings say so."""
    out = tmp_path / "rob.json"
    assert main(["robustness", "--samples", "1", "--steps", "1", "--size", "0.005", "--workers", "0",
                 "--landing-depth", "0.002", "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["settings"]["landing_depth"] == 0.002 and rep["samples"] == 1
    out_text = capsys.readouterr().out
    assert "size +-0.5 % (lengths +-0.1 %)" in out_text and "under perfect tracking" in out_text
    # each row carries the robot's ideal-tracking verdict, the same as the study's on its own
    from semiquad.engine.ideal_study import ideal_tracking_study

    alone = ideal_tracking_study(1, size=0.005)["rows"][0]
    row = rep["rows"][0]["ideal"]
    assert row["kind"] == alone["kind"] and row["landing_gaps_m"] == alone["landing_gaps_m"]
    assert rep["ideal_first_landing_within"]["robots"] == int(bool(alone["landing_gaps_m"])
                                                              and alone["landing_gaps_m"][0] <= 3e-3)


def test_robustness_ideal_runs_the_robots_under_perfect_tracking(tmp_path, capsys):
    """`semiquad robustness --ideal`: the study's robots without MuJoCo; a missing gait file is a
    one-line error (exit 2), not a traceback."""
    out = tmp_path / "ideal.json"
    assert main(["robustness", "--ideal", "--samples", "4", "--size", "0.005", "--json", str(out)]) == 0
    rep = json.loads(out.read_text())
    assert rep["samples"] == 4 and rep["success_rate"] == 0.0 and len(rep["rows"]) == 4
    assert rep["settings"]["gait"] == "thesis balanced gait"
    assert "under perfect tracking" in capsys.readouterr().out
    assert main(["robustness", "--ideal", "--gait", str(tmp_path / "missing.json")]) == 2
    assert "cannot read gait file" in capsys.readouterr().err
