"""The nominal body's horizontal motion of a gait program, one object per kind.

A :class:`BodyMotion` answers what the program asks of the way its body moves over the ground:

- :meth:`~BodyMotion.offset`: the horizontal displacement ``P(t)`` of the body origin, its velocity and
  acceleration (the program adds ``body_height up`` and the vertical motion);
- :meth:`~BodyMotion.points`: the motion of points fixed in the body (the legs' nominal foot points, a leg held
  in the air);
- the periodic layout of the footholds: :meth:`~BodyMotion.place` (where a stance run centred on ``t`` holds its
  foot), :meth:`~BodyMotion.transform` and :meth:`~BodyMotion.rotate` (positions and vectors of cycle 0 carried
  to cycle ``c``), :meth:`~BodyMotion.cycle` (the rigid motion of ``c`` cycles), and :meth:`~BodyMotion.remap`
  (where a foothold of that layout lies on this motion);
- :meth:`~BodyMotion.leg_motion` (a leg's foot at located instants), :meth:`~BodyMotion.to_body` (relative
  motion in body axes), :meth:`~BodyMotion.leg_excursion` (the foot's largest distance from its nominal point).

The kinds:

- :class:`Straight`: constant speed ``v`` along ``forward`` (``P = v t forward``), the periodic program;
- :class:`gaitopt.gait.turning.ArcMotion`: constant speed and yaw rate, on an arc (a periodic program that turns);
- :class:`Ramped`: along ``forward`` with a speed profile, the distance ``X(t)`` covered replacing ``v t``: a start
  or a stop at rest (:class:`gaitopt.gait.startstop.SpeedProfile`) or a gait sequence
  (:class:`gaitopt.gait.sequence.Sequence`); its footholds are laid out by a :class:`Straight` motion and moved
  to ``home + X(t_mid) forward`` (:meth:`Ramped.remap`), its swings go between the moved footholds.
"""
from __future__ import annotations

from typing import ClassVar

import numpy as np

from .swing import leg_motion, leg_runs_at, max_swing_distance, swing_motion

__all__ = ["BodyMotion", "Ramped", "Straight"]


def _expand(a, point_ndim: int):
    """``a`` (t.shape) with one axis for every axis of a point array of ``point_ndim`` dims (the last one for
    the three components)."""
    return np.asarray(a)[(...,) + (None,) * point_ndim]


class BodyMotion:
    """The interface of a body-motion kind (see the module notes).

    Attributes
    ----------
    periodic : bool
        Whether the motion repeats with the cycle up to :meth:`cycle` (False for a start, a stop or a
        sequence), a class attribute.
    """

    periodic: ClassVar[bool] = True

    @property
    def turning(self) -> bool:
        """Whether the body turns about ``up``."""
        return False

    def offset(self, t):
        """The horizontal displacement of the body origin from its place at ``t = 0``, its velocity and
        acceleration, each ``t.shape + (3,)`` [m, m/s, m/s^2]."""
        raise NotImplementedError

    def points(self, t, points):
        """Position, velocity and acceleration of the body-fixed ``points`` (..., 3) (their world positions at
        ``t = 0``), each ``t.shape + points.shape``."""
        raise NotImplementedError

    def cycle(self, c):
        """The rigid motion of ``c`` cycles: ``(R, shift)``, (3, 3) and (3,): a position ``x`` of the layout
        becomes ``R x + shift``."""
        raise NotImplementedError

    def place(self, t, home) -> np.ndarray:
        """The foothold (3,) of a stance run centred on ``t`` [s] of the leg whose nominal foot point is
        ``home`` at ``t = 0``."""
        raise NotImplementedError

    def transform(self, c, x) -> np.ndarray:
        """Positions ``x`` (..., 3) of cycle 0 moved to cycle(s) ``c`` (scalar or ``x.shape[:-1]``)."""
        raise NotImplementedError

    def rotate(self, c, v) -> np.ndarray:
        """Vectors ``v`` (..., 3) of cycle 0 (velocities, accelerations) turned to cycle(s) ``c``."""
        raise NotImplementedError

    def remap(self, points, home) -> np.ndarray:
        """Footholds (..., 3) of the layout (:meth:`place`, :meth:`transform`) of the leg with nominal point
        ``home`` moved to where this motion holds them: unchanged for a periodic motion."""
        return points

    def to_body(self, t, r, dr, ddr):
        """Positions relative to the nominal body origin and their rates (``t.shape + (N, 3)``) in body axes: the
        derivatives of ``R(t)^T r``; unchanged for a body that does not turn."""
        return r, dr, ddr

    def leg_motion(self, plan, t, cycle, local, phase, height, up):
        """Foot position, velocity and acceleration (K, 3) of one leg (:class:`gaitopt.gait.swing.LegPlan`) at
        located times: cycle 0's motion carried rigidly to each instant's cycle
        (:func:`gaitopt.gait.swing.leg_motion`)."""
        return leg_motion(plan, t, cycle, local, phase, height, up)

    def leg_excursion(self, plan, home, height, up) -> float:
        """Largest distance [m] of a stepping leg's foot from its nominal point relative to the nominal body
        (:func:`gaitopt.gait.swing.leg_excursion`)."""
        raise NotImplementedError


class Straight(BodyMotion):
    """Constant speed along ``forward``: ``P(t) = v t forward``, footholds one stride ``L forward`` apart.

    Parameters
    ----------
    speed : float
        v [m/s].
    stride : float
        L [m], the travel of one cycle.
    forward : array_like (3,)
        Unit direction of travel.
    """

    def __init__(self, speed: float, stride: float, forward):
        self.speed, self.stride = speed, stride
        self.forward = np.asarray(forward, dtype=float)
        self.velocity = speed * self.forward  # (3,) m/s
        self.stride_vector = stride * self.forward  # (3,) m

    def offset(self, t):
        t = np.asarray(t, dtype=float)
        shape = t.shape + (3,)
        return t[..., None] * self.velocity, np.broadcast_to(self.velocity, shape), np.zeros(shape)

    def points(self, t, points):
        p = np.asarray(points, dtype=float)
        pos = p + _expand(np.asarray(t, dtype=float) * self.speed, p.ndim) * self.forward
        return pos, np.broadcast_to(self.velocity, pos.shape), np.zeros(pos.shape)

    def cycle(self, c):
        return np.eye(3), c * self.stride * self.forward

    def place(self, t, home) -> np.ndarray:
        return home + self.speed * t * self.forward

    def transform(self, c, x) -> np.ndarray:
        return np.asarray(x, dtype=float) + np.asarray(c, dtype=float)[..., None] * self.stride_vector

    def rotate(self, c, v) -> np.ndarray:
        return np.asarray(v, dtype=float)

    def leg_excursion(self, plan, home, height, up) -> float:
        """Exact: relative to the body the nominal point is fixed and the ground point under it moves at
        ``v forward``, so a stance foot's distance is largest at an end and a swing's is found by
        :func:`gaitopt.gait.swing.max_swing_distance`."""
        vel = self.velocity
        worst = 0.0
        for (a, e, s), (A, B) in zip(plan.runs, plan.run_feet):
            if s:
                worst = max(worst, *(float(np.linalg.norm(A - home - t * vel)) for t in (a, e)))
            else:
                worst = max(worst, max_swing_distance(A - home - a * vel, -(e - a) * vel, B - A, height, up))
        return worst


class Ramped(BodyMotion):
    """Along ``forward`` with a speed profile: the body has covered ``X(t)`` at ``t`` (not periodic).

    Parameters
    ----------
    profile : SpeedProfile or Sequence
        ``profile.motion(t) -> (X, V, A)`` (distance [m], speed [m/s], acceleration [m/s^2] along forward) and
        ``profile.remap(points, home, forward)`` (footholds laid out at the layout's constant speed moved to
        ``home + X(t_mid) forward``): :class:`gaitopt.gait.startstop.SpeedProfile`,
        :class:`gaitopt.gait.sequence.Sequence`.
    layout : Straight
        The constant-speed motion the footholds are laid out by before they are moved.
    """

    periodic: ClassVar[bool] = False

    def __init__(self, profile, layout: Straight):
        self.profile, self.layout = profile, layout
        self.forward = layout.forward

    def offset(self, t):
        X, V, A = self.profile.motion(t)
        f = self.forward
        return X[..., None] * f, V[..., None] * f, A[..., None] * f

    def points(self, t, points):
        p = np.asarray(points, dtype=float)
        X, V, A = self.profile.motion(t)
        f = self.forward
        pos = p + _expand(X, p.ndim) * f
        return (pos, np.broadcast_to(_expand(V, p.ndim) * f, pos.shape),
                np.broadcast_to(_expand(A, p.ndim) * f, pos.shape))

    def cycle(self, c):
        return self.layout.cycle(c)

    def place(self, t, home) -> np.ndarray:
        return self.layout.place(t, home)

    def transform(self, c, x) -> np.ndarray:
        return self.layout.transform(c, x)

    def rotate(self, c, v) -> np.ndarray:
        return self.layout.rotate(c, v)

    def remap(self, points, home) -> np.ndarray:
        return self.profile.remap(points, home, self.forward)

    def leg_motion(self, plan, t, cycle, local, phase, height, up):
        """A leg in the air rides above its home point with the body; a stepping leg stands on the moved
        footholds and swings between them by the profile of :mod:`gaitopt.gait.swing`."""
        if plan.mode == "air":
            return self.points(t, plan.home + height * up)
        sw, tau, dur, a, b = leg_runs_at(plan, cycle, local, phase)
        pos, vel, acc = a.copy(), np.zeros(a.shape), np.zeros(a.shape)
        if np.any(sw):
            pos[sw], vel[sw], acc[sw] = swing_motion(tau[sw], dur[sw], a[sw], b[sw], height, up)
        return pos, vel, acc

    def leg_excursion(self, plan, home, height, up) -> float:
        """That of the layout (the footholds before they are moved)."""
        return self.layout.leg_excursion(plan, home, height, up)
