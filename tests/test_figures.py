"""The figures a user reads are of the plan at every instant: recomputed from the 1 kHz export by independent
formulas (trapezoids of Q², Q dq, J*; maxima over the export's rows), the left limit of every node in the
dense evaluation and the export, and the same numbers in summary.json, the solve table, report.html, the plot
titles and a sweep's summary.csv. The committed main-job result is the fixture: nothing here solves."""
from __future__ import annotations

import csv
import dataclasses
import io
import json
import shutil
import types
from pathlib import Path

import numpy as np
import pytest

from gaitopt.machine import generators as machines
from gaitopt.results import plots
from gaitopt.results.checks import _refinement, dense_check
from gaitopt.results.export import controller_table, write_export
from gaitopt.results.figures import figures, integrate
from gaitopt.results.result import Result, load_result

ROOT = Path(__file__).resolve().parents[1]
TRIPOD = ROOT / "results" / "hexapod_tripod"
RATE = 1000.0


@pytest.fixture(scope="module")
def tripod():
    return load_result(TRIPOD)


@pytest.fixture(scope="module")
def export(tripod, tmp_path_factory):
    """The committed plan at 1 kHz, read back from the CSV file as a user would."""
    path = write_export(tripod, tmp_path_factory.mktemp("export") / "plan.csv", RATE)
    with open(path, newline="") as f:
        rows = list(csv.reader(f))
    return {h: np.array([float(r[i]) for r in rows[1:]]) for i, h in enumerate(rows[0])}


@pytest.fixture(scope="module")
def html(tripod):
    from gaitopt.results.report import report_html

    return report_html(tripod)


def _trapezoid(y, t):
    """Plain trapezoid rule (two rows at one time, a jump, bound no area)."""
    return float(np.sum(0.5 * (y[1:] + y[:-1]) * np.diff(t)))


# ------------------------------------------------------------------------------ against the 1 kHz export

def test_figures_recomputed_from_the_1khz_export(tripod, export):
    """Every headline figure from the export's rows by its own formula: integrals as trapezoids over the
    export's 1 ms steps, RMS by quadrature, peaks as maxima. The node-only figures these replace are far off
    (the README's table: a coxa's peak GDF at the nodes is a third below its peak between them)."""
    f = tripod.figures()
    assert f.source == "dense" and f.per_interval == 10 and f.instants == 10 * 11 + 1
    c, t = export, export["time"]
    T = t[-1] - t[0]
    assert T == pytest.approx(f.duration) == pytest.approx(1.0)
    m = tripod.machine
    k = np.asarray(tripod.summary["plan"]["weights"], float).reshape(-1)
    work = 0.0
    for n in m.joint_names:
        Q, dq = c[f"{n}_gdf"], c[f"{n}_dq"]
        P = np.maximum(Q * dq, 0.0)
        # the export holds every dense instant (t_k + j h / 10 is on the 1 ms grid) and more
        assert np.abs(Q).max() >= f.peak_gdf[n] * (1 - 1e-9)
        assert np.abs(Q).max() == pytest.approx(f.peak_gdf[n], rel=2e-3), n
        assert np.sqrt(_trapezoid(Q * Q, t) / T) == pytest.approx(f.rms_gdf[n], rel=2e-3), n
        assert np.abs(dq).max() == pytest.approx(f.peak_dq[n], rel=2e-3), n
        # (a peak between two dense instants: within 0.2 % of the plan's largest peak power)
        assert P.max() >= f.peak_power[n] * (1 - 1e-9)
        assert P.max() == pytest.approx(f.peak_power[n], rel=2e-3, abs=2e-3 * max(f.peak_power.values())), n
        w = _trapezoid(P, t)
        assert w == pytest.approx(f.positive_work_by_joint[n] * f.cycles, rel=1e-2, abs=1e-4), n
        assert w / T == pytest.approx(f.mean_positive_power[n], rel=1e-2, abs=1e-4), n
        work += w
    assert work == pytest.approx(f.positive_work_total, rel=2e-3)
    assert f.positive_work == pytest.approx(f.positive_work_total / f.cycles) and f.cycles == 1
    assert _trapezoid(c["J"], t) == pytest.approx(f.integral_J, rel=5e-4)
    # the optimiser's quadrature is another number, 0.2 % lower: the headline is not it
    assert abs(f.integral_J_quadrature / f.integral_J - 1) > 1e-3
    joule = _trapezoid(sum(k[i] * c[f"{n}_gdf"] ** 2 for i, n in enumerate(m.joint_names)), t)
    assert joule == pytest.approx(f.joule, rel=5e-4)
    assert joule > 1.02 * _trapezoid(c["J"], t)  # the swing legs' share: J* holds the stance legs only
    up = tripod.up
    p = np.stack([c["base_x"], c["base_y"], c["base_z"]], axis=1)
    ph = p - (p @ up)[:, None] * up
    distance = float(np.linalg.norm(ph[-1] - ph[0]))
    assert distance == pytest.approx(f.distance, rel=1e-9) and distance == pytest.approx(0.1, rel=1e-6)
    g = float(np.linalg.norm(m.gravity))
    assert work / (m.total_mass * g * distance) == pytest.approx(f.cost_of_transport, rel=2e-3)
    # friction and normal force over the stance feet of the export
    usage, fn_min = [], []
    for leg in m.leg_names:
        F = np.stack([c[f"{leg}_F{a}"] for a in "xyz"], axis=1)
        fn = F @ up
        ft = np.linalg.norm(F - fn[:, None] * up, axis=1)
        st = c[f"stance_{leg}"] == 1
        usage.append((ft[st] / (tripod.mu * fn[st])).max())
        fn_min.append(fn[st].min())
    assert max(usage) == pytest.approx(f.worst_friction_usage["value"], rel=2e-3)
    assert min(fn_min) == pytest.approx(f.min_normal_force["value"], rel=2e-3)


def test_figures_and_dense_check_read_the_same_instants(tripod):
    """One evaluation: the headline's peak GDF, friction usage, normal force, joint rate and integral are the
    dense check's worst values exactly (the tripod's efforts and velocities are all 6)."""
    f = tripod.figures()
    check = dense_check(tripod, 10, 0.01)
    items = {i.name: i for i in check.items}
    assert f.integral_J == check.integral_J
    assert max(f.peak_gdf.values()) == items["effort"].value
    assert f.worst_friction_usage["value"] == items["friction"].value
    assert f.min_normal_force["value"] == items["normal force"].value
    assert max(f.peak_dq.values()) == items["joint velocity"].value
    assert check.n_instants == f.instants


def test_actuator_figures_by_hand():
    """Constant Q and dq on one joint: the figures in closed form; the opposite sign does no positive work."""
    m = machines.hexapod()
    K, T = 5, 2.0
    t = np.linspace(0.0, T, K)
    z3, zl = np.zeros((K, 3)), np.zeros((K, m.n_legs, 3))
    E, V = m.limits("effort")[0, 1], m.limits("velocity")[0, 1]

    def result(sign):
        Q, dq = zl.copy(), zl.copy()
        Q[:, 0, 1], dq[:, 0, 1] = 2.0, 3.0 * sign
        pos = np.tile([0.0, 0.0, 0.12], (K, 1)) + t[:, None] * [0.05, 0.0, 0.0]
        return Result(m, t, np.zeros(K), np.ones((K, m.n_legs), bool), pos, z3, z3, z3, z3, z3, zl, dq, zl, Q,
                      zl, zl, np.zeros(K), mu=0.5)

    f = figures(result(+1))
    n = m.joint_names[1]
    assert f.source == "rows" and f.cycles == 1
    assert f.rms_gdf[n] == pytest.approx(2.0) and f.peak_gdf[n] == 2.0 and f.peak_dq[n] == 3.0
    assert f.peak_power[n] == 6.0 and f.mean_positive_power[n] == pytest.approx(6.0)
    assert f.positive_work == pytest.approx(12.0) and f.peak_positive_power == pytest.approx(6.0)
    assert f.joule == pytest.approx(m.default_weights()[0, 1] * 4.0 * T)
    assert f.distance == pytest.approx(0.1)
    assert f.cost_of_transport == pytest.approx(12.0 / (m.total_mass * 9.81 * 0.1), rel=1e-3)
    assert f.motor_usage[n] == pytest.approx(2.0 / E + 3.0 / V)
    g = figures(result(-1))  # braking: no positive work, the usage the larger of the two ratios
    assert g.positive_work == 0.0 and g.peak_power[n] == 0.0 and g.rms_gdf[n] == pytest.approx(2.0)
    assert g.motor_usage[n] == pytest.approx(max(2.0 / E, 3.0 / V))


def test_integrate_excludes_jumps():
    m = machines.hexapod()
    K = 4
    z3, zl = np.zeros((K, 3)), np.zeros((K, m.n_legs, 3))
    st = np.ones((K, m.n_legs), bool)

    def rows(t, stance):
        return Result(m, t, np.zeros(K), stance, z3, z3, z3, z3, z3, z3, zl, zl, zl, zl, zl, zl, np.zeros(K))

    # two rows at t = 1: a jump from 2 to 4 bounds no area
    assert integrate(rows([0.0, 1.0, 1.0, 2.0], st), [0.0, 2.0, 4.0, 4.0]) == pytest.approx(1.0 + 4.0)
    # a stance switch between rows without a left limit: the left value holds up to the switch
    sw = st.copy()
    sw[2:, 0] = False
    assert integrate(rows([0.0, 1.0, 2.0, 3.0], sw), [1.0, 3.0, 5.0, 7.0]) == pytest.approx(2.0 + 3.0 + 6.0)


# ------------------------------------------------------------------------------ left limits

def test_dense_evaluation_holds_the_left_limit_of_every_node(tripod):
    """Every node but the first as two rows: the end of the interval before it (its own accelerations, held
    constant on it) and the start of the one after; the jump between them is real and the left row is the
    limit from the left of the plan sampled inside the interval."""
    r = tripod
    d = r.dense(10)
    ks, ss = d.grid_index
    h = np.diff(r.time)
    np.testing.assert_allclose(r.time[ks] + ss, d.time, rtol=0, atol=1e-15)  # (interval, offset) is the row
    assert np.all((ss >= 0) & (ss <= h[ks] * (1 + 1e-12)))
    pairs = np.flatnonzero(np.diff(d.time) == 0)
    np.testing.assert_array_equal(d.time[pairs], r.time[1:])
    jumps = []
    for a in pairs:
        k = int(np.searchsorted(r.time, d.time[a]))
        left, right = a, a + 1
        assert ks[left] == k - 1 and ss[left] == pytest.approx(h[k - 1], rel=1e-15)
        np.testing.assert_array_equal(d.base_acceleration[left], r.base_acceleration[k - 1])
        np.testing.assert_array_equal(d.base_acceleration[right], r.base_acceleration[k % (r.n_nodes - 1)])
        # continuity of the body (the NLP's) and the limit from the left of the driving forces
        np.testing.assert_allclose(d.base_position[left], r.base_position[k], atol=1e-7)
        before = r.sample([d.time[a] - 1e-7])
        assert np.abs(before.gdf[0] - d.gdf[left]).max() < 1e-5
        assert np.abs(before.dq[0] - d.dq[left]).max() < 1e-5
        # the joint accelerations of the left row are those of the interval's end (finite differences)
        prev = r.sample([d.time[a] - 2e-6, d.time[a] - 1e-6])
        fd = (prev.dq[1] - prev.dq[0]) / 1e-6
        assert np.abs(fd - d.ddq[left]).max() < 1e-3 * max(1.0, np.abs(d.ddq[left]).max())
        jumps.append(np.abs(d.gdf[right] - d.gdf[left]).max())
    assert max(jumps) > 0.05  # N m: at a node inside a phase the driving forces jump with the acceleration


def test_refinement_points_are_the_rows_they_name(tripod):
    """A bound passed only at a node's left limit asks for the point (interval, h): the interval's end."""
    r = tripod
    d = r.dense(10)
    ks, ss = d.grid_index
    pairs = np.flatnonzero(np.diff(d.time) == 0)
    a = int(pairs[2])  # the left limit of node 3, inside the first phase
    excess = np.full(d.n_nodes, -1.0)
    excess[a] = 0.5
    assert _refinement(d, [excess]) == ((2, float(r.time[3] - r.time[2])),)
    excess[a + 1] = 0.7  # its right side is the node itself, offset 0: no point is added for it
    assert _refinement(d, [excess]) == ((2, float(r.time[3] - r.time[2])),)
    found = _refinement(d, [np.random.default_rng(1).uniform(0.1, 1.0, d.n_nodes)])
    assert len(found) >= (r.n_nodes - 1) // 2  # one per interval, except where the node itself is the worst
    for k, s in found:
        assert 0 < s <= r.time[k + 1] - r.time[k]
        assert np.any((ks == k) & (ss == s))  # a row of the dense evaluation


def test_export_carries_both_sides_of_every_node(tripod, export):
    """Two rows at every node after the first, left limit first, equal to the dense evaluation's rows; the
    rate's instants in between; the stance flags change across the two rows of a switch."""
    t = export["time"]
    assert np.all(np.diff(t) >= 0)
    assert len(t) == 1001 + (tripod.n_nodes - 1)  # 0 .. 1 s at 1 ms, and a second row at 10 nodes
    pairs = np.flatnonzero(np.diff(t) == 0)
    np.testing.assert_array_equal(t[pairs], tripod.time[1:])
    d = tripod.dense(10)
    dp = np.flatnonzero(np.diff(d.time) == 0)
    cols = d.columns()
    for name in ("RM_femur_gdf", "RM_femur_ddq", "base_ax", "LF_Fz", "J", "stance_RF"):
        np.testing.assert_array_equal(export[name][pairs], cols[name][dp], err_msg=name)  # left limits
        np.testing.assert_array_equal(export[name][pairs + 1], cols[name][dp + 1], err_msg=name)  # right sides
    k = int(np.flatnonzero(t[pairs] == 0.5)[0])
    assert export["stance_RF"][pairs[k]] == 0 and export["stance_RF"][pairs[k] + 1] == 1
    # in memory too, and at a rate that misses the nodes: they are there all the same
    c = controller_table(tripod, 7.0)
    assert set(tripod.time) <= set(c["time"]) and len(c["time"]) == 6 + 1 + 2 * (tripod.n_nodes - 1)


# ------------------------------------------------------------------------------ where the figures are shown

def _assert_close(a, b, path="headline"):
    """Nested dicts and lists equal in structure and text, their numbers to 1e-12 relative."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and set(a) == set(b), f"{path}: keys {sorted(a)} != {sorted(b)}"
        for k in a:
            _assert_close(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            _assert_close(x, y, f"{path}[{i}]")
    elif isinstance(a, (int, float)) and not isinstance(a, bool):
        assert b == pytest.approx(a, rel=1e-12, abs=1e-14), f"{path}: {a} != {b}"
    else:
        assert a == b, f"{path}: {a!r} != {b!r}"


def test_summary_headline_is_the_dense_figures(tripod):
    doc = json.loads((TRIPOD / "summary.json").read_text())
    head = doc["headline"]
    f = tripod.figures().to_dict()
    assert head["source"] == "dense"
    _assert_close(head, json.loads(json.dumps(f)))  # recomputed here: equal to round-off
    assert head["integral_J"] == doc["dense_check"]["integral_J"]
    assert head["integral_J_quadrature"] == doc["solver"]["integral_J"]
    nominal = doc["nominal"]
    assert nominal["source"] == "dense" and nominal["integral_J"] > head["integral_J"]
    assert nominal["integral_J_quadrature"] == doc["solver"]["nominal_integral_J"]
    # the nominal figure by the headline's rule: within 0.5 % of the optimiser's quadrature of it
    assert nominal["integral_J"] == pytest.approx(nominal["integral_J_quadrature"], rel=5e-3)


def test_solve_table_prints_the_dense_figures(tripod):
    from rich.console import Console

    from gaitopt.cli.solve_cmds import _print_solution

    f = tripod.figures()
    check = dense_check(tripod, 10, 0.01)
    sol = types.SimpleNamespace(result=tripod, status="Solve_Succeeded", iterations=39, wall_time=1.0,
                                build_time=2.0, dense=check, nominal_integral=tripod.summary["nominal"][
                                    "integral_J_quadrature"],
                                problem=types.SimpleNamespace(name="hexapod_tripod",
                                                              settings=types.SimpleNamespace(formulation="analytic")))
    buf = io.StringIO()
    _print_solution(Console(file=buf, width=200), sol)
    lines = {ln.split("│")[1].strip(): ln for ln in buf.getvalue().splitlines() if ln.count("│") >= 3}
    assert f"{f.integral_J:.6g} (the plan at every instant; nominal program" in lines["integral of J*"]
    assert f"{f.integral_J_quadrature:.6g}" in lines["optimiser's quadrature of J*"]
    assert f"{f.worst_friction_usage['value']:.3f}" in lines["worst friction-cone usage"]
    assert f"{check.items[0].value:.4g}" in lines["friction"]  # the same number twice
    assert f"{f.positive_work:.4g} J per cycle" in lines["positive mechanical work"]
    assert f"{f.cost_of_transport:.4g}" in lines["cost of transport"]
    # the joint whose peak between the nodes is furthest above its peak at the nodes
    at_nodes = {n: float(np.abs(tripod.gdf[:, j, i]).max()) for j, leg in enumerate(tripod.machine.legs)
                for i, n in enumerate(jt.name for jt in leg.joints)}
    n = max(at_nodes, key=lambda n: f.peak_gdf[n] / at_nodes[n])
    assert f.peak_gdf[n] > 1.2 * at_nodes[n]
    cells = [c.strip() for c in lines[n].split("│")[1:-1]]
    assert cells[1] == f"{f.peak_gdf[n]:.4g}" != f"{at_nodes[n]:.4g}"
    assert cells[3] == f"{f.rms_gdf[n]:.4g}" and cells[4] == f"{f.peak_dq[n]:.4g}"


def test_report_and_plot_titles_carry_the_headline(tripod, html):
    f = tripod.figures()
    assert html.count("data:image/png;base64,") == len(plots.PLOTS) == 6
    assert f"<td>{f.integral_J:.6g} (the plan at every instant; nominal program" in html
    assert f"<td>{f.integral_J_quadrature:.6g} (nominal program" in html
    assert "<td>optimiser&#x27;s quadrature of J*</td>" in html
    for n in tripod.machine.joint_names:
        assert f"<tr><td>{n}</td><td>{f.peak_gdf[n]:.4g}</td>" in html
    fig = plots.cost_profile(tripod)
    assert f"\u222bJ* dt = {f.integral_J:.4g} (" in fig.axes[0].get_title() and "% vs nominal" in fig.axes[0].get_title()


def test_report_embeds_the_plot_files_it_is_written_with(tripod, tmp_path):
    """A result folder's report shows the same pictures as its PNG files (each figure drawn once); with SVG
    files, it draws PNGs of its own, of the same plots."""
    import base64
    import re

    from gaitopt.results.report import REPORT_FILE, write_outputs

    write_outputs(tripod, tmp_path / "png", animation=False)
    text = (tmp_path / "png" / REPORT_FILE).read_text()
    shown = dict(re.findall(r'<figure id="(\w+)"><img alt="\w+" src="data:image/png;base64,([^"]+)"', text))
    assert list(shown) == list(plots.PLOTS)
    for name, data in shown.items():
        assert base64.b64decode(data) == (tmp_path / "png" / f"{name}.png").read_bytes(), name
    write_outputs(tripod, tmp_path / "svg", fmt="svg", animation=False)
    drawn = dict(re.findall(r'<figure id="(\w+)"><img alt="\w+" src="data:image/png;base64,([^"]+)"',
                            (tmp_path / "svg" / REPORT_FILE).read_text()))
    assert list(drawn) == list(plots.PLOTS)
    assert all(base64.b64decode(drawn[n])[:8] == b"\x89PNG\r\n\x1a\n" and drawn[n] != shown[n] for n in drawn)


def test_report_judges_the_bounds_over_the_plan_at_every_instant(tripod):
    """A friction cone met at the nodes and passed between them (the record's mu set so that the plan's worst
    usage at every instant is 1.005, 0.5 % past the cone, while its worst at the nodes stays inside) is "within
    tolerance" under the dense check's tolerance (1 %), and "violated" under one below its excess."""
    from gaitopt.results.report import bounds_reached

    def friction_of(result, **kw):
        reached = [b for b in bounds_reached(result, **kw) if b["what"] == "friction-cone usage"]
        return max(reached, key=lambda b: b["value"]) if reached else None

    rows = plots.plot_rows(tripod)  # the plan at every instant, evaluated once
    nodes = float(np.nanmax(tripod.friction_usage()))
    every = float(np.nanmax(rows.friction_usage()))
    assert every == pytest.approx({i.name: i for i in dense_check(tripod).items}["friction"].value, rel=1e-12)
    assert every > 1.02 * nodes  # the plan's feet use more of their cones between the nodes than at them
    record = dataclasses.replace(tripod, mu=tripod.mu * every / 1.005)
    rows = dataclasses.replace(rows, mu=record.mu)
    assert friction_of(record) is None or friction_of(record)["status"] == "active"
    worst = friction_of(record, rows=rows, allow=0.01)
    assert worst["status"] == "within tolerance" and worst["value"] == pytest.approx(1.005, rel=1e-12)
    strict = friction_of(record, rows=rows, allow=0.004)
    assert strict["status"] == "violated"
    # report.html judges the same rows with the dense check's tolerance
    from gaitopt.results.report import report_html

    assert (f"<tr><td>friction-cone usage</td><td>{worst['who']}</td><td>{worst['time']:.4g}</td><td>1.005</td>"
            "<td>1</td><td></td><td>within tolerance</td></tr>") in report_html(record)


def test_torque_speed_plot(tripod, tmp_path):
    """Operating points of the dense plan, stance and swing apart; the limits' box and the motor line."""
    fig = plots.torque_speed(tripod)
    m = tripod.machine
    assert len(fig.axes) == 3 * m.n_legs
    d = plots.plot_rows(tripod)
    j, i = 1, 1  # RM_femur
    ax = fig.axes[3 * j + i]
    assert ax.get_title() == "RM_femur"
    stance, swing = ax.lines[0], ax.lines[1]
    xs, ys = np.asarray(stance.get_xdata(), float), np.asarray(stance.get_ydata(), float)
    keep = np.isfinite(xs)
    st = d.stance[:, j]
    np.testing.assert_array_equal(np.sort(xs[keep]), np.sort(d.dq[st, j, i]))
    np.testing.assert_array_equal(np.sort(ys[keep]), np.sort(d.gdf[st, j, i]))
    assert np.isfinite(np.asarray(swing.get_xdata(), float)).sum() == (~st).sum()
    box, corners, motor = ax.lines[2], ax.lines[3], ax.lines[4]
    np.testing.assert_array_equal(box.get_xdata(), [-6, 6, 6, -6, -6])
    np.testing.assert_array_equal(corners.get_ydata(), [-6, -6, 6, 6])
    np.testing.assert_array_equal(motor.get_xdata(), [0, 6])
    np.testing.assert_array_equal(motor.get_ydata(), [6, 0])
    path = tmp_path / "torque_speed.png"
    fig.savefig(path, dpi=60)
    assert path.stat().st_size > 20_000


def test_sweep_summary_from_dense_headlines_and_older_points(tripod, tmp_path):
    """summary.csv: the points' dense headlines; a point written before them (node-only headline, no
    ``source``) has its figures computed from its folder, so every row means the same."""
    from gaitopt.sweeps.folder import rebuild_summary
    from gaitopt.sweeps.plots import PLOTS, figures as sweep_figures

    d = tmp_path / "sweep"
    d.mkdir()
    pts = [{"index": i, "name": f"point_{i:04d}", "params": {"gait.speed": 0.1 + 0.01 * i}} for i in range(3)]
    (d / "sweep.json").write_text(json.dumps({"keys": ["gait.speed"], "zip": False, "points": pts}))
    tripod.with_headline().save(d / "point_0000", plots=False)
    old = {"integral_J": tripod.summary["solver"]["integral_J"], "integral_J_nodes": 0.0967755,
           "peak_gdf": {n: 0.0 for n in tripod.machine.joint_names}, "worst_friction_usage": None}
    dataclasses.replace(tripod, summary={**tripod.summary, "headline": old}).save(d / "point_0001", plots=False)
    (d / "point_0002").mkdir()
    (d / "point_0002" / "failed.json").write_text(json.dumps({"status": "Infeasible_Problem_Detected"}))
    rows = rebuild_summary(d)
    f = tripod.figures()
    with open(d / "summary.csv", newline="") as fh:
        table = list(csv.DictReader(fh))
    for row in table[:2]:
        assert float(row["integral_J"]) == f.integral_J
        assert float(row["integral_J_quadrature"]) == f.integral_J_quadrature
        assert float(row["peak_gdf_RH_coxa"]) == f.peak_gdf["RH_coxa"]
        assert float(row["rms_gdf_LM_femur"]) == f.rms_gdf["LM_femur"]
        assert float(row["peak_dq_max"]) == max(f.peak_dq.values())
        assert float(row["positive_work"]) == f.positive_work
        assert float(row["cost_of_transport"]) == f.cost_of_transport
        assert float(row["joule"]) == f.joule
        assert float(row["min_normal_force"]) == f.min_normal_force["value"]
        assert row["min_normal_force_leg"] == f.min_normal_force["leg"]
    assert table[2]["status"] == "Infeasible_Problem_Detected" and table[2]["integral_J"] == ""
    figs = sweep_figures(rows, ["gait.speed"])
    assert set(figs) == set(PLOTS)
    ax = figs["cost_of_transport.png"].axes[0]
    np.testing.assert_allclose(np.asarray(ax.lines[0].get_ydata(), float)[:2], [f.cost_of_transport] * 2)
    figs["cost_of_transport.png"].savefig(tmp_path / "cot.png", dpi=60)
    shutil.rmtree(d)
