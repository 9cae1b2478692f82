"""The conventions of gaitopt, in one place.

- SI units; angles in radians.
- World frame: Z up, gravity ``(0, 0, -9.81)`` m/s^2 by default. Gravity is a
  vector of the machine, so a Y-up machine (the paper's example) just sets it.
- Rotations in the API are world-from-body matrices ``R`` (a vector ``v_b`` in
  body coordinates is ``R @ v_b`` in the world). In files they are roll-pitch-yaw
  in the URDF convention: ``R = Rz(yaw) @ Ry(pitch) @ Rx(roll)``.
- Joint frames follow URDF: a joint's ``origin`` places the child link frame in
  the parent link frame at q = 0; the joint ``axis`` is expressed in the child
  frame; a revolute joint rotates the child frame about that axis by q, a
  prismatic joint translates it along the axis by q.
- Legs keep the machine's order; joints run from the body outwards (index 0, 1,
  2 here are the paper's i = 1, 2, 3).
- GDF (generalised driving force): a force along a prismatic axis [N] or a
  torque about a revolute axis [N m]. Sign as in the paper: ``Q = H - e^T F``
  where F is the force of the ground on the foot.
"""
from __future__ import annotations

import numpy as np

GRAVITY_DEFAULT = (0.0, 0.0, -9.81)
REVOLUTE = "revolute"
PRISMATIC = "prismatic"
JOINT_KINDS = (REVOLUTE, PRISMATIC)
#: Relative tolerance under which a leg basis determinant counts as singular.
SINGULAR_TOL = 1e-6
#: Normalised three-support determinant under which feet count as collinear.
BASIS_TOL = 1e-6
#: Two gait-phase events closer than this (in cycles, or relative to the period) are one event.
PHASE_TOL = 1e-12


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[1.0, 0, 0], [0, c, -s], [0, s, c]])


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, 0, s], [0, 1.0, 0], [-s, 0, c]])


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    return np.array([[c, -s, 0], [s, c, 0], [0, 0, 1.0]])


def rpy_to_matrix(rpy) -> np.ndarray:
    """World-from-body matrix of URDF roll-pitch-yaw: ``Rz(y) Ry(p) Rx(r)``."""
    r, p, y = (float(v) for v in rpy)
    return rot_z(y) @ rot_y(p) @ rot_x(r)


def matrix_to_rpy(R) -> np.ndarray:
    """Inverse of :func:`rpy_to_matrix` (pitch in [-pi/2, pi/2])."""
    R = np.asarray(R, dtype=float)
    pitch = np.arctan2(-R[2, 0], np.hypot(R[0, 0], R[1, 0]))
    if abs(np.cos(pitch)) < 1e-10:  # gimbal lock: put everything in yaw
        return np.array([0.0, pitch, np.arctan2(-R[0, 1], R[1, 1])])
    return np.array([np.arctan2(R[2, 1], R[2, 2]), pitch, np.arctan2(R[1, 0], R[0, 0])])


def axis_angle(axis, angle) -> np.ndarray:
    """Rotation by ``angle`` about the unit ``axis`` (Rodrigues)."""
    k = np.asarray(axis, dtype=float)
    K = skew(k)
    return np.eye(3) + np.sin(angle) * K + (1 - np.cos(angle)) * (K @ K)


def skew(v) -> np.ndarray:
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


# --- symbolic twins (CasADi), used only inside builders -----------------------

def ca_rpy_to_matrix(rpy):
    """CasADi version of :func:`rpy_to_matrix` for a 3-vector expression."""
    import casadi as ca

    r, p, y = rpy[0], rpy[1], rpy[2]
    cr, sr, cp, sp, cy, sy = ca.cos(r), ca.sin(r), ca.cos(p), ca.sin(p), ca.cos(y), ca.sin(y)
    return ca.vertcat(
        ca.horzcat(cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr),
        ca.horzcat(sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr),
        ca.horzcat(-sp, cp * sr, cp * cr),
    )


def ca_axis_angle(axis, angle):
    """CasADi Rodrigues rotation about a constant unit axis by an expression."""
    import casadi as ca

    K = ca.DM(skew(axis))
    return ca.DM.eye(3) + ca.sin(angle) * K + (1 - ca.cos(angle)) * (K @ K)


def rpy_rates_matrix(rpy):
    """Matrix T(rpy) with world angular velocity ``omega = T @ d(rpy)/dt`` (URDF rpy)."""
    import casadi as ca

    is_sym = isinstance(rpy, (ca.SX, ca.MX))
    cos, sin = (ca.cos, ca.sin) if is_sym else (np.cos, np.sin)
    p, y = rpy[1], rpy[2]
    rows = [
        [cos(y) * cos(p), -sin(y), 0],
        [sin(y) * cos(p), cos(y), 0],
        [-sin(p), 0, 1],
    ]
    if is_sym:
        return ca.vertcat(*[ca.horzcat(*r) for r in rows])
    return np.array(rows, dtype=float)
