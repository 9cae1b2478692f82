"""Bad and odd inputs: validated numbers, bounded sizes, finite results, result folders that stay in place
and survive a crash, URDF errors in URDF terms, regular files only, interrupts and output paths."""
from __future__ import annotations

import json
import math
import os
import re
import signal
import subprocess
import sys
import textwrap
import threading
import time
from pathlib import Path

import numpy as np
import pytest

from gaitopt import cli
import gaitopt.cli.core as core
from gaitopt.errors import GaitoptError, ProblemFileError, SweepError, URDFError
from gaitopt.machine import generators as machines
from gaitopt.machine import load_machine, load_urdf, load_urdf_string, dump_machine_toml
from gaitopt.machine.urdf_writer import machine_to_urdf
from gaitopt.optimize import problem as problem_mod
from gaitopt.optimize.keys import KEYS, MAX_NODES, MAX_SWEEP_POINTS, key_reference
from gaitopt.optimize.problem import TABLES, load_problem
from gaitopt.results import files
from gaitopt.results.result import load_result
from gaitopt.sweeps.spec import make_points, parse_spec, parse_vary

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"
GAITOPT = [sys.executable, "-c", "import sys; from gaitopt.cli import main; sys.exit(main())"]


def one_line(err: str) -> str:
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaitopt: error: ") and "Traceback" not in err, repr(err)
    return lines[0]


@pytest.fixture(scope="module")
def nominal():
    from gaitopt.optimize.solver import analyze

    return analyze(load_problem(PROBLEM)).result


# --------------------------------------------------------------------------- 1. one validation layer

def test_key_table_covers_every_key_with_unit_range_default_description():
    from gaitopt.optimize.keys import MACHINE_KEYS

    dotted = {k for k, v in TABLES.items() if v is None} | {f"{t}.{k}" for t, ks in TABLES.items() if ks
                                                             for k in ks}
    assert dotted | set(MACHINE_KEYS) == set(KEYS) and not dotted & set(MACHINE_KEYS)
    assert MACHINE_KEYS and all(k.startswith("machine.") for k in MACHINE_KEYS)
    for key, entry in KEYS.items():
        assert entry.description and entry.kind
        if set(entry.kinds()) & {"int", "float"}:
            assert entry.range_text(), key
    for table, defaults in problem_mod.DEFAULTS.items():
        for k, v in defaults.items():
            assert KEYS[f"{table}.{k}"].default == v, (table, k)
    rows = {r[0]: r for r in key_reference()}
    assert rows["gait.cycle_time"][2:4] == ("s", "[0.01, 60]")
    assert rows["solver.nodes_per_phase"][3] == "[1, 200]" and rows["gait.n_cycles"][3] == "[1, 50]"


def test_tables_defaults_settings_and_domains_come_from_the_key_table():
    """TABLES, DEFAULTS, the Settings defaults and the domain tuples are what KEYS says, declared once."""
    import dataclasses

    from gaitopt.gait.phases import PATTERNS
    from gaitopt.gait.schedule import NODE_SPACINGS
    from gaitopt.gait.startstop import BOUNDARIES
    from gaitopt.gait.terrain import TERRAIN_KINDS
    from gaitopt.optimize import assemble, evaluator, keys, settings, solver

    tables = {}
    for k in KEYS.values():  # the tables in KEYS order, top-level keys without one
        if "." not in k.name:
            tables[k.name] = None
        elif k.name.split(".", 1)[0] in KEYS:  # the keys inside a top-level key: machine.payload.mass, ...
            continue
        else:
            t, f = k.name.split(".", 1)
            tables[t] = tables.get(t, ()) + (f,)
    assert TABLES == tables and list(TABLES) == list(tables)
    assert problem_mod.TABLES is keys.TABLES and problem_mod.DEFAULTS is keys.DEFAULTS
    assert set(problem_mod.DEFAULTS) == set(keys.FILLED_TABLES) == {"constraints", "cost", "solver"}
    for table in keys.FILLED_TABLES:
        want = {f: KEYS[f"{table}.{f}"].default for f in TABLES[table] if KEYS[f"{table}.{f}"].default is not None}
        assert problem_mod.DEFAULTS[table] == want, table
    fields = {f.name: f.default for f in dataclasses.fields(settings.Settings)}
    assert set(fields) - set(settings.FIELD_KEYS) == {"weights", "height_bounds", "refine_points", "body_weights",
                                                      "condition_band", "freedom", "backoff"}
    for name, key in settings.FIELD_KEYS.items():
        assert fields[name] == KEYS[key].default, (name, key)
    assert fields["attitude_bound"] == KEYS["constraints.attitude"].default == 0.15
    assert fields["body_weights"] == tuple(KEYS[k].default for k in settings.BODY_WEIGHT_KEYS)
    assert fields["condition_band"] == 0.5 * KEYS["solver.dense_tol"].default
    # each domain declared once: the optimiser's as their keys' choices, the gait layer's in gait/
    assert keys.FORMULATIONS is KEYS["solver.formulation"].choices is assemble.FORMULATIONS
    assert keys.BODY_ACCELERATIONS is KEYS["solver.body_acceleration"].choices is assemble.BODY_ACCELERATIONS
    assert keys.HESSIANS is KEYS["solver.hessian"].choices is evaluator.HESSIANS is solver.HESSIANS
    assert KEYS["terrain.type"].choices is TERRAIN_KINDS and KEYS["solver.node_spacing"].choices is NODE_SPACINGS
    assert KEYS["gait.start"].choices is BOUNDARIES and KEYS["gait.stop"].choices is BOUNDARIES
    assert not hasattr(settings, "FORMULATIONS") and not hasattr(settings, "BODY_ACCELERATIONS")
    # hand-written documentation texts name every allowed value
    for k in KEYS.values():
        for c in k.choices:
            assert f'`"{c}"`' in k.allowed_cell(), (k.name, c)
    assert all(f'`"{p}"`' in KEYS["gait.pattern"].allowed_cell() for p in PATTERNS)
    assert "solver.expand" not in KEYS
    assert "tilt" in KEYS["constraints.attitude"].description and "roll" not in KEYS["constraints.attitude"].meaning


# --------------------------------------------------------------------------- structural keys

def _raw(path=PROBLEM):
    import tomllib

    return tomllib.loads(Path(path).read_text())


def _variant(base: dict, set_=None, drop=(), file=PROBLEM):
    """A problem from ``base`` (raw tables) with dotted keys set and dropped (assembled only, never solved)."""
    import copy

    from gaitopt.optimize.problem import problem_from_dict

    raw = copy.deepcopy(base)
    for key in drop:
        t, k = key.split(".", 1)
        raw[t].pop(k)
    for key, value in (set_ or {}).items():
        node = raw
        *parents, last = key.split(".")
        for p in parents:
            node = node.setdefault(p, {})
        node[last] = copy.deepcopy(value)
    return problem_from_dict(raw, file, raw.get("name"))


SMALL = {"solver.nodes_per_phase": 1}
#: A structural key -> (the base's changes, the variant's changes, keys the variant drops): two valid problems
#: that differ in that key only (the machine and the segments: see _structural_pair).
STRUCTURAL_CASES = {
    "machine": ({}, None, ()),
    "gait.pattern": ({}, {"gait.pattern": "ripple"}, ()),
    **{k: ({"machine": {"file": str(PROBLEM.parent / "machines" / "hexapod.toml")}, **base}, var, ()) for k, base, var in (
        ("machine.payload.mass", {}, {"machine.payload.mass": 0.5}),
        ("machine.payload.position", {"machine.payload.mass": 0.5}, {"machine.payload.position": [0.0, 0.0, 0.02]}),
        ("machine.payload.inertia", {"machine.payload.mass": 0.5},
         {"machine.payload.inertia": [1e-3, 0.0, 0.0, 1e-3, 0.0, 1e-3]}),
        ("machine.scale.coxa", {}, {"machine.scale.coxa": 1.1}),
        ("machine.scale.femur", {}, {"machine.scale.femur": 1.1}),
        ("machine.scale.tibia", {}, {"machine.scale.tibia": 0.95}),
        ("machine.hip_scale", {}, {"machine.hip_scale": [1.1, 1.0]}),
        ("machine.effort_scale", {}, {"machine.effort_scale": 1.5}),
        ("machine.velocity_scale", {}, {"machine.velocity_scale": 1.5}))},
    "gait.duty_factor": ({}, {"gait.duty_factor": 0.6}, ()),
    "gait.offsets": ({}, {"gait.duty_factor": 0.5, "gait.offsets": {"RF": 0.0, "LM": 0.0, "RH": 0.0, "LF": 0.5,
                                                                    "RM": 0.5, "LH": 0.25}}, ("gait.pattern",)),
    "gait.phases": ({}, {"gait.phases": [{"stance": ["RF", "LM", "RH"], "duration": 0.45},
                                         {"stance": ["RF", "LM", "RH", "LF", "RM", "LH"], "duration": 0.1},
                                         {"stance": ["LF", "RM", "LH"], "duration": 0.45}]}, ("gait.pattern",)),
    "gait.n_cycles": ({}, {"gait.n_cycles": 2}, ()),
    "gait.start": ({"gait.start": "free", "gait.stop": "free"}, {"gait.start": "rest"}, ()),
    "gait.stop": ({"gait.start": "free", "gait.stop": "free"}, {"gait.stop": "rest"}, ()),
    "gait.segments": ({}, None, ()),
    "gait.foothold_box": ({}, {"gait.foothold_box": [0.01, 0.01]}, ()),
    "gait.phase_durations": ({}, {"gait.phase_durations": [0.9, 1.1]}, ()),
    "constraints.effort_limits": ({}, {"constraints.effort_limits": False}, ()),
    "cost.force_rate": ({"solver.nodes_per_phase": 2}, {"cost.force_rate": 0.1}, ()),  # pairs of nodes in a phase
    "cost.legs": ({}, {"cost.legs": "all"}, ()),
    "solver.underactuated": ({"gait.pattern": "fast_tripod", "gait.duty_factor": 0.4, "gait.cycle_time": 0.5,
                              "gait.step_height": 0.01}, {"solver.underactuated": "band"}, ()),  # flights
    "constraints.velocity_limits": ({}, {"constraints.velocity_limits": False}, ()),
    "solver.formulation": ({}, {"solver.formulation": "full"}, ()),
    "solver.nodes_per_phase": ({}, {"solver.nodes_per_phase": 2}, ()),
    "solver.sub_instants": ({}, {"solver.sub_instants": 0}, ()),
    "solver.body_acceleration": ({}, {"solver.body_acceleration": "linear"}, ()),
    "solver.hessian": ({}, {"solver.hessian": "limited-memory"}, ()),
    "solver.max_iter": ({}, {"solver.max_iter": 100}, ()),
    "solver.tol": ({}, {"solver.tol": 1e-5}, ()),
    "solver.print_level": ({}, {"solver.print_level": 1}, ()),
}
#: Structural keys that are baked into the IPOPT instance, not the NLP (equal NLP signatures).
IPOPT_KEYS = ("solver.hessian", "solver.max_iter", "solver.tol", "solver.print_level")


def _structural_pair(key):
    """``(base, variant)``: small problems that differ in structural ``key`` only (:data:`STRUCTURAL_CASES`)."""
    import tomllib

    base_set, var_set, drop = STRUCTURAL_CASES[key]
    file = PROBLEM
    raw = _raw(file)
    if key == "machine":  # the hexapod inline, 10 % heavier
        machine = tomllib.loads((PROBLEM.parent / raw["machine"]).read_text())["machine"]
        machine["body"]["mass"] *= 1.1
        var_set = {"machine": machine}
    elif key == "gait.segments":  # the shipped sequence, its first segment one cycle longer
        file = ROOT / "problems" / "hexapod_sequence.toml"
        raw = _raw(file)
        segments = [dict(sg) for sg in raw["gait"]["segments"]]
        segments[0]["cycles"] += 1
        var_set = {"gait.segments": segments}
    base = _variant(raw, {**SMALL, **base_set}, file=file)
    return base, _variant(raw, {**SMALL, **base_set, **var_set}, drop, file=file)


def test_every_structural_key_changes_the_structure_key():
    """Each key marked structural, changed alone, changes Problem.structure_key(); and it is structural indeed:
    the assembled NLP differs (or, for IPOPT's options and the Hessian, the IPOPT instance)."""
    from gaitopt.optimize.assemble import assemble
    from gaitopt.optimize.keys import STRUCTURAL, structural_keys

    assert set(STRUCTURAL_CASES) == set(STRUCTURAL) == set(structural_keys())
    for key in STRUCTURAL:
        base, variant = _structural_pair(key)
        if key != "machine":
            assert base.value(key) != variant.value(key), key
        assert base.structure_key() != variant.structure_key(), key
        same_nlp = assemble(base.machine, base.settings, base.grid).signature() == \
            assemble(variant.machine, variant.settings, variant.grid).signature()
        assert same_nlp == (key in IPOPT_KEYS), key
    import dataclasses

    base = _variant(_raw(), SMALL)
    refined = dataclasses.replace(base, settings=dataclasses.replace(base.settings, refine_points=((0, 0.1),)))
    assert refined.structure_key() != base.structure_key()  # the refinement points are part of it too


@pytest.fixture(scope="module")
def tripod_solver():
    """The solver of problems/hexapod_tripod.toml at one node per phase (built, never run)."""
    from gaitopt.optimize.solver import Solver

    return Solver(_variant(_raw(), SMALL))


def _non_structural_cases(base):
    feet = np.asarray(base.program.params.nominal_feet, float).tolist()
    h = base.program.body_height
    step = {"terrain.type": "step", "terrain.edge": 100.0, "terrain.rise": 0.05}  # far away: repeats every cycle
    hmap = {"terrain.type": "heightmap", "terrain.origin": [-2.0, -2.0], "terrain.spacing": [1.0, 1.0],
            "terrain.heights": [[0.0] * 4] * 4}  # flat where the feet go (-1 < x, y < 1)
    return {
        "name": ({"name": "other"}, ()),
        "description": ({"description": "another"}, ()),
        "gait.cycle_time": ({"gait.cycle_time": 1.2}, ()),
        "gait.speed": ({"gait.speed": 0.08}, ()),
        "gait.step_length": ({"gait.step_length": 0.08}, ("gait.speed",)),
        "gait.step_height": ({"gait.step_height": 0.04}, ()),
        "gait.body_height": ({"gait.body_height": h + 0.005}, ()),
        "gait.nominal_q": ({"gait.nominal_q": [0.0, 0.32, -1.9]}, ()),
        "gait.nominal_feet": ({"gait.nominal_feet": feet}, ()),
        "gait.forward": ({"gait.forward": [1.0, 0.05, 0.0]}, ()),
        "gait.yaw_rate": ({"gait.yaw_rate": 0.1}, ()),
        "gait.turn_radius": ({"gait.turn_radius": 2.0}, ()),
        "terrain.type": ({"terrain.type": "slope", "terrain.angle": 0.05}, ()),
        "terrain.angle": ({"terrain.type": "slope", "terrain.angle": 0.08}, ()),
        "terrain.direction": ({"terrain.type": "slope", "terrain.angle": 0.05, "terrain.direction": [0.0, 1.0, 0.0]},
                              ()),
        "terrain.edge": ({**step, "terrain.edge": 90.0}, ()),
        "terrain.rise": ({**step, "terrain.rise": 0.04}, ()),
        "terrain.edge_margin": ({**step, "terrain.edge_margin": 0.02}, ()),
        "terrain.origin": ({**hmap, "terrain.origin": [-2.5, -2.0]}, ()),
        "terrain.spacing": ({**hmap, "terrain.spacing": [1.5, 1.0]}, ()),
        "terrain.heights": ({**hmap, "terrain.heights": [[0.01] + [0.0] * 3] + [[0.0] * 4] * 3}, ()),  # x = y = -2
        "constraints.mu": ({"constraints.mu": 0.5}, ()),
        "constraints.joint_margin": ({"constraints.joint_margin": 0.03}, ()),
        "constraints.leg_conditioning": ({"constraints.leg_conditioning": 0.15}, ()),
        "constraints.min_normal_force": ({"constraints.min_normal_force": 1.5}, ()),
        "constraints.body_height": ({"constraints.body_height": [h - 0.03, h + 0.03]}, ()),
        "constraints.height_margin": ({"constraints.height_margin": 0.03}, ()),
        "constraints.attitude": ({"constraints.attitude": 0.2}, ()),
        "cost.weights": ({"cost.weights": "uniform"}, ()),
        "cost.angular_velocity": ({"cost.angular_velocity": 0.1}, ()),
        "cost.linear_acceleration": ({"cost.linear_acceleration": 0.1}, ()),
        "cost.angular_acceleration": ({"cost.angular_acceleration": 0.1}, ()),
        "cost.heading": ({"cost.heading": 0.1}, ()),
        "cost.regularization": ({"cost.regularization": 0.01}, ()),
        "solver.dense_samples": ({"solver.dense_samples": 5}, ()),
        "solver.dense_tol": ({"solver.dense_tol": 0.02}, ()),
        "solver.refinements": ({"solver.refinements": 1}, ()),
        "solver.node_spacing": ({"solver.node_spacing": "cosine"}, ()),
    }


def test_non_structural_keys_keep_the_solver_compatible(tripod_solver):
    """Changing a key that is not structural keeps the structure key and the built solver (assembled only)."""
    from gaitopt.optimize.keys import STRUCTURAL

    base = tripod_solver.problem
    cases = _non_structural_cases(base)
    assert set(cases) == set(KEYS) - set(STRUCTURAL)
    for key, (set_, drop) in cases.items():
        variant = _variant(_raw(), {**SMALL, **set_}, drop)
        assert variant.value(key) != base.value(key), key
        assert variant.structure_key() == base.structure_key(), key
        assert tripod_solver.compatible(variant), key


@pytest.mark.parametrize("key, value", [("constraints.effort_limits", False), ("solver.sub_instants", 0),
                                        ("solver.tol", 1e-4), ("solver.hessian", "limited-memory")])
def test_a_key_wrongly_marked_non_structural_makes_no_compatible_solver(tripod_solver, monkeypatch, key, value):
    """With a structural key's flag taken away the structure keys agree, but Solver.compatible still compares the
    assembled NLPs and the IPOPT options, and refuses."""
    import dataclasses

    from gaitopt.optimize.keys import is_structural

    monkeypatch.setitem(KEYS, key, dataclasses.replace(KEYS[key], structural=False))
    assert not is_structural(key)
    variant = _variant(_raw(), {**SMALL, key: value})
    assert variant.structure_key() == tripod_solver.problem.structure_key()
    assert not tripod_solver.compatible(variant)
    with pytest.raises(GaitoptError, match="does not share"):
        tripod_solver.solve(variant)


@pytest.mark.parametrize("override, key, words", [
    ("gait.speed=1e300", "gait.speed", "[-10, 10] m/s"),
    ("gait.cycle_time=1e300", "gait.cycle_time", "[0.01, 60] s"),
    ("gait.cycle_time=1e-200", "gait.cycle_time", "[0.01, 60] s"),
    ("gait.step_height=1e300", "gait.step_height", "[0, 1] m"),
    ("gait.body_height=1e300", "gait.body_height", "[0.001, 10] m"),
    ("gait.cycle_time=true", "gait.cycle_time", "boolean"),
    ("gait.speed=true", "gait.speed", "boolean"),
    ("gait.n_cycles=100000", "gait.n_cycles", "[1, 50]"),
    ("gait.n_cycles=1e9", "gait.n_cycles", "integer"),
    ("gait.n_cycles=2.0", "gait.n_cycles", "integer"),
    ("solver.nodes_per_phase=100000", "solver.nodes_per_phase", "[1, 200]"),
    ("solver.nodes_per_phase=1000000000000000000", "solver.nodes_per_phase", "[1, 200]"),
    ("solver.nodes_per_phase=nan", "solver.nodes_per_phase", "finite"),
    ("solver.nodes_per_phase=inf", "solver.nodes_per_phase", "finite"),
    ("solver.nodes_per_phase=1e300", "solver.nodes_per_phase", "integer"),
    ("solver.max_iter=nan", "solver.max_iter", "finite"),
    ("solver.max_iter=1e300", "solver.max_iter", "integer"),
    ("solver.max_iter=" + "9" * 400, "solver.max_iter", "[1, 100000]"),
    ("gait.speed=" + "9" * 400, "gait.speed", "too large"),
    ("constraints.velocity_limits=1", "constraints.velocity_limits", "true or false"),
    ('constraints.velocity_limits="no"', "constraints.velocity_limits", "true or false"),
    ("constraints.velocity_limits=nan", "constraints.velocity_limits", "true or false"),
    ("constraints.velocity_limits=[true]", "constraints.velocity_limits", "true or false"),
    ("solver.expand=true", "solver.expand", "unknown key"),  # removed: the NLP is assembled from compiled units
    ("gait.forward=[[1], 0, 0]", "gait.forward[0]", "nested"),
    ("gait.forward=[true, 0, 0]", "gait.forward[0]", "boolean"),
    ("gait.forward=" + "[" * 5000 + "]" * 5000, "gait.forward", "nested more than"),
    ("constraints.body_height=[0.1, nan]", "constraints.body_height[1]", "finite"),
    ("constraints.mu=0", "constraints.mu", "[0.001, 10]"),
    ("constraints.effort_limits=1", "constraints.effort_limits", "true or false"),
    ("cost.weights=true", "cost.weights", "boolean"),
    ("cost.weights={RF_coxa = inf}", "cost.weights.RF_coxa", "finite"),
    ("gait.nominal_q=[0, 0.3, [1]]", "gait.nominal_q", "number"),
    ('name="../../x"', "name", "file name"),
    ('name="/tmp/x"', "name", "file name"),
    ('name=""', "name", "file name"),
    ('name=".hidden"', "name", "file name"),
    ("name=3", "name", "string"),
])
def test_bad_values_name_the_key(override, key, words):
    with pytest.raises(ProblemFileError) as e:
        load_problem(PROBLEM, [override])
    assert e.value.key == key and words in str(e.value), str(e.value)


def test_bad_values_in_a_problem_file_too(tmp_path):
    text = PROBLEM.read_text().replace('machine = "machines/', f'machine = "{PROBLEM.parent}/machines/')
    for old, new, key in (("cycle_time = 1.0", "cycle_time = true", "gait.cycle_time"),
                          ("n_cycles = 1", "n_cycles = 1e9", "gait.n_cycles"),
                          ('name = "hexapod_tripod"', 'name = "../../escape"', "name")):
        path = tmp_path / "p.toml"
        path.write_text(text.replace(old, new))
        with pytest.raises(ProblemFileError) as e:
            load_problem(path)
        assert e.value.key == key and str(path) in str(e.value)
    path.write_text(text.replace("[gait]", "[gait]\nbogus = " + "[" * 3000 + "]" * 3000))
    with pytest.raises(ProblemFileError, match="nested"):  # tomllib's recursion, not a RecursionError
        load_problem(path)


def test_size_limit_says_how_big():
    with pytest.raises(ProblemFileError) as e:
        load_problem(PROBLEM, ["gait.n_cycles=50", "solver.nodes_per_phase=200"])
    msg = str(e.value)
    assert "40000 points (200 per phase x 2 phases x 50 cycles x 2 for the sub-instants)" in msg
    assert f"{MAX_NODES} points" in msg and e.value.key == "solver.nodes_per_phase"
    with pytest.raises(ProblemFileError, match=r"20000 points \(200 per phase x 2 phases x 50 cycles\)"):
        load_problem(PROBLEM, ["gait.n_cycles=50", "solver.nodes_per_phase=200", "solver.sub_instants=0"])
    assert load_problem(PROBLEM, ["solver.nodes_per_phase=12"]).grid.times.shape == (25,)


def test_sweep_values_through_the_layer_and_points_bounded():
    t0 = time.perf_counter()
    for spec, words in (("0:1:1000000000", "asks for 1000000000 values"),
                        ("0:1:" + "9" * 30, "a sweep has at most"),
                        ("0:1e300:3", "[-10, 10] m/s"), ("0:nan:3", "finite"), ("true,0.1", "boolean")):
        with pytest.raises(SweepError) as e:
            parse_spec("gait.speed", spec)
        assert words in str(e.value) and e.value.key == "gait.speed", str(e.value)
    with pytest.raises(SweepError, match="integer"):
        parse_spec("solver.nodes_per_phase", "2:10:4")
    assert parse_spec("solver.nodes_per_phase", "2:10:5") == [2, 4, 6, 8, 10]
    with pytest.raises(SweepError, match=r"10000000000 points \(100000 x 100000\)"):
        make_points({"gait.speed": list(np.linspace(0, 1, 100000)), "constraints.mu": list(np.linspace(0.1, 1, 100000))})
    with pytest.raises(SweepError, match=r"10201 points \(101 x 101\)"):
        make_points(parse_vary(["gait.speed=0:0.2:101", "constraints.mu=0.1:1:101"]))
    assert len(make_points(parse_vary(["gait.speed=0:0.2:100", "constraints.mu=0.1:1:100"]))[1]) == MAX_SWEEP_POINTS
    assert time.perf_counter() - t0 < 10


# --------------------------------------------------------------------------- 2. finite results only

def test_non_finite_result_is_not_written(tmp_path, nominal):
    import dataclasses

    q = np.array(nominal.q)
    q[3, 1, 2] = np.nan
    bad = dataclasses.replace(nominal, q=q)
    with pytest.raises(GaitoptError) as e:
        bad.save(tmp_path / "r", plots=False)
    msg = str(e.value)
    name = nominal.machine.legs[1].joints[2].name
    assert f"'{name}_q'" in msg and "node 3" in msg and "not written" in msg
    assert list(tmp_path.iterdir()) == []
    bad = dataclasses.replace(nominal, summary={**nominal.summary, "solver": {"nominal_integral_J": math.nan}})
    with pytest.raises(GaitoptError, match="summary.solver.nominal_integral_J"):
        bad.save(tmp_path / "r", plots=False)
    assert list(tmp_path.iterdir()) == []
    nominal.save(tmp_path / "r", plots=False)
    assert np.all(np.isfinite(load_result(tmp_path / "r").gdf))


def test_overflowing_machine_numbers_are_refused(tmp_path):
    text = machine_to_urdf(machines.hexapod())
    axis = re.search(r'<axis xyz="[^"]*"', text).group(0)
    with pytest.raises(URDFError, match=r"joint 'RF_coxa' <axis>: attribute xyz='1e300 0 0' must be finite"):
        load_urdf_string(text.replace(axis, '<axis xyz="1e300 0 0"', 1))
    ixx = re.search(r'ixx="[^"]*"', text).group(0)
    with pytest.raises(URDFError, match=r"<inertia>: attribute ixx='1e300'"):
        load_urdf_string(text.replace(ixx, 'ixx="1e300"', 1))
    toml = dump_machine_toml(machines.hexapod())
    path = tmp_path / "m.toml"
    path.write_text(toml.replace("mass = 3.0", "mass = 1e300", 1))
    with pytest.raises(ProblemFileError, match=r"machine.body.mass.*within"):
        load_machine(path)
    path.write_text(toml.replace("mass = 3.0", "mass = " + "9" * 400, 1))
    with pytest.raises(ProblemFileError, match=r"machine.body.mass"):
        load_machine(path)


# --------------------------------------------------------------------------- 3. folders stay in place, crash-safe

def test_default_result_folder_stays_under_results(tmp_path, monkeypatch, capsys):
    monkeypatch.chdir(tmp_path)
    code = cli.main(["analyze", str(PROBLEM), "--no-plots", "--set", 'name="../escape"'])
    assert code == 2 and "file name" in one_line(capsys.readouterr().err)
    assert not (tmp_path.parent / "escape_nominal").exists() and list(tmp_path.iterdir()) == []


def _crash_state(tmp_path, nominal, after_second_rename=False):
    """The disk as a SIGKILL between (or after) the two renames of a replacement leaves it."""
    target = tmp_path / "res"
    nominal.save(target, plots=False)
    (target / "marker.txt").write_text("old")
    new = tmp_path / ".res.abc.partial"
    nominal.save(tmp_path / "staging", plots=False)
    os.rename(tmp_path / "staging", new)
    old = tmp_path / ".res.def.old"
    files.journal_path(target).write_text(json.dumps({"target": "res", "old": old.name, "new": new.name,
                                                      "pid": 2 ** 22 + 12345, "host": os.uname().nodename}))
    os.rename(target, old)
    if after_second_rename:
        os.rename(new, target)
    return target, old, new


def test_crash_between_renames_is_recovered(tmp_path, nominal):
    target, old, new = _crash_state(tmp_path, nominal)
    assert not target.exists()
    res = load_result(target)  # the next reader restores the previous folder
    assert (target / "marker.txt").read_text() == "old" and res.n_nodes == nominal.n_nodes
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_crash_after_second_rename_completes(tmp_path, nominal):
    target, old, new = _crash_state(tmp_path, nominal, after_second_rename=True)
    note = files.recover(target)
    assert "completed" in note and not (target / "marker.txt").exists()
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_crash_state_reported_by_the_next_run(tmp_path, nominal, capsys):
    target, old, new = _crash_state(tmp_path, nominal)
    code = cli.main(["analyze", str(PROBLEM), "--no-plots", "--out", str(target)])
    err = capsys.readouterr().err
    assert code == 0 and "restored the previous result" in err, err
    assert not (target / "marker.txt").exists()  # then replaced by this run's result
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_sigkill_mid_replace_loses_nothing(tmp_path, nominal):
    """A real process killed by SIGKILL right after the previous folder was moved aside."""
    target = tmp_path / "res"
    nominal.save(target, plots=False)
    (target / "marker.txt").write_text("old")
    script = textwrap.dedent(f"""
        import os, signal
        from gaitopt.results import files
        from gaitopt.results.result import load_result
        res = load_result({str(target)!r})
        real = os.rename
        def rename(a, b):
            real(a, b)
            if str(b).endswith(".old"):
                os.kill(os.getpid(), signal.SIGKILL)
        files.os.rename = rename
        res.save({str(target)!r}, plots=False)
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert p.returncode == -signal.SIGKILL, p.stderr
    assert not target.exists() and files.journal_path(target).exists()
    load_result(target)
    assert (target / "marker.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


def test_partial_folder_of_a_killed_first_write_is_cleaned_by_the_next_write(tmp_path, nominal, capsys):
    """A SIGKILL during the first write of a folder (no journal: nothing to replace) leaves its hidden
    .partial folder; the next write of that folder removes it, and leaves a live writer's alone."""
    target = tmp_path / "res"
    nominal.save(tmp_path / "src", plots=False)
    script = textwrap.dedent(f"""
        import os, signal
        from gaitopt.results import files, result
        from gaitopt.results.result import load_result
        res = load_result({str(tmp_path / "src")!r})
        def write_csv(path, columns):
            open(path, "w").write("half")
            os.kill(os.getpid(), signal.SIGKILL)
        result.write_csv = write_csv
        res.save({str(target)!r}, plots=False)
    """)
    p = subprocess.run([sys.executable, "-c", script], capture_output=True, text=True, timeout=120)
    assert p.returncode == -signal.SIGKILL, p.stderr
    left = [q for q in tmp_path.iterdir() if q.name.startswith(".res.") and q.name.endswith(".partial")]
    assert len(left) == 1 and (left[0] / files.OWNER_FILE).is_file() and not target.exists()
    # a write in progress by a live process (here: a sleeping child) is not touched
    sleeper = subprocess.Popen([sys.executable, "-c", "import time; time.sleep(60)"])
    try:
        live = tmp_path / ".res.0123456789ab.partial"
        live.mkdir()
        (live / files.OWNER_FILE).write_text(json.dumps({"pid": sleeper.pid, "host": os.uname().nodename}))
        code = cli.main(["analyze", str(PROBLEM), "--no-plots", "--out", str(target), "--set",
                         "solver.nodes_per_phase=2"])
        err = capsys.readouterr().err
        assert code == 0 and f"removed {left[0]}, left by an interrupted write" in err, err
        assert sorted(q.name for q in tmp_path.iterdir()) == [".res.0123456789ab.partial", "res", "src"]
        assert files.OWNER_FILE not in os.listdir(target)  # the writer's record stays out of the result
    finally:
        sleeper.kill()
        sleeper.wait()
    nominal.save(target, plots=False)  # its writer is gone now: the next write removes it
    assert sorted(q.name for q in tmp_path.iterdir()) == ["res", "src"]


def test_replace_interrupted_in_process_restores(tmp_path, nominal, monkeypatch):
    target = tmp_path / "res"
    nominal.save(target, plots=False)
    (target / "marker.txt").write_text("old")
    real = os.rename

    def rename(a, b):
        real(a, b)
        if str(b).endswith(".old"):
            raise KeyboardInterrupt

    monkeypatch.setattr(files.os, "rename", rename)
    with pytest.raises(KeyboardInterrupt):
        nominal.save(target, plots=False)
    monkeypatch.undo()
    assert (target / "marker.txt").read_text() == "old"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["res"]


# --------------------------------------------------------------------------- 4. URDF in URDF terms, regular files

def _solo():
    from gaitopt.machine.urdf import example_robot_data_path

    try:
        return example_robot_data_path("solo_description/robots/solo12.urdf").read_text()
    except URDFError:
        pytest.skip("example-robot-data is not installed")


@pytest.mark.parametrize("pattern, repl, words", [
    (r'effort="[^"]*"', 'effort="strong"', "joint 'FL_HAA' <limit>: attribute effort='strong' must be a number"),
    (r'<joint name="[^"]*"', "<joint", "<joint>: missing attribute 'name'"),
    (r'<link name="[^"]*"', "<link", "<link>: missing attribute 'name'"),
    (r'<parent link="[^"]*"\s*/>', "", "joint 'FL_HAA': needs exactly one <parent link=...> element, found 0"),
    (r'<origin rpy="[^"]*"', '<origin rpy="0 0"', "attribute rpy='0 0' must be 3 numbers"),
    (r'<mass value="[^"]*"', '<mass value="nan"', "<inertial><mass>: attribute value='nan' must be finite"),
])
def test_urdf_errors_name_element_and_attribute(pattern, repl, words, capfd):
    src = _solo()
    text = re.sub(pattern, repl, src, count=1)
    assert text != src
    with pytest.raises(URDFError) as e:
        load_urdf_string(text, file="solo.urdf")
    msg = str(e.value)
    assert words in msg and msg.startswith("solo.urdf: "), msg
    assert "Error:" not in msg and "NoneType" not in msg
    assert capfd.readouterr().err == ""


def test_urdf_self_parent_and_detached_cycle():
    text = machine_to_urdf(machines.hexapod())
    self_parent = text.replace('<child link="RF_coxa_link"/>', '<child link="body"/>', 1)
    assert self_parent != text
    with pytest.raises(URDFError, match="link 'body' is its own parent"):
        load_urdf_string(self_parent)
    cycle = text.replace("</robot>", '<link name="a"/><link name="b"/>'
                         '<joint name="ab" type="fixed"><parent link="a"/><child link="b"/></joint>'
                         '<joint name="ba" type="fixed"><parent link="b"/><child link="a"/></joint></robot>')
    with pytest.raises(URDFError, match="links a, b form a cycle of joints detached from the root link 'body'"):
        load_urdf_string(cycle)


def test_urdf_overflow_prints_no_python_warning(capfd):
    """Huge inertias and masses once printed numpy RuntimeWarnings before the error line."""
    import warnings

    text = machine_to_urdf(machines.hexapod())
    text = re.sub(r'ixx="[^"]*"', 'ixx="1e300"', text)
    text = re.sub(r'<mass value="[^"]*"', '<mass value="1e300"', text)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        with pytest.raises(URDFError, match="must be finite and within"):
            load_urdf_string(text)
    assert capfd.readouterr().err == ""


def _within(seconds, fn):
    box = {}
    t = threading.Thread(target=lambda: box.setdefault("r", _catch(fn)), daemon=True)
    t.start()
    t.join(seconds)
    assert not t.is_alive(), "hung"
    return box["r"]


def _catch(fn):
    try:
        fn()
    except GaitoptError as e:
        return e
    return None


@pytest.mark.parametrize("suffix", [".urdf", ".toml"])
def test_machine_paths_that_are_not_regular_files(tmp_path, suffix):
    fifo = tmp_path / f"pipe{suffix}"
    os.mkfifo(fifo)
    folder = tmp_path / f"dir{suffix}"
    folder.mkdir()
    zero = tmp_path / f"zero{suffix}"
    zero.symlink_to("/dev/zero")
    for path, words in ((fifo, "is a named pipe (FIFO), not a regular file"),
                        (folder, "is a directory, not a regular file"),
                        (zero, "is a character device (a link to /dev/zero), not a regular file")):
        for reader in (load_machine, load_urdf if suffix == ".urdf" else load_problem):
            e = _within(10, lambda reader=reader, path=path: reader(path))
            assert e is not None and words in str(e) and str(path) in str(e), (reader, e)
    e = _within(10, lambda: load_problem(tmp_path / "missing.toml"))
    assert "file not found" in str(e)


def test_problem_naming_a_fifo_machine(tmp_path, capsys):
    fifo = tmp_path / "m.toml"
    os.mkfifo(fifo)
    p = tmp_path / "p.toml"
    p.write_text('machine = "m.toml"\n[gait]\npattern = "tripod"\ncycle_time = 1.0\nspeed = 0.1\nstep_height = 0.03\n')
    code = _within(10, lambda: cli.main(["check", str(p)]))
    assert code is None
    err = one_line(capsys.readouterr().err)
    assert "key 'machine'" in err and "named pipe" in err


# --------------------------------------------------------------------------- 5./6. interrupts, output paths

def test_interrupt_is_exit_130(monkeypatch, capsys):
    def run(args):
        raise KeyboardInterrupt

    import gaitopt.cli.solve_cmds as sc

    monkeypatch.setattr(sc, "_run_analyze", run)
    parser_run = core.build_parser().parse_args(["analyze", str(PROBLEM)]).run
    assert parser_run is run
    code = cli.main(["analyze", str(PROBLEM)])
    assert code == 130 and one_line(capsys.readouterr().err) == "gaitopt: error: interrupted; nothing written"


def test_swallowed_interrupt_is_still_exit_130(monkeypatch, capsys, tmp_path):
    """A solver that catches the KeyboardInterrupt and reports a failure: still 130, nothing written."""
    import gaitopt.cli.solve_cmds as sc
    from gaitopt.errors import SolveError

    def run(args):
        try:
            os.kill(os.getpid(), signal.SIGINT)
            time.sleep(1)
        except KeyboardInterrupt:
            pass  # what casadi does with an exception in a callback
        raise SolveError("no valid result (NonIpopt_Exception_Thrown)")

    monkeypatch.setattr(sc, "_run_analyze", run)
    code = cli.main(["analyze", str(PROBLEM), "--out", str(tmp_path / "r")])
    assert code == 130 and "interrupted; nothing written" in one_line(capsys.readouterr().err)
    previous = signal.getsignal(signal.SIGINT)
    assert cli.main(["check", str(PROBLEM)]) == 0 and signal.getsignal(signal.SIGINT) is previous


def test_ctrl_c_during_native_solve_exits_130_at_once(tmp_path):
    """SIGINT while IPOPT or the NLP build runs in native code: exit 130 within the grace time."""
    out = tmp_path / "r"
    p = subprocess.Popen(GAITOPT + ["solve", str(PROBLEM), "--out", str(out), "--no-plots", "--quiet",
                                    "--set", "solver.nodes_per_phase=20"],
                         stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                         preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    time.sleep(6)  # imports and problem loading done; building or solving
    assert p.poll() is None
    t0 = time.perf_counter()
    p.send_signal(signal.SIGINT)
    _, err = p.communicate(timeout=60)
    elapsed = time.perf_counter() - t0
    assert p.returncode == 130, err
    assert one_line(err) == "gaitopt: error: interrupted; nothing written"
    assert elapsed < core.INTERRUPT_GRACE + 4, elapsed
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("make, words", [
    (lambda d: (d / "file").write_text("x") and d / "file", "exists and is not a directory"),
    (lambda d: ((d / "mine").mkdir(), (d / "mine" / "thesis.tex").write_text("x"), d / "mine")[2],
     "is not a gaitopt result directory"),
    (lambda d: ((d / "f").write_text("x"), d / "f" / "sub" / "r")[1], "is not a directory"),
    (lambda d: Path("/proc/gaitopt-nowhere/r"), "cannot write in /proc"),
])
def test_bad_out_is_refused_before_the_solve(make, words, tmp_path, monkeypatch, capsys):
    import gaitopt.optimize.solver as solver

    def no_solve(*a, **k):
        raise AssertionError("the solve started")

    monkeypatch.setattr(solver, "Solver", no_solve)
    monkeypatch.setattr(solver, "analyze", no_solve)
    out = make(tmp_path)
    before = sorted(p.name for p in tmp_path.iterdir())
    for command in ("solve", "analyze"):
        code = cli.main([command, str(PROBLEM), "--out", str(out)])
        assert code == 2 and words in one_line(capsys.readouterr().err)
    assert sorted(p.name for p in tmp_path.iterdir()) == before


def test_sweep_interrupt_message(monkeypatch, capsys, tmp_path):
    import gaitopt.sweeps.engine as engine

    def sweep(*a, **k):
        raise KeyboardInterrupt

    monkeypatch.setattr(engine, "sweep", sweep)
    code = cli.main(["sweep", str(PROBLEM), "--vary", "gait.speed=0.05,0.1", "--out", str(tmp_path / "s")])
    line = one_line(capsys.readouterr().err)
    assert code == 130 and "interrupted; the points in flight are not written" in line


def test_a_live_replacement_is_left_alone(tmp_path, nominal):
    """A journal of a process that still runs is reported, not undone under its feet."""
    target, old, new = _crash_state(tmp_path, nominal)
    doc = json.loads(files.journal_path(target).read_text())
    files.journal_path(target).write_text(json.dumps({**doc, "pid": os.getppid()}))
    note = files.recover(target)
    assert f"process {os.getppid()} is replacing this folder" in note
    assert old.is_dir() and not target.exists()
    files.journal_path(target).write_text(json.dumps(doc))
    assert "restored" in files.recover(target) and (target / "marker.txt").read_text() == "old"


def test_interrupt_after_the_result_was_written_says_so(monkeypatch, capsys, tmp_path, nominal):
    import gaitopt.cli.solve_cmds as sc

    def run(args):
        nominal.save(tmp_path / "r", plots=False)
        raise KeyboardInterrupt

    monkeypatch.setattr(sc, "_run_analyze", run)
    code = cli.main(["analyze", str(PROBLEM)])
    line = one_line(capsys.readouterr().err)
    assert code == 130 and line.endswith(f"interrupted after the result was written to {tmp_path / 'r'}")


def test_ipopt_linear_algebra_threads():
    """A solve of a small NLP sets the OpenBLAS in CasADi's wheel (MUMPS's) to one thread, a large one back to
    the library's own count; OPENBLAS_NUM_THREADS is obeyed."""
    import casadi as ca

    code = textwrap.dedent(f"""
        import ctypes, casadi as ca
        from gaitopt.optimize.problem import load_problem
        from gaitopt.optimize.solver import Solver, blas_threads
        lib = ctypes.CDLL({str(Path(ca.__file__).parent / 'libcasadi-tp-openblas.so')!r})
        own = lib.openblas_get_num_threads()
        s = Solver(load_problem({str(ROOT / 'problems' / 'hexapod_tripod.toml')!r}, ["solver.nodes_per_phase=1",
                                                                                     "solver.refinements=0"]))
        s.solve()
        small = lib.openblas_get_num_threads()
        blas_threads(10 ** 6)
        print(own, small, lib.openblas_get_num_threads())
    """)
    env = {k: v for k, v in os.environ.items() if k != "OPENBLAS_NUM_THREADS"}
    for value in (None, "2"):
        e = env if value is None else {**env, "OPENBLAS_NUM_THREADS": value}
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=e, timeout=300)
        assert out.returncode == 0, out.stderr
        own, small, large = map(int, out.stdout.split()[-3:])
        if value is None:
            assert (small, large) == (1, own)
        else:  # left alone
            assert own == small == large == 2


def test_a_solve_keeps_its_freed_memory_in_the_heap():
    """After a solve, a 64 MB block comes from the heap, not from a fresh mapping of its own (glibc's
    ``mallinfo2``: ``hblkhd``, the bytes in mapped blocks), so freeing it gives nothing back to the system;
    ``GAITOPT_MALLOC=system`` leaves glibc's behaviour (the block mapped)."""
    code = textwrap.dedent(f"""
        import ctypes
        import numpy as np
        from gaitopt.optimize.problem import load_problem
        from gaitopt.optimize.solver import Solver, keep_freed_memory

        class Info(ctypes.Structure):
            _fields_ = [(n, ctypes.c_size_t) for n in ("arena", "ordblks", "smblks", "hblks", "hblkhd", "usmblks",
                                                         "fsmblks", "uordblks", "fordblks", "keepcost")]

        libc = ctypes.CDLL("libc.so.6")
        libc.mallinfo2.restype = Info
        Solver(load_problem({str(ROOT / 'problems' / 'hexapod_tripod.toml')!r}, ["solver.nodes_per_phase=1",
                                                                                "solver.refinements=0"])).solve()
        block = np.ones(8 << 20)  # 64 MB
        print(keep_freed_memory(), libc.mallinfo2().hblkhd >= block.nbytes)
    """)
    env = {k: v for k, v in os.environ.items() if k != "GLIBC_TUNABLES" and not k.startswith("MALLOC_")}
    for value in ("system", "keep"):
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600,
                             env={**env, "GAITOPT_MALLOC": value, "GAITOPT_COMPILE": "off"})
        assert out.returncode == 0, out.stderr
        kept, mapped = out.stdout.split()[-2:]
        assert (kept, mapped) == ((str(value == "keep"), str(value == "system")))
