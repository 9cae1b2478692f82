"""Numerical inverse kinematics of the legs (for initial guesses and reach checks).

Each leg is solved by damped Newton iterations on its foot position, with the
exact Jacobian of :func:`gaitopt.mechanics.kinematics.foot_position_function`.
"""
from __future__ import annotations

from functools import lru_cache

import casadi as ca
import numpy as np

from ..mechanics.kinematics import foot_position_function
from ..machine.model import Machine


@lru_cache(maxsize=8)  # a machine is frozen: built once (the inverse kinematics of every solve)
def _fk_function(machine: Machine) -> ca.Function:
    """``fk(p, rpy, vec(q)) -> (vec(feet), d vec(feet) / d vec(q))``."""
    f = foot_position_function(machine)
    p, rpy, q = ca.SX.sym("p", 3), ca.SX.sym("rpy", 3), ca.SX.sym("q", 3, machine.n_legs)
    feet = f(p, rpy, q)
    qv = ca.vec(q)
    return ca.Function("fk", [p, rpy, qv], [ca.vec(feet), ca.jacobian(ca.vec(feet), qv)])


class LegIK:
    """Inverse kinematics for one machine; build once, call many times."""

    def __init__(self, machine: Machine):
        self.machine = machine
        self._fk = _fk_function(machine)
        self._maps: dict = {}  # instants -> the forward kinematics mapped over them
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
        q, err = self.solve_batch(np.reshape(p, (1, 3)), np.reshape(rpy, (1, 3)), np.reshape(targets, (1, n, 3)),
                                  np.reshape(q0, (1, n, 3)), tol=tol, max_iter=max_iter, limits=limits)
        return q[0], err[0]

    def solve_batch(self, p, rpy, targets, q0, tol=1e-10, max_iter=50, limits: bool = True):
        """:meth:`solve` at T instants at once (the forward kinematics mapped over them).

        Parameters
        ----------
        p, rpy : (T, 3)
            Base positions [m] and roll-pitch-yaw [rad].
        targets, q0 : (T, N, 3)
            Foot targets [m] and seeds [rad or m].

        Returns
        -------
        (q, err) : (T, N, 3), (T, N)
        """
        n = self.machine.n_legs
        P, RPY = np.asarray(p, dtype=float).reshape(-1, 3), np.asarray(rpy, dtype=float).reshape(-1, 3)
        T = P.shape[0]
        lower, upper = (self.lower, self.upper) if limits else (-np.inf, np.inf)
        q = np.clip(np.asarray(q0, dtype=float).reshape(T, n, 3), lower, upper)
        target = np.asarray(targets, dtype=float).reshape(T, n, 3)
        if T == 0:
            return q, np.zeros((0, n))
        fk = self._mapped(T)
        legs = np.arange(n)

        def residual(q):
            pos, J = fk(P.T, RPY.T, q.reshape(T, 3 * n).T)
            r = np.asarray(pos).T.reshape(T, n, 3) - target
            return r, np.linalg.norm(r, axis=2), J

        for _ in range(max_iter):
            r, err, J = residual(q)
            if err.max(initial=0.0) < tol:
                break
            # J is (3N, T 3N): block t is d feet / d q at instant t; each foot by its own leg's q
            J = np.asarray(J).reshape(n, 3, T, n, 3)[legs, :, :, legs, :].transpose(2, 0, 1, 3)  # (T, N, 3, 3)
            A = np.einsum("tnki,tnkj->tnij", J, J) + (1e-6 + 1e-2 * err)[..., None, None] * np.eye(3)
            step = np.linalg.solve(A, np.einsum("tnki,tnk->tni", J, r)[..., None])[..., 0]
            q = np.clip(q - step, lower, upper)
        return q, residual(q)[1]

    def _mapped(self, T: int) -> ca.Function:
        if T not in self._maps:
            self._maps[T] = self._fk.map(T)
        return self._maps[T]

    def conditioning(self, q) -> np.ndarray:
        """(T, N): each leg's normalised basis determinant ``d_j / (|e_j1||e_j2||e_j3|)`` at joints ``q`` (T, N, 3).

        ``e_ji`` are the columns of the leg's foot Jacobian (d foot / d q_ji), so this is the determinant of the
        Jacobian over the product of its columns' lengths: 1 for orthogonal columns, 0 at a singular posture (a
        straight knee, a foot on an axis). A rotation of the body turns every column alike: the value depends on the
        joints alone. Its sign tells the branch of the leg's posture (a knee bent one way or the other).
        """
        n = self.machine.n_legs
        Q = np.asarray(q, dtype=float).reshape(-1, n, 3)
        T = Q.shape[0]
        if T == 0:
            return np.zeros((0, n))
        _, J = self._mapped(T)(np.zeros((3, T)), np.zeros((3, T)), Q.reshape(T, 3 * n).T)
        legs = np.arange(n)
        J = np.asarray(J).reshape(n, 3, T, n, 3)[legs, :, :, legs, :].transpose(2, 0, 1, 3)  # (T, N, 3, 3)
        return np.linalg.det(J) / np.prod(np.linalg.norm(J, axis=2), axis=2).clip(1e-300)

    def feet(self, p, rpy, q) -> np.ndarray:
        pos, _ = self._fk(p, rpy, np.asarray(q, dtype=float).reshape(-1))
        return np.asarray(pos).reshape(self.machine.n_legs, 3)
