"""Locking joints of a URDF: a robot with an arm (or a gripper, a head) becomes a walking machine.

A locked joint is turned into a fixed joint at a given position: its origin becomes
``T(origin) @ motion(q)`` (a rotation by q about the axis for a revolute or continuous
joint, a translation by q along it for a prismatic joint), so the links it carried are
merged into the body (their masses and inertias included) at that pose. Used by
:func:`gaitopt.machine.urdf.load_urdf` (``locked=``) and the ``lock`` key of a
``[machine]`` table.
"""
from __future__ import annotations

import math

import numpy as np

from ..conventions import axis_angle, matrix_to_rpy, rpy_to_matrix
from ..errors import URDFError

__all__ = ["lock_joints"]

_MOVING = ("revolute", "continuous", "prismatic")
#: Child elements of a moving joint that a fixed joint does not have.
_DROPPED = ("axis", "limit", "dynamics", "mimic", "safety_controller", "calibration")


def _vector(text, default):
    if text is None:
        return np.array(default, dtype=float)
    return np.array([float(v) for v in text.split()], dtype=float)


def lock_joints(root, locked: dict, file=None) -> list:
    """Turn the named moving joints of a URDF tree into fixed joints, in place.

    Parameters
    ----------
    root : lxml element
        The ``<robot>`` element.
    locked : dict
        ``{joint_name: position}``, position in rad (revolute, continuous) or m (prismatic).
    file : optional
        Named in errors.

    Returns
    -------
    list of str
        The joints locked, in document order.

    Raises
    ------
    URDFError
        An unknown joint (the moving joints are listed), a joint that is not moving,
        a position that is not a finite number, or a malformed origin or axis.
    """
    locked = dict(locked or {})
    for name, q in locked.items():
        if isinstance(q, bool) or not isinstance(q, (int, float)) or not math.isfinite(q):
            raise URDFError(f"lock: the position of joint '{name}' must be a finite number (rad or m), "
                            f"got {q!r}", file=file)
    joints = {j.get("name"): j for j in root.findall("joint")}
    unknown = sorted(set(locked) - set(joints))
    if unknown:
        moving = [n for n, j in joints.items() if j.get("type") in _MOVING]
        raise URDFError(f"lock: no joint named {', '.join(map(repr, unknown))} (moving joints: "
                        f"{', '.join(moving)})", file=file)
    done = []
    for name, j in joints.items():
        if name not in locked:
            continue
        kind = j.get("type")
        if kind not in _MOVING:
            raise URDFError(f"lock: joint '{name}' is {kind}, not a moving joint", file=file)
        origin = j.find("origin")
        axis = j.find("axis")
        try:
            xyz = _vector(None if origin is None else origin.get("xyz"), (0.0, 0.0, 0.0))
            rpy = _vector(None if origin is None else origin.get("rpy"), (0.0, 0.0, 0.0))
            a = _vector(None if axis is None else axis.get("xyz"), (1.0, 0.0, 0.0))
        except ValueError:
            raise URDFError(f"lock: joint '{name}' has a malformed origin or axis", file=file) from None
        if xyz.shape != (3,) or rpy.shape != (3,) or a.shape != (3,) or not np.linalg.norm(a) > 0:
            raise URDFError(f"lock: joint '{name}' has a malformed origin or axis", file=file)
        a = a / np.linalg.norm(a)
        q = float(locked[name])
        R = rpy_to_matrix(rpy)
        if kind == "prismatic":
            p, R2 = xyz + R @ (q * a), R
        else:
            p, R2 = xyz, R @ axis_angle(a, q)
        for tag in _DROPPED:
            for child in j.findall(tag):
                j.remove(child)
        if origin is None:
            origin = j.makeelement("origin", {})
            j.insert(0, origin)
        origin.set("xyz", " ".join(repr(float(v)) for v in p))
        origin.set("rpy", " ".join(repr(float(v)) for v in matrix_to_rpy(R2)))
        j.set("type", "fixed")
        done.append(name)
    return done
