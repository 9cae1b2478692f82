"""Feet with a collision sphere: the contact point at the sphere's tip instead of its centre.

Many quadruped URDFs end each leg in a foot link whose collision shape is a sphere
(the Go1's and A1's of radius 2 cm). Read as a point foot, the contact point is the
sphere's centre, 2 cm above the ground the robot actually touches. With
``foot_spheres`` the contact point is moved to the point of the sphere farthest from
the third joint, i.e. the centre offset by the radius along the shin (from the third
link's origin through the centre). For a leg standing with a roughly vertical shin,
as walking quadrupeds do, that is the sphere's lowest point; the rolling of the
sphere as the shin tilts (a few millimetres at +-0.3 rad) is neglected, the foot
stays a fixed point of the third link as the paper's model requires.
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..conventions import rpy_to_matrix
from ..errors import URDFError

__all__ = ["sphere_tips"]


def _tf(el) -> np.ndarray:
    T = np.eye(4)
    if el is not None:
        T[:3, :3] = rpy_to_matrix([float(v) for v in (el.get("rpy") or "0 0 0").split()])
        T[:3, 3] = [float(v) for v in (el.get("xyz") or "0 0 0").split()]
    return T


def sphere_tips(root, machine, file=None):
    """``machine`` with each leg's foot moved to the tip of the collision sphere at its foot.

    Parameters
    ----------
    root : lxml element
        The ``<robot>`` element the machine was read from.
    machine : Machine
    file : optional
        Named in errors.

    Returns
    -------
    Machine
        Legs whose foot point is the centre of a collision sphere of a link fixed to the
        third link get ``centre + radius * centre / |centre|`` (third-link frame); others
        keep their foot.

    Raises
    ------
    URDFError
        ``foot_spheres`` was asked for but no leg has a collision sphere at its foot.
    """
    children = {}
    for j in root.findall("joint"):
        if j.get("type") == "fixed" and j.find("parent") is not None and j.find("child") is not None:
            children.setdefault(j.find("parent").get("link"), []).append(j)
    links = {ln.get("name"): ln for ln in root.findall("link")}
    legs, moved = [], 0
    for leg in machine.legs:
        frames, stack = {leg.links[2].name: np.eye(4)}, [leg.links[2].name]
        while stack:
            name = stack.pop()
            for j in children.get(name, []):
                child = j.find("child").get("link")
                frames[child] = frames[name] @ _tf(j.find("origin"))
                stack.append(child)
        best = None
        for name, T in frames.items():
            for col in (links[name].findall("collision") if name in links else []):
                sphere = col.find("geometry/sphere")
                if sphere is None:
                    continue
                c = (T @ _tf(col.find("origin")))[:3, 3]
                d = float(np.linalg.norm(c - leg.foot_array))
                if d < 1e-9 and (best is None or d < best[0]):
                    best = (d, c, float(sphere.get("radius")))
        if best is None or np.linalg.norm(best[1]) < 1e-9:
            legs.append(leg)
            continue
        _, c, r = best
        legs.append(dataclasses.replace(leg, foot=tuple(float(v) for v in c + r * c / np.linalg.norm(c))))
        moved += 1
    if moved == 0:
        raise URDFError("foot_spheres: no leg's foot point is the centre of a collision sphere", file=file)
    return dataclasses.replace(machine, legs=tuple(legs))
