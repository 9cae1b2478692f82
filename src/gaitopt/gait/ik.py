"""Numerical inverse kinematics of the legs (for initial guesses and reach checks).

Each leg is solved by damped Newton iterations on its foot position, with the
exact Jacobian of :func:`gaitopt.mechanics.kinematics.foot_position_function`.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from ..mechanics.kinematics import foot_position_function
from ..machine.model import Machine


class LegIK:
    """Inverse kinematics for one machine; build once, call many times."""

    def __init__(self, machine: Machine):
        self.machine = machine
        f = foot_position_function(machine)
        p, rpy, q = ca.SX.sym("p", 3), ca.SX.sym("rpy", 3), ca.SX.sym("q", 3, machine.n_legs)
        feet = f(p, rpy, q)
        qv = ca.vec(q)
        self._fk = ca.Function("fk", [p, rpy, qv], [ca.vec(feet), ca.jacobian(ca.vec(feet), qv)])
        lo, hi = machine.limits("lower"), machine.limits("upper")
        self.lower = np.where(np.isfinite(lo), lo, -np.inf)
        self.upper = np.where(np.isfinite(hi), hi, np.inf)

    def solve(self, p, rpy, targets, q0, tol=1e-10, max_iter=50, limits: bool = True):
        """Joint positions (N, 3) putting the feet at ``targets`` (N, 3) for base pose (p, rpy).

        With ``limits`` the joints stay within their position limits (a target beyond them is missed);
        without, the solution may pass a stop (to measure by how much a plan asks for that).

        Returns ``(q, err)`` with err (N,) the remaining foot position error [m] per leg.
        """
        n = self.machine.n_legs
        lower, upper = (self.lower, self.upper) if limits else (-np.inf, np.inf)
        q = np.clip(np.asarray(q0, dtype=float).reshape(n, 3), lower, upper)
        target = np.asarray(targets, dtype=float).reshape(n, 3)
        for _ in range(max_iter):
            pos, J = self._fk(p, rpy, q.reshape(-1))
            r = np.asarray(pos).reshape(n, 3) - target
            err = np.linalg.norm(r, axis=1)
            if err.max() < tol:
                break
            J = np.asarray(J)
            step = np.zeros((n, 3))
            for j in range(n):
                Jj = J[3 * j:3 * j + 3, 3 * j:3 * j + 3]
                lam = 1e-6 + 1e-2 * err[j]
                step[j] = np.linalg.solve(Jj.T @ Jj + lam * np.eye(3), Jj.T @ r[j])
            q = np.clip(q - step, lower, upper)
        pos, _ = self._fk(p, rpy, q.reshape(-1))
        err = np.linalg.norm(np.asarray(pos).reshape(n, 3) - target, axis=1)
        return q, err

    def feet(self, p, rpy, q) -> np.ndarray:
        pos, _ = self._fk(p, rpy, np.asarray(q, dtype=float).reshape(-1))
        return np.asarray(pos).reshape(self.machine.n_legs, 3)
