"""Machine input/output: URDF and TOML readers and writers, against Pinocchio on real robots."""
from __future__ import annotations

import importlib.metadata
import os
import threading
import tomllib

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from gaitopt.machine import generators as machines
from gaitopt.conventions import axis_angle, rpy_to_matrix
from gaitopt.errors import ProblemFileError, URDFError
from gaitopt.machine import (dump_machine_toml, load_machine, load_urdf, load_urdf_string, machine_from_table,
                        machine_to_table, machine_to_urdf)
from gaitopt.machine.model import Inertial, Joint, Leg, Link, Machine

DATA = os.path.join(os.path.dirname(__file__), "data")


# --------------------------------------------------------------------------- helpers

def example_robot_urdf(relpath):
    """Path of a URDF shipped by example-robot-data, e.g. ``solo_description/robots/solo12.urdf``."""
    try:
        files = importlib.metadata.files("example-robot-data") or []
    except importlib.metadata.PackageNotFoundError:
        pytest.skip("example-robot-data is not installed")
    for f in files:
        if str(f).replace("\\", "/").endswith("robots/" + relpath):
            return str(f.locate())
    pytest.skip(f"{relpath} not shipped by example-robot-data")


def _tf(xyz, rpy):
    T = np.eye(4)
    T[:3, :3], T[:3, 3] = rpy_to_matrix(rpy), xyz
    return T


def leg_transforms(leg, q):
    """Body-from-link transforms (4, 4) of the three links of ``leg`` at joint positions ``q``."""
    T, out = np.eye(4), []
    for joint, qi in zip(leg.joints, q):
        M = np.eye(4)
        if joint.revolute:
            M[:3, :3] = axis_angle(joint.axis, qi)
        else:
            M[:3, 3] = np.array(joint.axis) * qi
        T = T @ _tf(joint.origin_xyz, joint.origin_rpy) @ M
        out.append(T)
    return out


def foot_position(leg, q):
    """Foot point (3,) [m] in the body frame."""
    T = leg_transforms(leg, q)[-1]
    return T[:3, :3] @ leg.foot_array + T[:3, 3]


def assert_machines_close(a: Machine, b: Machine, tol=1e-12):
    """Same names and structure, numbers equal to ``tol``."""
    assert (a.name, a.body.name, a.leg_names) == (b.name, b.body.name, b.leg_names)
    np.testing.assert_allclose(a.gravity, b.gravity, atol=tol, rtol=0)

    def inertial(x, y):
        assert x.mass == pytest.approx(y.mass, abs=tol, rel=0)
        np.testing.assert_allclose(x.com, y.com, atol=tol, rtol=0)
        np.testing.assert_allclose(x.inertia, y.inertia, atol=tol, rtol=0)

    inertial(a.body.inertial, b.body.inertial)
    for la, lb in zip(a.legs, b.legs):
        np.testing.assert_allclose(la.foot, lb.foot, atol=tol, rtol=0)
        for ja, jb, ka, kb in zip(la.joints, lb.joints, la.links, lb.links):
            assert (ja.name, ja.kind, ka.name) == (jb.name, jb.kind, kb.name)
            for attr in ("axis", "origin_xyz", "origin_rpy"):
                np.testing.assert_allclose(getattr(ja, attr), getattr(jb, attr), atol=tol, rtol=0)
            for attr in ("lower", "upper", "velocity", "effort"):
                va, vb = getattr(ja, attr), getattr(jb, attr)
                assert (va is None) == (vb is None), (ja.name, attr)
                if va is not None:
                    assert va == pytest.approx(vb, abs=tol, rel=0)
            inertial(ka.inertial, kb.inertial)


MACHINES = {
    "hexapod": machines.hexapod,
    "cartesian_y": lambda: machines.cartesian_hexapod(up="y"),
    "mixed": machines.mixed_hexapod,
}


# --------------------------------------------------------------------------- round trips

@pytest.mark.parametrize("which", MACHINES)
def test_table_and_toml_round_trip_exact(which):
    m = MACHINES[which]()
    assert machine_from_table(machine_to_table(m), "m.toml") == m
    text = dump_machine_toml(m)
    assert machine_from_table(tomllib.loads(text)["machine"], "m.toml") == m


@pytest.mark.parametrize("which", MACHINES)
def test_urdf_round_trip(which, tmp_path):
    m = MACHINES[which]()
    path = tmp_path / "m.urdf"
    path.write_text(machine_to_urdf(m))
    back = load_urdf(path)
    assert_machines_close(back, m)
    assert back.gravity == m.gravity


def test_urdf_round_trip_keeps_arbitrary_leg_names_and_free_joints():
    m = machines.hexapod()
    legs = []
    for i, leg in enumerate(m.legs):  # leg names unrelated to joint names; a continuous coxa
        j0 = leg.joints[0]
        free = Joint(j0.name, "revolute", j0.axis, j0.origin_xyz, j0.origin_rpy, None, None, None, None)
        legs.append(Leg(f"leg{i}", (free,) + leg.joints[1:], leg.links, leg.foot))
    m2 = Machine("renamed", m.body, tuple(legs), (0.0, -9.81, 0.0))
    text = machine_to_urdf(m2)
    assert 'type="continuous"' in text and 'gravity="0.0 -9.81 0.0"' in text
    back = load_urdf_string(text)
    assert back.leg_names == tuple(f"leg{i}" for i in range(6))
    assert back.legs[0].joints[0].lower is None and back.legs[0].joints[0].effort is None
    assert_machines_close(back, m2)


def test_hexapod_toml_file_equals_generator():
    m = load_machine(os.path.join(DATA, "hexapod.toml"))
    ref = machines.hexapod()
    assert_machines_close(m, ref)
    assert m == ref
    assert m.legs[3].joints[0].origin_xyz == (0.2, 0.1, 0.0)  # "like" override of joint 1
    assert m.leg("LH").links[2].name == "LH_tibia_link"


def test_toml_to_urdf_to_machine(tmp_path):
    m = load_machine(os.path.join(DATA, "hexapod.toml"))
    path = tmp_path / "hexapod.urdf"
    path.write_text(machine_to_urdf(m))
    assert_machines_close(load_machine(path), machines.hexapod())


def _random_machine(draw_vals):
    """A hexapod with perturbed origins, axes, inertias and foot points."""
    base = machines.mixed_hexapod()
    rng = np.random.default_rng(draw_vals)
    legs = []
    for leg in base.legs:
        joints, links = [], []
        for j, k in zip(leg.joints, leg.links):
            axis = rng.normal(size=3)
            joints.append(Joint(j.name, j.kind, axis, rng.uniform(-0.3, 0.3, 3), rng.uniform(-3, 3, 3),
                                j.lower, j.upper, j.velocity, j.effort))
            R = axis_angle(axis / np.linalg.norm(axis), rng.uniform(-3, 3))
            principal = np.sort(rng.uniform(1e-4, 1e-3, 3))
            principal[2] = min(principal[2], 0.99 * (principal[0] + principal[1]))
            links.append(Link(k.name, Inertial(rng.uniform(0.01, 1), rng.uniform(-0.1, 0.1, 3),
                                               R @ np.diag(principal) @ R.T)))
        legs.append(Leg(leg.name, tuple(joints), tuple(links), rng.uniform(-0.2, 0.2, 3)))
    return Machine("random", base.body, tuple(legs), rng.normal(size=3))


@settings(max_examples=25, deadline=None)
@given(st.integers(0, 2**32 - 1))
def test_random_machines_round_trip(seed):
    m = _random_machine(seed)
    # axes are re-normalised on reading, which may move them by an ulp: equal to 1e-15
    assert_machines_close(machine_from_table(tomllib.loads(dump_machine_toml(m))["machine"], "r.toml"), m,
                          tol=1e-15)
    back = load_urdf_string(machine_to_urdf(m))
    assert_machines_close(back, m)
    q = np.random.default_rng(seed + 1).uniform(-1, 1, 3)
    for la, lb in zip(m.legs, back.legs):
        np.testing.assert_allclose(foot_position(lb, q), foot_position(la, q), atol=1e-12, rtol=0)


# --------------------------------------------------------------------------- Pinocchio

def _pin():
    return pytest.importorskip("pinocchio")


def _pin_model(path):
    pin = _pin()
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    return model, model.createData()


def _check_against_pinocchio(machine, path, leaf_of, seed=0, base_frame=None):
    """Total mass, per-link inertials and foot FK of ``machine`` against Pinocchio's model of ``path``."""
    pin = _pin()
    model, data = _pin_model(path)
    assert machine.total_mass == pytest.approx(pin.computeTotalMass(model), rel=1e-9, abs=0)
    for leg in machine.legs:
        for joint, link in zip(leg.joints, leg.links):
            inertia = model.inertias[model.getJointId(joint.name)]
            assert link.mass == pytest.approx(inertia.mass, abs=1e-9)
            np.testing.assert_allclose(link.inertial.com, inertia.lever, atol=1e-9, rtol=0)
            np.testing.assert_allclose(link.inertial.inertia, inertia.inertia, atol=1e-9, rtol=0)
    rng = np.random.default_rng(seed)
    for _ in range(3):
        q, qs = pin.neutral(model), {}
        for leg in machine.legs:
            for joint in leg.joints:
                jid = model.getJointId(joint.name)
                v = rng.uniform(-1.5, 1.5) if joint.revolute else rng.uniform(0, 0.1)
                qs[joint.name] = v
                if model.nqs[jid] == 2:  # continuous joint: (cos, sin)
                    q[model.idx_qs[jid]:model.idx_qs[jid] + 2] = np.cos(v), np.sin(v)
                else:
                    q[model.idx_qs[jid]] = v
        pin.framesForwardKinematics(model, data, q)
        to_body = pin.SE3.Identity() if base_frame is None else data.oMf[model.getFrameId(base_frame)].inverse()
        for leg in machine.legs:
            mine = foot_position(leg, [qs[j.name] for j in leg.joints])
            theirs = (to_body * data.oMf[model.getFrameId(leaf_of(leg))]).translation
            np.testing.assert_allclose(mine, theirs, atol=1e-9, rtol=0)
            assert np.linalg.norm(mine) > 0.05  # the foot is away from the body origin


ROBOTS = {
    "solo12": ("solo_description/robots/solo12.urdf", ("FL", "FR", "HL", "HR"), "{}_FOOT"),
    "a1": ("a1_description/urdf/a1.urdf", ("FR", "FL", "RR", "RL"), "{}_foot"),
    "go1": ("go1_description/urdf/go1.urdf", ("FR", "FL", "RR", "RL"), "{}_foot"),
    "anymal_c": ("anymal_c_simple_description/urdf/anymal.urdf", ("LF", "RF", "LH", "RH"), "{}_FOOT"),
    "hyq": ("hyq_description/robots/hyq_no_sensors.urdf", ("lf", "rf", "lh", "rh"), "{}_foot"),
}


@pytest.mark.parametrize("robot", ROBOTS)
def test_real_robot_against_pinocchio(robot):
    rel, legs, leaf = ROBOTS[robot]
    path = example_robot_urdf(rel)
    m = load_urdf(path)
    assert m.n_legs == 4 and m.leg_names == legs
    assert all(j.kind == "revolute" and j.lower is not None and j.effort is not None
               for leg in m.legs for j in leg.joints)
    _check_against_pinocchio(m, path, lambda leg: leaf.format(leg.name))
    assert_machines_close(load_urdf_string(machine_to_urdf(m)), m)


def test_real_robot_base_link_and_foot_override():
    path = example_robot_urdf("a1_description/urdf/a1.urdf")
    m = load_urdf(path, base="trunk", feet={"FL": {"link": "FL_calf", "offset": [0.0, 0.0, -0.2]},
                                            "RR": {"offset": [0.01, 0.02, -0.03]}})
    assert m.body.name == "trunk"
    pin = _pin()
    model, data = _pin_model(path)
    assert m.total_mass == pytest.approx(pin.computeTotalMass(model), rel=1e-9)
    q = pin.neutral(model)
    qs = {j.name: 0.3 * (i % 3 + 1) * (-1) ** i for i, j in enumerate(j for leg in m.legs for j in leg.joints)}
    for name, v in qs.items():
        q[model.idx_qs[model.getJointId(name)]] = v
    pin.framesForwardKinematics(model, data, q)
    to_trunk = data.oMf[model.getFrameId("trunk")].inverse()
    fl = m.leg("FL")
    expect = (to_trunk * data.oMf[model.getFrameId("FL_calf")]).act(np.array([0.0, 0.0, -0.2]))
    np.testing.assert_allclose(foot_position(fl, [qs[j.name] for j in fl.joints]), expect, atol=1e-9)
    fr = m.leg("FR")
    expect = (to_trunk * data.oMf[model.getFrameId("FR_foot")]).translation
    np.testing.assert_allclose(foot_position(fr, [qs[j.name] for j in fr.joints]), expect, atol=1e-9)
    rr = m.leg("RR")  # offset alone: in the frame of the default foot link
    expect = (to_trunk * data.oMf[model.getFrameId("RR_foot")]).act(np.array([0.01, 0.02, -0.03]))
    np.testing.assert_allclose(foot_position(rr, [qs[j.name] for j in rr.joints]), expect, atol=1e-9)


def _inertial_xml(mass, xyz="0 0 0", rpy="0 0 0", inertia=(1e-3, 0, 0, 2e-3, 0, 2.5e-3)):
    ixx, ixy, ixz, iyy, iyz, izz = inertia
    return (f'<inertial><origin xyz="{xyz}" rpy="{rpy}"/><mass value="{mass}"/>'
            f'<inertia ixx="{ixx}" ixy="{ixy}" ixz="{ixz}" iyy="{iyy}" iyz="{iyz}" izz="{izz}"/></inertial>')


def _joint_xml(name, kind, parent, child, xyz="0 0 0", rpy="0 0 0", axis="0 1 0", limit=True):
    lim = '<limit lower="-1" upper="1" effort="10" velocity="5"/>' if limit else ""
    return (f'<joint name="{name}" type="{kind}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}" rpy="{rpy}"/><axis xyz="{axis}"/>{lim}</joint>')


def quad_urdf(n_legs=4, joints=3, extra="", doctype=""):
    """A small URDF with ``n_legs`` legs of ``joints`` revolute joints each (leg i has prefix ``L{i}``)."""
    parts = ['<link name="body">' + _inertial_xml(2.0) + "</link>"]
    for i in range(n_legs):
        parent = "body"
        for k in range(joints):
            child = f"L{i}_link{k}"
            parts.append(f'<link name="{child}">' + _inertial_xml(0.1, "0.05 0 0") + "</link>")
            xyz = f"{0.2 * (-1) ** i} {0.1 * (-1) ** (i // 2)} 0" if k == 0 else "0.1 0 0"
            parts.append(_joint_xml(f"L{i}_j{k}", "revolute", parent, child, xyz=xyz))
            parent = child
    return f'<?xml version="1.0"?>\n{doctype}<robot name="quad">' + "".join(parts) + extra + "</robot>"


def test_fixed_joints_merged_against_pinocchio(tmp_path):
    """Rotated fixed joints inside legs and on the body, sensors, a continuous joint, effort 0."""
    I = (1e-3, 1e-4, -2e-4, 2e-3, 3e-4, 2.5e-3)
    parts = ['<link name="base"/>', '<link name="trunk">' + _inertial_xml(3.0, "0.01 0 0.02", "0.1 0.2 0.3", I)
             + "</link>", _joint_xml("base_to_trunk", "fixed", "base", "trunk", "0 0 0.05", "0 0 0.4"),
             '<link name="imu">' + _inertial_xml(0.05, "0 0.01 0", "0.5 0 0") + "</link>",
             _joint_xml("imu_joint", "fixed", "trunk", "imu", "0.1 0 0", "0.3 0.2 0.1")]
    for i, prefix in enumerate(("FL", "FR", "HL", "HR")):
        sx, sy = (1 if i < 2 else -1), (1 if i % 2 == 0 else -1)
        parts += [
            f'<link name="{prefix}_mount">' + _inertial_xml(0.2, "0 0 0.01", "0.2 0 0", I) + "</link>",
            _joint_xml(f"{prefix}_mount_joint", "fixed", "trunk", f"{prefix}_mount", f"{0.3 * sx} {0.1 * sy} 0",
                       "0.1 -0.2 0.3"),
            f'<link name="{prefix}_hip">' + _inertial_xml(0.5, "0.02 0 0", "0 0.3 0", I) + "</link>",
            _joint_xml(f"{prefix}_HAA", "revolute", f"{prefix}_mount", f"{prefix}_hip", "0.01 0 0", "0 0 0.2",
                       "1 0 0"),
            f'<link name="{prefix}_hip_cover">' + _inertial_xml(0.1, "0 0.01 0", "0.4 0.1 0", I) + "</link>",
            _joint_xml(f"{prefix}_cover_joint", "fixed", f"{prefix}_hip", f"{prefix}_hip_cover", "0 0.03 0",
                       "0.5 0.4 0.3"),
            f'<link name="{prefix}_spacer"/>',
            _joint_xml(f"{prefix}_spacer_joint", "fixed", f"{prefix}_hip", f"{prefix}_spacer", "0 0.05 0",
                       "0 0 1.2"),
            f'<link name="{prefix}_thigh">' + _inertial_xml(0.8, "0 0 -0.1", "0 0 0", I) + "</link>",
            _joint_xml(f"{prefix}_HFE", "continuous", f"{prefix}_spacer", f"{prefix}_thigh", "0 0.02 0",
                       "0.3 0 0", "0 1 0", limit=False),
            f'<link name="{prefix}_shank">' + _inertial_xml(0.3, "0 0 -0.1") + "</link>",
            f'<joint name="{prefix}_KFE" type="prismatic"><parent link="{prefix}_thigh"/>'
            f'<child link="{prefix}_shank"/><origin xyz="0 0 -0.2" rpy="0 0.3 0"/><axis xyz="0 0.6 0.8"/>'
            '<limit lower="0" upper="0.1" effort="0" velocity="2"/></joint>',
            f'<link name="{prefix}_ankle"/>',
            _joint_xml(f"{prefix}_ankle_joint", "fixed", f"{prefix}_shank", f"{prefix}_ankle", "0 0 -0.1",
                       "0 0.5 0"),
            f'<link name="{prefix}_toe"/>',
            _joint_xml(f"{prefix}_toe_joint", "fixed", f"{prefix}_ankle", f"{prefix}_toe", "0.01 0 -0.1"),
        ]
    path = tmp_path / "quad.urdf"
    path.write_text('<?xml version="1.0"?><robot name="q">' + "".join(parts) + "</robot>")
    m = load_urdf(path)
    assert m.leg_names == ("FL", "FR", "HL", "HR") and m.body.name == "base"
    hfe, kfe = m.legs[0].joints[1], m.legs[0].joints[2]
    assert hfe.kind == "revolute" and hfe.lower is None and hfe.upper is None and hfe.effort is None
    assert kfe.kind == "prismatic" and kfe.effort is None and kfe.velocity == 2.0 and kfe.upper == 0.1
    assert m.body.mass == pytest.approx(3.05 + 4 * 0.2)
    assert m.legs[0].links[0].mass == pytest.approx(0.6)  # hip + cover (the spacer is massless)
    _check_against_pinocchio(m, path, lambda leg: f"{leg.name}_toe", seed=3)


# --------------------------------------------------------------------------- URDF errors

def test_urdf_leg_with_two_joints_is_refused(tmp_path):
    path = tmp_path / "bad.urdf"
    extra = ('<link name="X_a"/><link name="X_b"/>' + _joint_xml("X_j0", "revolute", "body", "X_a")
             + _joint_xml("X_j1", "revolute", "X_a", "X_b"))
    path.write_text(quad_urdf(4, extra=extra))
    with pytest.raises(URDFError) as e:
        load_urdf(path)
    msg = str(e.value)
    assert str(path) in msg and "X_j0 -> X_j1" in msg and "2 moving joints" in msg


def test_urdf_four_joint_legs_are_refused(tmp_path):
    path = tmp_path / "four.urdf"
    path.write_text(quad_urdf(4, joints=4))
    with pytest.raises(URDFError, match=r"L0_j0 -> L0_j1 -> L0_j2 -> L0_j3 .* has 4 moving joints") as e:
        load_urdf(path)
    assert str(path) in str(e.value)


def test_urdf_arm_branch_is_refused():
    path = example_robot_urdf("anymal_b_simple_description/robots/anymal-kinova.urdf")
    with pytest.raises(URDFError) as e:
        load_urdf(path)
    assert path in str(e.value) and "j2s6s200_joint_1" in str(e.value) and "6 moving joints" in str(e.value)


def test_urdf_fewer_than_four_legs(tmp_path):
    path = tmp_path / "tripod.urdf"
    path.write_text(quad_urdf(3))
    with pytest.raises(URDFError, match="found 3 legs") as e:
        load_urdf(path)
    assert str(path) in str(e.value)
    path.write_text(quad_urdf(4))
    assert load_urdf(path).leg_names == ("L0", "L1", "L2", "L3")


def test_urdf_external_entity_refused_and_never_read(tmp_path):
    """The entity points at a FIFO: opening it for reading would block, so a quick error proves it is unread."""
    fifo = tmp_path / "secret"
    os.mkfifo(fifo)
    doctype = f'<!DOCTYPE robot [<!ENTITY secret SYSTEM "file://{fifo}">]>\n'
    path = tmp_path / "xxe.urdf"
    path.write_text(quad_urdf(4, extra='<link name="leak"><visual>&secret;</visual></link>', doctype=doctype))
    outcome = {}

    def run():
        try:
            load_urdf(path)
        except Exception as exc:  # recorded and checked below
            outcome["error"] = exc

    t = threading.Thread(target=run, daemon=True)
    t.start()
    t.join(10)
    if t.is_alive():  # unblock the reader before failing
        os.close(os.open(fifo, os.O_WRONLY | os.O_NONBLOCK))
        pytest.fail("the loader opened the external entity's file")
    assert isinstance(outcome.get("error"), URDFError)
    assert str(path) in str(outcome["error"]) and "DOCTYPE" in str(outcome["error"])
    with pytest.raises(OSError):  # ENXIO: nobody has the FIFO open for reading
        os.open(fifo, os.O_WRONLY | os.O_NONBLOCK)


def test_urdf_internal_entity_refused(tmp_path):
    path = tmp_path / "bomb.urdf"
    path.write_text(quad_urdf(4, doctype='<!DOCTYPE robot [<!ENTITY a "aaaa">]>\n'))
    with pytest.raises(URDFError, match="DOCTYPE") as e:
        load_urdf(path)
    assert str(path) in str(e.value)


def test_urdf_malformed_and_missing(tmp_path):
    path = tmp_path / "broken.urdf"
    path.write_text('<?xml version="1.0"?>\n<robot name="x">\n<link name="a">\n</robot>')
    with pytest.raises(URDFError, match="line 4") as e:
        load_urdf(path)
    assert str(path) in str(e.value)
    with pytest.raises(URDFError, match="file not found") as e:
        load_urdf(tmp_path / "nope.urdf")
    assert "nope.urdf" in str(e.value)


def test_urdf_unknown_feet_leg_and_link(tmp_path):
    path = tmp_path / "q.urdf"
    path.write_text(quad_urdf(4))
    with pytest.raises(URDFError, match=r"unknown legs \['XX'\]") as e:
        load_urdf(path, feet={"XX": {"offset": [0, 0, 0]}})
    assert str(path) in str(e.value)
    with pytest.raises(URDFError, match="foot link 'body'") as e:
        load_urdf(path, feet={"L1": {"link": "body"}})
    assert "leg 'L1'" in str(e.value)
    m = load_urdf(path, feet={"L2": {"offset": [0.1, 0.2, 0.3]}})
    assert m.leg("L2").foot == (0.1, 0.2, 0.3) and m.leg("L1").foot == (0.0, 0.0, 0.0)


def test_urdf_bad_inertia_names_link(tmp_path):
    path = tmp_path / "q.urdf"
    text = quad_urdf(4).replace('<link name="L1_link1">' + _inertial_xml(0.1, "0.05 0 0"),
                                '<link name="L1_link1">' + _inertial_xml(0.1, "0.05 0 0", inertia=(1, 0, 0, 1, 0, 5)))
    path.write_text(text)
    with pytest.raises(URDFError, match="L1_link1.*triangle inequality") as e:
        load_urdf(path)
    assert str(path) in str(e.value)


def test_urdf_floating_joint_in_leg(tmp_path):
    path = tmp_path / "q.urdf"
    path.write_text(quad_urdf(4).replace('name="L3_j1" type="revolute"', 'name="L3_j1" type="floating"'))
    with pytest.raises(URDFError, match="L3_j0 -> L3_j1 -> L3_j2 .*unsupported joint types: floating"):
        load_urdf(path)


# --------------------------------------------------------------------------- TOML errors

GOOD = (DATA, "hexapod.toml")


def _edited(tmp_path, old, new, count=1):
    text = open(os.path.join(*GOOD)).read()
    assert text.count(old) >= count, old
    path = tmp_path / "m.toml"
    path.write_text(text.replace(old, new, count))
    return path


def _raises(path, key, *words):
    with pytest.raises(ProblemFileError) as e:
        load_machine(path)
    msg = str(e.value)
    assert str(path) in msg and f"key '{key}'" in msg, msg
    for w in words:
        assert w in msg, msg
    assert e.value.key == key
    return e.value


def test_toml_malformed_names_line(tmp_path):
    path = _edited(tmp_path, "mass = 3.0", "mass = = 3.0")
    with pytest.raises(ProblemFileError, match="line 10") as e:
        load_machine(path)
    assert str(path) in str(e.value)


def test_toml_unknown_key_lists_allowed(tmp_path):
    path = _edited(tmp_path, 'name = "RF_tibia"\ntype = "revolute"\naxis', 'name = "RF_tibia"\ntype = "revolute"\naxes')
    _raises(path, "machine.legs[0].joints[2]", "'axes'", "allowed: name, type, axis", "leg")
    path = _edited(tmp_path, 'name = "LM"\nlike', 'name = "LM"\nmirror = true\nlike')
    _raises(path, "machine.legs[4]", "'mirror'", "like")
    path = _edited(tmp_path, '[machine]\n', '[machine]\nspeed = 1\n')
    _raises(path, "machine", "'speed'", "urdf")


def test_toml_missing_field(tmp_path):
    path = _edited(tmp_path, 'name = "RF_femur"\ntype = "revolute"\n', 'name = "RF_femur"\n')
    _raises(path, "machine.legs[0].joints[1]", "missing", "'type'")
    path = _edited(tmp_path, 'mass = 3.0\n', '')
    _raises(path, "machine.body", "missing", "'mass'")


def test_toml_wrong_types(tmp_path):
    _raises(_edited(tmp_path, "mass = 3.0", 'mass = "heavy"'), "machine.body.mass", "number", "heavy")
    _raises(_edited(tmp_path, "xyz = [0.05, 0, 0]", "xyz = [0.05, 0]"), "machine.legs[0].joints[1].xyz",
            "3 numbers")
    _raises(_edited(tmp_path, 'type = "revolute"', 'type = "ball"'), "machine.legs[0].joints[0].type", "ball")
    _raises(_edited(tmp_path, 'like = "RF"', 'like = "XX"', 3), "machine.legs[1].like", "no leg 'XX'")


def test_toml_negative_mass(tmp_path):
    path = _edited(tmp_path, "link = { mass = 0.15, rod = 0.10 }", "link = { mass = -0.15, rod = 0.10 }")
    err = _raises(path, "machine.legs[0].joints[1].link.mass", "mass must be >= 0", "-0.15")
    assert err.leg == "RF"


def test_toml_non_positive_definite_inertia(tmp_path):
    path = _edited(tmp_path, "link = { mass = 0.15, rod = 0.10 }",
                   "link = { mass = 0.15, inertia = [1e-4, 0, 0, 1e-4, 0, -1e-5] }")
    _raises(path, "machine.legs[0].joints[1].link", "not positive definite")
    path = _edited(tmp_path, "box = [0.40, 0.20, 0.08]", "inertia = [[0.1, 0.2, 0], [0.2, 0.1, 0], [0, 0, 0.1]]")
    _raises(path, "machine.body", "not positive definite")


def test_toml_triangle_inequality(tmp_path):
    path = _edited(tmp_path, "link = { mass = 0.12, rod = 0.15 }",
                   "link = { mass = 0.12, inertia = { ixx = 1e-4, iyy = 1e-4, izz = 3e-4 } }")
    _raises(path, "machine.legs[0].joints[2].link", "triangle inequality")


def test_toml_zero_axis(tmp_path):
    path = _edited(tmp_path, "axis = [0, -1, 0]", "axis = [0, 0, 0]")
    _raises(path, "machine.legs[0].joints[1].axis", "axis is zero", "RF_femur")


def test_toml_duplicate_names_and_bad_like_overrides(tmp_path):
    _raises(_edited(tmp_path, 'name = "LH"', 'name = "LM"'), "machine.legs[5].name", "used twice")
    path = _edited(tmp_path, 'foot = [0.15, 0, 0]\n', 'foot = [0.15, 0, 0]\nxyz = [0, 0, 0]\n')
    _raises(path, "machine.legs[0].xyz", "like")


def test_toml_missing_file_and_extension(tmp_path):
    with pytest.raises(ProblemFileError, match="not found") as e:
        load_machine(tmp_path / "absent.toml")
    assert "absent.toml" in str(e.value)
    with pytest.raises(ProblemFileError, match="unknown machine file type") as e:
        load_machine(tmp_path / "m.yaml")
    assert "m.yaml" in str(e.value)
    (tmp_path / "p.toml").write_text("[solver]\nx = 1\n")
    with pytest.raises(ProblemFileError, match=r"no \[machine\] table") as e:
        load_machine(tmp_path / "p.toml")
    assert "p.toml" in str(e.value)


def test_toml_with_urdf_reference(tmp_path):
    (tmp_path / "robots").mkdir()
    (tmp_path / "robots" / "q.urdf").write_text(quad_urdf(4))
    path = tmp_path / "problem.toml"
    path.write_text('[machine]\nname = "quad"\ngravity = [0, -9.81, 0]\nurdf = "robots/q.urdf"\n'
                    '[machine.feet.L0]\noffset = [0.0, 0.0, -0.05]\n[solver]\nx = 1\n')
    m = load_machine(path)
    assert m.name == "quad" and m.gravity == (0.0, -9.81, 0.0) and m.leg("L0").foot == (0.0, 0.0, -0.05)
    assert m.total_mass == pytest.approx(2.0 + 12 * 0.1)
    path.write_text('[machine]\nurdf = "robots/q.urdf"\n[machine.feet.ZZ]\noffset = [0, 0, 0]\n')
    err = _raises(path, "machine.urdf", "q.urdf", "ZZ")
    assert isinstance(err.__cause__, URDFError)
    path.write_text('[machine]\nurdf = "robots/q.urdf"\n[machine.body]\nmass = 1\n')
    _raises(path, "machine.body", "'body' cannot be given together with 'urdf'")


def test_urdf_base_must_be_fixed_to_root(tmp_path):
    path = tmp_path / "q.urdf"
    path.write_text(quad_urdf(4))
    with pytest.raises(URDFError, match="base link 'L0_link0' is not fixed to the root link 'body'") as e:
        load_urdf(path, base="L0_link0")
    assert str(path) in str(e.value)
    with pytest.raises(URDFError, match="base link 'nope' is not defined"):
        load_urdf(path, base="nope")


def test_toml_shorthands_and_continuous(tmp_path):
    m = machines.hexapod()
    table = machine_to_table(m)
    coxa = table["legs"][0]["joints"][0]
    coxa["link"] = {"mass": 0.08, "rod": {"length": 0.05, "radius": 0.02, "axis": "z"}}
    coxa["type"] = "continuous"
    del coxa["lower"], coxa["upper"]
    table["body"] = {"mass": 3.0, "com": [0.01, 0, 0], "box": [0.4, 0.2, 0.08]}
    out = machine_from_table(table, "s.toml")
    link = out.legs[0].links[0]
    assert link.name == "RF_coxa_link"  # default "<joint>_link"
    assert link.inertial.com == (0.0, 0.0, 0.025)
    np.testing.assert_allclose(np.diag(link.inertial.inertia_array),
                               [0.08 / 12 * (0.04**2 + 0.05**2)] * 2 + [0.08 / 12 * 2 * 0.04**2], rtol=1e-14)
    assert out.legs[0].joints[0].kind == "revolute" and out.legs[0].joints[0].lower is None
    assert out.body.name == "body" and out.body.inertial.com == (0.01, 0.0, 0.0)
    np.testing.assert_allclose(np.diag(out.body.inertial.inertia_array),
                               [0.25 * (0.04 + 0.0064), 0.25 * (0.16 + 0.0064), 0.25 * (0.16 + 0.04)], rtol=1e-14)
    coxa["lower"] = -1.0
    with pytest.raises(ProblemFileError, match="continuous joint has no position limits") as e:
        machine_from_table(table, "s.toml")
    assert e.value.key == "machine.legs[0].joints[0]" and "s.toml" in str(e.value)
    del coxa["lower"]
    coxa["link"]["com"] = [0, 0, 0]
    with pytest.raises(ProblemFileError, match="drop 'com'") as e:
        machine_from_table(table, "s.toml", key_prefix="problem.machine")
    assert e.value.key == "problem.machine.legs[0].joints[0].link"


def test_load_machine_options_only_for_urdf():
    with pytest.raises(TypeError, match="URDF files only"):
        load_machine(os.path.join(DATA, "hexapod.toml"), base="body")
