"""Generalisation: every shipped quadruped dynamic and terrain problem copied onto ANYmal C, Solo12 and HyQ
(example-robot-data; tests/cross_robots.py: the URDF, the name and the nominal posture changed, as
docs/your-own-robot.md tells a user) loads, its nominal program is analysable, and (the ``full`` tier) it solves
at the problem file's resolution and holds at every instant: the check between the nodes, the whole body's
equations at 1 kHz against Pinocchio for supports of fewer than three feet, and the URDF's joint position and
velocity limits at 1 kHz. benchmarks/cross_robot.py reports the same solves."""
from __future__ import annotations

import cross_robots as cr
import numpy as np
import pytest

from gaitopt.optimize.solver import analyze, solve

BALANCE = 1e-6  # the body's equations' worst residual, over M|g| and M|g|L
REL = 1e-6  # relative allowance of the joint limits at 1 kHz (round-off of the sampling)

#: The slow tier's smoke case and its resolution: the cheapest dynamic copy at the fewest nodes it solves with
#: (about a minute interpreted; at one node per phase it ends at IPOPT's iteration limit, 500).
SMOKE = ("solo12", "quadruped_trot", 2)


def _param(robot, problem, *marks):
    return pytest.param(robot, problem, marks=[pytest.mark.xdist_group(f"cross-{robot}-{problem}"), *marks],
                        id=f"{robot}-{problem}")


CASES = [_param(r, p) for r, p in cr.CASES]
#: The copies whose nominal programs the slow tier analyses (the others' in the full tier): a dynamic gait and a
#: terrain one per robot.
ANALYSED = ("quadruped_trot", "quadruped_slope")
NOMINALS = [_param(r, p, *([] if p in ANALYSED else [pytest.mark.full])) for r, p in cr.CASES]


def balance(result, program, rate=1000.0, away=2e-3):
    """Worst residuals of the body's equations at ``rate`` samples at least ``away`` s from a stance switch, over
    M|g| and M|g|L (tests/test_exact_dynamics.py's check)."""
    from reference import balance as residuals

    wf, wm, _ = residuals(result, program, rate, away)
    return wf, wm


def limits_at_1khz(result):
    """The worst excess over the URDF's joint position and velocity limits of a 1 kHz sampling of the plan,
    relative to the limit (0 or less: within)."""
    m = result.machine
    d = result.sample(np.arange(0.0, result.time[-1], 1e-3))
    lo, hi, vel = m.limits("lower"), m.limits("upper"), m.limits("velocity")
    scale = np.maximum(1.0, np.nan_to_num(np.abs(np.stack([lo, hi])), nan=1.0).max(axis=0))
    below = np.where(np.isfinite(lo), (lo - d.q) / scale, -np.inf)
    above = np.where(np.isfinite(hi), (d.q - hi) / scale, -np.inf)
    rate = np.where(np.isfinite(vel), np.abs(d.dq) / np.where(np.isfinite(vel), vel, 1.0) - 1.0, -np.inf)
    return float(max(below.max(), above.max())), float(rate.max())


def _holds(robot, problem, *extra):
    pr = cr.load(robot, problem, *extra)
    sol = solve(pr)
    assert sol.success, f"{robot}:{problem}: {sol.status}\n{sol.report()}"
    if np.any(pr.grid.stance.sum(axis=1) < 3):
        wf, wm = balance(sol.result, pr.program)
        assert wf <= BALANCE and wm <= BALANCE, f"body equations at 1 kHz: {wf:.3g} M|g|, {wm:.3g} M|g|L"
    pos, rate = limits_at_1khz(sol.result)
    assert pos <= REL, f"a joint past its position limit at 1 kHz by {pos:.3g} (relative)"
    assert rate <= REL, f"a joint past its velocity limit at 1 kHz by {rate:.3g} (relative)"
    return sol


@pytest.mark.parametrize("robot, problem", CASES)
def test_copy_loads(robot, problem):
    """The copy is accepted at its file's resolution (the program, every foot target reached by the IK)."""
    pr = cr.load(robot, problem)
    assert pr.name == f"{problem}-{robot}"
    assert pr.machine.n_legs == 4 and np.all(np.isfinite(pr.grid.q_guess))


@pytest.mark.slow
@pytest.mark.parametrize("robot, problem", NOMINALS)
def test_copy_nominal_program_is_analysable(robot, problem):
    """The copy's nominal program evaluates (at one node per phase)."""
    nominal = analyze(cr.load(robot, problem, "solver.nodes_per_phase=1"))
    assert nominal.status.startswith("nominal program")
    assert np.isfinite(nominal.nominal_integral) and nominal.nominal_integral > 0
    assert np.all(np.isfinite(nominal.result.q)) and np.all(np.isfinite(nominal.result.gdf))


@pytest.mark.full
@pytest.mark.parametrize("robot, problem", CASES)
def test_copy_solves_and_holds_at_every_instant(robot, problem):
    _holds(robot, problem)


@pytest.mark.slow
@pytest.mark.parametrize("robot, problem, npp", [pytest.param(
    *SMOKE, marks=pytest.mark.xdist_group(f"cross-{SMOKE[0]}-{SMOKE[1]}-smoke"), id=f"{SMOKE[0]}-{SMOKE[1]}")])
def test_smoke_copy_solves_and_holds_at_every_instant(robot, problem, npp):
    """One copy in the slow tier, at a small resolution: the whole chain (load, solve, dense check, 1 kHz
    balance and limits) on a robot other than the A1."""
    _holds(robot, problem, f"solver.nodes_per_phase={npp}")
