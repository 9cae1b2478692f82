"""Property-based fuzzing of every input path: problem files, ``--set``, ``--vary`` and URDF mutations.

Each property holds for any input: either it is accepted (and what it produces is
finite and loadable) or it is refused with one :class:`~gaitopt.errors.GaitoptError`
line naming the key or element, exit code 2 at the command line, no traceback,
no Python warning, within a time bound. No NLP is solved: problems are loaded and
checked, and a few are evaluated at the nominal program (``gaitopt analyze``).
"""
from __future__ import annotations

import contextlib
import io
import json
import math
import os
import re
import time
import tomllib
import warnings
from pathlib import Path

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from gaitopt import cli
from gaitopt.errors import ProblemFileError, SweepError, URDFError
from gaitopt.machine import generators as machines
from gaitopt.machine import load_urdf_string
from gaitopt.machine.checks import check_machine_ranges
from gaitopt.machine.urdf_writer import machine_to_urdf
from gaitopt.optimize.keys import KEYS, MAX_SWEEP_POINTS, check_value
from gaitopt.optimize.problem import load_problem
from gaitopt.results.result import load_result
from gaitopt.sweeps.spec import make_points, parse_vary

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"
RAW = tomllib.loads(PROBLEM.read_text())
RAW["machine"] = str(PROBLEM.parent / RAW["machine"])
#: Seconds any one input may take (loading a problem takes about 0.1 s, a nominal evaluation about 1 s).
TIME_BOUND = 20.0
#: Examples per property; ``GAITOPT_FUZZ_EXAMPLES=2000`` runs a longer fuzzing session.
EXAMPLES = int(os.environ.get("GAITOPT_FUZZ_EXAMPLES", "40"))
FUZZ = settings(max_examples=EXAMPLES, deadline=None, database=None, suppress_health_check=list(HealthCheck))

# --------------------------------------------------------------------------- odd values, as TOML text

NUMBERS = st.one_of(
    st.sampled_from(["nan", "-nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "0", "-0.0", "1", "-1", "2",
                     "0.5", "100000", "1e9", "10000000000000000000", "9" * 30, "5.0", "200", "50"]),
    st.floats(allow_nan=True, allow_infinity=True).map(repr),
    st.integers(min_value=-10 ** 30, max_value=10 ** 30).map(str),
)
SCALARS = st.one_of(NUMBERS, st.sampled_from(["true", "false", '""', '"no"', '"tripod"', '"effort"', '"../x"',
                                              '"/abs"', '"analytic"', '"a/b"', '"..", "x"']))


def _nested(depth):
    return st.integers(1, depth).map(lambda n: "[" * n + "1" + "]" * n)


VALUES = st.one_of(
    SCALARS,
    st.lists(SCALARS, max_size=4).map(lambda xs: "[" + ", ".join(xs) + "]"),
    st.lists(st.lists(NUMBERS, max_size=3).map(lambda xs: "[" + ", ".join(xs) + "]"), max_size=6)
    .map(lambda xs: "[" + ", ".join(xs) + "]"),
    st.sampled_from(["[]", "{}", "{a = 1}", "{RF = [0, 0.3, -1.9]}", "{RF_coxa = 2}", "[0, 0.3, -1.9]",
                     "[1, 0, 0]", "[0.1, 0.12]", "[{stance = [\"RF\"], duration = 1}]"]),
    _nested(40),
    st.integers(100, 6000).map(lambda n: "[" * n + "]" * n),
)
KEY_NAMES = sorted(KEYS)


def _problem_text(raw, key, text):
    """The problem as TOML text, with the dotted ``key`` set to the TOML text ``text``."""
    top, tables = [], {}
    for k, v in raw.items():
        if isinstance(v, dict):
            tables[k] = [f"{kk} = {json.dumps(vv)}" for kk, vv in v.items()
                         if not (k == key.split(".")[0] and kk == key.partition(".")[2])]
        elif k != key:
            top.append(f"{k} = {json.dumps(v)}")
    table, _, sub = key.partition(".")
    if sub:
        tables.setdefault(table, []).append(f"{sub} = {text}")
    else:
        top.append(f"{key} = {text}")
    return "\n".join(top + [f"[{t}]\n" + "\n".join(lines) for t, lines in tables.items()]) + "\n"


def _one_line(err):
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaitopt: error: "), repr(err)
    assert "Traceback" not in err and "Warning" not in err
    return lines[0]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    t0 = time.perf_counter()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err), warnings.catch_warnings():
        warnings.simplefilter("error")
        code = cli.main([str(a) for a in argv])
    assert time.perf_counter() - t0 < TIME_BOUND
    return code, out.getvalue(), err.getvalue()


# --------------------------------------------------------------------------- problem files

@FUZZ
@given(key=st.sampled_from(KEY_NAMES), text=VALUES)
def test_problem_file_mutation(tmp_path_factory, key, text):
    """`gaitopt check` of a problem file with one key set to an odd value: exit 0, or exit 2 with one line."""
    path = tmp_path_factory.mktemp("p") / "p.toml"
    path.write_text(_problem_text(RAW, key, text))
    code, out, err = _run(["check", path])
    if code == 0:
        assert err == "" and "problem: valid" in out
    else:
        assert code == 2, (code, err)
        line = _one_line(err)
        assert str(path) in line and ("key '" in line or "malformed TOML" in line or "nested" in line), line


# --------------------------------------------------------------------------- --set

@FUZZ
@given(key=st.one_of(st.sampled_from(KEY_NAMES), st.sampled_from(["gait.bogus", "x", "solver", "gait.speed.x"])),
       text=VALUES)
def test_set_override(key, text):
    """``--set KEY=VALUE``: a valid problem, or a ProblemFileError naming a key; a value the key table
    refuses is refused naming exactly that key."""
    t0 = time.perf_counter()
    try:
        value = tomllib.loads(f"v = {text}")["v"]
    except (tomllib.TOMLDecodeError, RecursionError):
        value = text
    try:
        check_value(key, value)
        table_ok = True
    except ProblemFileError:
        table_ok = False
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # no numpy warning on the way either
            prob = load_problem(PROBLEM, [f"{key}={text}"])
    except ProblemFileError as e:
        assert e.key is not None and "\n" not in str(e)
        if not table_ok:
            assert e.key.split("[")[0].startswith(key) or key.startswith(e.key), (key, str(e))
    else:
        assert table_ok
        assert np.all(np.isfinite(prob.grid.times)) and np.all(np.isfinite(prob.grid.q_guess))
    assert time.perf_counter() - t0 < TIME_BOUND


SPECS = st.one_of(
    st.tuples(NUMBERS, NUMBERS, NUMBERS).map(":".join),
    st.lists(SCALARS, min_size=1, max_size=5).map(",".join),
    st.sampled_from(["", ":", "1:2", "1:2:3:4", "[1,2", "0:1:" + "9" * 25, "0.1:0.2:3", "2:10:5", "true:1:2"]),
)


@FUZZ
@given(items=st.lists(st.tuples(st.sampled_from(KEY_NAMES + ["machine.body.mass"]), SPECS), min_size=1,
                      max_size=3), zipped=st.booleans())
def test_vary(items, zipped):
    """``--vary``: a SweepError naming the key, or at most MAX_SWEEP_POINTS points, each value passing the
    key table; never a MemoryError or an unbounded allocation."""
    t0 = time.perf_counter()
    try:
        keys, points = make_points(parse_vary([f"{k}={s}" for k, s in items]), zip=zipped)
    except SweepError as e:
        assert "\n" not in str(e)
    else:
        assert 1 <= len(points) <= MAX_SWEEP_POINTS
        for p in points[:50]:
            for k, v in p.items():
                check_value(k, v)
                assert not (isinstance(v, float) and not math.isfinite(v))
    assert time.perf_counter() - t0 < 5.0


# --------------------------------------------------------------------------- nominal evaluation (writes a result)

@settings(max_examples=max(8, EXAMPLES // 5), deadline=None, database=None, suppress_health_check=list(HealthCheck))
@given(key=st.sampled_from(["gait.speed", "gait.cycle_time", "gait.step_height", "gait.body_height",
                            "constraints.mu", "cost.regularization", "gait.n_cycles"]),
       text=st.one_of(NUMBERS, st.sampled_from(["0.05", "0.8", "0.02", "0.11", "2"])))
def test_analyze_writes_finite_loadable_results(tmp_path_factory, key, text):
    """`gaitopt analyze --set`: exit 0 with a finite result folder that loads, or exit 2 with one line
    naming a key, and nothing written."""
    out = tmp_path_factory.mktemp("a") / "r"
    code, _, err = _run(["analyze", PROBLEM, "--no-plots", "--set", f"{key}={text}", "--out", out])
    if code == 0:
        res = load_result(out)
        for name in ("q", "dq", "gdf", "reactions", "cost_density", "base_position"):
            assert np.all(np.isfinite(getattr(res, name))), name
    else:
        assert code == 2 and "key '" in _one_line(err), err
        assert not out.exists() and list(out.parent.iterdir()) == []


# --------------------------------------------------------------------------- URDF mutations

def _real_urdfs() -> list:
    """The generated hexapod and the real robots of example-robot-data (when installed), as text."""
    from gaitopt.machine.urdf import example_robot_data_path

    out = [machine_to_urdf(machines.hexapod())]
    for rel in ("solo_description/robots/solo12.urdf", "a1_description/urdf/a1.urdf", "go1_description/urdf/go1.urdf",
                "anymal_c_simple_description/urdf/anymal.urdf", "hyq_description/robots/hyq_no_sensors.urdf"):
        try:
            out.append(example_robot_data_path(rel).read_text())
        except (URDFError, OSError):
            pass
    return out


URDFS = _real_urdfs()
_ATTRS = [[(m.start(1), m.end(1)) for m in re.finditer(r'="([^"]*)"', u)] for u in URDFS]
_ELEMENTS = [[(m.start(), m.end()) for m in re.finditer(r"<(?:parent|child|origin|axis|limit|mass|inertia)[^>]*/>", u)]
             for u in URDFS]
ODD_TEXT = st.one_of(st.sampled_from(["", "strong", "nan", "inf", "-inf", "1e300", "0 0", "0 0 0", "1 2 3 4",
                                      "1e300 0 0", "nan 0 0", "body", "RF_coxa_link", "-1e16", "0"]),
                     st.floats().map(repr),
                     st.text(alphabet="0123456789 .e-+xyz", max_size=12))


@FUZZ
@given(data=st.data())
def test_urdf_mutation(data, capfd):
    """A URDF with one attribute value replaced, or one element deleted or duplicated: a machine whose
    numbers are finite and in range, or one URDFError in URDF terms; nothing on stderr."""
    i = data.draw(st.integers(0, len(URDFS) - 1))
    urdf = URDFS[i]
    kind = data.draw(st.sampled_from(["attribute", "attribute", "delete", "duplicate"]))
    if kind == "attribute":
        a, b = data.draw(st.sampled_from(_ATTRS[i]))
        text = urdf[:a] + data.draw(ODD_TEXT) + urdf[b:]
    else:
        a, b = data.draw(st.sampled_from(_ELEMENTS[i]))
        text = urdf[:a] + ("" if kind == "delete" else urdf[a:b] * 2) + urdf[b:]
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        try:
            m = load_urdf_string(text, file="x.urdf")
        except URDFError as e:
            msg = str(e)
            assert msg.startswith("x.urdf: ") and "\n" not in msg
            for python in ("NoneType", "KeyError", "AttributeError", "could not convert", "ValueError"):
                assert python not in msg, msg
        else:
            check_machine_ranges(m, error=URDFError)
    assert time.perf_counter() - t0 < TIME_BOUND
    assert capfd.readouterr().err == ""


# --------------------------------------------------------------------------- [machine] tables

MACHINE_TOML = (ROOT / "tests" / "data" / "hexapod.toml").read_text()
_NUMBER_TOKENS = [(m.start(), m.end()) for m in re.finditer(r"(?<=[=\[, ])-?\d+(?:\.\d+)?(?:e-?\d+)?(?=[\],\n ])",
                                                            MACHINE_TOML)]


@FUZZ
@given(where=st.sampled_from(_NUMBER_TOKENS), text=VALUES)
def test_machine_table_mutation(tmp_path_factory, where, text):
    """`gaitopt check` of a machine TOML with one number replaced: exit 0, or exit 2 with one line
    naming a key of the [machine] table."""
    a, b = where
    path = tmp_path_factory.mktemp("m") / "m.toml"
    path.write_text(MACHINE_TOML[:a] + text + MACHINE_TOML[b:])
    code, out, err = _run(["check", path])
    if code == 0:
        assert err == "" and "total mass" in out
    else:
        assert code == 2, (code, err)
        line = _one_line(err)
        assert str(path) in line and ("key 'machine" in line or "malformed TOML" in line or "nested" in line), line


# --------------------------------------------------------------------------- what fuzzing found

@pytest.mark.parametrize("key, text, words", [
    ("machine.gravity", "[0, 0, 0]", ("key 'machine.gravity'", "gives no vertical")),
    ("gait.nominal_feet", "[[0.0, 0.0, 0.1]]", ("key 'gait.nominal_feet'", "shape (6, 3)", "got (1, 3)")),
    ("gait.nominal_feet", "[[0.25, -0.2, -0.1], [0.0, -0.25, -0.1]]", ("key 'gait.nominal_feet'", "got (2, 3)")),
])
def test_found_by_fuzzing_names_the_key_at_fault(tmp_path, key, text, words):
    """Zero gravity was refused naming gait.up, nominal feet of a wrong shape naming gait.body_height."""
    raw = dict(RAW)
    if key.startswith("machine."):  # an inline machine table, with its gravity changed
        raw = {k: v for k, v in RAW.items() if k != "machine"}
        path = tmp_path / "p.toml"
        machine = (ROOT / "tests" / "data" / "hexapod.toml").read_text().replace("gravity = [0, 0, -9.81]",
                                                                                f"gravity = {text}")
        path.write_text(_problem_text(raw, "name", '"zero_g"') + "\n" + machine)
    else:
        path = tmp_path / "p.toml"
        path.write_text(_problem_text(raw, key, text))
    code, out, err = _run(["check", path])
    assert code == 2 and out == ""
    line = _one_line(err)
    for w in words:
        assert w in line, line
    assert "gait.up" not in line and "gait.body_height" not in line
