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
    tau = np.asarray(tau, dtype=float)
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
    tau = np.asarray(tau, dtype=float)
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
