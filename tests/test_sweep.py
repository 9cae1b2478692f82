"""Parameter sweeps: process pool and Dask agree, resumption after interrupts and kills, summaries, reuse, CLI."""
from __future__ import annotations

import concurrent.futures as cf
import csv
import json
import math
import multiprocessing as mp
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from gaitopt import cli
from gaitopt.sweeps import engine as sweep_module
from gaitopt.errors import SweepError
from gaitopt.optimize.problem import load_problem
from gaitopt.results.result import load_result
from gaitopt.sweeps.engine import clear_cache, make_points, parse_spec, rebuild_summary, sweep

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"
FAST = ["solver.nodes_per_phase=2"]
SPEEDS = {"gait.speed": [0.05, 0.1, 0.15]}
KEYS = ("index", "point", "gait.speed", "status", "success")


@pytest.fixture(scope="module")
def problem():
    return load_problem(PROBLEM, FAST)


@pytest.fixture(scope="module")
def pool_sweep(problem, tmp_path_factory):
    """Three speeds through the default process pool with two workers."""
    return sweep(problem, SPEEDS, out=tmp_path_factory.mktemp("pool") / "speeds", workers=2, progress=False)


def point_dirs(d: Path) -> list:
    return sorted(p.name for p in d.iterdir() if p.is_dir() and p.name.startswith("point_"))


def assert_complete_once(d: Path, n: int):
    """Every point has exactly one complete folder; nothing partial is left; summary rows == points."""
    names = point_dirs(d)
    assert names == [f"point_{i:04d}" for i in range(n)]
    assert all((d / name / "summary.json").is_file() for name in names)
    assert not [p for p in d.iterdir() if p.name.endswith((".partial", ".old"))]
    with open(d / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["point"] for r in rows] == names
    assert all(r["status"] == "Solve_Succeeded" for r in rows)


def one_line_error(err: str):
    lines = err.splitlines()
    assert len(lines) == 1 and lines[0].startswith("gaitopt: error: "), err
    assert "Traceback" not in err
    return lines[0]


# --------------------------------------------------------------------------- grids and specs

def test_specs_and_points():
    assert parse_spec("gait.speed", "0.05:0.15:3") == [0.05, 0.1, 0.15]
    assert parse_spec("solver.nodes_per_phase", "2:4:3") == [2, 3, 4]
    assert parse_spec("gait.pattern", '"tripod","wave"') == ["tripod", "wave"]
    assert parse_spec("gait.nominal_q", "[0, 0.3, -1.9],[0, 0.4, -1.8]") == [[0, 0.3, -1.9], [0, 0.4, -1.8]]
    keys, pts = make_points({"a": [1, 2], "b": "0:1:3"})
    assert keys == ("a", "b") and len(pts) == 6 and pts[1] == {"a": 1, "b": 0.5}
    assert make_points({"a": [1, 2], "b": [3, 4]}, zip=True)[1] == [{"a": 1, "b": 3}, {"a": 2, "b": 4}]
    with pytest.raises(SweepError, match="equal length"):
        make_points({"a": [1, 2], "b": [3]}, zip=True)


def test_public_name_is_the_function():
    import gaitopt.sweeps

    assert gaitopt.sweep is sweep and gaitopt.sweeps.sweep is sweep and sweep_module.sweep is sweep


# --------------------------------------------------------------------------- pool, Dask, files

@pytest.mark.slow
def test_pool_sweep_writes_loadable_points(pool_sweep):
    d = pool_sweep.directory
    assert_complete_once(d, 3)
    assert pool_sweep.stats["solved"] == 3 and pool_sweep.stats["builds"] <= 2
    for row in pool_sweep.rows:
        res = load_result(d / row["point"])
        assert math.isclose(res.summary["headline"]["integral_J"], row["integral_J"], rel_tol=1e-12)
        assert res.summary["sweep"]["params"] == {"gait.speed": row["gait.speed"]}
        info = json.loads((d / row["point"] / "point.json").read_text())
        assert info["params"] == {"gait.speed": row["gait.speed"]} and info["success"]
        # the point's headline: the plan at every instant, recomputed from the folder it was written to
        assert row["peak_gdf_max"] == max(res.peak_gdf().values())
        assert math.isclose(row["worst_friction_usage"], res.worst_friction_usage()["value"])
        assert row["integral_J"] == res.figures().integral_J == res.summary["dense_check"]["integral_J"]
        assert row["cost_of_transport"] == res.figures().cost_of_transport > 0
    manifest = json.loads((d / "sweep.json").read_text())
    assert manifest["grid"] == SPEEDS and [p["params"] for p in manifest["points"]] == pool_sweep.points
    from gaitopt.sweeps.plots import PLOTS

    for name in PLOTS:
        assert (d / name).stat().st_size > 1000
    assert not (d / ".sweep.lock").exists()


@pytest.mark.slow
def test_dask_cluster_gives_the_same_summary(pool_sweep, problem, tmp_path):
    distributed = pytest.importorskip("distributed")
    with distributed.LocalCluster(n_workers=2, processes=True, threads_per_worker=1, dashboard_address=None) as c, \
            distributed.Client(c) as client:
        res = sweep(problem, SPEEDS, executor=client, out=tmp_path / "dask", progress=False)
    assert_complete_once(res.directory, 3)
    for a, b in zip(pool_sweep.rows, res.rows, strict=True):
        assert {k: a[k] for k in KEYS} == {k: b[k] for k in KEYS}
        assert math.isclose(a["integral_J"], b["integral_J"], rel_tol=1e-9)


@pytest.mark.slow
def test_summary_rebuilt_from_folders_is_identical(pool_sweep):
    path = pool_sweep.directory / "summary.csv"
    original = path.read_bytes()
    path.unlink()
    rows = rebuild_summary(pool_sweep.directory)
    assert path.read_bytes() == original and len(rows) == 3


@pytest.mark.slow
def test_rerun_skips_done_points_and_refuses_another_grid(pool_sweep, problem, capsys):
    d = pool_sweep.directory
    code = cli.main(["sweep", str(PROBLEM), "--set", FAST[0], "--vary", "gait.speed=0.05,0.1,0.15", "--out", str(d),
                     "--quiet", "--no-plots"])
    out, err = capsys.readouterr()
    assert code == 0 and "0 solved, 0 failed, 3 skipped, 0 NLP builds" in out, out + err
    with pytest.raises(SweepError, match="another sweep"):
        sweep(problem, {"gait.speed": [0.05, 0.1]}, out=d, progress=False)
    with pytest.raises(SweepError, match="another sweep"):
        sweep(problem.with_overrides({"constraints.mu": 0.5}), SPEEDS, out=d, progress=False)
    assert_complete_once(d, 3)


# --------------------------------------------------------------------------- interrupts

GRID3 = {"gait.speed": [0.05, 0.1, 0.15]}


@pytest.mark.slow
def test_interrupt_from_progress_then_resume(problem, tmp_path):
    grid, d = GRID3, tmp_path / "interrupted"

    def stop_after_first(state):
        if state["done"] >= 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        sweep(problem, grid, out=d, workers=2, progress=stop_after_first, plots=False)
    done = [n for n in point_dirs(d) if (d / n / "summary.json").is_file()]
    assert 1 <= len(done) < 3 and not (d / ".sweep.lock").exists()
    rows = rebuild_summary(d)
    assert sum(r["status_kind"] == "not_done" for r in rows) == 3 - len(done)
    res = sweep(problem, grid, out=d, workers=1, progress=False, plots=False)
    assert res.stats["skipped"] == len(done) and res.stats["solved"] == 3 - len(done)
    assert_complete_once(d, 3)


@pytest.mark.slow
def test_killed_worker_then_resume(problem, tmp_path):
    grid, d = GRID3, tmp_path / "killed_worker"
    pool = cf.ProcessPoolExecutor(2, mp_context=mp.get_context("spawn"))

    killed = []

    def kill_a_worker(state):
        if state["done"] >= 1 and not killed:
            killed.append(next(iter(pool._processes)))
            os.kill(killed[0], signal.SIGKILL)

    try:
        with pytest.raises(SweepError, match="worker process died"):
            sweep(problem, grid, executor=pool, out=d, progress=kill_a_worker, plots=False)
    finally:
        pool.shutdown(cancel_futures=True)
    done = [n for n in point_dirs(d) if (d / n / "summary.json").is_file()]
    assert 1 <= len(done) < 3
    res = sweep(problem, grid, out=d, workers=1, progress=False, plots=False)
    assert res.stats["solved"] == 3 - len(done)
    assert_complete_once(d, 3)


@pytest.mark.slow
def test_killed_process_then_resume(problem, tmp_path):
    d = tmp_path / "killed_process"
    code = ("from gaitopt.sweeps.engine import sweep\n"
            f"sweep({str(PROBLEM)!r}, {GRID3!r}, out={str(d)!r}, workers=1, "
            f"progress=False, overrides={FAST!r})\n")
    proc = subprocess.Popen([sys.executable, "-c", code], start_new_session=True, cwd=tmp_path)
    try:
        deadline = time.monotonic() + 240
        while not list(d.glob("point_*/summary.json")):
            assert proc.poll() is None and time.monotonic() < deadline, "the sweep ended before a point was written"
            time.sleep(0.05)
    finally:
        os.killpg(proc.pid, signal.SIGKILL)  # the sweep and its worker processes
        proc.wait()
    done = [n for n in point_dirs(d) if (d / n / "summary.json").is_file()]
    assert 1 <= len(done) < 3 and (d / ".sweep.lock").exists()  # the dead run's lock is taken over
    res = sweep(problem, GRID3, out=d, workers=1, progress=False, plots=False)
    assert res.stats["skipped"] == len(done)
    assert_complete_once(d, 3)


# --------------------------------------------------------------------------- reuse, warm start, failures

@pytest.mark.slow
def test_one_worker_builds_the_nlp_once(problem, tmp_path, monkeypatch):
    from gaitopt.optimize import solver as solver_module

    built = []
    init = solver_module.Solver.__init__

    def counting_init(self, *a, **kw):
        built.append(1)
        init(self, *a, **kw)

    monkeypatch.setattr(solver_module.Solver, "__init__", counting_init)
    clear_cache()
    with cf.ThreadPoolExecutor(1) as one_worker:
        res = sweep(problem, SPEEDS, executor=one_worker, out=tmp_path / "reuse", warm_start=True, progress=False,
                    plots=False)
    info = [json.loads((res.directory / r["point"] / "point.json").read_text()) for r in res.rows]
    # one NLP for the sweep's structure and its warm-start twin (the same NLP, IPOPT's warm start options); a
    # point that converged but failed between its nodes was refined with NLPs of its own (their structure
    # differs), which the cache does not hold
    rounds = sum(load_result(res.directory / r["point"]).summary["solver"].get("refinements", 0) for r in res.rows)
    assert res.stats["builds"] == 1 and sweep_module.STATS == {"builds": 1, "reuses": 2}
    assert len(built) == 2 + rounds
    assert [i["reused_solver"] for i in info] == [False, True, True]
    assert [i["warm_start_from"] for i in info] == [None, 0, 1]
    assert info[0]["build_time"] > 0 and info[1]["build_time"] == info[2]["build_time"] == 0
    clear_cache()


def test_a_key_wrongly_marked_non_structural_still_gets_the_right_nlp(tmp_path, monkeypatch):
    """With constraints.effort_limits marked non-structural the two points share a structure key and a build
    point, but the cached solver is not compatible with the second: that point gets a solver of its own, and
    every point is solved on its own NLP (never silently on the other's)."""
    import dataclasses

    from gaitopt.optimize import keys as keys_module
    from gaitopt.optimize import solver as solver_module
    from gaitopt.optimize.assemble import assemble

    key = "constraints.effort_limits"
    monkeypatch.setitem(keys_module.KEYS, key, dataclasses.replace(keys_module.KEYS[key], structural=False))
    small = load_problem(PROBLEM, ["solver.nodes_per_phase=1", "solver.refinements=0"])
    on, off = small.with_overrides({key: True}), small.with_overrides({key: False})
    assert on.structure_key() == off.structure_key()  # the flag is wrong: the keys cannot tell them apart
    used = []
    solve = solver_module.Solver.solve

    def recording_solve(self, problem=None, *a, **kw):
        p = problem or self.problem
        used.append((p.settings.effort_limits, self.problem.settings.effort_limits, self.signature,
                     assemble(p.machine, p.settings, p.grid).signature()))
        return solve(self, problem, *a, **kw)

    monkeypatch.setattr(solver_module.Solver, "solve", recording_solve)
    clear_cache()
    with cf.ThreadPoolExecutor(1) as one_worker:  # in this process: the patched flag holds in the worker
        res = sweep(small, {key: [True, False]}, executor=one_worker, out=tmp_path / "flag", progress=False,
                    plots=False)
    assert len({r["structure"] for r in json.loads((res.directory / "sweep.json").read_text())["points"]}) == 1
    assert [u[0] for u in used] == [True, False]
    assert all(wanted == built and own == solver for wanted, built, solver, own in used), used
    assert used[0][2] != used[1][2]  # two NLPs: with and without the effort rows
    assert res.stats["builds"] == 2 and sweep_module.STATS == {"builds": 2, "reuses": 0}
    assert [r["status"] for r in res.rows] == ["Solve_Succeeded"] * 2
    clear_cache()


def test_failed_points_are_recorded_and_retried(problem, tmp_path):
    d = tmp_path / "failing"
    points = [{"gait.speed": 0.1}, {"gait.speed": 3.0}]  # 3 m/s: 3 m steps, out of the legs' reach
    with cf.ThreadPoolExecutor(1) as ex:
        res = sweep(problem, points, executor=ex, out=d, progress=False)
        assert (res.n_solved, res.n_failed, res.complete) == (1, 1, True)
        failed = json.loads((d / "point_0001" / "failed.json").read_text())
        assert failed["params"] == {"gait.speed": 3.0} and failed["status"] == "invalid problem"
        assert "cannot reach" in failed["reason"] and not (d / "point_0001" / "summary.json").exists()
        assert [r["status"] for r in res.rows] == ["Solve_Succeeded", "invalid problem"]
        again = sweep(problem, points, executor=ex, out=d, progress=False, plots=False)
        assert again.stats["skipped"] == 2 and again.stats["failed"] == 0
        retried = sweep(problem, points, executor=ex, out=d, progress=False, plots=False, retry_failed=True)
        assert retried.stats["skipped"] == 1 and retried.stats["failed"] == 1
    assert (d / "feasibility.png").is_file()
    clear_cache()


# --------------------------------------------------------------------------- command line errors

@pytest.mark.parametrize("args, words", [
    (["--vary", "gait.sped=0.1,0.2"], ["gait.sped", "unknown key"]),
    (["--vary", "gait.speed=0.1:0.2:0"], ["gait.speed", "empty range"]),
    (["--vary", "gait.speed=0.1:0.2:-2"], ["gait.speed", "count"]),
    (["--vary", "gait.speed"], ["gait.speed", "KEY=SPEC"]),
    (["--vary", "gait.speed=fast:0.2:3"], ["gait.speed", "start"]),
    (["--vary", "gait.speed="], ["gait.speed", "empty range"]),
    (["--vary", "constraints.mu=-1,0.5"], ["constraints.mu", "must be in [0.001, 10]"]),
    (["--vary", "gait.speed=0.1:0.2:3", "--vary", "constraints.mu=0.5,0.6", "--zip"], ["equal length"]),
    ([], ["nothing to vary"]),
])
def test_bad_vary_is_one_line_and_exit_2(args, words, tmp_path, capsys):
    code = cli.main(["sweep", str(PROBLEM), *args, "--out", str(tmp_path / "never")])
    out, err = capsys.readouterr()
    line = one_line_error(err)
    assert code == 2 and out == "" and all(w in line for w in words), line
    assert not (tmp_path / "never").exists()


@pytest.mark.slow
def test_plots_of_every_grid_shape(tmp_path):
    from gaitopt.sweeps.plots import figures

    def rows(points):
        kinds = ["solved", "failed", "solved", "not_done"]
        return [{"index": i, **p, "status_kind": kinds[i % 4], "integral_J": 0.09 + 0.001 * i,
                 "peak_gdf_max": 1.0 + i, "peak_gdf_RF_coxa": 0.5, "peak_gdf_RF_femur": 1.0 + i,
                 "usage_friction": 0.5 + 0.1 * i, "usage_joint_velocity": 1.0, "usage_joint_velocity_at": "RF_femur",
                 "usage_tilt": 0.3}
                for i, p in enumerate(points)]

    shapes = [({"gait.speed": [0.05, 0.1, 0.15, 0.2]}, False), ({"gait.pattern": ["tripod", "wave"]}, False),
              ({"gait.speed": [0.1, 0.2], "constraints.mu": [0.4, 0.6, 0.8]}, False),
              ({"gait.speed": [0.1, 0.2], "constraints.mu": [0.4, 0.6]}, True),
              ({"gait.speed": [0.1, 0.2], "constraints.mu": [0.4, 0.6], "gait.step_height": [0.02, 0.03]}, False)]
    for grid, zipped in shapes:
        keys, points = make_points(grid, zip=zipped)
        figs = figures(rows(points), keys, zipped)
        # no rms_gdf_<joint> columns in these rows: no rms_gdf_joints.png
        assert set(figs) == {"integral_J.png", "peak_gdf.png", "positive_work.png", "cost_of_transport.png",
                             "joule.png", "peak_gdf_joints.png", "limits.png", "feasibility.png"}
        for name, fig in figs.items():
            fig.savefig(tmp_path / name)


def test_sweep_plots_units_relative_colour_scale_and_both_sides():
    import numpy as np

    from gaitopt.sweeps.plots import colour_scale, figures, key_label

    assert key_label("gait.speed") == "gait.speed [m/s]" and key_label("constraints.mu") == "constraints.mu"
    assert key_label("constraints.min_normal_force") == "constraints.min_normal_force [N]"
    # a 1 % range is coloured as 0 .. 1 % above the minimum, and the colour bar says so
    Z = np.array([[0.100, 0.1005], [0.1008, 0.101]])
    C, suffix, (lo, hi) = colour_scale(Z)
    np.testing.assert_allclose(C, [[0.0, 0.5], [0.8, 1.0]], atol=1e-9)
    assert "% above the minimum 0.1" in suffix and (lo, hi) == (0.1, 0.101)
    C, suffix, _ = colour_scale(np.array([[1.0, 2.0]]))
    assert suffix == "" and C.tolist() == [[1.0, 2.0]]
    keys, points = make_points({"gait.speed": [0.1, 0.2], "constraints.mu": [0.4, 0.6]})
    rows = [{"index": i, **p, "status_kind": "solved", "integral_J": 0.1 * (1 + 0.003 * i), "peak_gdf_max": 1.0,
             "peak_gdf_RF_coxa": 0.5, "peak_gdf_RF_femur": 1.0, "peak_gdf_RF_tibia": 0.7,
             "peak_gdf_LF_coxa": 0.5, "peak_gdf_LF_femur": 1.0, "peak_gdf_LF_tibia": 0.7}
            for i, p in enumerate(points)]
    figs = figures(rows, keys)
    ax = figs["integral_J.png"].axes[0]
    assert ax.get_xlabel() == "gait.speed [m/s]" and ax.get_ylabel() == "constraints.mu"
    bar = figs["integral_J.png"].axes[1]
    assert "% above the minimum" in bar.get_ylabel()
    np.testing.assert_allclose(ax.images[0].get_array().max(), 0.9, rtol=1e-9)  # 0.9 % range, shown as 0 .. 0.9
    joints = figs["peak_gdf_joints.png"]
    first = joints.axes[0]  # joint 1 of the first key: RF and LF equal, drawn distinguishably
    rf, lf = first.lines[0], first.lines[1]
    np.testing.assert_array_equal(rf.get_ydata(), lf.get_ydata())
    assert (rf.get_linestyle(), lf.get_linestyle()) == ("-", "--")
    assert rf.get_marker() != lf.get_marker() and lf.get_markerfacecolor() == "none"
    assert rf.get_color() != lf.get_color()
    # joints named and in their units; magnitudes from zero
    assert [ax.get_title() for ax in joints.axes[:3]] == ["coxa joints [N m or N]", "femur joints [N m or N]",
                                                          "tibia joints [N m or N]"]
    assert all(ax.get_ylim()[0] == 0.0 for ax in joints.axes)
    from gaitopt.machine import generators as machines

    mixed = machines.mixed_hexapod()
    named = [{**{k: v for k, v in r.items() if not k.startswith("peak_gdf_")}, "peak_gdf_max": 1.0,
              **{f"peak_gdf_{n}": 0.5 for leg in mixed.legs[:1] + mixed.legs[3:4] for n in leg.joint_names}}
             for r in rows]
    hexapod = figures(named, keys, machine=mixed)
    titles = [ax.get_title() for ax in hexapod["peak_gdf_joints.png"].axes[:3]]
    assert titles == ["yaw joints [N m]", "pitch joints [N m]", "shank joints [N]"]
    assert "N m (revolute), N (prismatic)" in hexapod["peak_gdf.png"].axes[1].get_ylabel()
    # a narrow range is coloured on a relative scale of at least 10 %, the values themselves unchanged
    assert tuple(ax.images[0].get_clim()) == (0.0, 10.0)


def test_sweep_line_plots_start_at_zero_and_limits_mark_the_binding_bounds():
    import numpy as np

    from gaitopt.sweeps.plots import figures

    keys, points = make_points({"gait.speed": [0.05, 0.1, 0.15]})
    rows = [{"index": i, **p, "point": f"point_{i:04d}", "status_kind": "solved", "peak_gdf_max": v,
             "integral_J": 0.1, "usage_friction": 0.6 + 0.1 * i, "usage_friction_at": "RF",
             "usage_joint_velocity": [0.8, 0.995, 1.004][i], "usage_joint_velocity_at": "LM_femur",
             "usage_effort": 0.2, "usage_tilt": 1.0, "usage_tilt_at": "body"}
            for i, (p, v) in enumerate(zip(points, [1.052, 1.058, 1.064]))]
    figs = figures(rows, keys)
    ax = figs["peak_gdf.png"].axes[0]
    assert ax.get_ylim()[0] == 0.0 and ax.get_ylim()[1] == pytest.approx(1.08 * 1.064)
    assert ax.get_title() == "range 1.052 .. 1.064 (1.1 % of the largest)"
    lim = figs["limits.png"].axes[0]
    labels = [ln.get_label() for ln in lim.lines]
    assert labels == ["friction |F_t| / (mu F_n)", "joint velocity / limit (binding: LM_femur)",
                      "effort |GDF| / limit", "tilt / bound (binding: body)", "limit"]
    np.testing.assert_allclose(lim.lines[1].get_ydata(), [0.8, 0.995, 1.004])
    assert lim.lines[1].get_linewidth() > lim.lines[0].get_linewidth()  # binding: drawn heavier
    assert lim.lines[-1].get_ydata()[0] == 1.0 and lim.get_ylim() == (0.0, pytest.approx(1.1 * 1.004))
    two = figures([{**r, "constraints.mu": mu} for r in rows for mu in (0.4, 0.6)], ["gait.speed", "constraints.mu"])
    assert [a.get_title() for a in two["limits.png"].axes if a.images] == [
        "friction |F_t| / (mu F_n)", "joint velocity / limit (binding: LM_femur)", "effort |GDF| / limit",
        "tilt / bound (binding: body)"]
    assert all(tuple(a.images[0].get_clim()) == (0.0, 1.0) for a in two["limits.png"].axes if a.images)


def test_summary_usage_columns_from_the_dense_check(tmp_path):
    """A point's usage columns are its dense check's worst values over their bounds, with where they occur (the
    main job's committed summary); a summary without a dense check has none."""
    from gaitopt.sweeps.folder import _usages

    doc = json.loads((ROOT / "results" / "hexapod_tripod" / "summary.json").read_text())
    items = {i["name"]: i for i in doc["dense_check"]["items"]}
    u = _usages(doc)
    for column, name in (("usage_friction", "friction"), ("usage_joint_velocity", "joint velocity"),
                         ("usage_effort", "effort"), ("usage_tilt", "body tilt")):
        item = items[name]
        assert u[column] == pytest.approx(abs(item["value"]) / item["bound"], rel=1e-15), column
        assert u[f"{column}_at"] == item["where"], column
    assert items["joint velocity"]["bound"] == items["effort"]["bound"] == 6.0  # the hexapod's limits
    # the tilt bound is active (within the dense check's 1 % of it), the joint velocities near their limit
    assert 0.5 < u["usage_friction"] < 1.0 and 0.9 < u["usage_joint_velocity"] < 1.0 and 0.99 < u["usage_tilt"] < 1.01
    assert u["usage_joint_velocity_at"].endswith(("_coxa", "_femur", "_tibia")) and u["usage_tilt_at"] == "body"
    assert u["min_normal_force"] == items["normal force"]["value"] > 0
    assert _usages({})["usage_friction"] is None


def test_sweep_progress_without_a_terminal_is_one_line_per_finished_point(capsys):
    from gaitopt.cli.sweep_cmd import plain_progress

    report = plain_progress()
    for done, running in ((0, 2), (0, 2), (1, 2), (1, 1), (2, 1), (3, 0)):
        report({"total": 3, "done": done, "failed": int(done == 3), "running": running})
    lines = capsys.readouterr().err.splitlines()
    assert lines == ["sweep: 0/3 points done, 0 failed, 2 running", "sweep: 1/3 points done, 0 failed, 2 running",
                     "sweep: 2/3 points done, 0 failed, 1 running", "sweep: 3/3 points done, 1 failed, 0 running"]


@pytest.mark.slow
def test_warm_starts_carry_the_multipliers(tmp_path):
    """A warm-started point starts IPOPT from its neighbour's point and multipliers: it needs fewer iterations
    than the same point solved cold, and reaches the same optimum."""
    problem = load_problem(PROBLEM, ["solver.refinements=0"])
    speeds = {"gait.speed": [0.1, 0.11, 0.12]}
    runs = {}
    for warm in (False, True):
        clear_cache()
        with cf.ThreadPoolExecutor(1) as one_worker:
            res = sweep(problem, speeds, executor=one_worker, out=tmp_path / f"w{warm}", warm_start=warm,
                        progress=False, plots=False)
        runs[warm] = [json.loads((res.directory / r["point"] / "point.json").read_text()) for r in res.rows]
        runs[warm] = [(i["iterations"], r["integral_J"]) for i, r in zip(runs[warm], res.rows)]
    clear_cache()
    (cold, warm) = runs[False], runs[True]
    assert warm[0] == cold[0]  # the first point has no neighbour
    for (it_c, J_c), (it_w, J_w) in zip(cold[1:], warm[1:]):
        assert it_w < 0.75 * it_c, (it_w, it_c)
        assert abs(J_w / J_c - 1) < 1e-6


def test_a_point_whose_gauss_newton_stalls_goes_on_exact(problem, tmp_path, monkeypatch):
    """A point's Gauss-Newton solve that stalls (GN_STALL, loosened here so that the small tripod stalls) goes on
    with the exact Hessian, to the optimum of the same point solved on its own with IPOPT run to convergence; a
    sweep's record counts both solves' iterations."""
    from gaitopt.optimize import solver as S

    point = load_problem(PROBLEM, FAST + ["solver.refinements=0", "gait.speed=0.1"])
    alone = S.Solver(point).solve()  # stall=False: IPOPT's own convergence
    assert alone.status in S.SUCCESS and S.Solver(point).hessian == "gauss-newton"
    for key, value in {"min_iterations": 30, "window": 3, "objective": 1e-2, "infeasibility": 1e-3}.items():
        monkeypatch.setitem(S.GN_STALL, key, value)
    calls, original = [], S._continue_exact

    def recorded(gn, progress=None):
        calls.append(gn)
        return original(gn, progress)

    monkeypatch.setattr(S, "_continue_exact", recorded)
    sol = sweep_module._solve_from(S.Solver(point), point, None)
    assert [c.status for c in calls] == [S.GN_STALLED] and 30 <= calls[0].iterations < alone.iterations
    assert sol.status in S.SUCCESS and sol.iterations > calls[0].iterations
    assert sol.result.summary["solver"]["gauss_newton_iterations"] == calls[0].iterations
    assert abs(sol.integral / alone.integral - 1) < 1e-6
    clear_cache()
    with cf.ThreadPoolExecutor(1) as one_worker:
        res = sweep(load_problem(PROBLEM, FAST + ["solver.refinements=0"]), {"gait.speed": [0.1]},
                    executor=one_worker, out=tmp_path / "stall", progress=False, plots=False)
    clear_cache()
    record = next((res.directory / "point_0000").glob("*.json"))  # point.json, or failed.json where it fails
    info = json.loads(record.read_text())  # between the nodes (no refinement here)
    assert len(calls) == 2 and calls[1].status == S.GN_STALLED
    assert info["status"] in S.SUCCESS and info["iterations"] == sol.iterations
