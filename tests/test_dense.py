"""The plan between its shooting nodes: sampling against Pinocchio and finite differences, the dense check,
refinement, scale invariance, and ``gaitopt verify``.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest


import reference as ref
from gaitopt import cli
from gaitopt.conventions import rpy_to_matrix
from gaitopt.errors import GaitoptError
from gaitopt.optimize.problem import load_problem
from gaitopt.optimize.solver import Solver, solve
from gaitopt.results.checks import dense_check
from gaitopt.results.result import load_result

ROOT = Path(__file__).resolve().parents[1]
TRIPOD = ROOT / "problems" / "hexapod_tripod.toml"
SMALL = ["solver.nodes_per_phase=2"]
#: the tripod's solve is test_solve.py's (conftest's shared ``solved``): one worker does both
pytestmark = pytest.mark.xdist_group("solve-hexapod_tripod")


@pytest.fixture(scope="module")
def tripod(solved):
    return load_problem(TRIPOD, SMALL), solved(TRIPOD, *SMALL)


@pytest.fixture(scope="module")
def coarse():
    """The tripod with constraints at its nodes only (no points between them, no refinement)."""
    problem = load_problem(TRIPOD, SMALL + ["solver.sub_instants=0", "solver.refinements=0"])
    return problem, Solver(problem).solve()


def test_sample_at_the_nodes_is_the_node_rows(tripod):
    _, sol = tripod
    r = sol.result
    s = r.sample(r.time[:-1])
    for name in ("base_position", "base_rpy", "base_velocity", "base_angular_velocity"):
        assert np.abs(getattr(s, name) - getattr(r, name)[:-1]).max() < 1e-12, name
    # joints: the NLP holds the feet to IPOPT's tolerance, the sample solves the IK exactly
    assert np.abs(s.q - r.q[:-1]).max() < 1e-4
    assert np.abs(s.gdf - r.gdf[:-1]).max() < 1e-3 * np.abs(r.gdf).max()
    assert np.array_equal(s.stance, r.stance[:-1])


def test_samples_between_nodes_against_pinocchio(tripod):
    """At instants inside the intervals: feet on the program (Pinocchio's kinematics), and the GDF and reactions
    equal a KKT solve built from Pinocchio's RNEA and foot Jacobians."""
    problem, sol = tripod
    r = sol.result
    t = np.sort(np.concatenate([0.5 * (r.time[:-1] + r.time[1:]), r.time[:-1] + 0.13 * np.diff(r.time)]))
    s = r.sample(t)
    pm = ref.PinMachine.from_machine(problem.machine)
    w = np.asarray(problem.settings.weights).reshape(-1, 3)
    pos, vel, acc, stance = problem.program.foot_motion(t)
    assert np.array_equal(stance, s.stance)
    worst = {"feet": 0.0, "vel": 0.0, "acc": 0.0, "gdf": 0.0, "F": 0.0}
    for k in range(len(t)):
        st = s.state(k)
        worst["feet"] = max(worst["feet"], np.abs(pm.foot_positions(st) - pos[k]).max())
        worst["vel"] = max(worst["vel"], np.abs(pm.foot_velocities(st) - vel[k]).max())
        worst["acc"] = max(worst["acc"], np.abs(pm.foot_accelerations(st) - acc[k]).max())
        d = pm.kkt_distribution(st, s.stance[k], w)
        worst["gdf"] = max(worst["gdf"], np.abs(s.gdf[k] - d.gdf).max() / max(1.0, np.abs(d.gdf).max()))
        worst["F"] = max(worst["F"], np.abs(s.reactions[k] - d.reactions).max() / max(1.0, np.abs(d.reactions).max()))
    assert worst["feet"] < 1e-9 and worst["vel"] < 1e-9 and worst["acc"] < 1e-8, worst
    assert worst["gdf"] < 1e-9 and worst["F"] < 1e-9, worst


def test_body_between_nodes_is_the_interval_integration(tripod):
    """Finite differences of the sampled body: dp/dt = v, dv/dt = W, and R(t) against an independent attitude
    propagation dR/dt = [omega_k + eps_k s]x R."""
    _, sol = tripod
    r = sol.result
    k, h = 3, r.time[4] - r.time[3]
    dt = 1e-6
    t = r.time[k] + np.array([0.4 * h - dt, 0.4 * h, 0.4 * h + dt])
    s = r.sample(t)
    assert np.allclose((s.base_position[2] - s.base_position[0]) / (2 * dt), s.base_velocity[1], atol=1e-7)
    assert np.allclose((s.base_velocity[2] - s.base_velocity[0]) / (2 * dt), s.base_acceleration[1], atol=1e-6)
    R = rpy_to_matrix(r.base_rpy[k])
    steps = 2000
    for i in range(steps):
        R = pin.exp3((r.base_angular_velocity[k] + r.base_angular_acceleration[k] * (i + 0.5) * 0.4 * h / steps)
                     * 0.4 * h / steps) @ R
    # the optimiser's own integration of the rpy rates (two RK4 steps per interval) against the exact rotation:
    # 1.6e-7 on the main job's grid
    assert np.abs(rpy_to_matrix(s.base_rpy[1]) - R).max() < 1e-6


def test_dense_rows_show_both_sides_of_every_node_and_switch(tripod):
    """Two rows at every node after the first, the left limit (the end of the interval before it) first; the
    stance sets differ across the tripod's two switches per cycle and nowhere else."""
    _, sol = tripod
    r = sol.result
    d = r.dense(4)
    t = d.time
    assert np.all(np.diff(t) >= 0)
    same = np.flatnonzero(np.diff(t) == 0)
    np.testing.assert_array_equal(t[same], r.time[1:])  # every node but the first, once each
    ks, ss = d.grid_index
    h = np.diff(r.time)
    np.testing.assert_array_equal(ks[same], np.arange(r.n_nodes - 1))  # the left limit: interval k - 1 ...
    np.testing.assert_allclose(ss[same], h, rtol=1e-15)  # ... at its end
    switched = [a for a in same if not np.array_equal(d.stance[a], d.stance[a + 1])]
    assert len(switched) == 2  # 0.5 s and the period


def test_nodes_only_plan_fails_between_nodes_and_is_no_success(coarse):
    """Constraints at the nodes only: the NLP holds them there, the dense check finds a bound passed between
    them, and the solve is not a success (nothing would be written)."""
    _, sol = coarse
    assert sol.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert not [v for v in sol.violations if v["amount"] > 1e-6]
    assert sol.dense is not None and not sol.dense.holds
    bad = sol.dense.violations[0]
    assert bad.excess > bad.allowance and bad.unit in ("rad", "N", "", "m", "rad/s", "N m")
    assert not sol.success and not sol.result.summary["solver"]["success"]
    assert sol.dense.refine  # it says where to add points


def test_refined_plan_holds_between_nodes(tripod):
    _, sol = tripod
    assert sol.success, sol.report()
    assert sol.dense.holds and sol.result.summary["dense_check"]["holds"]
    assert sol.result.summary["dense_check"]["samples_per_interval"] >= 10
    # with 20 instants per interval too
    assert dense_check(sol.result, 20, sol.dense.tol).holds


def _lifted(result, k, height):
    """``result`` with its body ``height`` [m] higher at node ``k``."""
    pos = result.base_position.copy()
    pos[k] += height * result.up
    return dataclasses.replace(result, base_position=pos)


def test_dense_check_finds_an_injected_violation(tripod):
    """Moving the body 3 cm up at one node puts it above its height bound: found, at that instant, in metres."""
    _, sol = tripod
    r = sol.result
    k = 2
    check = dense_check(_lifted(r, k, 0.03), 10, 0.01)
    item = {i.name: i for i in check.items}["body height"]
    assert not item.holds and item.unit == "m"
    assert item.time == pytest.approx(r.time[k], abs=0.5 * (r.time[k + 1] - r.time[k]))
    assert 0.015 < item.excess < 0.031


@pytest.mark.slow  # two refinement solves
def test_a_round_that_does_not_converge_is_solved_again_with_more_instants(coarse, monkeypatch):
    """A back-off that no plan can meet (10 kN more normal force on every stance foot) makes the first refinement
    round fail; the round is then solved again from the same plan with the bounds at one more instant of every
    interval and no new back-off, and converges."""
    from gaitopt.optimize import solver as S

    _, sol = coarse
    calls, original = [], S.backoff

    def unmeetable(problem, dense):
        calls.append(dense)
        return (("normal force", 1e4),) if len(calls) == 1 else original(problem, dense)

    monkeypatch.setattr(S, "backoff", unmeetable)
    stages = []

    class Progress:
        def __call__(self, *a):
            pass

        def say(self, text):
            stages.append(text)

    out = S.refine(sol, Progress(), refinements=1)
    retried = [t for t in stages if "instead of the bounds backed off further" in t]
    assert len(retried) == 1 and "round 2 ended" in retried[0], stages
    info = out.result.summary["solver"]
    assert info["sub_instants"] >= 1 and info["backoff"].get("normal force", 0.0) < 1e3
    assert out.status in S.SUCCESS, out.report()


def test_a_refinement_round_whose_gauss_newton_gives_up_goes_on_exact(coarse, monkeypatch):
    """A round's Gauss-Newton solve that ends at its iteration limit goes on with the exact Hessian from where it
    stopped, as a first solve does (five iterations allowed here, so that it stops)."""
    from gaitopt.optimize import solver as S

    problem, sol = coarse
    assert S.Solver(problem).hessian == "gauss-newton"
    calls, original = [], S._continue_exact

    def recorded(gn, progress=None):
        calls.append(gn)
        return original(gn, progress)

    monkeypatch.setattr(S, "_continue_exact", recorded)
    short = dataclasses.replace(problem, solver_options={**problem.solver_options, "max_iter": 5})
    out = S.refine(dataclasses.replace(sol, problem=short), refinements=1)
    assert calls and calls[0].status == "Maximum_Iterations_Exceeded" and calls[0].iterations == 5
    assert out.iterations >= 5 and out.result.summary["solver"]["total_iterations"] > sol.iterations + 5


def test_a_stalled_gauss_newton_solve_goes_on_exact(coarse, monkeypatch):
    """A Gauss-Newton solve whose objective has stopped changing (GN_STALL, loosened here so that the small
    tripod stalls) is stopped there and goes on with the exact Hessian, to the optimum of a solve that IPOPT ran
    to its own convergence; a solve not asked to watch for a stall runs on."""
    from gaitopt.optimize import solver as S

    problem, sol = coarse
    assert sol.status in S.SUCCESS
    for key, value in {"min_iterations": 6, "window": 3, "objective": 1e-2, "infeasibility": 1e-3}.items():
        monkeypatch.setitem(S.GN_STALL, key, value)
    assert S.Solver(problem).solve().status in S.SUCCESS  # stall=False: no stop
    calls, original = [], S._continue_exact

    def recorded(gn, progress=None):
        calls.append(gn)
        return original(gn, progress)

    monkeypatch.setattr(S, "_continue_exact", recorded)
    out = S.solve(problem)
    assert calls and calls[0].status == S.GN_STALLED and 6 <= calls[0].iterations < sol.iterations
    assert out.status in S.SUCCESS
    assert out.result.summary["solver"]["gauss_newton_iterations"] == calls[0].iterations
    assert abs(out.integral - sol.integral) <= 1e-6 * abs(sol.integral)


def test_the_report_says_why_a_dense_check_could_not_be_evaluated(tripod):
    _, sol = tripod
    r = sol.result
    why = "t=0.3 s: inverse kinematics of leg RF misses its foot by 0.002 m"
    bad = dataclasses.replace(sol, dense=None, success=False, violations=[], result=dataclasses.replace(
        r, summary={**r.summary, "dense_check": {"holds": False, "error": why}}))
    assert f"dense check: could not be evaluated: {why}" in bad.report().splitlines()
    assert bad.failure() == f"the dense check failed: {why}"


def test_joints_at_are_the_sampled_joints(tripod):
    """The refinement's initial guess (the joints alone) is the sampling's, to round-off, the period's end too."""
    from gaitopt.results.sampling import joints_at

    _, sol = tripod
    r = sol.result
    t = np.sort(np.concatenate([0.37 * (r.time[:-1] + r.time[1:]), [r.time[-1]]]))
    np.testing.assert_allclose(joints_at(r, t), r.sample(t).q, atol=1e-12)


def test_a_foot_out_of_reach_between_the_points_is_a_bound_passed(tripod):
    """A body lifted 0.3 m at one node puts the feet out of the legs' reach around it: the dense check counts it
    ("foot reach", in metres, at that instant, with points to add there), a strict sampling raises naming the leg
    and the instant, and the plan as solved reaches every foot to round-off."""
    from gaitopt.results.sampling import REACH_TOL, dense

    _, sol = tripod
    r = sol.result
    ok = {i.name: i for i in sol.dense.items}["foot reach"]
    assert ok.holds and ok.value < 1e-9 and ok.unit == "m"
    k = 2
    bad = _lifted(r, k, 0.3)
    check = dense_check(bad, 10, 0.01)
    item = {i.name: i for i in check.items}["foot reach"]
    assert not item.holds and not check.holds and item.excess > 0.05 and item.allowance == REACH_TOL
    assert item.where in r.machine.leg_names
    assert abs(item.time - r.time[k]) <= r.time[k + 1] - r.time[k]
    assert any(abs(j - k) <= 1 for j, _ in check.refine)
    with pytest.raises(GaitoptError, match=f"inverse kinematics of leg {item.where} misses its foot") as e:
        dense(bad, 10)
    assert e.value.instant is not None and abs(e.value.instant - r.time[k]) <= r.time[k + 1] - r.time[k]


def test_what_to_try_for_a_foot_out_of_reach_names_the_leg_and_comes_first(tripod):
    """A plan whose foot leaves its leg's reach between the points: what to try names the leg and the instant
    and widens the body's height band first, then shorter steps by the key the file gives them with (the
    tripod's speed: a step length that disagrees with it is refused); every suggestion loads."""
    from gaitopt.optimize.advice import advice

    problem, sol = tripod
    assert advice(sol) == []
    bad = _lifted(sol.result, 2, 0.3)
    check = dense_check(bad, 10, 0.01)
    item = {i.name: i for i in check.items}["foot reach"]
    tips = advice(dataclasses.replace(sol, success=False, result=bad, dense=check))
    assert [t.key for t in tips[:2]] == ["constraints.height_margin", "gait.speed"], tips
    assert f"leg {item.where} cannot reach its foot at t={item.time:.3g} s" in tips[0].why
    assert tips[0].value == pytest.approx(2 * problem.value("constraints.height_margin")) == 0.04
    assert tips[1].value == pytest.approx(0.7 * problem.value("gait.speed"))
    for tip in tips:
        load_problem(TRIPOD, SMALL + [str(tip).split(": ")[0].removeprefix("--set ")])


def _with_record(result, **items):
    """``result`` whose plan record has ``items`` changed (the bounds the dense check judges by)."""
    plan = {**result.summary["plan"], **items}
    return dataclasses.replace(result, summary={**result.summary, "plan": plan})


def test_a_leg_near_a_singular_posture_is_a_bound_passed(tripod):
    """The dense check's "leg conditioning": the least normalised basis determinant of any leg at any instant,
    Pinocchio's det(J) / (|J_1||J_2||J_3|) of that leg's foot Jacobian there, against the plan's bound. A bound
    above it fails at that leg and instant, with a point to add in that interval."""
    from gaitopt.mechanics.state import State

    problem, sol = tripod
    r = sol.result
    item = {i.name: i for i in sol.dense.items}["leg conditioning"]
    assert item.holds and item.bound == problem.settings.leg_conditioning == 0.1 and item.unit == ""
    d = r.dense(10)
    k = int(np.argmin(np.abs(d.time - item.time) + 1e3 * (np.abs(d.time - item.time) > 1e-12)))
    j = r.machine.leg_names.index(item.where)
    _, pm = ref.build("hexapod")
    E = pm.foot_jacobians(State.at_rest(d.q[k], d.base_position[k], rpy_to_matrix(d.base_rpy[k])))[j]
    assert item.value == pytest.approx(abs(np.linalg.det(E)) / np.prod(np.linalg.norm(E, axis=0)), abs=1e-9)
    assert 0.1 < item.value < 1.0
    strict = _with_record(r, leg_conditioning=item.value + 0.1)
    check = dense_check(strict, 10, 0.01)
    bad = {i.name: i for i in check.items}["leg conditioning"]
    assert not bad.holds and not check.holds
    assert bad.excess == pytest.approx(0.1, abs=1e-9) and bad.allowance == pytest.approx(0.01 * (item.value + 0.1))
    assert (bad.where, bad.time) == (item.where, item.time)
    interval = int(np.searchsorted(r.time, item.time, side="left")) - 1
    assert any(i in (interval, interval + 1) for i, _ in check.refine)


def test_a_singular_posture_between_the_points_is_measured_not_raised(tripod, monkeypatch):
    """A stance leg measured singular at one instant between the nodes (its conditioning 0 there, the legs'
    kinematics patched): the dense check evaluates the plan anyway and fails "leg conditioning" at that leg and
    instant, where a strict sampling raises SingularLegError at that instant."""
    from gaitopt.errors import SingularLegError
    from gaitopt.gait.ik import LegIK
    from gaitopt.results import sampling
    from gaitopt.results.sampling import dense

    _, sol = tripod
    r = sol.result
    rows = dense(r, 10, strict=False)
    bad = int(np.flatnonzero(rows.stance[:, 0] & (rows.grid_index[1] > 0))[3])  # leg 0 standing, between nodes
    true = LegIK.conditioning

    def patched(self, q):
        c = true(self, q)
        if len(c) == len(rows.time):  # the dense evaluation: one row's first leg straightened
            c = c.copy()
            c[bad, 0] = 0.0
        return c

    monkeypatch.setattr(LegIK, "conditioning", patched)
    sampling._DENSE_CACHE.clear()
    try:
        check = dense_check(r, 10, 0.01)
        item = {i.name: i for i in check.items}["leg conditioning"]
        assert not item.holds and not check.holds and item.value == 0.0
        assert (item.where, item.time) == (r.machine.leg_names[0], rows.time[bad])
        with pytest.raises(SingularLegError) as e:
            dense(r, 10)
        assert e.value.instant == pytest.approx(rows.time[bad]) and e.value.leg == r.machine.leg_names[0]
    finally:
        sampling._DENSE_CACHE.clear()


def test_what_to_try_for_a_leg_near_a_singular_posture(tripod):
    """A plan with a leg nearer a singular posture than its bound: what to try names the leg, the instant and the
    conditioning, then widens the body's height band, shortens the steps and halves the bound; every suggestion
    loads, and the back-off of a refinement round raises the bound at the points by 1.5 times the miss."""
    from gaitopt.optimize.advice import advice
    from gaitopt.optimize.solver import BACKOFF_SAFETY, backoff

    problem, sol = tripod
    item = {i.name: i for i in sol.dense.items}["leg conditioning"]
    bad = _with_record(sol.result, leg_conditioning=item.value + 0.05)
    check = dense_check(bad, 10, 0.01)
    tips = advice(dataclasses.replace(sol, success=False, result=bad, dense=check))
    assert [t.key for t in tips[:3]] == ["constraints.height_margin", "gait.speed", "constraints.leg_conditioning"]
    assert tips[0].why.startswith(f"leg {item.where} comes near a singular posture at t={item.time:.3g} s")
    assert tips[2].value == pytest.approx(0.05)
    for tip in tips:
        load_problem(TRIPOD, SMALL + [str(tip).split(": ")[0].removeprefix("--set ")])
    b = dict(backoff(problem, check))
    assert b["leg conditioning"] == pytest.approx(BACKOFF_SAFETY * 0.05, rel=1e-9)
    tightened = dataclasses.replace(problem.settings, backoff=tuple(b.items())).at_points()
    assert tightened.leg_conditioning == pytest.approx(0.1 + BACKOFF_SAFETY * 0.05, rel=1e-9)


def test_the_nlp_keeps_every_leg_away_from_a_singular_posture(tripod):
    """A bound on the legs' conditioning above what the tripod's plan reaches (0.47): the NLP's rows hold it at
    every point, active at the least (a refinement round raises it at the points where the plan dips below it
    between them), the plan holds it at every instant, and its optimum costs more than the free one's."""
    from gaitopt.optimize.solver import Solver

    _, free = tripod
    assert {i.name: i for i in free.dense.items}["leg conditioning"].value < 0.5
    sol = solve(load_problem(TRIPOD, SMALL + ["constraints.leg_conditioning=0.5"]))
    assert sol.success
    item = {i.name: i for i in sol.dense.items}["leg conditioning"]
    assert item.holds and item.bound == 0.5 and item.value >= 0.5 * (1 - 0.01)
    nlp = Solver(sol.problem).nlp  # the last round's problem: its refinement points and back-off
    rows = nlp.rows.select("leg conditioning")
    g, lo = nlp.constraints(sol.x)[rows], np.asarray(nlp.lbg)[rows]
    assert len(rows) == nlp.rows.select("height").size * 6 and np.all(lo >= 0.5)
    assert g.min() - lo.min() == pytest.approx(0.0, abs=1e-5) and np.all(g >= lo - 1e-6)
    assert sol.integral > free.integral * (1 + 1e-4)


def test_a_plan_that_holds_at_ipopts_iteration_limit_is_not_called_infeasible(tripod):
    """IPOPT at its iteration limit with a plan that violates nothing and holds between its points: the failure
    says so (not "no feasible point"), and what to try is more iterations."""
    _, sol = tripod
    assert sol.dense.holds and not sol.violations
    stopped = dataclasses.replace(sol, success=False, status="Maximum_Iterations_Exceeded")
    assert stopped.failure() == ("IPOPT ended (Maximum_Iterations_Exceeded) at a plan that violates no constraint "
                                 "and holds between its points, but is not shown optimal")
    assert stopped.advice()[0].key == "solver.max_iter"


@pytest.mark.parametrize("factor", [1e6, pytest.param(1e-6, marks=pytest.mark.slow)])
def test_the_optimum_does_not_depend_on_the_scale_of_the_weights(tripod, factor):
    problem, sol = tripod
    k = 1.0 / 36.0  # the tripod's "effort" weights: every effort limit is 6 N m
    assert np.allclose(problem.settings.weights, k)
    scaled = load_problem(TRIPOD, SMALL + [f"cost.weights={k * factor!r}"])
    other = solve(scaled)
    assert other.success
    for name in ("base_position", "base_rpy", "base_velocity", "base_angular_velocity", "q"):
        a, b = getattr(other.result, name), getattr(sol.result, name)
        assert np.abs(a - b).max() <= 1e-6 * max(1.0, np.abs(b).max()), name
    assert other.integral == pytest.approx(factor * sol.integral, rel=1e-6)


def test_verify_command(tripod, coarse, tmp_path, capsys):
    _, good = tripod
    good.save(tmp_path / "good", plots=False)
    assert cli.main(["verify", str(tmp_path / "good"), "--samples", "12"]) == 0
    out = capsys.readouterr().out
    assert "holds between the nodes" in out and "body tilt" in out
    # a failing plan (written directly, since a solve refuses to save it)
    _, bad = coarse
    bad.result.save(tmp_path / "bad", plots=False)
    assert load_result(tmp_path / "bad").summary["dense_check"]["holds"] is False
    code = cli.main(["verify", str(tmp_path / "bad")])
    err = capsys.readouterr().err
    assert code == 1 and len(err.strip().splitlines()) == 1 and "does not hold between its nodes" in err


def test_sample_outside_the_plan_is_an_error(tripod):
    _, sol = tripod
    with pytest.raises(GaitoptError, match="outside the plan"):
        sol.result.sample([sol.result.time[-1] + 0.5])
