"""The documentation's promises: the equation index covers the thesis's chain and every name on it
exists, every example is in the gallery, and no page is a lab notebook."""

from __future__ import annotations

import importlib
import re

import pytest
from _support import ROOT

DOCS = ROOT / "docs"
INDEX = (DOCS / "equations.md").read_text(encoding="utf-8")
#: the equations the index must cover (at least)
REQUIRED = [6, 8, 12, 13, *range(20, 25), 29, 35, 36, *range(39, 61), 64]


def _resolve(dotted: str):
    parts = dotted.split(".")
    for k in range(len(parts), 0, -1):
        try:
            obj = importlib.import_module(".".join(parts[:k]))
        except ImportError:
            continue
        for attr in parts[k:]:
            obj = getattr(obj, attr)
        return obj
    raise ImportError(dotted)


def _rows() -> dict[int, str]:
    rows = {}
    for line in INDEX.splitlines():
        m = re.match(r"\| \((\d+)\)(?:-\((\d+)\))? \|", line)
        if m:
            lo, hi = int(m.group(1)), int(m.group(2) or m.group(1))
            for e in range(lo, hi + 1):
                rows[e] = line
    return rows


def test_the_index_covers_the_required_equations():
    rows = _rows()
    missing = [e for e in REQUIRED if e not in rows]
    assert not missing, f"equations without a row in docs/equations.md: {missing}"
    for e in REQUIRED:
        assert "`semiquad." in rows[e], f"eq. ({e}) names no function"


@pytest.mark.parametrize("name", sorted(set(re.findall(r"`(semiquad(?:\.\w+)+)`", INDEX))))
def test_every_name_in_the_index_exists(name):
    assert _resolve(name) is not None


def test_every_example_is_in_the_gallery():
    gallery = (DOCS / "gallery.md").read_text(encoding="utf-8")
    for script in sorted((ROOT / "examples").glob("*.py")):
        assert f'--8<-- "examples/{script.name}"' in gallery, script.name


def test_no_page_is_a_lab_notebook():
    # limits.md has its own maintainer (the README's "Safety and limits"); its content is kept as written
    for page in sorted(p for p in DOCS.rglob("*.md") if p.name != "limits.md"):
        text = page.read_text(encoding="utf-8")
        assert not re.search(r"\bsessions? [0-9]|\bissue [0-9]|\bbranch (mj|ds|gait|robust)\w*", text, re.I), page.name


def test_the_getting_started_code_runs(capsys):
    text = (DOCS / "getting-started.md").read_text(encoding="utf-8")
    code = re.findall(r"```python\n(.*?)```", text, re.S)
    assert code
    for block in code:
        exec(compile(block, "getting-started.md", "exec"), {})
    out = capsys.readouterr().out
    assert out.startswith("turning 2.9100") and "[OK  ]" in out
