"""Gait sequences (gaitopt.gait.sequence, ``[[gait.segments]]``): the contact schedule against the patterns
it joins, the changes' step durations, the speed profile against its own integral and derivative, the
footholds under the moving body, the program's record and the keys' errors. The solve is checked (node by
node with Pinocchio, between the nodes, at rest at both ends) in tests/test_solve.py on
problems/hexapod_sequence.toml."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitopt.errors import ProblemFileError
from gaitopt.gait.phases import pattern
from gaitopt.gait.serialize import program_from_dict, program_to_dict
from gaitopt.optimize.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "problems" / "hexapod_sequence.toml"


@pytest.fixture(scope="module")
def seq():
    problem = load_problem(FILE)
    return problem, problem.program


def leg_events(program, j):
    """(lift-offs, touch-downs) [s] of leg j inside the horizon."""
    b = np.asarray(program.schedule.boundaries)
    m = np.asarray(program.schedule.masks)[:, j]
    lift = [b[i] for i in range(1, len(m)) if m[i - 1] and not m[i]]
    down = [b[i] for i in range(1, len(m)) if not m[i - 1] and m[i]]
    return np.array(lift), np.array(down)


def distance(seq, t):
    """The distance covered from t = 0 (0 there) by the trapezoid quadrature of the speed on the grid ``t``."""
    _, V, _ = seq.motion(t)
    X = np.concatenate([[0.0], np.cumsum(0.5 * (V[1:] + V[:-1]) * np.diff(t))])
    return X - np.interp(0.0, t, X)


def windows(program):
    """(start, end, pattern) of the parts of the horizon where one pattern alone holds."""
    s = program.sequence
    T, W = s.cycle_time, s.transition * s.cycle_time
    edges = np.concatenate([[0.0], np.cumsum(s.cycles) * T])
    out = []
    for k, name in enumerate(s.patterns):
        a = edges[k] + (0.5 * W if k > 0 else 0.0)
        e = edges[k + 1] - (0.5 * W if k < len(s.patterns) - 1 else 0.0)
        out.append((a, e, name))
    return out


def test_pure_parts_walk_their_patterns(seq):
    """Where one pattern holds alone, every leg stands its duty factor and the legs that lift off together
    are the pattern's groups (the lift-off instants of the pattern's table, up to a shift of the whole)."""
    problem, prog = seq
    names = prog.leg_names
    T = prog.sequence.cycle_time
    t = np.linspace(0.0, prog.duration, 20001)[:-1]
    st = prog.stance_at(t)
    for a, e, name in windows(prog):
        if e - a < T - 1e-9 or a == 0.0:  # (legs swinging at the start lifted off before it)
            continue
        table = pattern(name, names, nominal_feet=problem.program.params.nominal_feet)
        inside = (t >= a) & (t < a + T)  # one whole cycle of the pure part
        share = st[inside].mean(axis=0)
        assert np.allclose(share, table.duty_factor, atol=2e-3), (name, share)
        # the order of the lift-offs in that cycle is the table's, up to a rotation of the cycle
        first = []
        for j in range(len(names)):
            lift, _ = leg_events(prog, j)
            inl = lift[(lift >= a) & (lift < a + T)]
            assert len(inl) == 1, (name, names[j], inl)
            first.append((inl[0] - a) / T)
        phase = (np.array(first) - np.array(table.offsets)) % 1.0
        assert np.abs(((phase - phase[0]) + 0.5) % 1.0 - 0.5).max() <= 0.021, (name, phase)


def test_changes_stretch_the_steps_a_little(seq):
    """Every swing and every stance inside the horizon lasts between half and twice its pattern's (the
    faster and slower of the two patterns about a change), and at least three legs stand at every instant."""
    problem, prog = seq
    T = prog.sequence.cycle_time
    betas = np.array(prog.sequence.duty_factors)
    for j in range(prog.n_legs):
        lift, down = leg_events(prog, j)
        swings = [d - lo for lo in lift for d in down[down > lo][:1]]
        stances = [lo - d for d in down for lo in lift[lift > d][:1]]
        assert swings and stances
        assert 0.5 * (1 - betas.max()) * T <= min(swings) and max(swings) <= 2.0 * (1 - betas.min()) * T
        assert 0.5 * betas.min() * T <= min(stances) and max(stances) <= 2.0 * betas.max() * T
    assert np.asarray(prog.schedule.masks).sum(axis=1).min() >= 3
    assert np.diff(prog.schedule.boundaries).min() >= 0.02 * T - 1e-12  # no sliver phases


def test_speed_profile_is_its_own_integral_and_derivative(seq):
    """X is the integral of V (trapezoid on a fine grid) and A the derivative of V (central differences);
    V is each segment's speed where that segment holds alone and zero at rest before 0 and after the end."""
    _, prog = seq
    s = prog.sequence
    t = np.linspace(-1.0, prog.duration + 1.0, 400001)
    X, V, A = s.motion(t)
    Xi = distance(s, t)
    assert np.abs(X - Xi).max() <= 1e-9
    dV = np.gradient(V, t)
    assert np.abs(dV - A)[5:-5].max() <= 1e-4 * max(1.0, np.abs(A).max())
    for (a, e, _), v in zip(windows(prog), s.speeds):
        mid = (t > a + s.cycle_time) & (t < e - 1e-9) if a == 0.0 else (t > a) & (t < e - s.cycle_time)
        if np.any(mid):
            assert np.allclose(V[mid], v, atol=1e-12)
    assert np.all(V[t <= 0.0] == 0.0) and np.all(V[t >= prog.duration] == 0.0)
    assert X[-1] == pytest.approx(Xi[-1])
    body, vel, acc = prog.body_motion(t[(t >= 0) & (t <= prog.duration)])
    assert np.allclose(vel @ prog.forward, V[(t >= 0) & (t <= prog.duration)], atol=1e-12)


def test_footholds_under_the_moving_body(seq):
    """A stance foot stays put, and stands where the leg's home point is when the nominal body is at the
    middle of that stance (X by an independent quadrature of the speed)."""
    _, prog = seq
    grid = np.linspace(-0.5, prog.duration + 0.5, 200001)
    Xq = distance(prog.sequence, grid)
    homes = prog.nominal_feet_body + prog.body_height * prog.up
    for f in prog.footholds:
        j = prog.leg_names.index(f.leg)
        mid = 0.5 * (f.t_start + f.t_end)
        want = homes[j] + np.interp(np.clip(mid, grid[0], grid[-1]), grid, Xq) * prog.forward
        assert np.abs(f.position - want).max() <= 1e-6, (f, want)
    t = np.linspace(0.0, prog.duration, 3001)
    _, vel, acc, st = prog.foot_motion(t)
    assert np.abs(vel[st]).max() == 0.0 and np.abs(acc[st]).max() == 0.0


def test_record_round_trip(seq):
    _, prog = seq
    back = program_from_dict(program_to_dict(prog))
    assert back.sequence == prog.sequence
    t = np.linspace(0.0, prog.duration, 997)
    for a, b in zip(prog.foot_motion(t)[:3] + prog.body_motion(t), back.foot_motion(t)[:3] + back.body_motion(t)):
        assert np.array_equal(a, b)


@pytest.mark.parametrize("overrides,key,match", [
    (["gait.speed=0.1"], "gait.speed", "not with gait.segments"),
    (["gait.start=periodic", "gait.stop=periodic"], "gait.start", "starts and stops"),
    (['gait.segments=[{pattern="wave", speed=0.03, cycles=1}, {pattern="tripod", speed=0.07, cycles=2}]'],
     "gait.segments[0].cycles", "needs 2"),
    (['gait.segments=[{pattern="wave", speed=0.03, cycles=2, pace=1}]'], "gait.segments[0].pace", "unknown key"),
    (['gait.segments=[{pattern="trot", speed=0.03, cycles=2}]'], "gait.segments[0].pattern", "segment 0"),
    (['gait.segments=[{pattern="wave", cycles=2}]'], "gait.segments[0].speed", "missing"),
])
def test_segment_errors(overrides, key, match):
    with pytest.raises(ProblemFileError, match=match) as e:
        load_problem(FILE, overrides)
    assert e.value.key == key and "hexapod_sequence.toml" in str(e.value)
