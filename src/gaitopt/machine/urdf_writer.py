"""Write a :class:`~gaitopt.machine.model.Machine` as URDF.

URDF cannot express gravity; :func:`machine_to_urdf` writes it as a comment
and as a ``<gaitopt gravity="x y z">`` element, together with one
``<leg name=... first_joint=...>`` element per leg so that leg names survive a
round trip (:func:`gaitopt.machine.urdf.load_urdf` reads that element back).
"""
from __future__ import annotations

import numpy as np
from lxml import etree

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
    body = etree.SubElement(robot, "link", name=machine.body.name)
    _inertial_el(body, machine.body.inertial)
    for leg in machine.legs:
        parent = machine.body.name
        for joint, link in zip(leg.joints, leg.links):
            _inertial_el(etree.SubElement(robot, "link", name=link.name), link.inertial)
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
        etree.SubElement(robot, "link", name=foot)
        el = etree.SubElement(robot, "joint", name=_unique(f"{leg.name}_foot_joint", used_joints), type="fixed")
        etree.SubElement(el, "parent", link=parent)
        etree.SubElement(el, "child", link=foot)
        etree.SubElement(el, "origin", xyz=_vec(leg.foot), rpy="0.0 0.0 0.0")
    return etree.tostring(robot, pretty_print=True, xml_declaration=True, encoding="UTF-8").decode("utf-8")


