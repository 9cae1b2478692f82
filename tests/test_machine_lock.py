"""Robots with an arm: locking joints of a URDF (load_urdf(..., locked=...), ``lock`` in a [machine] table)."""
from __future__ import annotations

import numpy as np
import pytest
from lxml import etree

import gaitopt
from gaitopt.conventions import axis_angle
from gaitopt.errors import ProblemFileError, URDFError
from gaitopt.machine import hexapod, load_urdf_string, machine_from_table, machine_to_urdf
from gaitopt.machine.urdf import example_robot_data_path, load_urdf

ARM = {f"joint{i}": 0.0 for i in range(1, 7)} | {"jointGripper": 0.0}


def _with_arm(q_lock_axis=(0.0, 0.0, 1.0)):
    """The hexapod's URDF with a 1 kg arm link on a revolute joint at (0.05, 0, 0.03), CoM 0.2 m along x."""
    root = etree.fromstring(machine_to_urdf(hexapod()).encode())
    body = hexapod().body.name
    root.append(etree.fromstring(
        f'<joint name="arm_yaw" type="revolute"><parent link="{body}"/><child link="arm"/>'
        f'<origin xyz="0.05 0 0.03" rpy="0 0 0"/><axis xyz="{" ".join(map(str, q_lock_axis))}"/>'
        '<limit lower="-3" upper="3" effort="5" velocity="3"/></joint>'))
    root.append(etree.fromstring(
        '<link name="arm"><inertial><origin xyz="0.2 0 0"/><mass value="1.0"/>'
        '<inertia ixx="0.001" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial></link>'))
    return etree.tostring(root)


def test_an_unlocked_arm_is_refused_with_the_way_out():
    with pytest.raises(URDFError, match=r"arm_yaw.*1 moving joints.*lock its joints: lock = \{arm_yaw = 0.0"):
        load_urdf_string(_with_arm())


@pytest.mark.parametrize("q", [0.0, np.pi / 2, -0.7])
def test_locked_arm_is_merged_into_the_body_at_its_angle(q):
    m0 = hexapod()
    m = load_urdf_string(_with_arm(), locked={"arm_yaw": q})
    assert m.leg_names == m0.leg_names and m.total_mass == pytest.approx(m0.total_mass + 1.0)
    arm_com = np.array([0.05, 0, 0.03]) + axis_angle(np.array([0, 0, 1.0]), q) @ np.array([0.2, 0, 0])
    want = (m0.body.mass * np.asarray(m0.body.inertial.com) + arm_com) / (m0.body.mass + 1.0)
    np.testing.assert_allclose(m.body.inertial.com, want, atol=1e-12)
    assert m.legs == m0.legs


def test_lock_errors_name_the_joint():
    with pytest.raises(URDFError, match=r"no joint named 'elbow'.*moving joints: .*arm_yaw"):
        load_urdf_string(_with_arm(), locked={"elbow": 0.0})
    with pytest.raises(URDFError, match=r"'arm_yaw' must be a finite number"):
        load_urdf_string(_with_arm(), locked={"arm_yaw": float("nan")})


def test_b1_with_z1_arm_walks_once_the_arm_is_locked():
    path = example_robot_data_path("b1_description/urdf/b1-z1.urdf")
    with pytest.raises(URDFError, match="lock its joints"):
        load_urdf(path)
    m = load_urdf(path, locked=ARM)
    b1 = load_urdf(example_robot_data_path("b1_description/urdf/b1.urdf"))
    root = etree.parse(str(path)).getroot()
    total = sum(float(i.find("mass").get("value")) for i in root.iter("inertial"))
    assert m.leg_names == b1.leg_names and m.total_mass == pytest.approx(total, rel=1e-12)
    assert m.total_mass - b1.total_mass > 1.0  # the arm's mass is carried by the body
    assert m.legs == b1.legs


def test_lock_in_a_machine_table(tmp_path):
    table = {"urdf": "example-robot-data:b1_description/urdf/b1-z1.urdf", "lock": ARM}
    m = machine_from_table(table, tmp_path / "p.toml")
    assert m.n_legs == 4
    with pytest.raises(ProblemFileError, match=r"key 'machine.lock.joint2'"):
        machine_from_table({**table, "lock": {**ARM, "joint2": "up"}}, tmp_path / "p.toml")
    with pytest.raises(ProblemFileError, match=r"key 'machine.lock'.*only together with 'urdf'"):
        machine_from_table({**hexapod_table(), "lock": ARM}, tmp_path / "p.toml")


def hexapod_table():
    from gaitopt.machine import machine_to_table

    return machine_to_table(hexapod())


@pytest.mark.parametrize("which", ["hexapod_tripod", "paper_example", "quadruped_crawl"])
def test_exported_urdf_has_shapes_a_viewer_shows(which, tmp_path):
    """Every link of the export has a visual and a collision shape; the scene a URDF library builds from
    them covers every foot, and the machine reads back unchanged."""
    import yourdfpy

    from gaitopt import cli
    from gaitopt.results.animation import skeleton

    out = tmp_path / "m.urdf"
    assert cli.main(["export-urdf", f"problems/{which}.toml", "-o", str(out)]) == 0
    root = etree.parse(str(out)).getroot()
    for link in root.findall("link"):
        assert link.find("visual/geometry") is not None and link.find("collision/geometry") is not None, \
            link.get("name")
    m = gaitopt.load_machine(out)
    assert m == gaitopt.load_machine(f"problems/{which}.toml")
    u = yourdfpy.URDF.load(str(out), build_scene_graph=True, load_meshes=True)
    lo, hi = u.scene.bounds
    pts = skeleton(m, np.zeros(3), np.eye(3), np.zeros((m.n_legs, 3))).reshape(-1, 3)
    feet = pts.reshape(m.n_legs, -1, 3)[:, -1]
    assert np.all(feet >= lo - 1e-9) and np.all(feet <= hi + 1e-9)
    extent = pts.max(axis=0) - pts.min(axis=0)  # the stick figure's box: no shape far off the machine
    assert np.all(hi - lo < extent + 0.25 * extent.max())


def test_foot_spheres_put_the_contact_at_the_sphere_tip(tmp_path):
    path = example_robot_data_path("go1_description/urdf/go1.urdf")
    plain, tips = load_urdf(path), load_urdf(path, foot_spheres=True)
    root = etree.parse(str(path)).getroot()
    radius = float(root.find("link[@name='FR_foot']/collision/geometry/sphere").get("radius"))
    assert radius == 0.02
    for a, b in zip(plain.legs, tips.legs):
        c, t = np.asarray(a.foot), np.asarray(b.foot)
        np.testing.assert_allclose(np.linalg.norm(t - c), radius, rtol=1e-12)  # one radius further
        np.testing.assert_allclose(np.cross(t, c), 0.0, atol=1e-15)  # along the shin
        assert np.linalg.norm(t) > np.linalg.norm(c)
    assert tips.total_mass == plain.total_mass
    m = machine_from_table({"urdf": "example-robot-data:go1_description/urdf/go1.urdf", "foot_spheres": True},
                           tmp_path / "p.toml")
    assert m == tips
    with pytest.raises(URDFError, match="no leg's foot point is the centre of a collision sphere"):
        load_urdf_string(machine_to_urdf(hexapod()).replace("<sphere", "<box size='1 1 1'/><x").replace(
            "<x radius", "<x r"), foot_spheres=True)
