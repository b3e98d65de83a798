"""Check the package structure: ``python scripts/check_architecture.py`` (exit 1 on any violation).

Reads every module of ``semiquad`` and ``studio`` with :mod:`ast` (module-level, function-level and
``TYPE_CHECKING`` imports alike: a type-only import still ties two modules together) and checks:

1. no import cycle between modules (strongly connected components of the import graph);
2. every import points down the thesis's chain: errors/progress < model < vhc < control < walk, with
   synthesis beside walk, then engine (MuJoCo), figures, cli; the library never imports the studio or viser;
3. no module uses another module's private (``_name``) names, by import or attribute;
4. one concept per module: a module over ~500 lines says in its docstring why it is one module
   (a paragraph starting "One module because"); splitting by size alone is not the aim.
"""

from __future__ import annotations

import ast
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
LONG_MODULE = 500  # lines: a module this long says why it is one module (LONG_REASON in its docstring)
LONG_REASON = "One module because"
RANK = {"errors": 0, "progress": 0, "atomic_write": 0, "blas": 0, "inputs": 0, "parallel": 0,
        "model": 1, "vhc": 2, "control": 3, "walk": 4, "synthesis": 4, "estimation": 5, "engine": 6, "figures": 7,
        "compare": 7, "cli": 8, "status": 0}


def module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    if parts[-1] == "__init__":
        parts.pop()
    return ".".join(parts)


def modules() -> dict[str, Path]:
    return {module_name(p): p for pkg in ("semiquad", "studio") for p in sorted((ROOT / pkg).rglob("*.py"))}


def imports(name: str, path: Path, known: dict[str, Path]) -> tuple[set[str], list[str]]:
    """(modules of the project that ``name`` imports, private names it takes from other modules)."""
    tree = ast.parse(path.read_text(encoding="utf-8"))
    out: set[str] = set()
    private: list[str] = []
    module_aliases: dict[str, str] = {}
    is_pkg = path.name == "__init__.py"
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for a in node.names:
                if a.name in known or a.name.split(".")[0] in ("viser",):
                    out.add(a.name)
                    module_aliases[a.asname or a.name] = a.name
        elif isinstance(node, ast.ImportFrom) and node.module:
            base = node.module
            if node.level:
                base = ".".join(name.split(".")[: -node.level + (1 if is_pkg else 0) or None] + [base])
            if base.split(".")[0] == "viser":
                out.add(base)
            if base not in known:
                continue
            for a in node.names:
                sub = f"{base}.{a.name}"
                if sub in known:
                    out.add(sub)
                    module_aliases[a.asname or a.name] = sub
                else:
                    out.add(base)
                    if a.name.startswith("_") and not a.name.startswith("__"):
                        private.append(f"{name} imports {base}.{a.name}")
    for node in ast.walk(tree):
        if (isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name)
                and node.value.id in module_aliases and node.attr.startswith("_")
                and not node.attr.startswith("__")):
            private.append(f"{name} uses {module_aliases[node.value.id]}.{node.attr}")
    out.discard(name)
    return out, private


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """Strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []
    counter = [0]

    def visit(v: str) -> None:
        index[v] = low[v] = counter[0]
        counter[0] += 1
        stack.append(v)
        on.add(v)
        for w in graph.get(v, ()):
            if w not in graph:
                continue
            if w not in index:
                visit(w)
                low[v] = min(low[v], low[w])
            elif w in on:
                low[v] = min(low[v], index[w])
        if low[v] == index[v]:
            comp = []
            while True:
                w = stack.pop()
                on.discard(w)
                comp.append(w)
                if w == v:
                    break
            if len(comp) > 1:
                found.append(sorted(comp))

    sys.setrecursionlimit(10_000)
    for v in graph:
        if v not in index:
            visit(v)
    return found


def _rank(mod: str) -> int | None:
    parts = mod.split(".")
    if parts[0] != "semiquad" or len(parts) < 2:
        return None
    return RANK.get(parts[1])


def violations() -> list[str]:
    known = modules()
    graph: dict[str, set[str]] = {}
    problems: list[str] = []
    for name, path in known.items():
        deps, private = imports(name, path, known)
        # a package's __init__ is imported with any of its modules: count only real modules as edges
        graph[name] = {d for d in deps if d in known and not d.startswith(name + ".")}
        problems += private
        text = path.read_text(encoding="utf-8")
        lines = len(text.splitlines())
        doc = ast.get_docstring(ast.parse(text)) or ""
        if lines > LONG_MODULE and LONG_REASON not in doc:
            problems.append(f"{name} has {lines} lines and its docstring does not say why it is one module "
                            f"(expected a paragraph starting {LONG_REASON!r} over {LONG_MODULE} lines)")
        if name.startswith("semiquad"):
            for d in deps:
                if d.split(".")[0] in ("studio", "viser"):
                    problems.append(f"{name} imports {d}: the library never imports the studio or viser")
            r = _rank(name)
            for d in deps:
                rd = _rank(d)
                if r is not None and rd is not None and rd > r:
                    problems.append(f"{name} imports {d}: up the chain ({name.split('.')[1]} < {d.split('.')[1]})")
    for comp in cycles(graph):
        problems.append("import cycle: " + " <-> ".join(comp))
    return problems


def main() -> int:
    problems = violations()
    for p in problems:
        print(p)
    n = len(modules())
    print(f"{n} modules checked: {len(problems)} problem(s)", file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
