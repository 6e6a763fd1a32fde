"""The shape of teamloc.experiments and teamloc.adapters, checked on their source.

* No paper reproduction imports another (module-level or inside a function): what studies
  share lives in the adapters, the reporting module or an infrastructure helper.
* Every paper module registers at least one experiment; infrastructure modules register none.
* matplotlib's backend is chosen in one place (the reporting module).
* Functions stay short enough to read (80 lines at most, docstrings included).
* Docstrings are self-contained (no references to design notes outside the package).
"""

from __future__ import annotations

import ast
from pathlib import Path

import pytest

import teamloc.adapters
import teamloc.experiments

EXPERIMENTS = Path(teamloc.experiments.__file__).parent
ADAPTERS = Path(teamloc.adapters.__file__).parent
PAPERS = EXPERIMENTS / "papers"
PAPER_MODULES = sorted(p for p in PAPERS.glob("*.py") if p.name != "__init__.py")
ALL_FILES = sorted([*EXPERIMENTS.rglob("*.py"), *ADAPTERS.rglob("*.py")])
MAX_LINES = 80


def _imported(path: Path) -> set[str]:
    """Every module an import in ``path`` names, absolute (``from pkg import sub`` counts as
    ``pkg.sub`` too), at any depth."""
    package = "teamloc.experiments.papers"
    out = set()
    for node in ast.walk(ast.parse(path.read_text(encoding="utf-8"))):
        if isinstance(node, ast.Import):
            out |= {a.name for a in node.names}
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                parts = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(parts + ([node.module] if node.module else []))
            out.add(base)
            out |= {f"{base}.{a.name}" for a in node.names}
    return out


def _paper_imports(path: Path) -> set[str]:
    names = {f"teamloc.experiments.papers.{p.stem}" for p in PAPER_MODULES}
    # The modules as they were before they moved under papers/ count too.
    names |= {f"teamloc.experiments.{p.stem}" for p in PAPER_MODULES}
    return (_imported(path) & names) - {f"teamloc.experiments.papers.{path.stem}"}


@pytest.mark.parametrize("path", PAPER_MODULES, ids=lambda p: p.stem)
def test_no_paper_module_imports_another(path):
    assert _paper_imports(path) == set()


def test_the_import_check_catches_a_study_importing_a_study(tmp_path):
    bad = tmp_path / "mrclam_landmarks.py"
    bad.write_text(
        "def f():\n    from teamloc.experiments.papers.mrclam_orientation import compensate\n"
        "from .piovan_sim import ring_order\n"
        "import teamloc.experiments.shames_relpose\n"
    )
    assert _paper_imports(bad) == {
        "teamloc.experiments.papers.mrclam_orientation",
        "teamloc.experiments.papers.piovan_sim",
        "teamloc.experiments.shames_relpose",
    }


def _registers(path: Path) -> bool:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return any(
        isinstance(n, ast.Call) and getattr(n.func, "id", None) == "register"
        for n in ast.walk(tree)
    )


def test_papers_register_and_infrastructure_does_not():
    assert PAPER_MODULES and all(_registers(p) for p in PAPER_MODULES)
    infrastructure = [p for p in EXPERIMENTS.glob("*.py") if p.name != "registry.py"]
    assert not [p.name for p in infrastructure if _registers(p)]


def test_matplotlib_backend_is_chosen_once():
    users = [p for p in ALL_FILES if 'matplotlib.use("Agg")' in p.read_text(encoding="utf-8")]
    assert users == [EXPERIMENTS / "reporting.py"]


def _long_functions(path: Path) -> list[str]:
    tree = ast.parse(path.read_text(encoding="utf-8"))
    return [
        f"{path.name}:{n.lineno} {n.name} ({n.end_lineno - n.lineno + 1} lines)"
        for n in ast.walk(tree)
        if isinstance(n, ast.FunctionDef | ast.AsyncFunctionDef)
        and n.end_lineno - n.lineno + 1 > MAX_LINES
    ]


def test_functions_are_short():
    assert [f for p in ALL_FILES for f in _long_functions(p)] == []


def test_docstrings_are_self_contained():
    for path in ALL_FILES:
        tree = ast.parse(path.read_text(encoding="utf-8"))
        for node in ast.walk(tree):
            if isinstance(node, ast.Module | ast.ClassDef | ast.FunctionDef):
                doc = ast.get_docstring(node) or ""
                assert "DESIGN.md" not in doc and ".md)" not in doc, f"{path.name}: {doc[:60]}"


def _modules() -> list[str]:
    root = EXPERIMENTS.parent.parent
    return sorted(
        ".".join(p.relative_to(root).with_suffix("").parts).removesuffix(".__init__")
        for p in ALL_FILES
    )


@pytest.mark.parametrize("module", _modules())
def test_docstring_examples_run(module):
    import doctest
    import importlib

    result = doctest.testmod(importlib.import_module(module), optionflags=doctest.ELLIPSIS)
    assert result.failed == 0
