"""The import graph of hillmj/ has no circle and no upward edge (issue 13).

Every ``import`` and ``from ... import`` in the package's source is an edge, including the
ones deferred into functions (a deferred import hides a circle from the interpreter, not from
the design). Importing ``hillmj.a.b`` also runs ``hillmj/a/__init__.py``, so such an import
is an edge to ``hillmj.a`` as well, unless the importer lives in ``hillmj.a`` itself.

Run as a script to print the edges between the layers and the modules:
``python tests/test_import_graph.py``.
"""

from __future__ import annotations

import ast
import sys
from collections import defaultdict
from pathlib import Path

REPO = Path(__file__).resolve().parents[1]
# where each package's source lives (pyproject's package-dir: envs/ and models/ are installed
# as hillmj.envs and hillmj.models)
SOURCES = {"hillmj": REPO / "hillmj", "hillmj.envs": REPO / "envs", "hillmj.models": REPO / "models"}

# The layers, bottom first (the data flow of STYLE.md and issue 13): a module may import from
# its own layer and the layers below, never from one above. The first matching prefix wins.
LAYERS: tuple[tuple[str, tuple[str, ...]], ...] = (
    ("core", ("_deprecated", "validation", "io", "progress", "params", "kernels", "forces", "dynamics", "integrate", "stimulation",
              "protocols", "equilibrium", "simulate", "presets", "recordings", "targets")),
    ("engines", ("mujoco", "_mujoco_entry", "envs", "models", "myosuite", "warp")),
    ("analyses", ("stability", "sensitivity", "control", "examples", "rl", "plots", "plotting", "plotstyle")),
    ("reconstruction", ("reconstruction", "reconstruct")),
    ("report", ("report",)),
    ("cli", ("cli", "__main__")),
)  # fmt: skip
# hillmj/__init__.py is the public face: it re-exports the core and registers the environments
PACKAGE_FACE = "hillmj"


def modules() -> dict[str, Path]:
    found = {}
    for package, root in SOURCES.items():
        for path in sorted(root.rglob("*.py")):
            parts = path.relative_to(root).with_suffix("").parts
            found[".".join((package, *(parts[:-1] if parts[-1] == "__init__" else parts)))] = path
    return found


def _resolve(importer: str, is_package: bool, node: ast.ImportFrom) -> str:
    if not node.level:
        return node.module or ""
    base = importer.split(".")
    if not is_package:
        base = base[:-1]
    base = base[: len(base) - (node.level - 1)]
    return ".".join(base + ([node.module] if node.module else []))


def edges() -> dict[str, set[str]]:
    """importer -> the hillmj modules it imports (all of them, deferred ones included)."""
    mods = modules()
    graph: dict[str, set[str]] = defaultdict(set)
    for name, path in mods.items():
        tree = ast.parse(path.read_text(), str(path))
        is_package = path.name == "__init__.py"
        targets: set[str] = set()
        for node in ast.walk(tree):
            if isinstance(node, ast.Import):
                targets |= {a.name for a in node.names}
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, is_package, node)
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    targets.add(sub if sub in mods else base)
        for t in targets:
            if not (t == "hillmj" or t.startswith("hillmj.")) or t == name:
                continue
            while t not in mods:  # a name inside a module: the module
                t = t.rsplit(".", 1)[0]
            # the packages an import runs on the way, except the importer's own
            parts = t.split(".")
            for k in range(1, len(parts) + 1):
                dep = ".".join(parts[:k])
                if dep != name and not (name == dep or name.startswith(dep + ".")):
                    graph[name].add(dep)
        graph.setdefault(name, set())
    return dict(graph)


def layer(module: str) -> int:
    rest = module.split(".", 1)[1] if "." in module else ""
    for rank, (_, prefixes) in enumerate(LAYERS):
        if any(rest == p or rest.startswith(p + ".") for p in prefixes):
            return rank
    raise KeyError(f"{module} belongs to no layer: add it to LAYERS in {__file__}")


def cycles(graph: dict[str, set[str]]) -> list[list[str]]:
    """The strongly connected components with more than one module (Tarjan)."""
    index: dict[str, int] = {}
    low: dict[str, int] = {}
    stack: list[str] = []
    on: set[str] = set()
    found: list[list[str]] = []

    def visit(v: str) -> None:
        index[v] = low[v] = len(index)
        stack.append(v)
        on.add(v)
        for w in sorted(graph.get(v, ())):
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
    for v in sorted(graph):
        if v not in index:
            visit(v)
    return found


def upward(graph: dict[str, set[str]]) -> list[tuple[str, str]]:
    return sorted((a, b) for a, deps in graph.items() if a != PACKAGE_FACE for b in deps
                  if b != PACKAGE_FACE and layer(b) > layer(a))  # fmt: skip


def test_every_module_has_a_layer():
    for name in modules():
        if name != PACKAGE_FACE:
            layer(name)


def test_no_circle():
    assert cycles(edges()) == []


def test_no_upward_import():
    assert upward(edges()) == []


def test_the_face_imports_only_the_core_and_the_environments():
    assert {layer(m) for m in edges()[PACKAGE_FACE]} <= {0, 1}


if __name__ == "__main__":
    g = edges()
    names = [n for n, _ in LAYERS]
    print(f"{len(g)} modules, {sum(map(len, g.values()))} intra-package edges")
    between: dict[tuple[str, str], int] = defaultdict(int)
    for a, deps in g.items():
        for b in deps:
            if PACKAGE_FACE not in (a, b):
                between[names[layer(a)], names[layer(b)]] += 1
    print("\nedges between layers (importer -> imported: count):")
    for (a, b), n in sorted(between.items(), key=lambda kv: (names.index(kv[0][0]), names.index(kv[0][1]))):
        print(f"  {a:>14} -> {b:<14} {n}")
    print(f"\ncircles: {cycles(g) or 'none'}")
    print(f"upward edges: {upward(g) or 'none'}")
    print("\nmodule edges:")
    for a in sorted(g):
        print(f"  {a} -> {', '.join(sorted(g[a])) or '-'}")
