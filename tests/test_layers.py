"""The package's layering: every import of every module points downwards, and nothing cycles.

Layers, bottom up: geometry; models; sim; estimators (beside models and sim, importing
neither); adapters; envs and experiments (siblings); cli (with ``teamloc.__main__``, the
command's entry point) on top. Imports inside functions count for the direction (a lazy import
is still a dependency); only module-level imports can form an import cycle.
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import teamloc

ROOT = Path(teamloc.__file__).parent

ALLOWED = {
    "root": set(),
    "data": set(),
    "geometry": {"geometry"},
    "models": {"geometry", "models"},
    "sim": {"geometry", "models", "sim"},
    "estimators": {"geometry", "estimators"},
    "adapters": {"geometry", "models", "sim", "estimators", "adapters"},
    "envs": {"geometry", "models", "sim", "estimators", "adapters", "envs"},
    "experiments": {"geometry", "models", "sim", "estimators", "adapters", "experiments"},
    "cli": {"geometry", "models", "sim", "estimators", "adapters", "envs", "experiments", "cli"},
}
# Third-party packages a layer must not touch (directly or through teamloc modules above it).
FORBIDDEN_THIRD_PARTY = {
    "geometry": {"mujoco", "rerun", "gymnasium"},
    "estimators": {"mujoco", "rerun", "gymnasium"},
    "adapters": {"mujoco", "rerun", "gymnasium"},
}


def _module_name(path: Path) -> str:
    parts = path.relative_to(ROOT.parent).with_suffix("").parts
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


MODULES = {_module_name(p): p for p in sorted(ROOT.rglob("*.py"))}


def _layer(module: str) -> str:
    parts = module.split(".")
    if parts == ["teamloc"]:
        return "root"
    # teamloc.__main__ is the command's entry point: the command line's layer.
    return {"scenarios": "data", "__main__": "cli"}.get(parts[1], parts[1])


def _resolve(module: str, node: ast.ImportFrom) -> str:
    if node.level == 0:
        return node.module or ""
    base = module.split(".")
    if not MODULES[module].name == "__init__.py":
        base = base[:-1]
    base = base[: len(base) - node.level + 1]
    return ".".join(base + ([node.module] if node.module else []))


def _imports(module: str, top_level_only: bool, source: str | None = None) -> set[str]:
    """Modules imported by ``module`` (``from pkg import sub`` counts as ``pkg.sub`` when
    ``sub`` is a module)."""
    if source is None:
        source = MODULES[module].read_text(encoding="utf-8")
    tree = ast.parse(source)
    nodes = tree.body if top_level_only else list(ast.walk(tree))
    out = set()
    for node in nodes:
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            target = _resolve(module, node)
            subs = {f"{target}.{a.name}" for a in node.names} & MODULES.keys()
            out |= subs if subs else {target}
    return out


def _violations(module: str, source: str | None = None) -> list[str]:
    layer = _layer(module)
    bad = []
    for imported in sorted(_imports(module, top_level_only=False, source=source)):
        top = imported.split(".")[0]
        if top == "teamloc" and imported != "teamloc" and _layer(imported) not in ALLOWED[layer]:
            bad.append(f"{module} ({layer}) imports {imported}")
        if top in FORBIDDEN_THIRD_PARTY.get(layer, ()):
            bad.append(f"{module} ({layer}) imports {imported}")
    return bad


@pytest.mark.parametrize("module", sorted(MODULES))
def test_imports_point_downwards(module):
    assert _violations(module) == []


def test_no_import_cycles():
    graph = {
        m: {i for i in _imports(m, top_level_only=True) if i in MODULES and i != m} for m in MODULES
    }
    state: dict[str, int] = {}

    def visit(m: str, path: list[str]) -> None:
        state[m] = 1
        for nxt in sorted(graph[m]):
            if state.get(nxt) == 1:
                cycle = path[path.index(nxt) :] + [nxt] if nxt in path else [m, nxt]
                raise AssertionError("import cycle: " + " -> ".join(cycle))
            if nxt not in state:
                visit(nxt, path + [nxt])
        state[m] = 2

    for m in sorted(graph):
        if m not in state:
            visit(m, [m])


def test_no_lazy_module_getattr():
    """No ``__getattr__`` import workarounds in packages."""
    for module, path in MODULES.items():
        tree = ast.parse(path.read_text(encoding="utf-8"))
        names = {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}
        assert "__getattr__" not in names, module


def test_the_checker_catches_a_wrong_direction():
    def lazy(body: str) -> str:
        return f"def f():\n    {body}\n"

    assert _violations("teamloc.sim.world", lazy("from teamloc.experiments import runner"))
    assert _violations("teamloc.estimators.graphs", "import mujoco\n")
    assert _violations("teamloc.estimators.graphs", lazy("from teamloc.sim import recording"))
    assert _violations("teamloc.envs.team", "from teamloc.experiments.registry import get\n")
    assert not _violations("teamloc.envs.team", "from teamloc.sim.world import World\n")
    assert not _violations("teamloc.cli", "from teamloc.experiments import cli\n")
