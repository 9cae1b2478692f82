"""The per-problem checks of tests/test_solve.py (solve, Pinocchio re-evaluation node by node, the nominal
program, files, export) on the problems that module leaves to this one: the shipped problems are shared
between two test files so that the parallel suite's two workers solve them side by side."""
from __future__ import annotations

import inspect

import pytest


import test_solve as ts

OTHERS = [p for p in ts.PROBLEMS if p not in ts.MINE]


@pytest.fixture(scope="module", params=OTHERS, ids=[p.stem for p in OTHERS])
def case(request):
    return ts.solved_case(request.param)


nominal = ts.nominal  # the nominal program of this module's case

# every test of test_solve.py that takes a solved problem (directly or through its nominal program)
for _name, _f in vars(ts).items():
    if _name.startswith("test_") and callable(_f):
        _args = inspect.signature(_f).parameters
        if "case" in _args or "nominal" in _args:
            globals()[_name] = _f


def test_the_problems_are_shared():
    assert OTHERS and ts.MINE and sorted(OTHERS + ts.MINE) == ts.PROBLEMS
