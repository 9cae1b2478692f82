"""A gait program on terrain (:class:`gaitopt.gait.terrain.Terrain`): what the ground adds to the program's
flat motion.

The program is planned on the flat ground first (footholds, swings, the nominal body); the terrain then
lifts, along ``up``:

- a stance foot by the terrain height ``h(F)`` under its flat foothold ``F`` (its normal is the terrain's
  there);
- a swinging foot from ``h(A)`` to ``h(B)`` (the footholds it leaves and reaches) with the swing's own
  minimum-jerk progress ``s(tau)``, plus the height difference again as extra clearance by the swing's
  bump ``b(tau)``: ``h(A) + (h(B) - h(A)) s + |h(B) - h(A)| b``; zero velocity and acceleration at both
  ends, as on flat ground;
- the nominal body by the mean terrain height under the legs' nominal foot points (the points below the
  hips that move with the body), so that the body keeps its height above the ground it walks on.

A periodic program needs a terrain that repeats with its cycle: after one cycle every foothold is the
terrain's under the moved foothold, up to one common rise (a slope climbed along its fall line rises the
same for every foot; one crossed along its contour does not rise). :meth:`Terrain.cycle_rise
<gaitopt.gait.terrain.Terrain.cycle_rise>` finds that rise or refuses the terrain, naming the leg and the
footholds.

On the plain ground (:attr:`Terrain.plain <gaitopt.gait.terrain.Terrain>`, the flat kind) nothing is lifted and
nothing is evaluated.
"""
from __future__ import annotations

import numpy as np

from ..errors import GaitError
from .swing import bump, leg_runs_at, min_jerk

__all__ = ["foot_lift", "body_lift", "check_swing_clearance"]


def foot_lift(terrain, plans, cycle, local, phase):
    """Lift of every foot by the terrain: ``(lift, dlift, ddlift, normal)``, (K, N) [m, m/s, m/s^2] along up
    and (K, N, 3) the ground normal under the foot (at the foothold in stance; at the foothold it reaches
    while swinging). Legs that never stand are not lifted; on the plain ground no foot is (normal ``up``).
    The footholds are where each leg's body motion holds them (:func:`gaitopt.gait.swing.leg_runs_at`)."""
    K, N = len(local), len(plans)
    lift, dlift, ddlift = np.zeros((K, N)), np.zeros((K, N)), np.zeros((K, N))
    normal = np.broadcast_to(np.asarray(terrain.up, float), (K, N, 3)).copy()
    if terrain.plain:
        return lift, dlift, ddlift, normal
    for j, plan in enumerate(plans):
        sw, tau, dur, A, B = leg_runs_at(plan, cycle, local, phase)
        if plan.mode == "air":
            continue
        hA, nA = terrain.height_and_normal(A)
        hB, nB = terrain.height_and_normal(B)
        dh = hB - hA
        s, ds, dds = min_jerk(tau)
        b, db, ddb = bump(tau)
        lift[:, j] = hA + dh * s + np.abs(dh) * b
        dlift[:, j] = (dh * ds + np.abs(dh) * db) / dur
        ddlift[:, j] = (dh * dds + np.abs(dh) * ddb) / (dur * dur)
        normal[:, j] = np.where(sw[:, None], nB, nA)
    return lift, dlift, ddlift, normal


def body_lift(terrain, motion, points, t):
    """The nominal body's lift by the terrain at times ``t``: ``(o, do, ddo)`` [m, m/s, m/s^2], each of the
    shape of ``t``: :meth:`Terrain.body_lift <gaitopt.gait.terrain.Terrain.body_lift>` of the legs' nominal
    foot points ``points`` (N, 3) (their places at ``t = 0``) moving with the body ``motion``
    (:meth:`gaitopt.gait.motion.BodyMotion.points`); zero on the plain ground, without evaluating the motion."""
    if terrain.plain:
        z = np.zeros(np.shape(t))
        return z, z.copy(), z.copy()
    return terrain.body_lift(*motion.points(t, points))


def check_swing_clearance(terrain, program, samples_per_cycle: int = 400) -> None:
    """GaitError (key ``gait.step_height``) if a swinging foot passes below the terrain, naming the leg and
    the instant; ``samples_per_cycle`` instants per cycle over the whole program. Nothing to check on one plane
    (:attr:`Terrain.plane_angle <gaitopt.gait.terrain.Terrain.plane_angle>`): a swing's straight chord over
    a plane clears it by the bump."""
    if terrain.plane_angle is not None:
        return
    t = np.linspace(0.0, program.duration, samples_per_cycle * program.n_cycles + 1)
    pos, _, _, stance = program.foot_motion(t)
    up = np.asarray(terrain.up, float)
    gap = pos @ up - terrain.height(pos)
    gap = np.where(stance, np.inf, gap)
    k, j = np.unravel_index(int(np.argmin(gap)), gap.shape)
    if gap[k, j] < -1e-9:
        raise GaitError(f"the swing of leg {program.leg_names[j]} passes {-gap[k, j] * 1000:.3g} mm below the "
                        f"terrain at t={t[k]:.4g} s: raise the step height", key="gait.step_height")
