"""The nominal body motion of a turning gait: a constant yaw rate about the vertical.

A program turning at the yaw rate ``w`` [rad/s] (right-handed about ``up``) at the speed ``v`` [m/s] along
its body-frame ``forward`` direction has the nominal heading ``psi(t) = w t`` and the attitude ``R(t)``,
the rotation by ``psi(t)`` about ``up``. Its horizontal body velocity is ``v R(t) forward``, so the body
origin runs on a circle of radius ``v / w`` about the fixed centre ``(v / w) left`` (``left = up x
forward``), in closed form

``P(t) = v (S(t) forward + C(t) left)``, ``S = sin(w t) / w``, ``C = (1 - cos(w t)) / w``,

evaluated through ``sinc`` so that ``w -> 0`` is the straight line ``v t forward`` without cancellation, and
``v = 0`` is a turn on the spot. The motion of the body from ``t`` to ``t + c T`` is the rigid motion
``x -> R(c T) x + P(c T)`` of the world (:meth:`ArcMotion.transform`): every position of the program in
cycle ``c`` is that of cycle 0 so transformed, every velocity and acceleration rotated by ``R(c T)``.

:class:`ArcMotion` is the turning kind of :class:`gaitopt.gait.motion.BodyMotion`.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GaitError
from .checks import check_real
from .motion import BodyMotion
from .swing import swing_motion

__all__ = ["EXCURSION_SAMPLES", "ArcMotion", "about_up", "resolve_turn"]

#: Instants per run at which :meth:`ArcMotion.leg_excursion` samples a foot relative to the turning body.
EXCURSION_SAMPLES = 801


def about_up(up, angle) -> np.ndarray:
    """Rotation matrices by ``angle`` [rad] about the unit axis ``up`` (right-handed, Rodrigues).

    Parameters
    ----------
    up : array_like, shape (3,)
        Unit axis.
    angle : float or array_like
        Angle(s) [rad].

    Returns
    -------
    ndarray, shape ``angle.shape + (3, 3)``
    """
    u = np.asarray(up, dtype=float)
    a = np.asarray(angle, dtype=float)[..., None, None]
    K = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    return np.eye(3) + np.sin(a) * K + (1.0 - np.cos(a)) * (K @ K)


@dataclass(frozen=True, eq=False)
class ArcMotion(BodyMotion):
    """The horizontal pose of a body moving at constant speed and yaw rate (see the module notes).

    Parameters
    ----------
    speed : float
        v [m/s] along the body's ``forward`` direction.
    yaw_rate : float
        w [rad/s] about ``up``.
    forward, up : array_like, shape (3,)
        Unit direction of travel at ``t = 0`` and unit vertical, perpendicular.
    period : float
        T [s], the cycle time (for :meth:`cycle`).
    """

    speed: float
    yaw_rate: float
    forward: np.ndarray
    up: np.ndarray
    period: float

    @property
    def left(self) -> np.ndarray:
        """``up x forward`` (3,)."""
        return np.cross(self.up, self.forward)

    @property
    def radius(self) -> float:
        """``v / w`` [m]: the signed radius of the path (positive turning left); inf without a turn."""
        return float(self.speed / self.yaw_rate) if self.yaw_rate else float("inf")

    def heading(self, t) -> np.ndarray:
        """``psi(t) = w t`` [rad]."""
        return self.yaw_rate * np.asarray(t, dtype=float)

    def rotation(self, t) -> np.ndarray:
        """The nominal attitude ``R(t)``, ``t.shape + (3, 3)``."""
        return about_up(self.up, self.heading(t))

    def offset(self, t):
        """The horizontal displacement ``P(t)`` of the body origin, its velocity and acceleration.

        Returns
        -------
        pos, vel, acc : ndarray, shape ``t.shape + (3,)``
            [m], [m/s], [m/s^2].
        """
        t = np.asarray(t, dtype=float)
        w, v = self.yaw_rate, self.speed
        x = w * t
        S = t * np.sinc(x / np.pi)  # sin(w t) / w
        C = t * (0.5 * x) * np.sinc(x / (2.0 * np.pi)) ** 2  # (1 - cos(w t)) / w
        f, l = self.forward, self.left
        c, s = np.cos(x)[..., None], np.sin(x)[..., None]
        pos = v * (S[..., None] * f + C[..., None] * l)
        vel = v * (c * f + s * l)
        acc = v * w * (-s * f + c * l)
        return pos, vel, acc

    def place(self, t, point) -> np.ndarray:
        """Where the body-fixed ``point`` (its world position at ``t = 0``) is at time ``t``: ``R(t) point + P(t)``."""
        R = self.rotation(t)
        return np.einsum("...ij,...j->...i", R, np.asarray(point, dtype=float)) + self.offset(t)[0]

    def cycle(self, c):
        """The rigid motion of ``c`` cycles: ``(R(c T), P(c T))``, (3, 3) and (3,)."""
        tc = float(c) * self.period
        return self.rotation(tc), self.offset(tc)[0]

    def transform(self, c, x) -> np.ndarray:
        """Positions ``x`` (..., 3) of cycle 0 moved to cycle(s) ``c`` (scalar or ``x.shape[:-1]``)."""
        R, p = self._cycles(c)
        return np.einsum("...ij,...j->...i", R, np.asarray(x, dtype=float)) + p

    def rotate(self, c, v) -> np.ndarray:
        """Vectors ``v`` (..., 3) of cycle 0 (velocities, accelerations) turned to cycle(s) ``c``."""
        R, _ = self._cycles(c)
        return np.einsum("...ij,...j->...i", R, np.asarray(v, dtype=float))

    def _cycles(self, c):
        tc = np.asarray(c, dtype=float) * self.period
        return self.rotation(tc), self.offset(tc)[0]

    @property
    def turning(self) -> bool:
        return True

    def points(self, t, points):
        """Position, velocity and acceleration of the body-fixed ``points`` (..., 3) (world positions at t = 0),
        moving with the horizontal pose (``omega = w up`` constant), each ``t.shape + points.shape``."""
        t = np.asarray(t, dtype=float)
        p = np.asarray(points, dtype=float)
        R = self.rotation(t)
        r = np.einsum("...ij,nj->...ni", R, p.reshape(-1, 3)).reshape(t.shape + p.shape)
        P, V, A = self.offset(t)
        lead = (...,) + (None,) * (p.ndim - 1) + (slice(None),)
        om = np.broadcast_to(self.yaw_rate * self.up, r.shape)
        wr = np.cross(om, r)
        return P[lead] + r, V[lead] + wr, A[lead] + np.cross(om, wr)

    def to_body(self, t, r, dr, ddr):
        """``R(t)^T r`` and its derivatives ``R^T (dr - w x r)``, ``R^T (ddr - 2 w x dr + w x (w x r))`` for
        ``r`` of shape ``t.shape + (N, 3)``."""
        om = np.broadcast_to(self.yaw_rate * self.up, r.shape)
        wr, wdr = np.cross(om, r), np.cross(om, dr)
        Rt = np.swapaxes(self.rotation(t), -1, -2)[..., None, :, :]
        body = lambda v: np.einsum("...ij,...j->...i", Rt, v)
        return body(r), body(dr - wr), body(ddr - 2 * wdr + np.cross(om, wr))

    def leg_excursion(self, plan, home, height, up) -> float:
        """The foot in the nominal body's frame, ``R(t)^T (p(t) - P(t)) - home``, sampled at
        :data:`EXCURSION_SAMPLES` instants of every run (no polynomial closed form: the body turns)."""
        worst = 0.0
        for (a, e, s), (A, B) in zip(plan.runs, plan.run_feet):
            t = np.linspace(a, e, EXCURSION_SAMPLES)
            if s:
                p = np.broadcast_to(A, (len(t), 3))
            else:
                p, _, _ = swing_motion((t - a) / (e - a), e - a, A, B, height, up)
            rel = np.einsum("kji,kj->ki", self.rotation(t), p - self.offset(t)[0]) - home
            worst = max(worst, float(np.max(np.linalg.norm(rel, axis=1))))
        return worst


def resolve_turn(speed: float, yaw_rate, turn_radius):
    """The yaw rate [rad/s] and turn radius [m] of a gait from the ones given (either, both or neither).

    Parameters
    ----------
    speed : float
        v [m/s].
    yaw_rate : float or None
        w [rad/s] about ``up`` (positive turns left).
    turn_radius : float or None
        Signed radius [m] of the body's path (positive: centre on the left); ``w = v / radius``.

    Returns
    -------
    (yaw_rate, turn_radius) : (float, float or None)
        ``turn_radius`` is None for a straight walk and a turn on the spot.

    Raises
    ------
    GaitError
        A value that is not a finite number, a zero radius, a radius without speed (turning on the spot:
        give the yaw rate), or a yaw rate and a radius that disagree; the error names the key.
    """
    w = None if yaw_rate is None else check_real(yaw_rate, "gait.yaw_rate", "yaw rate")
    r = None if turn_radius is None else check_real(turn_radius, "gait.turn_radius", "turn radius")
    if r is not None:
        if r == 0.0:
            raise GaitError("turn radius must not be 0 m (turning on the spot: give gait.yaw_rate with speed 0)",
                            key="gait.turn_radius")
        if speed == 0.0:
            raise GaitError(f"turn radius {r} m needs a speed: at speed 0 the body turns on the spot; give "
                            "gait.yaw_rate instead", key="gait.turn_radius")
        wr = speed / r
        if w is not None and abs(w - wr) > 1e-9 * max(1.0, abs(w)):
            raise GaitError(f"yaw rate {w} rad/s does not equal speed / turn radius = {speed} m/s / {r} m = "
                            f"{wr} rad/s", key="gait.turn_radius")
        return wr, r
    w = 0.0 if w is None else w
    return w, (speed / w if w and speed else None)
