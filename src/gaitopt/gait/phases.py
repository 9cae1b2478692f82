"""Phase tables of periodic gaits and the standard patterns.

Walks, with at least three legs down at every instant: tripod, ripple
(tetrapod), wave (hexapods), crawl (quadrupeds). Dynamic gaits, with phases of
two, one or no legs down: fast_tripod (hexapods, duty factor below 1/2 gives
flight), trot, pace, bound, pronk, transverse_gallop (alias gallop) and
rotary_gallop (quadrupeds).

Phase-offset convention of a :class:`PhaseTable`: leg j with offset ``phi_j`` and
duty factor ``beta`` **lifts off at phase phi_j**, swings during ``[phi_j, phi_j
+ 1 - beta)`` (mod 1), **touches down at phi_j + 1 - beta** and stands during
``[phi_j + 1 - beta, phi_j + 1)`` (mod 1). Intervals are half-open: at the
instant of lift-off a leg already swings, at the instant of touch-down it
already stands. The *phase* of an instant t is ``(t / T) mod 1``.

:func:`pattern` places the legs of a standard gait by their side and fore-aft
order, read from the leg names or from the nominal feet
(:func:`layout_from_feet`).
"""
from __future__ import annotations

import math
from dataclasses import dataclass
from fractions import Fraction
import numpy as np

from ..conventions import PHASE_TOL
from .checks import check_feet, legs_text, check_names, check_real, check_unit
from ..errors import GaitError


@dataclass(frozen=True)
class Pattern:
    """A standard gait pattern: one row of :data:`PATTERN_TABLE` (see :func:`pattern` for each).

    Attributes
    ----------
    name : str
        The pattern's own name (that of its phase tables).
    names : tuple of str
        Every name :func:`pattern` knows it by (``name`` and its aliases), in the order of :data:`PATTERNS`.
    n_legs : int
        The legs it needs.
    duty_factor : float
        The default duty factor beta.
    min_duty_factor : float
        The least beta it allows (0: any in (0, 1)).
    offsets : tuple of (str, float)
        Lift-off phases [cycles] by place (side + F/M/H, e.g. ``"RF"``).
    walk : bool
        A walk: at least :data:`MIN_STANCE` legs down at every instant (its minimum duty factor ensures it).
    """

    name: str
    names: tuple
    n_legs: int
    duty_factor: float
    min_duty_factor: float = 0.0
    offsets: tuple = ()
    walk: bool = False

    def role_offsets(self, beta: float) -> dict:
        """``{place: lift-off phase}`` at the duty factor ``beta``."""
        return dict(self.offsets)


@dataclass(frozen=True)
class WavePattern(Pattern):
    """The wave: on each side the legs step rear to front, each lifting off when the one behind touches down
    (RH 0, RM 1 - beta, RF 2 (1 - beta)); the left side lags by half a cycle. Its offsets follow from beta."""

    def role_offsets(self, beta: float) -> dict:
        # exact arithmetic where beta is a simple fraction (5/6 -> offsets k/6 exactly)
        fb = Fraction(beta).limit_denominator(10**6)
        d = 1 - (fb if abs(float(fb) - beta) < 1e-15 else Fraction(beta))
        return {r: float((k * d + half) % 1) for r, k, half in
                (("RH", 0, 0), ("RM", 1, 0), ("RF", 2, 0),
                 ("LH", 0, Fraction(1, 2)), ("LM", 1, Fraction(1, 2)), ("LF", 2, Fraction(1, 2)))}


_TRIPOD = (("RF", 0.0), ("LM", 0.0), ("RH", 0.0), ("LF", 0.5), ("RM", 0.5), ("LH", 0.5))
#: The standard patterns, one record each, in the order of :data:`PATTERNS`.
PATTERN_TABLE = (
    Pattern("tripod", ("tripod",), 6, 0.5, 0.5, _TRIPOD, walk=True),
    Pattern("ripple", ("ripple", "tetrapod"), 6, 2.0 / 3.0, 2.0 / 3.0,
            (("RF", 0.0), ("LM", 0.0), ("RH", 1 / 3), ("LF", 1 / 3), ("RM", 2 / 3), ("LH", 2 / 3)), walk=True),
    WavePattern("wave", ("wave",), 6, 5.0 / 6.0, 0.5, walk=True),
    Pattern("crawl", ("crawl",), 4, 0.75, 0.75, (("LH", 0.0), ("LF", 0.25), ("RH", 0.5), ("RF", 0.75)), walk=True),
    Pattern("fast_tripod", ("fast_tripod",), 6, 0.4, offsets=_TRIPOD),
    Pattern("trot", ("trot",), 4, 0.5, offsets=(("LF", 0.0), ("RH", 0.0), ("RF", 0.5), ("LH", 0.5))),
    Pattern("pace", ("pace",), 4, 0.5, offsets=(("LF", 0.0), ("LH", 0.0), ("RF", 0.5), ("RH", 0.5))),
    Pattern("bound", ("bound",), 4, 0.4, offsets=(("LF", 0.0), ("RF", 0.0), ("LH", 0.5), ("RH", 0.5))),
    Pattern("pronk", ("pronk",), 4, 0.4, offsets=(("LF", 0.0), ("RF", 0.0), ("LH", 0.0), ("RH", 0.0))),
    Pattern("transverse_gallop", ("gallop", "transverse_gallop"), 4, 0.3,
            offsets=(("LH", 0.0), ("RH", 0.1), ("LF", 0.4), ("RF", 0.5))),
    Pattern("rotary_gallop", ("rotary_gallop",), 4, 0.3, offsets=(("LH", 0.0), ("RH", 0.1), ("RF", 0.4), ("LF", 0.5))),
)
#: Every name :func:`pattern` knows, aliases included, to its record.
PATTERN_BY_NAME = {n: rec for rec in PATTERN_TABLE for n in rec.names}
#: Names understood by :func:`pattern` ("tetrapod" is an alias of "ripple", "gallop" of "transverse_gallop").
PATTERNS = tuple(PATTERN_BY_NAME)
#: The walks: at least :data:`MIN_STANCE` legs down at every instant (their minimum duty factors ensure it).
WALKS = tuple(rec.name for rec in PATTERN_TABLE if rec.walk)
_POSITIONS = {6: ("F", "M", "H"), 4: ("F", "H")}
#: Minimum number of stance legs at every instant of a walk (:data:`WALKS`).
MIN_STANCE = 3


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
    names = check_names(leg_names)
    feet = check_feet(nominal_feet_body, len(names))
    up_v = check_unit(up, "gait.up", "up")
    fwd = check_unit(forward, "gait.forward", "forward")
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
        raise GaitError(f"feet of legs {legs_text(mid)} lie on the body's mid-plane; cannot tell their side",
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
        raise GaitError(f"layout misses legs {legs_text(missing)}", key="gait.layout")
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
        names = check_names(self.leg_names)
        beta = check_real(self.duty_factor, "gait.duty_factor", "duty factor")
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
        offs = [0.0 if o > 1.0 - PHASE_TOL else o for o in offs]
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
        ev = np.sort(np.where(ev > 1.0 - PHASE_TOL, 0.0, ev))
        keep = np.concatenate([[True], np.diff(ev) > PHASE_TOL])
        return ev[keep]

    def _index(self, leg):
        try:
            return self.leg_names.index(leg)
        except ValueError:
            raise GaitError(f"no leg named '{leg}' (legs: {legs_text(self.leg_names)})", key="gait.legs") from None


def pattern(name: str, leg_names, duty_factor=None, *, layout=None, nominal_feet=None,
            forward=(1.0, 0.0, 0.0), up=(0.0, 0.0, 1.0)) -> PhaseTable:
    """The phase table of a standard gait.

    Parameters
    ----------
    name : str, one of :data:`PATTERNS`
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

        Dynamic gaits (any beta in (0, 1); phases with two, one or no legs down):

        - "fast_tripod" (6 legs, beta = 0.4 by default): the tripod's offsets;
          with beta < 1/2 a flight phase follows each tripod's stance.
        - "trot" (4 legs, beta = 1/2): diagonal pairs {LF, RH} at 0, {RF, LH} at 1/2.
        - "pace" (4 legs, beta = 1/2): lateral pairs {LF, LH} at 0, {RF, RH} at 1/2.
        - "bound" (4 legs, beta = 0.4): {LF, RF} at 0, {LH, RH} at 1/2.
        - "pronk" (4 legs, beta = 0.4): all four at 0, then flight for 1 - beta.
        - "transverse_gallop" or "gallop" (4 legs, beta = 0.3): LH, RH, LF, RF
          at 0, 0.1, 0.4, 0.5 (the right leg leads in both pairs); at beta =
          0.3 one flight phase of 0.2 cycle.
        - "rotary_gallop" (4 legs, beta = 0.3): LH, RH, RF, LF at 0, 0.1, 0.4, 0.5
          (the footfalls go round the body).

        With beta below 1/2 the two-beat gaits (trot, pace, bound,
        fast_tripod) have flight phases; above it, phases with all legs down.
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
    rec = PATTERN_BY_NAME[key]
    names = check_names(leg_names)
    if len(names) != rec.n_legs:
        raise GaitError(f"the {name} gait needs {rec.n_legs} legs, the machine has {len(names)} "
                        f"({legs_text(names)})", key="gait.pattern")
    beta = rec.duty_factor if duty_factor is None else check_real(duty_factor, "gait.duty_factor", "duty factor")
    if not 0.0 < beta < 1.0:
        raise GaitError(f"duty factor must be in (0, 1), got {beta}", key="gait.duty_factor")
    if beta < rec.min_duty_factor - 1e-12:
        raise GaitError(f"the {name} gait needs a duty factor >= {rec.min_duty_factor:.6g}, got {beta:.6g}",
                        key="gait.duty_factor")
    if layout is None and nominal_feet is not None:
        layout = layout_from_feet(names, nominal_feet, forward, up)
    if layout is None:
        layout = _layout_from_names(names)
        if layout is None:
            raise GaitError(f"cannot tell front/rear and left/right of legs {legs_text(names)}: "
                            "pass layout or nominal_feet", key="gait.layout")
    roles = _roles(names, layout)
    by_role = rec.role_offsets(beta)
    offsets = {roles[r]: o for r, o in by_role.items()}
    table = PhaseTable(names, beta, tuple(offsets[n] for n in names), name=rec.name)
    counts = table.in_stance(mid_phases(table.events())).sum(axis=-1)
    if rec.walk and counts.min() < MIN_STANCE:
        at = float(table.events()[int(np.argmin(counts))])
        raise GaitError(f"the {name} gait with duty factor {beta:.6g} leaves only {int(counts.min())} legs "
                        f"in stance at phase {at:.6g}", key="gait.duty_factor")
    return table


def _snap(x: float) -> float:
    """``x`` rounded to a nearby simple fraction (denominator <= 10^6) when within 1e-12, to undo
    rounding such as 0.1 + (1 - 0.7) = 0.4000000000000001."""
    f = Fraction(x).limit_denominator(10**6)
    return float(f) if abs(float(f) - x) < PHASE_TOL else float(x)


def mid_phases(events):
    """Midpoints of consecutive phase events (the last one up to 1), where stance masks are read."""
    ends = np.concatenate([events[1:], [1.0]])
    return 0.5 * (events + ends)
