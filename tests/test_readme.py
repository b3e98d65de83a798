"""The README's tour runs as written, and its two set-up commands exist in the Makefile and CI."""

from __future__ import annotations

import re
import runpy

from _support import ROOT


def test_tour_runs(tmp_path, capsys):
    text = (ROOT / "README.md").read_text()
    code = re.search(r"```python\n(.*?)```", text, re.S).group(1)
    script = tmp_path / "tour.py"
    script.write_text(code)
    runpy.run_path(str(script), run_name="__main__")
    out = capsys.readouterr().out
    assert "C1 from rest turns at" in out and "gait period" in out and "hybrid cycle multiplier" in out


def test_setup_commands_are_real():
    text = (ROOT / "README.md").read_text()
    make = (ROOT / "Makefile").read_text()
    assert "make studio" in text and "make test" in text
    assert re.search(r"^studio:", make, re.M) and re.search(r"^test:", make, re.M)
    assert "make test" in (ROOT / ".ci" / "run").read_text()
