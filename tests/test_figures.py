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


def test_cli_errors_are_one_line(tmp_path, capsys):
    bad = tmp_path / "bad.json"
    bad.write_text("{")
    assert main(["figures", str(tmp_path), "--gait", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("semiquad: error:") and "not valid JSON" in err and "Traceback" not in err
