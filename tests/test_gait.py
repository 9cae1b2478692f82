"""Tests of gait programs: phase tables, schedules, footholds, swing profiles, periodicity, errors."""
from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitopt.conventions import rot_x
from gaitopt.errors import GaitError
from gaitopt.gait import (ContactSchedule, GaitParameters, GaitProgram, PhaseTable, layout_from_feet,
                          make_program, pattern)
from gaitopt.gait.swing import bump, min_jerk

HEX = ("RF", "RM", "RH", "LF", "LM", "LH")
QUAD = ("RF", "RH", "LF", "LH")
HEX_FEET = np.array([(0.25, -0.20, -0.12), (0.0, -0.26, -0.12), (-0.25, -0.20, -0.12),
                     (0.25, 0.20, -0.12), (0.0, 0.26, -0.12), (-0.25, 0.20, -0.12)])
QUAD_FEET = np.array([(0.3, -0.15, -0.2), (-0.3, -0.15, -0.2), (0.3, 0.15, -0.2), (-0.3, 0.15, -0.2)])


def hex_params(**kw):
    base = dict(cycle_time=1.2, step_height=0.04, nominal_feet=HEX_FEET, speed=0.1, n_cycles=2)
    base.update(kw)
    return GaitParameters(**base)


def quad_params(**kw):
    base = dict(cycle_time=2.0, step_height=0.05, nominal_feet=QUAD_FEET, speed=0.08, n_cycles=1)
    base.update(kw)
    return GaitParameters(**base)


def dense(program, n=4001):
    return np.linspace(0.0, program.cycle_time, n, endpoint=False)


def stance_fraction(schedule):
    """Fraction of the cycle each leg stands, from the phase list."""
    tot = np.zeros(schedule.n_legs)
    for t0, t1, mask in schedule.phases:
        tot += (t1 - t0) * mask
    return tot / schedule.period


def liftoff_times(schedule, leg):
    """Lift-off instants of ``leg`` within [0, period)."""
    j = schedule.leg_index(leg)
    ph = schedule.phases
    return [ph[k].t_start for k in range(len(ph)) if ph[k - 1].stance[j] and not ph[k].stance[j]]


def all_events(program):
    """(leg index, t_liftoff, t_touchdown) of every swing overlapping the first cycle (as plain floats)."""
    out = []
    for j, name in enumerate(program.leg_names):
        for a, e, stands in program.schedule.leg_runs(name):
            if not stands:
                out.append((j, a, e))
    return out


# --- phase tables and patterns ------------------------------------------------------------

@pytest.mark.parametrize("name,legs,feet,beta", [
    ("tripod", HEX, HEX_FEET, None), ("tripod", HEX, HEX_FEET, 0.6),
    ("ripple", HEX, HEX_FEET, None), ("tetrapod", HEX, HEX_FEET, 0.75),
    ("wave", HEX, HEX_FEET, None), ("wave", HEX, HEX_FEET, 0.7), ("wave", HEX, HEX_FEET, 0.9),
    ("crawl", QUAD, QUAD_FEET, None), ("crawl", QUAD, QUAD_FEET, 0.8),
])
def test_duty_factors_equal_requested(name, legs, feet, beta):
    default = {"tripod": 0.5, "ripple": 2 / 3, "tetrapod": 2 / 3, "wave": 5 / 6, "crawl": 0.75}[name]
    want = default if beta is None else beta
    table = pattern(name, legs, beta)
    assert table.duty_factor == pytest.approx(want, abs=1e-15)
    sch = ContactSchedule.from_table(table, 1.7)
    assert sch.period == pytest.approx(1.7, abs=0)
    np.testing.assert_allclose(stance_fraction(sch), want, atol=1e-12)
    np.testing.assert_allclose(sch.duty_factors(), want, atol=1e-12)
    # and by sampling the stance masks at the centres of a fine grid
    K = 60000
    t = (np.arange(K) + 0.5) * sch.period / K
    np.testing.assert_allclose(sch.stance_at(t).mean(axis=0), want, atol=2e-4)


def test_tripod_two_alternating_sets_of_three():
    sch = ContactSchedule.from_table(pattern("tripod", HEX), 1.0)
    assert sch.n_phases == 2
    sets = [frozenset(np.array(HEX)[ph.stance]) for ph in sch.phases]
    assert sets == [frozenset({"LF", "RM", "LH"}), frozenset({"RF", "LM", "RH"})]
    assert [ph.stance.sum() for ph in sch.phases] == [3, 3]
    assert not np.any(sch.phases[0].stance & sch.phases[1].stance)
    assert [(ph.t_start, ph.t_end) for ph in sch.phases] == [(0.0, 0.5), (0.5, 1.0)]
    t = np.linspace(0, 3, 3001)
    counts = sch.stance_at(t).sum(axis=1)
    assert set(counts.tolist()) == {3}


def test_ripple_four_down_in_diagonal_pairs():
    table = pattern("ripple", HEX)
    assert dict(zip(HEX, table.offsets)) == pytest.approx(
        {"RF": 0.0, "LM": 0.0, "RH": 1 / 3, "LF": 1 / 3, "RM": 2 / 3, "LH": 2 / 3})
    sch = ContactSchedule.from_table(table, 0.9)
    assert sch.n_phases == 3
    t = np.linspace(0, 0.9, 9001, endpoint=False)
    counts = sch.stance_at(t).sum(axis=1)
    assert counts.min() >= 4 and set(counts.tolist()) == {4}
    swinging = [frozenset(np.array(HEX)[~ph.stance]) for ph in sch.phases]
    assert swinging == [frozenset({"RF", "LM"}), frozenset({"RH", "LF"}), frozenset({"RM", "LH"})]
    assert pattern("tetrapod", HEX) == table.__class__(HEX, 2 / 3, table.offsets, "ripple")
    assert ContactSchedule.from_table(pattern("ripple", HEX, 0.8), 1.0).stance_at(t / 0.9).sum(axis=1).min() >= 4


def test_wave_five_down_rear_to_front_sides_half_cycle_apart():
    T = 1.2
    sch = ContactSchedule.from_table(pattern("wave", HEX), T)
    t = np.linspace(0, T, 12001, endpoint=False)
    counts = sch.stance_at(t).sum(axis=1)
    assert set(counts.tolist()) == {5}
    assert sch.n_phases == 6
    lo = {leg: liftoff_times(sch, leg) for leg in HEX}
    assert all(len(v) == 1 for v in lo.values())
    lo = {leg: v[0] for leg, v in lo.items()}
    for side in "RL":
        h, m, f = lo[side + "H"], lo[side + "M"], lo[side + "F"]
        # rear to front: the middle leg lifts off 1/6 cycle after the hind one, the front 1/6 after that
        assert (m - h) % T == pytest.approx(T / 6, abs=1e-12)
        assert (f - m) % T == pytest.approx(T / 6, abs=1e-12)
    for pos in "FMH":
        assert (lo["L" + pos] - lo["R" + pos]) % T == pytest.approx(T / 2, abs=1e-12)
    # each leg lifts off when the one behind it touches down (general beta)
    table = pattern("wave", HEX, 0.75)
    for side in "RL":
        for rear, front in ((side + "H", side + "M"), (side + "M", side + "F")):
            assert table.swing_phases(rear)[1] == pytest.approx(table.offset(front), abs=1e-12)


def test_crawl_sequence_and_support():
    table = pattern("crawl", QUAD)
    assert dict(zip(QUAD, table.offsets)) == {"LH": 0.0, "LF": 0.25, "RH": 0.5, "RF": 0.75}
    for beta in (0.75, 0.8, 0.95):
        sch = ContactSchedule.from_table(pattern("crawl", QUAD, beta), 2.0)
        t = np.linspace(0, 2.0, 8001, endpoint=False)
        assert sch.stance_at(t).sum(axis=1).min() >= 3
    sch = ContactSchedule.from_table(table, 2.0)
    order = sorted(QUAD, key=lambda leg: liftoff_times(sch, leg)[0])
    assert order == ["LH", "LF", "RH", "RF"]
    with pytest.raises(GaitError, match=r"duty factor >= 0.75.*0\.7") as e:
        pattern("crawl", QUAD, 0.7)
    assert e.value.key == "gait.duty_factor"


def test_layout_from_feet_and_named_layouts():
    names = ("a", "b", "c", "d", "e", "f")
    lay = layout_from_feet(names, HEX_FEET)
    assert lay == {"a": ("R", 0), "b": ("R", 1), "c": ("R", 2), "d": ("L", 0), "e": ("L", 1), "f": ("L", 2)}
    t1 = pattern("tripod", names, nominal_feet=HEX_FEET)
    t2 = pattern("tripod", names, layout=lay)
    assert t1.offsets == t2.offsets == pattern("tripod", HEX).offsets
    # Y up, Z to the right (the paper's frame): left = up x forward = -Z
    feet_y = HEX_FEET @ rot_x(-np.pi / 2).T
    assert layout_from_feet(names, feet_y, up=(0, 1, 0)) == lay
    # machine order differs from the table's role order: offsets follow the names
    shuffled = ("LH", "RF", "LM", "RH", "LF", "RM")
    tab = pattern("tripod", shuffled)
    assert dict(zip(shuffled, tab.offsets)) == dict(zip(HEX, pattern("tripod", HEX).offsets))
    assert pattern("crawl", ("FL", "FR", "HL", "HR")).offsets == (0.25, 0.75, 0.0, 0.5)


def test_custom_phase_table():
    offs = (0.1, 0.35, 0.6, 0.85, 0.1, 0.6)
    table = PhaseTable(HEX, 0.7, offs)
    assert table.offsets == offs
    assert table.swing_phases("RF") == pytest.approx((0.1, 0.4))
    sch = ContactSchedule.from_table(table, 2.0)
    np.testing.assert_allclose(sch.duty_factors(), 0.7, atol=1e-12)
    assert sch.phases[0].t_start == 0.0 and sch.phases[-1].t_end == 2.0
    # RF swings during [0.2, 0.8) s
    assert not sch.stance_at(0.2)[0] and not sch.stance_at(0.79)[0]
    assert sch.stance_at(0.8)[0] and sch.stance_at(0.19)[0]
    assert PhaseTable(HEX, 0.7, (1.1, -0.65, 0.6, 0.85, 0.1, 0.6)).offsets == pytest.approx(offs)
    prog = make_program(HEX, table, hex_params(cycle_time=2.0))
    assert prog.table is table
    assert_footholds_fixed(prog)


def test_explicit_stance_sets():
    sets = [(("RF", "RH", "LM"), 0.4), (HEX, 0.1), (("RM", "LF", "LH"), 0.4), (HEX, 0.1)]
    sch = ContactSchedule.from_sets(sets, leg_names=HEX)
    assert sch.n_phases == 4 and sch.period == pytest.approx(1.0)
    np.testing.assert_allclose(sch.duty_factors(), 0.6, atol=1e-12)
    assert sch.phase_index(0.45) == 1 and sch.phase_index(1.45) == 1
    np.testing.assert_array_equal(sch.stance_at(0.2), [1, 0, 1, 0, 1, 0])
    # equal consecutive sets merge into one maximal phase
    merged = ContactSchedule.from_sets([(HEX, 0.2), (HEX, 0.3), (("RF", "RH", "LM"), 0.5)], leg_names=HEX)
    assert merged.boundaries == (0.0, 0.5, 1.0)
    prog = make_program(HEX, sch, hex_params(cycle_time=1.0))
    assert_footholds_fixed(prog)
    assert_swing_ends_at_rest(prog)
    # legs default to the order of first appearance
    assert ContactSchedule.from_sets(sets).leg_names == ("RF", "RH", "LM", "RM", "LF", "LH")


# --- footholds, swing profiles, derivatives -------------------------------------------------

def assert_footholds_fixed(prog):
    t = np.linspace(-0.3, prog.duration + 0.3, 9001)
    pos, vel, acc, stance = prog.foot_motion(t)
    assert np.all(vel[stance] == 0.0) and np.all(acc[stance] == 0.0)
    for fh in prog.footholds:
        j = prog.leg_names.index(fh.leg)
        inside = (t >= fh.t_start + 1e-9) & (t < fh.t_end - 1e-9)
        assert np.all(stance[inside, j])
        np.testing.assert_allclose(pos[inside, j], np.broadcast_to(fh.position, (inside.sum(), 3)),
                                   rtol=0, atol=1e-14)
        assert abs(np.dot(fh.position, prog.up)) < 1e-14  # on the ground plane


def assert_swing_ends_at_rest(prog):
    for j, a, e in all_events(prog):
        for t in (a, e):
            _, vel, acc, _ = prog.foot_motion(np.array([t - 1e-13, t, t + 1e-13]))
            assert np.abs(vel[:, j]).max() < 1e-9 and np.abs(acc[:, j]).max() < 1e-8


@pytest.mark.parametrize("name", ["tripod", "ripple", "wave"])
def test_footholds_fixed_while_standing(name):
    prog = make_program(HEX, name, hex_params())
    assert_footholds_fixed(prog)
    # every stance interval in [0, duration] is covered by a foothold record
    n_stance = sum(1 for _, _, s in prog.schedule.leg_runs("RF") if s)
    assert sum(1 for f in prog.footholds if f.leg == "RF") >= n_stance * prog.n_cycles


def test_footholds_symmetric_about_nominal_and_one_stride_apart():
    prog = make_program(HEX, "tripod", hex_params())
    T, L, v = prog.cycle_time, prog.stride, prog.speed
    assert L == pytest.approx(0.12)
    nominal = prog.nominal_feet_body
    np.testing.assert_allclose(nominal[:, 2], -prog.body_height)
    assert prog.body_height == pytest.approx(0.12)
    for leg in HEX:
        j = HEX.index(leg)
        fhs = [f for f in prog.footholds if f.leg == leg]
        for f in fhs:
            rel = [f.position - prog.body_motion(t)[0] for t in (f.t_start, f.t_end)]
            np.testing.assert_allclose(0.5 * (rel[0] + rel[1]), nominal[j], atol=1e-14)
            np.testing.assert_allclose(rel[0] - rel[1], [v * T / 2, 0, 0], atol=1e-14)  # beta T v
        for f0, f1 in zip(fhs, fhs[1:]):
            np.testing.assert_allclose(f1.position - f0.position, [L, 0, 0], atol=1e-14)


def test_swing_continuity_rest_and_height():
    prog = make_program(HEX, "wave", hex_params())
    up, h = prog.up, prog.step_height
    eps = 1e-7
    for j, a, e in all_events(prog):
        D = e - a
        scale = (h + prog.stride) / D**2  # [m/s^2]
        for t in (a, e):
            p, v, acc, _ = prog.foot_motion(np.array([t - eps, t, t + eps]))
            # one-sided limits equal the value: a jump in p, v or a would be O(1), here they are
            # O(eps^3), O(eps^2), O(eps) as for a C2 junction with a jerk step
            np.testing.assert_allclose(p[0, j], p[1, j], atol=1e-15)
            np.testing.assert_allclose(p[2, j], p[1, j], atol=1e-15)
            assert np.abs(v[:, j]).max() < 200 * (eps / D) ** 2 * scale * D
            assert np.abs(acc[:, j]).max() < 400 * (eps / D) * scale
            assert np.abs(v[1, j]).max() == 0.0 and np.abs(acc[1, j]).max() == 0.0
        # one-sided finite differences of position from inside the swing vanish at both ends
        # (a typical swing speed is L / D = 0.6 m/s, a typical acceleration 10 L / D^2 = 30 m/s^2)
        d = 1e-5
        for t, sgn in ((a, 1.0), (e, -1.0)):
            p = prog.foot_motion(t + sgn * np.array([0.0, d, 2 * d]))[0][:, j]
            assert np.abs(p[1] - p[0]).max() / d < 1e-6
            assert np.abs(p[2] - 2 * p[1] + p[0]).max() / d**2 < 0.1
        # peak height above the foothold plane at mid-swing is exactly the step height
        p = prog.foot_motion(0.5 * (a + e))[0][j]
        assert abs(np.dot(p, up) - h) < 1e-9
        ts = np.linspace(a, e, 2001)
        heights = prog.foot_motion(ts)[0][:, j] @ up
        assert heights.max() <= h + 1e-12 and heights.min() >= -1e-15


def test_velocity_and_acceleration_are_derivatives():
    prog = make_program(HEX, "ripple", hex_params(speed=0.15, step_height=0.06))
    t = np.linspace(-0.2, prog.duration + 0.2, 3001)
    dt = 1e-5
    p0, v0, a0, _ = prog.foot_motion(t)
    pp, vp, _, _ = prog.foot_motion(t + dt)
    pm, vm, _, _ = prog.foot_motion(t - dt)
    # truncation error O(dt^2) inside swings; O(dt) for the acceleration at a lift-off or
    # touch-down, where the jerk jumps (|jerk| <= 384 h / D^3 + 60 L / D^3 with D = 0.4 s)
    D, h, L = 0.4, prog.step_height, prog.stride
    jerk = (384 * h + 60 * L) / D**3
    np.testing.assert_allclose((pp - pm) / (2 * dt), v0, rtol=0, atol=1e-8)
    np.testing.assert_allclose((vp - vm) / (2 * dt), a0, rtol=0, atol=jerk * dt)
    np.testing.assert_allclose((pp - 2 * p0 + pm) / dt**2, a0, rtol=0, atol=jerk * dt + 1e-5)
    local = np.mod(t, prog.cycle_time)
    far = np.min(np.abs(local[:, None] - np.array(prog.schedule.boundaries)), axis=1) > 3 * dt
    np.testing.assert_allclose(((vp - vm) / (2 * dt))[far], a0[far], rtol=0, atol=1e-6)
    bp, bv, ba = prog.body_motion(t)
    np.testing.assert_allclose(bv, np.broadcast_to([0.15, 0, 0], bv.shape))
    np.testing.assert_allclose(bp[:, 2], prog.body_height)


def test_profiles():
    tau = np.linspace(0, 1, 1001)
    s, ds, dds = min_jerk(tau)
    b, db, ddb = bump(tau)
    assert s[0] == 0 and s[-1] == 1 and b.max() == 1.0 and b[500] == 1.0
    for arr in (ds, dds, b, db, ddb):
        assert arr[0] == 0 and abs(arr[-1]) < 1e-12
    h = 1e-6
    for f in (min_jerk, bump):
        v0, d0, dd0 = f(tau)
        np.testing.assert_allclose((f(tau + h)[0] - f(tau - h)[0]) / (2 * h), d0, atol=1e-7)
        np.testing.assert_allclose((f(tau + h)[1] - f(tau - h)[1]) / (2 * h), dd0, atol=1e-6)


# --- periodicity, frames ------------------------------------------------------------------

@pytest.mark.parametrize("name", ["tripod", "ripple", "wave"])
def test_periodic_shift_by_stride(name):
    prog = make_program(HEX, name, hex_params(n_cycles=3))
    T, S = prog.cycle_time, prog.stride_vector
    np.testing.assert_allclose(S, [0.12, 0, 0])
    rng = np.random.default_rng(0)
    t = rng.uniform(-T, 3 * T, 2000)
    p0, v0, a0, s0 = prog.foot_motion(t)
    for k in (1, 2):
        p1, v1, a1, s1 = prog.foot_motion(t + k * T)
        np.testing.assert_allclose(p1, p0 + k * S, atol=1e-12)
        np.testing.assert_allclose(v1, v0, atol=1e-10)
        np.testing.assert_allclose(a1, a0, atol=1e-8)
        assert np.array_equal(s1, s0)
    # end state = start state shifted by n_cycles strides
    pe, ve, ae, se = prog.foot_motion(prog.duration)
    ps, vs, as_, ss = prog.foot_motion(0.0)
    np.testing.assert_allclose(pe, ps + prog.n_cycles * S, atol=1e-12)
    np.testing.assert_allclose(ve, vs, atol=1e-10)
    assert np.array_equal(se, ss)


def test_leg_mid_swing_at_start_is_on_its_periodic_profile():
    table = PhaseTable(HEX, 0.75, (0.9, 0.15, 0.4, 0.65, 0.4, 0.9))  # RF swings over the cycle start
    prog = make_program(HEX, table, hex_params())
    _, vel, _, stance = prog.foot_motion(0.0)
    assert not stance[0] and np.linalg.norm(vel[0]) > 0
    eps = 1e-7
    p = prog.foot_motion(np.array([-eps, 0.0, eps]))[0][:, 0]
    np.testing.assert_allclose(p[2] - p[1], p[1] - p[0], atol=1e-12)


def test_y_up_program_is_the_z_up_one_rotated():
    Q = rot_x(-np.pi / 2)  # Z-up frame -> Y-up frame (x forward, y up, z right)
    np.testing.assert_allclose(Q @ [0, 0, 1], [0, 1, 0], atol=1e-15)
    pz = make_program(HEX, "tripod", hex_params())
    py = make_program(HEX, "tripod", hex_params(nominal_feet=HEX_FEET @ Q.T, up=(0, 1, 0)))
    assert py.table.offsets == pz.table.offsets
    np.testing.assert_allclose(py.up, [0, 1, 0])
    t = np.linspace(-0.5, pz.duration, 1501)
    for az, ay in zip(pz.foot_motion(t)[:3], py.foot_motion(t)[:3]):
        np.testing.assert_allclose(ay, az @ Q.T, atol=1e-13)
    for bz, by in zip(pz.body_motion(t), py.body_motion(t)):
        np.testing.assert_allclose(by, bz @ Q.T, atol=1e-13)
    assert py.max_foot_excursion() == pytest.approx(pz.max_foot_excursion(), rel=1e-12)


def test_up_from_machine_gravity():
    from gaitopt.machine import cartesian_hexapod

    m = cartesian_hexapod(up="y")
    Q = rot_x(-np.pi / 2)
    prog = make_program(m, "wave", hex_params(nominal_feet=HEX_FEET @ Q.T))
    np.testing.assert_allclose(prog.up, [0, 1, 0])
    assert prog.leg_names == m.leg_names
    pos = prog.foot_motion(np.linspace(0, 1, 11))[0]
    assert np.all(pos[..., 1] >= -1e-15) and np.all(np.abs(pos[..., 2]) > 0.1)


# --- node grid, excursion -----------------------------------------------------------------

def test_node_times_grid():
    prog = make_program(HEX, "wave", hex_params(n_cycles=2))
    grid = prog.node_times(3)
    times, phase, stance = grid
    P = prog.schedule.n_phases
    assert len(times) == 2 * P * 3 + 1 and grid.n_intervals == 2 * P * 3
    assert times[0] == 0.0 and times[-1] == pytest.approx(prog.duration, abs=1e-15)
    assert np.all(np.diff(times) > 0)
    for c in range(2):
        for b in prog.schedule.boundaries[:-1]:
            assert np.min(np.abs(times - (b + c * prog.cycle_time))) < 1e-15
    mid = 0.5 * (times[1:] + times[:-1])
    assert np.array_equal(stance, prog.stance_at(mid))
    assert np.array_equal(phase, prog.schedule.phase_index(mid))
    assert np.array_equal(grid.cycle, np.repeat([0, 1], P * 3))
    assert len(prog.node_times(1, n_cycles=1).times) == P + 1
    for bad in (0, -2, 1.5, True, "3"):
        with pytest.raises(GaitError, match="solver.nodes_per_phase") as e:
            prog.node_times(bad)
        assert e.value.key == "solver.nodes_per_phase"


@pytest.mark.parametrize("speed", [0.2, -0.15])
def test_max_foot_excursion_matches_dense_sampling(speed):
    for name in ("tripod", "wave"):
        prog = make_program(HEX, name, hex_params(speed=speed, step_height=0.05))
        rel = prog.feet_in_body(np.linspace(0, prog.cycle_time, 20001))[0] - prog.nominal_feet_body
        sampled = np.linalg.norm(rel, axis=-1).max()
        exact = prog.max_foot_excursion()
        assert sampled <= exact + 1e-12 and exact - sampled < 1e-7
        assert exact >= abs(prog.speed) * prog.cycle_time * prog.table.duty_factor / 2 - 1e-12
    still = make_program(HEX, "tripod", hex_params(speed=0.0, step_height=0.03))
    assert still.max_foot_excursion() == pytest.approx(0.03, abs=1e-12)


def test_marching_on_the_spot_and_step_length_input():
    prog = make_program(HEX, "tripod", hex_params(speed=None, step_length=0.0))
    assert prog.speed == 0.0 and prog.stride == 0.0
    pos = prog.foot_motion(np.linspace(0, 2, 401))[0]
    np.testing.assert_allclose(pos[..., :2], np.broadcast_to(prog.nominal_feet_body[:, :2], pos[..., :2].shape),
                               atol=1e-15)
    p = hex_params(speed=None, step_length=0.3, cycle_time=1.5)
    assert p.speed == pytest.approx(0.2) and p.stride == 0.3
    assert hex_params(speed=0.2, step_length=0.24).speed == 0.2


def test_leg_held_up_and_leg_always_down():
    sets = [(("RF", "RM", "RH", "LF", "LM"), 0.5), (("RF", "RM", "RH", "LH"), 0.5)]
    sch = ContactSchedule.from_sets(sets, leg_names=HEX)  # LF, LM swing half, LH half; RF.. always down
    with pytest.raises(GaitError, match="RF.*whole cycle") as e:
        make_program(HEX, sch, hex_params(cycle_time=1.0))
    assert e.value.key == "gait.phases"
    prog = make_program(HEX, sch, hex_params(cycle_time=1.0, speed=0.0))
    assert_footholds_fixed(prog)
    air = ContactSchedule.from_sets([(("RH", "LF", "LM"), 0.4), (("RF", "RM", "LM"), 0.4),
                                     (("RF", "RM", "RH", "LF"), 0.2)], leg_names=HEX)  # LH never stands
    prog = make_program(HEX, air, hex_params(cycle_time=1.0, speed=-0.1))
    assert_footholds_fixed(prog)
    t = np.linspace(0, 2, 101)
    pos, vel, acc, stance = prog.foot_motion(t)
    assert not stance[:, 5].any()
    np.testing.assert_allclose(pos[:, 5] - prog.body_motion(t)[0], np.broadcast_to(
        prog.nominal_feet_body[5] + prog.step_height * prog.up, (len(t), 3)), atol=1e-14)
    np.testing.assert_allclose(vel[:, 5], np.broadcast_to([-0.1, 0, 0], (len(t), 3)))
    assert prog.max_foot_excursion() >= prog.step_height


# --- hypothesis ----------------------------------------------------------------------------

@settings(max_examples=60, deadline=None)
@given(beta=st.floats(0.05, 0.95), offsets=st.lists(st.floats(0, 1, exclude_max=True), min_size=6, max_size=6),
       T=st.floats(0.3, 3.0), v=st.floats(-0.3, 0.3))
def test_random_tables(beta, offsets, T, v):
    """Any table plans, flight phases and phases of one or two legs included."""
    table = PhaseTable(HEX, beta, offsets)
    sch = ContactSchedule.from_table(table, T)
    # the schedule's stance counts are the table's, sampled at the middle of each phase
    mids = 0.5 * (np.asarray(sch.boundaries[:-1]) + np.asarray(sch.boundaries[1:])) / T
    np.testing.assert_array_equal(sch.stance_counts(), table.in_stance(mids).sum(axis=1))
    np.testing.assert_allclose(sch.duty_factors(), beta, atol=1e-9)
    prog = make_program(HEX, table, hex_params(cycle_time=T, speed=v))
    for j, a, e in all_events(prog):
        D = e - a
        _, vel, acc, stance = prog.foot_motion(np.array([a, e, a + 1e-9 * D, e - 1e-9 * D]))
        assert not stance[0, j] and stance[1, j] and not stance[2:, j].any()
        assert np.abs(vel[:2, j]).max() == 0.0 and np.abs(acc[:2, j]).max() == 0.0
        assert np.abs(vel[2:, j]).max() < 1e-15 and np.abs(acc[2:, j]).max() < 1e-6 * (1 + abs(v) * T) / D**2
        mid = prog.foot_motion(0.5 * (a + e))[0][j]
        assert abs(mid[2] - prog.step_height) < 1e-9
    t = np.linspace(0, T, 97)
    p0 = prog.foot_motion(t)[0]
    np.testing.assert_allclose(prog.foot_motion(t + T)[0], p0 + prog.stride_vector, atol=1e-11)


# --- errors -----------------------------------------------------------------------------------

def test_phases_with_fewer_than_three_legs_are_schedules():
    sets = [(("RF", "RM", "RH", "LF"), 0.3), (("RF", "LM"), 0.2), ((), 0.1), (("LH",), 0.1),
            (("RM", "LH", "LF", "LM"), 0.3)]
    sch = ContactSchedule.from_sets(sets, leg_names=HEX)
    np.testing.assert_array_equal(sch.stance_counts(), [4, 2, 0, 1, 4])
    np.testing.assert_allclose(sch.boundaries, [0, 0.3, 0.5, 0.6, 0.7, 1.0], atol=1e-15)
    assert not sch.stance_at(0.55).any() and sch.stance_at(0.65).tolist() == [0, 0, 0, 0, 0, 1]
    prog = make_program(HEX, sch, hex_params(cycle_time=1.0))
    assert_footholds_fixed(prog)
    table = PhaseTable(HEX, 0.6, (0.1, 0.2, 0.6, 0.15, 0.6, 0.0))  # RF and RM swing together with LF
    sch = ContactSchedule.from_table(table, 2.0)
    k = sch.phase_index(0.45)
    assert sch.phases[k].stance.tolist() == [0, 0, 1, 0, 1, 0]  # only RH and LM down at t = 0.45 s


def test_a_cycle_entirely_in_flight_is_refused():
    with pytest.raises(GaitError, match="no leg stands in any phase.*falls under gravity") as e:
        ContactSchedule.from_sets([((), 0.4), ((), 0.6)], leg_names=HEX)
    assert e.value.key == "gait.phases"


@pytest.mark.parametrize("call,key,match", [
    (lambda: pattern("canter", HEX), "gait.pattern", "known gaits: tripod, ripple, tetrapod, wave, crawl, "
     "fast_tripod, trot, pace, bound, pronk, gallop, transverse_gallop, rotary_gallop"),
    (lambda: pattern("gallop", HEX), "gait.pattern", "needs 4 legs"),
    (lambda: pattern("fast_tripod", QUAD), "gait.pattern", "needs 6 legs"),
    (lambda: pattern("trot", QUAD, 1.0), "gait.duty_factor", r"\(0, 1\)"),
    (lambda: pattern("tripod", HEX, 1.0), "gait.duty_factor", r"\(0, 1\)"),
    (lambda: pattern("tripod", HEX, 0.4), "gait.duty_factor", ">= 0.5"),
    (lambda: pattern("ripple", HEX, 0.6), "gait.duty_factor", ">= 0.666667"),
    (lambda: pattern("wave", HEX, 0.0), "gait.duty_factor", r"\(0, 1\)"),
    (lambda: pattern("tripod", QUAD), "gait.pattern", "needs 6 legs"),
    (lambda: pattern("wave", HEX[:5]), "gait.pattern", "needs 6 legs"),
    (lambda: pattern("crawl", HEX), "gait.pattern", "needs 4 legs"),
    (lambda: pattern("tripod", ("a", "b", "c", "d", "e", "f")), "gait.layout", "pass layout or nominal_feet"),
    (lambda: pattern("tripod", HEX, layout={n: ("L", 0) for n in HEX}), "gait.layout", "both have the place"),
    (lambda: PhaseTable(HEX, 1.2, (0,) * 6), "gait.duty_factor", r"\(0, 1\)"),
    (lambda: PhaseTable(HEX, 0.5, (0,) * 5), "gait.offsets", "5 phase offsets for 6 legs"),
    (lambda: PhaseTable(("RF", "RF", "RH", "LF"), 0.8, (0,) * 4), "gait.legs", "repeat: RF"),
    (lambda: hex_params(cycle_time=0.0), "gait.cycle_time", "> 0"),
    (lambda: hex_params(cycle_time=-1.0), "gait.cycle_time", "> 0"),
    (lambda: hex_params(n_cycles=0), "gait.n_cycles", ">= 1"),
    (lambda: hex_params(n_cycles=1.5), "gait.n_cycles", ">= 1"),
    (lambda: hex_params(step_height=-0.01), "gait.step_height", ">= 0"),
    (lambda: hex_params(duty_factor=1.0), "gait.duty_factor", r"\(0, 1\)"),
    (lambda: hex_params(speed=None), "gait.speed", "speed or the step length"),
    (lambda: hex_params(speed=0.1, step_length=0.2), "gait.step_length", "does not equal"),
    (lambda: hex_params(nominal_feet=HEX_FEET[:, :2]), "gait.nominal_feet", r"\(N, 3\)"),
    (lambda: hex_params(forward=(1, 0, 1), up=(0, 0, 1)), "gait.forward", "perpendicular"),
    (lambda: hex_params(body_height=-0.1), "gait.body_height", "> 0"),
    (lambda: make_program(HEX, "tripod", hex_params(nominal_feet=HEX_FEET[:4])), "gait.nominal_feet", r"\(6, 3\)"),
    (lambda: make_program(HEX, "tripod", hex_params(nominal_feet=-HEX_FEET)), "gait.body_height", "not below"),
    (lambda: make_program(HEX, pattern("tripod", HEX), hex_params(duty_factor=0.6)), "gait.duty_factor", "differs"),
    (lambda: make_program(HEX, ContactSchedule.from_table(pattern("tripod", HEX), 2.0), hex_params()), "gait.cycle_time", "lasts 2 s"),
    (lambda: make_program(("RF", "RM", "RH", "LF", "LM", "XX"), pattern("tripod", HEX), hex_params()),
     "gait.legs", "missing XX, unknown LH"),
    (lambda: ContactSchedule.from_sets([(("RF", "ZZ", "RH"), 1.0)], leg_names=HEX), "gait.phases", "unknown legs ZZ"),
    (lambda: ContactSchedule.from_sets([(HEX, 0.0)]), "gait.phases", "> 0 s"),
    (lambda: ContactSchedule.from_sets([]), "gait.phases", "no stance sets"),
    (lambda: layout_from_feet(HEX, HEX_FEET * [1, 0, 1]), "gait.nominal_feet", "mid-plane"),
    (lambda: layout_from_feet(HEX, HEX_FEET * [0, 1, 1]), "gait.nominal_feet", "level along forward"),
])
def test_errors_name_the_key(call, key, match):
    with pytest.raises(GaitError, match=match) as e:
        call()
    assert e.value.key == key
    assert f"key '{key}'" in str(e.value)


def test_duty_factor_in_parameters_selects_the_pattern_duty_factor():
    prog = make_program(HEX, "tripod", hex_params(duty_factor=0.6, cycle_time=1.0))
    np.testing.assert_allclose(prog.schedule.duty_factors(), 0.6, atol=1e-12)
    sch = ContactSchedule.from_sets([(("RF", "RH", "LM"), 0.5), (("RM", "LF", "LH"), 0.5)], leg_names=HEX)
    with pytest.raises(GaitError, match="does not match the schedule's") as e:
        make_program(HEX, sch, hex_params(cycle_time=1.0, duty_factor=0.6))
    assert e.value.key == "gait.duty_factor"


def test_program_from_pattern_classmethod():
    from gaitopt.machine import hexapod

    m = hexapod()
    prog = GaitProgram.from_pattern(m, "tripod", hex_params())
    assert prog.leg_names == m.leg_names and prog.n_legs == 6
    np.testing.assert_allclose(prog.up, [0, 0, 1])
    assert prog.duration == pytest.approx(2.4)


# --- dynamic gaits ---------------------------------------------------------------------------

def _phase_summary(sch):
    """(stance sets as tuples of names, durations as fractions of the period) over one cycle."""
    sets = [tuple(n for n, on in zip(sch.leg_names, ph.stance) if on) for ph in sch.phases]
    return sets, np.diff(sch.boundaries) / sch.period


@pytest.mark.parametrize("name,beta,offsets,counts", [
    ("trot", None, {"LF": 0, "RH": 0, "RF": 0.5, "LH": 0.5}, {2}),
    ("trot", 0.4, {"LF": 0, "RH": 0, "RF": 0.5, "LH": 0.5}, {2, 0}),
    ("trot", 0.6, {"LF": 0, "RH": 0, "RF": 0.5, "LH": 0.5}, {2, 4}),
    ("pace", None, {"LF": 0, "LH": 0, "RF": 0.5, "RH": 0.5}, {2}),
    ("bound", None, {"LF": 0, "RF": 0, "LH": 0.5, "RH": 0.5}, {2, 0}),
    ("pronk", None, {"LF": 0, "RF": 0, "LH": 0, "RH": 0}, {4, 0}),
    ("gallop", None, {"LH": 0, "RH": 0.1, "LF": 0.4, "RF": 0.5}, {0, 1, 2}),
    ("transverse_gallop", 0.5, {"LH": 0, "RH": 0.1, "LF": 0.4, "RF": 0.5}, {1, 2, 3}),
    ("rotary_gallop", None, {"LH": 0, "RH": 0.1, "RF": 0.4, "LF": 0.5}, {0, 1, 2}),
])
def test_quadruped_dynamic_gaits(name, beta, offsets, counts):
    table = pattern(name, QUAD, beta)
    want = {"trot": 0.5, "pace": 0.5, "bound": 0.4, "pronk": 0.4, "gallop": 0.3, "transverse_gallop": 0.3,
            "rotary_gallop": 0.3}[name] if beta is None else beta
    assert table.duty_factor == pytest.approx(want, abs=1e-15)
    assert dict(zip(QUAD, table.offsets)) == pytest.approx(offsets, abs=1e-15)
    sch = ContactSchedule.from_table(table, 0.5)
    np.testing.assert_allclose(sch.duty_factors(), want, atol=1e-12)
    assert set(sch.stance_counts().tolist()) == counts
    # sampled: the stance of each leg is the interval [offset + 1 - beta, offset + 1) of the cycle
    ph = (np.arange(10000) + 0.5) / 10000
    S = sch.stance_at(ph * 0.5)
    for j, leg in enumerate(QUAD):
        np.testing.assert_array_equal(S[:, j], (ph - offsets[leg]) % 1.0 >= 1.0 - want)
    prog = make_program(QUAD, table, quad_params(cycle_time=0.5, speed=0.5))
    assert_footholds_fixed(prog)


def test_trot_two_diagonal_pairs():
    sets, dur = _phase_summary(ContactSchedule.from_table(pattern("trot", QUAD), 0.4))
    assert sets == [("RF", "LH"), ("RH", "LF")] and dur.tolist() == [0.5, 0.5]


def test_gallop_one_flight_and_footfall_order():
    for name, order in (("transverse_gallop", ["LH", "RH", "LF", "RF"]), ("rotary_gallop", ["LH", "RH", "RF", "LF"])):
        sch = ContactSchedule.from_table(pattern(name, QUAD), 1.0)
        sets, dur = _phase_summary(sch)
        assert sets.count(()) == 1 and dur[sets.index(())] == pytest.approx(0.2, abs=1e-12)
        touchdowns = {leg: next(a + 0 for a, e, s in sch.leg_runs(leg) if s) % 1.0 for leg in QUAD}
        lift = {leg: liftoff_times(sch, leg)[0] for leg in QUAD}
        assert sorted(QUAD, key=lambda leg: lift[leg]) == order
        assert sorted(QUAD, key=lambda leg: (touchdowns[leg] - touchdowns["LH"]) % 1.0) == order


@pytest.mark.parametrize("beta", [0.3, 0.4, 0.45])
def test_fast_tripod_has_flight(beta):
    table = pattern("fast_tripod", HEX, beta)
    sch = ContactSchedule.from_table(table, 0.6)
    sets, dur = _phase_summary(sch)
    tripods = {("RF", "RH", "LM"), ("RM", "LF", "LH")}
    assert {s for s in sets if s} == tripods and sets.count(()) == 2
    np.testing.assert_allclose(sorted(dur), sorted([0.5 - beta, 0.5 - beta, beta, beta]), atol=1e-12)
    np.testing.assert_allclose(sch.duty_factors(), beta, atol=1e-12)
    assert_footholds_fixed(make_program(HEX, table, hex_params(cycle_time=0.6, speed=0.3)))
    with pytest.raises(GaitError, match=">= 0.5"):
        pattern("tripod", HEX, beta)  # the walking tripod keeps three legs down


# --- ballistic body motion in flight ------------------------------------------------------------

@pytest.mark.parametrize("name,legs,beta,T,n_flights", [
    ("pronk", QUAD, 0.4, 0.5, 1), ("bound", QUAD, 0.3, 0.4, 2), ("trot", QUAD, 0.35, 0.4, 2),
    ("gallop", QUAD, None, 0.6, 1), ("fast_tripod", HEX, 0.4, 0.6, 2)])
def test_body_is_ballistic_in_flight(name, legs, beta, T, n_flights):
    params = (quad_params if legs == QUAD else hex_params)(cycle_time=T, speed=0.5, n_cycles=2, gravity=9.5)
    prog = make_program(legs, pattern(name, legs, beta), params)
    sch, g, up = prog.schedule, 9.5, prog.up
    flights = prog.flight_phases
    assert len(flights) == n_flights
    for a, e in flights:
        tau = e - a
        s = np.linspace(0, tau, 41)[1:-1]
        for c in range(-1, 3):
            t = a + c * T + s
            assert not prog.stance_at(t).any()
            pos, vel, acc = prog.body_motion(t)
            np.testing.assert_allclose(acc, np.broadcast_to(-g * up, acc.shape), rtol=0, atol=1e-9)
            # the exact parabola through the lift-off point with the lift-off velocity
            p0, v0, _ = prog.body_motion(np.array(a + c * T))
            np.testing.assert_allclose(pos, p0 + np.outer(s, v0) - 0.5 * g * np.outer(s ** 2, up), atol=1e-12)
            np.testing.assert_allclose(vel @ prog.forward, 0.5, rtol=1e-12)
        # lift-off and touch-down at the nominal height, apex g tau^2 / 8 above it
        z = prog.body_motion(np.array([a, e, a + tau / 2]))[0] @ up - prog.body_height
        np.testing.assert_allclose(z, [0, 0, g * tau ** 2 / 8], atol=1e-12)
    # continuous position, velocity and acceleration everywhere (checked across every phase boundary)
    for tb in np.asarray(sch.boundaries[:-1]):
        p, v, acc = prog.body_motion(np.array([tb - 1e-7, tb + 1e-7]))
        assert np.abs(p[1] - p[0]).max() < 1e-6 and np.abs(v[1] - v[0]).max() < 1e-5
        assert np.abs(acc[1] - acc[0]).max() < 1e-4
    # periodic, and without horizontal change; feet on fixed footholds
    t = np.linspace(0, T, 101)
    np.testing.assert_allclose(prog.body_motion(t + T)[0], prog.body_motion(t)[0] + prog.stride_vector, atol=1e-12)
    assert_footholds_fixed(prog)
    # the velocity is the derivative of the position
    h = 1e-6
    np.testing.assert_allclose((prog.body_motion(t + h)[0] - prog.body_motion(t - h)[0]) / (2 * h),
                               prog.body_motion(t)[1], atol=1e-6)


def test_no_flight_keeps_the_body_level():
    prog = make_program(QUAD, "trot", quad_params(cycle_time=0.5, speed=0.4))
    assert prog.flight_phases == ()
    t = np.linspace(-1, 2, 301)
    pos, vel, acc = prog.body_motion(t)
    np.testing.assert_array_equal(pos @ prog.up, np.full(t.size, prog.body_height))
    np.testing.assert_array_equal(acc, 0.0)


def test_gravity_of_the_machine_sets_the_arc():
    from gaitopt.machine import hexapod

    m = hexapod().with_gravity((0.0, 0.0, -3.7))
    prog = make_program(m, "fast_tripod", hex_params(cycle_time=0.6, speed=0.3))
    assert prog.params.gravity == pytest.approx(3.7)
    a, e = prog.flight_phases[0]
    np.testing.assert_allclose(prog.body_motion(np.array(0.5 * (a + e)))[2], [0, 0, -3.7], atol=1e-12)
    with pytest.raises(GaitError, match="gravity must be > 0") as err:
        hex_params(gravity=0.0)
    assert err.value.key == "gait.gravity"
