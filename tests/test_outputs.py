"""What a user gets out of a solve: the result folder, report.html (checked in a real headless browser),
plot options, progress without a terminal, reproducible files, and the machine paths of problem files."""
from __future__ import annotations

import json
import re
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image

import gaitopt
from gaitopt import cli
from gaitopt.errors import ProblemFileError

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
GAITOPT = [sys.executable, "-m", "gaitopt"]
SMALL = ["--set", "gait.step_height=0.03", "--fps", "6", "--width", "480", "--dpi", "60"]  # the file's value


def run(argv, cwd, **kw):
    env = {**os.environ, "MPLBACKEND": "Agg"}
    return subprocess.run(GAITOPT + [str(a) for a in argv], cwd=cwd, capture_output=True, text=True, env=env,
                          timeout=600, **kw)


@pytest.fixture(scope="module")
def job(tmp_path_factory):
    """The main job (with a --set of the file's own value), solved twice from a fresh folder, stderr a pipe."""
    cwd = tmp_path_factory.mktemp("job")
    first = run(["solve", PROBLEMS / "hexapod_tripod.toml", *SMALL], cwd)
    assert first.returncode == 0, first.stderr
    folders = sorted((cwd / "results").iterdir())
    snapshot = {p.name: p.read_bytes() for p in folders[0].iterdir()}
    second = run(["solve", PROBLEMS / "hexapod_tripod.toml", *SMALL], cwd)
    assert second.returncode == 0, second.stderr
    nominal = run(["analyze", PROBLEMS / "hexapod_tripod.toml", *SMALL, "--no-plots"], cwd)
    assert nominal.returncode == 0, nominal.stderr
    return cwd, folders, first, second, snapshot


# ------------------------------------------------------------------------------ result folder

@pytest.mark.slow  # the main job's solves (the module's fixture)
def test_overrides_get_their_own_folder_named_in_the_output(job, tmp_path):
    cwd, folders, first, _, _ = job
    assert [p.name for p in folders] == ["hexapod_tripod-" + folders[0].name.split("-")[1]]
    assert len(folders[0].name.split("-")[1]) == 6
    assert f"result written to {folders[0]}" in first.stdout
    other = run(["analyze", PROBLEMS / "hexapod_tripod.toml", "--set", "gait.speed=0.08", "--no-plots"], cwd)
    assert other.returncode == 0, other.stderr
    names = sorted(p.name for p in (cwd / "results").iterdir())
    assert len(names) == 3 and folders[0].name + "_nominal" in names  # the fixture's analyze, and this one
    assert len({n.split("-")[1].split("_")[0] for n in names}) == 2


@pytest.mark.slow  # the main job's solves (the module's fixture)
def test_rerun_reproduces_every_committed_file_byte_for_byte(job):
    _, folders, _, _, snapshot = job
    now = {p.name: p.read_bytes() for p in folders[0].iterdir()}
    assert set(now) == set(snapshot) >= {"summary.json", "trajectory.csv", "report.html", "animation.gif",
                                         "timing.json", "force_profiles.png"}
    differ = sorted(n for n in now if now[n] != snapshot[n])
    assert differ == ["timing.json"]  # only wall-clock timings differ, and they are kept apart
    doc = json.loads(now["summary.json"])
    assert "wall_time" not in doc["solver"] and "build_time" not in doc["solver"]
    timing = json.loads(now["timing.json"])["solver"]
    assert timing["wall_time"] > 0 and timing["build_time"] > 0
    back = gaitopt.load_result(folders[0])
    assert back.summary["solver"]["wall_time"] == timing["wall_time"]


def test_timing_file_is_not_committed():
    out = subprocess.run(["git", "check-ignore", "results/hexapod_tripod/timing.json"], cwd=ROOT,
                         capture_output=True, text=True)
    assert out.returncode == 0 and "timing.json" in out.stdout


@pytest.mark.slow  # the main job's solves (the module's fixture)
def test_progress_lines_without_a_terminal(job):
    _, _, first, _, _ = job
    lines = first.stderr.strip().splitlines()
    assert re.fullmatch(r"gaitopt: hexapod_tripod: building the NLP \.\.\. \[\d+ s\]", lines[0]), lines[0]
    iters = [ln for ln in lines if ": iteration " in ln]
    its = [int(ln.split("iteration ")[1].split(",")[0].split()[0]) for ln in iters]  # "iteration 5 of at most 500,"
    assert its[:3] == [0, 5, 10] and all(i % 5 == 0 for i in its) and len(its) >= 3
    assert all(ln.startswith("gaitopt: hexapod_tripod: iteration") for ln in iters)
    assert "\x1b[" not in first.stderr  # plain text, no terminal escapes


@pytest.mark.slow  # the main job's solves (the module's fixture)
def test_summary_holds_nominal_profile_and_bounds(job):
    _, folders, _, _, _ = job
    res = gaitopt.load_result(folders[0])
    nominal = res.summary["nominal"]
    assert len(nominal["cost_density"]) == res.n_nodes
    analyzed = gaitopt.load_result(folders[0].with_name(folders[0].name + "_nominal"))  # gaitopt analyze
    np.testing.assert_allclose(nominal["cost_density"], analyzed.cost_density, rtol=1e-6)
    # the nominal integral as the headline's: the trapezoid over the nominal plan at every instant, which
    # gaitopt analyze computes by its own path (the NLP's initial guess as a result); its quadrature too
    assert nominal["source"] == "dense"
    assert nominal["integral_J"] == pytest.approx(analyzed.summary["headline"]["integral_J"], rel=1e-9)
    assert nominal["integral_J_quadrature"] == pytest.approx(analyzed.summary["solver"]["integral_J"], rel=1e-12)
    assert nominal["integral_J"] > res.integral_J() == res.summary["headline"]["integral_J"]
    # between the nodes too, at the plots' instants: every phase to its end, both sides of every switch
    t = np.asarray(nominal["dense"]["time"])
    assert t[-1] == res.time[-1] and np.sum(t == 0.5) == 2  # the tripod's switch at 0.5 s: both sides
    assert res.summary["bounds"]["min_normal_force"] == 2.0
    lo, hi = res.summary["bounds"]["body_height"]
    assert hi - lo == pytest.approx(0.04)


@pytest.mark.slow  # the main job's solves (the module's fixture)
def test_animation_size_and_frames(job):
    _, folders, _, _, _ = job
    with Image.open(folders[0] / "animation.gif") as im:
        assert im.size == (480, 288) and im.n_frames == 7  # 1 s at 6 frames/s, both ends


@pytest.mark.slow  # the main job's solves (the module's fixture)
def test_plot_command_formats_and_options(job, tmp_path):
    _, folders, _, _, _ = job
    copy = tmp_path / "copy"
    shutil.copytree(folders[0], copy)
    out = run(["plot", copy, "--format", "svg", "--no-animation"], tmp_path)
    assert out.returncode == 0, out.stderr
    written = [Path(p).name for p in out.stdout.split()]
    assert written == ["force_profiles.svg", "foot_reactions.svg", "gait_diagram.svg", "body_motion.svg",
                       "cost_profile.svg", "torque_speed.svg", "report.html"]
    assert (copy / "body_motion.svg").read_text().lstrip().startswith("<?xml")
    out = run(["plot", copy, "--dpi", "50", "--width", "900", "--fps", "3", "--view", "top"], tmp_path)
    assert out.returncode == 0, out.stderr
    with Image.open(copy / "animation.gif") as im:
        assert im.size == (900, 540) and im.n_frames == 4
    with Image.open(copy / "cost_profile.png") as im:
        assert im.width == 450  # 9 in at 50 dpi
    bad = run(["plot", copy, "--format", "jpg"], tmp_path)
    assert bad.returncode == 2 and "invalid choice" in bad.stderr


def test_solve_command_writes_the_whole_folder(tmp_path):
    """The main job's command at one node per phase (what the slow tier checks on the job above, in the fast
    tier): the result folder with its data, plots, animation and report.html, the nominal program beside it in
    the summary, and the result named on stdout."""
    out = run(["solve", PROBLEMS / "hexapod_tripod.toml", "--set", "solver.nodes_per_phase=1", "--fps", "2",
               "--width", "240", "--dpi", "40", "--out", tmp_path / "r"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert f"result written to {tmp_path / 'r'}" in out.stdout
    names = {p.name for p in (tmp_path / "r").iterdir()}
    assert names >= {"trajectory.csv", "summary.json", "timing.json", "animation.gif", "report.html",
                     "force_profiles.png", "torque_speed.png"}
    res = gaitopt.load_result(tmp_path / "r")
    assert res.n_nodes == 3 and res.summary["solver"]["success"]
    assert len(res.summary["nominal"]["cost_density"]) == res.n_nodes
    with Image.open(tmp_path / "r" / "animation.gif") as im:
        assert im.size == (240, 144) and im.n_frames == 3  # 1 s at 2 frames/s, both ends
    text = (tmp_path / "r" / "report.html").read_text()
    assert text.count("data:image/png;base64,") == 6 and text.count("data:image/gif;base64,") == 1


# ------------------------------------------------------------------------------ report.html in a browser

@pytest.mark.slow  # the main job's solves (the module's fixture)
def test_report_is_self_contained(job):
    _, folders, _, _, _ = job
    text = (folders[0] / "report.html").read_text()
    assert text.count("data:image/png;base64,") == 6 and text.count("data:image/gif;base64,") == 1
    assert "hexapod_tripod" in text and "Solve_Succeeded" in text
    assert "http://" not in text and "https://" not in text  # nothing to fetch
    assert "body tilt" in text  # the optimum leans on the tilt bound: listed as active


CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")


def _chromium(*args, cwd):
    prof = cwd / "profile"
    prof.mkdir(exist_ok=True)
    cmd = [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--disable-background-networking",
           "--disable-component-update", "--disable-sync", "--no-first-run", f"--user-data-dir={prof}", *args]
    return subprocess.run(cmd, cwd=cwd, capture_output=True, text=True, timeout=120)


@pytest.mark.slow  # the main job's solves (the module's fixture)
@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed")
def test_report_renders_in_headless_chromium(job, tmp_path):
    _, folders, _, _, _ = job
    page = folders[0] / "report.html"
    shot = tmp_path / "report.png"
    out = _chromium(f"--screenshot={shot}", "--window-size=1200,2000", page.as_uri(), cwd=tmp_path)
    assert shot.is_file(), out.stderr
    with Image.open(shot) as im:
        assert im.size == (1200, 2000)
        px = np.asarray(im.convert("RGB"), dtype=float)
    assert px[:200].std() > 10  # the heading and the summary table, not a blank page
    colours = {tuple(c) for c in px[1000:2000:7, 100:1100:7].astype(int).reshape(-1, 3)}
    assert len(colours) > 50  # the first plot (coloured curves, shading) is drawn
    # every embedded image decodes in the browser: a copy of the page counts them into the DOM
    probe = tmp_path / "probe.html"
    probe.write_text(page.read_text().replace(
        "</body>", "<script>window.onload = () => { const i = [...document.images]; document.body.insertAdjacentHTML("
        "'beforeend', `<p id='probe'>${i.filter(x => x.complete && x.naturalWidth > 0).length}/${i.length}</p>`); }"
        "</script></body>"))
    out = _chromium("--dump-dom", "--virtual-time-budget=5000", probe.as_uri(), cwd=tmp_path)
    assert "<p id=\"probe\">7/7</p>" in out.stdout, out.stdout[-500:]


# ------------------------------------------------------------------------------ machines of problem files

@pytest.mark.parametrize("name", ["paper_example", "hexapod_tripod", "quadruped_crawl"])
def test_export_urdf_and_load_machine_of_problem_files(name, tmp_path, capsys):
    out = tmp_path / f"{name}.urdf"
    assert cli.main(["export-urdf", str(PROBLEMS / f"{name}.toml"), "-o", str(out)]) == 0
    m = gaitopt.load_machine(PROBLEMS / f"{name}.toml")
    assert gaitopt.load_machine(out) == m
    assert m == gaitopt.load_problem(PROBLEMS / f"{name}.toml").machine


def test_problem_with_relative_urdf_machine(tmp_path):
    urdf = tmp_path / "robots" / "hex.urdf"
    urdf.parent.mkdir()
    assert cli.main(["export-urdf", str(PROBLEMS / "hexapod_tripod.toml"), "-o", str(urdf)]) == 0
    text = (PROBLEMS / "hexapod_tripod.toml").read_text().replace('"machines/hexapod.toml"', '"robots/hex.urdf"')
    (tmp_path / "p.toml").write_text(text)
    m = gaitopt.load_machine(tmp_path / "p.toml")
    assert m == gaitopt.load_machine(urdf) and m.n_legs == 6


def test_copied_problem_file_says_where_it_looked(tmp_path, capsys):
    shutil.copy(PROBLEMS / "hexapod_tripod.toml", tmp_path / "mine.toml")
    with pytest.raises(ProblemFileError) as e:
        gaitopt.load_machine(tmp_path / "mine.toml")
    msg = str(e.value)
    assert str(tmp_path / "mine.toml") in msg and "key 'machine'" in msg
    assert "relative to the problem file" in msg and str(tmp_path / "machines" / "hexapod.toml") in msg
    assert "copy the machine file there" in msg
    for cmd in ("check", "export-urdf", "analyze"):
        assert cli.main([cmd, str(tmp_path / "mine.toml")]) == 2
        err = capsys.readouterr().err.strip().splitlines()
        assert len(err) == 1 and "relative to the problem file" in err[0]


# ------------------------------------------------------------------------------ speed

def test_negative_speed_is_refused_with_the_way_to_walk_backwards(capsys):
    assert cli.main(["analyze", str(PROBLEMS / "hexapod_tripod.toml"), "--set", "gait.speed=-0.1"]) == 2
    err = capsys.readouterr().err
    assert "key 'gait.speed'" in err and "backwards" in err and "gait.forward" in err
    p = gaitopt.load_problem(PROBLEMS / "hexapod_tripod.toml", ["gait.speed=0.1", "gait.forward=[-1, 0, 0]"])
    travel = p.program.stride_vector
    assert travel[0] == pytest.approx(-0.1) and abs(travel[1]) < 1e-12


def test_unreachable_speed_blames_the_key_the_user_set(capsys):
    assert cli.main(["analyze", str(PROBLEMS / "hexapod_tripod.toml"), "--set", "gait.speed=5"]) == 2
    err = capsys.readouterr().err
    assert "key 'gait.speed'" in err and "gait.step_length" not in err and "cannot reach" in err
    with pytest.raises(ProblemFileError, match=r"key 'gait\.step_length'.*cannot reach"):
        gaitopt.load_problem(PROBLEMS / "hexapod_tripod.toml", {"gait.speed": None, "gait.step_length": 5.0})


# ------------------------------------------------------------------------------ export

@pytest.mark.slow  # the main job's solves (the module's fixture)
def test_export_at_controller_rate(job, tmp_path):
    _, folders, _, _, _ = job
    res = gaitopt.load_result(folders[0])
    out = run(["export", folders[0], "--rate", "250", "-o", tmp_path / "plan.csv"], tmp_path)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip() == f"plan at 250 Hz written to {tmp_path / 'plan.csv'}"
    import csv

    with open(tmp_path / "plan.csv") as f:
        rows = list(csv.reader(f))
    header, data = rows[0], np.array(rows[1:], dtype=float)
    # 0 .. 1 s inclusive, and a second row at each of the 10 nodes after the first (all on the 4 ms grid)
    assert header == list(res.columns()) and len(data) == 251 + 10
    col = {h: data[:, i] for i, h in enumerate(header)}
    step = np.diff(col["time"])
    np.testing.assert_allclose(step[step > 0], 0.004, rtol=1e-9)
    np.testing.assert_array_equal(col["time"][1:][step == 0], res.time[1:])  # both sides of every node
    # stance flags: the tripod switches at 0.5 s: the left limit in the old set, then the new set
    k = int(np.flatnonzero(np.isclose(col["time"], 0.5))[0])
    assert col["time"][k + 1] == col["time"][k] == 0.5
    assert col["stance_RF"][k] == 0 and col["stance_RF"][k + 1] == 1 and col["stance_RM"][k + 1] == 0
    # at the node instants the export equals the node rows (the same plan, its own dynamics)
    nodes = run(["export", folders[0], "--rate", "10", "--format", "npz", "-o", tmp_path / "n.npz"], tmp_path)
    assert nodes.returncode == 0, nodes.stderr
    z = np.load(tmp_path / "n.npz")
    meta = json.loads(str(z["__meta__"]))
    assert meta["rate_hz"] == 10.0 and meta["legs"] == list(res.machine.leg_names)
    cols = res.columns()
    np.testing.assert_array_equal(z["time"], np.repeat(res.time, 2)[1:])  # every node twice but the first
    for name in ("base_x", "base_z", "base_roll", "base_vx", "RM_femur_q", "RM_femur_dq", "LH_tibia_gdf", "LF_Fz"):
        right = z[name][0::2]  # the right side of every node, the start of its interval
        np.testing.assert_allclose(right[:-1], cols[name][:-1], rtol=1e-6, atol=1e-7, err_msg=name)
    for name in ("base_x", "base_z", "base_roll", "base_vx", "RM_femur_q"):  # the left limits: continuous
        np.testing.assert_allclose(z[name][1::2], cols[name][1:], rtol=1e-6, atol=1e-7, err_msg=name)
    js = run(["export", folders[0], "--rate", "5", "--format", "json"], tmp_path)
    assert js.returncode == 0, js.stderr
    beside = folders[0].with_name(folders[0].name + ".export")  # the default: beside the result, not in it
    assert js.stdout.strip() == f"plan at 5 Hz written to {beside / 'plan_5hz.json'}"
    doc = json.loads((beside / "plan_5hz.json").read_text())
    assert doc["n_rows"] == 21 and len(doc["columns"]["LM_tibia_gdf"]) == 21  # the 5 Hz instants are nodes
    assert not (folders[0] / "plan_5hz.json").exists()
    shutil.rmtree(beside)


@pytest.mark.slow  # the main job's solves (the module's fixture)
@pytest.mark.parametrize("argv, words", [
    (["--rate", "0"], "rate must be a finite number"),
    (["--rate", "nan"], "rate must be a finite number"),
    (["--rate", "1e9"], "more than"),
    (["--rate", "10", "-o", "/nonexistent/dir/x.csv"], "cannot write"),
])
def test_export_bad_input_one_line(job, tmp_path, argv, words):
    _, folders, _, _, _ = job
    out = run(["export", folders[0], *argv], tmp_path)
    assert out.returncode == 2 and len(out.stderr.strip().splitlines()) == 1 and words in out.stderr
