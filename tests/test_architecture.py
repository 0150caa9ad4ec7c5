"""The package's layers: each sub-package imports only the layers below it, and no module imports
itself back through another (no cycle), counting imports inside functions too."""

from __future__ import annotations

import ast
from pathlib import Path

import pgf_mjx

PACKAGE = Path(pgf_mjx.__file__).resolve().parent
# rank of each part of the package: a module may import its own part and any of lower rank
RANKS = {"xla_flags": 0, "methods": 0, "sim": 1, "guidance": 2, "cli": 3, "learn": 3, "eval": 4, "viz": 4,
         "demo": 5, "evaluate": 5, "bench": 5}


def _module_name(path: Path) -> str:
    parts = path.relative_to(PACKAGE.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _imports(path: Path) -> set[str]:
    """Every pgf_mjx/research module `path` imports, at the top or in a function."""
    out = set()
    for node in ast.walk(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            for a in node.names:  # `from pgf_mjx.sim import env` imports the module pgf_mjx.sim.env
                sub = f"{node.module}.{a.name}"
                out.add(sub if (PACKAGE.parent / (sub.replace(".", "/") + ".py")).exists() else node.module)
    return {m for m in out if m.split(".")[0] in ("pgf_mjx", "research")}


def _graph() -> dict[str, set[str]]:
    return {_module_name(p): _imports(p) for p in PACKAGE.rglob("*.py")}


def _part(module: str) -> str:
    parts = module.split(".")
    return parts[1] if len(parts) > 1 else ""


def test_every_module_has_a_layer():
    assert {_part(m) for m in _graph() if m != "pgf_mjx"} <= set(RANKS)


def test_layers_import_only_the_layers_below():
    bad = []
    for module, imports in _graph().items():
        if module == "pgf_mjx":
            continue
        for dep in imports:
            if dep.startswith("research"):
                bad.append(f"{module} imports {dep} (research/ is not installed)")
            elif dep != "pgf_mjx" and _part(dep) != _part(module) and RANKS[_part(dep)] >= RANKS[_part(module)]:
                bad.append(f"{module} ({_part(module)}) imports {dep} ({_part(dep)})")
    assert not bad, "\n".join(bad)


def test_no_import_cycle():
    graph = _graph()
    state: dict[str, int] = {}  # 1: on the current path, 2: done
    cycles = []

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for dep in sorted(graph.get(m, ())):
            if state.get(dep) == 1:
                cycles.append(" -> ".join(path[path.index(dep):] + [dep]))
            elif dep in graph and dep not in state:
                visit(dep, path + [dep])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])
    assert not cycles, "\n".join(cycles)


def test_the_checks_can_fail(tmp_path):
    src = tmp_path / "pgf_mjx" / "sim"
    src.mkdir(parents=True)
    (src / "a.py").write_text("def f():\n    from pgf_mjx.learn import mappo\n")
    assert "pgf_mjx.learn.mappo" in _imports(src / "a.py")
