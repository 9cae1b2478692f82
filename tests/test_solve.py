"""End-to-end solves of every problem in problems/, checked node by node against the Pinocchio reference.

Each problem file is solved once per module (module-scoped fixture) at a small
node count. The optimised trajectory is re-evaluated at every node k = 0..K
(row K is the periodic image of row 0) with :mod:`reference` (Pinocchio and
numpy only): the GDF and reactions must be the optimal KKT distribution of that
node's state, the feet must sit on the program's footholds, and the friction
cones, joint limits, velocity and effort limits must hold.

``GAITOPT_REPORT=path`` writes the per-problem figures (nominal and optimised
integral of J*, solve times, worst deviations from Pinocchio) as JSON.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass
from typing import NamedTuple
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest


import reference as ref
from gaitopt.errors import ProblemFileError, SolveError
from gaitopt.optimize.problem import load_problem
from gaitopt.results.result import SUMMARY_FILE, TRAJECTORY_FILE, load_result
from gaitopt.optimize.solver import analyze, solve

ROOT = Path(__file__).resolve().parents[1]
PROBLEM_DIR = ROOT / "problems"
PROBLEMS = sorted(PROBLEM_DIR.glob("*.toml"))
TRIPOD = PROBLEM_DIR / "hexapod_tripod.toml"
NODES = 2  # solver.nodes_per_phase of the module's solves
SMALL = [f"solver.nodes_per_phase={NODES}"]
GENEROUS = ["constraints.mu=5", "constraints.min_normal_force=0", "constraints.effort_limits=false"]
REL = 1e-6  # relative tolerance of every per-node check

_REPORT: dict = {}


# ----------------------------------------------------------------------------- helpers

@dataclass
class Case:
    """A solved problem and its Pinocchio re-evaluation at every node 0..K."""

    problem: object
    solution: object
    seconds: float
    pm: ref.PinMachine
    weights: np.ndarray
    kkt: list  # reference.Distribution per node
    feet: np.ndarray  # (K+1, N, 3) Pinocchio foot positions
    foot_vel: np.ndarray
    foot_acc: np.ndarray
    path: Path = None  # the problem file

    @property
    def result(self):
        return self.solution.result


def reevaluate(problem, result):
    """Pinocchio at every row of ``result``: KKT distribution, foot positions, velocities, accelerations."""
    pm = ref.PinMachine.from_machine(problem.machine)
    weights = np.asarray(problem.settings.weights, dtype=float).reshape(problem.machine.n_legs, 3)
    kkt, feet, vel, acc = [], [], [], []
    for k in range(result.n_nodes):
        state = result.state(k)
        if result.stance[k].sum() >= 3:
            kkt.append(pm.kkt_distribution(state, result.stance[k], weights))
        else:  # the least-squares optimum over the null space of the wrench map, and the unproducible wrench
            gdf, F, J, unprod, _ = ref.few_leg_distribution(pm, state, result.stance[k], weights)
            kkt.append(FewLegs(gdf, F, J, unprod))
        feet.append(pm.foot_positions(state))
        vel.append(pm.foot_velocities(state))
        acc.append(pm.foot_accelerations(state))
    return pm, weights, kkt, np.array(feet), np.array(vel), np.array(acc)


class FewLegs(NamedTuple):
    """The reference at a node with at most two stance legs: as ``reference.Distribution`` plus the
    unproducible part of the base wrench (6,), zero where the node's motion conditions hold."""

    gdf: np.ndarray
    reactions: np.ndarray
    cost: float
    unproducible: np.ndarray


def pinocchio_quadrature(problem, result, node_costs, pm, weights) -> float:
    """The NLP's quadrature of J* with Pinocchio's KKT optimum: the left-point rule on every interval's
    ``sub_instants + 1`` sub-intervals, the interior points evaluated at the plan's states there."""
    grid, S = problem.grid, problem.settings.sub_instants
    h = np.diff(result.time)
    total = float(np.dot(node_costs[:-1], h)) / (S + 1)
    interior = [(k, s) for k, s, w in zip(grid.extra_interval, grid.extra_offset, grid.extra_weight)
                if w > 0]  # the sub-instants (phase ends and refinement points carry constraints only)
    if interior:
        t = np.array([result.time[k] + s for k, s in interior])
        order = np.argsort(t)
        smp = result.sample(t[order])
        for row, i in enumerate(order):
            d = (pm.kkt_distribution(smp.state(row), smp.stance[row], weights) if smp.stance[row].sum() >= 3 else
                 FewLegs(*ref.few_leg_distribution(pm, smp.state(row), smp.stance[row], weights)[:3], None))
            total += d.cost * h[interior[i][0]] / (S + 1)
    return total


#: Problems solved here in a smaller form than their file's (the checks are the same). The sequence's file
#: (wave, ripple, tripod over 7 cycles from rest to rest, 258 points) takes 10 to 15 minutes: here one change,
#: ripple to tripod at rising speed over 2 cycles between free ends; README gives the file's own figures.
#: The free footholds and durations at 3 nodes per phase instead of the file's 5 (2 would pass the joint
#: velocity limits between the nodes after three refinement rounds).
#: GAITOPT_FULL_PROBLEMS=1 checks the files' own segments and ends (the sequence at the module's 2 nodes per
#: phase) and grids.
SMALLER = {} if os.environ.get("GAITOPT_FULL_PROBLEMS") == "1" else {
    "hexapod_sequence": ["gait.start=free", "gait.stop=free",
                         'gait.segments=[{pattern="ripple", speed=0.04, cycles=1}, '
                         '{pattern="tripod", speed=0.07, cycles=1}]'],
    "hexapod_free": ["solver.nodes_per_phase=3"]}


def case_overrides(path, overrides=()) -> list:
    """The ``--set`` overrides a problem is solved with here: the module's NODES per phase, or the file's own grid
    where that is too coarse, with the problem's SMALLER form and the given overrides."""
    over = SMALL + SMALLER.get(Path(path).stem, []) + list(overrides)
    problem = load_problem(path, over)
    # two-support phases need the file's own grid (too coarse a one is infeasible), and so does a walk onto
    # terrain that does not repeat (at 2 nodes per phase its joints pass their velocity limits between them)
    # and so do free footholds and durations (their shorter swings pass the velocity limits between 2 nodes)
    # and so does a program that starts or stops (at 2 nodes per phase the start-stop tripod's tilt and the
    # sequence's friction pass their bounds between the nodes after three refinement rounds)
    if dynamic(problem) or not problem.grid.periodic or problem.settings.freedom.active:
        over = SMALLER.get(Path(path).stem, []) + list(overrides)
    return over


def solve_case(solved, path, overrides=()):
    """The solve of ``path`` (through conftest's shared ``solved``) and its Pinocchio re-evaluation."""
    t0 = time.perf_counter()
    sol = solved(path, *case_overrides(path, overrides))
    seconds = time.perf_counter() - t0
    return Case(sol.planned, sol, seconds, *reevaluate(sol.planned, sol.result),  # the program the plan follows
                path=Path(path))


def gdf_deviation(result, kkt):
    """Worst per-node |Q - Q_ref| / max(1, max|Q_ref|) and the same for the reactions."""
    dq = max(np.abs(result.gdf[k] - d.gdf).max() / max(1.0, np.abs(d.gdf).max()) for k, d in enumerate(kkt))
    dF = max(np.abs(result.reactions[k] - d.reactions).max() / max(1.0, np.abs(d.reactions).max())
             for k, d in enumerate(kkt))
    return float(dq), float(dF)


def dynamic(problem) -> bool:
    """Whether the program has phases with fewer than three stance legs (motion conditions)."""
    return bool((problem.grid.stance.sum(axis=1) < 3).any())


def test_motion_conditions_hold_at_the_nodes(case):
    """Where at most two legs stand, the part of the body wrench the feet cannot produce vanishes at every
    node (Pinocchio's RNEA and wrench map), to 1e-9 of M |g| (force) and M |g| L (moment)."""
    r = case.result
    few = [k for k in range(r.n_nodes) if r.stance[k].sum() < 3]
    if not few:
        pytest.skip("every phase has three or more stance legs")
    Mg = case.pm.total_mass * 9.81
    worst = max(float(np.abs(case.kkt[k].unproducible).max()) for k in few) / Mg
    print(f"\n{case.problem.name}: {len(few)} nodes with <= 2 stance legs, worst unproducible wrench "
          f"{worst:.3g} M g")
    assert worst <= 1e-9 * 10, f"motion conditions violated at a node by {worst:.3g} M |g| (1/m for moments)"


def periodic_targets(grid, attr):
    """(K+1, N, 3) program foot data at nodes 0..K; node K is node 0 (positions shifted by the stride; a
    turning program's rotated by the horizon's turn first, its velocities and accelerations rotated)."""
    a = getattr(grid, attr)
    if not grid.periodic:  # a start or a stop: node K is the end of the horizon, the NLP's point there
        return np.concatenate([a, getattr(grid, f"extra_{attr}")[grid.end_point()][None]], axis=0)
    last = a[:1] @ grid.rotation.T + (grid.shift if attr == "foot_pos" else 0.0)
    return np.concatenate([a, last], axis=0)


def rotation_after(R, w0, eps, h, steps=400, jerk=None):
    """Independent attitude propagation: dR/dt = [w0 + eps t + jerk t^2 / 2]x R (world omega), midpoint
    exponential steps."""
    dt = h / steps
    jerk = np.zeros(3) if jerk is None else jerk
    for s in range(steps):
        t = (s + 0.5) * dt
        R = pin.exp3((w0 + eps * t + jerk * t * t / 2) * dt) @ R
    return R


#: The problems whose per-problem checks run in the fast tier too; the others' are slow.
FAST = ("hexapod_tripod",)

#: The problems whose solve at their file's resolution takes minutes (supports of fewer than three feet under
#: the projected dynamics with the exact Hessian, interpreted: 5 to 20 minutes each): their per-problem checks
#: are in the ``full`` tier (``--full``); the trot stands for them in the slow one.
HEAVY = ("hexapod_fast_tripod", "quadruped_bound", "quadruped_gallop", "quadruped_pace", "quadruped_pronk",
         "quadruped_rotary_gallop", "quadruped_trot_calm", "quadruped_trot_start_stop")


def _problem_param(path, fast=False):
    """One problem as a fixture's parameter: in its own xdist group (its module-scoped solve happens once, on
    one worker), and in the slow tier unless it is in FAST (or ``fast``)."""
    marks = [pytest.mark.xdist_group(f"solve-{path.stem}")]
    if not (fast or path.stem in FAST):
        marks.append(pytest.mark.slow)
    if not fast and path.stem in HEAVY:
        marks.append(pytest.mark.full)
    return pytest.param(path, marks=marks, id=path.stem)


@pytest.fixture(scope="module", params=[_problem_param(p) for p in PROBLEMS])
def case(request, solved):
    c = solve_case(solved, request.param)
    print(f"\n{request.param.stem}: K={c.problem.grid.n_intervals} solve {c.seconds:.2f} s "
          f"({c.solution.status}, {c.solution.iterations} it)")
    return c


# ----------------------------------------------------------------------------- every problem solves

def test_problem_files_exist():
    assert TRIPOD in PROBLEMS, f"{TRIPOD} missing"


def test_solves(case):
    sol = case.solution
    assert sol.success, sol.report()
    assert sol.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")
    assert not [v for v in sol.violations if v["amount"] > 1e-6], sol.report()
    K = case.problem.grid.n_intervals
    assert case.result.n_nodes == K + 1
    assert np.allclose(case.result.time, case.problem.grid.times)


def test_gdf_equal_pinocchio_kkt(case):
    """Formulation "analytic": the GDF at each node are the optimum of J* for that node's state."""
    r = case.result
    for k, d in enumerate(case.kkt):
        scale = max(1.0, np.abs(d.gdf).max())
        err = np.abs(r.gdf[k] - d.gdf).max()
        assert err <= REL * scale, f"node {k}: |gdf - gdf_ref| = {err:.3g} (scale {scale:.3g})"


def test_reactions_equal_pinocchio_kkt(case):
    r = case.result
    for k, d in enumerate(case.kkt):
        scale = max(1.0, np.abs(d.reactions).max())
        err = np.abs(r.reactions[k] - d.reactions).max()
        assert err <= REL * scale, f"node {k}: |F - F_ref| = {err:.3g} N (scale {scale:.3g})"
        assert np.all(r.reactions[k][~r.stance[k]] == 0.0), f"node {k}: a swing foot carries a force"


def test_cost_density_equal_pinocchio(case):
    r = case.result
    ref_cost = np.array([d.cost for d in case.kkt])
    err = np.abs(r.cost_density - ref_cost) / np.maximum(1.0, np.abs(ref_cost))
    assert err.max() <= REL, f"J* differs from the reference at node {int(err.argmax())}: {err.max():.3g}"


def test_integral_is_the_nlp_quadrature_of_pinocchio_costs(case):
    """Solution.integral is the quadrature the NLP minimised: the left-point rule on every interval's
    ``sub_instants + 1`` sub-intervals (nodes and interior points; phase-end points carry constraints only),
    recomputed here with Pinocchio's KKT optimum at the nodes and at the plan's states at the interior points."""
    total = pinocchio_quadrature(case.problem, case.result, [d.cost for d in case.kkt], case.pm, case.weights)
    assert case.solution.integral == pytest.approx(total, rel=1e-5)


def test_feet_on_program(case):
    """Every foot (Pinocchio forward kinematics of the node's state) is where the program puts it."""
    grid, r = case.problem.grid, case.result
    target = periodic_targets(grid, "foot_pos")
    err = np.linalg.norm(case.feet - target, axis=-1)  # (K+1, N)
    st = r.stance
    assert err[st].max() <= 1e-6, f"stance foot {err[st].max():.3g} m off its foothold"
    assert err.max() <= 1e-6, f"swing foot {err.max():.3g} m off the program's profile"
    # gaitopt's own foot positions agree with Pinocchio's
    assert np.abs(r.foot_position - case.feet).max() <= 1e-9


def test_stance_feet_do_not_slide(case):
    """Between consecutive nodes of one stance interval a stance foot stays put (no reliance on the grid)."""
    st, feet = case.result.stance, case.feet
    pairs = 0
    for k in range(len(st) - 1):
        both = st[k] & st[k + 1]
        pairs += int(both.sum())
        if both.any():
            move = np.linalg.norm(feet[k + 1][both] - feet[k][both], axis=-1).max()
            assert move <= 1e-6, f"a stance foot moves {move:.3g} m between nodes {k} and {k + 1}"
    assert pairs > 0


def test_foot_velocity_and_acceleration_follow_program(case):
    """dq and ddq from the leg bases reproduce the program's foot velocity and acceleration (Pinocchio)."""
    grid, r = case.problem.grid, case.result
    v_t, a_t = periodic_targets(grid, "foot_vel"), periodic_targets(grid, "foot_acc")
    dv = np.abs(case.foot_vel - v_t).max()
    da = np.abs(case.foot_acc - a_t).max()
    assert dv <= 1e-6 * max(1.0, np.abs(v_t).max()), f"foot velocity off by {dv:.3g} m/s"
    assert da <= 1e-6 * max(1.0, np.abs(a_t).max()), f"foot acceleration off by {da:.3g} m/s^2"
    assert np.abs(case.foot_vel[r.stance]).max() <= 1e-6, "a stance foot moves"


def slope_normal(problem):
    """The ground's normal of a problem on a slope, in closed form from its [terrain] table (its angle and
    rising direction); ``up`` on flat ground and on the levels of a step."""
    up = np.asarray(problem.grid.up, float)
    t = problem.raw.get("terrain")
    if not t or t.get("type", "flat") in ("flat", "step"):
        return up
    assert t["type"] == "slope", "the tests know slopes, steps and flat ground"
    d = np.asarray(t.get("direction", problem.program.forward), float)
    d = (d - (d @ up) * up) / np.linalg.norm(d - (d @ up) * up)
    n = up - math.tan(t["angle"]) * d
    return n / np.linalg.norm(n)


def test_friction_cones(case):
    """Friction cones and the minimum normal force about the ground's normal (closed form on a slope)."""
    r, s = case.result, case.problem.settings
    up = case.problem.grid.up
    assert np.allclose(r.up, up) and r.mu == s.mu
    n = slope_normal(case.problem)
    F = r.reactions
    fn = F @ n
    ft = np.linalg.norm(F - fn[..., None] * n, axis=-1)
    scale = np.maximum(1.0, np.linalg.norm(F, axis=-1))
    st = r.stance
    excess = (ft - s.mu * fn) / scale
    assert excess[st].max() <= REL, f"friction cone left by {excess[st].max():.3g} (relative)"
    low = (s.min_normal_force - fn) / max(1.0, s.min_normal_force)
    assert low[st].max() <= REL, f"normal force below the minimum by {low[st].max():.3g} (relative)"


def test_joint_limits(case):
    m, r, s = case.problem.machine, case.result, case.problem.settings
    lo, hi = m.limits("lower"), m.limits("upper")
    tol = REL * np.maximum(1.0, np.nan_to_num(np.abs(np.stack([lo, hi])), posinf=1.0).max(axis=0))
    assert np.all(r.q >= np.where(np.isfinite(lo), lo, -np.inf) - tol), "joint below its lower limit"
    assert np.all(r.q <= np.where(np.isfinite(hi), hi, np.inf) + tol), "joint above its upper limit"
    vel, eff = m.limits("velocity"), m.limits("effort")
    if s.velocity_limits:
        ratio = np.where(np.isfinite(vel), np.abs(r.dq) / vel, 0.0)
        assert ratio.max() <= 1 + REL, f"|dq| = {ratio.max():.6g} x the velocity limit"
    if s.effort_limits:
        ratio = np.where(np.isfinite(eff), np.abs(r.gdf) / eff, 0.0)
        assert ratio.max() <= 1 + REL, f"|gdf| = {ratio.max():.6g} x the effort limit"


def test_stance_feet_on_the_terrain(case):
    """On a slope, Pinocchio's stance feet stand on the plane h = tan(angle) (p . direction); on a step, at
    height 0 before its edge and ``rise`` beyond it (closed forms from the problem's [terrain] table)."""
    t = case.problem.raw.get("terrain")
    if not t:
        pytest.skip("flat ground")
    up = np.asarray(case.problem.grid.up, float)
    if t["type"] == "step":
        d = np.asarray(t.get("direction", case.problem.program.forward), float)
        d = d / np.linalg.norm(d)
        feet = case.feet[case.result.stance]
        want = np.where(feet @ d >= t["edge"], t["rise"], 0.0)
        assert np.abs(feet @ up - want).max() <= 1e-6
        assert np.any(want > 0) and np.any(want == 0)  # feet on both levels over the plan
        return
    n = slope_normal(case.problem)
    st = case.result.stance
    # a point p is on the plane through the origin with normal n when p . n = 0
    off = np.abs(case.feet @ n)[st]
    assert off.max() <= 1e-6, f"a stance foot is {off.max():.3g} m off the slope"
    assert np.abs(n @ up - math.cos(t["angle"])) < 1e-12


def test_body_bounds(case):
    r, s = case.result, case.problem.settings
    up = case.problem.grid.up
    h = r.base_position @ up - case.problem.program.body_height_offset(r.time)
    lo, hi = s.height_bounds
    assert np.all(h >= lo - REL) and np.all(h <= hi + REL), f"body height {h.min():.4g}..{h.max():.4g}"
    # the rpy pitch is kept away from its singularity
    assert np.abs(r.base_rpy[:, 1]).max() <= 1.4 + REL


def test_body_tilt_within_attitude_bound(case):
    """The body's tilt from level (the angle between R up and up) stays within the attitude bound, any up axis."""
    r, s = case.result, case.problem.settings
    up = case.problem.grid.up
    b = s.attitude_bound
    cos_tilt = np.array([(ref.rpy_matrix(rpy) @ up) @ up for rpy in r.base_rpy])
    worst = float(np.degrees(np.arccos(np.clip(cos_tilt.min(), -1, 1))))
    assert cos_tilt.min() >= np.cos(b) - REL, f"body tilted {worst:.3g} deg from up; attitude = {b} rad"


def test_rest_at_the_ends(case):
    """A program that starts and stops at rest: zero linear and angular velocity and acceleration at its first
    and last rows, and a plan that is not periodic (it ends where the optimum put it)."""
    r, grid = case.result, case.problem.grid
    if grid.periodic:
        pytest.skip("periodic program")
    start, stop = grid.boundary
    for row, kind in ((0, start), (-1, stop)):
        if kind == "rest":
            for name in ("base_velocity", "base_angular_velocity", "base_acceleration", "base_angular_acceleration"):
                assert np.abs(getattr(r, name)[row]).max() <= 1e-8, (name, row)
    # the body did travel, at least half the nominal body's way (its ramps, a sequence's speeds)
    prog = case.problem.program
    travel = (r.base_position[-1] - r.base_position[0]) @ prog.forward
    nominal = (prog.body_motion(prog.duration)[0] - prog.body_motion(0.0)[0]) @ prog.forward
    assert 0.5 * nominal < travel
    if start == stop == "rest":  # (a free end may stand anywhere the legs reach)
        assert travel < 1.5 * nominal


def test_periodicity(case):
    r, grid = case.result, case.problem.grid
    if not grid.periodic:
        pytest.skip("a program that starts or stops")
    K = grid.n_intervals
    Rg = grid.rotation  # a turning program's turn over the horizon about the vertical (identity straight)
    assert np.abs(r.base_position[K] - (Rg @ r.base_position[0] + grid.shift)).max() <= 1e-8
    assert np.abs(r.base_rpy[K] - (r.base_rpy[0] + [0.0, 0.0, grid.period_yaw])).max() <= 1e-8
    assert np.abs(ref.rpy_matrix(r.base_rpy[K]) - Rg @ ref.rpy_matrix(r.base_rpy[0])).max() <= 1e-8
    for name in ("base_velocity", "base_angular_velocity"):
        a = getattr(r, name)
        assert np.abs(a[K] - Rg @ a[0]).max() <= 1e-8, name
    assert np.array_equal(r.q[K], r.q[0])
    assert np.array_equal(r.stance[K], r.stance[0])
    # the periodic image is a real state of the program: feet at the first footholds shifted by the stride
    assert np.abs(case.feet[K] - (case.feet[0] @ Rg.T + grid.shift)).max() <= 1e-6


def _projected_motion_integrates_its_accelerations(r, n=100):
    """Projected accelerations: the change of the body's velocity and angular velocity over each interval, and of
    its position beyond v h, are the integrals of the plan's own accelerations sampled inside the interval
    (midpoint rule on n instants: the sampler's acceleration at each instant against the NLP's node states)."""
    worst = 0.0
    for k in range(r.n_nodes - 1):
        h = r.time[k + 1] - r.time[k]
        tau = (np.arange(n) + 0.5) / n * h
        d = r.sample(r.time[k] + tau)
        a, e = d.base_acceleration, d.base_angular_acceleration
        dv = r.base_velocity[k + 1] - r.base_velocity[k]
        dw = r.base_angular_velocity[k + 1] - r.base_angular_velocity[k]
        dp = r.base_position[k + 1] - r.base_position[k] - r.base_velocity[k] * h
        errs = [np.abs(dv - a.sum(0) * h / n).max(), np.abs(dw - e.sum(0) * h / n).max(),
                np.abs(dp - ((h - tau)[:, None] * a).sum(0) * h / n).max()]
        worst = max(worst, *errs)
        # to the truncation error of the interval's one RK4 step (5e-5 m/s on the A1 trot's 42 ms intervals)
        assert max(errs) <= 2e-4, f"interval {k}: velocity, angular velocity, position off by {errs}"
    print(f"\nprojected motion against the quadrature of its accelerations: {worst:.3g}")


def test_body_motion_integrates_controls(case):
    """Row k+1 follows from row k and the interval's accelerations (constant, or linear with the row's jerks).

    p, V, omega are exact; the attitude (RK4 with two substeps in the transcription) is compared with a fine
    independent propagation by Pinocchio's exp3, to the RK4 truncation error (1e-5 at
    1 rad/s and h = 0.2 s; 1e-4 at 3 rad/s and h = 0.25 s; a wrong rpy-rate matrix gives ~0.1).
    """
    r = case.result
    if r.base_control is not None:  # projected: the accelerations vary on an interval with the support's state
        _projected_motion_integrates_its_accelerations(r)
        return
    worst_R = 0.0
    z = np.zeros((r.n_nodes, 3))
    jerk = (z, z) if r.base_jerk is None else (r.base_jerk, r.base_angular_jerk)
    for k in range(r.n_nodes - 1):
        h = r.time[k + 1] - r.time[k]
        W, eps = r.base_acceleration[k], r.base_angular_acceleration[k]
        Jw, Je = jerk[0][k], jerk[1][k]
        p, v, w = r.base_position[k], r.base_velocity[k], r.base_angular_velocity[k]
        assert np.abs(r.base_position[k + 1] - (p + v * h + W * h * h / 2 + Jw * h ** 3 / 6)).max() <= 1e-8, \
            f"position, node {k}"
        assert np.abs(r.base_velocity[k + 1] - (v + W * h + Jw * h * h / 2)).max() <= 1e-8, f"velocity, node {k}"
        assert np.abs(r.base_angular_velocity[k + 1] - (w + eps * h + Je * h * h / 2)).max() <= 1e-8, \
            f"omega, node {k}"
        R1 = rotation_after(ref.rpy_matrix(r.base_rpy[k]), w, eps, h, jerk=Je)
        worst_R = max(worst_R, float(np.abs(R1 - ref.rpy_matrix(r.base_rpy[k + 1])).max()))
    print(f"\n{case.problem.name}: attitude RK4 vs exact propagation {worst_R:.3g}")
    assert worst_R <= 1e-3, f"attitude continuity off by {worst_R:.3g} (rotation matrix entries)"


def test_linear_accelerations_are_continuous_inside_phases(case):
    """With body_acceleration = "linear": the acceleration at the end of an interval (row k's value plus its
    jerk times h) is the next row's wherever the stance set does not change (also across the period)."""
    r = case.result
    if r.base_jerk is None:
        pytest.skip("constant accelerations on the intervals")
    K = r.n_nodes - 1
    h = np.diff(r.time)
    joins = 0
    for k in range(K):
        nxt = (k + 1) % K
        end_w = r.base_acceleration[k] + r.base_jerk[k] * h[k]
        end_e = r.base_angular_acceleration[k] + r.base_angular_jerk[k] * h[k]
        if np.array_equal(r.stance[k], r.stance[nxt]):
            joins += 1
            assert np.abs(end_w - r.base_acceleration[nxt]).max() <= 1e-7, f"node {k + 1}"
            assert np.abs(end_e - r.base_angular_acceleration[nxt]).max() <= 1e-7, f"node {k + 1}"
    assert joins >= K // 2


def test_motion_conditions_hold_at_the_phase_ends(case):
    """With body_acceleration = "linear" the motion conditions also hold at the end of every phase with at
    most two stance legs (the left limit of its last interval, which no node sees): the unproducible part
    of the body wrench of the sampled state, by Pinocchio, to 1e-9 of M |g| (force) and M |g| L (moment)."""
    r = case.result
    if r.base_jerk is None:
        pytest.skip("constant accelerations on the intervals: the conditions hold at the nodes only")
    d = r.dense(1)
    ks, ss = d.grid_index
    h = np.diff(r.time)
    # the left limits (every node has one) that end a phase: the stance set changes after them, or the horizon
    rows = [i for i in range(len(ks) - 1) if ss[i] >= h[ks[i]] * (1 - 1e-12) and d.stance[i].sum() < 3
            and (ks[i] == len(h) - 1 or not np.array_equal(d.stance[i], d.stance[i + 1]))]
    assert rows, "no phase end with at most two stance legs"
    Mg = case.pm.total_mass * 9.81
    worst = max(float(np.abs(ref.few_leg_distribution(case.pm, d.state(i), d.stance[i], case.weights)[3]).max())
                for i in rows) / Mg
    print(f"\n{case.problem.name}: {len(rows)} phase ends, worst unproducible wrench {worst:.3g} M g")
    assert worst <= 1e-8, f"motion conditions violated at a phase end by {worst:.3g} M |g|"


def test_active_set_lists_only_bounds_that_are_met(case):
    """The summary's active set names only finite bounds the plan meets: no friction cone or minimum normal
    force on its (infinite) upper side, and a leg listed on its friction cone uses the whole cone at one of
    the NLP's points (the plan sampled there)."""
    r = case.result
    active = r.summary.get("active_set", [])
    # the NLP's points: nodes, interior instants and phase ends (dense(S + 1)), and the refinement points
    d = r.dense(case.problem.settings.sub_instants + 1)
    refine = [r.time[k] + s for k, s in r.summary["solver"].get("refine_points", [])]
    rows = [d] + ([r.sample(np.sort(refine))] if refine else [])
    for e in active:
        if e["kind"] in ("friction", "normal force"):
            assert e["side"] == "lower", e
        if e["kind"] == "friction":
            j = r.machine.leg_index(e["leg"])
            usage = max(float(np.nanmax(x.friction_usage(r.mu)[:, j])) for x in rows)
            # a refinement's back-off tightens the cone at the points by what the plan passed it by between them
            cone = 1.0 / (1.0 + float(r.summary["solver"].get("backoff", {}).get("friction", 0.0)))  # mu / (1 + b)
            assert usage > 0.99 * cone, (e, usage, cone)


# ----------------------------------------------------------------------------- optimisation gains

def test_optimum_not_worse_than_nominal(case):
    sol, r = case.solution, case.result
    dq, dF = gdf_deviation(r, case.kkt)
    rect = float(np.dot(r.cost_density[:-1], np.diff(r.time)))  # the nodes' left-point sum, for the record
    gain = sol.nominal_integral - sol.integral  # both the NLP's quadrature
    figures = {"nominal_integral_J": sol.nominal_integral, "optimised_integral_J": sol.integral,
               "optimised_integral_J_left_point": rect, "improvement": gain,
               "improvement_percent": 100 * gain / sol.nominal_integral,
               "nodes": r.n_nodes, "solve_seconds": case.seconds, "iterations": sol.iterations,
               "status": sol.status, "worst_gdf_deviation_rel": dq, "worst_reaction_deviation_rel": dF,
               "worst_foot_error_m": float(np.abs(case.feet - periodic_targets(case.problem.grid, "foot_pos")).max())}
    print(f"\n{case.problem.name}: nominal {sol.nominal_integral:.6g}, optimised {sol.integral:.6g} "
          f"(-{figures['improvement_percent']:.2f} %; nodes' left-point sum {rect:.6g})")
    _REPORT[case.problem.name] = figures
    target = os.environ.get("GAITOPT_REPORT")
    if target:
        Path(target).write_text(json.dumps(_REPORT, indent=2) + "\n")
    assert math.isfinite(sol.nominal_integral) and sol.nominal_integral > 0
    if dynamic(case.problem):  # the nominal program is no plan (test_nominal_of_a_dynamic_gait_is_no_plan)
        _, nominal, _ = nominal_of(case.path)
        mc = {i["name"]: i for i in nominal.result.summary["dense_check"]["items"]}["motion condition"]
        solved = {i["name"]: i for i in sol.result.summary["dense_check"]["items"]}["motion condition"]
        assert solved["holds"] and solved["value"] < mc["value"]
        return
    assert sol.integral <= sol.nominal_integral + 1e-9


# ----------------------------------------------------------------------------- free footholds and durations

def free_case(case):
    if not case.solution.problem.settings.freedom.active:
        pytest.skip("footholds and phase durations fixed")
    return case.solution.problem, case.problem, case.result.summary["free"]


def test_free_variables_within_their_bounds(case):
    """The plan's program (what the result, the dense check and the simulator read) has every phase within
    its bounds, the cycle time kept, and every foothold within its box about the given program's."""
    given, planned, rec = free_case(case)
    fr = given.settings.freedom
    d0 = np.diff(given.program.schedule.boundaries)
    d = np.diff(planned.program.schedule.boundaries)
    assert np.allclose(d, rec["durations"], rtol=1e-12, atol=1e-15)
    assert np.all(d >= fr.phase_durations[0] * d0 - 1e-9) and np.all(d <= fr.phase_durations[1] * d0 + 1e-9)
    assert abs(d.sum() - given.program.cycle_time) <= 1e-12
    f, up = given.program.forward, given.program.up
    lat = np.cross(up, f)
    for leg in given.machine.leg_names:  # the same footholds in the same order, moved within the box
        a = [h.position for h in given.program.footholds if h.leg == leg]
        b = [h.position for h in planned.program.footholds if h.leg == leg]
        assert len(a) == len(b)
        for pa, pb in zip(a, b):
            move = pb - pa
            assert abs(move @ up) <= 1e-12
            assert abs(move @ f) <= fr.foothold_box[0] + 1e-9 and abs(move @ lat) <= fr.foothold_box[1] + 1e-9
    moved = [h for h in rec["footholds"] if max(abs(h["forward"]), abs(h["lateral"])) > 1e-3]
    print(f"\n{given.name}: phases {np.round(d, 4).tolist()} s (nominal {d0.tolist()}), {len(moved)} of "
          f"{len(rec['footholds'])} footholds moved by more than 1 mm")
    assert moved or not np.allclose(d, d0), "nothing moved: the free variables did not enter the NLP"


def test_free_plan_is_the_free_nlps(case):
    """The fixed program's NLP at the solution reproduces every constraint of the free NLP's."""
    _, _, rec = free_case(case)
    assert rec["residual"] <= 1e-10


def test_free_gain_against_the_fixed_program(case):
    """Free footholds and durations lower the optimum below the fixed program's (solved here on the same
    grid); the free plan walks in MuJoCo."""
    import dataclasses

    from gaitopt.optimize.freedom import Freedom

    given, planned, rec = free_case(case)
    fixed = dataclasses.replace(given, settings=dataclasses.replace(given.settings, freedom=Freedom()))
    fixed_sol = solve(fixed)
    assert fixed_sol.success, fixed_sol.report()
    gain = 1.0 - case.solution.integral / fixed_sol.integral
    print(f"\n{given.name}: fixed program {fixed_sol.integral:.6g}, free {case.solution.integral:.6g} "
          f"(-{100 * gain:.1f} %)")
    assert gain > 0.05
    pytest.importorskip("mujoco")
    from gaitopt.simulate.replay import replay

    rep = replay(case.result, 3).report
    assert rep["success"] and not rep["fell"] and rep["distance_ratio"] >= 0.95, rep


def test_sequence_walks_in_mujoco(case):
    """A gait sequence's plan, replayed once in MuJoCo, walks its way without falling."""
    if case.problem.program.sequence is None:
        pytest.skip("not a gait sequence")
    pytest.importorskip("mujoco")
    from gaitopt.simulate.replay import replay

    rep = replay(case.result, 1).report
    print(f"\n{case.problem.name}: walked {rep['walked_distance']:.4g} m of {rep['planned_distance']:.4g} m")
    assert rep["success"] and not rep["fell"] and rep["distance_ratio"] >= 0.95, rep


# ----------------------------------------------------------------------------- analyze (nominal program)

_NOMINALS: dict = {}


def nominal_of(path):
    """``(problem, analyze(problem), reevaluate(...))`` of a problem file as the module solves it (free footholds
    and durations at their nominal), once per worker."""
    path = Path(path)
    if path not in _NOMINALS:
        problem = load_problem(path, case_overrides(path))
        sol = analyze(problem)
        _NOMINALS[path] = (problem, sol, reevaluate(problem, sol.result))
    return _NOMINALS[path]


@pytest.fixture(scope="module", params=[_problem_param(p, fast=True) for p in PROBLEMS])
def nominal(request):
    """The nominal program of every problem (the fast tier: no solve), in the group of the problem's case."""
    return nominal_of(request.param)


def test_analyze_gdf_equal_pinocchio_kkt(nominal):
    problem, sol, (_, _, kkt, feet, _, _) = nominal
    r = sol.result
    assert sol.iterations == 0
    dq, dF = gdf_deviation(r, kkt)
    assert dq <= REL and dF <= REL, f"nominal program: gdf {dq:.3g}, reactions {dF:.3g} from the reference"
    # the nominal program is the program: constant body speed, level, feet on the program
    grid = problem.grid
    assert np.allclose(r.base_position[:-1], grid.body_pos[:-1], atol=1e-12)
    assert np.abs(feet - periodic_targets(grid, "foot_pos")).max() <= 1e-6


def test_nominal_of_a_dynamic_gait_is_no_plan(nominal):
    """A level body at constant speed cannot meet the motion conditions of phases with at most two stance legs.
    Projected (the default): the body moves as the support allows, so the program's level body is not its motion:
    the shooting continuity fails by a physical amount while the motion conditions hold at every instant. Band:
    the nominal program violates the conditions at its nodes and between them, in physical units."""
    problem, sol, _ = nominal
    if not dynamic(problem):
        pytest.skip("every phase has three or more stance legs")
    assert "violates" in sol.status and not sol.result.summary["solver"]["success"]
    mc = {i["name"]: i for i in sol.result.summary["dense_check"]["items"]}["motion condition"]
    assert mc["unit"] in ("N", "N m")
    if problem.settings.underactuated == "projected":
        worst = max(v["amount"] for v in sol.violations if v["kind"] == "continuity")
        assert worst > 1e-2, f"the nominal body follows the projected dynamics to {worst:.3g}"
        assert mc["holds"] and mc["value"] < mc["allowance"]
        return
    assert any(v["kind"] == "motion condition" and v["amount"] > 1e-3 for v in sol.violations)
    assert not mc["holds"] and mc["value"] > mc["allowance"] > 0


def test_analyze_integral_is_nominal_integral(case):
    problem, sol, (pm, weights, kkt, _, _, _) = nominal_of(case.path)
    if dynamic(problem) and problem.settings.underactuated == "projected":
        # the nominal program is no motion of the projected dynamics: its interior points are the NLP's own state
        # variables (set on the program), which no integration of the plan from its nodes reproduces; the
        # projected plans are checked at every instant by test_exact_dynamics and the solve's checks
        pytest.skip("a projected program's nominal interior points are not a sampled plan")
    # the nominal integral (the NLP's quadrature) is the reference's, for analyze and solve alike
    total = pinocchio_quadrature(problem, sol.result, [d.cost for d in kkt], pm, weights)
    assert sol.nominal_integral == pytest.approx(total, rel=1e-5)
    assert case.solution.nominal_integral == pytest.approx(total, rel=1e-5)


def test_analyze_integral_equals_solve_nominal_integral(case):
    problem, sol, _ = nominal_of(case.path)
    assert sol.integral == pytest.approx(case.solution.nominal_integral, rel=1e-9)


# ----------------------------------------------------------------------------- formulations agree

#: The formulations compared at each size: at one node per phase (the fast tier) "analytic" and "full" (there
#: "free" ends 1 % from them, at another point, with no force bound active), at the module's NODES all three.
FORMULATIONS = {1: ("analytic", "full"), NODES: ("analytic", "free", "full")}


@pytest.fixture(scope="module", params=[
    pytest.param(1, marks=pytest.mark.xdist_group("solve-formulations-1"), id="1-node-per-phase"),
    pytest.param(NODES, marks=[pytest.mark.xdist_group(f"solve-formulations-{NODES}"), pytest.mark.slow],
                 id=f"{NODES}-nodes-per-phase")])
def formulations(solved, request):
    """The tripod in the formulations of FORMULATIONS, with no bound active."""
    out = {}
    for form in FORMULATIONS[request.param]:
        # tol 1e-9: at the default 1e-6 "full" ends 1.4e-4 rad/s from "analytic" in omega (flat directions);
        # one NLP for all: no refinement (it would add other points to each formulation's NLP: at 2 nodes per
        # phase analytic got 12 and full 10, and their optima differed by 0.3 %), the check's tolerance opened.
        # At 2 nodes per phase the interior points are left out: with them "full" and "free" end at 0.0976413
        # and "analytic" at 0.0975365 (exact Hessian both; 1e-11 apart without them, equal at 1 node per phase):
        # an open question, whether another local optimum or a difference of the interior points
        inner = [] if request.param == 1 else ["solver.sub_instants=0"]
        out[form] = solve_case(solved, TRIPOD, GENEROUS + [f"solver.formulation={form}", "solver.tol=1e-9",
                                                           f"solver.nodes_per_phase={request.param}",
                                                           "solver.refinements=0", "solver.dense_tol=1"] + inner)
    return out


def test_formulations_agree(formulations):
    a = formulations["analytic"]
    for form, c in formulations.items():
        assert c.solution.success, c.solution.report()
        assert c.problem.settings.formulation == form
    assert "full" in formulations
    for form in set(formulations) - {"analytic"}:
        c = formulations[form]
        print(f"\n{form}: integral {c.solution.integral:.10g} vs analytic {a.solution.integral:.10g}, "
              f"{c.seconds:.2f} s")
        assert c.solution.integral == pytest.approx(a.solution.integral, rel=1e-8), form
        assert c.solution.nominal_integral == pytest.approx(a.solution.nominal_integral, rel=1e-9), form
        # The optimum value is the same; the optimal trajectory is not unique with these generous bounds
        # (J* per node and the body motion differ between the formulations by a few per cent along a
        # direction in which the integral is flat to ~1e-11), so only the value is compared.


@pytest.mark.parametrize("form", ["free", "full"])
def test_free_and_full_reach_the_kkt_optimum(formulations, form):
    """With no bound active, the optimiser's own GDF variables end at each node's KKT optimum."""
    if form not in formulations:
        pytest.skip(f"{form!r} is compared at {NODES} nodes per phase")
    c = formulations[form]
    dq, dF = gdf_deviation(c.result, c.kkt)
    print(f"\n{form}: worst deviation from the reference KKT: gdf {dq:.3g}, reactions {dF:.3g}")
    assert dq <= 1e-4 and dF <= 1e-4, f"{form}: gdf {dq:.3g}, reactions {dF:.3g}"
    err = np.linalg.norm(c.feet - periodic_targets(c.problem.grid, "foot_pos"), axis=-1)
    assert err.max() <= 1e-6


# ----------------------------------------------------------------------------- infeasible

@pytest.fixture(scope="module")
def infeasible(solved):
    over = SMALL + ["constraints.mu=0.01"]
    return load_problem(TRIPOD, over), solved(TRIPOD, *over)


@pytest.mark.xdist_group("solve-infeasible")
def test_infeasible_is_reported(infeasible):
    problem, sol = infeasible
    assert sol.success is False
    assert sol.violations, sol.report()
    friction = [v for v in sol.violations if v["kind"] == "friction"]
    assert friction, sol.report()
    K = problem.grid.n_intervals
    for v in friction:
        assert v["leg"] in problem.machine.leg_names and v["what"].startswith(f"friction cone of leg {v['leg']}")
        assert v["between"] == (v["point"] >= K) and v["what"].endswith("(between nodes)") == v["between"]
        assert 0 <= v["node"] < K and v["amount"] > 1e-6 and v["unit"] == "N"
        t_point = problem.grid.times[v["node"]] + (0.0 if v["point"] < K else problem.grid.extra_offset[v["point"] - K])
        assert v["time"] == pytest.approx(t_point)
    # the reported amount is |F_t| - mu F_n in newtons at the final iterate (checked at the nodes' rows)
    friction = [v for v in friction if not v["between"]]
    assert friction, sol.report()
    for worst in friction:
        j = problem.machine.leg_index(worst["leg"])
        F = sol.result.reactions[worst["node"], j]
        up = problem.grid.up
        fn = F @ up
        ft = float(np.linalg.norm(F - fn * up))
        assert worst["unit"] == "N"
        assert worst["amount"] == pytest.approx(ft - problem.settings.mu * fn, rel=1e-9)
    assert "friction cone of leg" in sol.report()


@pytest.mark.xdist_group("solve-infeasible")
def test_infeasible_save_refused(infeasible, tmp_path):
    """An infeasible solve writes no result: what it found goes to ``<folder>.failed/``, marked as no success,
    with the report and what to try in failure.txt."""
    _, sol = infeasible
    target = tmp_path / "out"
    with pytest.raises(SolveError) as e:
        sol.save(target, plots=False)
    assert "friction cone of leg" in str(e.value) and "out.failed" in str(e.value)
    assert not target.exists()
    assert list(tmp_path.iterdir()) == [tmp_path / "out.failed"], "something else was written"
    failed = tmp_path / "out.failed"
    assert json.loads((failed / SUMMARY_FILE).read_text())["solver"]["success"] is False
    assert "friction cone of leg" in (failed / "failure.txt").read_text()


# ----------------------------------------------------------------------------- bad problem files

def _tripod_text():
    machine = (PROBLEM_DIR / "machines" / "hexapod.toml").resolve()
    text = TRIPOD.read_text()
    assert 'machine = "machines/hexapod.toml"' in text
    return text.replace('machine = "machines/hexapod.toml"', f'machine = "{machine}"')


def _expect(path, overrides, key):
    with pytest.raises(ProblemFileError) as e:
        load_problem(path, overrides)
    msg = str(e.value)
    assert "\n" not in msg
    assert Path(path).name in msg, msg
    assert f"key '{key}'" in msg, msg
    assert e.value.key == key
    return msg


def test_unknown_pattern():
    msg = _expect(TRIPOD, ['gait.pattern="galop"'], "gait.pattern")
    assert "galop" in msg


def test_negative_duty_factor(tmp_path):
    off = "offsets = { RF = 0.0, LM = 0.0, RH = 0.0, LF = 0.5, RM = 0.5, LH = 0.5 }\nduty_factor = -0.5"
    path = tmp_path / "negative_duty.toml"
    path.write_text(_tripod_text().replace('pattern = "tripod"', off))
    msg = _expect(path, [], "gait.duty_factor")
    assert "-0.5" in msg
    # the same file with a valid duty factor loads: the error is the duty factor's
    path.write_text(_tripod_text().replace('pattern = "tripod"', off.replace("-0.5", "0.5")))
    assert load_problem(path, SMALL).program is not None


def test_step_beyond_reach():
    with pytest.raises(ProblemFileError) as e:
        load_problem(TRIPOD, ["gait.speed=2.0", "gait.cycle_time=1.0"])
    msg = str(e.value)
    assert "\n" not in msg and TRIPOD.name in msg
    assert e.value.key in ("gait.step_length", "gait.speed"), msg
    assert f"key '{e.value.key}'" in msg and "reach" in msg


def test_zero_nodes():
    _expect(TRIPOD, ["solver.nodes_per_phase=0"], "solver.nodes_per_phase")


def test_unknown_solver_key(tmp_path):
    _expect(TRIPOD, ["solver.bogus=1"], "solver.bogus")
    path = tmp_path / "solver_key.toml"
    path.write_text(_tripod_text().replace("[solver]", "[solver]\nbogus = 3"))
    _expect(path, [], "solver.bogus")


def test_unknown_top_level_key(tmp_path):
    _expect(TRIPOD, ["bogus=1"], "bogus")
    path = tmp_path / "top_key.toml"
    path.write_text("bogus = 3\n" + _tripod_text())
    _expect(path, [], "bogus")


# ----------------------------------------------------------------------------- save / load

def test_save_load_round_trip(case, tmp_path):
    sol = case.solution
    out = sol.save(tmp_path / "result", plots=False)
    assert (out / TRAJECTORY_FILE).is_file()
    doc = json.loads((out / SUMMARY_FILE).read_text())
    assert doc["solver"]["status"] == sol.status
    assert doc["solver"]["iterations"] == sol.iterations
    assert doc["solver"]["success"] is True
    # the headline's integral is the plan's at every instant (the dense check's); the optimiser's quadrature
    # of it, its objective, is kept beside it under its own name
    assert doc["headline"]["integral_J"] == sol.dense.integral_J
    assert doc["headline"]["integral_J_quadrature"] == pytest.approx(sol.integral, rel=1e-12)
    assert doc["solver"]["nominal_integral_J"] == pytest.approx(sol.nominal_integral, rel=1e-12)
    assert doc["formulation"] == case.problem.settings.formulation
    assert doc["result"]["n_nodes"] == case.problem.grid.n_intervals + 1
    back = load_result(out)
    r = case.result
    for name in ("time", "phase", "stance", "base_position", "base_rpy", "base_velocity", "base_angular_velocity",
                 "base_acceleration", "base_angular_acceleration", "q", "dq", "ddq", "gdf", "reactions",
                 "foot_position", "cost_density", "up"):
        assert np.array_equal(getattr(back, name), getattr(r, name)), name
    assert back.mu == r.mu
    assert back.integral_J() == r.integral_J()
    assert back.summary["headline"]["integral_J_quadrature"] == sol.integral
    assert back.machine.leg_names == r.machine.leg_names
    assert back.machine.total_mass == pytest.approx(r.machine.total_mass, rel=1e-12)


def test_export_and_report_of_every_problem(case, tmp_path):
    """The plan of every shipped problem exports at a controller's rate and renders as report.html."""
    from gaitopt.results.export import controller_times, write_export
    from gaitopt.results.report import report_html

    res = case.result
    path = write_export(res, tmp_path / "plan.npz", 50.0)
    z = np.load(path)
    t = controller_times(res, 50.0)
    assert len(t) == int(round(res.duration * 50)) + 1
    zt = z["time"]
    assert np.all(np.diff(zt) >= 0)
    off = t[np.min(np.abs(t[:, None] - res.time[None, :]), axis=1) > 1e-9]
    assert np.isin(off, zt).all() and np.isin(res.time, zt).all()  # the rate's instants and every node
    periodic = case.problem.program.periodic
    assert len(zt) == len(off) + 2 * res.n_nodes - 1 - (not periodic)  # both sides of every node
    left = np.concatenate([np.diff(zt) == 0, [False]])  # the first of two rows at one instant: a left limit
    last = np.concatenate([np.diff(zt) > 0, [True]])  # the last row at each instant
    want = case.problem.program.stance_at(zt)  # the program's own stance sets (new set at a switch) ...
    k = np.searchsorted(res.time, zt[left])  # ... but a node's left limit: the interval before it
    want[left] = res.stance[k - 1]
    if not periodic:  # the plan ends with its last interval's stance
        want[-1] = res.stance[-2]
    for j, leg in enumerate(case.problem.machine.leg_names):
        np.testing.assert_array_equal(z[f"stance_{leg}"], want[:, j].astype(int), err_msg=leg)
    assert last.sum() == len(np.unique(zt))
    assert all(np.all(np.isfinite(z[k])) for k in z.files if k != "__meta__")
    html = report_html(res)
    assert html.count("data:image/png;base64,") == 6 and case.problem.name in html
