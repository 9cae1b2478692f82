"""Footholds and phase durations as decision variables of the NLP (``gait.foothold_box``,
``gait.phase_durations``).

With either key the program's feet at every NLP point become an exact expression of two vectors of
decision variables:

- ``lambda`` (P,): the duration of each phase of the cycle over its nominal ``d_p`` (the same in every
  cycle), within ``[min, max]``, with the cycle time kept, ``sum_p lambda_p d_p = T`` (so the speed and
  the stride stay the program's);
- ``delta`` (2F,): the horizontal move of the foothold of each of the F stance runs of a cycle along its
  own forward and lateral axes (those of the nominal body at mid-stance), within ``+-box``; every cycle's
  copy of a foothold moves with it (a periodic program stays periodic).

A stance foot stays at ``A = A0 + J_A delta``. A swing from ``A`` to ``B`` (each affine in ``delta``) runs on
the profile of :mod:`gaitopt.gait.swing` with the normalised time ``tau = e / D``, where the time since the
lift-off ``e = e0 + C_e lambda`` and the swing's duration ``D = D0 + C_D lambda`` are linear in ``lambda``
(each phase's share of them scales with it):

``p = A + (B - A) s(tau) + h b(tau) up``, ``v = ((B - A) s'(tau) + h b'(tau) up) / D``,
``a = ((B - A) s''(tau) + h b''(tau) up) / D^2``.

The shooting intervals scale with their phase, ``h_k = h_k^0 lambda_p(k)``, and so do the offsets of the
points between the nodes. The coefficients come from the program itself (:func:`free_data`: ``J_A``,
``J_B`` by moving one foothold at a time, exact since the feet are affine in the footholds), and
:func:`fixed_program` gives the program of a solution (its footholds and phase boundaries), whose feet
equal the expression's: the result, the dense check and the simulator read that program.

Limits: periodic programs on flat ground, every leg standing at some instant.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import casadi as ca
import numpy as np

from ..errors import GaitError
from ..gait.swing import bump_terms, min_jerk_terms

__all__ = ["Freedom", "FreeData", "check_freedom", "free_data", "free_feet", "point_feet", "point_coefficients",
           "fixed_program", "scaled_times", "split"]


@dataclass(frozen=True)
class Freedom:
    """What of the program the NLP may change.

    Attributes
    ----------
    foothold_box : tuple
        ``(forward, lateral)`` half widths [m] of the box every foothold may move in; () fixed footholds.
    phase_durations : tuple
        ``(min, max)``: bounds of every phase's duration over its nominal one; () fixed durations.
    """

    foothold_box: tuple = ()
    phase_durations: tuple = ()

    @property
    def active(self) -> bool:
        return bool(self.foothold_box or self.phase_durations)


@dataclass(frozen=True, eq=False)
class FreeData:
    """The coefficients of the feet's expression at the NLP's points (see the module docstring).

    Attributes
    ----------
    freedom : Freedom
    footholds : tuple of (leg, run)
        The F free footholds (stance runs of ``schedule.leg_runs``), in the machine's order of legs.
    axes : (F, 3, 2)
        The world directions (cycle 0) of each foothold's forward and lateral moves.
    durations : (P,) s
        Nominal phase durations.
    interval_phase : (K,) int
        Phase of every shooting interval.
    A0, B0 : (NP, N, 3) m
        The footholds each point's run leaves and reaches, at delta = 0.
    JA, JB : (NP, N, 3, 2F)
        Their derivatives with respect to delta.
    e0, D0 : (NP, N) s;  Ce, CD : (NP, N, P)
        Time since lift-off and swing duration, ``e0 + Ce lambda`` and ``D0 + CD lambda`` (stance: 0 and 1).
    height : float
        Step height [m].
    up : (3,)
    """

    freedom: Freedom
    footholds: tuple
    axes: np.ndarray
    durations: np.ndarray
    interval_phase: np.ndarray
    A0: np.ndarray
    B0: np.ndarray
    JA: np.ndarray
    JB: np.ndarray
    e0: np.ndarray
    D0: np.ndarray
    Ce: np.ndarray
    CD: np.ndarray
    height: float
    up: np.ndarray

    @property
    def n_lambda(self) -> int:
        """Phase-duration variables (P, or 0 with fixed durations)."""
        return len(self.durations) if self.freedom.phase_durations else 0

    @property
    def n_delta(self) -> int:
        """Foothold variables (2F, or 0 with fixed footholds)."""
        return 2 * len(self.footholds) if self.freedom.foothold_box else 0

    @property
    def n_variables(self) -> int:
        return self.n_lambda + self.n_delta

    def bounds(self) -> tuple:
        """``(lower, upper)`` (n_variables,) of ``[lambda, delta]``."""
        lo, hi = [], []
        if self.n_lambda:
            a, b = self.freedom.phase_durations
            lo += [a] * self.n_lambda
            hi += [b] * self.n_lambda
        if self.n_delta:
            box = list(self.freedom.foothold_box) * len(self.footholds)
            lo += [-v for v in box]
            hi += box
        return np.array(lo, float), np.array(hi, float)

    def nominal(self) -> np.ndarray:
        """``[lambda, delta]`` of the nominal program (ones and zeros)."""
        return np.concatenate([np.ones(self.n_lambda), np.zeros(self.n_delta)])


def check_freedom(program, freedom: Freedom) -> None:
    """Raise :class:`GaitError` (naming the key) where ``freedom`` cannot apply to ``program``."""
    if not freedom.active:
        return
    key = "gait.foothold_box" if freedom.foothold_box else "gait.phase_durations"
    if freedom.foothold_box:
        box = np.asarray(freedom.foothold_box, dtype=float)
        if box.shape != (2,) or not np.all(np.isfinite(box)) or np.any(box < 0):
            raise GaitError(f"must be [forward, lateral] half widths >= 0 in m, got {list(freedom.foothold_box)}",
                            key="gait.foothold_box")
    if freedom.phase_durations:
        lim = np.asarray(freedom.phase_durations, dtype=float)
        if lim.shape != (2,) or not np.all(np.isfinite(lim)) or not 0 < lim[0] <= 1 <= lim[1]:
            raise GaitError("must be [min, max] factors of the nominal phase durations with 0 < min <= 1 <= max, "
                            f"got {list(freedom.phase_durations)}", key="gait.phase_durations")
    if not program.periodic:
        raise GaitError("free footholds or phase durations need a periodic program (gait.start and gait.stop "
                        "\"periodic\")", key=key)
    if not program.terrain.plain:
        raise GaitError(f"free footholds or phase durations need flat ground (the terrain is a "
                        f"{program.terrain.kind})", key=key)
    for j, name in enumerate(program.leg_names):
        if all(not s for _, _, s in program.schedule.leg_runs(j)):
            raise GaitError(f"leg '{name}' never stands: free footholds or phase durations need every leg on the "
                            "ground at some instant", key=key)


def _overlap(a, z, boundaries) -> np.ndarray:
    """Seconds of ``[a, z]`` (a <= z, times of a periodic schedule) in each phase (P,)."""
    b = np.asarray(boundaries, dtype=float)
    T = b[-1]
    out = np.zeros(len(b) - 1)
    for m in range(int(np.floor(a / T)) - 1, int(np.floor(z / T)) + 2):
        lo, hi = np.maximum(b[:-1] + m * T, a), np.minimum(b[1:] + m * T, z)
        out += np.maximum(hi - lo, 0.0)
    return out


def free_data(program, freedom: Freedom, times, interval_phase) -> FreeData:
    """The coefficients of the feet's expression at the points ``times`` (NP,) [s] of a grid whose
    intervals lie in the phases ``interval_phase`` (K,).

    Raises
    ------
    GaitError
        ``freedom`` does not apply to ``program`` (:func:`check_freedom`).
    """
    from ..gait.program import GaitProgram

    check_freedom(program, freedom)
    t = np.asarray(times, dtype=float)
    sch = program.schedule
    sw, tau, dur, A0, B0 = program.swing_state(t)
    NP, N = sw.shape
    P = sch.n_phases
    holds, leg_axes = [], []
    fwd, up = program.forward, program.up
    lat = np.cross(up, fwd)
    for j, name in enumerate(program.leg_names):
        runs = sch.leg_runs(j)
        if len(runs) < 2:
            continue
        for r, (a, e, s) in enumerate(runs):
            if s:
                R = program.body_attitude(0.5 * (a + e))
                holds.append((name, r))
                leg_axes.append(np.stack([R @ fwd, R @ lat], axis=1))
    axes = np.array(leg_axes).reshape(-1, 3, 2)
    F = len(holds)
    JA, JB = np.zeros((NP, N, 3, 2 * F)), np.zeros((NP, N, 3, 2 * F))
    if freedom.foothold_box:
        for f, (name, r) in enumerate(holds):
            for c in range(2):
                moved = GaitProgram(program.schedule, program.params, program.table, program.terrain,
                                    program.foothold_offsets + ((name, r, tuple(axes[f, :, c])),))
                _, _, _, A, B = moved.swing_state(t)
                JA[..., 2 * f + c], JB[..., 2 * f + c] = A - A0, B - B0
    e_nom, d_nom = np.where(sw, tau * dur, 0.0), np.where(sw, dur, 1.0)
    e0, D0 = e_nom.copy(), d_nom.copy()
    Ce, CD = np.zeros((NP, N, P)), np.zeros((NP, N, P))
    if freedom.phase_durations:
        local = sch.locate(t)[1]
        for i in range(NP):
            for js in np.flatnonzero(sw[i]):
                lift = local[i] - e_nom[i, js]
                Ce[i, js] = _overlap(lift, local[i], sch.boundaries)
                CD[i, js] = _overlap(lift, lift + d_nom[i, js], sch.boundaries)
                e0[i, js] = D0[i, js] = 0.0
        if not (np.allclose(Ce.sum(-1) + e0, e_nom, atol=1e-9) and np.allclose(CD.sum(-1) + D0, d_nom, atol=1e-9)):
            raise GaitError("the swings' shares of the phases do not add up to their durations",
                            key="gait.phase_durations")
    return FreeData(freedom, tuple(holds), axes, np.diff(np.asarray(sch.boundaries, float)),
                    np.asarray(interval_phase, int), A0, B0, JA, JB, e0, D0, Ce, CD, float(program.step_height),
                    np.asarray(up, float))


def split(fd: FreeData, z):
    """``(lambda, delta)`` of the free variables ``z`` (None for what is fixed)."""
    lam = z[0:fd.n_lambda] if fd.n_lambda else None
    delta = z[fd.n_lambda:fd.n_variables] if fd.n_delta else None
    return lam, delta


def point_feet(c: dict, lam, delta, n_legs: int) -> tuple:
    """The feet at one point, ``(pos, vel, acc)`` (3, N) each, from its coefficients ``c`` (``A0``, ``B0`` (3N);
    ``JA``, ``JB`` (3N, 2F) or None; ``e0``, ``D0`` (N); ``Ce``, ``CD`` (N, P) or None; ``height``; ``up`` (3))
    and the free variables ``lam`` (P) and ``delta`` (2F) (None where fixed): symbolic or numeric alike."""
    n = n_legs
    A, B = c["A0"], c["B0"]
    if delta is not None:
        A = A + ca.mtimes(c["JA"], delta)
        B = B + ca.mtimes(c["JB"], delta)
    e, D = c["e0"], c["D0"]
    if lam is not None:
        e = e + ca.mtimes(c["Ce"], lam)
        D = D + ca.mtimes(c["CD"], lam)
    tau = e / D
    s, ds, dds = min_jerk_terms(tau)  # the profiles of gaitopt.gait.swing, on the symbolic tau
    b, db, ddb = bump_terms(tau)
    A3, d = ca.reshape(A, 3, n), ca.reshape(B - A, 3, n)
    up = c["up"] * c["height"]
    row = lambda v: ca.repmat(ca.reshape(v, 1, n), 3, 1)
    pos = A3 + d * row(s) + ca.mtimes(up, ca.reshape(b, 1, n))
    vel = (d * row(ds) + ca.mtimes(up, ca.reshape(db, 1, n))) / row(D)
    acc = (d * row(dds) + ca.mtimes(up, ca.reshape(ddb, 1, n))) / row(D * D)
    return pos, vel, acc


def point_coefficients(fd: FreeData, i: int, lam_free: bool = True) -> dict:
    """The coefficients of :func:`point_feet` at point ``i`` (with ``lam_free`` False: durations fixed at 1)."""
    N = fd.e0.shape[1]
    c = {"A0": ca.DM(fd.A0[i].reshape(-1)), "B0": ca.DM(fd.B0[i].reshape(-1)),
         "JA": ca.DM(fd.JA[i].reshape(3 * N, -1)), "JB": ca.DM(fd.JB[i].reshape(3 * N, -1)),
         "height": fd.height, "up": ca.DM(fd.up)}
    if lam_free:
        c.update(e0=ca.DM(fd.e0[i]), D0=ca.DM(fd.D0[i]), Ce=ca.DM(fd.Ce[i]), CD=ca.DM(fd.CD[i]))
    else:
        c.update(e0=ca.DM(fd.e0[i] + fd.Ce[i].sum(-1)), D0=ca.DM(fd.D0[i] + fd.CD[i].sum(-1)))
    return c


def free_feet(fd: FreeData, lam, delta):
    """The feet's positions, velocities and accelerations at the points, (9N, NP): per point
    ``[pos (3N), vel (3N), acc (3N)]``, leg after leg (:func:`point_feet` at every point)."""
    NP, N = fd.e0.shape
    cols = []
    for i in range(NP):
        pos, vel, acc = point_feet(point_coefficients(fd, i, lam is not None), lam, delta, N)
        cols.append(ca.vertcat(ca.vec(pos), ca.vec(vel), ca.vec(acc)))
    return ca.horzcat(*cols)


def fixed_program(program, fd: FreeData, lam=None, delta=None):
    """The program of the free variables' values: the phases lasting ``lambda_p d_p`` and every free foothold
    moved by its ``delta``, the footholds otherwise where ``program`` has them (not moved with the phase
    times). Its feet equal :func:`free_feet`'s at the scaled point times."""
    from ..gait.program import GaitProgram
    from ..gait.schedule import ContactSchedule

    sch = program.schedule
    lam = np.ones(len(fd.durations)) if lam is None else np.asarray(lam, dtype=float).reshape(-1)
    bounds = np.concatenate([[0.0], np.cumsum(fd.durations * lam)])
    bounds[-1] = sch.boundaries[-1]  # the cycle time, to the bit
    params = replace(program.params, duty_factor=None)
    timed = GaitProgram(ContactSchedule(sch.leg_names, tuple(bounds), sch.masks), params, None, program.terrain)
    moves = []
    delta = np.zeros(2 * len(fd.footholds)) if delta is None else np.asarray(delta, dtype=float).reshape(-1)
    given = {(leg, r): np.array(v) for leg, r, v in program.foothold_offsets}
    for f, (name, r) in enumerate(fd.footholds):
        want = program.run_foothold(name, r) + fd.axes[f] @ delta[2 * f:2 * f + 2]
        have = timed.run_foothold(name, r)
        moves.append((name, r, tuple(float(v) for v in want - have)))
    kept = tuple((leg, r, v) for (leg, r), v in given.items() if (leg, r) not in set(fd.footholds))
    return GaitProgram(timed.schedule, params, None, program.terrain, kept + tuple(moves))


def scaled_times(fd: FreeData, lam, t, program) -> np.ndarray:
    """The instants of the program of ``lambda`` (:func:`fixed_program`) that correspond to the nominal
    program's instants ``t`` [s]: the same fraction of the same phase."""
    t = np.asarray(t, dtype=float)
    if lam is None:
        return t.copy()
    b = np.asarray(program.schedule.boundaries, dtype=float)
    nb = np.concatenate([[0.0], np.cumsum(fd.durations * np.asarray(lam, float).reshape(-1))])
    T = b[-1]
    cyc = np.floor(t / T + 1e-12)
    local = np.clip(t - cyc * T, 0.0, T)
    return cyc * T + np.interp(local, b, nb)
