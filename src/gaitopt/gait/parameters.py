"""The numbers of a gait (:class:`GaitParameters`): cycle, stride or speed, step height, body height,
duty factor, direction of travel and turn, validated on construction. :mod:`gaitopt.gait.program` builds a
program from them and a contact schedule.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from .checks import check_feet, check_n_cycles, check_real, check_unit
from ..errors import GaitError
from .startstop import check_boundaries
from .turning import resolve_turn

__all__ = ["GaitParameters"]


# --- parameters ------------------------------------------------------------------------

@dataclass(frozen=True, kw_only=True)
class GaitParameters:
    """Numbers of a gait program (all keyword-only).

    Parameters
    ----------
    cycle_time : float
        T [s] > 0, duration of one gait cycle.
    step_height : float
        h [m] >= 0: clearance of a swinging foot above the ground at mid-swing.
    nominal_feet : array_like, shape (N, 3)
        Nominal foot positions in the body frame [m], legs in the machine's
        order. Only their horizontal part (perpendicular to ``up``) is used: it
        sets the stance width and length; the feet stand on the ground,
        ``body_height`` below the body.
    speed : float, optional
        v [m/s], body speed along ``forward`` (negative walks backwards).
    step_length : float, optional
        L [m], the stride: travel of each foot relative to the ground per cycle,
        ``L = v T``. Give ``speed`` or ``step_length`` (or both, consistent); the
        other is derived. With :func:`dataclasses.replace` set the one you change
        and the other to None.
    n_cycles : int
        Number of cycles of the program, >= 1.
    body_height : float, optional
        Height [m] > 0 of the body origin above the ground along ``up``; by
        default the mean depth of the nominal feet below the body.
    duty_factor : float, optional
        beta in (0, 1); when given it must match the phase table or schedule.
    forward : array_like (3,)
        Direction of travel in the body frame, normalised; perpendicular to ``up``.
    up : array_like (3,), optional
        Unit vertical; by default ``-gravity / |gravity|`` of the machine given to
        :func:`make_program`, else +Z.
    gravity : float, optional
        |g| [m/s^2] > 0, for the ballistic body motion of flight phases; by default
        that of the machine given to :func:`make_program`, else 9.81.
    yaw_rate : float, optional
        w [rad/s], the constant turning rate of the body about ``up`` (positive
        turns left); default 0, a straight walk. With speed 0 the body turns on
        the spot.
    turn_radius : float, optional
        Signed radius [m] of the body's path (positive: the centre on the
        left), ``w = v / turn_radius``; needs a non-zero speed. Give
        ``yaw_rate`` or ``turn_radius`` (or both, consistent); the other is
        derived (None without a path radius).
    start, stop : {"periodic", "rest", "free"}
        What the program does at its ends (:mod:`gaitopt.gait.startstop`): "periodic" (both, the default:
        the horizon repeats), or each "rest" (the nominal speed ramps from or to zero over the first or
        last cycle; the NLP holds the body at rest there: zero twist and accelerations) or "free" (the
        steady speed; the NLP leaves the state there free).
    """

    cycle_time: float
    step_height: float
    nominal_feet: tuple
    speed: float | None = None
    step_length: float | None = None
    n_cycles: int = 1
    body_height: float | None = None
    duty_factor: float | None = None
    forward: tuple = (1.0, 0.0, 0.0)
    up: tuple | None = None
    gravity: float | None = None
    yaw_rate: float | None = None
    turn_radius: float | None = None
    start: str = "periodic"
    stop: str = "periodic"

    def __post_init__(self):
        T = check_real(self.cycle_time, "gait.cycle_time", "cycle time")
        if T <= 0:
            raise GaitError(f"cycle time must be > 0 s, got {T}", key="gait.cycle_time")
        h = check_real(self.step_height, "gait.step_height", "step height")
        if h < 0:
            raise GaitError(f"step height must be >= 0 m, got {h}", key="gait.step_height")
        n = check_n_cycles(self.n_cycles)
        v = None if self.speed is None else check_real(self.speed, "gait.speed", "speed")
        L = None if self.step_length is None else check_real(self.step_length, "gait.step_length", "step length")
        if v is None and L is None:
            raise GaitError("give the body speed or the step length", key="gait.speed")
        if v is None:
            v = L / T
        elif L is None:
            L = v * T
        elif abs(L - v * T) > 1e-9 * max(1.0, abs(L)):
            raise GaitError(f"step length {L} m does not equal speed x cycle time = {v} m/s x {T} s = {v * T} m",
                            key="gait.step_length")
        feet = check_feet(self.nominal_feet, None)
        bh = self.body_height
        if bh is not None:
            bh = check_real(bh, "gait.body_height", "body height")
            if bh <= 0:
                raise GaitError(f"body height must be > 0 m, got {bh}", key="gait.body_height")
        beta = self.duty_factor
        if beta is not None:
            beta = check_real(beta, "gait.duty_factor", "duty factor")
            if not 0.0 < beta < 1.0:
                raise GaitError(f"duty factor must be in (0, 1), got {beta}", key="gait.duty_factor")
        grav = self.gravity
        if grav is not None:
            grav = check_real(grav, "gait.gravity", "gravity")
            if grav <= 0:
                raise GaitError(f"gravity must be > 0 m/s^2, got {grav}", key="gait.gravity")
        fwd = check_unit(self.forward, "gait.forward", "forward")
        up = None if self.up is None else check_unit(self.up, "gait.up", "up")
        if up is not None and abs(float(np.dot(fwd, up))) > 1e-9:
            raise GaitError(f"forward {fwd.tolist()} is not perpendicular to up {up.tolist()}", key="gait.forward")
        w, rad = resolve_turn(v, self.yaw_rate, self.turn_radius)
        check_boundaries(self.start, self.stop, w)
        for name, value in (("yaw_rate", w), ("turn_radius", rad), ("cycle_time", T), ("step_height", h),
                            ("n_cycles", n), ("speed", v), ("step_length", L), ("body_height", bh),
                            ("duty_factor", beta),
                            ("nominal_feet", tuple(tuple(r) for r in feet.tolist())),
                            ("forward", tuple(fwd.tolist())), ("gravity", grav),
                            ("up", None if up is None else tuple(up.tolist()))):
            object.__setattr__(self, name, value)

    @property
    def stride(self) -> float:
        """L [m], foot travel relative to the ground per cycle (= ``step_length``)."""
        return self.step_length

    @property
    def nominal_feet_array(self) -> np.ndarray:
        """Nominal foot positions as given, shape (N, 3) [m]."""
        return np.array(self.nominal_feet)

    def resolved(self, up=None, gravity=None) -> "GaitParameters":
        """A copy with ``up``, ``body_height`` and ``gravity`` filled in.

        Parameters
        ----------
        up : array_like (3,), optional
            Used when ``self.up`` is None (e.g. ``-gravity/|gravity|``); +Z if both are None.
        gravity : float, optional
            |g| [m/s^2] used when ``self.gravity`` is None; 9.81 if both are None.
        """
        u = check_unit(self.up if self.up is not None else (up if up is not None else (0.0, 0.0, 1.0)), "gait.up", "up")
        if abs(float(np.dot(np.array(self.forward), u))) > 1e-9:
            raise GaitError(f"forward {list(self.forward)} is not perpendicular to up {u.tolist()}",
                            key="gait.forward")
        bh = self.body_height
        if bh is None:
            bh = -float(np.mean(self.nominal_feet_array @ u))
            if not bh > 0:
                raise GaitError(f"cannot derive the body height: the nominal feet are not below the body "
                                f"(mean height {-bh:.6g} m along up); give body_height", key="gait.body_height")
        g = self.gravity if self.gravity is not None else (9.81 if gravity is None else float(gravity))
        return replace(self, up=tuple(u.tolist()), body_height=bh, gravity=g)
