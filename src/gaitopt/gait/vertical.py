"""The vertical part of a nominal body motion: level without flight phases, ballistic in flight, a quintic
between flights (see :class:`gaitopt.gait.program.GaitProgram`)."""
from __future__ import annotations

import numpy as np

from .schedule import ContactSchedule

__all__ = ["vertical_profile", "vertical_motion"]


def vertical_profile(schedule: ContactSchedule, gravity: float) -> tuple:
    """The periodic vertical offset ``z(t)`` of the nominal body, as polynomial pieces over one cycle.

    Returns ``(starts, ends, flight, coeffs)``: runs of flight (no leg down) and of support covering
    ``[starts[0], starts[0] + T)``, and each run's coefficients (6,) of ``z`` in powers of ``t - start``.
    Flight: ``z = (g tau / 2) s - (g / 2) s^2``; support between flights: the quintic matching the
    landing (``z = 0``, ``z' = -g tau_before / 2``, ``z'' = -g``) and the take-off
    (``0``, ``g tau_after / 2``, ``-g``). Without flight one support run with ``z = 0``.
    """
    b = np.asarray(schedule.boundaries)
    T = schedule.period
    fl = schedule.stance_counts() == 0
    if not fl.any():
        return np.array([0.0]), np.array([T]), np.array([False]), np.zeros((1, 6))
    k0 = int(np.flatnonzero(fl != np.roll(fl, 1))[0])  # a change of kind: the first run starts here
    starts, kinds = [], []
    for k in list(range(k0, len(fl))) + list(range(k0)):
        if not kinds or kinds[-1] != fl[k]:
            starts.append(b[k] + (T if k < k0 else 0.0))
            kinds.append(bool(fl[k]))
    starts = np.array(starts)
    ends = np.r_[starts[1:], starts[0] + T]
    dur = ends - starts
    g = float(gravity)
    n = len(starts)
    coeffs = np.zeros((n, 6))
    for r in range(n):
        if kinds[r]:
            coeffs[r, 1:3] = 0.5 * g * dur[r], -0.5 * g
            continue
        before, after = dur[(r - 1) % n], dur[(r + 1) % n]  # the flights around this support run
        D = dur[r]
        A = np.array([[1, 0, 0, 0, 0, 0], [0, 1, 0, 0, 0, 0], [0, 0, 2, 0, 0, 0],
                      [1, D, D ** 2, D ** 3, D ** 4, D ** 5], [0, 1, 2 * D, 3 * D ** 2, 4 * D ** 3, 5 * D ** 4],
                      [0, 0, 2, 6 * D, 12 * D ** 2, 20 * D ** 3]])
        coeffs[r] = np.linalg.solve(A, [0.0, -0.5 * g * before, -g, 0.0, 0.5 * g * after, -g])
    return starts, ends, np.array(kinds), coeffs


def vertical_motion(profile: tuple, t, period: float):
    """``(z, z', z'')`` of :func:`vertical_profile` at times ``t`` (any real, periodic) [m, m/s, m/s^2]."""
    starts, _, _, coeffs = profile
    t = np.asarray(t, dtype=float)
    local = starts[0] + (t - starts[0]) % period
    r = np.clip(np.searchsorted(starts, local, side="right") - 1, 0, len(starts) - 1)
    s = local - starts[r]
    c = coeffs[r]
    z = sum(c[..., i] * s ** i for i in range(6))
    dz = sum(i * c[..., i] * s ** (i - 1) for i in range(1, 6))
    ddz = sum(i * (i - 1) * c[..., i] * s ** (i - 2) for i in range(2, 6))
    return z, dz, ddz
