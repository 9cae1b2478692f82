"""Write a :class:`~gaitopt.machine.model.Machine` as URDF.

URDF cannot express gravity; :func:`machine_to_urdf` writes it as a comment
and as a ``<gaitopt gravity="x y z">`` element, together with one
``<leg name=... first_joint=...>`` element per leg so that leg names survive a
round trip (:func:`gaitopt.machine.urdf.load_urdf` reads that element back).
"""
from __future__ import annotations

import numpy as np
from lxml import etree

from ..conventions import matrix_to_rpy
from .model import Inertial, Machine

__all__ = ["machine_to_urdf"]


def _num(v) -> str:
    return repr(float(v))


def _vec(v) -> str:
    return " ".join(_num(x) for x in v)


def _inertial_el(parent, inertial: Inertial):
    if inertial.mass == 0.0 and not np.any(inertial.inertia_array):
        return
    el = etree.SubElement(parent, "inertial")
    etree.SubElement(el, "origin", xyz=_vec(inertial.com), rpy="0.0 0.0 0.0")
    etree.SubElement(el, "mass", value=_num(inertial.mass))
    I = inertial.inertia
    etree.SubElement(el, "inertia", ixx=_num(I[0][0]), ixy=_num(I[0][1]), ixz=_num(I[0][2]),
                     iyy=_num(I[1][1]), iyz=_num(I[1][2]), izz=_num(I[2][2]))


def _along(d) -> np.ndarray:
    """A rotation whose z axis is the direction of ``d`` (URDF cylinders lie along their z axis)."""
    z = np.asarray(d, float) / np.linalg.norm(d)
    x = np.cross([0.0, 1.0, 0.0] if abs(z[1]) < 0.9 else [1.0, 0.0, 0.0], z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def _shape(link_el, geometry: str, attrs: dict, xyz=(0.0, 0.0, 0.0), rpy=(0.0, 0.0, 0.0), material=None):
    """The same <visual> and <collision> shape in a link."""
    for tag in ("visual", "collision"):
        el = etree.SubElement(link_el, tag)
        etree.SubElement(el, "origin", xyz=_vec(xyz), rpy=_vec(rpy))
        etree.SubElement(etree.SubElement(el, "geometry"), geometry, **attrs)
        if tag == "visual" and material:
            etree.SubElement(el, "material", name=material)


def _segment(link_el, end, radius, material):
    """A cylinder from the link frame's origin to ``end`` [m, link frame] (nothing if too short)."""
    end = np.asarray(end, float)
    length = float(np.linalg.norm(end))
    if length < 1e-6:
        # a link without extent: a small sphere shows where it is
        _shape(link_el, "sphere", {"radius": _num(radius)}, material=material)
        return
    _shape(link_el, "cylinder", {"radius": _num(radius), "length": _num(length)}, xyz=end / 2,
           rpy=matrix_to_rpy(_along(end)), material=material)


def _sizes(machine: Machine):
    """(leg-segment radius, foot radius, body box half-size (3,)) [m], from the machine's dimensions."""
    hips = np.array([leg.joints[0].origin_xyz for leg in machine.legs], float)
    reach = [sum(float(np.linalg.norm(v)) for v in (leg.joints[1].origin_xyz, leg.joints[2].origin_xyz, leg.foot))
             for leg in machine.legs]
    r = max(0.004, 0.04 * float(np.mean(reach)))
    span = hips.max(axis=0) - hips.min(axis=0)
    half = np.maximum(span / 2, 0.25 * max(float(span.max()), 4 * r))
    half[np.argmin(span)] = 0.08 * float(span.max()) + r  # a flat body
    return r, 1.25 * r, half, (hips.max(axis=0) + hips.min(axis=0)) / 2


def _unique(name, used):
    out, k = name, 1
    while out in used:
        out, k = f"{name}_{k}", k + 1
    used.add(out)
    return out


def machine_to_urdf(machine: Machine) -> str:
    """An equivalent URDF document of ``machine``.

    The body link is ``machine.body.name``; each leg's three joints and links keep
    their names, origins, axes, limits and inertials, and the foot is a fixed joint
    ``<leg>_foot_joint`` to a massless link ``<leg>_foot`` placed at the foot point.
    Every link has the same simple shape as ``<visual>`` and ``<collision>`` so that
    URDF viewers show the machine: a box over the hips for the body, a cylinder from
    each joint to the next (the last one to the foot), a sphere at each foot; sizes
    follow the machine's dimensions (shapes for display, not measured geometry).
    Revolute joints without position limits are written as ``continuous``; an
    unknown velocity or effort limit is written as 0. Gravity, which URDF cannot
    express, is written as a comment and as ``<gaitopt gravity="x y z">``, which
    also lists the leg names (read back by :func:`load_urdf`).

    Parameters
    ----------
    machine : Machine

    Returns
    -------
    str
        The URDF document (UTF-8 XML with declaration).
    """
    robot = etree.Element("robot", name=machine.name)
    g = machine.gravity
    robot.append(etree.Comment(f" gravity [m/s^2] in the world frame: {_vec(g)} (see <gaitopt>) "))
    meta = etree.SubElement(robot, "gaitopt", gravity=_vec(g))
    for leg in machine.legs:
        etree.SubElement(meta, "leg", name=leg.name, first_joint=leg.joints[0].name)
    used_links = {machine.body.name} | {k.name for leg in machine.legs for k in leg.links}
    used_joints = set(machine.joint_names)
    for name, rgba in (("gaitopt_body", "0.35 0.4 0.45 1"), ("gaitopt_leg", "0.85 0.5 0.15 1"),
                       ("gaitopt_foot", "0.1 0.1 0.1 1")):
        etree.SubElement(etree.SubElement(robot, "material", name=name), "color", rgba=rgba)
    radius, foot_radius, half, centre = _sizes(machine)
    body = etree.SubElement(robot, "link", name=machine.body.name)
    _inertial_el(body, machine.body.inertial)
    _shape(body, "box", {"size": _vec(2 * half)}, xyz=centre, material="gaitopt_body")
    for leg in machine.legs:
        parent = machine.body.name
        ends = [leg.joints[1].origin_xyz, leg.joints[2].origin_xyz, leg.foot]
        for joint, link, end in zip(leg.joints, leg.links, ends):
            link_el = etree.SubElement(robot, "link", name=link.name)
            _inertial_el(link_el, link.inertial)
            _segment(link_el, end, radius, "gaitopt_leg")
            free = joint.revolute and joint.lower is None and joint.upper is None
            el = etree.SubElement(robot, "joint", name=joint.name, type="continuous" if free else joint.kind)
            etree.SubElement(el, "parent", link=parent)
            etree.SubElement(el, "child", link=link.name)
            etree.SubElement(el, "origin", xyz=_vec(joint.origin_xyz), rpy=_vec(joint.origin_rpy))
            etree.SubElement(el, "axis", xyz=_vec(joint.axis))
            lim = {"effort": _num(joint.effort or 0.0), "velocity": _num(joint.velocity or 0.0)}
            for attr in ("lower", "upper"):
                if getattr(joint, attr) is not None and not free:
                    lim[attr] = _num(getattr(joint, attr))
            etree.SubElement(el, "limit", **lim)
            parent = link.name
        foot = _unique(f"{leg.name}_foot", used_links)
        _shape(etree.SubElement(robot, "link", name=foot), "sphere", {"radius": _num(foot_radius)},
               material="gaitopt_foot")
        el = etree.SubElement(robot, "joint", name=_unique(f"{leg.name}_foot_joint", used_joints), type="fixed")
        etree.SubElement(el, "parent", link=parent)
        etree.SubElement(el, "child", link=foot)
        etree.SubElement(el, "origin", xyz=_vec(leg.foot), rpy="0.0 0.0 0.0")
    return etree.tostring(robot, pretty_print=True, xml_declaration=True, encoding="UTF-8").decode("utf-8")


