"""The dense check: does a plan hold at every instant, not only at its shooting nodes?

:func:`dense_check` evaluates the plan at ``samples`` instants of every shooting interval, at the left
limit of every node (the end of every interval, with that interval's own integration and controls: a
piecewise-constant body acceleration jumps at the node) and on both sides of every stance switch
(:func:`gaitopt.results.sampling.dense`: body from the interval's own integration, feet from the program, joints by inverse kinematics, the optimal distribution at each
instant) and reports, for every bound of the plan, the worst value, where and when it occurs and by how
much it passes the bound, in physical units:

===================  =====================================  ===========================
check                worst value                            passes its bound when
===================  =====================================  ===========================
friction             max |F_t| / (mu F_n) over stance feet  usage > 1 + tol
normal force         min F_n over stance feet [N]           F_n < f_min - tol max(f_min, 0.01 M g)
joint position       joint nearest (or past) a stop         past a stop (a plan with a joint margin;
                                                            older ones: by > tol x range)
joint velocity       max |dq| / velocity limit              usage > 1 (older plans: 1 + tol)
effort               max |Q| / effort limit                 usage > 1 (older plans: 1 + tol)
body height          height along up over the terrain's     outside bounds by > tol x (hi - lo)
                     lift of the nominal body [m]
body tilt            angle between body up and up [rad]     > bound (1 + tol)
motion condition     worst residual of a two-, one- or no-  > tol x M |g| (force) or
                     leg phase [N m or N]                   tol x M |g| L (moment)
foot reach           worst distance of a foot from its      > 1e-6 m (the leg cannot reach
                     program's target (the legs' IK) [m]    its foothold there)
leg conditioning     least normalised basis determinant     < bound (1 - tol) (the bound:
                     |d_j| / (|e_j1||e_j2||e_j3|) of a leg  constraints.leg_conditioning;
                     (0: a singular posture)                older plans: 1e-6)
===================  =====================================  ===========================

The motion conditions (:mod:`gaitopt.mechanics.general`) hold exactly at the nodes and approximately
between them (the body's acceleration is constant on an interval, the legs' motion is not); L is
:func:`gaitopt.mechanics.general.motion_condition_length`.

``excess`` is how far the worst value lies past the bound (negative: the margin left), in the check's
unit; ``holds`` is ``excess <= allowance`` with the allowance of the table. The nominal tolerance
``tol`` is relative (default 0.01).
"""
from __future__ import annotations

from dataclasses import asdict, dataclass

import numpy as np

from ..conventions import rpy_to_matrix
from ..errors import GaitoptError

__all__ = ["DenseCheck", "CheckItem", "dense_check"]


@dataclass(frozen=True)
class CheckItem:
    """One bound of the plan, checked densely.

    Attributes
    ----------
    name : str
        "friction", "normal force", "joint position", "joint velocity", "effort", "body height", "body tilt",
        "motion condition", "foot reach", "leg conditioning".
    value : float
        The worst value found (in ``unit``).
    bound : float
        The bound it is compared with (in ``unit``).
    excess : float
        How far ``value`` lies past ``bound`` (negative: the margin left) [``unit``].
    allowance : float
        The excess the tolerance allows [``unit``].
    unit : str
    where : str
        The leg or joint.
    time : float
        The instant [s].
    holds : bool
    note : str
        What a value cannot say (a pulling foot's friction usage is infinite: ``"pulls, F_n = -3.2 N"``).
    """

    name: str
    value: float
    bound: float
    excess: float
    allowance: float
    unit: str
    where: str
    time: float
    holds: bool
    note: str = ""

    def describe(self) -> str:
        state = "holds" if self.holds else "VIOLATED"
        u = f" {self.unit}" if self.unit else ""  # a usage has no unit: no dangling space
        if not np.isfinite(self.value):  # a stance foot that pulls: outside every friction cone
            return (f"{self.name}: {self.note or 'infinite'} ({self.where}, t={self.time:.4g} s): outside every "
                    f"friction cone, {state}")
        return (f"{self.name}: worst {self.value:.4g}{u} ({self.where}, t={self.time:.4g} s) against "
                f"{self.bound:.4g}{u}: {'excess' if self.excess > 0 else 'margin'} {abs(self.excess):.3g}{u}, {state}")


@dataclass(frozen=True)
class DenseCheck:
    """The result of :func:`dense_check`: ``items`` (one :class:`CheckItem` per bound), ``holds`` (all of them),
    ``samples`` per interval, ``tol``, ``n_instants`` evaluated, ``integral_J``, the trapezoid integral of J*
    over the dense instants (interval by interval, so a jump at a node or a switch adds no spurious area; the
    headline's :attr:`gaitopt.results.figures.Figures.integral_J`), and ``refine``: the grid points
    ``(interval, offset s)``, ``0 < offset <= h``, of the worst excess of each failed check in each interval
    (offset ``h``: the interval's end, the left limit of the next node)."""

    items: tuple
    holds: bool
    samples: int
    tol: float
    n_instants: int
    integral_J: float
    refine: tuple = ()

    @property
    def violations(self) -> list:
        return [i for i in self.items if not i.holds]

    def to_dict(self) -> dict:
        return {"holds": self.holds, "samples_per_interval": self.samples, "tol": self.tol,
                "instants": self.n_instants, "integral_J": self.integral_J,
                "items": [{k: v for k, v in asdict(i).items() if k != "note" or v} for i in self.items]}

    def report(self) -> str:
        head = (f"dense check ({self.samples} instants per interval, {self.n_instants} in all, tolerance "
                f"{self.tol:g}): {'holds' if self.holds else 'FAILS'} between the nodes")
        return "\n".join([head] + ["  " + i.describe() for i in self.items])


def _argmax(a):
    a = np.where(np.isnan(a), -np.inf, a)
    return np.unravel_index(int(np.argmax(a)), a.shape)


def _item(name, value, bound, excess, allowance, unit, where, time, note=""):
    return CheckItem(name, float(value), float(bound), float(excess), float(allowance), unit, where, float(time),
                     bool(excess <= allowance + 1e-12 * max(1.0, abs(bound))), note)


def dense_check(result, samples: int = 10, tol: float = 0.01, dense_result=None) -> DenseCheck:
    """Check the plan of ``result`` at ``samples`` instants of every interval and both sides of every switch.

    Parameters
    ----------
    result : Result
        A node result with a plan record (written by this gaitopt's solve).
    samples : int >= 1
        Instants per shooting interval (>= 10 for a meaningful check).
    tol : float >= 0
        Relative tolerance (see the module docstring).
    dense_result : Result, optional
        ``result.dense(samples)``, if already computed.

    Returns
    -------
    DenseCheck
    """
    from .sampling import dense

    if not (isinstance(tol, (int, float)) and np.isfinite(tol) and tol >= 0):
        raise GaitoptError(f"the dense-check tolerance must be a finite number >= 0, got {tol!r}",
                           key="solver.dense_tol")
    d = dense(result, samples, strict=False) if dense_result is None else dense_result
    rec = result.summary["plan"]
    m = result.machine
    items, rows = [], []  # rows: per check, the (T,) excess over the allowance (> 0: the bound is passed)

    def add(name, value, bound, excess, allowance, unit, where, k, row_excess, note=""):
        items.append(_item(name, value, bound, excess, allowance, unit, where, d.time[k], note))
        rows.append(row_excess)

    _contact_forces(d, m, rec, tol, add)
    _joints(d, m, rec, tol, add)
    _body(result, d, rec, tol, add)
    _motion_conditions(d, tol, add)
    _reach(d, m, add)
    _conditioning(d, m, rec, tol, add)
    from .figures import integrate  # the headline's integral (the same rows, the same rule)

    return DenseCheck(tuple(items), all(i.holds for i in items), int(samples), float(tol), d.n_nodes,
                      float(integrate(d, d.cost_density)),
                      _refinement(d, rows))


def _contact_forces(d, m, rec, tol, add) -> None:
    """The worst friction usage and the smallest normal force of the stance feet."""
    legs = m.leg_names
    mu, fmin = rec["mu"], rec["min_normal_force"]
    usage = d.friction_usage(mu)
    k, j = _argmax(usage)
    add("friction", usage[k, j], 1.0, usage[k, j] - 1.0, tol, "", legs[j], k,
        np.nanmax(np.where(np.isnan(usage), -np.inf, usage), axis=1) - 1.0 - tol,
        f"pulls, F_n = {d.normal_force[k, j]:.3g} N" if np.isinf(usage[k, j]) else "")
    fn = np.where(d.stance, d.normal_force, np.inf)
    k, j = np.unravel_index(int(np.argmin(fn)), fn.shape)
    Mg = m.total_mass * float(np.linalg.norm(m.gravity))
    allow = tol * max(fmin, 0.01 * Mg)
    add("normal force", fn[k, j], fmin, fmin - fn[k, j], allow, "N", legs[j], k, fmin - fn.min(axis=1) - allow)


def _joints(d, m, rec, tol, add) -> None:
    """The worst joint position, velocity and effort against the machine's limits."""
    joints = m.joint_names
    T = d.n_nodes
    # the joints against the machine's own limits, with no allowance for a plan that kept a margin to them at
    # its points (constraints.joint_margin); an older plan with the relative tolerance
    jtol = 0.0 if "joint_margin" in rec else tol
    lo, hi = m.limits("lower"), m.limits("upper")
    if np.any(np.isfinite(lo) | np.isfinite(hi)):
        rng = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
        past = np.maximum(np.where(np.isfinite(hi), d.q - hi, -np.inf), np.where(np.isfinite(lo), lo - d.q, -np.inf))
        rel = past / rng
        k, j, i = _argmax(rel)
        unit = "rad" if m.legs[j].joints[i].revolute else "m"
        stop = hi[j, i] if d.q[k, j, i] - hi[j, i] >= lo[j, i] - d.q[k, j, i] else lo[j, i]
        add("joint position", d.q[k, j, i], stop, past[k, j, i], jtol * rng[j, i], unit, joints[3 * j + i], k,
            (rel - jtol).reshape(T, -1).max(axis=1))
    for name, arr, lim_name in (("joint velocity", d.dq, "velocity"), ("effort", d.gdf, "effort")):
        lim = m.limits(lim_name)
        if not rec.get(f"{lim_name}_limits", True) or not np.any(np.isfinite(lim)):
            continue
        u = np.abs(arr) / np.where(np.isfinite(lim), lim, np.inf)
        k, j, i = _argmax(u)
        rev = m.legs[j].joints[i].revolute
        unit = ("rad/s" if rev else "m/s") if lim_name == "velocity" else ("N m" if rev else "N")
        add(name, abs(arr[k, j, i]), lim[j, i], abs(arr[k, j, i]) - lim[j, i], jtol * lim[j, i], unit,
            joints[3 * j + i], k, (u - 1.0 - jtol).reshape(T, -1).max(axis=1))


def _body(result, d, rec, tol, add) -> None:
    """The worst body height (over the terrain's lift of the nominal body) and tilt."""
    up = result.up
    lo_h, hi_h = rec["height_bounds"]
    from .sampling import plan_of  # the body's height over the terrain's lift of the nominal body

    hgt = d.base_position @ up - plan_of(result).program.body_height_offset(d.time)
    past = np.maximum(hgt - hi_h, lo_h - hgt)
    k = int(np.argmax(past))
    span = hi_h - lo_h if np.isfinite(hi_h - lo_h) else 1.0
    add("body height", hgt[k], hi_h if hgt[k] - hi_h >= lo_h - hgt[k] else lo_h, past[k], tol * span, "m", "body", k,
        past - tol * span)
    tilt = np.array([np.arccos(np.clip(up @ rpy_to_matrix(r) @ up, -1.0, 1.0)) for r in d.base_rpy])
    k = int(np.argmax(tilt))
    att = rec["attitude_bound"]
    add("body tilt", tilt[k], att, tilt[k] - att, tol * att, "rad", "body", k, tilt - att * (1 + tol))


def _motion_conditions(d, tol, add) -> None:
    """The worst motion-condition residual of the rows with at most two stance legs (no item without any)."""
    from ..mechanics.general import CONDITION_LABELS, motion_condition_length, stance_class
    from ..mechanics.records import condition_excess

    cond = getattr(d, "motion_conditions", None)
    counts = d.stance.sum(axis=1)
    if cond is None or not np.any(counts <= 2):
        return
    m = d.machine
    Mg = m.total_mass * float(np.linalg.norm(m.gravity))
    L = motion_condition_length(m)
    T = len(counts)
    rel = condition_excess(counts, np.asarray(cond, dtype=float), np.full(T, Mg), np.full(T, Mg * L))
    k, c = _argmax(rel)
    cls = stance_class(int(counts[k]))
    force = cls == "flight" and c < 3
    unit, scale = ("N", Mg) if force else ("N m", Mg * L)
    legs = ", ".join(n for n, s in zip(m.leg_names, d.stance[k]) if s) or "flight"
    value = abs(float(cond[k, c]))
    add("motion condition", value, 0.0, value, tol * scale, unit, f"{legs}: {CONDITION_LABELS[cls][c]}", k,
        rel.max(axis=1) - tol)


def _reach(d, m, add) -> None:
    """The worst distance of a foot from its program's target: where a leg cannot reach its foothold between the
    points (the inverse kinematics' miss, ``reach_error`` of a non-strict dense evaluation)."""
    from .sampling import REACH_TOL

    err = getattr(d, "reach_error", None)
    if err is None or not np.size(err):
        return
    k, j = _argmax(err)
    add("foot reach", err[k, j], 0.0, err[k, j], REACH_TOL, "m", m.leg_names[j], k, err.max(axis=1) - REACH_TOL)


def _conditioning(d, m, rec, tol, add) -> None:
    """The leg nearest a singular posture: the least normalised basis determinant over every leg and instant
    (``leg_conditioning`` of the dense evaluation), against the plan's bound (a plan from before the bound: the
    distribution's own :data:`~gaitopt.conventions.SINGULAR_TOL`)."""
    from ..conventions import SINGULAR_TOL

    c = getattr(d, "leg_conditioning", None)
    if c is None or not np.size(c):
        return
    a = np.where(np.isfinite(c), np.abs(c), 0.0)
    bound = max(float(rec.get("leg_conditioning", SINGULAR_TOL)), SINGULAR_TOL)  # a singular leg always fails
    k, j = np.unravel_index(int(np.argmin(a)), a.shape)
    add("leg conditioning", a[k, j], bound, bound - a[k, j], tol * bound, "", m.leg_names[j], k,
        bound * (1 - tol) - a.min(axis=1))


def _refinement(d, rows) -> tuple:
    """Grid points ``(interval, offset)``, ``0 < offset <= h``, to add: for every check and every interval where
    it passes its bound, the instant of the largest excess (offset ``h``: the interval's end, the left limit of
    the next node; offset 0, the node itself, and the last dense row, the next cycle's start or the plan's end,
    are NLP points already)."""
    index = getattr(d, "grid_index", None)
    if index is None:
        return ()
    ks, ss = index
    out = set()
    for ex in rows:
        ex = np.asarray(ex, dtype=float)[:len(ks) - 1]
        for k in np.unique(ks[:len(ex)][ex > 0]):
            sel = np.flatnonzero((ks[:len(ex)] == k) & (ex > 0))
            r = sel[int(np.argmax(ex[sel]))]
            if ss[r] > 0:  # offset 0 is the node itself
                out.add((int(k), float(ss[r])))
    return tuple(sorted(out))
