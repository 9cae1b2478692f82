"""Recursive kinematics of the body and the legs, built symbolically in CasADi.

The state vector ``x`` (see :meth:`gaitopt.State.to_vector`) is
``[p(3), R(9, column-major), V(3), omega(3), W(3), eps(3), q(3N), dq(3N), ddq(3N)]``.

The recursion follows the paper's Section 2, body outwards. For joint i of leg
j, with parent quantities (index i-1, the body for i = 1) and the joint axis
``p_ji`` in the world frame::

    omega_ji = omega_j,i-1 + delta_ji dq_ji p_ji
    eps_ji   = eps_j,i-1 + delta_ji ddq_ji p_ji + omega_j,i-1 x omega_ji

Frame origins are carried by the usual transfer formulas. A suspension point
fixed in the body has ``W + eps x r + omega x (omega x r)`` (the text's extra
``2 omega x V`` is a misprint); a point carried along a prismatic axis adds the
Coriolis term ``2 omega x (dq p)`` and ``ddq p``.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache
from typing import Any

import casadi as ca

from ..conventions import ca_axis_angle
from ..machine.model import Machine
from .state import N_BASE, state_size, state_slices  # noqa: F401 (N_BASE, state_size: the layout's, used here too)


def split_state(x, n_legs: int) -> dict:
    """Named slices of a (symbolic) state vector (:func:`gaitopt.mechanics.state.state_slices`); R as (3, 3),
    q, dq, ddq as (3, N), column j = leg j."""
    sl = state_slices(n_legs)
    out = {name: x[sl[name]] for name in ("p", "V", "omega", "W", "eps")}
    out["R"] = ca.reshape(x[sl["R"]], 3, 3)
    for name in ("q", "dq", "ddq"):
        out[name] = ca.reshape(x[sl[name]], 3, n_legs)
    return out


@dataclass
class Frame:
    """Symbolic motion of a link frame: rotation, origin and their derivatives (world frame)."""

    R: Any
    o: Any
    v: Any
    a: Any
    omega: Any
    eps: Any

    def point(self, r_local):
        """Position, velocity and acceleration of a point fixed in this frame."""
        r = ca.mtimes(self.R, ca.DM(r_local))
        w = self.omega
        return (self.o + r, self.v + ca.cross(w, r),
                self.a + ca.cross(self.eps, r) + ca.cross(w, ca.cross(w, r)))


@dataclass
class LegMotion:
    """Symbolic motion of one leg: per joint i the axis p_ji, the axis point O_ji, the link frames."""

    axes: list
    axis_points: list
    frames: list
    com: list
    com_vel: list
    com_acc: list
    foot: tuple


def joint_step(parent: Frame, joint, q, dq, ddq) -> tuple:
    """One step of the recursion across ``joint``: returns (child Frame, world axis p_ji, axis point O_ji)."""
    R_fixed = ca.mtimes(parent.R, ca.DM(joint.origin_rotation))
    o_fixed, v_fixed, a_fixed = parent.point(joint.origin_xyz)
    p = ca.mtimes(R_fixed, ca.DM(joint.axis_array))
    w0, e0 = parent.omega, parent.eps
    if joint.revolute:
        R = ca.mtimes(R_fixed, ca_axis_angle(joint.axis_array, q))
        omega = w0 + dq * p
        eps = e0 + ddq * p + ca.cross(w0, omega)
        child = Frame(R, o_fixed, v_fixed, a_fixed, omega, eps)
    else:
        s = q * p
        child = Frame(R_fixed, o_fixed + s,
                      v_fixed + ca.cross(w0, s) + dq * p,
                      a_fixed + ca.cross(e0, s) + ca.cross(w0, ca.cross(w0, s))
                      + 2 * ca.cross(w0, dq * p) + ddq * p,
                      w0, e0)
    return child, p, o_fixed


def body_frame(s: dict) -> Frame:
    return Frame(s["R"], s["p"], s["V"], s["W"], s["omega"], s["eps"])


def leg_motion(base: Frame, leg, q, dq, ddq) -> LegMotion:
    """Run the recursion along one leg (q, dq, ddq: 3 symbolic scalars each)."""
    frame = base
    axes, pts, frames, com, comv, coma = [], [], [], [], [], []
    for i, (joint, link) in enumerate(zip(leg.joints, leg.links)):
        frame, p, o = joint_step(frame, joint, q[i], dq[i], ddq[i])
        axes.append(p)
        pts.append(o)
        frames.append(frame)
        c, cv, caa = frame.point(link.inertial.com)
        com.append(c)
        comv.append(cv)
        coma.append(caa)
    return LegMotion(axes, pts, frames, com, comv, coma, frame.point(leg.foot))


def forward(machine: Machine, x):
    """All symbolic motion quantities for state ``x``: (state slices, body Frame, body CoM (pos, vel, acc), legs)."""
    s = split_state(x, machine.n_legs)
    base = body_frame(s)
    body_com = base.point(machine.body.inertial.com)
    legs = [leg_motion(base, leg, s["q"][:, j], s["dq"][:, j], s["ddq"][:, j])
            for j, leg in enumerate(machine.legs)]
    return s, base, body_com, legs


def kinematics_function(machine: Machine) -> ca.Function:
    """Named ``casadi.Function`` "kinematics" of one machine.

    Input ``x`` (24 + 9N). Outputs (world frame; column ``3 j + i`` is joint/link
    i of leg j, column ``j`` is leg j):

    - ``foot_pos``, ``foot_vel``, ``foot_acc`` (3, N): the contact points O_tj;
    - ``link_omega``, ``link_eps`` (3, 3N): omega_ji and eps_ji;
    - ``link_com``, ``link_com_vel``, ``link_com_acc`` (3, 3N): C_ji and its motion (W_ji);
    - ``joint_axis`` (3, 3N): p_ji; ``joint_point`` (3, 3N): O_ji, a point on the axis;
    - ``body_com``, ``body_com_acc`` (3, 1): C_1 and W of the body's centre of mass.
    """
    x = ca.SX.sym("x", state_size(machine.n_legs))
    _, base, body_com, legs = forward(machine, x)
    cat = lambda f: ca.horzcat(*[v for lm in legs for v in f(lm)])
    outs = {
        "foot_pos": ca.horzcat(*[lm.foot[0] for lm in legs]),
        "foot_vel": ca.horzcat(*[lm.foot[1] for lm in legs]),
        "foot_acc": ca.horzcat(*[lm.foot[2] for lm in legs]),
        "link_omega": cat(lambda lm: [f.omega for f in lm.frames]),
        "link_eps": cat(lambda lm: [f.eps for f in lm.frames]),
        "link_com": cat(lambda lm: lm.com),
        "link_com_vel": cat(lambda lm: lm.com_vel),
        "link_com_acc": cat(lambda lm: lm.com_acc),
        "joint_axis": cat(lambda lm: lm.axes),
        "joint_point": cat(lambda lm: lm.axis_points),
        "body_com": body_com[0],
        "body_com_acc": body_com[2],
    }
    return ca.Function("kinematics", [x], list(outs.values()), ["x"], list(outs.keys()))


@lru_cache(maxsize=8)  # a machine is frozen: built once (inverse kinematics of every solve)
def foot_position_function(machine: Machine) -> ca.Function:
    """``foot_pos(p, rpy, q) -> (3, N)``: foot positions from base position, URDF roll-pitch-yaw and q (3, N).

    Used by inverse kinematics and foothold constraints.
    """
    from ..conventions import ca_rpy_to_matrix

    n = machine.n_legs
    p, rpy, q = ca.SX.sym("p", 3), ca.SX.sym("rpy", 3), ca.SX.sym("q", 3, n)
    R = ca_rpy_to_matrix(rpy)
    z = ca.SX.zeros(3)
    base = Frame(R, p, z, z, z, z)
    feet = []
    for j, leg in enumerate(machine.legs):
        frame = base
        for i, joint in enumerate(leg.joints):
            frame, _, _ = joint_step(frame, joint, q[i, j], 0, 0)
        feet.append(frame.o + ca.mtimes(frame.R, ca.DM(leg.foot)))
    return ca.Function("foot_pos", [p, rpy, q], [ca.horzcat(*feet)], ["p", "rpy", "q"], ["foot_pos"])

