"""``semiquad walk`` (semiquad.walk_cli)."""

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
