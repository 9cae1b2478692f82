"""The one place the multiple-shooting NLP is assembled, from blocks.

Decision variables (K shooting intervals, nodes k = 0..K, NP = K + M evaluation points):

- ``X`` (K + 1, 12): the body state at every node, ``[p, rpy, V, omega]`` (position of the body frame's origin,
  URDF roll-pitch-yaw, world linear and angular velocity);
- ``U`` (K, 6 or 12): the body's linear and angular accelerations (world) on every interval:
  ``[W, eps]`` constant on it (``solver.body_acceleration = "constant"``), or ``[W_0, eps_0, W_1, eps_1]``
  at its ends, linear in between ("linear");
- ``q`` (NP, 3N): the joint positions at every evaluation point (the nodes, then the points between them);
- ``Z``: the formulation's GDF ("free": ``3m - 6`` per point of m >= 3 stance legs; "full": ``3m``);
- ``free``: footholds and phase durations as variables (:mod:`gaitopt.optimize.freedom`).

The constraints and the objective are blocks (:mod:`gaitopt.optimize.blocks`): each a unit evaluated at its
instances, carrying their variables' indices, parameters, bounds and row records. This module lays out x, p
and g from the blocks, and hands IPOPT the values and the sparse derivatives of the whole NLP assembled from
the units' own (:mod:`gaitopt.optimize.evaluator`). The objective is ``J / J_ref`` plus the cost blocks,
``J`` the quadrature of J* over the points (the left-point rule on every interval's ``sub_instants + 1``
sub-intervals; phase ends and refinement points carry constraints only) and ``J_ref`` the nominal
program's (:meth:`NLP.parameters`), so the optimum does not depend on the weights' scale.
"""
from __future__ import annotations

import hashlib
from dataclasses import dataclass, field, replace
from typing import TYPE_CHECKING

import numpy as np

from ..conventions import rpy_to_matrix
from ..errors import GaitoptError
from ..gait.ik import LegIK
from ..machine.model import Machine
from ..mechanics.distribution import BASIS_CHOICES, basis_quality_function
from ..mechanics.state import state_vector
from .blocks.base import Block, Context, phase_onehot
from .blocks.costs import COST_TERMS
from .blocks.point import PointSpec, limit_rows
from .blocks.shooting import (ContinuitySpec, CycleTimeSpec, JoinSpec, PeriodicitySpec, ProjectedContinuitySpec,
                              RestSpec, identity9)
from .grid import Grid
from ..mechanics.interval import integrator_function, linear_integrator_function
from .keys import BODY_ACCELERATIONS, FORMULATIONS
from .rows import RowTable
from .settings import Settings

if TYPE_CHECKING:  # annotations only
    from .evaluator import Evaluator
    from .freedom import FreeData
    from .units import UnitSpec

__all__ = ["NLP", "assemble", "Points", "support_triple"]


# -- the evaluation points -----------------------------------------------------------------------------------------
@dataclass(frozen=True, eq=False)
class Points:
    """The NLP's evaluation points: the K nodes, then the M points between them (interior instants, phase ends,
    refinement points), with what the program asks there.

    Attributes
    ----------
    interval : (NP,) int
        The interval of each point (a node: its own).
    offset : (NP,) s
        Its offset into that interval (0 for a node).
    time : (NP,) s
    interior : (NP,) bool
    stance : (NP, N) bool
    feet : (NP, 3, N, 3)
        Foot position, velocity, acceleration [m, m/s, m/s^2] (world), per point, kind, leg.
    normal : (NP, N, 3)
        The ground's normal under each foot.
    lift : (NP,) m
        The terrain's lift of the nominal body.
    q_guess : (NP, N, 3)
    weight : (NP,) s
        The point's quadrature weight: ``h / (S + 1)`` at a node, its share of its interval between the nodes
        (0 for a phase end or a refinement point).
    phase_end : (NP,) bool
        Whether the point is the end of the last interval of a phase (or of the horizon).
    """

    interval: np.ndarray
    offset: np.ndarray
    time: np.ndarray
    interior: np.ndarray
    stance: np.ndarray
    feet: np.ndarray
    normal: np.ndarray
    lift: np.ndarray
    q_guess: np.ndarray
    weight: np.ndarray
    phase_end: np.ndarray

    @classmethod
    def of(cls, grid: Grid, sub_instants: int) -> "Points":
        K, M = grid.n_intervals, grid.n_extra
        h = np.diff(grid.times)
        ke = np.asarray(grid.extra_interval, int)
        end = np.zeros(M, bool)
        for e in range(M):
            k = ke[e]
            end[e] = bool(abs(grid.extra_offset[e] - h[k]) <= 1e-12 * max(1.0, h[k]) and grid.extra_weight[e] == 0.0
                          and (k == K - 1 or not np.array_equal(grid.stance[k + 1], grid.stance[k])))
        feet = np.stack([np.concatenate([grid.foot_pos, grid.extra_foot_pos]),
                         np.concatenate([grid.foot_vel, grid.extra_foot_vel]),
                         np.concatenate([grid.foot_acc, grid.extra_foot_acc])], axis=1)
        return cls(interval=np.concatenate([np.arange(K), ke]), offset=np.concatenate([np.zeros(K), grid.extra_offset]),
                   time=np.concatenate([grid.times[:-1], grid.extra_times]),
                   interior=np.concatenate([np.zeros(K, bool), np.ones(M, bool)]),
                   stance=np.concatenate([grid.stance, grid.extra_stance]).astype(bool), feet=feet,
                   normal=np.concatenate([grid.normals, grid.extra_normals]),
                   lift=np.concatenate([grid.height_offset, grid.extra_height_offset]),
                   q_guess=np.concatenate([grid.q_guess, grid.extra_q_guess]),
                   weight=np.concatenate([h / (int(sub_instants) + 1), h[ke] * grid.extra_weight]),
                   phase_end=np.concatenate([np.zeros(K, bool), end]))

    @property
    def n(self) -> int:
        return len(self.time)


def support_triple(machine: Machine, stance, feet) -> tuple | None:
    """The stance triple with the largest support triangle (feet (N, 3)), in machine order; None with
    fewer than three stance legs."""
    from itertools import combinations

    legs = list(np.flatnonzero(stance))
    if len(legs) < 3:
        return None
    best: tuple | None = None
    area = -1.0
    for t in combinations(legs, 3):
        a = float(np.linalg.norm(np.cross(feet[t[1]] - feet[t[0]], feet[t[2]] - feet[t[0]])))
        if a > area + 1e-12:
            best, area = t, a
    assert best is not None  # three legs or more: some triangle has an area >= 0
    return tuple(int(i) for i in best)


# -- the layout of x --------------------------------------------------------------------------------------------
class Layout:
    """The decision variables: named groups of indices into x, laid out in the order they are added."""

    def __init__(self):
        self.n = 0
        self.groups: dict[str, np.ndarray] = {}

    def add(self, name: str, *shape) -> np.ndarray:
        size = int(np.prod(shape)) if shape else 1
        idx = np.arange(self.n, self.n + size).reshape(shape)
        self.groups[name] = idx
        self.n += size
        return idx

    def slice(self, name: str) -> slice:
        idx = self.groups[name]
        return slice(int(idx.min()), int(idx.max()) + 1) if idx.size else slice(self.n, self.n)


# -- the NLP -----------------------------------------------------------------------------------------------------
@dataclass(eq=False)
class NLP:
    """The assembled NLP and how to read it.

    Attributes
    ----------
    machine, settings, grid
    points : Points
    layout : Layout
        x by name (``X``, ``U``, ``q``, ``Z<i>``, ``free``).
    blocks : list of Block
        In the order of g.
    rows : RowTable
        One record per row of g.
    lbg, ubg : (n_g,)
    lbx, ubx : (n_x,)
    params : list of (m, np)
        Every block's parameters before the objective's scale (a point's weight is its quadrature weight);
        :meth:`parameters` makes the NLP's p.
    """

    machine: Machine
    settings: Settings
    grid: Grid
    points: Points
    layout: Layout
    blocks: list
    rows: RowTable
    lbg: np.ndarray
    ubg: np.ndarray
    lbx: np.ndarray
    ubx: np.ndarray
    free: FreeData | None = None
    _evaluator: Evaluator | None = field(default=None, repr=False)

    # -- sizes and layout ----------------------------------------------------------------------------------------
    @property
    def n_x(self) -> int:
        return self.layout.n

    @property
    def n_g(self) -> int:
        return len(self.lbg)

    @property
    def n_p(self) -> int:
        return int(sum(b.params.size for b in self.blocks))

    def g_slices(self) -> list:
        out, a = [], 0
        for b in self.blocks:
            n = b.lower.size
            out.append(slice(a, a + n))
            a += n
        return out

    def p_slices(self) -> list:
        out, a = [], 0
        for b in self.blocks:
            out.append(slice(a, a + b.params.size))
            a += b.params.size
        return out

    def signature(self) -> str:
        """A hash of the NLP's structure: its blocks' units, instance counts and variable indices, and x's layout.
        Two NLPs of equal signature differ in their numbers only (parameters, bounds, guess)."""
        h = hashlib.sha256()
        h.update(repr([(name, idx.shape) for name, idx in self.layout.groups.items()]).encode())
        for b in self.blocks:
            h.update(b.spec.identity().encode())
            h.update(np.ascontiguousarray(b.vars).tobytes())
        return h.hexdigest()

    def parameters(self, J_ref: float = 1.0) -> np.ndarray:
        """The NLP's parameter vector p with the objective ``J / J_ref``: the points' weights divided by ``J_ref``."""
        parts = []
        for b in self.blocks:
            P = b.params
            if isinstance(b.spec, PointSpec):
                P = P.copy()
                P[:, b.spec.param_fields().slices()["weight"]] /= J_ref
            parts.append(P.reshape(-1))
        return np.concatenate(parts) if parts else np.zeros(0)

    def point_blocks(self) -> list:
        return [b for b in self.blocks if isinstance(b.spec, PointSpec)]

    # -- reading an iterate ---------------------------------------------------------------------------------------
    def unpack(self, x) -> dict:
        """Arrays of a solution vector: X (K+1, 12), U (K, 6 or 12), q (K, N, 3) at the nodes, q_extra (M, N, 3)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        K, n = self.grid.n_intervals, self.machine.n_legs
        q = x[self.layout.groups["q"]].reshape(-1, n, 3)
        return {"X": x[self.layout.groups["X"]], "U": x[self.layout.groups["U"]], "q": q[:K], "q_extra": q[K:]}

    def free_values(self, x):
        """The free variables ``[lambda, delta]`` of ``x`` (None for a fixed program)."""
        if "free" not in self.layout.groups:
            return None
        return np.asarray(x, dtype=float).reshape(-1)[self.layout.groups["free"]]

    def intervals(self, x=None) -> np.ndarray:
        """(K,) the intervals' durations at ``x`` [s] (scaled by free phase durations)."""
        h = np.diff(self.grid.times)
        if x is not None and self.free is not None and self.free.n_lambda:
            lam = self.free_values(x)[:self.free.n_lambda]
            h = h * lam[self.free.interval_phase]
        return h

    def point_states(self, x) -> tuple:
        """Body state X (NP, 12), accelerations U (NP, 6) and joints q (NP, N, 3) at every point of ``x``."""
        parts = self.unpack(x)
        pts, K = self.points, self.grid.n_intervals
        h = self.intervals(x)
        ke = pts.interval[K:]
        scale = h / np.diff(self.grid.times)
        s = pts.offset[K:] * scale[ke]
        Uk = parts["U"]
        X = np.array(parts["X"][:K])
        U = np.array(Uk[:, 0:6])
        if len(ke):
            if self.settings.body_acceleration == "linear":
                phi = linear_integrator_function().map(len(ke))
                Xe = np.asarray(phi(parts["X"][ke].T, Uk[ke].T, h[ke][None], s[None])).T
                lam = (s / h[ke])[:, None]
                Ue = Uk[ke, 0:6] + (Uk[ke, 6:12] - Uk[ke, 0:6]) * lam
            else:
                phi = integrator_function().map(len(ke))
                Xe = np.asarray(phi(parts["X"][ke].T, Uk[ke].T, s[None])).T
                Ue = Uk[ke]
            X, U = np.concatenate([X, Xe]), np.concatenate([U, Ue])
        q = np.concatenate([parts["q"], parts["q_extra"]])
        return X, U, q

    def evaluate(self, x, extra: bool = False, J_ref: float = 1.0) -> dict:
        """Per point J* (NP,), GDF, reactions, dq, ddq (NP, N, 3), the body's accelerations ``a`` (NP, 6: the
        control's, or their projection for a support of fewer than three feet moving under projected accelerations)
        at ``x`` (the K nodes, or with ``extra`` every point), and ``integral``: the optimiser's quadrature of J* (at
        ``J_ref`` = 1)."""
        from .units import Mapped, unit_for

        x = np.asarray(x, dtype=float).reshape(-1)
        NP, n = self.points.n, self.machine.n_legs
        res: dict = {"J": np.empty(NP), "a": np.empty((NP, 6)),
               **{k: np.empty((NP, n, 3)) for k in ("gdf", "reactions", "dq", "ddq")}}
        p = self.parameters(J_ref)
        integral = 0.0
        for b, ps in zip(self.blocks, self.p_slices()):
            if not isinstance(b.spec, PointSpec):
                continue
            unit = unit_for(b.spec)
            W, P = x[b.vars], p[ps].reshape(b.m, -1)
            out = Mapped(unit.function("out"), b.m)
            out.ins[0][:], out.ins[1][:] = W, P
            J, gdf, F, dq, ddq, a = out()
            res["J"][b.points] = J[:, 0]
            res["a"][b.points] = a
            for name, arr in (("gdf", gdf), ("reactions", F), ("dq", dq), ("ddq", ddq)):
                res[name][b.points] = arr.reshape(b.m, n, 3)
            val = Mapped(unit.function("val"), b.m)
            val.ins[0][:], val.ins[1][:] = W, P
            integral += float(val()[0].sum())
        if not extra:
            K = self.grid.n_intervals
            res = {k: v[:K] for k, v in res.items()}
        res["integral"] = integral
        return res

    def integral(self, x) -> float:
        """The optimiser's quadrature of J* at ``x``."""
        from .units import Mapped, unit_for

        x = np.asarray(x, dtype=float).reshape(-1)
        p = self.parameters(1.0)
        total = 0.0
        for b, ps in zip(self.blocks, self.p_slices()):
            if isinstance(b.spec, PointSpec):
                val = Mapped(unit_for(b.spec).function("val"), b.m)
                val.ins[0][:], val.ins[1][:] = x[b.vars], p[ps].reshape(b.m, -1)
                total += float(val()[0].sum())
        return total

    def constraints(self, x, p=None) -> np.ndarray:
        """g at ``x`` (with the NLP's parameters at J_ref = 1 unless ``p`` is given)."""
        from .units import Mapped, unit_for

        x = np.asarray(x, dtype=float).reshape(-1)
        p = self.parameters(1.0) if p is None else np.asarray(p, dtype=float)
        g = np.empty(self.n_g)
        for b, ps, gs in zip(self.blocks, self.p_slices(), self.g_slices()):
            if b.lower.size == 0:
                continue
            val = Mapped(unit_for(b.spec).function("val"), b.m)
            val.ins[0][:], val.ins[1][:] = x[b.vars], p[ps].reshape(b.m, -1)
            g[gs] = val()[1].reshape(-1)
        return g

    def evaluator(self):
        """The :class:`~gaitopt.optimize.evaluator.Evaluator` of this NLP's structure (built once)."""
        if self._evaluator is None:
            from .evaluator import Evaluator

            self._evaluator = Evaluator(self)
        return self._evaluator

    def nominal(self) -> np.ndarray:
        """The nominal program as an iterate (see :func:`initial_guess`)."""
        return initial_guess(self)


# -- assembly ------------------------------------------------------------------------------------------------------
def assemble(machine: Machine, settings: Settings, grid: Grid, like: NLP | None = None) -> NLP:
    """The NLP of a program on its grid (see the module docstring).

    ``like``: an NLP of the same structure whose base triples and three-support bases to keep (any basis gives
    the same optimum; a solver reused for another problem keeps the units it built)."""
    if settings.formulation not in FORMULATIONS:
        raise GaitoptError(f"formulation must be one of {', '.join(FORMULATIONS)}, got {settings.formulation!r}",
                           key="solver.formulation")
    if settings.body_acceleration not in BODY_ACCELERATIONS:
        raise GaitoptError(f"body_acceleration must be one of {', '.join(BODY_ACCELERATIONS)}, got "
                           f"{settings.body_acceleration!r}", key="solver.body_acceleration")
    n, K = machine.n_legs, grid.n_intervals
    settings = settings.at_points()  # the bounds at the points, tightened where a dense check asked for it
    pts = Points.of(grid, settings.sub_instants)
    NP = pts.n
    linear = settings.body_acceleration == "linear"
    fd = grid.free
    nl = fd.n_lambda if fd is not None else 0
    nd = fd.n_delta if fd is not None else 0
    lay = Layout()
    X = lay.add("X", K + 1, 12)
    U = lay.add("U", K, settings.n_controls)
    q = lay.add("q", NP, 3 * n)
    projected = _projected(machine, settings, grid, pts, fd)
    _lift(projected, grid, pts, X, lay)
    blocks = _shooting_blocks(machine, grid, X, U, lay, nl, nd, linear, fd, q, projected, pts)
    blocks += _point_blocks(machine, settings, grid, pts, X, U, q, lay, nl, fd, like, projected)
    if fd is not None and nl:  # the free phase durations keep the cycle time
        free_idx = lay.groups["free"]
        blocks.append(Block.of("cycle time", CycleTimeSpec(nl), free_idx[None, :nl], fd.durations[None], 0.0, 0.0,
                               [K], [grid.times[K]]))
    ctx = Context(machine, settings, grid, lay, [b for b in blocks if isinstance(b.spec, PointSpec)], fd)
    for term in COST_TERMS:  # the objective's terms besides the points' J*: one block builder each
        blocks += term(ctx)
    rows = RowTable([b.rows for b in blocks])
    lbg = np.concatenate([b.lower.reshape(-1) for b in blocks])
    ubg = np.concatenate([b.upper.reshape(-1) for b in blocks])
    lbx, ubx = _variable_bounds(machine, settings, lay, fd)
    return NLP(machine, settings, grid, pts, lay, blocks, rows, lbg, ubg, lbx, ubx, fd)


class _Projected:
    """Which stance sets move under projected accelerations, where each interval's end point is, and the state
    variables of their points between the nodes (``states[i]``: point i's 12 indices into x; the next node's for an
    interval's end)."""

    def __init__(self, stances, ends):
        self.stances, self.ends = set(stances), ends
        self.inner, self.states = [], None

    def __contains__(self, stance) -> bool:
        return tuple(bool(b) for b in stance) in self.stances


def _projected(machine, settings, grid, pts, fd) -> _Projected:
    """The stance sets of fewer than three feet whose accelerations are projected onto what they allow
    (``solver.underactuated = "projected"``; not with the formulation "full", whose body equations are rows, nor
    with free footholds or durations), and the point at the end of every interval."""
    K = grid.n_intervals
    h = np.diff(grid.times)
    ends = -np.ones(K, int)
    for i in range(pts.n - 1, K - 1, -1):  # the first point at s = h of each interval
        k = int(pts.interval[i])
        if abs(pts.offset[i] - h[k]) <= 1e-12 * max(1.0, h[k]):
            ends[k] = i
    if settings.underactuated != "projected" or settings.formulation == "full" or fd is not None:
        return _Projected((), ends)
    few = {tuple(bool(b) for b in st) for st in pts.stance if int(np.sum(st)) < 3}
    return _Projected(few, ends)


def _lift(projected: _Projected, grid, pts, X, lay) -> None:
    """The state variables of the points between the nodes of projected supports (in place): an interval's end
    takes the next node's state, every other point a variable of its own (``Xp``)."""
    K = grid.n_intervals
    h = np.diff(grid.times)
    projected.states = np.zeros((pts.n, 12), int)
    inner = [i for i in range(K, pts.n) if pts.stance[i] in projected
             and abs(pts.offset[i] - h[pts.interval[i]]) > 1e-12 * max(1.0, h[pts.interval[i]])]
    Xp = lay.add("Xp", len(inner), 12)
    for r, i in enumerate(inner):
        projected.states[i] = Xp[r]
    for i in range(K, pts.n):
        if pts.stance[i] in projected and i not in set(inner):
            projected.states[i] = X[int(pts.interval[i]) + 1]
    projected.inner = inner


def _shooting_blocks(machine, grid, X, U, lay, nl, nd, linear, fd, q, projected, pts) -> list:
    """Continuity (projected on the intervals of a support of fewer than three feet), periodicity or the ends at
    rest, and the joins of linear accelerations."""
    K = grid.n_intervals
    times = grid.times
    blocks = []
    free = lay.add("free", nl + nd) if fd is not None else None  # footholds and phase durations
    lam = free[:nl] if free is not None else np.zeros(0, int)
    phase = phase_onehot(fd, K) if nl else np.zeros((K, 0))
    h = np.diff(times)
    plain = np.array([k for k in range(K) if grid.stance[k] not in projected], int)
    if len(plain):
        spec: UnitSpec = ContinuitySpec(linear, nl)
        V = spec.var_fields().index(len(plain), X=X[plain], U=U[plain], Xn=X[plain + 1],
                                    lam=np.tile(lam, (len(plain), 1)))
        P = spec.param_fields().pack(len(plain), h=h[plain], phase=phase[plain])
        blocks.append(Block.of("continuity", spec, V, P, 0.0, 0.0, plain + 1, times[plain + 1]))
    for stance in sorted(projected.stances):
        ks = np.array([k for k in range(K) if tuple(bool(b) for b in grid.stance[k]) == stance], int)
        if not len(ks):
            continue
        spec = ProjectedContinuitySpec(machine, stance, linear)
        V = spec.var_fields().index(len(ks), X=X[ks], U=U[ks], q0=q[ks], q1=q[projected.ends[ks]], Xn=X[ks + 1])
        P = spec.param_fields().pack(len(ks), h=h[ks], s=h[ks], feet=grid.stage_feet[ks].reshape(len(ks), -1))
        blocks.append(Block.of("projected continuity", spec, V, P, 0.0, 0.0, ks + 1, times[ks + 1]))
        # the points between the nodes: their states are variables, reached by the same integration
        inner = np.array([i for i in projected.inner if int(pts.interval[i]) in set(ks.tolist())], int)
        if len(inner):
            ki = pts.interval[inner]
            Xp = projected.states[inner]
            V = spec.var_fields().index(len(inner), X=X[ki], U=U[ki], q0=q[ki], q1=q[projected.ends[ki]], Xn=Xp)
            P = spec.param_fields().pack(len(inner), h=h[ki], s=pts.offset[inner],
                                         feet=grid.extra_stage_feet[inner - K].reshape(len(inner), -1))
            blocks.append(Block.of("projected states", spec, V, P, 0.0, 0.0, ki, pts.time[inner], inner,
                                   np.ones(len(inner), bool)))
    R = grid.rotation if grid.period_yaw != 0.0 else np.eye(3)
    if grid.periodic:
        spec = PeriodicitySpec()
        P = spec.param_fields().pack(1, shift=grid.shift, R=np.asarray(R, float).reshape(-1, order="F"),
                                     dyaw=grid.period_yaw)
        blocks.append(Block.of("periodicity", spec, np.concatenate([X[0], X[K]])[None], P, 0.0, 0.0, [K],
                               [times[K]]))
    else:
        start, stop = grid.boundary
        u_end = U[K - 1, 6:12] if linear else U[K - 1, 0:6]
        for end, node, twist, acc in (("initial", 0, X[0, 6:12], U[0, 0:6]), ("final", K, X[K, 6:12], u_end)):
            if (start if end == "initial" else stop) == "rest":
                spec = RestSpec(end)
                blocks.append(Block.of(f"{end} rest", spec, np.concatenate([twist, acc])[None], np.zeros((1, 0)),
                                       0.0, 0.0, [node], [times[node]]))
    if linear:  # the accelerations are continuous at the nodes inside a phase (and at the period)
        joins = [k for k in range(K) if np.array_equal(grid.stance[k], grid.stance[k - 1]) and (k > 0 or grid.periodic)]
        if joins:
            spec = JoinSpec()
            V = np.stack([np.concatenate([U[k, 0:6], U[(k - 1) % K, 6:12]]) for k in joins])
            Rs = np.stack([np.asarray(R, float).reshape(-1, order="F") if k == 0 else identity9() for k in joins])
            blocks.append(Block.of("acceleration joins", spec, V, Rs, 0.0, 0.0, joins, times[joins]))
    return blocks


def _triples(machine, settings, grid, pts) -> dict:
    """``{stance: (triple, basis)}``: the base triple of each stance set (the largest support triangle at its
    first point) and its best-conditioned basis at the nominal state there."""
    out, quality = {}, {}
    for i in range(pts.n):
        key = tuple(bool(b) for b in pts.stance[i])
        if key in out:
            continue
        triple = support_triple(machine, np.array(key), pts.feet[i, 0])
        basis = None
        nleg = int(np.sum(key))
        if (settings.formulation == "free" and nleg >= 3) or nleg == 3:
            if triple not in quality:
                quality[triple] = basis_quality_function(machine, triple)
            qual = np.asarray(quality[triple](_nominal_state_vector(grid, pts, i))).reshape(-1)
            basis = BASIS_CHOICES[int(np.argmax(qual))]
        out[key] = (triple, basis)
    return out


def _point_blocks(machine, settings, grid, pts, X, U, q, lay, nl, fd, like=None, projected=None) -> list:
    """One block per stance set and kind of point (node or between the nodes), in order of first appearance."""
    K = grid.n_intervals
    linear = settings.body_acceleration == "linear"
    limits = limit_rows(machine, settings.effort_limits, settings.velocity_limits)
    if like is not None:
        triples = {b.spec.stance: (b.spec.triple, b.spec.basis) for b in like.point_blocks()}
    else:
        triples = _triples(machine, settings, grid, pts)
    order: list = []
    members: dict = {}
    for i in range(pts.n):
        key = (tuple(bool(b) for b in pts.stance[i]), bool(pts.interior[i]))
        if key not in members:
            order.append(key)
            members[key] = []
        members[key].append(i)
    free = lay.groups.get("free")
    nd = fd.n_delta if fd is not None else 0
    lam, delta = (free[:nl], free[nl:]) if free is not None else (np.zeros(0, int), np.zeros(0, int))
    h = np.diff(grid.times)
    k_w = np.asarray(settings.weights, dtype=float).reshape(-1)
    eff, vel = machine.limits("effort"), machine.limits("velocity")
    limit_values = np.array([eff[j, i] if kind == "effort" else vel[j, i] for j, i, kind in limits])
    branch = posture_branch(machine, pts.q_guess)
    blocks: list = []
    for stance, interior in order:
        idx = np.array(members[(stance, interior)])
        m = len(idx)
        triple, basis = triples[stance]
        proj = projected is not None and stance in projected
        spec = PointSpec(machine, stance, interior, settings.formulation, triple, basis, linear, limits, nl, nd,
                         settings.cost_legs, proj)
        Z = lay.add(f"Z{len(blocks)}", m, spec.n_z)
        k = pts.interval[idx]
        Xi = projected.states[idx] if (proj and interior) else X[k]  # a projected point's own state
        V = spec.var_fields().index(m, X=Xi, U=U[k] if interior else U[k, 0:6], q=q[idx], Z=Z,
                                    lam=np.tile(lam, (m, 1)), delta=np.tile(delta, (m, 1)))
        parts = dict(k=k_w, mu=settings.mu, fmin=settings.min_normal_force, normal=pts.normal[idx].reshape(m, -1),
                     lift=pts.lift[idx], weight=pts.weight[idx], branch=branch[idx], limit=limit_values,
                     phase=phase_onehot(fd, K)[k] if nl else np.zeros((m, 0)))
        if interior:
            parts.update(h=h[k], s=pts.offset[idx])
        if spec.free:
            parts.update(_free_parts(fd, idx, nl, nd))
        else:
            parts["feet"] = pts.feet[idx].reshape(m, -1)
        P = spec.param_fields().pack(m, **parts)
        lo, hi = _point_bounds(spec, settings, pts, idx)
        blocks.append(Block.of(f"points {','.join(n for n, s in zip(machine.leg_names, stance) if s) or 'flight'}"
                               f" ({'between nodes' if interior else 'nodes'})", spec, V, P, lo, hi, k, pts.time[idx],
                               idx, np.full(m, interior)))
    return blocks


def posture_branch(machine, q) -> np.ndarray:
    """(NP, N) +-1: the sign of every leg's normalised basis determinant at joints ``q`` (NP, N, 3), the branch of
    its posture (a knee bent one way or the other) that the point's "leg conditioning" rows keep it on."""
    return np.where(LegIK(machine).conditioning(q) < 0.0, -1.0, 1.0)


def _free_parts(fd, idx, nl, nd) -> dict:
    """The coefficients of the free program's feet at the points ``idx`` (see :mod:`gaitopt.optimize.freedom`)."""
    m = len(idx)
    N = fd.e0.shape[1]
    flat = lambda a: a[idx].reshape(m, 3 * N, -1).transpose(0, 2, 1).reshape(m, -1)  # column-major (3N, n)
    if nl:
        e0, D0 = fd.e0[idx], fd.D0[idx]
        Ce = fd.Ce[idx].transpose(0, 2, 1).reshape(m, -1)
        CD = fd.CD[idx].transpose(0, 2, 1).reshape(m, -1)
    else:  # lambda = 1
        e0, D0 = fd.e0[idx] + fd.Ce[idx].sum(-1), fd.D0[idx] + fd.CD[idx].sum(-1)
        Ce = CD = np.zeros((m, 0))
    return dict(A0=fd.A0[idx].reshape(m, -1), B0=fd.B0[idx].reshape(m, -1),
                JA=flat(fd.JA) if nd else np.zeros((m, 0)), JB=flat(fd.JB) if nd else np.zeros((m, 0)),
                e0=e0, D0=D0, Ce=Ce, CD=CD, height=fd.height, up=fd.up)


def _point_bounds(spec: PointSpec, settings: Settings, pts: Points, idx) -> tuple:
    """(m, ng) bounds of a point block's rows."""
    kinds = spec.rows()["kind"]
    m, ng = len(idx), len(kinds)
    lo, hi = np.zeros((m, ng)), np.zeros((m, ng))
    lo[:, kinds == "normal force"], hi[:, kinds == "normal force"] = 0.0, np.inf
    lo[:, kinds == "friction"], hi[:, kinds == "friction"] = 0.0, np.inf
    for kind in ("effort", "velocity"):  # each row is Q / limit or dq / limit
        rate = settings.margins()[1]
        lo[:, kinds == kind], hi[:, kinds == kind] = -(1.0 - rate), 1.0 - rate
    h_lo, h_hi = settings.height_bounds
    lo[:, kinds == "height"], hi[:, kinds == "height"] = h_lo, h_hi
    lo[:, kinds == "tilt"], hi[:, kinds == "tilt"] = float(np.cos(min(settings.attitude_bound, np.pi))), np.inf
    lo[:, kinds == "leg conditioning"], hi[:, kinds == "leg conditioning"] = settings.leg_conditioning, np.inf
    cond = kinds == "motion condition"
    if spec.interior and cond.any():
        # two-support: a band between the nodes; one-support and flight: their 3 or 6 conditions fix the
        # interval's acceleration at its node, so between the nodes they are measured only (by the dense check).
        # A linear acceleration meets every condition exactly at the phase ends too.
        band = float(settings.condition_band) if len(spec.legs) == 2 else np.inf
        exact = pts.phase_end[idx] & spec.linear
        lo[:, cond] = np.where(exact[:, None], 0.0, -band)
        hi[:, cond] = np.where(exact[:, None], 0.0, band)
    return lo, hi


def _variable_bounds(machine, settings, lay, fd) -> tuple:
    """Bounds of x: the joints within their position limits less ``settings.joint_margin`` of their range, the
    body's pitch away from the roll-pitch-yaw singularity, the free variables within their boxes."""
    nx = lay.n
    lbx, ubx = -np.inf * np.ones(nx), np.inf * np.ones(nx)
    lo, hi = machine.limits("lower").reshape(-1), machine.limits("upper").reshape(-1)
    span = np.where(np.isfinite(hi - lo), hi - lo, 0.0)
    margin = settings.margins()[0]
    lo, hi = lo + margin * span, hi - margin * span
    q = lay.groups["q"]
    lbx[q] = np.where(np.isfinite(lo), lo, -np.inf)[None]
    ubx[q] = np.where(np.isfinite(hi), hi, np.inf)[None]
    # the tilt itself is a point constraint; the rpy pitch stays away from its singularity at +-pi/2
    X = lay.groups["X"]
    lbx[X[:, 4]], ubx[X[:, 4]] = -1.4, 1.4
    if fd is not None:
        lbx[lay.groups["free"]], ubx[lay.groups["free"]] = fd.bounds()
    return lbx, ubx


# -- the nominal program as an iterate --------------------------------------------------------------------------
def _nominal_state_vector(grid: Grid, pts: Points, i: int) -> np.ndarray:
    """The nominal state vector of point ``i`` (the machine's state layout)."""
    z = np.zeros(3)
    K = grid.n_intervals
    if i < K:
        p, v, qq, rpy = grid.body_pos[i], grid.body_vel[i], grid.q_guess[i], grid.body_rpy[i]
    else:
        e = i - K
        k, s = grid.extra_interval[e], grid.extra_offset[e]
        p, v, qq = grid.body_pos[k] + grid.body_vel[k] * s, grid.body_vel[k], grid.extra_q_guess[e]
        rpy = grid.body_rpy[k] + (grid.body_rpy[k + 1] - grid.body_rpy[k]) * s / (grid.times[k + 1] - grid.times[k])
    om = grid.body_omega if grid.period_yaw != 0.0 else z
    R = rpy_to_matrix(rpy) if grid.period_yaw != 0.0 else np.eye(3)
    return state_vector(p, R, v, om, z, z, qq, np.zeros_like(qq), np.zeros_like(qq))


def initial_guess(nlp: NLP, X=None, U=None, q=None) -> np.ndarray:
    """The nominal program (constant speed and level outside flights, ballistic in them; IK joints), the
    analytic GDF for the formulation's variables, the nominal durations and footholds."""
    grid, K = nlp.grid, nlp.grid.n_intervals
    lay = nlp.layout
    x0 = np.zeros(nlp.n_x)
    if X is None:
        X = np.zeros((K + 1, 12))
        X[:, 0:3] = grid.body_pos
        X[:, 3:6] = grid.body_rpy  # a turning program's heading (zero straight)
        X[:, 6:9] = grid.body_vel
        X[:, 9:12] = grid.body_omega
    x0[lay.groups["X"]] = np.asarray(X)
    if U is None:  # the nominal body's acceleration (ballistic in flight), no angular acceleration
        U = np.zeros((K, nlp.settings.n_controls))
        U[:, 0:3] = grid.body_acc
        if nlp.settings.n_controls == 12:  # linear: the nominal's (continuous) values at both ends
            U[:, 0:3], U[:, 6:9] = grid.body_acc_nodes[:-1], grid.body_acc_nodes[1:]
    x0[lay.groups["U"]] = np.asarray(U)
    qq = nlp.points.q_guess.copy()
    if q is not None:
        qq[:K] = np.asarray(q).reshape(K, -1, 3)
    x0[lay.groups["q"]] = qq.reshape(nlp.points.n, -1)
    if "free" in lay.groups and grid.free is not None:  # the nominal program's durations and footholds
        x0[lay.groups["free"]] = grid.free.nominal()
    if grid.n_extra:
        # the interval's integration between the nodes need not be the program's own body profile (a linear
        # acceleration's cubic, a ramp's or a flight's piecewise-constant acceleration): the extra points'
        # joints follow the body the NLP integrates there, so that the nominal is one consistent state at
        # every point (where the two agree the grid's joints already put the feet in place and stay)
        from ..gait.ik import LegIK

        ik = LegIK(nlp.machine)
        Xp, _, _ = nlp.point_states(x0)
        for e in range(grid.n_extra):
            qe, err = ik.solve(Xp[K + e, 0:3], Xp[K + e, 3:6], grid.extra_foot_pos[e], qq[K + e])
            if err.max() <= 1e-9:
                qq[K + e] = qe
        x0[lay.groups["q"]] = qq.reshape(nlp.points.n, -1)
    if any(b.spec.n_z for b in nlp.point_blocks()):
        _analytic_start(nlp, x0)
    return x0


def analytic_gdf(nlp: NLP, x) -> np.ndarray:
    """(NP, N, 3) the analytic (optimal) GDF at every point of ``x``: the formulation "analytic" of the same points."""
    from .units import Mapped, unit_for

    x = np.asarray(x, dtype=float).reshape(-1)
    out = np.empty((nlp.points.n, nlp.machine.n_legs, 3))
    p = nlp.parameters(1.0)
    for b, ps in zip(nlp.blocks, nlp.p_slices()):
        if not isinstance(b.spec, PointSpec):
            continue
        spec = replace(b.spec, formulation="analytic")
        sl_old, sl_new = b.spec.var_fields().slices(), spec.var_fields().slices()
        W = np.zeros((b.m, spec.var_fields().size))
        for name, s in sl_new.items():
            if s.stop > s.start:  # the analytic point has no GDF variables
                W[:, s] = x[b.vars[:, sl_old[name]]]
        f = Mapped(unit_for(spec).function("out"), b.m)
        f.ins[0][:], f.ins[1][:] = W, p[ps].reshape(b.m, -1)
        out[b.points] = f()[1].reshape(b.m, -1, 3)
    return out


def _analytic_start(nlp: NLP, x0) -> None:
    """The formulation's GDF variables at the analytic optimum of each point, in place."""
    gdf = analytic_gdf(nlp, x0)
    for b in nlp.point_blocks():
        spec = b.spec
        if not spec.n_z:
            continue
        Zs = b.vars[:, spec.var_fields().slices()["Z"]]
        legs = spec.legs
        for r, i in enumerate(b.points):
            if spec.formulation == "full":
                z = np.concatenate([gdf[i, j] for j in legs])
            else:
                triple = spec.triple
                owner = [(triple[1], 0), (triple[1], 1), (triple[1], 2), (triple[2], 0), (triple[2], 1), (triple[2], 2)]
                free = [mm for mm in range(6) if mm not in spec.basis]
                z = np.concatenate([[gdf[i, owner[mm][0], owner[mm][1]] for mm in free]]
                                   + [gdf[i, j] for j in legs if j not in triple])
            x0[Zs[r]] = z
