"""Turning gaits: the arc of the nominal body, footholds on it, periodicity up to the turn, errors, solves.

The expected numbers are recomputed here independently: explicit rotation matrices about Z, the turning
centre ``(v / w) left`` and the body pose at mid-stance applied to each leg's home point.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitopt.errors import GaitError, ProblemFileError
from gaitopt.gait import GaitParameters, make_program
from gaitopt.gait.serialize import program_from_dict, program_to_dict
from gaitopt.optimize.problem import load_problem
from gaitopt.optimize.solver import Solver, solve


import reference as ref

ROOT = Path(__file__).resolve().parents[1]
IN_PLACE = ROOT / "problems" / "hexapod_turn_in_place.toml"
ARC = ROOT / "problems" / "hexapod_turn_arc.toml"
HEX = ("RF", "RM", "RH", "LF", "LM", "LH")
HEX_FEET = np.array([(0.25, -0.20, -0.12), (0.0, -0.26, -0.12), (-0.25, -0.20, -0.12),
                     (0.25, 0.20, -0.12), (0.0, 0.26, -0.12), (-0.25, 0.20, -0.12)])
SMALL = ["solver.nodes_per_phase=2"]


def Rz(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def program(gait="tripod", **kw):
    base = dict(cycle_time=1.2, step_height=0.04, nominal_feet=HEX_FEET, speed=0.1, n_cycles=3, yaw_rate=0.2)
    base.update(kw)
    return make_program(HEX, gait, GaitParameters(**base))


def body_pose(v, w, t):
    """Independent nominal pose at t (Z up, forward +X): the start rotated about the centre (0, v / w, 0)."""
    c = np.array([0.0, v / w, 0.0])
    return Rz(w * t), c + Rz(w * t) @ (-c)


# ----------------------------------------------------------------------------- the program

@pytest.mark.parametrize("gait", ["tripod", "ripple", "wave"])
@pytest.mark.parametrize("v,w", [(0.1, 0.2), (0.0, 0.25), (0.08, -0.3)])
def test_footholds_are_the_nominal_pose_at_mid_stance(gait, v, w):
    prog = program(gait, speed=v, yaw_rate=w)
    homes = HEX_FEET * [1.0, 1.0, 0.0]  # the nominal feet on the ground, at t = 0
    assert len(prog.footholds) >= 2 * 6
    for f in prog.footholds:
        j = HEX.index(f.leg)
        tm = 0.5 * (f.t_start + f.t_end)
        if v:
            R, p = body_pose(v, w, tm)
        else:
            R, p = Rz(w * tm), np.zeros(3)
        assert np.abs(f.position - (p + R @ homes[j])).max() <= 1e-12, (f.leg, tm)
        # on the circle through the leg's home point about the turning centre
        c = np.array([0.0, v / w, 0.0])
        assert np.linalg.norm(f.position - c) == pytest.approx(np.linalg.norm(homes[j] - c), abs=1e-12)


def test_footholds_of_consecutive_cycles_differ_by_the_turn_about_the_centre():
    v, w, T = 0.1, 0.2, 1.2
    prog = program(speed=v, yaw_rate=w, n_cycles=4)
    c = np.array([0.0, v / w, 0.0])
    by_leg = {}
    for f in prog.footholds:
        by_leg.setdefault(f.leg, []).append(f)
    pairs = 0
    for fs in by_leg.values():
        for a in fs:
            for b in fs:
                if abs(b.t_start - a.t_start - T) < 1e-9:
                    pairs += 1
                    assert np.abs(b.position - (c + Rz(w * T) @ (a.position - c))).max() <= 1e-12
    assert pairs >= 6 * 3
    R, s = prog.cycle_motion(1)
    assert np.abs(R - Rz(w * T)).max() <= 1e-15
    assert np.abs(s - body_pose(v, w, T)[1]).max() <= 1e-15


def test_body_motion_is_the_arc_and_its_derivatives():
    v, w = 0.1, 0.2
    prog = program(speed=v, yaw_rate=w)
    t = np.linspace(0.0, prog.duration, 301)
    pos, vel, acc = prog.body_motion(t)
    for k in (0, 150, 300):
        assert np.abs(pos[k] - (body_pose(v, w, t[k])[1] + prog.body_height * np.array([0, 0, 1.0]))).max() <= 1e-14
    assert np.allclose(np.linalg.norm(pos[:, :2] - [0.0, v / w], axis=1), v / w, atol=1e-14)  # on the circle
    hd = 1e-5
    p1, v1, _ = prog.body_motion(t + hd)
    p0, v0, _ = prog.body_motion(t - hd)
    assert np.abs((p1 - p0) / (2 * hd) - vel).max() <= 1e-9
    assert np.abs((v1 - v0) / (2 * hd) - acc).max() <= 1e-9
    assert np.allclose(np.linalg.norm(acc, axis=1), v * w, atol=1e-14)  # centripetal, v^2 / r
    # the attitude: the heading w t about up, dR/dt = [w up]x R
    R = prog.body_attitude(t)
    assert np.abs(R[77] - Rz(w * t[77])).max() <= 1e-15
    dR = (prog.body_attitude(t + hd) - prog.body_attitude(t - hd)) / (2 * hd)
    assert np.abs(dR - ref.skew(prog.angular_velocity) @ R).max() <= 1e-9
    assert np.allclose(prog.angular_velocity, [0.0, 0.0, w])


def test_foot_motion_is_periodic_up_to_the_turn():
    prog = program(speed=0.1, yaw_rate=0.2)
    t = np.linspace(0.0, prog.cycle_time, 997)
    p0, v0, a0, s0 = prog.foot_motion(t)
    p1, v1, a1, s1 = prog.foot_motion(t + prog.cycle_time)
    R, s = prog.cycle_motion(1)
    assert np.array_equal(s0, s1)
    assert np.abs(p1 - (p0 @ R.T + s)).max() <= 1e-12
    assert np.abs(v1 - v0 @ R.T).max() <= 1e-12 and np.abs(a1 - a0 @ R.T).max() <= 1e-12
    assert np.abs(v0[s0]).max() == 0.0  # stance feet stand
    # swing velocity and acceleration are the derivatives of the position (finite differences)
    hd = 1e-6
    pp, vp, _, _ = prog.foot_motion(t + hd)
    pm, vm, _, _ = prog.foot_motion(t - hd)
    inside = prog.stance_at(t + hd) == prog.stance_at(t - hd)
    assert np.abs(((pp - pm) / (2 * hd) - v0)[inside]).max() <= 1e-6
    assert np.abs(((vp - vm) / (2 * hd) - a0)[inside]).max() <= 1e-4
    # a swing lands on the foothold it aims at: the foot is continuous at every touchdown
    for f in prog.footholds:
        if f.t_start > 0:
            before = prog.foot_motion(np.array([f.t_start - 1e-9]))[0][0, HEX.index(f.leg)]
            assert np.abs(before - f.position).max() <= 1e-8


def test_stance_feet_sweep_about_their_nominal_place_in_the_body_frame():
    prog = program(speed=0.1, yaw_rate=0.3)
    for f in prog.footholds[:12]:
        tm = 0.5 * (f.t_start + f.t_end)
        pos, _, _, _ = prog.feet_in_body(np.array([tm]))
        assert np.abs(pos[0, HEX.index(f.leg)] - prog.nominal_feet_body[HEX.index(f.leg)]).max() <= 1e-12
    t = np.linspace(0.05, 1.0, 50)
    hd = 1e-6
    r, dr, ddr, _ = prog.feet_in_body(t)
    rp, drp, _, _ = prog.feet_in_body(t + hd)
    rm, drm, _, _ = prog.feet_in_body(t - hd)
    assert np.abs((rp - rm) / (2 * hd) - dr).max() <= 1e-6
    assert np.abs((drp - drm) / (2 * hd) - ddr).max() <= 1e-4


def test_straight_programs_keep_their_footholds():
    """yaw_rate = 0 (given or not) is the straight program: footholds ``home + v t_mid forward`` and the cycle's
    stride, bit for bit equal to a program built without the key."""
    a = program(yaw_rate=None)
    b = program(yaw_rate=0.0)
    assert not a.turning and not b.turning and a.params.turn_radius is None
    t = np.linspace(-0.3, a.duration, 2001)
    for x, y in zip(a.foot_motion(t), b.foot_motion(t)):
        assert np.array_equal(x, y)
    for x, y in zip(a.body_motion(t), b.body_motion(t)):
        assert np.array_equal(x, y)
    homes = HEX_FEET * [1.0, 1.0, 0.0]
    for f in a.footholds:
        tm = 0.5 * (f.t_start + f.t_end)
        assert np.abs(f.position - (homes[HEX.index(f.leg)] + 0.1 * tm * np.array([1.0, 0, 0]))).max() <= 1e-15
    assert "yaw_rate" not in program_to_dict(a)["params"]
    assert np.array_equal(a.cycle_motion(2)[0], np.eye(3))
    # the straight line is the limit of the arc: a tiny yaw rate moves the footholds by ~ w
    c = program(yaw_rate=1e-9)
    assert c.turning
    d = max(np.abs(f.position - g.position).max() for f, g in zip(a.footholds, c.footholds))
    assert 0.0 < d <= 1e-9 * a.duration  # w t times the feet's distance from the body (< 1 m)


def test_turn_radius_gives_the_yaw_rate():
    p = program(speed=0.1, yaw_rate=None, turn_radius=0.5).params
    assert p.yaw_rate == pytest.approx(0.2) and p.turn_radius == 0.5
    q = program(speed=0.1, yaw_rate=None, turn_radius=-0.4).params
    assert q.yaw_rate == pytest.approx(-0.25)
    both = program(speed=0.1, yaw_rate=0.2, turn_radius=0.5).params
    assert both.yaw_rate == pytest.approx(0.2)
    assert program(speed=0.0, yaw_rate=0.3).params.turn_radius is None


@pytest.mark.parametrize("kw,key", [
    (dict(yaw_rate=float("nan")), "gait.yaw_rate"),
    (dict(yaw_rate="fast"), "gait.yaw_rate"),
    (dict(yaw_rate=float("inf")), "gait.yaw_rate"),
    (dict(yaw_rate=None, turn_radius=0.0), "gait.turn_radius"),
    (dict(yaw_rate=None, turn_radius=float("nan")), "gait.turn_radius"),
    (dict(yaw_rate=None, speed=0.0, turn_radius=0.5), "gait.turn_radius"),
    (dict(yaw_rate=0.3, turn_radius=0.5), "gait.turn_radius"),
])
def test_bad_turn_parameters_name_the_key(kw, key):
    with pytest.raises(GaitError) as e:
        program(**kw)
    assert e.value.key == key


def test_a_leg_that_never_lifts_cannot_turn():
    from gaitopt.gait import ContactSchedule

    sch = ContactSchedule.from_sets([(["RF", "RM", "RH", "LF", "LM", "LH"], 0.6), (["RF", "RH", "LM"], 0.6)], HEX)
    with pytest.raises(GaitError) as e:
        make_program(HEX, sch, GaitParameters(cycle_time=1.2, step_height=0.03, nominal_feet=HEX_FEET, speed=0.0,
                                              yaw_rate=0.2))
    assert e.value.key == "gait.phases"


def test_record_round_trip_keeps_the_turn():
    prog = program(speed=0.1, yaw_rate=0.2)
    rec = program_to_dict(prog)
    assert rec["params"]["yaw_rate"] == 0.2
    back = program_from_dict(rec)
    t = np.linspace(0.0, prog.duration, 500)
    for x, y in zip(prog.foot_motion(t), back.foot_motion(t)):
        assert np.abs(np.asarray(x, float) - np.asarray(y, float)).max() <= 1e-15


# ----------------------------------------------------------------------------- problem files

@pytest.mark.parametrize("overrides,key", [
    (["gait.turn_radius=0.4"], "gait.turn_radius"),           # disagrees with yaw_rate = 0.25 of the file
    (["gait.yaw_rate=20"], "gait.yaw_rate"),                  # out of the key's range
    (["gait.turn_radius=0.5", "gait.yaw_rate=null"], None),   # speed 0: a radius cannot be walked
])
def test_problem_keys_are_checked(overrides, key):
    if key is None:  # TOML has no null: remove the yaw rate by building from the raw tables instead
        from gaitopt.optimize.problem import problem_from_dict
        import tomllib

        raw = tomllib.loads(IN_PLACE.read_text())
        del raw["gait"]["yaw_rate"]
        raw["gait"]["turn_radius"] = 0.5
        with pytest.raises(ProblemFileError) as e:
            problem_from_dict(raw, IN_PLACE, "x")
        assert e.value.key == "gait.turn_radius"
        return
    with pytest.raises(ProblemFileError) as e:
        load_problem(IN_PLACE, overrides)
    assert e.value.key == key


def test_turning_needs_a_vertical_along_z():
    with pytest.raises(ProblemFileError) as e:
        _ = load_problem(ROOT / "problems" / "paper_example.toml", ["gait.yaw_rate=0.1"]).grid  # the grid raises
    assert e.value.key == "gait.yaw_rate" and "Z" in e.value.reason


def test_problem_files_are_the_documented_turns():
    a = load_problem(IN_PLACE)
    b = load_problem(ARC)
    assert a.program.speed == 0.0
    assert np.degrees(a.program.yaw_rate * a.program.cycle_time) == pytest.approx(14.32, abs=0.01)
    assert b.program.params.turn_radius == 0.5 and b.program.yaw_rate == pytest.approx(0.2)
    # turning is numbers of the same NLP (gait.yaw_rate and gait.speed are not structural keys)
    assert a.structure_key() == load_problem(ROOT / "problems" / "hexapod_tripod.toml").structure_key()


# ----------------------------------------------------------------------------- solves

@pytest.fixture(scope="module")
def arc(solved):
    return load_problem(ARC, SMALL), solved(ARC, *SMALL)  # test_solve.py's case of the arc, shared in its group


@pytest.mark.xdist_group("solve-hexapod_turn_arc")
def test_turning_arc_solves_periodic_up_to_the_turn(arc):
    problem, sol = arc
    assert sol.success, sol.report()
    r, grid = sol.result, problem.grid
    assert r.summary["dense_check"]["holds"]
    w, D = 0.2, problem.program.duration
    Rg = Rz(w * D)  # recomputed: the turn over the horizon
    c = np.array([0.0, 0.5, 0.0])
    assert np.abs(grid.rotation - Rg).max() <= 1e-15
    K = grid.n_intervals
    p0, pK = r.base_position[0], r.base_position[K]
    assert np.abs(pK - (c + Rg @ (p0 - c))).max() <= 1e-8  # the start turned about the centre
    assert r.base_rpy[K, 2] - r.base_rpy[0, 2] == pytest.approx(w * D, abs=1e-9)
    assert np.abs(r.base_rpy[K, :2] - r.base_rpy[0, :2]).max() <= 1e-9
    for name in ("base_velocity", "base_angular_velocity", "base_acceleration", "base_angular_acceleration"):
        a = getattr(r, name)
        assert np.abs(a[K] - Rg @ a[0]).max() <= 1e-8, name
    assert np.abs(r.foot_position[K] - (c + (r.foot_position[0] - c) @ Rg.T)).max() <= 1e-8
    assert np.abs(r.reactions[K] - r.reactions[0] @ Rg.T).max() <= 1e-9
    assert np.array_equal(r.gdf[K], r.gdf[0]) and np.array_equal(r.q[K], r.q[0])
    # the body turned: the yaw follows the heading within the tilt the optimiser uses
    assert np.abs(r.base_rpy[:, 2] - w * r.time).max() <= 0.1
    assert sol.integral < sol.nominal_integral


@pytest.mark.xdist_group("solve-hexapod_turn_arc")
def test_turning_plan_between_the_nodes(arc, tmp_path):
    """The dense evaluation from the stored record: its last row is the next cycle's start, turned."""
    from gaitopt.results.result import load_result

    problem, sol = arc
    sol.save(tmp_path / "arc", plots=False)
    res = load_result(tmp_path / "arc")
    d = res.dense(4)
    Rg = Rz(0.2 * problem.program.duration)
    assert np.abs(d.base_acceleration[-1] - Rg @ res.base_acceleration[0]).max() <= 1e-9
    assert np.abs(d.base_position[-1] - res.base_position[-1]).max() <= 1e-9
    assert np.abs(d.foot_position[-1] - res.foot_position[-1]).max() <= 1e-6  # program vs the IK of the node
    assert np.abs(d.gdf[-1] - res.gdf[0]).max() <= 1e-6 * max(1.0, np.abs(res.gdf).max())
    t = 0.5 * (res.time[3] + res.time[4])
    s = res.sample(np.array([t]))
    assert np.abs(s.foot_position[0] - problem.program.foot_motion(np.array([t]))[0][0]).max() <= 1e-12


def test_heading_cost_follows_the_turn():
    problem = load_problem(ARC, SMALL + ["cost.heading=1000"])
    sol = solve(problem)
    assert sol.success, sol.report()
    dev = np.abs(sol.result.base_rpy[:, 2] - 0.2 * sol.result.time)
    assert dev.max() <= 0.01, dev.max()


@pytest.mark.slow
def test_yaw_rate_is_a_parameter_of_the_built_nlp():
    """Two turns share one NLP (the sweeps reuse it): solved on the other's solver they agree with their own."""
    a = load_problem(IN_PLACE, SMALL)
    b = load_problem(IN_PLACE, SMALL + ["gait.yaw_rate=0.3"])
    assert a.structure_key() == b.structure_key()
    shared = Solver(a).solve(b)
    own = Solver(b).solve(b)
    assert shared.status == own.status == "Solve_Succeeded"
    assert shared.integral == pytest.approx(own.integral, rel=1e-6)
    assert np.abs(shared.result.base_rpy - own.result.base_rpy).max() <= 1e-5


@pytest.mark.slow
@pytest.mark.xdist_group("solve-hexapod_turn_in_place")  # the solve is test_solve.py's case of the turn
def test_turn_on_the_spot_replays_in_mujoco(solved):
    pytest.importorskip("mujoco")
    from gaitopt.simulate.replay import replay

    problem = load_problem(IN_PLACE, SMALL)
    sol = solved(IN_PLACE, *SMALL)
    assert sol.success, sol.report()
    rep = replay(sol.result, 2)
    r = rep.report
    assert rep.walked and not r["fell"]
    assert r["planned_heading"] == pytest.approx(2 * 0.25 * problem.program.duration)
    assert abs(r["heading_error"]) <= 0.02 * r["planned_heading"]
    assert r["position_error"] <= 0.01
