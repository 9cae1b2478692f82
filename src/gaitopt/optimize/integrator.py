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
from ..mechanics.attitude import RPY_SUBSTEPS, integrate_rpy
from ..mechanics.state import state_vector as machine_state_vector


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
