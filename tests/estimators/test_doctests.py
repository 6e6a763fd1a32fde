"""The examples in the docstrings of teamloc.estimators and teamloc.geometry run and pass, and
every public function documents itself in numpydoc form with an Examples section.

Public: a module's ``__all__`` (or its names without a leading underscore), plus the methods
without a leading underscore of the public classes.
"""

from __future__ import annotations

import dataclasses
import doctest
import importlib
import inspect
import pkgutil
import re
from collections.abc import Callable, Iterator

import pytest

import teamloc.estimators

MODULES = ["teamloc.geometry", "teamloc.estimators"] + sorted(
    f"teamloc.estimators.{m.name}" for m in pkgutil.iter_modules(teamloc.estimators.__path__)
)


def _public_names(module) -> list[str]:
    names = getattr(module, "__all__", None)
    if names is None:
        names = [n for n in vars(module) if not n.startswith("_")]
    return list(names)


def _public_functions(module) -> Iterator[tuple[str, Callable]]:
    """Public functions defined in ``module`` and public methods of its public classes."""
    for name in _public_names(module):
        obj = getattr(module, name)
        if getattr(obj, "__module__", None) != module.__name__:
            continue  # imported, documented where it is defined
        if inspect.isclass(obj):
            for meth, fn in vars(obj).items():
                if not meth.startswith("_") and inspect.isfunction(fn):
                    yield f"{name}.{meth}", fn
        elif callable(obj):
            yield name, obj


def _sections(doc: str) -> set[str]:
    """numpydoc section titles: a line followed by a line of dashes of the same length."""
    lines = inspect.cleandoc(doc).splitlines()
    return {
        a.strip()
        for a, b in zip(lines, lines[1:], strict=False)
        if a.strip() and re.fullmatch(r"-+", b.strip()) and len(b.strip()) == len(a.strip())
    }


FUNCTIONS = [
    (m, name, fn) for m in MODULES for name, fn in _public_functions(importlib.import_module(m))
]


def test_every_module_is_covered():
    assert len(MODULES) >= 10  # geometry, the package and every estimator module
    assert len(FUNCTIONS) > 70


@pytest.mark.parametrize("name", MODULES)
def test_doctests_pass(name, capsys):
    module = importlib.import_module(name)
    failed, _ = doctest.testmod(module, report=True)
    out = capsys.readouterr().out
    assert failed == 0, out
    # Every public function's examples are collected (not hidden from doctest's finder).
    found = {t.name for t in doctest.DocTestFinder().find(module) if t.examples}
    missing = [f for m, f, _ in FUNCTIONS if m == name and f"{name}.{f}" not in found]
    assert not missing, f"doctest does not collect the examples of {missing}"


@pytest.mark.parametrize("module, name, fn", FUNCTIONS, ids=[f"{m}.{n}" for m, n, _ in FUNCTIONS])
def test_public_function_is_documented(module, name, fn):
    doc = fn.__doc__ or ""
    sections = _sections(doc)
    assert "Examples" in sections, f"{module}.{name} has no Examples section"
    assert ">>> " in doc.split("Examples", 1)[1], f"{module}.{name}: Examples without code"
    sig = inspect.signature(fn)
    params = [p for p in sig.parameters.values() if p.name not in ("self", "cls")]
    if params:
        assert "Parameters" in sections, f"{module}.{name} has no Parameters section"
    assert sig.return_annotation is not inspect.Signature.empty, f"{name}: no return annotation"
    if sig.return_annotation not in ("None", None):
        assert {"Returns", "Yields"} & sections, f"{module}.{name} has no Returns section"
    for p in params:
        assert p.annotation is not inspect.Parameter.empty, f"{name}({p.name}) not annotated"
        assert re.search(rf"^\s*{p.name}\b.*:", doc, re.M) or re.search(
            rf"\b{p.name}\b(, \w+)* :", doc
        ), f"{module}.{name}: parameter {p.name} not described"


CLASSES = [
    (m, n, obj)
    for m in MODULES
    for n in _public_names(importlib.import_module(m))
    if dataclasses.is_dataclass(obj := getattr(importlib.import_module(m), n))
]


@pytest.mark.parametrize("module, name, cls", CLASSES, ids=[f"{m}.{n}" for m, n, _ in CLASSES])
def test_public_dataclass_documents_every_field(module, name, cls):
    doc = cls.__doc__ or ""
    assert "Attributes" in _sections(doc), f"{module}.{name} has no Attributes section"
    listed = {
        w
        for line in inspect.cleandoc(doc).splitlines()
        if line and not line[0].isspace()
        for w in re.findall(r"\w+", line)
    }
    missing = [f.name for f in dataclasses.fields(cls) if f.name not in listed]
    assert not missing, f"{module}.{name}: fields {missing} not in its Attributes section"


@pytest.mark.parametrize("name", MODULES)
def test_docs_are_self_contained(name):
    """No pointers to files outside the package (design notes, benchmark scripts)."""
    source = inspect.getsource(importlib.import_module(name))
    assert not re.search(r"\b[\w./-]+\.(md|rst|txt)\b", source)
    assert "benchmarks/" not in source
    assert not re.search(r"^\s*(Args|Returns|Raises):\s*$", source, re.M), "Google style"
