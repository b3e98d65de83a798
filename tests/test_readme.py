"""The README's numbers: its tour runs as written and prints what the README shows, and every other
number or claim it makes about the shipped defaults holds."""

from __future__ import annotations

import re
import runpy
import sys
from pathlib import Path

import pytest
from _support import ROOT

if sys.version_info >= (3, 11):
    import tomllib
else:  # pragma: no cover
    import tomli as tomllib

README = (ROOT / "README.md").read_text(encoding="utf-8")
NUMBER = re.compile(r"[-+]?\d+(?:\.\d+)?(?:e[-+]?\d+)?")


def _block(lang: str, k: int = 0) -> str:
    return re.findall(rf"```{lang}\n(.*?)```", README, re.S)[k]


def test_readme_is_a_guide_not_a_diary():
    assert len(README.splitlines()) <= 200
    assert not re.search(r"\bsession [0-9]|\bissue [0-9]|#[0-9]+\b", README, re.I)


@pytest.mark.slow
def test_tour_prints_what_the_readme_shows(tmp_path, capsys):
    script = tmp_path / "tour.py"
    script.write_text(_block("python"))
    runpy.run_path(str(script), run_name="__main__")
    printed = capsys.readouterr().out.strip().splitlines()
    shown = _block("text").strip().splitlines()
    assert len(printed) == len(shown)
    for got, want in zip(printed, shown):
        assert NUMBER.sub("#", got) == NUMBER.sub("#", want), (got, want)
        for g, w in zip(NUMBER.findall(got), NUMBER.findall(want)):
            # the closed loop's smallest |y| depend on the last bits of the BLAS; the rest is printed exactly
            assert float(g) == pytest.approx(float(w), rel=0.05 if abs(float(w)) < 1e-4 else 1e-9), (got, want)


def test_setup_commands_are_real():
    make = (ROOT / "Makefile").read_text()
    for target in ("studio", "test", "docs", "docs-serve", "lint", "bench", "figures"):
        assert f"make {target}" in README and re.search(rf"^{target}:", make, re.M), target
    ci = (ROOT / ".ci" / "run").read_text()
    assert "make test" in ci and ci.index("make lint") < ci.index("make docs") < ci.index("make test")


def test_the_other_numbers():
    from semiquad.model.params import MAX_LINKS
    from studio.__main__ import parse_args

    project = tomllib.loads((ROOT / "pyproject.toml").read_text())["project"]
    assert "Python >= 3.10" in README and project["requires-python"] == ">=3.10"
    assert "(2 to 12 links)" in README and MAX_LINKS == 12
    examples = sorted((ROOT / "examples").glob("*.py"))
    assert f"`examples/` holds {len(examples)} short scripts" in README
    args = parse_args([])
    assert "http://127.0.0.1:8080" in README and (args.host, args.port) == ("127.0.0.1", 8080)
    assert "MIT" in README and project["license"] == "MIT"


def test_links_point_at_files():
    for target in re.findall(r"\]\(([^)#]+)\)", README):
        if not target.startswith("http"):
            assert (ROOT / target).exists(), target
    assert Path(ROOT / "docs" / "studio.png").exists()
