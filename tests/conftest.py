"""What every test shares: the environment of a test run, the tiers, the grouping of tests on the parallel
workers, and the shared solves.

Tiers: a plain ``pytest`` runs the fast tier (the tests not marked ``slow``: a few minutes); ``pytest --slow``
runs the slow tier too (what CI and the README's test command run). ``GAITOPT_SLOW=1`` does the same as
``--slow``. The tests marked ``full`` (the solves of the dynamic gaits at their files' own resolution with
the exact Hessian: 5 to 20 minutes each, two hours in all) run only with ``--full`` or
``GAITOPT_FULL_PROBLEMS=1`` (which also solves the sequence and the free program in their files' own form);
``benchmarks/problems.py`` reports the same plans.

Workers (``-n 2``, ``--dist loadgroup`` from pyproject's addopts): the tests of one ``xdist_group`` run on one
worker, so that what they share (a module-scoped fixture, a solve) is computed once. A test without a group of
its own is in its module's (as ``--dist loadfile`` would run it); the per-problem checks of
tests/test_solve.py have one group per problem, and the modules that share test_solve.py's tripod solve
(``solved``) are in that problem's group.

Environment: the tests run with ``MPLBACKEND=Agg``, their own cache of compiled units (one folder for the whole
run, shared by the xdist workers: ``GAITOPT_CACHE``, unless set) and ``GAITOPT_COMPILE=off`` unless set (every
unit interpreted, so no test waits for or competes with a compiler; the tests of the cache choose their own
policy). The checkout's ``src`` comes first on ``sys.path`` (pyproject's ``pythonpath``) and on the
``PYTHONPATH`` of every subprocess a test starts, whatever gaitopt the environment has installed.

``GAITOPT_TEST_ERRORS=path`` appends the worst relative error of every named :func:`reference.check` of a
module to ``path`` (one JSON line a module).
"""
from __future__ import annotations

import json
import os
import sys
import tempfile
from pathlib import Path

import pytest
from hypothesis import settings as hypothesis_settings

ROOT = Path(__file__).resolve().parents[1]
SRC = ROOT / "src"

# the property-based tests draw their examples from a fixed seed: a run is reproducible, and CI does not pass or
# fail by the draw (HYPOTHESIS_PROFILE=random draws afresh, to search for new failing examples)
hypothesis_settings.register_profile("fixed", derandomize=True)
hypothesis_settings.register_profile("random", derandomize=False)
hypothesis_settings.load_profile(os.environ.get("HYPOTHESIS_PROFILE", "fixed"))

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("GAITOPT_COMPILE", "off")
os.environ.setdefault("GAITOPT_CACHE", str(Path(tempfile.gettempdir()) / f"gaitopt-test-cache-{os.getuid()}"))
os.environ["PYTHONPATH"] = os.pathsep.join([str(SRC)] + [p for p in os.environ.get("PYTHONPATH", "").split(os.pathsep)
                                                         if p and Path(p).resolve() != SRC])


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False,
                     help="run the slow tier too (the solves of the shipped problems, studies)")
    parser.addoption("--full", action="store_true", default=False,
                     help="run every tier: the slow one and the dynamic gaits' full solves (GAITOPT_FULL_PROBLEMS=1)")


def pytest_configure(config):
    if config.getoption("--full"):
        os.environ["GAITOPT_FULL_PROBLEMS"] = "1"


def _full(config) -> bool:
    return bool(config.getoption("--full")) or os.environ.get("GAITOPT_FULL_PROBLEMS") == "1"


def pytest_collection_modifyitems(config, items):
    for item in items:  # a test of no group of its own is in its module's: its module-scoped fixtures run once
        if item.get_closest_marker("xdist_group") is None:
            item.add_marker(pytest.mark.xdist_group(item.module.__name__))
    full = _full(config)
    slow = full or config.getoption("--slow") or os.environ.get("GAITOPT_SLOW") == "1"
    skip_slow = pytest.mark.skip(reason="slow tier: run with --slow (or GAITOPT_SLOW=1)")
    skip_full = pytest.mark.skip(reason="a dynamic gait's full solve: run with --full (or GAITOPT_FULL_PROBLEMS=1)")
    for item in items:
        if "full" in item.keywords and not full:
            item.add_marker(skip_full)
        elif "slow" in item.keywords and not slow:
            item.add_marker(skip_slow)


@pytest.fixture(scope="module", autouse=True)
def _worst_errors(request):
    """The module's worst errors of :func:`reference.check` to ``GAITOPT_TEST_ERRORS`` (JSON lines)."""
    ref = sys.modules.get("reference")
    if ref is not None:
        ref.WORST.clear()
    yield
    ref = sys.modules.get("reference")
    path = os.environ.get("GAITOPT_TEST_ERRORS")
    if ref is not None and ref.WORST and path:
        with open(path, "a") as fh:
            fh.write(json.dumps({"module": request.module.__name__, "worst": dict(ref.WORST)}) + "\n")
    if ref is not None:
        ref.WORST.clear()


@pytest.fixture(scope="session")
def solved():
    """``solved(problem_file, *overrides) -> Solution``: the solve of a problem file with ``--set`` overrides,
    done once per worker and shared by every test that asks for the same one (tests that share a solve put
    themselves in one ``xdist_group``, so that it is done once in the whole run). A Result is read-only; a test
    that wants another plan builds it (``dataclasses.replace``) instead of changing a shared one."""
    from gaitopt.optimize.problem import load_problem
    from gaitopt.optimize.solver import solve

    done = {}

    def get(path, *overrides):
        key = (str(Path(path).resolve()), tuple(overrides))
        if key not in done:
            done[key] = solve(load_problem(path, list(overrides)))
        return done[key]

    return get
