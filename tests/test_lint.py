"""The lint of the code base: ruff (pyflakes, bugbear, complexity and statement-count rules, as pyproject.toml
selects them) on src, tests, benchmarks and examples, and mypy on the packages pyproject.toml names."""
from __future__ import annotations

import importlib.util
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _run(module: str, *args: str) -> subprocess.CompletedProcess:
    if importlib.util.find_spec(module) is None:
        pytest.skip(f"{module} is not installed (it is in the test extra: pip install -e '.[test]')")
    return subprocess.run([sys.executable, "-m", module, *args], cwd=ROOT, capture_output=True, text=True)


def test_ruff():
    out = _run("ruff", "check", "--no-cache", "src", "tests", "benchmarks", "examples")
    assert out.returncode == 0, f"ruff check failed:\n{out.stdout}{out.stderr}"


def test_mypy():
    out = _run("mypy", "--no-incremental", "--cache-dir", "/dev/null")  # the files and options: pyproject.toml
    assert out.returncode == 0, f"mypy failed:\n{out.stdout}{out.stderr}"
