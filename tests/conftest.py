"""What every test shares: the environment of a test run, the tiers, and the shared checks.

Tiers: a plain ``pytest`` runs the fast tier (the tests not marked ``slow``: minutes); ``pytest --slow``
runs every test (what CI and the README's test command run). ``GAITOPT_SLOW=1`` does the same as ``--slow``.

Environment: the tests run with ``MPLBACKEND=Agg``, their own cache of compiled units (one folder for the whole
run, shared by the xdist workers: ``GAITOPT_CACHE``, unless set) and ``GAITOPT_COMPILE=off`` unless set (every
unit interpreted, so no test waits for or competes with a compiler; the tests of the cache choose their own
policy).
"""
from __future__ import annotations

import os
import tempfile
from pathlib import Path

import pytest

os.environ.setdefault("MPLBACKEND", "Agg")
os.environ.setdefault("GAITOPT_COMPILE", "off")
os.environ.setdefault("GAITOPT_CACHE", str(Path(tempfile.gettempdir()) / f"gaitopt-test-cache-{os.getuid()}"))


def pytest_addoption(parser):
    parser.addoption("--slow", action="store_true", default=False,
                     help="run the slow tier too (the solves of every shipped problem, studies)")


def pytest_collection_modifyitems(config, items):
    if config.getoption("--slow") or os.environ.get("GAITOPT_SLOW") == "1":
        return
    skip = pytest.mark.skip(reason="slow tier: run with --slow (or GAITOPT_SLOW=1)")
    for item in items:
        if "slow" in item.keywords:
            item.add_marker(skip)
