"""Programs that start or stop at rest (gaitopt.gait.startstop): the speed ramps against closed forms and
finite differences, the footholds of the ramped body, the keys' errors, and the solved plan at rest at
both ends."""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from gaitopt.errors import GaitError, ProblemFileError
from gaitopt.gait.program import GaitProgram
from gaitopt.gait.serialize import program_from_dict, program_to_dict
from gaitopt.gait.startstop import SpeedProfile
from gaitopt.optimize.problem import load_problem

ROOT = Path(__file__).resolve().parents[1]
TRIPOD = ROOT / "problems" / "hexapod_tripod.toml"
START_STOP = ROOT / "problems" / "hexapod_start_stop.toml"


@pytest.mark.parametrize("start,stop,n", [("rest", "rest", 3), ("rest", "rest", 2), ("rest", "free", 2),
                                          ("free", "rest", 2)])
def test_speed_profile(start, stop, n):
    v, T = 0.12, 0.8
    sp = SpeedProfile(v, T, n, start, stop)
    t = np.linspace(-0.3, n * T + 0.3, 20001)
    X, V, A = sp.motion(t)
    dt = t[1] - t[0]
    assert np.abs(np.gradient(X, dt) - V)[1:-1].max() < 1e-7
    assert np.abs(np.gradient(V, dt) - A)[2:-2].max() < 2e-5 * v / T * 30
    D = n * T
    # the distance over the horizon: half a cycle lost per ramp (the minimum-jerk ramp averages v / 2)
    Xe = sp.motion(np.array([0.0, D]))[0]
    ramps = (start == "rest") + (stop == "rest")
    assert Xe[1] - Xe[0] == pytest.approx(v * (D - ramps * T / 2), rel=1e-12)
    at = lambda x: sp.motion(np.array([x]))
    if start == "rest":
        assert at(0.0)[1][0] == 0.0 and at(0.0)[2][0] == 0.0 and at(-0.2)[0][0] == 0.0
        assert at(T)[1][0] == pytest.approx(v, rel=1e-15)
    if stop == "rest":
        assert at(D)[1][0] == pytest.approx(0.0, abs=1e-15) and at(D)[2][0] == 0.0
        assert at(D + 0.2)[0][0] == pytest.approx(Xe[1], rel=1e-15)


@pytest.fixture(scope="module")
def tripod():
    return load_problem(TRIPOD).program


def ramped(program, n=3, start="rest", stop="rest"):
    return GaitProgram(program.schedule, dataclasses.replace(program.params, n_cycles=n, start=start, stop=stop),
                       program.table)


def test_ramped_program_footholds(tripod):
    """Every stance run holds its foot at home + X(t_mid) forward (X the ramped distance); the legs standing
    at the start and the end stand there at their home places (relative to the body at rest)."""
    prog = ramped(tripod)
    homes = tripod.nominal_feet_body + tripod.body_height * tripod.up
    sp = SpeedProfile(tripod.speed, tripod.cycle_time, 3, "rest", "rest")
    for f in prog.footholds:
        j = prog.leg_names.index(f.leg)
        t_mid = 0.5 * (f.t_start + f.t_end)
        X = sp.motion(np.array([t_mid]))[0][0]
        assert np.allclose(f.position, homes[j] + X * tripod.forward, atol=1e-14), f
    pos, vel, acc, st = prog.foot_motion(np.array([0.0, prog.duration]))
    bp = prog.body_motion(np.array([0.0, prog.duration]))[0]
    for k in (0, 1):
        assert np.abs(vel[k]).max() < 1e-12 and np.abs(acc[k]).max() < 1e-9
    # the body at rest at both ends, moving X(D) in all
    _, bv, ba = prog.body_motion(np.array([0.0, prog.duration]))
    assert np.abs(bv).max() < 1e-15 and np.abs(ba).max() < 1e-15
    assert bp[1] - bp[0] == pytest.approx(tripod.speed * (prog.duration - tripod.cycle_time) * tripod.forward)
    # stance feet do not move; swing feet by finite differences
    t = np.linspace(0, prog.duration, 3001)
    pos, vel, acc, st = prog.foot_motion(t)
    still = st[1:] & st[:-1]
    assert np.abs(np.diff(pos, axis=0))[still].max() == 0.0
    dt = t[1] - t[0]
    assert np.abs(np.gradient(pos, dt, axis=0) - vel)[2:-2].max() < 2e-5
    # the first and last steps are shorter than the steady ones
    rf = [f.position[0] for f in prog.footholds if f.leg == "RF"]
    steps = np.diff(rf)
    assert steps.min() < 0.8 * tripod.stride and steps.max() == pytest.approx(tripod.stride, rel=0.3)


def test_ramped_record_round_trip(tripod):
    prog = ramped(tripod)
    back = program_from_dict(program_to_dict(prog))
    assert not back.periodic and back.boundary == ("rest", "rest")
    t = np.linspace(0, prog.duration, 40)
    assert np.allclose(back.foot_motion(t)[0], prog.foot_motion(t)[0], atol=1e-15)
    assert "start" not in program_to_dict(tripod)["params"]


@pytest.mark.parametrize("overrides,key", [
    (["gait.start=rest"], "gait.stop"),
    (["gait.start=rest", "gait.stop=rest", "gait.n_cycles=1"], "gait.n_cycles"),
    (["gait.start=walk", "gait.stop=rest"], "gait.start"),
    (["gait.start=rest", "gait.stop=rest", "gait.n_cycles=2", "gait.yaw_rate=0.1"], "gait.start"),
])
def test_bad_boundaries_name_the_key(overrides, key):
    with pytest.raises(ProblemFileError) as e:
        load_problem(TRIPOD, overrides)
    assert e.value.key == key


def test_flight_gaits_cannot_start_at_rest():
    with pytest.raises(ProblemFileError) as e:
        load_problem(ROOT / "problems" / "hexapod_fast_tripod.toml",
                     ["gait.start=rest", "gait.stop=rest", "gait.n_cycles=2"])
    assert e.value.key == "gait.start" and "flight" in str(e.value)


def test_start_stop_problem_is_not_periodic():
    prob = load_problem(START_STOP)
    assert not prob.program.periodic and not prob.grid.periodic
    with pytest.raises(GaitError):
        GaitProgram(prob.program.schedule, dataclasses.replace(prob.program.params, stop="periodic"),
                    prob.program.table)
