"""The kinds of the gait layer as objects: terrain kinds (gaitopt.gait.terrain), body-motion kinds
(gaitopt.gait.motion, gaitopt.gait.turning.ArcMotion), pattern records (gaitopt.gait.phases), and the one
roll-pitch-yaw integration and state layout shared by the optimiser and the results
(gaitopt.mechanics.attitude, gaitopt.mechanics.state)."""
from __future__ import annotations

import dataclasses

import casadi as ca
import numpy as np
import pytest

from gaitopt.conventions import rpy_rates_matrix, rpy_to_matrix
from gaitopt.errors import GaitError
from gaitopt.gait import GaitParameters, Segment, make_program, make_sequence
from gaitopt.gait.motion import Ramped, Straight
from gaitopt.gait.phases import PATTERN_BY_NAME, PATTERN_TABLE, PATTERNS, WALKS
from gaitopt.gait.terrain import (
    KINDS,
    TERRAIN_KINDS,
    Flat,
    GroundBox,
    GroundGrid,
    GroundPlane,
    HeightMap,
    Slope,
    Step,
    Terrain,
    terrain_from_table,
)
from gaitopt.gait.turning import ArcMotion
from gaitopt.mechanics.attitude import integrate_rpy, rpy_rate_inverse
from gaitopt.mechanics.kinematics import split_state
from gaitopt.mechanics.state import State, state_size, state_slices, state_vector

HEX = ("RF", "RM", "RH", "LF", "LM", "LH")
HEX_FEET = np.array([(0.25, -0.20, -0.12), (0.0, -0.26, -0.12), (-0.25, -0.20, -0.12),
                     (0.25, 0.20, -0.12), (0.0, 0.26, -0.12), (-0.25, 0.20, -0.12)])
TABLES = {"flat": {"type": "flat"}, "step": {"type": "step", "edge": 0.3, "rise": 0.05},
          "slope": {"type": "slope", "angle": 0.2, "direction": [1, 1, 0]},
          "heightmap": {"type": "heightmap", "origin": [-1, -1], "spacing": [0.5, 0.5],
                        "heights": [[0.0, 0.01, 0.0], [0.02, 0.0, 0.01], [0.0, 0.0, 0.03]]}}


def params(**kw):
    base = {"cycle_time": 1.2, "step_height": 0.04, "nominal_feet": HEX_FEET, "speed": 0.1, "n_cycles": 2}
    base.update(kw)
    return GaitParameters(**base)


# --- terrain kinds ------------------------------------------------------------------------------

@pytest.mark.parametrize("kind", TERRAIN_KINDS)
def test_one_class_per_terrain_kind(kind):
    t = terrain_from_table(TABLES[kind])
    assert type(t) is KINDS[kind] and isinstance(t, Terrain) and t.kind == kind
    assert t.to_dict()["type"] == kind and terrain_from_table(t.to_dict()) == t
    assert t.plain == (kind == "flat")
    assert (t.plane_angle is not None) == (kind in ("flat", "slope"))
    assert {type(s) for s in t.solids()} <= {GroundPlane, GroundBox, GroundGrid}


def test_kind_names_and_classes():
    assert TERRAIN_KINDS == ("flat", "step", "slope", "heightmap")
    assert [KINDS[k] for k in TERRAIN_KINDS] == [Flat, Step, Slope, HeightMap]
    assert terrain_from_table(None) == Flat()
    with pytest.raises(GaitError, match="interface of the kinds"):
        Terrain()
    assert Step(direction=(0, 2, 0), edge=0.1, rise=0.02).direction == (0.0, 1.0, 0.0)


@pytest.mark.parametrize("kind", TERRAIN_KINDS)
def test_body_lift_is_the_mean_height_and_its_rates(kind):
    """Every kind's body lift against finite differences of the mean height under moving points; the flat
    kind's zeros are the generic formula's."""
    t = terrain_from_table(TABLES[kind])
    rng = np.random.default_rng(4)
    p0, v = rng.uniform(-0.6, 0.6, (6, 3)), rng.uniform(-0.2, 0.2, (6, 3))
    times = np.array([0.0, 0.3])
    pts = p0 + times[:, None, None] * v
    o, do, ddo = t.body_lift(pts, np.broadcast_to(v, pts.shape), np.zeros(pts.shape))
    assert o.shape == do.shape == ddo.shape == (2,)
    np.testing.assert_allclose(o, t.height(pts).mean(axis=-1), atol=1e-15)
    eps = 1e-7
    fd = (t.height(pts + eps * v).mean(axis=-1) - t.height(pts - eps * v).mean(axis=-1)) / (2 * eps)
    if kind != "step":  # (a point crossing the edge jumps)
        np.testing.assert_allclose(do, fd, atol=1e-7)
    generic = Terrain.body_lift(t, pts, np.broadcast_to(v, pts.shape), np.zeros(pts.shape))
    for a, b in zip(generic, (o, do, ddo)):
        np.testing.assert_allclose(a, b, atol=1e-15)


def test_cycle_rise_of_each_kind():
    F = [(0, np.array([0.1, 0.2, 0.0])), (1, np.array([-0.3, -0.1, 0.0]))]
    G = [(j, f + np.array([0.1, 0.0, 0.0])) for j, f in F]
    assert Flat().cycle_rise(("a", "b"), F, G) == 0.0
    up_slope = terrain_from_table({"type": "slope", "angle": 0.1})
    assert up_slope.cycle_rise(("a", "b"), F, G) == pytest.approx(0.1 * np.tan(0.1), rel=1e-12)
    with pytest.raises(GaitError, match="does not repeat"):
        terrain_from_table({"type": "step", "edge": 0.15, "rise": 0.05}).cycle_rise(("a", "b"), F, G)


def test_solids_of_a_step():
    lo, hi = terrain_from_table({"type": "step", "edge": 0.3, "rise": 0.05}).solids()
    assert isinstance(lo, GroundPlane) and lo.height == 0.0 and isinstance(hi, GroundBox)
    assert hi.centre[2] == pytest.approx(0.025) and hi.centre[0] == pytest.approx(0.3 + Step.BOX_HALF_EXTENT)
    assert len(terrain_from_table({"type": "step", "edge": 0.3, "rise": 0.0}).solids()) == 1


# --- body-motion kinds -----------------------------------------------------------------------------

def test_each_program_has_its_motion_kind():
    assert type(make_program(HEX, "tripod", params()).motion) is Straight
    assert type(make_program(HEX, "tripod", params(yaw_rate=0.2)).motion) is ArcMotion
    ramp = make_program(HEX, "tripod", params(n_cycles=3, start="rest", stop="rest")).motion
    assert type(ramp) is Ramped and not ramp.periodic and type(ramp.layout) is Straight
    seq = make_sequence(HEX, [Segment("ripple", 0.04, 2), Segment("tripod", 0.07, 2)],
                        params(start="free", stop="free"))
    assert type(seq.motion) is Ramped and seq.motion.profile is seq.sequence


@pytest.mark.parametrize("kw", [{}, {"yaw_rate": 0.3}, {"speed": 0.0, "yaw_rate": -0.25},
                                {"n_cycles": 3, "start": "rest", "stop": "rest"}])
def test_motion_of_body_points(kw):
    """``points`` of one point is that of an array of points; the origin's is ``offset``; velocities and
    accelerations are the derivatives of the positions (central differences)."""
    mo = make_program(HEX, "tripod", params(**kw)).motion
    t = np.linspace(-0.4, 3.0, 9)
    n = HEX_FEET + np.array([0, 0, 0.12])
    many = mo.points(t, n)
    one = mo.points(t, n[2])
    for a, b in zip(many, one):
        np.testing.assert_allclose(a[:, 2], b, atol=1e-15)
    for a, b in zip(mo.points(t, np.zeros(3)), mo.offset(t)):
        np.testing.assert_allclose(a, b, atol=1e-15)
    eps = 1e-6
    for k in (0, 1):
        fd = (mo.points(t + eps, n)[k] - mo.points(t - eps, n)[k]) / (2 * eps)
        np.testing.assert_allclose(many[k + 1], fd, atol=1e-7)


@pytest.mark.parametrize("kw", [{}, {"yaw_rate": 0.3}])
def test_periodic_motion_layout(kw):
    """``transform`` by one cycle is ``cycle(1)``; ``rotate`` is its rotation; ``to_body`` of world vectors
    that move with the body is their cycle-0 value."""
    mo = make_program(HEX, "tripod", params(**kw)).motion
    x = np.array([[0.3, -0.2, 0.0], [0.1, 0.4, 0.05]])
    R, shift = mo.cycle(1)
    np.testing.assert_allclose(mo.transform(1, x), x @ R.T + shift, atol=1e-15)
    np.testing.assert_allclose(mo.rotate(1, x), x @ R.T, atol=1e-15)
    np.testing.assert_allclose(mo.transform(-1, mo.transform(1, x)), x, atol=1e-15)
    t = np.array([0.0, 0.7, 2.1])
    n = HEX_FEET[:2]
    pos, vel, acc = mo.points(t, n)
    origin = mo.offset(t)
    r = pos - origin[0][:, None, :]
    rel = mo.to_body(t, r, vel - origin[1][:, None, :], acc - origin[2][:, None, :])
    np.testing.assert_allclose(rel[0], np.broadcast_to(n, r.shape), atol=1e-15)
    np.testing.assert_allclose(rel[1], 0.0, atol=1e-15)
    np.testing.assert_allclose(rel[2], 0.0, atol=1e-15)


# --- pattern records --------------------------------------------------------------------------------

def test_one_record_per_pattern():
    assert PATTERNS == ("tripod", "ripple", "tetrapod", "wave", "crawl", "fast_tripod", "trot", "pace", "bound",
                        "pronk", "gallop", "transverse_gallop", "rotary_gallop")
    assert WALKS == ("tripod", "ripple", "wave", "crawl")
    assert PATTERN_BY_NAME["tetrapod"] is PATTERN_BY_NAME["ripple"]
    assert PATTERN_BY_NAME["gallop"].name == "transverse_gallop"
    for rec in PATTERN_TABLE:
        assert rec.name in rec.names and rec.min_duty_factor <= rec.duty_factor < 1
        places = rec.role_offsets(rec.duty_factor)
        assert len(places) == rec.n_legs and all(0 <= o < 1 for o in places.values())
    with pytest.raises(dataclasses.FrozenInstanceError):
        PATTERN_TABLE[0].duty_factor = 0.6


# --- attitude and state layout ---------------------------------------------------------------------

@pytest.mark.parametrize("jerk", [None, np.array([0.3, -0.2, 0.5])])
def test_attitude_integration_numeric_and_symbolic_agree(jerk):
    rng = np.random.default_rng(5)
    rpy, w, e = rng.uniform(-0.4, 0.4, 3), rng.uniform(-1, 1, 3), rng.uniform(-2, 2, 3)
    h = 0.17
    num = integrate_rpy(rpy, w, e, h, jerk=jerk)
    R, W, E, J, H = ca.SX.sym("r", 3), ca.SX.sym("w", 3), ca.SX.sym("e", 3), ca.SX.sym("j", 3), ca.SX.sym("h")
    f = ca.Function("f", [R, W, E, J, H], [integrate_rpy(R, W, E, H, jerk=None if jerk is None else J)])
    sym = np.asarray(f(rpy, w, e, np.zeros(3) if jerk is None else jerk, h)).reshape(-1)
    np.testing.assert_allclose(num, sym, atol=1e-15)
    np.testing.assert_array_equal(integrate_rpy(rpy, w, e, 0.0, jerk=jerk), rpy)
    np.testing.assert_allclose(rpy_rate_inverse(rpy) @ rpy_rates_matrix(rpy), np.eye(3), atol=1e-15)
    # a fine propagation of the rotation matrix agrees to RK4's truncation
    Rm, steps = rpy_to_matrix(rpy), 2000
    for i in range(steps):
        tm = (i + 0.5) * h / steps
        om = w + e * tm + (0 if jerk is None else jerk * tm * tm / 2)
        ang = np.linalg.norm(om) * h / steps
        k = om / np.linalg.norm(om)
        K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
        Rm = (np.eye(3) + np.sin(ang) * K + (1 - np.cos(ang)) * K @ K) @ Rm
    assert np.abs(rpy_to_matrix(num) - Rm).max() < 1e-5


def test_one_state_layout():
    n = 4
    rng = np.random.default_rng(6)
    s = State(rng.normal(size=3), rpy_to_matrix(rng.normal(size=3)), *rng.normal(size=(4, 3)),
              *rng.normal(size=(3, n, 3)))
    x = s.to_vector()
    assert x.size == state_size(n) == state_slices(n)["ddq"].stop
    np.testing.assert_array_equal(x[state_slices(n)["q"]], s.q.reshape(-1))
    np.testing.assert_array_equal(State.from_vector(x, n).to_vector(), x)
    X = ca.SX.sym("x", state_size(n))
    parts = split_state(X, n)
    rebuilt = ca.Function("f", [X], [state_vector(*(parts[k] for k in ("p", "R", "V", "omega", "W", "eps", "q", "dq",
                                                                        "ddq")))])
    np.testing.assert_array_equal(np.asarray(rebuilt(x)).reshape(-1), x)
