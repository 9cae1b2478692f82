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
  speed t forward``.
- Legs are addressed by name and kept in the machine's order.
- Every time-dependent quantity is periodic in the sense ``x(t + T) = x(t) +
  L forward`` for positions (L the stride) and ``x(t + T) = x(t)`` for
  velocities, accelerations and stance masks, for all t: the program of
  ``n_cycles`` cycles is a window ``[0, n_cycles T]`` on that periodic motion.
  A leg that swings at t = 0 starts mid-swing on its periodic profile.
"""
from __future__ import annotations

import math
from fractions import Fraction
from dataclasses import dataclass, field, replace
from typing import NamedTuple

import numpy as np

from .errors import GaitError
from .swing import LegPlan, leg_excursion, leg_motion, plan_leg

#: Names understood by :func:`pattern` ("tetrapod" is an alias of "ripple").
PATTERNS = ("tripod", "ripple", "tetrapod", "wave", "crawl")
_DEFAULT_DUTY = {"tripod": 0.5, "ripple": 2.0 / 3.0, "wave": 5.0 / 6.0, "crawl": 0.75}
_MIN_DUTY = {"tripod": 0.5, "ripple": 2.0 / 3.0, "wave": 0.5, "crawl": 0.75}
_N_LEGS = {"tripod": 6, "ripple": 6, "wave": 6, "crawl": 4}
_POSITIONS = {6: ("F", "M", "H"), 4: ("F", "H")}
#: Two phase events closer than this (in cycles) are one event.
_PHASE_TOL = 1e-12
#: Minimum number of stance legs at every instant.
MIN_STANCE = 3


# --- small validators -----------------------------------------------------------

def _real(value, key, what) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GaitError(f"{what} must be a number, got {value!r}", key=key) from None
    if not math.isfinite(v):
        raise GaitError(f"{what} must be finite, got {value!r}", key=key)
    return v


def _unit(value, key, what) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise GaitError(f"{what} must be 3 numbers, got {value!r}", key=key) from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise GaitError(f"{what} must be 3 finite numbers, got {value!r}", key=key)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise GaitError(f"{what} must not be the zero vector", key=key)
    return v / n


def _names(leg_names, key="gait.legs") -> tuple:
    names = tuple(leg_names)
    if not names or not all(isinstance(n, str) and n for n in names):
        raise GaitError(f"leg names must be non-empty strings, got {leg_names!r}", key=key)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise GaitError(f"leg names repeat: {', '.join(dup)}", key=key)
    return names


def _feet(value, n_legs, key="gait.nominal_feet") -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GaitError(f"nominal feet must be an (N, 3) array of numbers, got {value!r}", key=key) from None
    if a.ndim != 2 or a.shape[1] != 3 or (n_legs is not None and a.shape[0] != n_legs):
        want = f"({n_legs}, 3)" if n_legs is not None else "(N, 3)"
        raise GaitError(f"nominal feet must have shape {want} (one row per leg), got {a.shape}", key=key)
    if not np.all(np.isfinite(a)):
        raise GaitError("nominal feet have non-finite entries", key=key)
    return a


def _legs_text(names) -> str:
    return ", ".join(names) if len(names) else "none"


# --- layouts ---------------------------------------------------------------------

def layout_from_feet(leg_names, nominal_feet_body, forward=(1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)) -> dict:
    """Sides and fore-aft order of legs from their nominal foot positions.

    Parameters
    ----------
    leg_names : sequence of str, length N
    nominal_feet_body : array_like, shape (N, 3)
        Nominal foot positions in the body frame [m].
    forward, up : array_like, shape (3,)
        Forward and vertical directions in the body frame; ``left = up x forward``.

    Returns
    -------
    dict
        ``{name: (side, index_from_front)}`` with side ``"L"`` (positive lateral
        coordinate ``foot . left``) or ``"R"``, and index 0 for the foremost leg
        of its side.

    Raises
    ------
    GaitError
        A foot on the body's mid-plane, the sides holding different numbers of
        legs, or two legs of a side level along ``forward``.
    """
    names = _names(leg_names)
    feet = _feet(nominal_feet_body, len(names))
    up_v = _unit(up, "gait.up", "up")
    fwd = _unit(forward, "gait.forward", "forward")
    fwd = fwd - np.dot(fwd, up_v) * up_v
    if np.linalg.norm(fwd) < 1e-9:
        raise GaitError("forward is parallel to up", key="gait.forward")
    fwd /= np.linalg.norm(fwd)
    left = np.cross(up_v, fwd)
    lat, lon = feet @ left, feet @ fwd
    scale = max(float(np.abs(feet).max()), 1e-9)
    layout = {}
    for side, sel in (("L", lat > 1e-9 * scale), ("R", lat < -1e-9 * scale)):
        idx = np.flatnonzero(sel)
        order = idx[np.argsort(-lon[idx], kind="stable")]
        for rank, i in enumerate(order):
            layout[names[i]] = (side, rank)
        if len(order) > 1 and np.min(-np.diff(lon[order])) < 1e-9 * scale:
            raise GaitError(f"legs of side {side} are level along forward; cannot order them front to rear",
                            key="gait.nominal_feet")
    mid = [n for n in names if n not in layout]
    if mid:
        raise GaitError(f"feet of legs {_legs_text(mid)} lie on the body's mid-plane; cannot tell their side",
                        key="gait.nominal_feet")
    n_left = sum(1 for s, _ in layout.values() if s == "L")
    if 2 * n_left != len(names):
        raise GaitError(f"{n_left} legs on the left and {len(names) - n_left} on the right; "
                        "a standard pattern needs equal sides", key="gait.nominal_feet")
    return layout


def _layout_from_names(names) -> dict | None:
    """Layout from conventional two-letter names such as RF/LH or FR/HL, else None."""
    pos = _POSITIONS.get(len(names))
    if pos is None:
        return None
    out = {}
    for n in names:
        u = n.upper()
        if len(u) != 2:
            return None
        side = [c for c in u if c in "LR"]
        where = [c for c in u if c in pos]
        if len(side) != 1 or len(where) != 1 or side[0] == where[0]:
            return None
        out[n] = (side[0], pos.index(where[0]))
    return out


def _roles(names, layout) -> dict:
    """Map role (e.g. "RF", "LH") -> leg name from a layout, checking it is complete."""
    pos = _POSITIONS[len(names)]
    missing = [n for n in names if n not in layout]
    if missing:
        raise GaitError(f"layout misses legs {_legs_text(missing)}", key="gait.layout")
    roles = {}
    for n in names:
        try:
            side, index = layout[n]
        except (TypeError, ValueError):
            raise GaitError(f"layout of leg '{n}' must be (side, index_from_front), got {layout[n]!r}",
                            key="gait.layout") from None
        s = str(side).strip().upper()[:1]
        if s not in ("L", "R") or not isinstance(index, (int, np.integer)) or not 0 <= index < len(pos):
            raise GaitError(f"layout of leg '{n}' must be ('L' or 'R', 0..{len(pos) - 1}), got {layout[n]!r}",
                            key="gait.layout")
        role = s + pos[int(index)]
        if role in roles:
            raise GaitError(f"legs '{roles[role]}' and '{n}' both have the place {role}", key="gait.layout")
        roles[role] = n
    return roles


# --- phase tables ------------------------------------------------------------------

@dataclass(frozen=True)
class PhaseTable:
    """Duty factor and phase offsets of a periodic gait.

    Leg j lifts off at phase ``offsets[j]``, swings during ``[offset, offset + 1 -
    duty_factor)`` (mod 1) and stands for the remaining fraction ``duty_factor``
    of the cycle.

    Parameters
    ----------
    leg_names : sequence of str, length N
    duty_factor : float
        beta in (0, 1): the fraction of the cycle each leg stands.
    offsets : sequence of float, length N
        Lift-off phases [cycles]; reduced modulo 1 into [0, 1).
    name : str
        A label (the pattern name, or "custom").
    """

    leg_names: tuple
    duty_factor: float
    offsets: tuple
    name: str = "custom"

    def __post_init__(self):
        names = _names(self.leg_names)
        beta = _real(self.duty_factor, "gait.duty_factor", "duty factor")
        if not 0.0 < beta < 1.0:
            raise GaitError(f"duty factor must be in (0, 1), got {beta}", key="gait.duty_factor")
        try:
            offs = [float(o) for o in self.offsets]
        except (TypeError, ValueError):
            raise GaitError(f"phase offsets must be numbers, got {self.offsets!r}", key="gait.offsets") from None
        if len(offs) != len(names):
            raise GaitError(f"{len(offs)} phase offsets for {len(names)} legs", key="gait.offsets")
        if not all(math.isfinite(o) for o in offs):
            raise GaitError(f"phase offsets must be finite, got {offs}", key="gait.offsets")
        offs = [o % 1.0 for o in offs]
        offs = [0.0 if o > 1.0 - _PHASE_TOL else o for o in offs]
        object.__setattr__(self, "leg_names", names)
        object.__setattr__(self, "duty_factor", beta)
        object.__setattr__(self, "offsets", tuple(offs))

    @property
    def n_legs(self) -> int:
        return len(self.leg_names)

    def offset(self, leg: str) -> float:
        """Lift-off phase of ``leg`` [cycles]."""
        return self.offsets[self._index(leg)]

    def swing_phases(self, leg: str) -> tuple:
        """``(lift_off, touch_down)`` phases of ``leg`` in [0, 1) [cycles]."""
        o = self.offset(leg)
        return o, (o + 1.0 - self.duty_factor) % 1.0

    def in_stance(self, phase) -> np.ndarray:
        """Stance masks at the given phases: shape ``phase.shape + (N,)``, bool."""
        ph = np.asarray(phase, dtype=float)[..., None]
        return ((ph - np.asarray(self.offsets)) % 1.0) >= 1.0 - self.duty_factor

    def events(self) -> np.ndarray:
        """Sorted distinct phases in [0, 1) where some leg lifts off or touches down, with 0 included."""
        offs = np.asarray(self.offsets)
        ev = np.concatenate([[0.0], offs, (offs + 1.0 - self.duty_factor) % 1.0])
        ev = np.array([_snap(e) for e in ev])
        ev = np.sort(np.where(ev > 1.0 - _PHASE_TOL, 0.0, ev))
        keep = np.concatenate([[True], np.diff(ev) > _PHASE_TOL])
        return ev[keep]

    def schedule(self, cycle_time: float) -> "ContactSchedule":
        """The :class:`ContactSchedule` of one cycle of ``cycle_time`` [s]."""
        return ContactSchedule.from_table(self, cycle_time)

    def _index(self, leg):
        try:
            return self.leg_names.index(leg)
        except ValueError:
            raise GaitError(f"no leg named '{leg}' (legs: {_legs_text(self.leg_names)})", key="gait.legs") from None


def pattern(name: str, leg_names, duty_factor=None, *, layout=None, nominal_feet=None,
            forward=(1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)) -> PhaseTable:
    """The phase table of a standard gait.

    Parameters
    ----------
    name : {"tripod", "ripple", "tetrapod", "wave", "crawl"}
        - "tripod" (6 legs, beta = 1/2 by default, beta >= 1/2): {RF, LM, RH} lift
          off at phase 0, {LF, RM, LH} at 1/2.
        - "ripple" or "tetrapod" (6 legs, beta = 2/3 by default, beta >= 2/3):
          the diagonal pairs {RF, LM}, {RH, LF}, {RM, LH} lift off at 0, 1/3,
          2/3; at beta = 2/3 four legs stand at every instant.
        - "wave" (6 legs, beta = 5/6 by default): on each side the legs step
          rear to front, each lifting off when the one behind touches down
          (RH 0, RM 1 - beta, RF 2 (1 - beta)); the left side lags by half a
          cycle. At beta = 5/6 five legs stand at every instant.
        - "crawl" (4 legs, beta = 3/4 by default, beta >= 3/4): LH, LF, RH, RF
          lift off at 0, 1/4, 1/2, 3/4.
    leg_names : sequence of str
        The machine's leg names, in its order.
    duty_factor : float, optional
        beta in (0, 1); the pattern's default when None.
    layout : dict, optional
        ``{name: (side, index_from_front)}``, side "L"/"R", index 0 at the front.
    nominal_feet : array_like (N, 3), optional
        Nominal foot positions in the body frame [m]; used with ``forward`` and
        ``up`` to infer the layout (:func:`layout_from_feet`) when ``layout`` is
        not given. Without either, leg names such as "RF", "LH" (or "FR", "HL")
        are read as the layout.
    forward, up : array_like (3,)
        Body forward and vertical directions.

    Returns
    -------
    PhaseTable
        Legs in the order of ``leg_names``.

    Raises
    ------
    GaitError
        Unknown name (key ``gait.pattern``), wrong number of legs, duty factor
        outside (0, 1) or below the pattern's minimum (key ``gait.duty_factor``),
        or an unusable layout.
    """
    key = str(name).strip().lower()
    if key not in PATTERNS:
        raise GaitError(f"unknown gait '{name}'; known gaits: {', '.join(PATTERNS)}", key="gait.pattern")
    if key == "tetrapod":
        key = "ripple"
    names = _names(leg_names)
    if len(names) != _N_LEGS[key]:
        raise GaitError(f"the {name} gait needs {_N_LEGS[key]} legs, the machine has {len(names)} "
                        f"({_legs_text(names)})", key="gait.pattern")
    beta = _DEFAULT_DUTY[key] if duty_factor is None else _real(duty_factor, "gait.duty_factor", "duty factor")
    if not 0.0 < beta < 1.0:
        raise GaitError(f"duty factor must be in (0, 1), got {beta}", key="gait.duty_factor")
    if beta < _MIN_DUTY[key] - 1e-12:
        raise GaitError(f"the {name} gait needs a duty factor >= {_MIN_DUTY[key]:.6g}, got {beta:.6g}",
                        key="gait.duty_factor")
    if layout is None and nominal_feet is not None:
        layout = layout_from_feet(names, nominal_feet, forward, up)
    if layout is None:
        layout = _layout_from_names(names)
        if layout is None:
            raise GaitError(f"cannot tell front/rear and left/right of legs {_legs_text(names)}: "
                            "pass layout or nominal_feet", key="gait.layout")
    roles = _roles(names, layout)
    if key == "tripod":
        by_role = {"RF": 0.0, "LM": 0.0, "RH": 0.0, "LF": 0.5, "RM": 0.5, "LH": 0.5}
    elif key == "ripple":
        by_role = {"RF": 0.0, "LM": 0.0, "RH": 1 / 3, "LF": 1 / 3, "RM": 2 / 3, "LH": 2 / 3}
    elif key == "wave":
        # exact arithmetic where beta is a simple fraction (5/6 -> offsets k/6 exactly)
        fb = Fraction(beta).limit_denominator(10**6)
        d = 1 - (fb if abs(float(fb) - beta) < 1e-15 else Fraction(beta))
        by_role = {r: float((k * d + half) % 1) for r, k, half in
                   (("RH", 0, 0), ("RM", 1, 0), ("RF", 2, 0),
                    ("LH", 0, Fraction(1, 2)), ("LM", 1, Fraction(1, 2)), ("LF", 2, Fraction(1, 2)))}
    else:
        by_role = {"LH": 0.0, "LF": 0.25, "RH": 0.5, "RF": 0.75}
    offsets = {roles[r]: o for r, o in by_role.items()}
    table = PhaseTable(names, beta, tuple(offsets[n] for n in names), name=key)
    counts = table.in_stance(_mid_phases(table.events())).sum(axis=-1)
    if counts.min() < MIN_STANCE:
        at = float(table.events()[int(np.argmin(counts))])
        raise GaitError(f"the {name} gait with duty factor {beta:.6g} leaves only {int(counts.min())} legs "
                        f"in stance at phase {at:.6g}", key="gait.duty_factor")
    return table


def _snap(x: float) -> float:
    """``x`` rounded to a nearby simple fraction (denominator <= 10^6) when within 1e-12, to undo
    rounding such as 0.1 + (1 - 0.7) = 0.4000000000000001."""
    f = Fraction(x).limit_denominator(10**6)
    return float(f) if abs(float(f) - x) < _PHASE_TOL else float(x)


def _mid_phases(events):
    ends = np.concatenate([events[1:], [1.0]])
    return 0.5 * (events + ends)


# --- contact schedules ---------------------------------------------------------------

class Phase(NamedTuple):
    """One phase of a contact schedule: ``[t_start, t_end)`` [s] with a constant stance set."""

    t_start: float
    t_end: float
    stance: np.ndarray  # (N,) bool, legs in the schedule's order


@dataclass(frozen=True)
class NodeGrid:
    """A multiple-shooting grid whose points include every phase boundary.

    Attributes
    ----------
    times : ndarray, shape (K + 1,)
        Grid points [s], increasing, from 0 to ``n_cycles * period``.
    phase_index : ndarray of int, shape (K,)
        Index in ``schedule.phases`` of the phase holding each interval.
    stance : ndarray of bool, shape (K, N)
        Stance mask of each interval.
    cycle : ndarray of int, shape (K,)
        Cycle of each interval (0-based).

    Unpacks as ``times, phase_index, stance = grid``.
    """

    times: np.ndarray
    phase_index: np.ndarray
    stance: np.ndarray
    cycle: np.ndarray

    def __iter__(self):
        return iter((self.times, self.phase_index, self.stance))

    @property
    def n_intervals(self) -> int:
        return len(self.phase_index)


def _nodes_per_phase(value, key):
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)) or value < 1:
        raise GaitError(f"nodes per phase must be an integer >= 1, got {value!r}", key=key)
    return int(value)


def _n_cycles(value, key="gait.n_cycles"):
    if isinstance(value, bool):
        raise GaitError(f"n_cycles must be an integer >= 1, got {value!r}", key=key)
    try:
        ok = float(value) == int(value)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or int(value) < 1:
        raise GaitError(f"n_cycles must be an integer >= 1, got {value!r}", key=key)
    return int(value)


@dataclass(frozen=True)
class ContactSchedule:
    """Which legs stand when, over one periodic cycle.

    Parameters
    ----------
    leg_names : sequence of str, length N
    boundaries : sequence of float, length P + 1
        Phase boundaries [s], strictly increasing from 0; the last is the period.
    masks : sequence of P sequences of N bool
        Stance set of each phase (True = the leg stands).

    Consecutive phases with equal stance sets are merged, so every phase is a
    maximal interval of constant stance set within the cycle; t = 0 (the cycle
    start) always stays a boundary, so grids of consecutive cycles line up.
    Phases are half-open ``[t_start, t_end)``.

    Raises
    ------
    GaitError
        Bad shapes or times, or fewer than three legs in stance at some
        instant; that message names the instant, the stance legs and the
        swinging legs.
    """

    leg_names: tuple
    boundaries: tuple
    masks: tuple

    def __post_init__(self):
        names = _names(self.leg_names)
        try:
            b = np.asarray(self.boundaries, dtype=float).reshape(-1)
            m = np.asarray(self.masks, dtype=bool)
        except (TypeError, ValueError):
            raise GaitError("schedule boundaries must be numbers and masks booleans", key="gait.phases") from None
        if b.size < 2 or not np.all(np.isfinite(b)) or b[0] != 0.0 or np.any(np.diff(b) <= 0):
            raise GaitError(f"phase boundaries must increase strictly from 0, got {b.tolist()}", key="gait.phases")
        if m.shape != (b.size - 1, len(names)):
            raise GaitError(f"stance masks must have shape ({b.size - 1}, {len(names)}), got {m.shape}",
                            key="gait.phases")
        keep = np.concatenate([[True], np.any(m[1:] != m[:-1], axis=1)])
        b = np.concatenate([b[:-1][keep], b[-1:]])
        m = m[keep]
        for k in range(len(m)):
            if m[k].sum() < MIN_STANCE:
                stance = [n for n, s in zip(names, m[k]) if s]
                swing = [n for n, s in zip(names, m[k]) if not s]
                raise GaitError(
                    f"only {len(stance)} legs in stance ({_legs_text(stance)}); swinging: {_legs_text(swing)}; "
                    f"at least {MIN_STANCE} legs must stand at every instant", instant=float(b[k]))
        object.__setattr__(self, "leg_names", names)
        object.__setattr__(self, "boundaries", tuple(float(x) for x in b))
        object.__setattr__(self, "masks", tuple(tuple(bool(x) for x in row) for row in m))

    # -- constructors -------------------------------------------------------------
    @classmethod
    def from_table(cls, table: PhaseTable, cycle_time: float) -> "ContactSchedule":
        """One cycle of ``table`` lasting ``cycle_time`` [s]."""
        T = _real(cycle_time, "gait.cycle_time", "cycle time")
        if T <= 0:
            raise GaitError(f"cycle time must be > 0 s, got {T}", key="gait.cycle_time")
        ev = table.events()
        masks = table.in_stance(_mid_phases(ev))
        bounds = np.concatenate([ev * T, [T]])
        try:
            return cls(table.leg_names, tuple(bounds), tuple(map(tuple, masks)))
        except GaitError as e:
            raise GaitError(f"{e.reason} (phase table '{table.name}', duty factor {table.duty_factor:.6g})",
                            key="gait.duty_factor", instant=e.instant) from None

    @classmethod
    def from_sets(cls, sets, leg_names=None) -> "ContactSchedule":
        """A schedule from an explicit list of stance sets.

        Parameters
        ----------
        sets : sequence of (sequence of str, float)
            ``(stance_leg_names, duration)`` per phase, in time order; durations
            [s] > 0. The period is their sum.
        leg_names : sequence of str, optional
            All legs in order; by default the legs named in ``sets``, in order of
            first appearance (a leg that never stands must then be listed here).
        """
        try:
            items = [(tuple(s), d) for s, d in sets]
        except (TypeError, ValueError):
            raise GaitError("stance sets must be (stance_leg_names, duration) pairs", key="gait.phases") from None
        if not items:
            raise GaitError("no stance sets given", key="gait.phases")
        if leg_names is None:
            seen = []
            for s, _ in items:
                seen += [n for n in s if n not in seen]
            leg_names = seen
        names = _names(leg_names)
        bounds, masks = [0.0], []
        for k, (s, d) in enumerate(items):
            unknown = [n for n in s if n not in names]
            if unknown:
                raise GaitError(f"stance set {k} names unknown legs {_legs_text(unknown)} "
                                f"(legs: {_legs_text(names)})", key="gait.phases")
            dur = _real(d, "gait.phases", f"duration of stance set {k}")
            if dur <= 0:
                raise GaitError(f"duration of stance set {k} must be > 0 s, got {dur}", key="gait.phases")
            bounds.append(bounds[-1] + dur)
            masks.append(tuple(n in s for n in names))
        return cls(names, tuple(bounds), tuple(masks))

    # -- basic properties -----------------------------------------------------------
    @property
    def n_legs(self) -> int:
        return len(self.leg_names)

    @property
    def period(self) -> float:
        """Duration of one cycle [s]."""
        return self.boundaries[-1]

    @property
    def n_phases(self) -> int:
        return len(self.masks)

    @property
    def phases(self) -> tuple:
        """Tuple of :class:`Phase` ``(t_start, t_end, stance (N,) bool)``."""
        b = self.boundaries
        return tuple(Phase(b[k], b[k + 1], np.array(self.masks[k], dtype=bool)) for k in range(self.n_phases))

    @property
    def mask_array(self) -> np.ndarray:
        """Stance masks of the phases, shape (P, N), bool."""
        return np.array(self.masks, dtype=bool)

    def leg_index(self, leg: str) -> int:
        try:
            return self.leg_names.index(leg)
        except ValueError:
            raise GaitError(f"no leg named '{leg}' (legs: {_legs_text(self.leg_names)})", key="gait.legs") from None

    # -- queries -----------------------------------------------------------------------
    def locate(self, t):
        """Cycle, time within the cycle and phase of time(s) ``t`` [s].

        An instant within ``1e-12 * period`` of a phase boundary counts as on it
        (so ``k * period + t_start`` of a phase lies in that phase despite
        rounding).

        Returns
        -------
        cycle : ndarray of float, shape of ``t``
            Integer-valued cycle number (``t`` in ``[cycle T, (cycle + 1) T)``).
        local : ndarray, shape of ``t``
            ``t - cycle T`` [s], in ``[-1e-12 T, T)``.
        phase : ndarray of int, shape of ``t``
        """
        T = self.period
        tol = _PHASE_TOL * T
        t = np.asarray(t, dtype=float)
        cyc = np.floor(t / T)
        local = t - cyc * T
        wrap = local >= T - tol
        cyc, local = np.where(wrap, cyc + 1, cyc), np.where(wrap, local - T, local)
        idx = np.searchsorted(np.asarray(self.boundaries), local + tol, side="right") - 1
        return cyc, local, np.clip(idx, 0, self.n_phases - 1)

    def phase_index(self, t):
        """Index of the phase holding time(s) ``t`` [s] (periodic; int or int array of t's shape)."""
        idx = self.locate(t)[2]
        return int(idx) if idx.ndim == 0 else idx

    def stance_at(self, t) -> np.ndarray:
        """Stance mask at time(s) ``t`` [s]: shape ``t.shape + (N,)``, bool."""
        return self.mask_array[self.phase_index(t)]

    def duty_factors(self) -> np.ndarray:
        """Fraction of the cycle each leg stands, shape (N,)."""
        d = np.diff(np.asarray(self.boundaries))
        return (d @ self.mask_array) / self.period

    def leg_runs(self, leg) -> list:
        """Stance and swing intervals of one leg over a cycle, starting at a lift-off.

        Parameters
        ----------
        leg : str or int

        Returns
        -------
        list of (t_start, t_end, stands)
            Consecutive intervals [s] covering ``[t0, t0 + period)`` where ``t0``
            in [0, period) is the first lift-off of the leg; they alternate swing,
            stance, ... and end with a stance. A leg that never changes gives one
            interval ``(0, period, stands)``.
        """
        j = leg if isinstance(leg, (int, np.integer)) else self.leg_index(leg)
        m = self.mask_array[:, j]
        b = np.asarray(self.boundaries)
        T = self.period
        lifts = [k for k in range(len(m)) if m[k - 1] and not m[k]]  # m[-1] wraps
        if not lifts:
            return [(0.0, T, bool(m[0]))]
        k0 = lifts[0]
        starts = np.concatenate([b[k0:-1], b[:k0] + T])
        vals = np.concatenate([m[k0:], m[:k0]])
        runs = []
        for s, v in zip(starts, vals):
            if runs and runs[-1][2] == bool(v):
                continue
            if runs:
                runs[-1][1] = s
            runs.append([float(s), None, bool(v)])
        runs[-1][1] = b[k0] + T
        return [(float(a), float(e), v) for a, e, v in runs]

    def reordered(self, leg_names) -> "ContactSchedule":
        """The same schedule with legs in the order ``leg_names`` (same set of names)."""
        names = _names(leg_names)
        missing = [n for n in names if n not in self.leg_names]
        extra = [n for n in self.leg_names if n not in names]
        if missing or extra:
            raise GaitError(f"gait legs do not match the machine's: missing {_legs_text(missing)}, "
                            f"unknown {_legs_text(extra)}", key="gait.legs")
        perm = [self.leg_names.index(n) for n in names]
        return ContactSchedule(names, self.boundaries, tuple(tuple(row[i] for i in perm) for row in self.masks))

    def node_times(self, nodes_per_phase: int, n_cycles: int = 1, *, key="solver.nodes_per_phase") -> NodeGrid:
        """Multiple-shooting grid: ``nodes_per_phase`` equal intervals in every phase of every cycle.

        Parameters
        ----------
        nodes_per_phase : int >= 1
        n_cycles : int >= 1
        key : str
            Parameter key named by the error for a bad ``nodes_per_phase``.

        Returns
        -------
        NodeGrid
            ``K = n_cycles * n_phases * nodes_per_phase`` intervals.
        """
        npp = _nodes_per_phase(nodes_per_phase, key)
        nc = _n_cycles(n_cycles)
        T, b = self.period, np.asarray(self.boundaries)
        frac = np.arange(npp) / npp
        local = (b[:-1, None] + np.diff(b)[:, None] * frac).reshape(-1)
        times = np.concatenate([(local + c * T) for c in range(nc)] + [[nc * T]])
        phase = np.tile(np.repeat(np.arange(self.n_phases), npp), nc)
        cycle = np.repeat(np.arange(nc), self.n_phases * npp)
        return NodeGrid(times, phase, self.mask_array[phase], cycle)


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

    def __post_init__(self):
        T = _real(self.cycle_time, "gait.cycle_time", "cycle time")
        if T <= 0:
            raise GaitError(f"cycle time must be > 0 s, got {T}", key="gait.cycle_time")
        h = _real(self.step_height, "gait.step_height", "step height")
        if h < 0:
            raise GaitError(f"step height must be >= 0 m, got {h}", key="gait.step_height")
        n = _n_cycles(self.n_cycles)
        v = None if self.speed is None else _real(self.speed, "gait.speed", "speed")
        L = None if self.step_length is None else _real(self.step_length, "gait.step_length", "step length")
        if v is None and L is None:
            raise GaitError("give the body speed or the step length", key="gait.speed")
        if v is None:
            v = L / T
        elif L is None:
            L = v * T
        elif abs(L - v * T) > 1e-9 * max(1.0, abs(L)):
            raise GaitError(f"step length {L} m does not equal speed x cycle time = {v} m/s x {T} s = {v * T} m",
                            key="gait.step_length")
        feet = _feet(self.nominal_feet, None)
        bh = self.body_height
        if bh is not None:
            bh = _real(bh, "gait.body_height", "body height")
            if bh <= 0:
                raise GaitError(f"body height must be > 0 m, got {bh}", key="gait.body_height")
        beta = self.duty_factor
        if beta is not None:
            beta = _real(beta, "gait.duty_factor", "duty factor")
            if not 0.0 < beta < 1.0:
                raise GaitError(f"duty factor must be in (0, 1), got {beta}", key="gait.duty_factor")
        fwd = _unit(self.forward, "gait.forward", "forward")
        up = None if self.up is None else _unit(self.up, "gait.up", "up")
        if up is not None and abs(float(np.dot(fwd, up))) > 1e-9:
            raise GaitError(f"forward {fwd.tolist()} is not perpendicular to up {up.tolist()}", key="gait.forward")
        for name, value in (("cycle_time", T), ("step_height", h), ("n_cycles", n), ("speed", v),
                            ("step_length", L), ("body_height", bh), ("duty_factor", beta),
                            ("nominal_feet", tuple(tuple(r) for r in feet.tolist())),
                            ("forward", tuple(fwd.tolist())),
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

    def resolved(self, up=None) -> "GaitParameters":
        """A copy with ``up`` and ``body_height`` filled in.

        Parameters
        ----------
        up : array_like (3,), optional
            Used when ``self.up`` is None (e.g. ``-gravity/|gravity|``); +Z if both are None.
        """
        u = _unit(self.up if self.up is not None else (up if up is not None else (0.0, 0.0, 1.0)), "gait.up", "up")
        if abs(float(np.dot(np.array(self.forward), u))) > 1e-9:
            raise GaitError(f"forward {list(self.forward)} is not perpendicular to up {u.tolist()}",
                            key="gait.forward")
        bh = self.body_height
        if bh is None:
            bh = -float(np.mean(self.nominal_feet_array @ u))
            if not bh > 0:
                raise GaitError(f"cannot derive the body height: the nominal feet are not below the body "
                                f"(mean height {-bh:.6g} m along up); give body_height", key="gait.body_height")
        return replace(self, up=tuple(u.tolist()), body_height=bh)


# --- programs ------------------------------------------------------------------------------

class Foothold(NamedTuple):
    """Where a stance foot stays: leg name, stance interval ``[t_start, t_end)`` [s], position (3,) [m]."""

    leg: str
    t_start: float
    t_end: float
    position: np.ndarray


@dataclass(frozen=True, eq=False)
class GaitProgram:
    """A periodic gait program: contact schedule, footholds, body and swing-foot motion.

    Build it with :func:`make_program` or :meth:`from_pattern`.

    Parameters
    ----------
    schedule : ContactSchedule
        Legs in the machine's order; its period must equal ``params.cycle_time``.
    params : GaitParameters
        Resolved on construction (``up``, ``body_height``).
    table : PhaseTable, optional
        The table the schedule came from, kept for reference.

    Notes
    -----
    - Body: ``p_b(t) = body_height up + v t forward``, identity attitude.
    - Footholds: for every stance interval ``[t_td, t_lo)`` of leg j the foot
      stays at ``F = n_j + v t_mid forward`` with ``t_mid = (t_td + t_lo) / 2`` and
      ``n_j`` the horizontal part of the nominal foot position (on the ground
      plane), so the stance foot sweeps symmetrically about its nominal place
      relative to the body.
    - Swing: from the foothold it leaves to the next one, by the profile of
      :mod:`gaitopt.swing` (zero velocity and acceleration at both ends,
      clearance exactly ``step_height`` at mid-swing).
    - Periodic for all t: ``pos(t + T) = pos(t) + L forward``.
    """

    schedule: ContactSchedule
    params: GaitParameters
    table: PhaseTable | None = None
    _plans: tuple = field(init=False, repr=False)

    def __post_init__(self):
        if not isinstance(self.schedule, ContactSchedule):
            raise GaitError("schedule must be a ContactSchedule", key="gait.phases")
        p = self.params.resolved()
        object.__setattr__(self, "params", p)
        N, T = self.schedule.n_legs, p.cycle_time
        _feet(p.nominal_feet, N)
        if abs(self.schedule.period - T) > 1e-9 * T:
            raise GaitError(f"the schedule lasts {self.schedule.period:.9g} s but cycle_time is {T:.9g} s",
                            key="gait.cycle_time")
        duty = self.schedule.duty_factors()
        if p.duty_factor is not None and np.any(np.abs(duty - p.duty_factor) > 1e-9):
            bad = [f"{n} {d:.6g}" for n, d in zip(self.schedule.leg_names, duty) if abs(d - p.duty_factor) > 1e-9]
            raise GaitError(f"duty factor {p.duty_factor:.6g} does not match the schedule's ({', '.join(bad)})",
                            key="gait.duty_factor")
        object.__setattr__(self, "_plans", tuple(self._plan(j) for j in range(N)))

    # -- construction helpers --------------------------------------------------------------
    @classmethod
    def from_pattern(cls, machine_or_leg_names, name: str, params: GaitParameters, *, layout=None) -> "GaitProgram":
        """The program of a standard pattern (see :func:`pattern`) for a machine or list of leg names."""
        return make_program(machine_or_leg_names, name, params, layout=layout)

    def _plan(self, j) -> LegPlan:
        sch, p = self.schedule, self.params
        runs = sch.leg_runs(j)
        if len(runs) == 1 and runs[0][2] and abs(p.stride) > 0:
            raise GaitError(f"leg '{sch.leg_names[j]}' stands for the whole cycle and cannot follow the body "
                            f"moving {p.stride:.6g} m per cycle", key="gait.phases")
        home = self.nominal_feet_body[j] + p.body_height * self.up
        return plan_leg(runs, sch.boundaries, home, p.speed, p.stride, self.forward)

    # -- numbers ---------------------------------------------------------------------------------
    @property
    def leg_names(self) -> tuple:
        return self.schedule.leg_names

    @property
    def n_legs(self) -> int:
        return self.schedule.n_legs

    @property
    def cycle_time(self) -> float:
        """T [s]."""
        return self.params.cycle_time

    period = cycle_time

    @property
    def n_cycles(self) -> int:
        return self.params.n_cycles

    @property
    def duration(self) -> float:
        """``n_cycles * T`` [s]."""
        return self.n_cycles * self.cycle_time

    @property
    def stride(self) -> float:
        """L [m], foot and body travel per cycle."""
        return self.params.stride

    @property
    def stride_vector(self) -> np.ndarray:
        """``L forward`` (3,) [m]: the shift of every position after one cycle."""
        return self.stride * self.forward

    @property
    def speed(self) -> float:
        return self.params.speed

    @property
    def up(self) -> np.ndarray:
        return np.array(self.params.up)

    @property
    def forward(self) -> np.ndarray:
        return np.array(self.params.forward)

    @property
    def body_height(self) -> float:
        return self.params.body_height

    @property
    def step_height(self) -> float:
        return self.params.step_height

    @property
    def nominal_feet_body(self) -> np.ndarray:
        """Nominal feet used by the program, body frame, (N, 3) [m]: the given ones projected
        horizontally and put ``body_height`` below the body."""
        u = self.up
        f = np.asarray(self.params.nominal_feet)
        return f - np.outer(f @ u, u) - self.body_height * u

    # -- motion ----------------------------------------------------------------------------------
    def body_motion(self, t):
        """Nominal body position, velocity and acceleration, each ``t.shape + (3,)`` [m, m/s, m/s^2]."""
        t = np.asarray(t, dtype=float)[..., None]
        vel = self.speed * self.forward
        pos = self.body_height * self.up + t * vel
        return pos, np.broadcast_to(vel, pos.shape).copy(), np.zeros(pos.shape)

    def stance_at(self, t) -> np.ndarray:
        """Stance mask, ``t.shape + (N,)`` bool (see :meth:`ContactSchedule.stance_at`)."""
        return self.schedule.stance_at(t)

    def foot_motion(self, t):
        """Foot positions, velocities, accelerations and stance mask in the world frame.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s]; any real value (the program is periodic).

        Returns
        -------
        pos, vel, acc : ndarray, shape ``t.shape + (N, 3)``
            [m], [m/s], [m/s^2]. A stance foot has zero velocity and acceleration.
        stance : ndarray of bool, shape ``t.shape + (N,)``
        """
        t = np.asarray(t, dtype=float)
        tf = t.reshape(-1)
        cyc, local, phase = self.schedule.locate(tf)
        K, N = tf.size, self.n_legs
        pos, vel, acc = np.zeros((K, N, 3)), np.zeros((K, N, 3)), np.zeros((K, N, 3))
        stance = self.schedule.mask_array[phase]
        for j, plan in enumerate(self._plans):
            pos[:, j], vel[:, j], acc[:, j] = leg_motion(plan, tf, cyc, local, phase, self.step_height, self.up)
        shape = t.shape
        return (pos.reshape(shape + (N, 3)), vel.reshape(shape + (N, 3)), acc.reshape(shape + (N, 3)),
                stance.reshape(shape + (N,)))

    def feet_in_body(self, t):
        """Foot motion relative to the nominal body, in body axes (= world axes at identity attitude).

        Returns
        -------
        pos, vel, acc : ndarray, shape ``t.shape + (N, 3)``
        stance : ndarray of bool, shape ``t.shape + (N,)``
        """
        pos, vel, acc, stance = self.foot_motion(t)
        bp, bv, ba = self.body_motion(t)
        return pos - bp[..., None, :], vel - bv[..., None, :], acc - ba[..., None, :], stance

    @property
    def footholds(self) -> tuple:
        """Every stance interval overlapping ``[0, duration]``, as :class:`Foothold`, sorted by time.

        The first interval of a leg standing at t = 0 starts before 0.
        """
        out = []
        T, D = self.cycle_time, self.duration
        for name, plan in zip(self.leg_names, self._plans):
            if plan.mode == "stance":
                out.append(Foothold(name, 0.0, D, plan.feet[0, 0].copy()))
                continue
            if plan.mode == "air":
                continue
            for r, (a, e, s) in enumerate(plan.runs):
                if not s:
                    continue
                for c in range(-1, self.n_cycles + 1):
                    t0, t1 = a + c * T, e + c * T
                    if t1 > 1e-12 * T and t0 < D - 1e-12 * T:
                        out.append(Foothold(name, t0, t1, plan.run_feet[r, 0] + c * self.stride_vector))
        return tuple(sorted(out, key=lambda f: (f.t_start, self.leg_names.index(f.leg))))

    def max_foot_excursion(self) -> float:
        """Largest distance [m] of a foot from its nominal position relative to the body over the program.

        Covers footholds over their whole stance and every point of every swing
        (found exactly: the squared distance along a swing is a polynomial).
        """
        homes = self.nominal_feet_body + self.body_height * self.up
        return max(leg_excursion(plan, home, self.step_height, self.up) for plan, home in zip(self._plans, homes))

    def node_times(self, nodes_per_phase: int, n_cycles: int | None = None, *,
                   key="solver.nodes_per_phase") -> NodeGrid:
        """Multiple-shooting grid over ``n_cycles`` cycles (default: the program's).

        See :meth:`ContactSchedule.node_times`; phase boundaries are grid points.
        """
        return self.schedule.node_times(nodes_per_phase, self.n_cycles if n_cycles is None else n_cycles, key=key)


def make_program(machine_leg_names, table, params: GaitParameters, *, layout=None) -> GaitProgram:
    """Build a :class:`GaitProgram`.

    Parameters
    ----------
    machine_leg_names : Machine or sequence of str
        The legs, in the machine's order. With a :class:`gaitopt.model.Machine`
        and ``params.up`` None, ``up = -gravity / |gravity|``.
    table : str, PhaseTable or ContactSchedule
        A pattern name (see :func:`pattern`; the layout is inferred from
        ``params.nominal_feet`` unless ``layout`` is given), a phase table, or an
        explicit schedule (its period must equal ``params.cycle_time``). Its legs
        are put in the machine's order.
    params : GaitParameters
    layout : dict, optional
        Passed to :func:`pattern`.

    Returns
    -------
    GaitProgram
    """
    if not isinstance(params, GaitParameters):
        raise GaitError("params must be GaitParameters", key="gait")
    up = None
    if hasattr(machine_leg_names, "leg_names") and hasattr(machine_leg_names, "gravity"):
        up = -np.asarray(machine_leg_names.gravity, dtype=float)
        names = tuple(machine_leg_names.leg_names)
    else:
        names = _names(machine_leg_names)
    p = params.resolved(up)
    _feet(p.nominal_feet, len(names))
    src = None
    if isinstance(table, str):
        table = pattern(table, names, p.duty_factor, layout=layout, nominal_feet=p.nominal_feet,
                        forward=p.forward, up=p.up)
    if isinstance(table, PhaseTable):
        src = table
        if p.duty_factor is not None and abs(p.duty_factor - table.duty_factor) > 1e-12:
            raise GaitError(f"duty factor {p.duty_factor:.6g} differs from the phase table's "
                            f"{table.duty_factor:.6g}", key="gait.duty_factor")
        schedule = table.schedule(p.cycle_time)
    elif isinstance(table, ContactSchedule):
        schedule = table
    else:
        raise GaitError(f"gait must be a pattern name, PhaseTable or ContactSchedule, got {type(table).__name__}",
                        key="gait.pattern")
    return GaitProgram(schedule.reordered(names), p, src)
