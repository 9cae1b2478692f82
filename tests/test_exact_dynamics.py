"""Exact dynamics in every phase: a support of fewer than three feet moves under the accelerations it allows at
every instant (``solver.underactuated = "projected"``), checked against Pinocchio's inverse dynamics at the plan's
samples at 1 kHz, where the whole body's equations must balance with the planned reactions."""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gaitopt.conventions import rpy_to_matrix
from gaitopt.mechanics.general import motion_condition_length
from gaitopt.mechanics.projection import condition_terms, projected_accelerations
from gaitopt.optimize.problem import load_problem
from gaitopt.optimize.solver import solve
from reference import PinMachine, balance

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"


def test_projection_meets_the_motion_conditions_in_pinocchios_terms():
    """At a trot's nominal state with a wanted acceleration that the diagonal support cannot produce, the
    projected acceleration leaves no moment about the line through the feet (Pinocchio's E11 - p_a x E01 along
    it), and moves the wanted one as little as the metric allows (only along the constrained direction)."""
    pr = load_problem(PROBLEMS / "quadruped_trot.toml", ["solver.nodes_per_phase=2"])
    m, g = pr.machine, pr.grid
    n = m.n_legs
    k = 1
    stance = tuple(bool(s) for s in g.stance[k])
    x, fv, fa, u = ca.SX.sym("x", 24 + 9 * n), ca.SX.sym("fv", 3, n), ca.SX.sym("fa", 3, n), ca.SX.sym("u", 6)
    proj = ca.Function("p", [x, fv, fa, u], [projected_accelerations(m, x, fv, fa, stance, u)])
    C, c0 = condition_terms(m, x, fv, fa, stance)
    cond = ca.Function("c", [x, fv, fa], [C, c0])
    q = g.q_guess[k]
    xn = np.concatenate([g.body_pos[k], rpy_to_matrix(g.body_rpy[k]).reshape(-1, order="F"), g.body_vel[k],
                         [0.05, -0.1, 0.02], np.zeros(6), q.reshape(-1), np.zeros(6 * n)])
    un = np.array([0.4, -0.3, 0.6, 2.0, -3.0, 1.0])
    a = np.asarray(proj(xn, g.foot_vel[k].T, g.foot_acc[k].T, un)).ravel()
    Cn, c0n = (np.asarray(v) for v in cond(xn, g.foot_vel[k].T, g.foot_acc[k].T))
    assert abs((Cn @ un + c0n.ravel()).item()) > 1e-3  # the wanted acceleration is not one the support allows
    assert abs((Cn @ a + c0n.ravel()).item()) < 1e-14
    # Pinocchio: the state with the projected acceleration, the legs' rates following the feet
    from gaitopt.mechanics.dynamics import joint_rates_function
    from gaitopt.mechanics.state import State

    xs = xn.copy()
    xs[18:24] = a
    dq, ddq = (np.asarray(v).T for v in joint_rates_function(m)(xs, g.foot_vel[k].T, g.foot_acc[k].T))
    s = State(xs[0:3], rpy_to_matrix(g.body_rpy[k]), xs[12:15], xs[15:18], a[0:3], a[3:6], q, dq, ddq)
    rn = PinMachine.from_machine(m).rnea(s)
    legs = [j for j in range(n) if stance[j]]
    feet = g.foot_pos[k][legs]
    line = (feet[1] - feet[0]) / np.linalg.norm(feet[1] - feet[0])
    Mg = m.total_mass * 9.81
    moment = float(line @ (rn.E11 - np.cross(feet[0], rn.E01)))
    assert abs(moment) / (Mg * motion_condition_length(m)) < 1e-12
    # the projection moves u along D C' only: the difference is parallel to D C'
    Lm = motion_condition_length(m)
    dc = np.diag([1, 1, 1, 1 / Lm ** 2, 1 / Lm ** 2, 1 / Lm ** 2]) @ Cn.ravel()
    diff = a - un
    assert np.linalg.norm(np.cross(diff[:3], dc[:3])) + np.linalg.norm(np.cross(diff[3:], dc[3:])) < 1e-9 * np.linalg.norm(diff)


def test_small_trot_balances_at_every_instant():
    """A trot at 2 nodes per phase, projected: at every 1 ms sample the body's equations balance (Pinocchio) to
    round-off, where the band formulation misses them between the nodes by orders of magnitude more."""
    over = ["solver.nodes_per_phase=2", "solver.refinements=0"]
    proj = solve(load_problem(PROBLEMS / "quadruped_trot.toml", over))
    assert proj.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level"), proj.report()
    f, mo, n = balance(proj.result, proj.problem.program)
    assert n > 400 and f < 1e-9 and mo < 1e-9, (f, mo)
    band = solve(load_problem(PROBLEMS / "quadruped_trot.toml", over + ["solver.underactuated=band"]))
    fb, mb, _ = balance(band.result, band.problem.program)
    assert mb > 1e3 * max(mo, 1e-12), (mb, mo)
    assert proj.result.summary["plan"]["underactuated"] == "projected"
    assert proj.result.base_control is not None and band.result.base_control is None


DYNAMIC = ["quadruped_trot", "quadruped_bound", "quadruped_pronk", "hexapod_fast_tripod", "quadruped_pace",
           "quadruped_gallop", "quadruped_rotary_gallop", "quadruped_trot_calm", "quadruped_trot_start_stop"]


@pytest.mark.slow
@pytest.mark.parametrize("name", [pytest.param(n, marks=[pytest.mark.xdist_group(f"solve-{n}")]
                                               + ([] if n == "quadruped_trot" else [pytest.mark.full]))
                                  for n in DYNAMIC])
def test_shipped_dynamic_plans_balance_at_1khz(name, solved):
    """Every shipped plan with supports of fewer than three feet balances the body's equations to 1e-6 of
    M|g| (and M|g|L) at every 1 ms sample away from a switch (the solve test_solve.py checks, shared)."""
    sol = solved(PROBLEMS / f"{name}.toml")
    assert sol.success, sol.report()
    f, mo, n = balance(sol.result, sol.problem.program)
    print(f"\n{name}: {n} samples, force residual {f:.3g} M|g|, moment {mo:.3g} M|g|L")
    assert f < 1e-6 and mo < 1e-6
