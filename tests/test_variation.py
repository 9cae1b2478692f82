"""Design keys that vary a loaded machine (gaitopt.machine.variation): payload, segment scales, hips, limits.

Every expected number is computed here independently of the module: the payload against Pinocchio's own
composition of inertias (and the whole machine's mass and centre of mass from its URDF), the scaled rods
against the uniform-box formulas by hand, a general inertia against the same stretch applied to point masses.
"""
from __future__ import annotations

import copy
import subprocess
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from gaitopt.errors import ProblemFileError
from gaitopt.machine import Inertial, Link, cartesian_hexapod, load_machine, machine_to_table, machine_to_urdf
from gaitopt.machine.variation import (PAYLOAD_BOX, Variation, add_payload, apply_variation, scale_segments,
                                       stretch_inertial)
from gaitopt.optimize.keys import KEYS, MACHINE_KEYS
from gaitopt.optimize.problem import load_problem, problem_from_dict

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"
HEXAPOD = ROOT / "problems" / "machines" / "hexapod.toml"


@pytest.fixture(scope="module")
def hexapod():
    return load_machine(HEXAPOD)


def _machine(overrides):
    return load_problem(PROBLEM, overrides).machine


def _inertial_close(a: Inertial, b: Inertial, tol=1e-12):
    assert abs(a.mass - b.mass) <= tol * max(1.0, b.mass)
    assert np.max(np.abs(a.com_array - b.com_array)) <= tol
    assert np.max(np.abs(a.inertia_array - b.inertia_array)) <= tol * max(1.0, np.abs(b.inertia_array).max())


def _inertial_of_points(masses, points) -> tuple:
    """Mass, centre of mass and inertia about it of point masses, by direct sums."""
    m = masses.sum()
    c = (masses[:, None] * points).sum(axis=0) / m
    d = points - c
    inertia = sum(mi * (di @ di * np.eye(3) - np.outer(di, di)) for mi, di in zip(masses, d))
    return m, c, inertia


# --------------------------------------------------------------------------- payload

def test_payload_at_the_centre_of_mass_is_a_heavier_body(hexapod):
    """A point payload m at the body's CoM: the machine with the body mass increased by m, to 1e-12 (here, with
    the CoM at the body origin, exactly); also for a body whose CoM is off its origin."""
    m = 1.3
    varied = _machine([f"machine.payload.mass={m}"])
    body = hexapod.body.inertial
    heavier = replace(hexapod, body=Link(hexapod.body.name, Inertial(body.mass + m, body.com, body.inertia)))
    _inertial_close(varied.body.inertial, heavier.body.inertial)
    assert varied.legs == hexapod.legs and varied.total_mass == pytest.approx(hexapod.total_mass + m, abs=1e-12)
    assert varied == heavier  # the same Machine (body CoM at the origin: the sums are exact)
    off = replace(hexapod, body=Link("body", Inertial(3.0, (0.013, -0.004, 0.021), body.inertia)))
    got = add_payload(off, 0.7)
    _inertial_close(got.body.inertial, Inertial(3.7, (0.013, -0.004, 0.021), body.inertia))


def test_payload_off_the_centre_against_pinocchio(hexapod):
    """A payload with its own inertia off the body's CoM: the body link equals Pinocchio's sum of the two
    inertias (its parallel-axis composition), and the whole machine's mass and centre of mass (Pinocchio, from
    the machine's URDF) move as the payload says."""
    pin = pytest.importorskip("pinocchio")
    mp, p = 1.5, np.array([0.05, -0.02, 0.03])
    Ip = np.array([[2e-3, 1e-4, -2e-4], [1e-4, 3e-3, 5e-5], [-2e-4, 5e-5, 4e-3]])
    inertia = [float(Ip[i, j]) for i, j in ((0, 0), (0, 1), (0, 2), (1, 1), (1, 2), (2, 2))]
    varied = _machine([f"machine.payload.mass={mp}", f"machine.payload.position={p.tolist()}",
                       f"machine.payload.inertia={inertia}"])
    b = hexapod.body.inertial
    want = pin.Inertia(b.mass, b.com_array, b.inertia_array) + pin.Inertia(mp, p, Ip)
    _inertial_close(varied.body.inertial, Inertial(want.mass, want.lever, want.inertia))
    assert varied.body.mass == pytest.approx(4.5, abs=1e-14)
    assert varied.body.inertial.inertia_array[0, 1] != 0.0  # the products of inertia came along

    def mass_and_com(machine):
        model = pin.buildModelFromXML(machine_to_urdf(machine), pin.JointModelFreeFlyer())
        data = model.createData()
        return pin.computeTotalMass(model), pin.centerOfMass(model, data, pin.neutral(model))

    M0, c0 = mass_and_com(hexapod)
    M1, c1 = mass_and_com(varied)
    assert M1 == pytest.approx(M0 + mp, abs=1e-12)
    assert np.max(np.abs(c1 - (M0 * c0 + mp * p) / (M0 + mp))) < 1e-12
    assert np.linalg.norm(c1) > 1e-3  # the payload moved it


# --------------------------------------------------------------------------- segments

def test_scale_of_one_leaves_the_machine_identical(hexapod):
    ones = ["machine.scale.coxa=1", "machine.scale.femur=1.0", "machine.scale.tibia=1", "machine.hip_scale=[1, 1]",
            "machine.effort_scale=1", "machine.velocity_scale=[1, 1, 1]", "machine.payload.mass=0"]
    assert _machine(ones) == hexapod
    assert apply_variation(hexapod, Variation()) is hexapod
    assert scale_segments(hexapod, (1.0, 1.0, 1.0)) is hexapod


def test_scaled_rods_are_the_longer_rods_by_hand(hexapod):
    """The hexapod's links are uniform boxes (rods of 2 cm square section): scaled by s they are the boxes of
    length s L and mass s m (linear density kept), the next joint and the foot at s L."""
    s = {"coxa": 0.8, "femur": 1.3, "tibia": 0.7}
    varied = _machine([f"machine.scale.{k}={v}" for k, v in s.items()])
    lengths = {"coxa": 0.05, "femur": 0.10, "tibia": 0.15}
    masses = {"coxa": 0.08, "femur": 0.15, "tibia": 0.12}
    w = 0.02  # the rod's section (2 x radius 0.01)
    for leg, base in zip(varied.legs, hexapod.legs):
        for k, seg in enumerate(("coxa", "femur", "tibia")):
            L, m = s[seg] * lengths[seg], s[seg] * masses[seg]
            box = np.diag([m / 12 * (w * w + w * w), m / 12 * (L * L + w * w), m / 12 * (L * L + w * w)])
            _inertial_close(leg.links[k].inertial, Inertial(m, (L / 2, 0.0, 0.0), box), tol=1e-15)
            end = leg.joints[k + 1].origin_xyz if k < 2 else leg.foot
            assert np.allclose(end, (L, 0.0, 0.0), rtol=0, atol=1e-16)
        assert leg.joints[0] == base.joints[0]  # the hip, its axis and limits kept
        assert [j.axis for j in leg.joints] == [j.axis for j in base.joints]
        assert [(j.lower, j.upper, j.effort, j.velocity) for j in leg.joints] == \
            [(j.lower, j.upper, j.effort, j.velocity) for j in base.joints]
    added = 6 * sum((s[k] - 1) * masses[k] for k in s)
    assert varied.total_mass == pytest.approx(hexapod.total_mass + added, abs=1e-12)


def test_general_inertia_stretches_as_its_point_masses():
    """The stretch of any rigid body: 40 random point masses (an inertia with products, a CoM off the segment),
    the body's inertial stretched by s along a tilted axis equals that of the points moved by
    r -> r + (s - 1)(a.r) a with their masses times s, to 1e-12."""
    rng = np.random.default_rng(7)
    masses = rng.uniform(0.01, 0.1, 40)
    points = rng.normal([0.06, 0.01, -0.02], [0.05, 0.01, 0.015], (40, 3))
    m, c, inertia = _inertial_of_points(masses, points)
    a = np.array([0.9, 0.3, -0.2])
    a /= np.linalg.norm(a)
    for s in (0.5, 1.7, 3.0):
        got = stretch_inertial(Inertial(m, tuple(c), inertia), a, s)
        moved = points + (s - 1) * np.outer(points @ a, a)
        want = _inertial_of_points(s * masses, moved)
        _inertial_close(got, Inertial(*want))


def test_urdf_machine_scaled_link_by_link():
    """A URDF machine (the A1 of example-robot-data): every thigh and calf stretched along its segment (the
    calf joint's origin, the foot); each link equals its inertia carried by 6 point masses on its principal
    axes, stretched as points; the foot and the calf joint at s times their place."""
    from gaitopt.machine.urdf import example_robot_data_path
    from gaitopt.errors import URDFError

    try:
        path = example_robot_data_path("a1_description/urdf/a1.urdf")
    except URDFError:
        pytest.skip("example-robot-data is not installed")
    base = load_machine(path)
    raw = {"machine": {"file": str(path), "scale": {"femur": 1.15, "tibia": 0.9}}}
    from gaitopt.machine.load import resolve_machine

    varied = resolve_machine(raw["machine"], ROOT / "x.toml")
    for leg0, leg in zip(base.legs, varied.legs):
        assert leg.links[0] == leg0.links[0] and leg.joints[:2] == leg0.joints[:2]
        for k, s in ((1, 1.15), (2, 0.9)):
            d = np.asarray(leg0.joints[2].origin_xyz if k == 1 else leg0.foot)
            got_d = np.asarray(leg.joints[2].origin_xyz if k == 1 else leg.foot)
            assert np.allclose(got_d, s * d, rtol=0, atol=1e-15)
            a = d / np.linalg.norm(d)
            link = leg0.links[k].inertial
            E = 0.5 * np.trace(link.inertia_array) * np.eye(3) - link.inertia_array  # second moment about the CoM
            lam, vecs = np.linalg.eigh(E)
            t = np.sqrt(3 * np.maximum(lam, 0) / link.mass)
            pts = np.array([link.com_array + sg * t[i] * vecs[:, i] for i in range(3) for sg in (1, -1)])
            ms = np.full(6, link.mass / 6)
            m0, c0, i0 = _inertial_of_points(ms, pts)  # the 6 points carry the link
            _inertial_close(Inertial(m0, tuple(c0), i0), link)
            want = _inertial_of_points(s * ms, pts + (s - 1) * np.outer(pts @ a, a))
            _inertial_close(leg.links[k].inertial, Inertial(*want))


def test_zero_length_segment_is_refused_naming_the_key_and_leg(tmp_path):
    """The paper's Cartesian machine: its third joint sits at the second link's origin, so the femur segment
    has no length to scale."""
    m = cartesian_hexapod()
    with pytest.raises(ProblemFileError, match=r"key 'machine.scale.femur': leg 'RF': segment 2 .* has no length"):
        scale_segments(m, (1.0, 1.2, 1.0), file="x.toml")
    scale_segments(m, (1.2, 1.0, 1.0))  # its first segment has a length


# --------------------------------------------------------------------------- hips and limits

def test_hips_and_limits(hexapod):
    varied = _machine(["machine.hip_scale=[1.2, 0.9]", "machine.effort_scale=[1, 2, 3]", "machine.velocity_scale=0.5"])
    for leg, base in zip(varied.legs, hexapod.legs):
        x, y, z = base.joints[0].origin_xyz
        assert leg.joints[0].origin_xyz == pytest.approx((1.2 * x, 0.9 * y, z), abs=1e-16)
        assert [j.effort for j in leg.joints] == [6.0, 12.0, 18.0]
        assert [j.velocity for j in leg.joints] == [3.0, 3.0, 3.0]
        assert leg.links == base.links and leg.foot == base.foot
    assert varied.body == hexapod.body
    free = replace(hexapod, legs=tuple(replace(leg, joints=(replace(leg.joints[0], effort=None),) + leg.joints[1:])
                                       for leg in hexapod.legs))
    got = apply_variation(free, Variation(effort_scale=(2.0, 2.0, 2.0)))
    assert all(leg.joints[0].effort is None and leg.joints[1].effort == 12.0 for leg in got.legs)


# --------------------------------------------------------------------------- the problem file and the key table

def test_machine_file_table_equals_set_on_a_file_machine(tmp_path, hexapod):
    """``[machine] file = ...`` with the design keys in a problem file gives the machine ``--set machine.*`` gives
    on ``machine = "FILE"``; the machine is what the result records."""
    text = PROBLEM.read_text().replace('machine = "machines/hexapod.toml"', "")
    text = text.replace("[gait]", f'[machine]\nfile = "{HEXAPOD}"\npayload = {{ mass = 2.0, position = [0.0, 0.0, 0.02] }}'
                                  '\nscale = { femur = 1.1 }\n\n[gait]', 1)
    path = tmp_path / "p.toml"
    path.write_text(text)
    a = load_problem(path)
    b = load_problem(PROBLEM, ["machine.payload.mass=2.0", "machine.payload.position=[0.0, 0.0, 0.02]",
                               "machine.scale.femur=1.1"])
    assert a.machine == b.machine != hexapod
    assert b.raw["machine"] == {"file": "machines/hexapod.toml", "payload": {"mass": 2.0, "position": [0.0, 0.0, 0.02]},
                                "scale": {"femur": 1.1}}
    assert a.structure_key() != load_problem(path, ["machine.payload.mass=2.5"]).structure_key()
    # an inline machine takes them too
    raw = copy.deepcopy(a.raw)
    raw["machine"] = {**machine_to_table(hexapod), "payload": {"mass": 2.0, "position": [0.0, 0.0, 0.02]},
                      "scale": {"femur": 1.1}}
    assert problem_from_dict(raw, PROBLEM).machine == a.machine


def test_keys_are_declared_structural_with_units_and_ranges():
    assert set(MACHINE_KEYS) == {"machine.payload.mass", "machine.payload.position", "machine.payload.inertia",
                                 "machine.scale.coxa", "machine.scale.femur", "machine.scale.tibia",
                                 "machine.hip_scale", "machine.effort_scale", "machine.velocity_scale"}
    assert all(KEYS[k].structural for k in MACHINE_KEYS)
    assert KEYS["machine.payload.mass"].unit == "kg" and KEYS["machine.payload.mass"].range_text() == "[0, 1000]"
    assert KEYS["machine.payload.position"].unit == "m" and KEYS["machine.payload.inertia"].unit == "kg m^2"
    assert KEYS["machine.scale.femur"].range_text() == "[0.01, 10]"
    assert KEYS["machine.effort_scale"].range_text() == "[0.01, 100]"


@pytest.mark.parametrize("override, key, words", [
    ("machine.payload.mass=-1", "machine.payload.mass", "must be in [0, 1000] kg"),
    ("machine.scale.femur=0", "machine.scale.femur", "must be in [0.01, 10]"),
    ("machine.scale.tibia=-0.5", "machine.scale.tibia", "must be in [0.01, 10]"),
    ("machine.hip_scale=[0, 1]", "machine.hip_scale", "must be in [0.01, 10]"),
    ("machine.hip_scale=[1]", "machine.hip_scale", "a list of 2 or 3 numbers"),
    ("machine.effort_scale=0", "machine.effort_scale", "must be in [0.01, 100]"),
    ("machine.velocity_scale=[1, 2]", "machine.velocity_scale", "a list of 1 or 3 numbers"),
    ("machine.payload.position=[2.3, 0, 0]", "machine.payload.position", "beyond 10 x the body's size"),
    ("machine.payload.position=[0, 0]", "machine.payload.position", "must be 3 numbers"),
    ("machine.payload.inertia=[1, 0, 0, 1, 0, -1]", "machine.payload.inertia", "not positive definite"),
    ("machine.payload.inertia=[1, 0, 0, 1, 0, 3]", "machine.payload.inertia", "triangle inequality"),
    ("machine.payload.mass=true", "machine.payload.mass", "must be a number"),
    ("machine.scale.knee=2", "machine.scale", "unknown segment(s) 'knee'"),
    ("machine.payload.volume=2", "machine.payload", "unknown key(s) 'volume'"),
    ("machine.payloads=2", "machine", "unknown key(s) 'payloads'"),
    ("machine.body.mass=4", "machine.body", "cannot be given with 'file'"),
])
def test_refused_inputs_name_the_key(override, key, words):
    with pytest.raises(ProblemFileError) as info:
        load_problem(PROBLEM, [override])
    e = info.value
    assert e.key.split("[")[0] == key and words in str(e) and "\n" not in str(e), str(e)


def test_payload_box_is_ten_body_sizes(hexapod):
    size = max(np.linalg.norm(leg.joints[0].origin_xyz) for leg in hexapod.legs)
    assert size == pytest.approx(np.hypot(0.2, 0.1))
    add_payload(hexapod, 1.0, (0.0, 0.99 * PAYLOAD_BOX * size, 0.0))
    with pytest.raises(ProblemFileError, match="payload.position"):
        add_payload(hexapod, 1.0, (0.0, 1.01 * PAYLOAD_BOX * size, 0.0))


def test_cli_check_and_sweep_spec_take_the_keys():
    """`gaitopt check --set machine.payload.mass=2` prints the heavier machine; a refused value is one line, exit 2;
    ``--vary machine.payload.mass=0:3:4`` makes four points of four structures."""
    from gaitopt.sweeps.engine import _groups, make_points, parse_vary

    out = subprocess.run([sys.executable, "-m", "gaitopt", "check", str(PROBLEM), "--set", "machine.payload.mass=2"],
                         capture_output=True, text=True, timeout=300)
    assert out.returncode == 0, out.stderr
    assert "7.1 kg" in out.stdout and "problem: valid" in out.stdout
    bad = subprocess.run([sys.executable, "-m", "gaitopt", "check", str(PROBLEM), "--set", "machine.scale.femur=0"],
                         capture_output=True, text=True, timeout=300)
    assert bad.returncode == 2 and len(bad.stderr.strip().splitlines()) == 1
    assert "key 'machine.scale.femur'" in bad.stderr
    keys, points = make_points(parse_vary(["machine.payload.mass=0:3:4"]))
    assert [p["machine.payload.mass"] for p in points] == [0, 1, 2, 3]
    base = load_problem(PROBLEM, ["solver.nodes_per_phase=1"])
    groups = _groups(base, keys, points)
    assert len({g[0] for g in groups}) == 4
    masses = [base.with_overrides(p).machine.total_mass for p in points]
    assert masses == pytest.approx([5.1, 6.1, 7.1, 8.1], abs=1e-12)


# --------------------------------------------------------------------------- the optimum

@pytest.mark.slow
def test_payload_at_the_centre_gives_the_optimum_of_the_heavier_body(tmp_path, hexapod):
    """The tripod at 2 nodes per phase: a 1 kg payload at the body's CoM and the inline machine with a 4 kg body
    (its inertia kept) reach the same optimum to 1e-9."""
    import gaitopt

    fast = ["solver.nodes_per_phase=2"]
    a = gaitopt.solve(load_problem(PROBLEM, fast + ["machine.payload.mass=1"]))
    body = hexapod.body.inertial
    table = machine_to_table(replace(hexapod, body=Link("body", Inertial(body.mass + 1.0, body.com, body.inertia))))
    raw = copy.deepcopy(load_problem(PROBLEM, fast).raw)
    raw["machine"] = table
    b = gaitopt.solve(problem_from_dict(raw, PROBLEM))
    assert a.success and b.success
    ja, jb = a.result.summary["headline"]["integral_J"], b.result.summary["headline"]["integral_J"]
    assert abs(ja - jb) <= 1e-9 * abs(jb)
    for name in ("base_position", "base_rpy", "q", "gdf"):
        assert np.max(np.abs(getattr(a.result, name) - getattr(b.result, name))) < 1e-9, name
    unloaded = load_problem(PROBLEM, fast)
    assert a.result.machine.total_mass == pytest.approx(unloaded.machine.total_mass + 1.0)
