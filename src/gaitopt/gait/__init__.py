"""Gait programs: phase tables, contact schedules, footholds and swing-foot motion.

Conventions
-----------
- Time t [s]; a cycle lasts ``T = cycle_time``; the *phase* of an instant is
  ``(t / T) mod 1``.
- Phase-offset convention of a :class:`PhaseTable`: leg j with offset ``phi_j``
  and duty factor ``beta`` **lifts off at phase phi_j**, swings during
  ``[phi_j, phi_j + 1 - beta)`` (mod 1), **touches down at phi_j + 1 - beta**
  and stands during ``[phi_j + 1 - beta, phi_j + 1)`` (mod 1). Intervals are
  half-open: at the instant of lift-off a leg already swings, at the instant
  of touch-down it already stands.
- The vertical is the unit vector ``up`` (``-gravity / |gravity|`` of the
  machine); nothing assumes Z up. The ground is the plane through the world
  origin perpendicular to ``up``.
- The nominal attitude of the body is the identity (body axes = world axes), so
  ``forward``, ``up`` and the nominal foot positions are the same vectors in the
  body frame and in the world frame.
- The nominal body moves at constant velocity ``speed * forward`` at the
  constant height ``body_height`` along ``up``: ``p_b(t) = body_height up +
  speed t forward``. A turning program (``yaw_rate`` w != 0) turns the body
  about ``up`` at the rate w along an arc (:mod:`~gaitopt.gait.turning`): its
  nominal attitude is the rotation by ``w t`` about ``up``, and its positions
  are periodic up to that rotation, ``x(t + T) = R(w T) x(t) + P(T)``
  (velocities and accelerations rotated by ``R(w T)``).
- Legs are addressed by name and kept in the machine's order.
- Every time-dependent quantity is periodic in the sense ``x(t + T) = x(t) +
  L forward`` for positions (L the stride) and ``x(t + T) = x(t)`` for
  velocities, accelerations and stance masks, for all t: the program of
  ``n_cycles`` cycles is a window ``[0, n_cycles T]`` on that periodic motion.
  A leg that swings at t = 0 starts mid-swing on its periodic profile.

Layout
------
The gait layer (imports only :mod:`gaitopt.mechanics`, :mod:`gaitopt.machine` and
the ground floor):

- :mod:`~gaitopt.gait.phases`: :class:`PhaseTable`, :func:`pattern`,
  :func:`layout_from_feet`, :data:`PATTERNS`, :data:`MIN_STANCE`;
- :mod:`~gaitopt.gait.schedule`: :class:`Phase`, :class:`NodeGrid`,
  :class:`ContactSchedule` (which owns the step from a phase table to a schedule);
- :mod:`~gaitopt.gait.program`: :class:`GaitParameters`, :class:`Foothold`,
  :class:`GaitProgram`, :func:`make_program`;
- :mod:`~gaitopt.gait.swing`: the swing-foot profiles;
- :mod:`~gaitopt.gait.motion`: the body's horizontal motion, one object per kind
  (:class:`~gaitopt.gait.motion.Straight`, :class:`~gaitopt.gait.turning.ArcMotion`,
  :class:`~gaitopt.gait.motion.Ramped`), which the program asks what its body does;
- :mod:`~gaitopt.gait.turning`: the arc of a turning program (:class:`~gaitopt.gait.turning.ArcMotion`);
- :mod:`~gaitopt.gait.vertical`: the vertical (ballistic) profile of the nominal body;
- :mod:`~gaitopt.gait.startstop`: the speed ramps of a program that starts or stops at rest;
- :mod:`~gaitopt.gait.terrain`: the ground, one class per kind (:class:`~gaitopt.gait.terrain.Flat`,
  :class:`~gaitopt.gait.terrain.Step`, :class:`~gaitopt.gait.terrain.Slope`,
  :class:`~gaitopt.gait.terrain.HeightMap`); :mod:`~gaitopt.gait.ground`: what it adds to a program;
- :mod:`~gaitopt.gait.sequence`: gait sequences (:class:`~gaitopt.gait.sequence.Segment`,
  :func:`~gaitopt.gait.sequence.make_sequence`): one program changing pattern and speed over its cycles;
- :mod:`~gaitopt.gait.ik`: the legs' inverse kinematics;
- :mod:`~gaitopt.gait.checks`: the argument checks they share.
"""
from __future__ import annotations

from ..errors import GaitError
from .phases import MIN_STANCE, PATTERNS, PhaseTable, layout_from_feet, pattern
from .ik import LegIK
from .program import Foothold, GaitParameters, GaitProgram, make_program
from .schedule import ContactSchedule, NodeGrid, Phase
from .sequence import Segment, make_sequence

__all__ = ["PATTERNS", "MIN_STANCE", "PhaseTable", "pattern", "layout_from_feet", "Phase", "NodeGrid",
           "ContactSchedule", "GaitParameters", "Foothold", "GaitProgram", "make_program", "GaitError", "LegIK",
           "Segment", "make_sequence"]
