"""Gait sequences: one program that changes its pattern and its speed over its cycles (``[[gait.segments]]``),
for example wave, then ripple, then tripod as the speed rises, from rest to rest.

A sequence is a list of segments, each a pattern (its phase table: duty factor ``beta_k`` and the legs'
lift-off phases) walked at a speed ``v_k`` for ``cycles_k`` cycles of the shared cycle time T. It is one
program over the whole horizon ``D = T sum cycles_k``, planned by one NLP (not periodic: it starts and stops
at rest, or free), so the body motion through every change is optimised with the rest.

Contact schedule. With the global phase ``psi = t / T``, leg j stands while ``psi`` is within ``beta / 2``
of its stance centre ``c_j`` (modulo 1): it lifts off where ``psi - c_j - beta / 2`` crosses an integer and
touches down where ``psi - c_j + beta / 2`` does. Inside segment k, ``beta = beta_k`` and ``c_j`` is the
pattern's centre ``phi_j + 1 - beta_k / 2`` (its lift-off phase ``phi_j``), shifted as a whole to lie as
close as it can to the previous segment's; over a change, the :data:`TRANSITION` cycles centred on the
segments' junction, ``c_j`` and ``beta`` move to the new values by the minimum-jerk progress (each leg's
centre by the shorter way round, at most half a cycle), so every leg's steps stretch or shrink a little
over two cycles instead of jumping. Events closer than :data:`SNAP` cycles are merged into one instant.

Body speed. ``v`` stays ``v_k`` inside segment k and moves to ``v_k+1`` over the same window by the
minimum-jerk progress; with ``start = "rest"`` it ramps from 0 over the first cycle, with
``stop = "rest"`` to 0 over the last (as :mod:`gaitopt.gait.startstop`). The footholds follow the body as
in a start or stop: a stance run centred on ``t_mid`` holds its foot at ``home + X(t_mid) forward``, with
``X`` the distance the nominal body has covered (:meth:`Sequence.remap`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GaitError
from .startstop import ramp

__all__ = ["Segment", "Sequence", "TRANSITION", "SNAP", "REFERENCE_SPEED", "sequence_schedule", "make_sequence"]

#: Cycles over which one segment's pattern and speed change into the next's (centred on the junction).
TRANSITION = 2.0
#: Contact events closer than this many cycles are merged into one instant (no sliver phases).
SNAP = 0.02
#: The reference speed [m/s] of a sequence's program: its footholds are laid out at this speed, then moved
#: to the sequence's own distance X(t) (:meth:`Sequence.remap`).
REFERENCE_SPEED = 1.0


@dataclass(frozen=True)
class Segment:
    """One part of a sequence: a pattern (a name of :data:`gaitopt.gait.phases.PATTERNS`), the speed [m/s]
    and the number of cycles; ``duty_factor`` None: the pattern's default."""

    pattern: str
    speed: float
    cycles: int
    duty_factor: float | None = None


def _s(tau):
    """Minimum-jerk progress, its integral and its derivative at ``tau`` (clipped to [0, 1])."""
    return ramp(np.clip(tau, 0.0, 1.0))[:3]


@dataclass(frozen=True)
class Sequence:
    """The speed profile of a sequence (and what its program's record keeps of it).

    Attributes
    ----------
    cycle_time : float
        T [s], shared by the segments.
    speeds : tuple of float
        v_k [m/s].
    cycles : tuple of int
    patterns : tuple of str
        The segments' pattern names (for the record and the reports).
    start, stop : {"rest", "free"}
    transition : float
        Cycles of each change (:data:`TRANSITION`).
    """

    cycle_time: float
    speeds: tuple
    cycles: tuple
    patterns: tuple
    start: str = "rest"
    stop: str = "rest"
    transition: float = TRANSITION
    duty_factors: tuple = ()

    @property
    def duration(self) -> float:
        return self.cycle_time * float(sum(self.cycles))

    @property
    def junctions(self) -> np.ndarray:
        """The instants [s] where one segment ends and the next begins."""
        return self.cycle_time * np.cumsum(self.cycles)[:-1].astype(float)

    def _pieces(self):
        """``(t0, t1, v0, v1)``: the speed's pieces, constant (v0 = v1) or minimum-jerk ramps, covering [0, D]."""
        T, D, W = self.cycle_time, self.duration, self.transition * self.cycle_time
        marks = []  # (t0, t1, v0, v1) ramps
        if self.start == "rest":
            marks.append((0.0, T, 0.0, self.speeds[0]))
        for k, tj in enumerate(self.junctions):
            marks.append((tj - 0.5 * W, tj + 0.5 * W, self.speeds[k], self.speeds[k + 1]))
        if self.stop == "rest":
            marks.append((D - T, D, self.speeds[-1], 0.0))
        pieces, t, v = [], -np.inf, 0.0 if self.start == "rest" else self.speeds[0]
        for t0, t1, v0, v1 in marks:
            if t0 > t:
                pieces.append((t, t0, v0, v0))
            pieces.append((t0, t1, v0, v1))
            t, v = t1, v1
        pieces.append((t, np.inf, v, v))
        return pieces

    def motion(self, t):
        """``(X, V, A)``: distance [m] (0 at t = 0), speed [m/s] and acceleration [m/s^2] of the nominal body
        along forward at times ``t`` (any real)."""
        t = np.asarray(t, dtype=float)
        X, V, A = np.zeros(t.shape), np.zeros(t.shape), np.zeros(t.shape)
        x0 = 0.0  # the distance at the start of each piece, from t = 0
        pieces = self._pieces()
        start = next(i for i, p in enumerate(pieces) if p[0] <= 0.0 < p[1] or p[0] == 0.0)
        base = {}
        for i in range(start, len(pieces)):  # distances at the piece starts, forwards from t = 0
            t0, t1, v0, v1 = pieces[i]
            base[i] = x0 if i > start else -self._advance(pieces[i], 0.0)
            x0 = base[i] + self._advance(pieces[i], t1) if np.isfinite(t1) else x0
        for i in range(start - 1, -1, -1):  # and backwards (a free start walks before 0)
            base[i] = base[i + 1] - self._advance(pieces[i], pieces[i][1]) if np.isfinite(pieces[i][0]) else None
        for i, (t0, t1, v0, v1) in enumerate(pieces):
            inside = (t >= t0) & (t < t1)
            if not np.any(inside):
                continue
            ti = t[inside]
            if v0 == v1:
                ref = t1 if not np.isfinite(t0) else t0
                xr = base[i + 1] if not np.isfinite(t0) else base[i]
                X[inside], V[inside] = xr + v0 * (ti - ref), v0
            else:
                w = t1 - t0
                s, S, ds = _s((ti - t0) / w)
                X[inside] = base[i] + v0 * (ti - t0) + (v1 - v0) * w * S
                V[inside], A[inside] = v0 + (v1 - v0) * s, (v1 - v0) * ds / w
        return X, V, A

    @staticmethod
    def _advance(piece, t) -> float:
        """The distance covered on ``piece`` from its start to ``t``."""
        t0, t1, v0, v1 = piece
        if v0 == v1:
            return v0 * (t - t0)
        w = t1 - t0
        return v0 * (t - t0) + (v1 - v0) * w * float(_s((t - t0) / w)[1])

    def remap(self, points, homes, forward):
        """Points (..., N, 3) laid out at :data:`REFERENCE_SPEED` (a foothold at ``home + v_ref t forward`` for
        a stance run centred on t) moved along ``forward`` to ``home + X(t) forward``."""
        p = np.asarray(points, dtype=float)
        fwd = np.asarray(forward, dtype=float)
        xi = (p - homes) @ fwd
        X, _, _ = self.motion(xi / REFERENCE_SPEED)
        return p + (X - xi)[..., None] * fwd

    def to_dict(self) -> dict:
        return {"cycle_time": self.cycle_time, "speeds": list(self.speeds), "cycles": list(self.cycles),
                "patterns": list(self.patterns), "start": self.start, "stop": self.stop,
                "transition": self.transition, "duty_factors": list(self.duty_factors)}

    @classmethod
    def from_dict(cls, d: dict) -> "Sequence":
        return cls(float(d["cycle_time"]), tuple(map(float, d["speeds"])), tuple(map(int, d["cycles"])),
                   tuple(d["patterns"]), d["start"], d["stop"], float(d["transition"]),
                   tuple(map(float, d.get("duty_factors", ()))))


def _wrap(x):
    """x reduced to (-1/2, 1/2]."""
    return x - np.ceil(x - 0.5)


def _aligned_centres(tables):
    """Each pattern's stance centres (K, n) in cycles, shifted as a whole close to the previous pattern's."""
    centres = []
    for tb in tables:
        c = np.asarray(tb.offsets, float) + 1.0 - 0.5 * tb.duty_factor
        if centres:
            prev = centres[-1]
            cand = np.linspace(0.0, 1.0, 721)[:-1]
            cost = [np.sum(np.abs(_wrap(c + s - prev))) for s in cand]
            s = cand[int(np.argmin(cost))]
            c = prev + _wrap(c + s - prev)
        centres.append(c)
    return np.array(centres)


def _blend(centres, betas, junctions, W):
    """``state(t)``: the stance centres and duty factors blended across the junctions (each over ``W``)."""
    n = centres.shape[1]

    def state(t):
        """(c (K, n), beta (K,)) at times t (K,)."""
        c = np.broadcast_to(centres[0], (len(t), n)).copy()
        b = np.full(len(t), betas[0])
        for k, tj in enumerate(junctions):
            s = _s((t - (tj - 0.5 * W)) / W)[0]
            c += s[:, None] * (centres[k + 1] - centres[k])
            b += s * (betas[k + 1] - betas[k])
        return c, b

    return state


def _crossing(state, T, j, sign, lo, hi, target):
    """The time in (lo, hi] at which leg ``j``'s ``psi - c + sign beta / 2`` reaches ``target`` (bisection)."""
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        cm, bm = state(np.array([mid]))
        if mid / T - cm[0, j] + sign * 0.5 * bm[0] >= target:
            hi = mid
        else:
            lo = mid
    return hi


def _events(state, t, c, b, T, n):
    """Lift-offs and touch-downs on the grid ``t`` (where the state is ``c, b``): ``(time, leg, stands after)``."""
    psi = (t / T)[:, None]
    events = []
    for sign, stands in ((-1.0, False), (1.0, True)):  # lift-off: psi - c - beta/2; touch-down: + beta/2
        g = psi - c + sign * 0.5 * b[:, None]
        if np.any(np.diff(g, axis=0) <= 0):
            raise GaitError("a change of pattern runs a leg's steps backwards (its phase shift is too fast for "
                            "the transition)", key="gait.segments")
        fl = np.floor(g)
        for j in range(n):
            for i in np.flatnonzero(np.diff(fl[:, j]) != 0):
                events.append((_crossing(state, T, j, sign, t[i], t[i + 1], fl[i + 1, j]), j, stands))
    return events


def _snapped(times, T, D):
    """``{time: snapped time}``: times closer than SNAP cycles merged to their mean (those near an end to it)."""
    clusters, cur = [], []
    for x in times:
        if cur and x - cur[-1] > SNAP * T:
            clusters.append(cur)
            cur = []
        cur.append(x)
    if cur:
        clusters.append(cur)
    snap = {}
    for cl in clusters:
        m = float(np.mean(cl))
        m = 0.0 if m < SNAP * T else (D if m > D - SNAP * T else m)
        for x in cl:
            snap[x] = m
    return snap


def _masks(cuts, per_leg, stance0):
    """The stance mask of each interval between consecutive cuts."""
    masks = []
    for a, z in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (a + z)
        row = []
        for j in range(len(per_leg)):
            s = bool(stance0[j])
            for x, st in per_leg[j]:
                if x <= mid:
                    s = st
            row.append(s)
        masks.append(tuple(row))
    return masks


def sequence_schedule(tables, seq: Sequence):
    """The contact schedule over the whole horizon of a sequence whose segments walk the phase tables
    ``tables`` (see the module docstring): ``(leg_names, boundaries, masks)``."""
    T, D = seq.cycle_time, seq.duration
    names = tables[0].leg_names
    n = len(names)
    betas = np.array([tb.duty_factor for tb in tables])
    state = _blend(_aligned_centres(tables), betas, seq.junctions, seq.transition * T)

    # events: psi - c -+ beta / 2 crossing integers, found on a fine grid and refined by bisection
    eps = 1e-6 * T  # from just before 0 to just after D: an event on an end is found, not guessed
    t = np.linspace(-eps, D + eps, int(np.ceil(D / T * 2000)) + 1)
    c, b = state(t)
    events = _events(state, t, c, b, T, n)
    stance0 = np.abs(_wrap(t[0] / T - c[0])) < 0.5 * b[0]  # at -eps: no event there
    # merge events closer than SNAP cycles (and those at the ends of the horizon)
    times = sorted(e[0] for e in events)
    snap = _snapped(times, T, D)
    per_leg = [sorted((snap[x], st) for x, j, st in events if j == jj) for jj in range(n)]
    cuts = sorted({snap[x] for x in times} | {0.0, D})
    cuts = [x for x in cuts if 0.0 <= x <= D]
    return names, tuple(cuts), tuple(_masks(cuts, per_leg, stance0))


def make_sequence(machine_leg_names, segments, params, *, terrain=None):
    """The :class:`~gaitopt.gait.program.GaitProgram` of a gait sequence.

    Parameters
    ----------
    machine_leg_names : Machine or sequence of str
        As for :func:`gaitopt.gait.program.make_program`.
    segments : sequence of Segment
        In time order; a pattern name each (its phase table laid out from ``params.nominal_feet``).
    params : GaitParameters
        The shared numbers: ``cycle_time`` (of every segment), ``step_height``, ``nominal_feet``,
        ``body_height``, ``forward``, ``start`` and ``stop`` (each "rest" or "free"); its ``speed`` and
        ``n_cycles`` are replaced by the segments'.
    terrain : Terrain, optional

    Returns
    -------
    GaitProgram
        One cycle covering the whole horizon (``params.cycle_time`` the horizon, ``n_cycles`` 1), its speed
        profile in ``program.sequence``.

    Raises
    ------
    GaitError
        Naming ``gait.segments`` (and the segment) for a bad segment, too few cycles around a change, or a
        pattern the machine does not have.
    """
    from dataclasses import replace

    from .phases import pattern
    from .program import GaitProgram, make_program
    from .schedule import ContactSchedule

    segs = list(segments)
    if not segs:
        raise GaitError("a gait sequence needs at least one segment", key="gait.segments")
    try:  # the shared numbers resolved for the machine, through the first segment's pattern
        base = make_program(machine_leg_names, segs[0].pattern, replace(params, n_cycles=2))
    except GaitError as e:
        key = {"gait.pattern": "gait.segments[0].pattern", "gait.duty_factor": "gait.segments[0].duty_factor"}
        raise GaitError(f"segment 0: {e.reason}", key=key.get(e.key, e.key)) from None
    p = base.params
    if p.start == "periodic":
        raise GaitError("a gait sequence starts and stops: give gait.start and gait.stop \"rest\" or \"free\"",
                        key="gait.start")
    T = p.cycle_time
    tables = []
    for k, sg in enumerate(segs):
        key = f"gait.segments[{k}]"
        if not isinstance(sg, Segment):
            raise GaitError(f"must be a Segment, got {type(sg).__name__}", key=key)
        if not (isinstance(sg.cycles, (int, np.integer)) and sg.cycles >= 1):
            raise GaitError(f"cycles must be an integer >= 1, got {sg.cycles!r}", key=f"{key}.cycles")
        if not (np.isfinite(sg.speed) and sg.speed >= 0):
            raise GaitError(f"speed must be >= 0 m/s, got {sg.speed!r}", key=f"{key}.speed")
        need = (1 if k == 0 and p.start == "rest" else 0) + (1 if k == len(segs) - 1 and p.stop == "rest" else 0)
        need += 0.5 * TRANSITION * ((k > 0) + (k < len(segs) - 1))
        if sg.cycles < need:
            raise GaitError(f"segment {k} ({sg.pattern}) has {sg.cycles} cycles but needs {need:g}: a change of "
                            f"pattern takes {TRANSITION:g} cycles about the junction and a start or a stop at rest "
                            "one", key=f"{key}.cycles")
        try:
            tables.append(pattern(sg.pattern, base.leg_names, sg.duty_factor, nominal_feet=p.nominal_feet,
                                  forward=p.forward, up=p.up))
        except GaitError as e:
            raise GaitError(f"segment {k}: {e.reason}", key=f"{key}.pattern") from None
    seq = Sequence(T, tuple(float(s.speed) for s in segs), tuple(int(s.cycles) for s in segs),
                   tuple(s.pattern for s in segs), p.start, p.stop, TRANSITION,
                   tuple(float(tb.duty_factor) for tb in tables))
    names, bounds, masks = sequence_schedule(tables, seq)
    schedule = ContactSchedule(names, bounds, masks)
    horizon = replace(p, cycle_time=seq.duration, n_cycles=1, speed=REFERENCE_SPEED, step_length=None,
                      duty_factor=None)
    return GaitProgram(schedule, horizon, None, terrain, (), seq)

