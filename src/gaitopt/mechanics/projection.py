"""The body's accelerations that a support of fewer than three feet allows: the motion conditions as an affine
constraint on the accelerations, and the projection onto it.

With fewer than three stance feet the six body equations (1)-(2) cannot all be met by the reactions: the part of
the body's wrench outside the range of the feet's wrench map must vanish (:mod:`gaitopt.mechanics.general`). For
a given configuration and velocity (the body's pose and twist, the joints following the feet's motion) that
residual ``c`` is affine in the body's linear and angular acceleration ``a = [W, eps]`` (the legs' joint
accelerations follow from the feet's accelerations and the body's, linearly, and the equations are linear in
every acceleration)::

    c(a) = C a + c0 = 0          (1 condition on two feet, 3 on one, 6 in flight)

:func:`condition_terms` gives ``C`` and ``c0``; :func:`project` the acceleration nearest a wanted one ``u`` that
meets them, in the metric ``|W|^2 + L^2 |eps|^2`` (``L``: :func:`~gaitopt.mechanics.general.motion_condition_length`)::

    a = u - D C' (C D C')^-1 (C u + c0),     D = diag(1, 1, 1, 1/L^2, 1/L^2, 1/L^2)

so the body's motion obeys the machine's dynamics at every instant it is evaluated; in flight the conditions fix
``a`` whatever ``u``. All of it symbolic (CasADi SX).
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..machine.model import Machine
from .dynamics import dynamics_expressions, joint_rates_expressions
from .general import condition_scale, general_expressions, motion_condition_length, stance_class
from .kinematics import N_BASE

__all__ = ["condition_terms", "project", "projected_accelerations"]


def condition_terms(machine: Machine, x, foot_vel, foot_acc, stance) -> tuple:
    """``(C, c0)``: the motion conditions of ``stance`` (N bools, at most two True) at state ``x`` as an affine
    function of the body's accelerations, each condition divided by its natural scale (``M |g|`` or ``M |g| L``).

    ``x`` is a state vector (24 + 9N) whose accelerations, ``dq`` and ``ddq`` are ignored: the joints' rates follow
    the feet's ``foot_vel`` and ``foot_acc`` (3, N) through the leg bases. Returns ``C`` (n_c, 6) and ``c0``
    (n_c,), symbolic.
    """
    n = machine.n_legs
    cls = stance_class(int(np.sum(stance)))
    if cls == "multi":
        raise ValueError("a support of three or more feet has no motion condition")
    a = ca.SX.sym("a", 6)
    x0 = ca.vertcat(x[0:18], a, x[N_BASE:N_BASE + 3 * n], ca.SX.zeros(6 * n))
    dq, ddq = joint_rates_expressions(machine, x0, foot_vel, foot_acc)
    xs = ca.vertcat(x[0:18], a, x[N_BASE:N_BASE + 3 * n], ca.vec(dq), ca.vec(ddq))
    nil = ca.SX.zeros(3)
    ex = dynamics_expressions(machine, xs, nil, nil)
    mask = ca.DM(np.asarray(stance, dtype=float))
    c = general_expressions(machine, ex, mask, ca.DM.ones(3, n), cls)["conditions"]
    c = c / ca.DM(condition_scale(machine, cls, motion_condition_length(machine)))
    C = ca.jacobian(c, a)
    c0 = ca.substitute(c, a, ca.DM.zeros(6))
    return C, c0


def project(machine: Machine, C, c0, u):
    """The acceleration nearest ``u`` (6) in ``|W|^2 + L^2 |eps|^2`` with ``C a + c0 = 0`` (see the module
    docstring)."""
    L = motion_condition_length(machine)
    D = ca.DM(np.diag([1.0, 1.0, 1.0, 1.0 / L ** 2, 1.0 / L ** 2, 1.0 / L ** 2]))
    DC = ca.mtimes(D, C.T)
    return u - ca.mtimes(DC, ca.solve(ca.mtimes(C, DC), ca.mtimes(C, u) + c0))


def projected_accelerations(machine: Machine, x, foot_vel, foot_acc, stance, u):
    """``u`` (6) projected onto the accelerations the support ``stance`` allows at state ``x`` (:func:`project` of
    :func:`condition_terms`); ``u`` itself for three or more stance feet."""
    if stance_class(int(np.sum(stance))) == "multi":
        return u
    C, c0 = condition_terms(machine, x, foot_vel, foot_acc, stance)
    return project(machine, C, c0, u)
