"""The compiled units and their disk cache: compiled and interpreted functions agree, entries are keyed by what
shapes a unit (reused when only numbers change, rebuilt when the structure does), a broken entry is rebuilt with
a notice, and processes filling the cache at once all succeed."""
from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from gaitopt.mechanics import codegen
from gaitopt.optimize import units
from gaitopt.optimize.assemble import assemble
from gaitopt.optimize.blocks.shooting import ContinuitySpec
from gaitopt.optimize.problem import load_problem

TRIPOD = Path(__file__).resolve().parents[1] / "problems" / "hexapod_tripod.toml"
SMALL = ["solver.nodes_per_phase=1", "solver.sub_instants=1"]
needs_cc = pytest.mark.skipif(not codegen.compiler_available(), reason="no C compiler")


@pytest.fixture
def cache(tmp_path, monkeypatch):
    monkeypatch.setenv("GAITOPT_CACHE", str(tmp_path / "cache"))
    units.clear_memory()
    yield tmp_path / "cache"
    units.clear_memory()


def _keys(overrides):
    p = load_problem(TRIPOD, SMALL + overrides)
    nlp = assemble(p.machine, p.settings, p.grid)
    return {units.unit_for(b.spec).key for b in nlp.blocks}


def test_unit_keys_follow_the_structure_not_the_numbers():
    """The cache entries a problem uses are its units' keys: equal for other speeds, bounds and weights, different
    for another mass or other stance sets."""
    base = _keys([])
    assert _keys(["gait.speed=0.12", "constraints.mu=0.4", "constraints.attitude=0.1", "cost.regularization=0.01",
                  "gait.cycle_time=1.2"]) == base
    assert _keys(["gait.pattern=wave"]) != base  # other stance sets
    p = load_problem(TRIPOD, SMALL)
    import dataclasses

    from gaitopt.machine.model import Inertial

    body = dataclasses.replace(p.machine.body, inertial=Inertial(p.machine.body.inertial.mass + 1.0,
                                                                 p.machine.body.inertial.com,
                                                                 p.machine.body.inertial.inertia))
    m2 = dataclasses.replace(p.machine, body=body)
    nlp2 = assemble(m2, p.settings, p.grid)
    assert {units.unit_for(b.spec).key for b in nlp2.blocks} - base  # the point units of another mass


def _ast_closure(root: Path, modules) -> set:
    """The reference for ``units.source_closure``: the package's modules that ``modules`` import, directly or
    not, from Python's own parse of each file (relative paths)."""
    import ast

    def file_of(name):
        rel = root.joinpath(*name.split(".")[1:])
        return next((p for p in (rel.with_suffix(".py"), rel / "__init__.py") if p.is_file()), None)

    seen, todo = set(), list(modules)
    while todo:
        name = todo.pop()
        path = file_of(name)
        if name in seen or path is None:
            continue
        seen.add(name)
        todo += [".".join(name.split(".")[:i]) for i in range(2, len(name.split(".")))]
        here = name if path.name == "__init__.py" else name.rsplit(".", 1)[0]
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Import):
                todo += [a.name for a in node.names if a.name.split(".")[0] == "gaitopt"]
            elif isinstance(node, ast.ImportFrom):
                base = node.module or ""
                if node.level:
                    base = ".".join(here.split(".")[:len(here.split(".")) - node.level + 1] + [base] * bool(base))
                if base.split(".")[0] == "gaitopt":
                    todo += [base] + [f"{base}.{a.name}" for a in node.names]
    return {file_of(n).relative_to(root).as_posix() for n in seen if file_of(n) is not None}


def test_unit_keys_follow_the_source_the_units_are_generated_from(tmp_path):
    """A unit's key hashes the modules its functions are generated from (its spec's module, units.py and what
    they import, read from the files), so an edit of the results, the solver or the command line keeps the
    cache; an import added to one of them brings the imported module in."""
    import shutil

    src = Path(units.__file__).resolve().parents[1]
    root = tmp_path / "gaitopt"
    shutil.copytree(src, root, ignore=shutil.ignore_patterns("__pycache__"))
    start = (units.__name__, ContinuitySpec.__module__)

    def closure():
        return {Path(f).relative_to(root).as_posix() for f in units.source_closure(str(root), start)}

    before = closure()
    assert before == _ast_closure(root, start)  # the text scan finds what Python's parser does
    for top in ("gaitopt.cli.core", "gaitopt.optimize.solver", "gaitopt.sweeps.engine", "gaitopt.simulate.replay"):
        found = {Path(f).relative_to(root).as_posix() for f in units.source_closure(str(root), (top,))}
        assert found == _ast_closure(root, (top,)), top
    assert {"optimize/units.py", "optimize/blocks/shooting.py", "optimize/blocks/point.py", "mechanics/dynamics.py",
            "mechanics/distribution.py", "machine/model.py", "gait/program.py", "conventions.py"} <= before
    assert not {f for f in before if f.split("/")[0] in ("results", "sweeps", "cli", "simulate")}, before
    assert not {"optimize/solver.py", "optimize/problem.py", "version.py", "__init__.py"} & before
    module = ContinuitySpec.__module__

    def key():
        units._SOURCE.clear()  # the hashes are kept per process: read the files again
        return units._source_hash(module, str(root))

    assert key() == units._source_hash(module)  # the copy's files hash as the package's own
    for path in (root / "results" / "report.py", root / "optimize" / "solver.py", root / "cli" / "__init__.py"):
        path.write_text(path.read_text() + "\n# an edit\n")
    assert key() == units._source_hash(module)
    dynamics = root / "mechanics" / "dynamics.py"
    dynamics.write_text(dynamics.read_text() + "\n\ndef _late():\n    from ..results import report  # noqa\n")
    assert closure() - before >= {"results/report.py", "results/__init__.py"}
    assert key() != units._source_hash(module)
    units._SOURCE.clear()


def _random_args(f, rng):
    return [rng.normal(0.0, 1.0, f.nnz_in(i)) for i in range(f.n_in())]


@needs_cc
@pytest.mark.compiled
def test_compiled_equals_interpreted(cache):
    """Every function of a unit, compiled from the cache and interpreted, at random arguments."""
    rng = np.random.default_rng(1)
    spec = ContinuitySpec(linear=True)
    u = units.Unit(spec)
    for fn in units.FUNCTIONS:
        interp = u.function(fn, policy="off")
        u._fn.pop(fn)
        comp = u.function(fn, policy="wait")
        assert u.compiled[fn] and "External" in repr(comp)
        args = _random_args(interp, rng)
        for a, b in zip(interp(*args) if interp.n_out() > 1 else [interp(*args)],
                        comp(*args) if comp.n_out() > 1 else [comp(*args)]):
            assert np.allclose(np.asarray(a), np.asarray(b), rtol=1e-14, atol=1e-14)
    info = codegen.cache_info()
    assert info["entries"] == len(units.FUNCTIONS) and info["bytes"] > 0 and info["folder"] == str(cache)
    # a second process (a new Unit) loads them: nothing is compiled again
    v = units.Unit(spec)
    for fn in units.FUNCTIONS:
        v.function(fn, policy="wait")
    assert all(what == "loaded" for _, what in v.events) and len(v.events) == len(units.FUNCTIONS)


@needs_cc
@pytest.mark.compiled
def test_a_broken_entry_is_rebuilt_with_a_notice(cache):
    spec = ContinuitySpec(linear=False)
    # compile in another process, so that this one never maps the file it then breaks
    code = ("from gaitopt.optimize.units import Unit; from gaitopt.optimize.blocks.shooting import ContinuitySpec; "
            "Unit(ContinuitySpec(linear=False)).function('val', policy='wait')")
    subprocess.run([sys.executable, "-c", code], check=True, env=os.environ.copy())
    so = next(p for p in cache.glob("*_val-*.so"))
    so.write_bytes(so.read_bytes()[:1000])  # truncated
    u = units.Unit(spec)
    f = u.function("val", policy="wait")
    notices = [w for _, w in u.events if w.startswith("notice:")]
    assert len(notices) == 1 and "unusable" in notices[0] and so.name in notices[0], u.events
    assert u.compiled["val"] and np.isfinite(np.asarray(f(np.zeros(30), np.ones(1))[1])).all()
    # a foreign entry (another function's file under this name) is refused the same way
    manifest = so.with_suffix(".json")
    info = json.loads(manifest.read_text())
    info["signature"]["name"] = "someone_else"
    manifest.write_text(json.dumps(info))
    loaded, notice = codegen.load_cached(u._name("val"))
    assert loaded is None and "unusable" in notice


@needs_cc
@pytest.mark.compiled
def test_two_processes_filling_the_cache_at_once(cache):
    code = ("import sys; from gaitopt.optimize.units import Unit; from gaitopt.optimize.blocks.shooting import "
            "ContinuitySpec; u = Unit(ContinuitySpec(linear=True)); "
            "[u.function(fn, policy='wait') for fn in ('val', 'der', 'hess')]; print(u.events)")
    procs = [subprocess.Popen([sys.executable, "-c", code], env=os.environ.copy(), stdout=subprocess.PIPE, text=True)
             for _ in range(2)]
    outs = [p.communicate(timeout=600)[0] for p in procs]
    assert [p.returncode for p in procs] == [0, 0], outs
    assert codegen.cache_info()["entries"] == 3
    u = units.Unit(ContinuitySpec(linear=True))
    for fn in ("val", "der", "hess"):
        u.function(fn, policy="wait")
    assert all(what == "loaded" for _, what in u.events), u.events


@needs_cc
@pytest.mark.compiled
def test_background_compilation_serves_the_next_run(cache):
    """A miss in the default policy runs interpreted and queues the compilation; the worker fills the cache."""
    import time

    u = units.Unit(ContinuitySpec(linear=False))
    f = u.function("der", policy="background")
    assert not u.compiled["der"] and ("der", "compiling in the background") in u.events and "SX" in repr(f)
    deadline = time.time() + 300
    while time.time() < deadline and (codegen.cache_info()["pending"] or not codegen.cache_info()["entries"]):
        time.sleep(0.5)
    v = units.Unit(ContinuitySpec(linear=False))
    v.function("der", policy="background")
    assert v.compiled["der"] and v.events == [("der", "loaded")]


def test_cache_command(cache):
    from gaitopt.cli import main

    assert main(["cache", "info"]) == 0
    assert main(["cache", "clear"]) == 0
    assert codegen.cache_info()["entries"] == 0


def test_policy_is_checked(monkeypatch):
    monkeypatch.setenv("GAITOPT_COMPILE", "sometimes")
    from gaitopt.errors import GaitoptError

    with pytest.raises(GaitoptError, match="GAITOPT_COMPILE"):
        units.compile_policy()


PROBLEMS = sorted((Path(__file__).resolve().parents[1] / "problems").glob("*.toml"))


@needs_cc
@pytest.mark.full
@pytest.mark.compiled
@pytest.mark.parametrize("path", PROBLEMS, ids=lambda p: p.stem)
def test_compiled_and_interpreted_units_reach_the_same_optimum(path, monkeypatch):
    """Every shipped problem at its file's resolution (one round, no refinement): the units compiled (the tests'
    shared cache, filled first) and interpreted take the same IPOPT iterations to the same optimum, to 1e-8."""
    from gaitopt.optimize.solver import Solver

    runs = {}
    for policy in ("off", "wait"):
        monkeypatch.setenv("GAITOPT_COMPILE", policy)
        units.clear_memory()
        solver = Solver(load_problem(path, ["solver.refinements=0"]))
        sol = solver.solve()
        compiled = sum(u.compiled[fn] for u in solver.units.values() for fn in u.compiled)
        runs[policy] = (sol.status, sol.iterations, sol.integral, compiled)
    units.clear_memory()
    (st_i, it_i, J_i, n_i), (st_c, it_c, J_c, n_c) = runs["off"], runs["wait"]
    assert n_i == 0 and n_c > 0  # the second run's units are compiled C (those small enough to compile)
    assert (st_c, it_c) == (st_i, it_i)
    assert J_c == pytest.approx(J_i, rel=1e-8)
