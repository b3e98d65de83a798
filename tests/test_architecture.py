"""The package structure (scripts/check_architecture.py): no cycles, imports down the chain, no private
names across modules, small modules; and the checker itself catches what it claims to."""

from __future__ import annotations

import importlib.util
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
spec = importlib.util.spec_from_file_location("check_architecture", ROOT / "scripts" / "check_architecture.py")
arch = importlib.util.module_from_spec(spec)
sys.modules["check_architecture"] = arch
spec.loader.exec_module(arch)


def test_the_tree_has_no_architecture_violation():
    assert arch.violations() == []


def test_cycles_are_found():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    assert arch.cycles(graph) == [["a", "b", "c"]]
    assert arch.cycles({"a": {"b"}, "b": set()}) == []


def test_private_and_upward_imports_are_found(tmp_path, monkeypatch):
    pkg = tmp_path / "semiquad"
    (pkg / "model").mkdir(parents=True)
    (pkg / "walk").mkdir()
    for p in (pkg, pkg / "model", pkg / "walk"):
        (p / "__init__.py").write_text("")
    (tmp_path / "studio").mkdir()
    (pkg / "walk" / "sim.py").write_text("def _secret():\n    pass\n")
    (pkg / "model" / "robot.py").write_text(
        "from semiquad.walk.sim import _secret\nfrom semiquad.walk import sim\nsim._secret()\n" + "x = 1\n" * 500
    )
    monkeypatch.setattr(arch, "ROOT", tmp_path)
    found = "\n".join(arch.violations())
    assert "imports semiquad.walk.sim._secret" in found
    assert "uses semiquad.walk.sim._secret" in found
    assert "up the chain" in found
    assert "503 lines and its docstring does not say why it is one module" in found
    long = '"""A long one.\n\nOne module because it is one algorithm."""\n' + "x = 1\n" * 600
    (pkg / "walk" / "long.py").write_text(long)
    assert "semiquad.walk.long" not in "\n".join(arch.violations())
