"""Programs that start or stop at rest (``gait.start``, ``gait.stop``): the nominal body's speed ramps and
the footholds that follow from it.

A periodic program walks at constant speed v for ever; its window ``[0, D]`` (``D = n_cycles T``) repeats.
A program that starts at rest ramps the nominal speed from 0 to v over its first cycle, one that stops at
rest from v to 0 over its last, by the minimum-jerk progress ``s(tau) = 10 tau^3 - 15 tau^4 + 6 tau^5``
(zero acceleration at both ends of a ramp), and is at rest before 0 and after D. With ``"free"`` the speed
stays v at that end and the NLP leaves the state there free.

The distance the nominal body has covered, ``X(t) = integral of v sigma``, replaces ``v t`` everywhere: a
stance run that holds its foot at ``home + v t_mid forward`` on the periodic program holds it at
``home + X(t_mid) forward`` (:meth:`SpeedProfile.remap`), so the first steps are short, the last ones too,
and a leg standing at the start or the end stands at its home place; the swings go between the remapped
footholds by the same profile.
"""
from __future__ import annotations

import numpy as np

from ..errors import GaitError
from .swing import min_jerk_terms

__all__ = ["BOUNDARIES", "SpeedProfile", "check_boundaries", "ramp"]

#: What a program does at its start and its end.
BOUNDARIES = ("periodic", "rest", "free")


def check_boundaries(start, stop, yaw_rate):
    """``(start, stop)`` validated: both "periodic", or each "rest" or "free" (GaitError naming the key)."""
    for key, v in (("gait.start", start), ("gait.stop", stop)):
        if v not in BOUNDARIES:
            raise GaitError(f"must be one of {', '.join(BOUNDARIES)}, got {v!r}", key=key)
    if (start == "periodic") != (stop == "periodic"):
        key = "gait.stop" if start != "periodic" else "gait.start"
        raise GaitError(f"a program is periodic at both ends or at neither (start {start!r}, stop {stop!r}): give "
                        "\"rest\" or \"free\" for both", key=key)
    if start == "periodic":
        return start, stop
    if yaw_rate:
        raise GaitError("a turning program cannot start or stop at rest yet (give start = stop = \"periodic\")",
                        key="gait.start")
    return start, stop  # the cycles a ramp needs: gaitopt.gait.program.GaitProgram


def ramp(tau):
    """Minimum-jerk progress, its integral and its two derivatives at ``tau`` in [0, 1] (a speed ramp's
    shape: ``s``, ``S = integral of s``, ``s'``, ``s''``)."""
    s, ds, dds = min_jerk_terms(tau)
    t2 = tau * tau
    return s, t2 * t2 * (2.5 + tau * (-3.0 + tau)), ds, dds


class SpeedProfile:
    """The nominal speed ``v sigma(t)`` and distance ``X(t)`` of a program that starts or stops at rest."""

    def __init__(self, speed: float, cycle_time: float, n_cycles: int, start: str, stop: str):
        self.v, self.T, self.D = float(speed), float(cycle_time), float(n_cycles) * float(cycle_time)
        self.ramp_up, self.ramp_down = start == "rest", stop == "rest"

    def motion(self, t):
        """``(X, V, A)``: distance [m], speed [m/s] and acceleration [m/s^2] of the nominal body along forward
        at times ``t`` (any real; at rest before 0 and after D at an end that is "rest")."""
        t = np.asarray(t, dtype=float)
        v, T, D = self.v, self.T, self.D
        X, V, A = v * t, np.full(t.shape, v), np.zeros(t.shape)
        if self.ramp_up:
            tau = np.clip(t / T, 0.0, 1.0)
            s, S, ds, _ = ramp(tau)
            inside = t < T
            X = np.where(inside, v * T * S, v * (T * 0.5 + (t - T)))  # S(1) = 1/2
            V = np.where(inside, v * s, v)
            A = np.where((t > 0) & inside, v * ds / T, 0.0)
        if self.ramp_down:
            t0 = D - T
            tau = np.clip((t - t0) / T, 0.0, 1.0)
            s, S, ds, _ = ramp(tau)
            X0 = self._before_down()
            late = t > t0
            X = np.where(late, X0 + v * T * (tau - S), X)
            V = np.where(late, v * (1.0 - s), V)
            A = np.where(late & (t < D), -v * ds / T, np.where(late, 0.0, A))
        return X, V, A

    def _before_down(self) -> float:
        """X at the start of the ramp down."""
        t0 = self.D - self.T
        if self.ramp_up:
            return self.v * (self.T * 0.5 + (t0 - self.T)) if t0 >= self.T else float(self.v * self.T * ramp(
                np.clip(t0 / self.T, 0, 1))[1])
        return self.v * t0

    def remap(self, points, homes, forward):
        """Points (..., N, 3) of the periodic program (footholds at ``home + v t forward`` for a stance run
        centred on t) moved along ``forward`` to ``home + X(t) forward``; ``homes`` (N, 3)."""
        if self.v == 0.0:
            return np.asarray(points, dtype=float)
        p = np.asarray(points, dtype=float)
        fwd = np.asarray(forward, dtype=float)
        xi = (p - homes) @ fwd  # v t of the periodic program
        X, _, _ = self.motion(xi / self.v)
        return p + (X - xi)[..., None] * fwd
