"""Generators of standard machines: robots are data, produced by functions.

- :func:`hexapod`: a revolute hexapod (coxa yaw, femur and tibia pitch), of a
  realistic size and mass for a 5 kg research hexapod.
- :func:`cartesian_hexapod`: the paper's Section 5 machine, three prismatic
  joints along the body axes in every leg (Y up in the paper).
- :func:`mixed_hexapod`: revolute yaw and pitch, then a prismatic (telescopic) shank.
"""
from __future__ import annotations

import numpy as np

from ..conventions import PRISMATIC, REVOLUTE
from .model import Inertial, Joint, Leg, Link, Machine

HEXAPOD_LEGS = ("RF", "RM", "RH", "LF", "LM", "LH")


def box_inertial(mass, size, com=(0.0, 0.0, 0.0)) -> Inertial:
    """Inertial of a uniform box of ``size`` (x, y, z) [m] centred at ``com``."""
    x, y, z = size
    k = mass / 12.0
    return Inertial(mass, com, np.diag([k * (y * y + z * z), k * (x * x + z * z), k * (x * x + y * y)]))


def rod_inertial(mass, length, radius=0.01, axis=0) -> Inertial:
    """Inertial of a rod of ``length`` along link axis ``axis`` (0=x, 1=y, 2=z), from the origin."""
    size = [2 * radius] * 3
    size[axis] = length
    com = [0.0, 0.0, 0.0]
    com[axis] = length / 2
    return box_inertial(mass, size, com)


def _hexapod_mounts(length, width):
    """(name, x, y, yaw) of six hip mounts on a rectangular body, legs R* then L*."""
    xs = (length / 2, 0.0, -length / 2)
    out = []
    for side, sgn in (("R", -1.0), ("L", 1.0)):
        for name, x, yaw in zip(("F", "M", "H"), xs, (np.pi / 4, np.pi / 2, 3 * np.pi / 4)):
            out.append((side + name, x, sgn * width / 2, sgn * yaw))
    return out


def hexapod(*, body_mass=3.0, body_size=(0.40, 0.20, 0.08), coxa=(0.05, 0.08), femur=(0.10, 0.15),
            tibia=(0.15, 0.12), effort=(6.0, 6.0, 6.0), velocity=6.0, gravity=(0.0, 0.0, -9.81),
            name="hexapod") -> Machine:
    """A revolute hexapod (coxa yaw, femur pitch, tibia pitch); ``coxa`` etc. are (length m, mass kg).

    Positive femur and tibia angles lift the link. The foot is the tibia's tip.
    """
    legs = []
    for leg, x, y, yaw in _hexapod_mounts(body_size[0], body_size[1]):
        j1 = Joint(f"{leg}_coxa", REVOLUTE, (0, 0, 1), (x, y, 0.0), (0, 0, yaw),
                   -1.0, 1.0, velocity, effort[0])
        j2 = Joint(f"{leg}_femur", REVOLUTE, (0, -1, 0), (coxa[0], 0, 0), (0, 0, 0),
                   -1.6, 1.6, velocity, effort[1])
        j3 = Joint(f"{leg}_tibia", REVOLUTE, (0, -1, 0), (femur[0], 0, 0), (0, 0, 0),
                   -2.6, -0.4, velocity, effort[2])
        links = (Link(f"{leg}_coxa_link", rod_inertial(coxa[1], coxa[0])),
                 Link(f"{leg}_femur_link", rod_inertial(femur[1], femur[0])),
                 Link(f"{leg}_tibia_link", rod_inertial(tibia[1], tibia[0])))
        legs.append(Leg(leg, (j1, j2, j3), links, (tibia[0], 0.0, 0.0)))
    body = Link("body", box_inertial(body_mass, body_size))
    return Machine(name, body, tuple(legs), gravity)


def cartesian_hexapod(*, up="z", body_mass=4.0, body_size=(0.6, 0.3, 0.1), link_masses=(0.3, 0.25, 0.2),
                      effort=(200.0, 200.0, 200.0), name="cartesian_hexapod") -> Machine:
    """The paper's machine: each leg has three prismatic joints along body axes.

    With ``up="y"`` (the paper's frame: X forward, Y up, Z to the right) the
    axes are p_j1 = +-k_1 (lateral), p_j2 = +-i_1 (longitudinal), p_j3 = -j_1
    (down), upper sign for the right side, and gravity is (0, -9.81, 0). With
    ``up="z"`` the same machine is expressed Z up, Y to the left.
    """
    if up == "y":
        fwd, lat_right, upv, gravity = np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), np.array([0, 1.0, 0]), (0, -9.81, 0)
    elif up == "z":
        fwd, lat_right, upv, gravity = np.array([1.0, 0, 0]), np.array([0, -1.0, 0]), np.array([0, 0, 1.0]), (0, 0, -9.81)
    else:
        raise ValueError("up must be 'y' or 'z'")
    legs = []
    half_l, half_w = body_size[0] / 2, body_size[1] / 2
    for side, s in (("R", 1.0), ("L", -1.0)):
        for pos, x in (("F", half_l), ("M", 0.0), ("H", -half_l)):
            leg = side + pos
            mount = x * fwd + s * half_w * lat_right
            j1 = Joint(f"{leg}_lateral", PRISMATIC, s * lat_right, mount, (0, 0, 0), -0.05, 0.25, 1.0, effort[0])
            j2 = Joint(f"{leg}_longitudinal", PRISMATIC, s * fwd, s * 0.05 * lat_right, (0, 0, 0), -0.2, 0.2, 1.0, effort[1])
            j3 = Joint(f"{leg}_vertical", PRISMATIC, -upv, (0, 0, 0), (0, 0, 0), 0.0, 0.5, 1.0, effort[2])
            links = tuple(
                Link(f"{leg}_link{i + 1}", box_inertial(m, (0.04, 0.04, 0.04)))
                for i, m in enumerate(link_masses)
            )
            legs.append(Leg(leg, (j1, j2, j3), links, tuple(-0.1 * upv)))
    body = Link("body", box_inertial(body_mass, body_size if up == "z" else (body_size[0], body_size[2], body_size[1])))
    return Machine(name, body, tuple(legs), gravity)


def mixed_hexapod(*, body_mass=3.0, body_size=(0.40, 0.20, 0.08), name="mixed_hexapod") -> Machine:
    """A hexapod with revolute yaw and pitch joints and a prismatic telescopic shank."""
    legs = []
    for leg, x, y, yaw in _hexapod_mounts(body_size[0], body_size[1]):
        j1 = Joint(f"{leg}_yaw", REVOLUTE, (0, 0, 1), (x, y, 0.0), (0, 0, yaw), -1.0, 1.0, 6.0, 8.0)
        j2 = Joint(f"{leg}_pitch", REVOLUTE, (0, -1, 0), (0.05, 0, 0), (0, 0, 0), -1.6, 1.6, 6.0, 8.0)
        j3 = Joint(f"{leg}_shank", PRISMATIC, (1, 0, 0), (0.12, 0, 0), (0, 1.2, 0), 0.0, 0.15, 0.5, 60.0)
        links = (Link(f"{leg}_hip", rod_inertial(0.08, 0.05)),
                 Link(f"{leg}_thigh", rod_inertial(0.15, 0.12)),
                 Link(f"{leg}_shank_link", rod_inertial(0.10, 0.10)))
        legs.append(Leg(leg, (j1, j2, j3), links, (0.10, 0.0, 0.0)))
    return Machine(name, Link("body", box_inertial(body_mass, body_size)), tuple(legs))
