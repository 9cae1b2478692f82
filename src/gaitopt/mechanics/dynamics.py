"""Equations of motion of the machine and the reactions at the feet (paper's Statements 1-2).

Built symbolically in CasADi from :func:`gaitopt.mechanics.kinematics.forward`.

- (1) ``E_01 = m_0 (W - g) + sum_j sum_i m_ji (W_ji - g) - F``: the body
  equations' force side; with the stance reactions, ``E_01 = sum_j F_rj``.
- (2) ``E_11 = m_0 OC_1 x (W - g) + I_c eps + omega x I_c omega + sum_j sum_i
  [m_ji OC_ji x (W_ji - g) + I_ji eps_ji + omega_ji x I_ji omega_ji] - M``:
  the moment side about the world origin O, ``E_11 = sum_j r_0j x F_rj``.
- (3) ``H_ji - Q_ji = e_ji . F_rj`` for a stance leg; ``Q_ji = H_ji`` for a swing leg.
- (4) ``H_ji``: the GDF joint i would need for the motion if the foot touched
  nothing (for a prismatic joint the axial component of the outboard links'
  inertial-and-gravity force; for a revolute one the axial moment about O_ji).
- Leg basis ``e_ji = p_ji`` (prismatic) or ``p_ji x O_jiO_tj`` (revolute): the
  columns of the foot's translational Jacobian.
- Reciprocal basis ``e_j^1 = e_j2 x e_j3 / d_j`` (cyclic), ``d_j = e_j1 . e_j2 x e_j3``.
- (5) ``F_rj = sum_i (H_ji - Q_ji) e_j^i``.

Inertia tensors are taken to the world frame as ``R I R^T``. F and M are the
external force and moment on the body besides gravity and the reactions
(world frame, M about O).
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca

from .kinematics import forward
from .state import state_size, state_slices
from ..machine.model import Machine


def _inertial_terms(m, I_local, R, c, W, omega, eps, g):
    """Force m (W - g) and moment about O of one body: c x m(W - g) + I eps + omega x I omega."""
    # I eps + omega x I omega with I = R I_local R^T, evaluated in link axes (fewer operations)
    Il = ca.sparsify(ca.DM(I_local))
    w_l, e_l = ca.mtimes(R.T, omega), ca.mtimes(R.T, eps)
    Iw = ca.mtimes(Il, w_l)
    f = m * (W - g)
    return f, ca.cross(c, f) + ca.mtimes(R, ca.mtimes(Il, e_l) + ca.cross(w_l, Iw))


def dynamics_expressions(machine: Machine, x, f_ext, m_ext) -> dict:
    """Symbolic E_01, E_11, H, leg bases, reciprocal bases and d_j of a state ``x``.

    Returns a dict of SX expressions; matrices have one column per leg
    (``H``, ``d``, ``d_norm`` = d_j / (|e_j1||e_j2||e_j3|), ``foot``) or per joint (``e``, ``e_recip``: column 3 j + i).
    """
    g = ca.DM(machine.gravity)
    s, base, body_com, legs = forward(machine, x)
    b = machine.body.inertial
    f0, m0 = _inertial_terms(b.mass, b.inertia_array, base.R, body_com[0], body_com[2],
                                base.omega, base.eps, g)
    E01, E11 = f0 - f_ext, m0 - m_ext
    H_cols, e_cols, er_cols, d_list, dn_list, feet = [], [], [], [], [], []
    for leg, lm in zip(machine.legs, legs):
        forces, torques = [], []  # per link: m (W - g), and the moment about O (c x f + I eps + w x I w)
        for i, link in enumerate(leg.links):
            fr = lm.frames[i]
            f, mo = _inertial_terms(link.inertial.mass, link.inertial.inertia_array, fr.R,
                                       lm.com[i], lm.com_acc[i], fr.omega, fr.eps, g)
            forces.append(f)
            torques.append(mo)
            E01 += f
            E11 += mo
        foot = lm.foot[0]
        feet.append(foot)
        H, e = [], []
        for i, joint in enumerate(leg.joints):
            p, o = lm.axes[i], lm.axis_points[i]
            F_out = sum(forces[i:], ca.SX.zeros(3))
            if joint.revolute:
                # moment about O_ji = moment about O - O_ji x force   (eq. (4))
                M_out = sum(torques[i:], ca.SX.zeros(3)) - ca.cross(o, F_out)
                H.append(ca.dot(p, M_out))
                e.append(ca.cross(p, foot - o))
            else:
                H.append(ca.dot(p, F_out))
                e.append(p)
        d = ca.dot(e[0], ca.cross(e[1], e[2]))
        dn_list.append(d / (ca.norm_2(e[0]) * ca.norm_2(e[1]) * ca.norm_2(e[2])))
        H_cols.append(ca.vertcat(*H))
        e_cols += e
        er_cols += [ca.cross(e[1], e[2]) / d, ca.cross(e[2], e[0]) / d, ca.cross(e[0], e[1]) / d]
        d_list.append(d)
    return {
        "E01": E01, "E11": E11, "H": ca.horzcat(*H_cols), "e": ca.horzcat(*e_cols),
        "e_recip": ca.horzcat(*er_cols), "d": ca.horzcat(*d_list),
        "d_norm": ca.horzcat(*dn_list), "foot": ca.horzcat(*feet),
    }


def state_symbols(machine: Machine):
    """Fresh symbols (x, f_ext, m_ext) for a builder."""
    return (ca.SX.sym("x", state_size(machine.n_legs)), ca.SX.sym("f_ext", 3), ca.SX.sym("m_ext", 3))


def dynamics_function(machine: Machine) -> ca.Function:
    """Named ``casadi.Function`` "dynamics": ``(x, f_ext, m_ext) -> (E01, E11, H, e, e_recip, d, foot)``.

    Shapes: E01, E11 (3, 1); H (3, N) column j = leg j, row i = joint i; e and
    e_recip (3, 3N), column 3 j + i = e_ji and e_j^i; d (1, N); foot (3, N).
    """
    x, f, m = state_symbols(machine)
    ex = dynamics_expressions(machine, x, f, m)
    names = ["E01", "E11", "H", "e", "e_recip", "d", "foot"]
    return ca.Function("dynamics", [x, f, m], [ex[k] for k in names], ["x", "f_ext", "m_ext"], names)


def reactions_function(machine: Machine) -> ca.Function:
    """Named ``casadi.Function`` "reactions": ``(x, Q (3, N)) -> F (3, N)``, eq. (5), for every leg.

    ``F_rj = sum_i (H_ji - Q_ji) e_j^i``. For a swing leg with Q = H this is zero.
    """
    x, f, m = state_symbols(machine)
    Q = ca.SX.sym("Q", 3, machine.n_legs)
    ex = dynamics_expressions(machine, x, f, m)
    cols = []
    for j in range(machine.n_legs):
        Rj = ex["e_recip"][:, 3 * j:3 * j + 3]
        cols.append(ca.mtimes(Rj, ex["H"][:, j] - Q[:, j]))
    return ca.Function("reactions", [x, Q], [ca.horzcat(*cols)], ["x", "Q"], ["F"])


def joint_rates_expressions(machine: Machine, x, foot_vel, foot_acc) -> tuple:
    """Joint velocities and accelerations ``(dq, ddq)`` (3, N) from the feet's motion, exact through the leg bases.

    ``x`` is a state vector (24 + 9N) whose ``dq`` and ``ddq`` are ignored; ``foot_vel`` and ``foot_acc`` (3, N)
    are the world-frame velocity and acceleration demanded of every foot. With the leg bases ``e_ji`` (the
    columns of the feet's Jacobians, eq. (4)) and their reciprocal bases ``e_j^i``:
    ``dq_j = E_j^{-1} (v_foot - v_0j)``, ``ddq_j = E_j^{-1} (a_foot - a_0j)``, where ``v_0j`` and ``a_0j`` are the
    foot's velocity and acceleration when the leg's joints are still (``dq = 0``; ``ddq = 0`` at the computed
    ``dq``). Symbolic (SX) in, symbolic out.
    """
    n = machine.n_legs
    zero = ca.SX.zeros(3 * n)
    body_q = x[:state_slices(n)["q"].stop]  # the body's part and q (the layout's order: dq and ddq follow)
    x0 = ca.vertcat(body_q, zero, zero)
    nil = ca.SX.zeros(3)
    er = dynamics_expressions(machine, x0, nil, nil)["e_recip"]
    _, _, _, legs0 = forward(machine, x0)
    dq = ca.horzcat(*[ca.mtimes(er[:, 3 * j:3 * j + 3].T, foot_vel[:, j] - legs0[j].foot[1]) for j in range(n)])
    x1 = ca.vertcat(body_q, ca.vec(dq), zero)
    _, _, _, legs1 = forward(machine, x1)
    ddq = ca.horzcat(*[ca.mtimes(er[:, 3 * j:3 * j + 3].T, foot_acc[:, j] - legs1[j].foot[2]) for j in range(n)])
    return dq, ddq


@lru_cache(maxsize=8)  # a machine is frozen: its function is built once (the dense check of every solve)
def joint_rates_function(machine: Machine) -> ca.Function:
    """Named ``casadi.Function`` "joint_rates": ``(x, foot_vel, foot_acc) -> (dq, ddq)``, see
    :func:`joint_rates_expressions`. Inputs: ``x`` (24 + 9N) state vector whose ``dq`` and ``ddq`` are ignored,
    ``foot_vel`` and ``foot_acc`` (3, N) [m/s, m/s^2]; outputs ``dq`` and ``ddq`` (3, N)."""
    n = machine.n_legs
    x = ca.SX.sym("x", state_size(n))
    fv, fa = ca.SX.sym("foot_vel", 3, n), ca.SX.sym("foot_acc", 3, n)
    dq, ddq = joint_rates_expressions(machine, x, fv, fa)
    return ca.Function("joint_rates", [x, fv, fa], [dq, ddq], ["x", "foot_vel", "foot_acc"], ["dq", "ddq"],
                       {"cse": True})
