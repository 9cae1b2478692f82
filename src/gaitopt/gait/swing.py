"""Swing-foot profiles of gait programs.

A swing lasts from lift-off to touch-down. With the normalised time
``tau = (t - t_lift) / D`` in [0, 1] (D the swing duration [s]), the foot moves

``p(tau) = A + (B - A) s(tau) + h b(tau) up``

from the foothold A it leaves to the foothold B it lands on (both on the ground
plane), where

- ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5`` is the minimum-jerk (quintic)
  progress: s(0) = 0, s(1) = 1, with zero first and second derivatives at both
  ends;
- ``b(tau) = 64 tau^3 (1 - tau)^3`` is the clearance bump: zero value, first and
  second derivatives at both ends, maximum exactly 1 at tau = 1/2;
- ``h`` is the step height [m] and ``up`` the unit vertical.

So the foot leaves and reaches the ground with zero velocity and zero
acceleration, and clears the ground plane by exactly ``h`` at mid-swing.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from numpy.polynomial import Polynomial

#: Coefficients (ascending powers of tau) of the minimum-jerk progress s(tau).
MIN_JERK = Polynomial([0.0, 0.0, 0.0, 10.0, -15.0, 6.0])
#: Coefficients (ascending powers of tau) of the clearance bump b(tau) = 64 tau^3 (1 - tau)^3.
BUMP = Polynomial([0.0, 0.0, 0.0, 64.0, -192.0, 192.0, -64.0])


def min_jerk(tau):
    """Minimum-jerk progress and its derivatives with respect to tau.

    Parameters
    ----------
    tau : array_like
        Normalised swing time, in [0, 1].

    Returns
    -------
    s, ds, dds : ndarray
        s(tau), ds/dtau, d2s/dtau2, each of the shape of ``tau``.
    """
    return min_jerk_terms(np.asarray(tau, dtype=float))


def min_jerk_terms(tau):
    """:func:`min_jerk` by arithmetic alone: for arrays or symbolic expressions (CasADi) of tau."""
    t2 = tau * tau
    s = t2 * tau * (10.0 + tau * (-15.0 + 6.0 * tau))
    ds = 30.0 * t2 * (1.0 - tau) ** 2
    dds = 60.0 * tau * (1.0 - tau) * (1.0 - 2.0 * tau)
    return s, ds, dds


def bump(tau):
    """Clearance bump ``64 tau^3 (1 - tau)^3`` and its derivatives with respect to tau.

    Parameters
    ----------
    tau : array_like
        Normalised swing time, in [0, 1].

    Returns
    -------
    b, db, ddb : ndarray
        b(tau), db/dtau, d2b/dtau2, each of the shape of ``tau``. b(1/2) = 1 is
        the maximum.
    """
    return bump_terms(np.asarray(tau, dtype=float))


def bump_terms(tau):
    """:func:`bump` by arithmetic alone: for arrays or symbolic expressions (CasADi) of tau."""
    u = tau * (1.0 - tau)  # u' = 1 - 2 tau, u'' = -2
    du = 1.0 - 2.0 * tau
    b = 64.0 * u ** 3
    db = 192.0 * u * u * du
    ddb = 192.0 * (2.0 * u * du * du - 2.0 * u * u)
    return b, db, ddb


def swing_motion(tau, duration, start, end, height, up):
    """Position, velocity and acceleration of a swinging foot.

    Parameters
    ----------
    tau : array_like, shape (K,)
        Normalised swing times in [0, 1].
    duration : float or array_like (K,)
        Swing duration D [s].
    start, end : array_like, shape (K, 3) or (3,)
        Footholds left at lift-off and reached at touch-down [m], world frame.
    height : float
        Step height h [m].
    up : array_like, shape (3,)
        Unit vertical of the world.

    Returns
    -------
    pos, vel, acc : ndarray, shape (K, 3)
        [m], [m/s], [m/s^2] in the world frame.
    """
    tau = np.asarray(tau, dtype=float)
    D = np.asarray(duration, dtype=float)
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    up = np.asarray(up, dtype=float)
    s, ds, dds = min_jerk(tau)
    z, dz, ddz = bump(tau)
    d = b - a
    pos = a + d * s[..., None] + height * z[..., None] * up
    vel = (d * ds[..., None] + height * dz[..., None] * up) / D[..., None]
    acc = (d * dds[..., None] + height * ddz[..., None] * up) / (D * D)[..., None]
    return pos, vel, acc


def max_swing_distance(c0, c1, d, height, up) -> float:
    """Largest distance from a reference of a swing's relative path, found exactly.

    The relative path is ``r(tau) = c0 + c1 tau + d s(tau) + h b(tau) up`` for tau
    in [0, 1]; its squared norm is a polynomial of degree 12 whose maximum is at
    an end or at a real root of its derivative.

    Parameters
    ----------
    c0, c1, d : array_like, shape (3,)
        Constant, linear and progress terms of the path [m].
    height : float
        Step height h [m].
    up : array_like, shape (3,)
        Unit vertical.

    Returns
    -------
    float
        ``max |r(tau)|`` over [0, 1] [m].
    """
    comps = [Polynomial([c0[k], c1[k]]) + d[k] * MIN_JERK + height * up[k] * BUMP for k in range(3)]
    sq = sum(p * p for p in comps)
    crit = sq.deriv().roots()
    crit = crit[np.abs(crit.imag) < 1e-9].real
    cand = np.concatenate([[0.0, 1.0], crit[(crit > 0.0) & (crit < 1.0)]])
    return float(np.sqrt(max(0.0, float(np.max(sq(cand))))))


# --- one leg's periodic motion ------------------------------------------------------------

@dataclass(frozen=True, eq=False)
class LegPlan:
    """One leg's periodic foot motion, tabulated per phase of the contact schedule.

    Positions are those of cycle 0, laid out by the program's body motion (``motion``), which carries them to
    any other cycle (:meth:`gaitopt.gait.motion.BodyMotion.transform`).

    Attributes
    ----------
    mode : {"cyclic", "stance", "air"}
        "stance": never lifts (only with a zero stride); "air": never stands and
        rides ``height`` above its home point, moving with the body.
    runs : tuple of (t_start, t_end, stands)
        The leg's intervals over one cycle from its first lift-off [s].
    run_feet : ndarray, shape (R, 2, 3)
        Foothold left and foothold reached in each run [m] (equal in stance).
    t_start, t_end : ndarray, shape (P,)
        The run holding each phase, in that phase's cycle time [s] (may leave [0, T]).
    swing : ndarray of bool, shape (P,)
    feet : ndarray, shape (P, 2, 3)
        ``run_feet`` of the run holding each phase, in that phase's cycle [m].
    home : ndarray, shape (3,)
        The nominal foot point on the ground at t = 0 [m].
    motion : BodyMotion
        The body's horizontal motion (:mod:`gaitopt.gait.motion`): the layout of the footholds and where they
        lie in every cycle.
    """

    mode: str
    runs: tuple
    run_feet: np.ndarray
    t_start: np.ndarray
    t_end: np.ndarray
    swing: np.ndarray
    feet: np.ndarray
    home: np.ndarray
    motion: object


def plan_leg(runs, boundaries, home, motion, offsets=None) -> LegPlan:
    """Footholds and swing ends of one leg.

    Each stance run ``[t_td, t_lo)`` holds the foot at ``motion.place(t_mid, home)`` with ``t_mid`` its middle
    (``home + v t_mid forward`` when straight; turning, the nominal body pose at mid-stance applied to the
    home point); a swing goes from the previous stance's foothold to the next one's (the first swing of the
    cycle leaves the last foothold of the previous cycle, ``motion.transform(-1, .)`` of this one's).

    Parameters
    ----------
    runs : list of (t_start, t_end, stands)
        From :meth:`gaitopt.gait.ContactSchedule.leg_runs`.
    boundaries : sequence of float, length P + 1
        Phase boundaries of the schedule [s].
    home : array_like, shape (3,)
        Nominal foot point on the ground plane at t = 0 [m].
    motion : BodyMotion
        The program's horizontal body motion (:mod:`gaitopt.gait.motion`).
    offsets : dict, optional
        ``{run: (3,)}``: stance runs whose foothold moves by that much [m] (in cycle 0; the other cycles' move
        with the cycle's shift or turn).
    """
    b = np.asarray(boundaries, dtype=float)
    P, T = len(b) - 1, b[-1]
    home = np.asarray(home, dtype=float)
    if len(runs) == 1:
        stands = bool(runs[0][2])
        feet = np.broadcast_to(home, (P, 2, 3)).copy()
        return LegPlan("stance" if stands else "air", tuple(runs), feet[:1], np.zeros(P), np.full(P, T),
                       np.full(P, not stands), feet, home, motion)
    hold = {r: motion.place(0.5 * (a + e), home) for r, (a, e, s) in enumerate(runs) if s}
    for r, d in (offsets or {}).items():
        hold[r] = hold[r] + np.asarray(d, dtype=float)
    last = len(runs) - 1  # runs start with a swing and end with a stance
    run_feet = np.empty((len(runs), 2, 3))
    for r, (_, _, s) in enumerate(runs):
        if s:
            run_feet[r] = hold[r]
        else:
            run_feet[r, 0] = hold[r - 1] if r > 0 else motion.transform(-1, hold[last])
            run_feet[r, 1] = hold[r + 1]
    t_start, t_end = np.empty(P), np.empty(P)
    swing, feet = np.empty(P, bool), np.empty((P, 2, 3))
    for k in range(P):
        mid = 0.5 * (b[k] + b[k + 1])
        for shift in (0.0, -T):  # the run holding phase k began in this cycle or the previous one
            r = next((r for r, (a, e, s) in enumerate(runs) if a <= mid - shift < e), None)
            if r is not None:
                break
        a, e, s = runs[r]
        t_start[k], t_end[k], swing[k] = a + shift, e + shift, not s
        feet[k] = run_feet[r] if shift == 0.0 else motion.transform(-1, run_feet[r])
    return LegPlan("cyclic", tuple(runs), run_feet, t_start, t_end, swing, feet, home, motion)


def leg_motion(plan: LegPlan, t, cycle, local, phase, height, up):
    """Foot position, velocity and acceleration of one leg of a periodic program at located times: cycle 0's
    motion, carried rigidly to each instant's cycle by ``plan.motion``.

    Parameters
    ----------
    plan : LegPlan
    t, cycle, local, phase : ndarray, shape (K,)
        Times [s] and their cycle, time in cycle [s] and phase index
        (:meth:`gaitopt.gait.ContactSchedule.locate`).
    height : float
        Step height [m].
    up : array_like, shape (3,)

    Returns
    -------
    pos, vel, acc : ndarray, shape (K, 3)
    """
    up = np.asarray(up, dtype=float)
    K = len(t)
    mo = plan.motion
    if plan.mode == "air":
        return mo.points(np.asarray(t, dtype=float), plan.home + height * up)
    feet = plan.feet[phase]
    pos, vel, acc = feet[:, 0].copy(), np.zeros((K, 3)), np.zeros((K, 3))
    sw = plan.swing[phase]
    if np.any(sw):
        ts, te = plan.t_start[phase[sw]], plan.t_end[phase[sw]]
        tau = np.clip((local[sw] - ts) / (te - ts), 0.0, 1.0)
        pos[sw], vel[sw], acc[sw] = swing_motion(tau, te - ts, feet[sw, 0], feet[sw, 1], height, up)
    c = np.asarray(cycle)
    return mo.transform(c, pos), mo.rotate(c, vel), mo.rotate(c, acc)


def leg_excursion(plan: LegPlan, home, height, up) -> float:
    """Largest distance [m] of the foot from its nominal point relative to the nominal body.

    A leg in the air rides ``height`` above it, one that always stands does not move; a stepping leg's is
    its body motion's (:meth:`gaitopt.gait.motion.BodyMotion.leg_excursion`: exact when straight, sampled
    when turning).
    """
    if plan.mode == "air":
        return float(height)
    if plan.mode == "stance":
        return 0.0
    return plan.motion.leg_excursion(plan, np.asarray(home, dtype=float), height, up)


def leg_runs_at(plan: LegPlan, cycle, local, phase):
    """Where one leg is in its run at located times (as :func:`leg_motion` locates them).

    Returns
    -------
    swing : ndarray of bool (K,)
    tau, duration : ndarray (K,)
        Normalised swing time and swing duration [s] (0 and 1 in stance).
    start, end : ndarray (K, 3)
        The footholds the run leaves and reaches [m], world frame, on the flat ground of the program (equal
        in stance), where the body motion holds them (:meth:`gaitopt.gait.motion.BodyMotion.remap`: moved
        for a start, a stop or a sequence). A leg that never stands ("air") reports no run: ``swing`` all
        False, ``start`` NaN.
    """
    K = len(local)
    if plan.mode == "air":
        nan = np.full((K, 3), np.nan)
        return np.zeros(K, bool), np.zeros(K), np.ones(K), nan, nan.copy()
    feet = plan.feet[phase]
    sw = plan.swing[phase].copy()
    tau, dur = np.zeros(K), np.ones(K)
    if np.any(sw):
        ts, te = plan.t_start[phase[sw]], plan.t_end[phase[sw]]
        tau[sw], dur[sw] = np.clip((local[sw] - ts) / (te - ts), 0.0, 1.0), te - ts
    c, mo = np.asarray(cycle), plan.motion
    a, b = mo.transform(c, feet[:, 0]), mo.transform(c, feet[:, 1])
    return sw, tau, dur, mo.remap(a, plan.home), mo.remap(b, plan.home)
