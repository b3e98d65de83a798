"""`semiquad figures` renders PNG and SVG files from the shipped gait."""

from __future__ import annotations

import pytest

pytest.importorskip("matplotlib")

from semiquad.cli import main  # noqa: E402


def test_figures_command(tmp_path, capsys):
    assert main(["figures", str(tmp_path)]) == 0
    printed = capsys.readouterr().out.split()
    for stem in ("figure7_C1", "figure8_C2", "figure9_gait_phase_portraits"):
        png = tmp_path / f"{stem}.png"
        svg = tmp_path / f"{stem}.svg"
        assert str(png) in printed and png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
        assert png.stat().st_size > 20_000  # a real plot, not an empty canvas
        assert "<svg" in svg.read_text()[:2000]
    import re

    names = sorted(p.name for p in tmp_path.iterdir())
    assert names and all(re.fullmatch(r"figure\d+_[a-z0-9_]+\.(png|svg)", n, flags=re.I) for n in names), names


def test_help_text_is_plain(capsys):
    """No RST markup (double backquotes, roles) in the command line's help."""
    from semiquad.cli import build_parser

    ap = build_parser()
    texts = [ap.format_help()]
    for action in ap._subparsers._group_actions:  # argparse keeps the subcommands here
        texts += [p.format_help() for p in action.choices.values()]
    for t in texts:
        assert "``" not in t and ":func:" not in t and ":mod:" not in t, t


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    assert main(["figures", str(tmp_path), "--gait", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("semiquad: error:") and "not valid JSON" in err and "Traceback" not in err


def test_robustness_figure_from_the_studys_reports(tmp_path, capsys):
    """Two real (one-robot) studies at two sizes drawn as success vs size; a file that is not a report
    is refused before the thesis figures are rendered, in one line."""
    pytest.importorskip("mujoco")
    import json

    from semiquad.engine.robustness import robustness
    from semiquad.figures.robustness_figure import robustness_figure

    reports = [robustness(1, steps=1, size=s, executor="serial") for s in (0.005, 0.02)]
    png = robustness_figure(reports, tmp_path / "r.png")
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    svg = robustness_figure(reports, tmp_path / "r.svg").read_text()
    assert "walked all steps" in svg and "reached the first touchdown" in svg
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps({"rows": []}))
    assert main(["figures", str(tmp_path / "out"), "--robustness", str(bad)]) != 0
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "robustness report" in err[0] and not (tmp_path / "out").exists()


def test_ideal_tracking_figure_against_the_mismatch(tmp_path):
    """The shipped gait under perfect tracking at two spreads: the curves are the study's numbers,
    the figure is drawn, and bad spreads are refused."""
    import numpy as np

    from semiquad.engine.ideal_study import ideal_tracking_study
    from semiquad.figures.ideal_figure import ideal_curves, ideal_tracking_figure
    from semiquad.figures.robustness_figure import FigureError
    from semiquad.model.robot import Robot
    from semiquad.vhc.gait import compute_gait, thesis_balanced_gait

    robot = Robot.load()
    nominal = compute_gait(robot, thesis_balanced_gait())
    curves = ideal_curves(robot, nominal, (0.005, 0.1), n=10)
    rep = ideal_tracking_study(10, size=0.005, robot=robot, nominal=nominal)
    gaps = [r["landing_gaps_m"][0] for r in rep["rows"] if r["landing_gaps_m"]]
    assert curves[0]["success_rate"] == rep["success_rate"]
    assert curves[0]["landed_within"] == sum(g <= 3e-3 for g in gaps) / 10
    assert curves[0]["gap_median"] == float(np.median(gaps)) and curves[0]["gap_p90"] == float(np.percentile(gaps, 90))
    assert curves[1]["landed_within"] < curves[0]["landed_within"]  # 0 of 10 at +-10 %, 3 of 10 at +-0.5 %
    png = ideal_tracking_figure(robot, nominal, tmp_path / "i.png", sizes=(0.005, 0.1), n=10)
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000
    svg = ideal_tracking_figure(robot, nominal, tmp_path / "i.svg", sizes=(0.005, 0.1), n=10).read_text()
    assert "every step switched and landed" in svg and "absorbed in MuJoCo" in svg
    with pytest.raises(FigureError, match="expected spreads in"):
        ideal_curves(robot, nominal, (0.0,))
