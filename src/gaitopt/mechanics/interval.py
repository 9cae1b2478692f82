"""The body's motion on a shooting interval: constant (or linearly varying) linear and angular acceleration
(world), exact for the position, velocity and angular velocity, RK4 for the URDF roll-pitch-yaw kinematics
``d(rpy)/dt = T(rpy)^{-1} omega`` (:mod:`gaitopt.mechanics.attitude`, shared with the plan's sampling
between the nodes).

Two control parametrisations (``solver.body_acceleration``):

- ``"constant"``: ``U = [W, eps]`` (6), the accelerations on the interval;
- ``"linear"``: ``U = [W_0, eps_0, W_1, eps_1]`` (12), the accelerations at the interval's start and end,
  linear in between (a constant jerk): ``W(s) = W_0 + (W_1 - W_0) s / h``.
"""
from __future__ import annotations

import casadi as ca

from ..conventions import ca_rpy_to_matrix
from .attitude import RPY_SUBSTEPS, integrate_rpy, rpy_rate_inverse
from .state import state_vector as machine_state_vector


#: The stages of an interval's integration under the motion a support of fewer than three feet allows, as
#: fractions of the integrated span (one RK4 step: its start, middle and end).
STAGES = (0.0, 0.5, 1.0)


def integrator_function(substeps: int = RPY_SUBSTEPS) -> ca.Function:
    """``phi(X, U, h) -> X+``: exact for p, V, omega under constant (W, eps); RK4 for rpy
    (:func:`gaitopt.mechanics.attitude.integrate_rpy`)."""
    X, U, h = ca.SX.sym("X", 12), ca.SX.sym("U", 6), ca.SX.sym("h")
    p, rpy, v, w = X[0:3], X[3:6], X[6:9], X[9:12]
    a, e = U[0:3], U[3:6]
    r = integrate_rpy(rpy, w, e, h, substeps=substeps)
    Xn = ca.vertcat(p + v * h + a * h * h / 2, r, v + a * h, w + e * h)
    return ca.Function("phi", [X, U, h], [Xn], ["X", "U", "h"], ["X_next"])


def linear_integrator_function(substeps: int = RPY_SUBSTEPS) -> ca.Function:
    """``phi(X, U, h, s) -> X(s)``: the state at offset ``s`` of an interval of length ``h`` whose accelerations
    vary linearly from ``U[0:6]`` (at its start) to ``U[6:12]`` (at its end); exact for p, V, omega, RK4 for rpy
    (``s = h`` gives the next node). With ``U[6:12] = U[0:6]`` it equals :func:`integrator_function`."""
    X, U, h, s_ = ca.SX.sym("X", 12), ca.SX.sym("U", 12), ca.SX.sym("h"), ca.SX.sym("s")
    p, rpy, v, w = X[0:3], X[3:6], X[6:9], X[9:12]
    a0, e0 = U[0:3], U[3:6]
    ja, je = (U[6:9] - a0) / h, (U[9:12] - e0) / h  # the jerks
    r = integrate_rpy(rpy, w, e0, s_, jerk=je, substeps=substeps)
    s2, s3 = s_ * s_, s_ * s_ * s_
    Xn = ca.vertcat(p + v * s_ + a0 * s2 / 2 + ja * s3 / 6, r, v + a0 * s_ + ja * s2 / 2, w + e0 * s_ + je * s2 / 2)
    return ca.Function("phi_linear", [X, U, h, s_], [Xn], ["X", "U", "h", "s"], ["X_s"])


def linear_control_at(U, h, s):
    """The accelerations ``[W, eps]`` (6) at offset ``s`` of an interval of length ``h`` of a linear control U
    (12); works on columns (6 x n) with h, s of shape (1, n)."""
    lam = s / h
    return U[0:6, :] + (U[6:12, :] - U[0:6, :]) * ca.repmat(lam, 6, 1) if isinstance(U, (ca.SX, ca.MX, ca.DM)) \
        else U[0:6] + (U[6:12] - U[0:6]) * lam


def state_vector(X, U, q, dq, ddq):
    """The machine's state vector (:func:`gaitopt.mechanics.state.state_vector`) of a node's body state X (12: p,
    rpy, V, omega), control U (6: W, eps) and joints q, dq, ddq (3, N)."""
    return machine_state_vector(X[0:3], ca_rpy_to_matrix(X[3:6]), X[6:9], X[9:12], U[0:3], U[3:6], q, dq, ddq)


def projected_integrator_function(machine, stance, linear: bool, substeps: int = 1, newton: int = 1) -> ca.Function:
    """``phi(X, U, q0, q1, h, s, FP, FV, FA) -> X(s)``: the body's motion on an interval of a support of fewer
    than three feet, under the accelerations that support allows at every instant.

    The wanted accelerations ``u(t)`` are the interval's control (constant, or linear from ``U[0:6]`` to
    ``U[6:12]`` over ``h``); at every Runge-Kutta stage they are projected onto the motion conditions of the
    stage's state (:func:`gaitopt.mechanics.projection.projected_accelerations`), so the body's motion obeys the
    machine's dynamics wherever the integration evaluates it. ``substeps`` RK4 steps over ``[0, s]`` (``s = h``:
    the next node) integrate the body state X (12: p, rpy, V, omega; the attitude by ``d(rpy)/dt = T^-1 omega``).
    The legs at a stage follow the feet: their joints from ``newton`` Newton steps of the legs' inverse
    kinematics (through the leg bases) from ``q0 + (q1 - q0) t / h`` (``q0``, ``q1``: the joints at the interval's
    start and end, (3N,)), their rates from the feet's velocities and accelerations. ``FP``, ``FV``, ``FA``
    (3N, 2 substeps + 1): the feet's positions, velocities and accelerations at ``t = i s / (2 substeps)``.
    """
    from .dynamics import dynamics_expressions
    from .projection import projected_accelerations

    n = machine.n_legs
    nu = 12 if linear else 6
    X, U = ca.SX.sym("X", 12), ca.SX.sym("U", nu)
    q0, q1 = ca.SX.sym("q0", 3 * n), ca.SX.sym("q1", 3 * n)
    h, s = ca.SX.sym("h"), ca.SX.sym("s")
    ns = 2 * substeps + 1
    FP, FV, FA = ca.SX.sym("FP", 3 * n, ns), ca.SX.sym("FV", 3 * n, ns), ca.SX.sym("FA", 3 * n, ns)
    nil, zero = ca.SX.zeros(3), ca.SX.zeros(3, n)

    def derivative(Xs, t, i):
        rpy, v, w = Xs[3:6], Xs[6:9], Xs[9:12]
        q = ca.reshape(q0 + (q1 - q0) * (t / h), 3, n)
        target = ca.reshape(FP[:, i], 3, n)
        for _ in range(newton):  # the legs' inverse kinematics, through the leg bases
            ex = dynamics_expressions(machine, state_vector(Xs, ca.SX.zeros(6), q, zero, zero), nil, nil)
            q = q + ca.horzcat(*[ca.mtimes(ex["e_recip"][:, 3 * j:3 * j + 3].T, target[:, j] - ex["foot"][:, j])
                                 for j in range(n)])
        u = linear_control_at(U, h, t) if linear else U
        x = state_vector(Xs, ca.SX.zeros(6), q, zero, zero)
        a = projected_accelerations(machine, x, ca.reshape(FV[:, i], 3, n), ca.reshape(FA[:, i], 3, n), stance, u)
        return ca.vertcat(v, ca.mtimes(rpy_rate_inverse(rpy), w), a)

    dt = s / substeps
    Xs = X
    for j in range(substeps):
        t0 = j * dt
        k1 = derivative(Xs, t0, 2 * j)
        k2 = derivative(Xs + dt / 2 * k1, t0 + dt / 2, 2 * j + 1)
        k3 = derivative(Xs + dt / 2 * k2, t0 + dt / 2, 2 * j + 1)
        k4 = derivative(Xs + dt * k3, t0 + dt, 2 * j + 2)
        Xs = Xs + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return ca.Function("phi_projected", [X, U, q0, q1, h, s, FP, FV, FA], [Xs],
                       ["X", "U", "q0", "q1", "h", "s", "FP", "FV", "FA"], ["X_s"], {"cse": True})
