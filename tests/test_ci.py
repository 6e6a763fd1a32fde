"""The CI entry point and the Makefile targets it relies on."""

from __future__ import annotations

import shutil
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.mark.skipif(shutil.which("bash") is None, reason="no bash")
def test_ci_script_parses():
    res = subprocess.run(["bash", "-n", str(ROOT / ".ci" / "run")], capture_output=True, text=True)
    assert res.returncode == 0, res.stderr


def test_ci_script_runs_lint_then_tests():
    lines = [
        line.strip()
        for line in (ROOT / ".ci" / "run").read_text().splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    assert lines.index("make lint") < lines.index("make test")
    make = (ROOT / "Makefile").read_text()
    assert "ruff check" in make and "ruff format --check" in make


@pytest.mark.skipif(shutil.which("bash") is None, reason="no bash")
def test_installed_package_check_parses_and_runs_after_the_tests():
    # .ci/installed builds the wheel into a fresh venv and runs the CLI from elsewhere.
    res = subprocess.run(
        ["bash", "-n", str(ROOT / ".ci" / "installed")], capture_output=True, text=True
    )
    assert res.returncode == 0, res.stderr
    lines = [
        line.strip()
        for line in (ROOT / ".ci" / "run").read_text().splitlines()
        if line.strip() and not line.lstrip().startswith("#")
    ]
    assert lines.index("make test") < lines.index("bash .ci/installed")
    text = (ROOT / ".ci" / "installed").read_text()
    for command in ("pip wheel", 'teamloc" demo', "simulate pillars", "experiment run"):
        assert command in text, command
