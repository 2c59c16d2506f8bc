"""The package's structure: no import cycles (module-level or deferred imports alike), and the
kernel side importable with jax and numpy alone."""

from __future__ import annotations

import ast
import subprocess
import sys
from pathlib import Path

import jaxgrasp

ROOT = Path(jaxgrasp.__file__).resolve().parent


def _module_name(path: Path) -> str:
    rel = path.relative_to(ROOT.parent).with_suffix("")
    parts = list(rel.parts)
    if parts[-1] == "__init__":
        parts = parts[:-1]
    return ".".join(parts)


def _modules() -> dict[str, Path]:
    return {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _resolve(mod: str, is_pkg: bool, level: int, target: str | None) -> str:
    """Absolute name of ``from <level dots><target> import ...`` inside module ``mod``."""
    if level == 0:
        return target or ""
    base = mod.split(".") if is_pkg else mod.split(".")[:-1]
    base = base[: len(base) - (level - 1)]
    return ".".join(base + ([target] if target else []))


def import_graph() -> dict[str, set[str]]:
    """``{module: modules of this package it imports}``, from every import statement in the
    module's source (inside functions too: a deferred import that closes a cycle is still one).
    ``from pkg import name`` counts as an import of ``pkg.name`` where that is a module, else of
    ``pkg``; a submodule's import of its own parent package is not an edge (Python imports the
    parents of every module first, so it cannot close a cycle)."""
    mods = _modules()
    graph: dict[str, set[str]] = {}
    for name, path in mods.items():
        is_pkg = path.name == "__init__.py"
        edges: set[str] = set()
        for node in ast.walk(ast.parse(path.read_text(), str(path))):
            targets: list[str] = []
            if isinstance(node, ast.Import):
                targets = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                base = _resolve(name, is_pkg, node.level, node.module)
                for a in node.names:
                    sub = f"{base}.{a.name}"
                    targets.append(sub if sub in mods else base)
            for t in targets:
                while t and t not in mods:  # `import jaxgrasp.sim.verify` -> that module
                    t = t.rpartition(".")[0]
                if t and t != name and not name.startswith(t + "."):
                    edges.add(t)
        graph[name] = edges
    return graph


def find_cycle(graph: dict[str, set[str]]) -> list[str] | None:
    """One import cycle as a list of modules (first repeated at the end), or None."""
    state: dict[str, int] = {}
    stack: list[str] = []

    def visit(m: str) -> list[str] | None:
        state[m] = 1
        stack.append(m)
        for n in sorted(graph.get(m, ())):
            if state.get(n) == 1:
                return stack[stack.index(n):] + [n]
            if n not in state:
                found = visit(n)
                if found:
                    return found
        stack.pop()
        state[m] = 2
        return None

    for m in sorted(graph):
        if m not in state:
            found = visit(m)
            if found:
                return found
    return None


def test_cycle_finder_finds_a_planted_cycle():
    graph = {"a": {"b"}, "b": {"c"}, "c": {"a"}, "d": {"a"}}
    cycle = find_cycle(graph)
    assert cycle is not None and cycle[0] == cycle[-1] and set(cycle) == {"a", "b", "c"}
    assert find_cycle({"a": {"b"}, "b": set(), "c": {"a", "b"}}) is None


def test_import_graph_sees_deferred_and_relative_imports():
    graph = import_graph()
    assert "jaxgrasp.kernel" in graph["jaxgrasp"]  # `from .kernel import evaluate` in __init__
    # a deferred import inside a function is an edge too (the commands import lazily)
    assert any(e.startswith("jaxgrasp.") for e in graph["jaxgrasp.commands.plan"])


def test_package_has_no_import_cycle():
    cycle = find_cycle(import_graph())
    assert cycle is None, "import cycle: " + " -> ".join(cycle)


def test_kernel_side_imports_without_open3d_or_mujoco():
    """The kernel, selection, sweeps and configuration load on a machine without open3d or
    mujoco (a GPU box running on saved .npz clouds)."""
    code = (
        "import sys; sys.modules['open3d'] = None; sys.modules['mujoco'] = None; "
        "import jaxgrasp, jaxgrasp.kernel, jaxgrasp.fused, jaxgrasp.select, jaxgrasp.sweep, "
        "jaxgrasp.reference, jaxgrasp.synthetic, jaxgrasp.config; "
        "jaxgrasp.config.load_config(); print('ok')"
    )
    res = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300)
    assert res.returncode == 0 and res.stdout.strip().endswith("ok"), res.stderr[-2000:]
