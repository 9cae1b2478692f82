"""The body's roll-pitch-yaw over a time step: one Runge-Kutta-4 integration of the URDF roll-pitch-yaw
kinematics ``d(rpy)/dt = T(rpy)^{-1} omega(t)`` under a constant or linear angular acceleration, for CasADi
expressions (the optimiser's shooting intervals, :mod:`gaitopt.mechanics.interval`) and numpy arrays (the
plan between its nodes, :mod:`gaitopt.results.sampling`) alike, so that both evaluate the same arithmetic.

With the angular velocity ``omega`` at the step's start, the angular acceleration ``eps`` and, for a linear
acceleration, the angular jerk ``jerk``, ``omega(t) = omega + eps t (+ jerk t^2 / 2)``; :func:`integrate_rpy`
takes ``substeps`` classical RK4 steps over ``[0, s]``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["RPY_SUBSTEPS", "integrate_rpy", "rpy_rate_inverse"]

#: Runge-Kutta-4 steps of :func:`integrate_rpy` over one shooting interval (or the part of one).
RPY_SUBSTEPS = 2


def _casadi(x):
    """The casadi module if ``x`` is a CasADi value (SX, MX, DM), else None (numbers need no CasADi)."""
    if type(x).__module__.split(".")[0] != "casadi":
        return None
    import casadi

    return casadi


def rpy_rate_inverse(rpy):
    """``T(rpy)^{-1}`` (3, 3): ``d(rpy)/dt = T^{-1} omega`` for URDF roll-pitch-yaw (singular at pitch = +-pi/2).

    Parameters
    ----------
    rpy : CasADi expression (3,) or array_like (3,)

    Returns
    -------
    CasADi expression (3, 3) or ndarray (3, 3)
        Of the kind of ``rpy`` (:func:`gaitopt.conventions.rpy_rates_matrix` inverted in closed form).
    """
    ca = _casadi(rpy)
    cos, sin = (np.cos, np.sin) if ca is None else (ca.cos, ca.sin)
    p, y = rpy[1], rpy[2]
    cp, sp, cy, sy = cos(p), sin(p), cos(y), sin(y)
    rows = ((cy / cp, sy / cp, 0), (-sy, cy, 0), (cy * sp / cp, sy * sp / cp, 1))
    if ca is None:
        return np.array(rows, dtype=float)
    return ca.vertcat(*[ca.horzcat(*row) for row in rows])


def integrate_rpy(rpy, omega, eps, s, jerk=None, substeps: int = RPY_SUBSTEPS):
    """Roll-pitch-yaw after ``s`` [s] from ``rpy`` under ``omega(t) = omega + eps t (+ jerk t^2 / 2)``.

    Parameters
    ----------
    rpy, omega, eps : CasADi expressions (3,) or ndarrays (3,)
        Angles [rad], angular velocity [rad/s] and angular acceleration [rad/s^2] (world) at the start.
    s : CasADi expression or float
        The step [s] (0 returns ``rpy``).
    jerk : CasADi expression (3,) or ndarray (3,), optional
        The angular jerk [rad/s^3] of a linear angular acceleration; None: a constant one.
    substeps : int
        Runge-Kutta-4 steps over ``[0, s]``.

    Returns
    -------
    CasADi expression (3,) or ndarray (3,)
        Of the kind of the inputs.
    """
    ca = _casadi(rpy)
    mul = np.matmul if ca is None else ca.mtimes
    if jerk is None:
        om = lambda t: omega + eps * t
    else:
        om = lambda t: omega + eps * t + jerk * t * t / 2
    f = lambda r, t: mul(rpy_rate_inverse(r), om(t))
    dt = s / substeps
    r = rpy
    for i in range(substeps):
        t0 = i * dt
        k1 = f(r, t0)
        k2 = f(r + dt / 2 * k1, t0 + dt / 2)
        k3 = f(r + dt / 2 * k2, t0 + dt / 2)
        k4 = f(r + dt * k3, t0 + dt)
        r = r + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return r
