"""Result object, its files (atomic save, load), plots and the stick-figure GIF."""
from __future__ import annotations

import csv
import json
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure
from PIL import Image

from gaitopt.machine import generators as machines
from gaitopt.results import plots
from gaitopt.results.animation import skeleton, stick_figure_gif
from gaitopt.conventions import rpy_to_matrix
from gaitopt.errors import GaitoptError
from gaitopt.mechanics.kinematics import foot_position_function
from gaitopt.results.result import Result, load_result
from gaitopt.mechanics.state import State

ARRAYS = ("time", "phase", "stance", "base_position", "base_rpy", "base_velocity", "base_angular_velocity",
          "base_acceleration", "base_angular_acceleration", "q", "dq", "ddq", "gdf", "reactions",
          "foot_position", "cost_density", "up")
PNGS = ("force_profiles", "foot_reactions", "gait_diagram", "body_motion", "cost_profile", "torque_speed")


def make_result(machine=None, K=41, duration=2.0, mu=0.6, seed=0, yaw=0.05) -> Result:
    """A kinematically consistent tripod walk: constant body velocity, smooth joints, random forces."""
    machine = machine or machines.hexapod()
    N = machine.n_legs
    rng = np.random.default_rng(seed)
    up = -machine.gravity_array / np.linalg.norm(machine.gravity_array)
    fwd = np.array([1.0, 0.0, 0.0])
    t = np.linspace(0.0, duration, K)
    v = 0.1 * fwd
    pos = 0.12 * up + t[:, None] * v
    rpy = np.tile([0.0, 0.0, yaw], (K, 1))
    phase = (np.floor(t / 0.5).astype(int)) % 2
    group = np.arange(N) % 2  # alternate legs form the two tripods
    stance = group[None, :] == phase[:, None]
    a, b, c = rng.uniform(-0.3, 0.3, (N, 3)), rng.uniform(0.02, 0.2, (N, 3)), rng.uniform(0, 6, (N, 3))
    lower = np.nan_to_num(machine.limits("lower"), nan=0.0)
    upper = np.nan_to_num(machine.limits("upper"), nan=0.0)
    a = np.clip(a, lower + 0.2 * (upper - lower), upper - 0.2 * (upper - lower))
    w = 2 * np.pi
    q = a + b * np.sin(w * t[:, None, None] + c)
    dq = b * w * np.cos(w * t[:, None, None] + c)
    ddq = -b * w * w * np.sin(w * t[:, None, None] + c)
    feet = np.stack([skeleton(machine, pos[k], rpy[k], q[k])[:, -1] for k in range(K)])
    tang = rng.normal(0, 2.0, (K, N, 3))
    tang -= (tang @ up)[..., None] * up
    reactions = np.where(stance[..., None], rng.uniform(5, 15, (K, N, 1)) * up + tang, 0.0)
    gdf = rng.normal(0, 2.0, (K, N, 3))
    cost = np.einsum("kni,ni->k", gdf ** 2, machine.default_weights())
    z = np.zeros((K, 3))
    return Result(machine, t, phase, stance, pos, rpy, np.tile(v, (K, 1)), z, z.copy(), z.copy(),
                  q, dq, ddq, gdf, reactions, feet, cost, mu=mu,
                  summary={"solver": {"status": "Solve_Succeeded", "iterations": 17, "cpu_s": 0.25},
                           "problem": {"gait": "tripod", "n_cycles": 2, "legs": list(machine.leg_names)}})


@pytest.fixture(scope="module")
def result():
    return make_result()


def assert_same(a: Result, b: Result):
    for name in ARRAYS:
        x, y = getattr(a, name), getattr(b, name)
        assert x.shape == y.shape and x.dtype.kind == y.dtype.kind, name
        np.testing.assert_allclose(x, y, rtol=0, atol=1e-12, err_msg=name)
    assert a.machine == b.machine
    assert a.mu == b.mu
    assert a.summary == b.summary


def leftovers(parent):
    return sorted(p.name for p in parent.iterdir() if p.name.startswith("."))


# ------------------------------------------------------------------------------ the object

def test_skeleton_matches_symbolic_kinematics():
    rng = np.random.default_rng(3)
    for m in (machines.hexapod(), machines.mixed_hexapod(), machines.cartesian_hexapod(up="y")):
        p, rpy, q = rng.normal(0, 0.3, 3), rng.normal(0, 0.4, 3), rng.normal(0, 0.3, (m.n_legs, 3))
        expected = np.array(foot_position_function(m)(p, rpy, q.T)).T
        np.testing.assert_allclose(skeleton(m, p, rpy, q)[:, -1], expected, atol=1e-12)
        np.testing.assert_allclose(skeleton(m, p, rpy_to_matrix(rpy), q)[:, -1], expected, atol=1e-12)


def test_validation_and_read_only(result):
    with pytest.raises(GaitoptError, match="Result.q must have shape"):
        Result(**{**_fields(result), "q": result.q[:, :5]})
    with pytest.raises(GaitoptError, match="Result.mu"):
        Result(**{**_fields(result), "mu": -1.0})
    with pytest.raises(GaitoptError, match="non-decreasing"):
        Result(**{**_fields(result), "time": result.time[::-1]})
    with pytest.raises(ValueError):
        result.q[0, 0, 0] = 1.0
    np.testing.assert_allclose(result.up, [0, 0, 1])


def _fields(r):
    from dataclasses import fields
    return {f.name: getattr(r, f.name) for f in fields(r)}


def test_state_and_views(result):
    s = result.state(7)
    assert isinstance(s, State)
    np.testing.assert_allclose(s.base_rotation, rpy_to_matrix([0, 0, 0.05]))
    np.testing.assert_array_equal(s.q, result.q[7])
    np.testing.assert_array_equal(result.state(-1).base_position, result.base_position[-1])
    np.testing.assert_array_equal(result.gdf_by_joint["LM_femur"], result.gdf[:, 4, 1])
    assert list(result.gdf_by_joint) == list(result.machine.joint_names)


def test_friction_usage_by_hand():
    base = make_result(K=5, mu=0.5)
    F = np.zeros((5, 6, 3))
    stance = np.zeros((5, 6), bool)
    stance[0, :3] = True
    F[0, 0] = (3.0, 4.0, 10.0)       # |F_t| = 5, F_n = 10 -> 5 / (0.5 * 10) = 1
    F[0, 1] = (0.0, 1.5, 6.0)        # 1.5 / 3 = 0.5
    F[0, 2] = (1.0, 0.0, -2.0)       # pulling ground -> inf
    F[0, 3] = (9.0, 9.0, 9.0)        # swing leg -> NaN whatever the force
    r = Result(**{**_fields(base), "reactions": F, "stance": stance})
    u = r.friction_usage()
    assert u[0, 0] == pytest.approx(1.0) and u[0, 1] == pytest.approx(0.5) and u[0, 2] == np.inf
    assert np.isnan(u[0, 3:]).all() and np.isnan(u[1:]).all()
    assert r.friction_usage(mu=1.0)[0, 0] == pytest.approx(0.5)
    assert r.worst_friction_usage() == {"value": np.inf, "leg": "RH", "time": 0.0, "normal_force": -2.0}  # it pulls
    # Y-up machine: the normal is along y
    m = machines.cartesian_hexapod(up="y")
    base = make_result(m, K=3, mu=0.8)
    F = np.zeros((3, 6, 3))
    F[1, 2] = (6.0, 8.0, 8.0)        # F_n = 8, |F_t| = |(6, 0, 8)| = 10 -> 10 / 6.4
    stance = np.zeros((3, 6), bool)
    stance[1, 2] = True
    r = Result(**{**_fields(base), "reactions": F, "stance": stance})
    np.testing.assert_allclose(r.up, [0, 1, 0])
    assert r.friction_usage()[1, 2] == pytest.approx(10 / 6.4)
    assert r.worst_friction_usage() == {"value": pytest.approx(10 / 6.4), "leg": "RH", "time": 1.0}
    no_mu = Result(**{**_fields(r), "mu": None})
    with pytest.raises(GaitoptError, match="friction coefficient"):
        no_mu.friction_usage()
    assert no_mu.worst_friction_usage() is None


def test_headline_and_intervals():
    r = make_result(K=5, duration=2.0)
    c = np.array([1.0, 3.0, 2.0, 0.0, 4.0])
    r = Result(**{**_fields(r), "cost_density": c}).with_headline()
    assert r.integral_J() == pytest.approx((1 + 3 + 2 + 0) * 0.5)  # row k holds on [t_k, t_k+1)
    h = r.summary["headline"]
    assert h["integral_J"] == pytest.approx(3.0)
    assert h["peak_gdf"]["RF_tibia"] == pytest.approx(np.abs(r.gdf[:, 0, 2]).max())
    assert "solver" in r.summary
    # times 0, .5, 1, 1.5, 2; phase 0 1 0 1 0; leg 0 stands in phase 0
    assert r.stance_intervals("RF") == [(0.0, 0.5), (1.0, 1.5), (2.0, 2.0)]
    assert r.stance_intervals(1) == [(0.5, 1.0), (1.5, 2.0)]


def test_to_pandas_without_pandas(result, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)
    with pytest.raises(GaitoptError, match=r"gaitopt\[pandas\]"):
        result.to_pandas()


def test_to_pandas(result):
    import pandas  # noqa: F401  (in the test extra: a missing pandas is a failure, not a skip)

    df = result.to_pandas()
    assert len(df) == result.n_nodes and df["stance_RM"].dtype.kind == "i"
    assert list(df.columns) == list(result.columns())
    np.testing.assert_array_equal(df["RF_coxa_q"].to_numpy(), result.q[:, 0, 0])


# ------------------------------------------------------------------------------ files

def test_save_load_round_trip(result, tmp_path):
    out = result.save(tmp_path / "run")
    assert out == tmp_path / "run"
    names = sorted(p.name for p in out.iterdir())
    assert names == sorted(["trajectory.csv", "summary.json", "animation.gif", "report.html"] + [f"{p}.png" for p in PNGS])
    back = load_result(out)
    assert_same(result, back)
    assert leftovers(tmp_path) == []
    doc = json.loads((out / "summary.json").read_text())
    assert doc["result"]["schema"] == "gaitopt.result" and doc["result"]["n_nodes"] == result.n_nodes
    assert doc["solver"]["status"] == "Solve_Succeeded"


def test_round_trip_y_up_without_mu(tmp_path):
    r = make_result(machines.cartesian_hexapod(up="y"), K=9, mu=None, seed=4).with_headline()
    back = load_result(r.save(tmp_path / "y", plots=False))
    assert_same(r, back)
    assert back.mu is None and not (tmp_path / "y" / "animation.gif").exists()


def test_csv_columns(result, tmp_path):
    out = result.save(tmp_path / "c", plots=False)
    with open(out / "trajectory.csv", newline="") as f:
        rows = list(csv.reader(f))
    header = rows[0]
    assert len(rows) == 1 + result.n_nodes
    assert len(header) == 2 + 6 + 18 + 6 * 3 * 4 + 6 * 6 + 1
    assert header[:8] == ["time", "phase"] + [f"stance_{n}" for n in ("RF", "RM", "RH", "LF", "LM", "LH")]
    assert header[8:26] == ["base_x", "base_y", "base_z", "base_roll", "base_pitch", "base_yaw",
                            "base_vx", "base_vy", "base_vz", "base_wx", "base_wy", "base_wz",
                            "base_ax", "base_ay", "base_az", "base_alphax", "base_alphay", "base_alphaz"]
    assert header[26:30] == ["RF_coxa_q", "RF_coxa_dq", "RF_coxa_ddq", "RF_coxa_gdf"]
    i = header.index("LH_Fx")
    assert header[i:i + 6] == ["LH_Fx", "LH_Fy", "LH_Fz", "LH_foot_x", "LH_foot_y", "LH_foot_z"]
    assert header[-1] == "J"
    row = rows[3]
    assert float(row[header.index("LM_tibia_ddq")]) == result.ddq[2, 4, 2]
    assert row[header.index("stance_RM")] == str(int(result.stance[2, 1]))
    assert float(row[header.index("RH_foot_y")]) == result.foot_position[2, 2, 1]


def _fail(*args, **kw):
    raise RuntimeError("plot failed")


def test_failed_save_leaves_nothing(result, tmp_path, monkeypatch):
    monkeypatch.setattr(plots, "gait_diagram", _fail)
    with pytest.raises(RuntimeError, match="plot failed"):
        result.save(tmp_path / "run")
    assert not (tmp_path / "run").exists()
    assert leftovers(tmp_path) == []


@pytest.mark.parametrize("exc", [RuntimeError, KeyboardInterrupt])
def test_failed_save_keeps_previous(tmp_path, monkeypatch, exc):
    first = make_result(K=9, seed=1)
    first.save(tmp_path / "run", plots=False)
    second = make_result(K=9, seed=2)

    def boom(*args, **kw):
        raise exc("interrupted")

    monkeypatch.setattr(plots, "cost_profile", boom)
    with pytest.raises(exc):
        second.save(tmp_path / "run")
    assert_same(first, load_result(tmp_path / "run"))
    assert leftovers(tmp_path) == []
    monkeypatch.undo()
    second.save(tmp_path / "run", plots=False)  # a successful overwrite replaces it
    assert_same(second, load_result(tmp_path / "run"))
    assert leftovers(tmp_path) == [] and sorted(p.name for p in tmp_path.iterdir()) == ["run"]


def test_save_refuses(result, tmp_path):
    (tmp_path / "mine").mkdir()
    (tmp_path / "mine" / "notes.txt").write_text("keep me")
    with pytest.raises(GaitoptError, match="not a gaitopt result"):
        result.save(tmp_path / "mine", plots=False)
    assert (tmp_path / "mine" / "notes.txt").read_text() == "keep me"
    result.save(tmp_path / "r", plots=False)
    with pytest.raises(GaitoptError, match="overwrite"):
        result.save(tmp_path / "r", plots=False, overwrite=False)
    bad = Result(**{**_fields(result), "summary": {"solver": {"handle": object()}}})
    with pytest.raises(GaitoptError, match="summary.solver.handle"):
        bad.save(tmp_path / "bad", plots=False)
    assert not (tmp_path / "bad").exists() and leftovers(tmp_path) == []


@pytest.fixture()
def saved(result, tmp_path):
    return result.save(tmp_path / "run", plots=False)


def test_load_missing_directory(tmp_path):
    with pytest.raises(GaitoptError, match="nowhere"):
        load_result(tmp_path / "nowhere")


def test_load_incomplete(saved):
    (saved / "summary.json").unlink()
    with pytest.raises(GaitoptError, match=r"summary\.json.*incomplete"):
        load_result(saved)


def _rewrite_csv(path, edit):
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    rows = edit(rows)
    with open(path, "w", newline="") as f:
        csv.writer(f).writerows(rows)


def test_load_missing_column(saved):
    def drop(rows):
        i = rows[0].index("RF_femur_gdf")
        return [r[:i] + r[i + 1:] for r in rows]

    _rewrite_csv(saved / "trajectory.csv", drop)
    with pytest.raises(GaitoptError, match=r"trajectory\.csv.*RF_femur_gdf"):
        load_result(saved)


def test_load_bad_cell(saved):
    def spoil(rows):
        rows[5][rows[0].index("LH_Fz")] = "abc"
        return rows

    _rewrite_csv(saved / "trajectory.csv", spoil)
    with pytest.raises(GaitoptError, match=r"trajectory\.csv: key 'LH_Fz': line 6: not a number"):
        load_result(saved)


def test_load_short_csv(saved):
    _rewrite_csv(saved / "trajectory.csv", lambda rows: rows[:-2])
    with pytest.raises(GaitoptError, match=r"trajectory\.csv.*n_nodes"):
        load_result(saved)
    (saved / "trajectory.csv").unlink()
    with pytest.raises(GaitoptError, match=r"trajectory\.csv: missing"):
        load_result(saved)


def test_load_bad_summary(saved):
    path = saved / "summary.json"
    doc = json.loads(path.read_text())
    path.write_text("{not json")
    with pytest.raises(GaitoptError, match=r"summary\.json: malformed JSON"):
        load_result(saved)
    bad = json.loads(json.dumps(doc))
    bad["result"]["machine"]["legs"][1]["joints"][0]["axis"] = [0, 0]
    path.write_text(json.dumps(bad))
    with pytest.raises(GaitoptError, match=r"summary\.json.*result\.machine\.legs\[1\]\.joints\[0\]\.axis"):
        load_result(saved)
    del doc["result"]["up"]
    path.write_text(json.dumps(doc))
    with pytest.raises(GaitoptError, match=r"summary\.json: key 'result\.up'"):
        load_result(saved)


# ------------------------------------------------------------------------------ plots and GIF

def _lines(ax, label=None):
    return [ln for ln in ax.lines if (ln.get_label() == label if label else not ln.get_label().startswith("_"))]


@pytest.fixture(scope="module")
def plot_result():
    return make_result(machines.mixed_hexapod(), K=21, seed=5)


def _bounded(r):
    return Result(**{**_fields(r), "summary": {"problem": {"name": "walk", "tables": {"constraints": {
        "min_normal_force": 3.5, "attitude": 0.2, "body_height": [0.1, 0.15]}}}}})


def test_plots_force_profiles(plot_result):
    r = plot_result
    N = r.n_legs
    cut = plots.switches(r)
    fig = plots.force_profiles(r)
    assert isinstance(fig, Figure) and len(fig.axes) == N and len(fig.legends) == 1
    for ax, leg in zip(fig.axes, r.machine.legs):
        labels = [ln.get_label() for ln in _lines(ax) if "limit" not in ln.get_label()]
        assert labels == [f"{leg.joints[0].name} [N m]", f"{leg.joints[1].name} [N m]",
                          f"{leg.joints[2].name} [N]"]
        top = ax.get_ylim()[1]  # the axes are scaled to the forces: 1.2 x the largest |GDF| of all legs
        assert top == pytest.approx(1.2 * np.abs(r.gdf).max()) and ax.get_ylim()[0] == -top
        for joint in leg.joints:  # +-effort drawn for every joint whose limit is in view
            ys = sorted(ln.get_ydata()[0] for ln in _lines(ax) if "limit" in ln.get_label()
                        and joint.name in ln.get_label().split("limit of ")[1].split(", "))
            assert ys == ([-joint.effort, joint.effort] if joint.effort and joint.effort <= top else [])
    y = np.asarray(_lines(fig.axes[3], f"{r.machine.legs[3].joints[2].name} [N]")[0].get_ydata(), float)
    np.testing.assert_array_equal(y, plots.broken(r.time, r.gdf[:, 3, 2], cut)[1])
    assert np.isnan(y).sum() == cut.sum() > 0  # a break at every stance switch, no ramp across it
    limits = sorted({j.effort for leg in r.machine.legs for j in leg.joints if j.effort})
    small = Result(**{**_fields(r), "gdf": np.asarray(r.gdf) * 0.1})  # far below every limit
    fig = plots.force_profiles(small)
    assert not [ln for ax in fig.axes for ln in _lines(ax) if "limit" in ln.get_label()]
    assert "effort limits beyond the scale: " in fig.get_suptitle()
    assert all(f"\u00b1{v:.4g} N" in fig.get_suptitle() for v in limits)


def test_plots_foot_reactions(plot_result):
    r = plot_result
    N = r.n_legs
    cut = plots.switches(r)
    fig = plots.foot_reactions(r)
    assert len(fig.axes) == 2 * N and len(fig.legends) == 1
    for j in range(N):  # no force drawn while a foot swings (the line breaks), none missing in stance
        for name in ("normal F_n", "tangential |F_t|"):
            xs, ys = (np.asarray(a, float) for a in (_lines(fig.axes[2 * j], name)[0].get_xdata(),
                                                     _lines(fig.axes[2 * j], name)[0].get_ydata()))
            swinging = np.interp(xs, r.time, ~r.stance[:, j]) == 1
            assert np.all(np.isnan(ys[swinging])) and swinging.any()
            assert np.isfinite(ys).sum() == r.stance[:, j].sum()  # every stance row drawn
    assert _lines(fig.axes[1], "cone limit")[0].get_ydata()[0] == 1.0
    u = np.asarray(_lines(fig.axes[2 * 2 + 1], "friction usage")[0].get_ydata(), float)
    np.testing.assert_allclose(u, plots.broken(r.time, r.friction_usage()[:, 2], cut)[1], equal_nan=True)
    no_mu = plots.foot_reactions(Result(**{**_fields(r), "mu": None}))
    assert [len(_lines(ax)) for ax in no_mu.axes] == [2, 1] * N
    fig = plots.foot_reactions(_bounded(r))
    assert _lines(fig.axes[0], "min normal force")[0].get_ydata()[0] == 3.5
    assert fig.get_suptitle().startswith("walk: foot reactions")


def test_plots_gait_diagram_and_body_motion(plot_result):
    r = plot_result
    N = r.n_legs
    bounded = _bounded(r)
    fig = plots.gait_diagram(r)
    assert len(fig.axes) == 1 and len(fig.axes[0].collections) == N
    assert [t.get_text() for t in fig.axes[0].get_yticklabels()] == list(reversed(r.machine.leg_names))
    fig = plots.body_motion(bounded)
    assert len(fig.axes) == 6 and [len(_lines(ax)) for ax in fig.axes] == [3, 3, 3, 2, 3, 3]
    assert sorted(ln.get_ydata()[0] for ln in _lines(fig.axes[2], "height bound")) == [0.1, 0.15]
    assert _lines(fig.axes[3], "tilt bound")[0].get_ydata()[0] == 0.2
    np.testing.assert_allclose(_lines(fig.axes[3], "tilt")[0].get_ydata(), 0.0, atol=1e-12)  # yaw only


def test_plots_cost_profile(plot_result):
    r = plot_result
    # the nominal program between the nodes: every phase to its end, broken at the switches
    d = plots.plot_rows(r)
    fig = plots.cost_profile(Result(**{**_fields(r), "summary": {"nominal": {
        "cost_density": list(nominal := 1.5 * np.asarray(r.cost_density)),
        "dense": {"time": [0.0, 0.25, 0.5, 0.5, 0.75, 1.0], "cost_density": [1.0, 2.0, 3.0, 4.0, 5.0, 6.0]}}}}))
    line = _lines(fig.axes[0], "J* nominal")[0]
    np.testing.assert_array_equal(line.get_xdata(), [0.0, 0.25, 0.5, 0.5, 0.5, 0.75, 1.0])
    np.testing.assert_array_equal(line.get_ydata(), [1.0, 2.0, 3.0, np.nan, 4.0, 5.0, 6.0])
    assert d is r  # no plan record: the node rows are drawn
    fig = plots.cost_profile(r)
    assert len(fig.axes) == 1 and len(_lines(fig.axes[0])) == 1
    assert f"{r.integral_J():.4g}" in fig.axes[0].get_title()
    fig = plots.cost_profile(Result(**{**_fields(r), "summary": {"nominal": {"cost_density": list(nominal)}}}))
    dots = _lines(fig.axes[0], "J* nominal")[0]  # known at its nodes only: dots, no line between them
    np.testing.assert_allclose(dots.get_ydata(), nominal)
    assert dots.get_linestyle() == "None"
    # with the nominal program at every instant (summary["nominal"]["dense"]): a dashed line broken at jumps
    t2, J2 = [0.0, 0.5, 0.5, 1.0], [1.0, 2.0, 3.0, 4.0]
    fig = plots.cost_profile(Result(**{**_fields(r), "summary": {"nominal": {
        "cost_density": list(nominal), "dense": {"time": t2, "cost_density": J2}}}}))
    line = _lines(fig.axes[0], "J* nominal")[0]
    np.testing.assert_array_equal(line.get_ydata(), [1.0, 2.0, np.nan, 3.0, 4.0])
    assert line.get_linestyle() == "--"


def test_broken_lines_at_repeated_times():
    t = np.array([0.0, 0.5, 0.5, 1.0])
    y = np.array([1.0, 2.0, 7.0, 8.0])
    tb, yb = plots.broken(t, y)
    np.testing.assert_array_equal(tb, [0.0, 0.5, 0.5, 0.5, 1.0])
    np.testing.assert_array_equal(yb, [1.0, 2.0, np.nan, 7.0, 8.0])
    tb, yb = plots.broken(t[[0, 1, 3]], y[[0, 1, 3]], cut=[False, False, True])
    np.testing.assert_array_equal(yb, [1.0, 2.0, np.nan, 8.0])
    assert plots.broken(t[[0, 3]], y[[0, 3]])[1].tolist() == [1.0, 8.0]


@pytest.mark.parametrize("fmt", ["png", pytest.param("svg", marks=pytest.mark.slow), pytest.param("pdf", marks=pytest.mark.slow)])
def test_save_all_formats(result, tmp_path, fmt):
    paths = plots.save_all(result, tmp_path / fmt, fmt=fmt, dpi=80)
    assert [p.name for p in paths] == [f"{n}.{fmt}" for n in PNGS]
    head = {"png": b"\x89PNG", "svg": b"<?xml", "pdf": b"%PDF"}[fmt]
    assert all(p.read_bytes().startswith(head) for p in paths)
    again = plots.save_all(result, tmp_path / "again", fmt=fmt, dpi=80)  # no date, fixed ids: same bytes
    assert [p.read_bytes() for p in paths] == [p.read_bytes() for p in again]
    if fmt == "png":
        with Image.open(paths[0]) as im:
            assert im.width == 800  # 10 in at 80 dpi
    assert leftovers(tmp_path) == []


def test_gif_points_the_way_it_travels(tmp_path):
    """The arrow on the ground lies along the body's displacement over a cycle; none for a turn on the spot."""
    from gaitopt.results import animation

    r = make_result(K=21, duration=2.0)  # 0.1 m/s along +x
    D = animation._display_frame(r)
    ts = np.linspace(0.0, 2.0, 5)
    np.testing.assert_allclose(animation._travel(r, ts, D), np.tile([1.0, 0.0], (5, 1)), atol=1e-12)
    np.testing.assert_allclose(D[0], [1.0, 0.0, 0.0], atol=1e-12)
    fields = _fields(r)
    yaw = np.linspace(0.0, 0.5, r.n_nodes)
    spot = Result(**{**fields, "base_position": np.tile(r.base_position[0], (r.n_nodes, 1)),
                     "base_rpy": np.stack([0 * yaw, 0 * yaw, yaw], axis=1)})
    assert not np.any(animation._travel(spot, ts, animation._display_frame(spot))) and animation._turning(spot)
    path = stick_figure_gif(r, tmp_path / "walk.gif", fps=2, width=400)
    with Image.open(path) as im:
        im.seek(1)
        px = np.asarray(im.convert("RGB")).reshape(-1, 3).astype(int)
    arrow = np.array([0xE6, 0x00, 0x7E])
    moving = int(np.sum(np.abs(px - arrow).max(axis=1) < 40))
    spot_gif = stick_figure_gif(spot, tmp_path / "spot.gif", fps=2, width=400)
    with Image.open(spot_gif) as im:
        im.seek(1)
        px = np.asarray(im.convert("RGB")).reshape(-1, 3).astype(int)
    legend = int(np.sum(np.abs(px - arrow).max(axis=1) < 40))
    assert legend > 0 and moving > 2 * legend  # the arrow drawn, beside its legend entry; on the spot the entry only


@pytest.mark.parametrize("machine", [pytest.param(machines.hexapod, id="hexapod"),
                                     pytest.param(lambda: machines.cartesian_hexapod(up="y"), id="y-up",
                                                  marks=pytest.mark.slow)])
def test_gif(tmp_path, machine):
    r = make_result(machine(), K=31, duration=3.0)
    path = stick_figure_gif(r, tmp_path / "walk.gif", fps=10)
    with Image.open(path) as im:
        assert im.format == "GIF" and im.n_frames == 31
        assert im.size == (800, 480)
    side = stick_figure_gif(r, tmp_path / "side.gif", fps=4, width=640, view="side")
    with Image.open(side) as im:
        assert im.n_frames == 13 and im.size == (640, 384)
    with pytest.raises(ValueError, match="view"):
        stick_figure_gif(r, tmp_path / "x.gif", view="front")
    assert path.stat().st_size < 1_500_000
    assert leftovers(tmp_path) == []
