"""Contact schedules: which legs stand when over one periodic cycle, and shooting grids over them.

A :class:`ContactSchedule` is a sequence of half-open phases ``[t_start, t_end)``
[s] of constant stance set, covering one period. Any number of legs may stand
in a phase, none included (a flight phase), but not none in every phase. Times
of any value map into the cycle periodically (:meth:`ContactSchedule.locate`).
:meth:`ContactSchedule.node_times` lays a :class:`NodeGrid` of equal intervals
in every phase, so phase boundaries are grid points.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import NamedTuple

import numpy as np

from .checks import legs_text, check_n_cycles, check_names, check_real
from ..errors import GaitError
from ..conventions import PHASE_TOL
from .phases import PhaseTable, mid_phases


#: How nodes are laid within a phase (:meth:`ContactSchedule.node_times`).
NODE_SPACINGS = ("uniform", "cosine")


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
        Bad shapes or times, or no leg standing in any phase (the body would
        fall under gravity for ever: no periodic program exists).
    """

    leg_names: tuple
    boundaries: tuple
    masks: tuple

    def __post_init__(self):
        names = check_names(self.leg_names)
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
        if not m.any():
            raise GaitError("no leg stands in any phase: the whole cycle is a flight, the body falls under "
                            "gravity for ever and no periodic program exists", key="gait.phases")
        object.__setattr__(self, "leg_names", names)
        object.__setattr__(self, "boundaries", tuple(float(x) for x in b))
        object.__setattr__(self, "masks", tuple(tuple(bool(x) for x in row) for row in m))

    # -- constructors -------------------------------------------------------------
    @classmethod
    def from_table(cls, table: PhaseTable, cycle_time: float) -> "ContactSchedule":
        """One cycle of ``table`` lasting ``cycle_time`` [s]."""
        T = check_real(cycle_time, "gait.cycle_time", "cycle time")
        if T <= 0:
            raise GaitError(f"cycle time must be > 0 s, got {T}", key="gait.cycle_time")
        ev = table.events()
        masks = table.in_stance(mid_phases(ev))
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
        names = check_names(leg_names)
        bounds, masks = [0.0], []
        for k, (s, d) in enumerate(items):
            unknown = [n for n in s if n not in names]
            if unknown:
                raise GaitError(f"stance set {k} names unknown legs {legs_text(unknown)} "
                                f"(legs: {legs_text(names)})", key="gait.phases")
            dur = check_real(d, "gait.phases", f"duration of stance set {k}")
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
            raise GaitError(f"no leg named '{leg}' (legs: {legs_text(self.leg_names)})", key="gait.legs") from None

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
        tol = PHASE_TOL * T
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

    def stance_counts(self) -> np.ndarray:
        """Number of stance legs in each phase, shape (P,)."""
        return self.mask_array.sum(axis=1)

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
        names = check_names(leg_names)
        missing = [n for n in names if n not in self.leg_names]
        extra = [n for n in self.leg_names if n not in names]
        if missing or extra:
            raise GaitError(f"gait legs do not match the machine's: missing {legs_text(missing)}, "
                            f"unknown {legs_text(extra)}", key="gait.legs")
        perm = [self.leg_names.index(n) for n in names]
        return ContactSchedule(names, self.boundaries, tuple(tuple(row[i] for i in perm) for row in self.masks))

    def node_times(self, nodes_per_phase: int, n_cycles: int = 1, *, key="solver.nodes_per_phase",
                   spacing: str = "uniform") -> NodeGrid:
        """Multiple-shooting grid: ``nodes_per_phase`` intervals in every phase of every cycle.

        Parameters
        ----------
        nodes_per_phase : int >= 1
        n_cycles : int >= 1
        key : str
            Parameter key named by the error for a bad ``nodes_per_phase``.
        spacing : {"uniform", "cosine"}
            Equal intervals, or nodes at ``(1 - cos(pi i / n)) / 2`` of each phase: shorter intervals at
            its ends, where a swing starting or ending with the phase changes its acceleration fastest.

        Returns
        -------
        NodeGrid
            ``K = n_cycles * n_phases * nodes_per_phase`` intervals.
        """
        npp = _nodes_per_phase(nodes_per_phase, key)
        nc = check_n_cycles(n_cycles)
        T, b = self.period, np.asarray(self.boundaries)
        if spacing not in NODE_SPACINGS:
            raise GaitError(f"node spacing must be one of {', '.join(NODE_SPACINGS)}, got {spacing!r}",
                            key="solver.node_spacing")
        frac = np.arange(npp) / npp
        if spacing == "cosine":
            frac = (1.0 - np.cos(np.pi * frac)) / 2.0
        local = (b[:-1, None] + np.diff(b)[:, None] * frac).reshape(-1)
        times = np.concatenate([(local + c * T) for c in range(nc)] + [[nc * T]])
        phase = np.tile(np.repeat(np.arange(self.n_phases), npp), nc)
        cycle = np.repeat(np.arange(nc), self.n_phases * npp)
        return NodeGrid(times, phase, self.mask_array[phase], cycle)
