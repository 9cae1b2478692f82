"""Footholds and phase durations as decision variables (gaitopt.optimize.freedom): the feet's expression
against the program they make, its derivatives by finite differences, the fixed problem's NLP against the
free one's, moved footholds in the program and in its record, and the keys' errors. The solve itself is
checked (node by node with Pinocchio, between the nodes, in MuJoCo, against the fixed program) in
tests/test_solve.py on problems/hexapod_free.toml."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gaitopt.errors import GaitError, ProblemFileError
from gaitopt.gait.program import GaitProgram
from gaitopt.gait.serialize import program_from_dict, program_to_dict
from gaitopt.optimize.freedom import Freedom, fixed_program, free_data, free_feet, scaled_times
from gaitopt.optimize.outcome import fixed_outcome
from gaitopt.optimize.problem import load_problem
from gaitopt.optimize.assemble import assemble

ROOT = Path(__file__).resolve().parents[1]
PROBLEMS = ROOT / "problems"
FREE = ["gait.foothold_box=[0.03, 0.02]", "gait.phase_durations=[0.7, 1.3]"]


def random_free(fd, rng):
    """Random phase factors keeping the cycle time, and random foothold moves within the box."""
    z = fd.nominal()
    if fd.n_lambda:
        lam = rng.uniform(0.8, 1.2, fd.n_lambda)
        z[:fd.n_lambda] = lam * fd.durations.sum() / (fd.durations @ lam)
    if fd.n_delta:
        z[fd.n_lambda:] = rng.uniform(-0.02, 0.02, fd.n_delta)
    return z


def point_times(grid):
    return np.concatenate([grid.times[:-1], grid.extra_times])


def program_feet(program, t):
    """(9N, len(t)): the program's own foot positions, velocities and accelerations at ``t``."""
    pos, vel, acc, _ = program.foot_motion(t)
    return np.concatenate([a.reshape(len(t), -1) for a in (pos, vel, acc)], axis=1).T


@pytest.mark.parametrize("name", ["hexapod_tripod", "hexapod_ripple", "hexapod_turn_arc", "quadruped_bound"])
def test_free_feet_equal_the_program_they_make(name):
    """At random durations and footholds the NLP's feet are those of :func:`fixed_program` at the scaled
    instants, computed by the program's own (numpy) swing profiles: positions, velocities, accelerations."""
    problem = load_problem(PROBLEMS / f"{name}.toml", FREE)
    grid, prog = problem.grid, problem.program
    fd = grid.free
    assert fd.n_lambda == prog.schedule.n_phases and fd.n_delta == 2 * len(fd.footholds) > 0
    rng = np.random.default_rng(3)
    for _ in range(3):
        z = random_free(fd, rng)
        lam, delta = z[:fd.n_lambda], z[fd.n_lambda:]
        mine = np.asarray(free_feet(fd, ca.DM(lam), ca.DM(delta)))
        moved = fixed_program(prog, fd, lam, delta)
        ref = program_feet(moved, scaled_times(fd, lam, point_times(grid), prog))
        assert np.abs(mine - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max())
        assert np.abs(np.diff(moved.schedule.boundaries) - fd.durations * lam).max() <= 1e-12
    # at the nominal values the expression is the grid's own feet
    nominal = np.asarray(free_feet(fd, ca.DM(np.ones(fd.n_lambda)), ca.DM.zeros(fd.n_delta)))
    feet = np.concatenate([np.concatenate([getattr(grid, a), getattr(grid, f"extra_{a}")]).reshape(len(nominal.T), -1)
                           for a in ("foot_pos", "foot_vel", "foot_acc")], axis=1).T
    assert np.abs(nominal - feet).max() <= 1e-12 * np.abs(feet).max()


def test_free_feet_derivatives_by_finite_differences():
    """The Jacobian of the feet in (lambda, delta) against central differences of the program they make."""
    problem = load_problem(PROBLEMS / "hexapod_ripple.toml", FREE)
    grid, prog = problem.grid, problem.program
    fd = grid.free
    z = ca.SX.sym("z", fd.n_variables)
    expr = free_feet(fd, z[:fd.n_lambda], z[fd.n_lambda:])
    jac = ca.Function("feet_jacobian", [z], [ca.jacobian(ca.vec(expr), z)])
    z0 = random_free(fd, np.random.default_rng(5))
    J = np.asarray(jac(z0))
    t = point_times(grid)

    def feet(zz):  # the program of zz at the instants of zz (the durations move them)
        lam, delta = zz[:fd.n_lambda], zz[fd.n_lambda:]
        return program_feet(fixed_program(prog, fd, lam, delta), scaled_times(fd, lam, t, prog)).reshape(-1, order="F")

    eps = 1e-6
    worst = 0.0
    P = fd.n_lambda
    for i in range(fd.n_variables):
        e = np.zeros(fd.n_variables)
        e[i] = 1.0
        if i < P - 1:  # a phase longer, the last one shorter: the cycle time kept (the programs need it)
            e[P - 1] = -fd.durations[i] / fd.durations[P - 1]
        elif i == P - 1:
            continue
        fd_col = (feet(z0 + eps * e) - feet(z0 - eps * e)) / (2 * eps)
        col = J @ e
        worst = max(worst, np.abs(fd_col - col).max() / max(1.0, np.abs(col).max()))
    assert worst <= 1e-5, worst
    assert np.abs(J[:, :fd.n_lambda]).max() > 0.1 and np.abs(J[:, fd.n_lambda:]).max() > 0.5


@pytest.mark.parametrize("overrides", [[], ["solver.body_acceleration=linear", "solver.sub_instants=2"],
                                       ["solver.formulation=free"]])
def test_fixed_problem_reproduces_the_free_nlp(overrides):
    """The NLP of the program a free iterate makes, at that iterate, has the free NLP's constraints and
    integral of J* to round-off (so the result read off it is the free solution's)."""
    problem = load_problem(PROBLEMS / "hexapod_tripod.toml", FREE + ["solver.nodes_per_phase=3"] + overrides)
    problem = dataclasses.replace(problem, settings=dataclasses.replace(problem.settings,
                                                                          refine_points=((1, 0.05), (4, 0.11))))
    nlp = assemble(problem.machine, problem.settings, problem.grid)
    rng = np.random.default_rng(7)
    x = nlp.nominal()
    x[nlp.layout.groups["free"]] = random_free(nlp.grid.free, rng)
    X = nlp.layout.groups["X"]
    x[X] += rng.normal(0.0, 1e-3, X.shape)
    fixed, nlp2, x2, residual = fixed_outcome(problem, nlp, x)
    assert residual <= 1e-12
    assert not fixed.settings.freedom.active and "free" not in nlp2.layout.groups
    assert nlp2.integral(x2) == pytest.approx(nlp.integral(x), rel=1e-12)
    assert nlp.n_g == nlp2.n_g + 1  # and the cycle time of the durations
    assert str(nlp.rows[nlp.n_g - 1]) == "cycle time of the free phase durations"


def test_moved_footholds_in_the_program_and_its_record():
    """A moved foothold moves the stance foot and the ends of the swings to and from it, in every cycle;
    the program's record keeps it. (That the swings follow moves that differ between footholds is checked
    through the NLP's feet, test_free_feet_equal_the_program_they_make.)"""
    prog = load_problem(PROBLEMS / "hexapod_tripod.toml", ["gait.n_cycles=2"]).program
    move = np.array([0.02, -0.01, 0.0])
    moved = GaitProgram(prog.schedule, prog.params, prog.table, prog.terrain, (("LM", 1, tuple(move)),))
    t = np.linspace(0.0, 2.0, 81)
    a, b = prog.foot_motion(t), moved.foot_motion(t)
    j = prog.leg_names.index("LM")
    others = [i for i in range(prog.n_legs) if i != j]
    assert np.array_equal(a[0][:, others], b[0][:, others])
    # one stance run per cycle: its every copy moves, and so the swings between them move rigidly
    assert a[3][:, j].any() and (~a[3][:, j]).any()
    assert np.abs(b[0][:, j] - a[0][:, j] - move).max() <= 1e-15
    assert np.abs(b[1][:, j] - a[1][:, j]).max() <= 1e-15 and np.abs(b[2][:, j] - a[2][:, j]).max() <= 1e-12
    olds = [f.position for f in prog.footholds if f.leg == "LM"]
    news = [f.position for f in moved.footholds if f.leg == "LM"]
    assert all(np.allclose(n - o, move, atol=1e-15) for o, n in zip(olds, news))
    back = program_from_dict(program_to_dict(moved))
    assert np.array_equal(back.foot_motion(t)[0], b[0])
    with pytest.raises(GaitError, match="no stance run 0"):
        GaitProgram(prog.schedule, prog.params, prog.table, prog.terrain, (("LM", 0, (0, 0, 0)),))
    with pytest.raises(GaitError, match="unknown leg 'XX'"):
        GaitProgram(prog.schedule, prog.params, prog.table, prog.terrain, (("XX", 1, (0, 0, 0)),))


@pytest.mark.parametrize("name,overrides,key,match", [
    ("hexapod_start_stop", ["gait.foothold_box=[0.01, 0.01]"], "gait.foothold_box", "periodic"),
    ("quadruped_slope", ["gait.phase_durations=[0.9, 1.1]"], "gait.phase_durations", "flat ground"),
    ("hexapod_tripod", ["gait.phase_durations=[1.1, 1.3]"], "gait.phase_durations", "must hold 1"),
    ("hexapod_tripod", ["gait.foothold_box=[0.01]"], "gait.foothold_box", "half widths"),
])
def test_free_keys_errors(name, overrides, key, match):
    with pytest.raises(ProblemFileError, match=match) as e:
        load_problem(PROBLEMS / f"{name}.toml", overrides)
    assert e.value.key == key and f"{name}.toml" in str(e.value)


def test_free_data_needs_a_freedom():
    problem = load_problem(PROBLEMS / "hexapod_tripod.toml")
    assert problem.grid.free is None and not problem.settings.freedom.active
    fd = free_data(problem.program, Freedom(foothold_box=(0.01, 0.0)), point_times(problem.grid), problem.grid.phase)
    assert fd.n_lambda == 0 and fd.n_delta == 12
    lo, hi = fd.bounds()
    assert np.array_equal(hi, np.tile([0.01, 0.0], 6)) and np.array_equal(lo, -hi)
