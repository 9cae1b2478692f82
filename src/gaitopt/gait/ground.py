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
same for every foot; one crossed along its contour does not rise). :func:`cycle_rise` finds that rise or
refuses the terrain, naming the leg and the footholds.
"""
from __future__ import annotations

import numpy as np

from ..errors import GaitError
from .swing import bump, leg_runs_at, min_jerk

__all__ = ["foot_lift", "body_lift", "cycle_rise", "check_swing_clearance"]

#: Tolerance [m] of the common rise of the footholds over a cycle.
RISE_TOL = 1e-9


def foot_lift(terrain, plans, cycle, local, phase, remap=None):
    """Lift of every foot by the terrain: ``(lift, dlift, ddlift, normal)``, (K, N) [m, m/s, m/s^2] along up
    and (K, N, 3) the ground normal under the foot (at the foothold in stance; at the foothold it reaches
    while swinging). Legs that never stand are not lifted. ``remap(j, points)`` moves leg j's footholds (a
    start or a stop)."""
    K, N = len(local), len(plans)
    lift, dlift, ddlift = np.zeros((K, N)), np.zeros((K, N)), np.zeros((K, N))
    normal = np.broadcast_to(np.asarray(terrain.up, float), (K, N, 3)).copy()
    for j, plan in enumerate(plans):
        sw, tau, dur, A, B = leg_runs_at(plan, cycle, local, phase,
                                         None if remap is None else (lambda pts, j=j: remap(j, pts)))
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


def body_lift(terrain, points, velocities, accelerations):
    """The nominal body's lift by the terrain: ``(o, do, ddo)`` [m, m/s, m/s^2], the mean terrain height under
    the legs' nominal foot points ``points`` (K, N, 3) moving at ``velocities`` and ``accelerations``
    (K, N, 3); the rates by the terrain's gradient (exact on a slope, zero on the levels of a step)."""
    up = np.asarray(terrain.up, float)
    h, n = terrain.height_and_normal(points)
    grad = n / np.sum(n * up, axis=-1, keepdims=True)
    grad = up - grad  # horizontal: h(p + d) = h(p) + grad . d
    o = h.mean(axis=-1)
    do = np.sum(grad * velocities, axis=-1).mean(axis=-1)
    ddo = np.sum(grad * accelerations, axis=-1).mean(axis=-1)
    return o, do, ddo


def cycle_rise(terrain, leg_names, footholds, moved) -> float:
    """The common rise [m] of the terrain over one cycle: ``h(moved) - h(footholds)`` for every flat foothold
    of the cycle (``footholds``, ``moved``: lists of (leg index, (3,)) pairs, ``moved`` carried one cycle on).

    Raises
    ------
    GaitError
        Key ``terrain``: the terrain does not repeat with the cycle (naming the leg and the places), or its
        normal changes between the two footholds.
    """
    if terrain.kind == "flat" or not footholds:
        return 0.0
    rises = []
    for (j, F), (_, G) in zip(footholds, moved):
        (hF, nF), (hG, nG) = terrain.height_and_normal(F), terrain.height_and_normal(G)
        rises.append((float(hG - hF), j, F, G, float(np.abs(nG - nF).max())))
    r0 = rises[0][0]
    for r, j, F, G, dn in rises:
        if abs(r - r0) > RISE_TOL or dn > 1e-9:
            raise GaitError(
                f"the terrain does not repeat with the gait's cycle: under leg {leg_names[j]} it rises "
                f"{r:.4g} m from the foothold at {np.round(F, 4).tolist()} to the next cycle's at "
                f"{np.round(G, 4).tolist()}, under leg {leg_names[rises[0][1]]} {r0:.4g} m; a periodic program "
                "needs ground that repeats with its cycle (flat ground or a slope); a single step or a rough "
                "height map needs a non-periodic program", key="terrain")
    return r0


def check_swing_clearance(terrain, program, samples_per_cycle: int = 400) -> None:
    """GaitError (key ``gait.step_height``) if a swinging foot passes below the terrain, naming the leg and
    the instant; ``samples_per_cycle`` instants per cycle over the whole program."""
    if terrain.kind in ("flat", "slope"):  # a swing's straight chord over a plane clears it by the bump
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
