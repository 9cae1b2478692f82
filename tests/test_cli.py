"""The ``gaitopt`` command line: check, export-urdf, and the one-line error contract."""
from __future__ import annotations

import json
import os
import stat
import subprocess
import sys
import types
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gaitopt.machine.urdf_writer import machine_to_urdf
from gaitopt import cli
import gaitopt.cli.core  # noqa: F401  (cli.core._commands)
from gaitopt.machine import generators as machines
from gaitopt.errors import GaitoptError, ProblemFileError, SolveError
from gaitopt.machine import dump_machine_toml, load_machine, load_urdf, load_urdf_string

import reference as ref

ROOT = Path(__file__).resolve().parent.parent
HEXAPOD_TOML = ROOT / "tests" / "data" / "hexapod.toml"


# --------------------------------------------------------------------------- helpers

def run(capsys, *argv):
    """``main(argv)`` in-process: (exit code, stdout, stderr)."""
    code = cli.main([str(a) for a in argv])
    out, err = capsys.readouterr()
    return code, out, err


def assert_one_line_error(err: str, *words):
    """stderr is exactly one line ``gaitopt: error: ...`` containing every word, and no traceback."""
    lines = err.splitlines()
    assert len(lines) == 1 and err.endswith("\n"), repr(err)
    assert lines[0].startswith("gaitopt: error: "), lines[0]
    assert "Traceback" not in err
    for w in words:
        assert str(w) in lines[0], (w, lines[0])


def edited_toml(tmp_path, old, new, name="m.toml"):
    text = HEXAPOD_TOML.read_text()
    assert old in text, old
    path = tmp_path / name
    path.write_text(text.replace(old, new, 1))
    return path


def two_joint_leg_urdf(tmp_path):
    """The hexapod's URDF with the tibia joint of leg RF fixed: that leg has two moving joints."""
    text = machine_to_urdf(machines.hexapod())
    old = '<joint name="RF_tibia" type="revolute">'
    assert old in text
    path = tmp_path / "two.urdf"
    path.write_text(text.replace(old, '<joint name="RF_tibia" type="fixed">'))
    return path


def no_machine_table(tmp_path):
    path = tmp_path / "p.toml"
    path.write_text("[solver]\nx = 1\n")
    return path


def solo12():
    try:
        return ref.example_robot_urdf("solo_description/robots/solo12.urdf")
    except Exception:  # example-robot-data is a test extra
        pytest.skip("example-robot-data with solo12 is not installed")


# --------------------------------------------------------------------------- check

def test_check_hexapod_toml(capsys):
    code, out, err = run(capsys, "check", HEXAPOD_TOML)
    assert code == 0 and err == ""
    assert "total mass    5.1 kg" in out
    assert "body mass     3 kg" in out
    assert "gravity       (0, 0, -9.81) m/s^2" in out
    assert "6: RF, RM, RH, LF, LM, LH" in out
    names = machines.hexapod().joint_names
    assert len(names) == 18
    for name in names:
        assert name in out, name
    for link in ("body", "RF_coxa_link", "LH_tibia_link"):  # the inertia table
        assert link in out
    assert "0.000229" in out  # tibia iyy
    assert "Traceback" not in out


def test_check_prints_com_at_zero(tmp_path, capsys):
    """Symmetric legs give a CoM at the body origin; a heavy RF tibia moves it by dm * c / M."""
    m = machines.hexapod(body_mass=1.0)
    path = tmp_path / "m.toml"
    path.write_text(dump_machine_toml(m))
    code, out, _ = run(capsys, "check", path)
    assert code == 0
    assert "CoM at q = 0  (0, 0, 0) m in the body frame" in out
    rf = m.legs[0]
    tibia = replace(rf.links[2], inertial=machines.rod_inertial(2.0, 0.15))
    heavy = replace(m, legs=(replace(rf, links=rf.links[:2] + (tibia,)),) + m.legs[1:])
    path.write_text(dump_machine_toml(heavy))
    code, out, _ = run(capsys, "check", path)
    assert code == 0
    # the RF tibia's CoM at q = 0: hip (0.2, -0.1, 0), then 0.05 + 0.10 + 0.075 m along yaw -45 deg
    c = np.array([0.2, -0.1, 0.0]) + 0.225 * np.array([np.sqrt(0.5), -np.sqrt(0.5), 0.0])
    com = (2.0 - 0.12) * c / heavy.total_mass
    assert f"CoM at q = 0  ({com[0]:.4g}, {com[1]:.4g}, 0) m in the body frame" in out


def test_check_machine_written_back_as_toml(tmp_path, capsys):
    path = tmp_path / "cartesian.toml"
    path.write_text(dump_machine_toml(machines.cartesian_hexapod()))
    code, out, err = run(capsys, "check", path)
    assert code == 0 and err == ""
    assert "prismatic" in out and "RF_vertical" in out and "200" in out


def test_check_real_urdf_solo12(capsys):
    path = solo12()
    code, out, err = run(capsys, "check", path)
    assert code == 0 and err == ""
    m = load_urdf(path)
    assert m.n_legs == 4
    assert f"legs          4: {', '.join(m.leg_names)}" in out
    for name in m.joint_names:
        assert name in out
    assert f"total mass    {m.total_mass:.6g} kg" in out


def test_check_problem_file_with_problem_reader(tmp_path, capsys, monkeypatch):
    """The whole problem file is validated and the problem's own summary printed."""
    calls = []

    class Problem:
        def describe(self):
            return "gait: tripod, 2 cycles"

    def load_problem(path):
        calls.append(Path(path))
        if "bad" in Path(path).name:
            raise ProblemFileError("unknown key(s) 'patern'", file=path, key="gait")
        return Problem()

    monkeypatch.setitem(sys.modules, "gaitopt.optimize.problem", types.SimpleNamespace(load_problem=load_problem))
    path = tmp_path / "problem.toml"
    path.write_text(HEXAPOD_TOML.read_text() + '\n[gait]\npattern = "tripod"\n')
    code, out, err = run(capsys, "check", path)
    assert code == 0 and err == "" and calls == [path]
    assert "gait: tripod, 2 cycles" in out and "problem: valid ([machine], [gait] checked)" in out
    bad = tmp_path / "bad.toml"
    bad.write_text(HEXAPOD_TOML.read_text() + '\n[gait]\npatern = "tripod"\n')
    code, out, err = run(capsys, "check", bad)
    assert code == 2 and out == ""
    assert_one_line_error(err, bad, "key 'gait'", "patern")
    # a machine-only file never asks the problem reader
    calls.clear()
    assert run(capsys, "check", HEXAPOD_TOML)[0] == 0 and calls == []


BAD_INPUTS = {
    "malformed TOML": (lambda t: edited_toml(t, "mass = 3.0", "mass = = 3.0"), ("malformed TOML", "line 10")),
    "unknown key": (lambda t: edited_toml(t, '[machine]\n', '[machine]\nspeed = 1\n'),
                    ("key 'machine'", "'speed'")),
    "missing field": (lambda t: edited_toml(t, 'name = "RF_femur"\ntype = "revolute"\n', 'name = "RF_femur"\n'),
                      ("key 'machine.legs[0].joints[1]'", "missing", "'type'")),
    "negative mass": (lambda t: edited_toml(t, "link = { mass = 0.15, rod = 0.10 }",
                                            "link = { mass = -0.15, rod = 0.10 }"),
                      ("key 'machine.legs[0].joints[1].link.mass'", "mass must be >= 0", "-0.15")),
    "2-joint URDF leg": (two_joint_leg_urdf, ("RF_coxa -> RF_femur", "2 moving joints")),
    "missing file": (lambda t: t / "absent.toml", ("absent.toml", "file not found")),
    "unknown extension": (lambda t: t / "m.yaml", ("m.yaml", "unknown machine file type")),
    "no machine table": (no_machine_table, ("p.toml", "no [machine] table")),
}


@pytest.mark.parametrize("case", BAD_INPUTS)
@pytest.mark.parametrize("cmd", ["check", "export-urdf"])
def test_bad_inputs_one_line_exit_2(case, cmd, tmp_path, capsys):
    make, words = BAD_INPUTS[case]
    path = make(tmp_path)
    code, out, err = run(capsys, cmd, path)
    assert code == 2
    assert out == ""
    assert_one_line_error(err, path, *words)


# --------------------------------------------------------------------------- export-urdf

@pytest.mark.parametrize("which", ["hexapod", "cartesian", "mixed"])
def test_export_urdf_file_loads_back_equal(which, tmp_path, capsys):
    m = {"hexapod": machines.hexapod, "cartesian": lambda: machines.cartesian_hexapod(up="y"),
         "mixed": machines.mixed_hexapod}[which]()
    src = tmp_path / "m.toml"
    src.write_text(dump_machine_toml(m))
    out_path = tmp_path / "out" / "m.urdf"
    out_path.parent.mkdir()
    code, out, err = run(capsys, "export-urdf", src, "-o", out_path)
    assert code == 0 and err == ""
    assert out == f"machine {m.name} ({m.n_legs} legs) written as URDF to {out_path}\n"  # where it wrote
    assert load_urdf(out_path) == m == load_machine(src)
    assert sorted(p.name for p in out_path.parent.iterdir()) == ["m.urdf"]  # no temporary left


def test_export_urdf_stdout_and_dash(tmp_path, capsys):
    m = load_machine(HEXAPOD_TOML)
    code, out, err = run(capsys, "export-urdf", HEXAPOD_TOML)
    assert code == 0 and err == ""
    assert load_urdf_string(out) == m
    code, out2, _ = run(capsys, "export-urdf", HEXAPOD_TOML, "-o", "-")
    assert code == 0 and out2 == out


def test_export_urdf_from_real_urdf(tmp_path, capsys):
    path = solo12()
    out_path = tmp_path / "solo.urdf"
    assert run(capsys, "export-urdf", path, "--output", out_path)[0] == 0
    assert load_urdf(out_path) == load_urdf(path)


def test_export_urdf_replaces_atomically_with_umask_permissions(tmp_path, capsys):
    out_path = tmp_path / "m.urdf"
    out_path.write_text("old")
    old = os.umask(0o027)
    try:
        assert run(capsys, "export-urdf", HEXAPOD_TOML, "-o", out_path)[0] == 0
    finally:
        os.umask(old)
    assert load_urdf(out_path) == load_machine(HEXAPOD_TOML)
    assert stat.S_IMODE(out_path.stat().st_mode) == 0o640
    assert [p.name for p in tmp_path.iterdir()] == ["m.urdf"]


def test_export_urdf_unwritable_target_keeps_old_file(tmp_path, capsys):
    missing_dir = tmp_path / "nope" / "m.urdf"
    code, out, err = run(capsys, "export-urdf", HEXAPOD_TOML, "-o", missing_dir)
    assert code == 2 and out == ""
    assert_one_line_error(err, missing_dir, "cannot write")
    # a bad input never touches an existing output
    target = tmp_path / "m.urdf"
    target.write_text("old")
    bad = edited_toml(tmp_path, "mass = 3.0", "mass = -3.0", name="bad.toml")
    code, _, err = run(capsys, "export-urdf", bad, "-o", target)
    assert code == 2 and target.read_text() == "old"
    assert_one_line_error(err, bad, "key 'machine.body.mass'")


# --------------------------------------------------------------------------- the error contract

@pytest.fixture
def extra_command(monkeypatch):
    """Register a command ``boom`` raising the exception class named by its argument."""
    errors = {
        "gaitopt": lambda: GaitoptError("bad thing\nsecond line", file="x.toml", key="gait.period"),
        "solve": lambda: SolveError("infeasible after 3 iterations", report={"status": "infeasible"}),
        "os": lambda: PermissionError(13, "Permission denied", "/root/x"),
        "interrupt": lambda: KeyboardInterrupt(),
        "bug": lambda: ZeroDivisionError("a real bug"),
        "none": None,
    }

    def run_boom(args):
        make = errors[args.what]
        if make is None:
            return 3
        raise make()

    def add_boom(sub):
        p = sub.add_parser("boom", help="raise an error")
        p.add_argument("what", choices=list(errors))
        p.set_defaults(run=run_boom)
        return p

    monkeypatch.setitem(cli.core._commands, "boom", add_boom)


@pytest.mark.parametrize("what, code, words", [
    ("gaitopt", 2, ("x.toml: key 'gait.period': bad thing second line",)),
    ("solve", 1, ("infeasible after 3 iterations",)),
    ("os", 2, ("/root/x: Permission denied",)),
    ("interrupt", 130, ("interrupted",)),
])
def test_handled_errors_exit_codes(extra_command, capsys, what, code, words):
    got, out, err = run(capsys, "boom", what)
    assert got == code and out == ""
    assert_one_line_error(err, *words)


def test_return_value_is_exit_code_and_bugs_keep_their_traceback(extra_command, capsys):
    assert run(capsys, "boom", "none")[0] == 3
    with pytest.raises(ZeroDivisionError):
        cli.main(["boom", "bug"])
    with pytest.raises(GaitoptError):  # --traceback shows handled errors in full
        cli.main(["--traceback", "boom", "gaitopt"])


def test_exit_code_table_is_by_most_specific_class(monkeypatch):
    assert cli.exit_code(SolveError("x")) == 1
    assert cli.exit_code(ProblemFileError("x")) == 2
    assert cli.exit_code(FileNotFoundError("x")) == 2
    assert cli.exit_code(ValueError("x")) is None
    monkeypatch.setitem(cli.EXIT_CODES, ProblemFileError, 4)
    assert cli.exit_code(ProblemFileError("x")) == 4 and cli.exit_code(GaitoptError("x")) == 2


def test_command_names_are_unique():
    with pytest.raises(ValueError, match="twice"):
        cli.command("check")(lambda sub: None)
    assert list(cli.core._commands)[:2] == ["check", "export-urdf"]


def test_usage_errors(capsys):
    code, out, err = run(capsys)
    assert code == 2 and "a command is required" in err
    code, _, err = run(capsys, "frobnicate")
    assert code == 2 and "invalid choice" in err and "Traceback" not in err
    code, _, err = run(capsys, "check")
    assert code == 2 and "FILE" in err
    code, out, _ = run(capsys, "--help")
    assert code == 0 and "check" in out and "export-urdf" in out
    code, out, _ = run(capsys, "check", "--help")
    assert code == 0 and "URDF" in out


# --------------------------------------------------------------------------- a real process

def test_subprocess_errors_are_one_line_without_traceback(tmp_path):
    env = dict(os.environ, PYTHONPATH=str(ROOT / "src"))
    bad = edited_toml(tmp_path, "link = { mass = 0.15, rod = 0.10 }", "link = { mass = -0.15, rod = 0.10 }")
    for argv, words in [
        (["check", str(bad)], (bad, "key 'machine.legs[0].joints[1].link.mass'", "mass must be >= 0")),
        (["export-urdf", str(two_joint_leg_urdf(tmp_path))], ("two.urdf", "RF_coxa -> RF_femur")),
    ]:
        res = subprocess.run([sys.executable, "-m", "gaitopt", *argv], capture_output=True, text=True,
                             env=env, cwd=ROOT, timeout=120)
        assert res.returncode == 2, res.stderr
        assert res.stdout == ""
        assert_one_line_error(res.stderr, *words)
    res = subprocess.run([sys.executable, "-m", "gaitopt", "check", str(HEXAPOD_TOML)], capture_output=True,
                         text=True, env=env, cwd=ROOT, timeout=120)
    assert res.returncode == 0 and res.stderr == "" and "5.1 kg" in res.stdout


def test_version_is_the_installed_metadata():
    """``gaitopt --version`` prints the package constant, which must be the installed distribution's version."""
    import importlib.metadata

    import gaitopt
    from gaitopt.cli.core import build_parser

    assert gaitopt.__version__ == importlib.metadata.version("gaitopt")
    with pytest.raises(SystemExit) as e:
        build_parser().parse_args(["--version"])
    assert e.value.code == 0


# --------------------------------------------------------------------------- what the user reads

PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"


def test_check_takes_set_like_solve(tmp_path, capsys):
    """``check FILE --set`` validates the problem with the overrides (a refused value names its key)."""
    code, out, err = run(capsys, "check", PROBLEM)
    assert code == 0 and err == "" and "stride 0.1 m" in out
    assert "problem: valid (name, description, [machine], [gait], [constraints], [cost], [solver] checked)" in out
    code, out, err = run(capsys, "check", PROBLEM, "--set", "gait.speed=0.05", "--set", "gait.step_height=0.02")
    assert code == 0 and err == "" and "stride 0.05 m" in out and "stride 0.1 m" not in out
    assert "checked; with 2 --set overrides)" in out
    code, out, err = run(capsys, "check", PROBLEM, "--set", "gait.speed=-1")
    assert code == 2 and out == ""
    assert_one_line_error(err, "hexapod_tripod.toml", "key 'gait.speed'")
    # a machine file takes machine.* keys, and nothing else; a URDF takes none
    code, out, err = run(capsys, "check", HEXAPOD_TOML, "--set", "machine.gravity=[0, 0, -3.7]")
    assert code == 0 and err == "" and "gravity       (0, 0, -3.7) m/s^2" in out
    code, out, err = run(capsys, "check", HEXAPOD_TOML, "--set", "gait.speed=0.1")
    assert code == 2 and out == ""
    assert_one_line_error(err, "hexapod.toml", "key 'gait.speed'", "machine.* keys only")
    urdf = tmp_path / "m.urdf"
    urdf.write_text(machine_to_urdf(machines.hexapod()))
    code, out, err = run(capsys, "check", urdf, "--set", "machine.gravity=[0, 0, -3.7]")
    assert code == 2 and out == ""
    assert_one_line_error(err, "m.urdf", "--set applies to the keys of a TOML")


def test_help_texts_give_the_folders_written(capsys):
    code, out, _ = run(capsys, "analyze", "--help")
    text = " ".join(out.split())
    assert code == 0 and "default results/<name>_nominal/" in text and "results/<name>-<6 hex digits>_nominal/" in text
    code, out, _ = run(capsys, "solve", "--help")
    text = " ".join(out.split())
    assert code == 0 and "default results/<name>/" in text and "results/<name>-<6 hex digits>/" in text
    code, out, _ = run(capsys, "simulate", "--help")
    text = " ".join(out.split())
    assert code == 0 and "at least 90 % of the planned distance" in text and "%%" not in out
    assert "RESULT_DIR.simulation/" in text
    code, out, _ = run(capsys, "export", "--help")
    assert code == 0 and "RESULT_DIR.export/plan_<RATE>hz.<format>" in " ".join(out.split())


def test_verify_prints_ratios_without_a_dangling_unit(tmp_path, capsys):
    """``gaitopt verify`` prints the items of the main job's own dense check (its summary's numbers) with no
    dangling unit; a plan record whose tilt bound is lowered below the plan's worst tilt fails there, by the
    difference, with exit 1 and one line."""
    import shutil

    result = tmp_path / "tripod"
    shutil.copytree(ROOT / "results" / "hexapod_tripod", result)
    summary = json.loads((result / "summary.json").read_text())
    items = {item["name"]: item for item in summary["dense_check"]["items"]}
    code, out, err = run(capsys, "verify", result)
    assert code == 0 and err == ""
    lines = out.splitlines()
    fr, fn = items["friction"], items["normal force"]
    friction = next(line for line in lines if line.strip().startswith("friction:"))
    assert friction.strip() == (f"friction: worst {fr['value']:.4g} ({fr['where']}, t={fr['time']:.4g} s) against 1: "
                                f"margin {-fr['excess']:.3g}, holds")
    assert (f"normal force: worst {fn['value']:.4g} N ({fn['where']}, t={fn['time']:.4g} s) against 2 N: "
            f"margin {-fn['excess']:.3g} N, holds") in out
    assert not [line for line in lines if " ," in line or " :" in line or line != line.rstrip()]
    tilt = items["body tilt"]
    bound = round(tilt["value"] - 0.01, 6)
    summary["plan"]["attitude_bound"] = bound
    (result / "summary.json").write_text(json.dumps(summary))
    code, out, err = run(capsys, "verify", result)
    assert code == 1 and (f"body tilt: worst {tilt['value']:.4g} rad (body, t={tilt['time']:.4g} s) against "
                          f"{bound:.4g} rad: excess 0.01 rad, VIOLATED") in out
    assert_one_line_error(err, "the plan does not hold between its nodes: body tilt passes its bound by 0.01 rad",
                          f"at t={tilt['time']:.4g} s (body)")


def test_check_item_of_a_pulling_foot_says_so():
    from gaitopt.results.checks import CheckItem

    item = CheckItem("friction", float("inf"), 1.0, float("inf"), 0.01, "", "LH", 0.25, False, "pulls, F_n = -1.42 N")
    assert item.describe() == "friction: pulls, F_n = -1.42 N (LH, t=0.25 s): outside every friction cone, VIOLATED"
    ok = CheckItem("friction", 0.5, 1.0, -0.5, 0.01, "", "LH", 0.25, True)
    assert ok.describe() == "friction: worst 0.5 (LH, t=0.25 s) against 1: margin 0.5, holds"


def test_analyze_of_a_pulling_foot_prints_its_normal_force(tmp_path, capsys):
    """The body's centre of mass far ahead of the front feet: the hind feet pull in the nominal program."""
    import re

    machine = HEXAPOD_TOML.read_text().replace("box = [0.40, 0.20, 0.08]", "box = [0.40, 0.20, 0.08]\ncom = [0.35, 0, 0]")
    text = re.sub(r"^machine = .*\n", "", PROBLEM.read_text(), flags=re.M) + "\n" + machine
    path = tmp_path / "pull.toml"
    path.write_text(text)
    code, out, err = run(capsys, "analyze", path, "--no-plots", "--out", tmp_path / "nominal",
                         "--set", "solver.nodes_per_phase=2")
    assert code == 0, err
    assert "inf" not in out.replace("info", "")
    row = next(line for line in out.splitlines() if "worst friction-cone usage" in line)
    fn = float(re.search(r"pulls, F_n = (-[0-9.]+) N", row).group(1))
    assert "leg LH pulls" in row and fn < 0
    assert re.search(r"friction: pulls, F_n = -[0-9.]+ N \(LH, t=0 s\): outside every friction cone, VIOLATED", out)
    from gaitopt.results.result import load_result

    res = load_result(tmp_path / "nominal")
    assert res.normal_force[0, res.machine.leg_index("LH")] == pytest.approx(fn, abs=0.006)


def test_wrong_example_robot_data_path_names_the_path_and_the_robots(tmp_path, capsys):
    from gaitopt.machine.urdf import example_robot_data_root

    root = example_robot_data_root()
    if root is None:
        pytest.skip("example-robot-data is not installed")
    assert (root / "go1_description" / "urdf" / "go1.urdf").is_file()
    code, out, err = run(capsys, "check", "example-robot-data:go7_description/urdf/go7.urdf")
    assert code == 2 and out == ""
    assert_one_line_error(err, f"tried {root / 'go7_description/urdf/go7.urdf'}", "the robot folders there: ",
                          "a1_description", "go1_description, go2_description", "solo_description")
    assert err.startswith("gaitopt: error: example-robot-data:go7_description/urdf/go7.urdf: no such file")
    problem = tmp_path / "p.toml"  # from a problem file: the file and its key
    problem.write_text(PROBLEM.read_text().replace('machine = "machines/hexapod.toml"',
                                                   'machine = "example-robot-data:go7_description/urdf/go7.urdf"'))
    code, out, err = run(capsys, "check", problem)
    assert code == 2
    assert_one_line_error(err, f"{problem}: key 'machine': no such file in example-robot-data: tried {root}")
    code, out, err = run(capsys, "check", "example-robot-data:go1_description/urdf/go2.urdf")
    assert code == 2
    assert_one_line_error(err, f"tried {root / 'go1_description/urdf/go2.urdf'}",
                          "the URDF files of go1_description: go1_description/urdf/go1.urdf")


def test_long_values_are_cut_in_error_messages(tmp_path, capsys):
    from gaitopt.errors import shorten

    text = HEXAPOD_TOML.read_text().replace('name = "hexapod"', 'name = "' + "x" * 5000 + '"')
    path = tmp_path / "long.toml"
    path.write_text(text[:text.index('[[machine.legs]]\nname = "RH"')])  # two legs: refused, naming the machine
    code, out, err = run(capsys, "check", path)
    assert code == 2 and out == ""
    assert_one_line_error(err, str(path), "machine 'xxxxxxxxxx", "...[5003 characters]...", "needs at least 4 legs")
    assert len(err) < 600
    assert shorten("a " + "y" * 300 + " b") == "a " + "y" * 200 + "...[300 characters]..." + "y" * 20 + " b"
    assert shorten("short words stay") == "short words stay"
    long = " ".join(["word"] * 2000)
    assert len(shorten(long)) < 3100 and "[9999 characters in all]" in shorten(long)


def _tree(folder: Path) -> dict:
    return {p.relative_to(folder).as_posix(): p.read_bytes() for p in sorted(folder.rglob("*")) if p.is_file()}


def test_derived_outputs_go_beside_the_result_never_into_it(tmp_path, capsys, monkeypatch):
    """export and simulate (without -o / --out) and plot --out leave a (committed) result folder as it was."""
    import shutil

    monkeypatch.chdir(tmp_path)
    result = Path("results") / "hexapod_tripod"
    shutil.copytree(ROOT / result, tmp_path / result)
    before = _tree(tmp_path / result)
    code, out, err = run(capsys, "export", result, "--rate", "20")
    assert code == 0 and err == ""
    assert out == "plan at 20 Hz written to results/hexapod_tripod.export/plan_20hz.csv\n"
    # 21 instants at 20 Hz over the 1 s cycle; its 11 nodes (0.1 s apart) are among them, and every node but the
    # first comes twice, its left limit first (the end of the interval before it)
    assert len((tmp_path / "results/hexapod_tripod.export/plan_20hz.csv").read_text().splitlines()) == 1 + 21 + 10
    code, out, err = run(capsys, "export", result, "--rate", "10", "--format", "json")
    assert code == 0 and (tmp_path / "results/hexapod_tripod.export/plan_10hz.json").is_file()
    code, out, err = run(capsys, "plot", result, "--no-animation", "--format", "svg", "--out", "results/redrawn")
    assert code == 0 and err == "" and out.split() == [f"results/redrawn/{n}" for n in (
        "force_profiles.svg", "foot_reactions.svg", "gait_diagram.svg", "body_motion.svg", "cost_profile.svg",
        "torque_speed.svg", "report.html")]
    shutil.copytree(ROOT / result, tmp_path / "results" / "other")
    code, out, err = run(capsys, "plot", result, "--out", "results/other")  # no result's plots into another one
    assert code == 2
    assert_one_line_error(err, "results/other", "holds another result")
    assert _tree(tmp_path / result) == before
    pytest.importorskip("mujoco")
    code, out, err = run(capsys, "simulate", result, "--cycles", "1")
    assert code == 0 and err == "" and "(report in results/hexapod_tripod.simulation)" in out
    assert sorted(os.listdir(tmp_path / "results/hexapod_tripod.simulation")) == ["simulation.json", "tracking.png"]
    assert _tree(tmp_path / result) == before  # nothing written into the result folder


def test_readme_commands_write_only_where_git_ignores():
    """Every file the README's command examples write is ignored by git (git status stays clean), and none
    writes into the committed result folder."""

    text = (ROOT / "README.md").read_text()
    block = text.split("## Using it", 1)[1].split("```sh", 1)[1].split("```", 1)[0]
    lines = [line.split("#")[0].strip() for line in block.strip().splitlines()]
    written = []
    for line in lines:
        words = line.split()
        if words[:2] == ["gaitopt", "export"] or words[:2] == ["gaitopt", "simulate"]:
            if "-o" not in words and "--out" not in words:
                written.append(words[2].rstrip("/") + (".export/x.csv" if words[1] == "export" else ".simulation/x"))
        if words[:2] == ["gaitopt", "analyze"]:
            written.append("results/" + Path(words[2]).stem + "_nominal/x")
        if words[:2] == ["gaitopt", "solve"]:
            written.append("results/" + Path(words[2]).stem + "-abcdef/x")
        if words[:2] == ["gaitopt", "plot"]:
            assert "--out" in words, line  # redrawn elsewhere: the committed plots stay as solved
        for flag in ("-o", "--out"):
            if flag in words:
                written.append(words[words.index(flag) + 1] + ("/x" if flag == "--out" else ""))
    assert len(written) >= 5, written
    assert not [w for w in written if w.startswith("results/hexapod_tripod/")]
    out = subprocess.run(["git", "check-ignore", "--no-index", *written], cwd=ROOT, capture_output=True, text=True)
    assert sorted(out.stdout.split()) == sorted(written), (written, out.stdout, out.stderr)
    kept = subprocess.run(["git", "check-ignore", "--no-index", "results/hexapod_tripod/summary.json"], cwd=ROOT,
                          capture_output=True, text=True)
    assert kept.returncode == 1  # the committed result stays tracked
