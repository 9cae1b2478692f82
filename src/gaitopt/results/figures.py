"""The figures a user reads, from the plan at every instant: :func:`figures`, :class:`Figures`.

Every number gaitopt reports about a plan (``summary.json`` → ``headline``, the solve table, ``report.html``,
the plot titles, a sweep's ``summary.csv`` and its plots) comes from one evaluation of the plan between its
nodes, :meth:`Result.dense` (``per_interval`` instants of every shooting interval, the left limit of every
node and both sides of every stance switch; the body from the interval's own integration, the joints by
inverse kinematics, the optimal distribution at each instant), not from the shooting nodes alone: between
the nodes a peak can be higher and a friction cone fuller than at any node. ``per_interval`` is the dense
check's (``solver.dense_samples``, default 10), so the figures and the dense check read the same instants.

Integrals over time are trapezoids over those rows, interval by interval: two rows at one instant (the two
sides of a node or of a switch) bound a jump and add no area. Over rows that lack a left limit where the
stance set changes (rows of a result without a plan record: its nodes), the left row's value holds up to the
switch.

========================  ====================================================  =========================
figure                    definition                                            unit
========================  ====================================================  =========================
``integral_J``            ∫ J* dt, the headline integral of the criterion       [k] (N m)² s
``integral_J_quadrature`` the optimiser's own quadrature of J* (its objective:  [k] (N m)² s
                          the left-point rule on the nodes and interior points)
``peak_gdf``              per joint max |Q|                                     N m or N
``rms_gdf``               per joint sqrt(∫ Q² dt / T)                           N m or N
``peak_dq``               per joint max |dq|                                    rad/s or m/s
``peak_power``            per joint max(Q dq, 0)                                W
``mean_positive_power``   per joint ∫ max(Q dq, 0) dt / T                       W
``motor_usage``           per joint max of |Q|/effort + |dq|/velocity where     1
                          Q dq > 0 (motoring), max(|Q|/effort, |dq|/velocity)
                          where Q dq <= 0: the linear motor model through
                          (0, effort) and (velocity, 0); <= 1 within it
``positive_work``         Σ_joints ∫ max(Q dq, 0) dt per cycle                  J
``positive_work_total``   the same over the whole plan                          J
``peak_positive_power``   max_t Σ_joints max(Q dq, 0)                           W
``joule``                 ∫ Σ_(all legs, stance and swing) k Q² dt              [k] (N m)² s
``distance``              the body origin's displacement along the ground       m
                          (perpendicular to up), first to last instant
``cost_of_transport``     positive_work_total / (M |g| distance)                1
``worst_friction_usage``  max |F_t| / (mu F_n) over stance feet                 1
``min_normal_force``      min F_n over stance feet                              N
========================  ====================================================  =========================

T is the plan's duration, k the plan's weights of J (``summary["plan"]["weights"]``, 1/effort² by default,
which makes J* dimensionless and ∫J* and ``joule`` seconds), M the machine's mass. The positive work counts
every joint's positive mechanical work and none of the negative (no joint recovers energy for another); the
cost of transport is None for a plan that travels less than 1 mm per cycle (a turn on the spot).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..errors import GaitoptError

__all__ = ["Figures", "figures", "dense_rows", "per_interval_of", "integrate", "DEFAULT_PER_INTERVAL",
           "UNITS", "MIN_DISTANCE_PER_CYCLE"]

#: Instants per shooting interval of the dense evaluation when the result does not say (``solver.dense_samples``).
DEFAULT_PER_INTERVAL = 10
#: A plan whose body travels less than this per cycle [m] has no cost of transport.
MIN_DISTANCE_PER_CYCLE = 1e-3
#: The unit of every figure of :meth:`Figures.to_dict` (``[k]``: the unit of the plan's weights).
UNITS = {
    "integral_J": "[k] (N m)^2 s", "integral_J_quadrature": "[k] (N m)^2 s",
    "peak_gdf": "N m (revolute) or N (prismatic)", "rms_gdf": "N m (revolute) or N (prismatic)",
    "peak_dq": "rad/s (revolute) or m/s (prismatic)", "peak_power": "W", "mean_positive_power": "W",
    "motor_usage": "1", "positive_work": "J per cycle", "positive_work_total": "J",
    "mean_positive_power_total": "W", "peak_positive_power": "W", "joule": "[k] (N m)^2 s", "distance": "m",
    "cost_of_transport": "1", "worst_friction_usage": "1", "min_normal_force": "N", "duration": "s",
}


def per_interval_of(result) -> int:
    """The instants per interval of ``result``'s dense evaluation: its dense check's
    (``summary["dense_check"]["samples_per_interval"]``), else the problem's ``solver.dense_samples``, else
    :data:`DEFAULT_PER_INTERVAL`."""
    s = result.summary if isinstance(result.summary, dict) else {}
    check = s.get("dense_check")
    n = check.get("samples_per_interval") if isinstance(check, dict) else None
    if n is None:
        problem = s.get("problem") if isinstance(s.get("problem"), dict) else {}
        tables = problem.get("tables") if isinstance(problem.get("tables"), dict) else {}
        solver = tables.get("solver") if isinstance(tables.get("solver"), dict) else {}
        n = solver.get("dense_samples")
    if isinstance(n, bool) or not isinstance(n, (int, np.integer)) or n < 1:
        return DEFAULT_PER_INTERVAL
    return int(n)


def dense_rows(result, per_interval: int | None = None):
    """``(rows, source)``: the rows the figures of ``result`` are computed from.

    ``result.dense(per_interval)`` (``source = "dense"``) when the result carries its plan record and has two
    nodes or more; else the rows of ``result`` as they are (``"rows"``: a sampled plan, a result of an older
    gaitopt or built by hand). A plan that cannot be evaluated between its nodes (a foot out of reach) gives
    its rows too, with ``source = "rows (the plan cannot be evaluated between its nodes: ...)"``; its dense
    check fails in the same way.
    """
    s = result.summary if isinstance(result.summary, dict) else {}
    if result.n_nodes < 2 or not isinstance(s.get("plan"), dict) or s.get("sampled"):
        return result, "rows"
    n = per_interval_of(result) if per_interval is None else per_interval
    try:
        return result.dense(n), "dense"
    except GaitoptError as e:
        return result, f"rows (the plan cannot be evaluated between its nodes: {e})"


def integrate(rows, values) -> np.ndarray:
    """∫ values dt over ``rows`` by the trapezoid rule, jumps excluded (see the module docstring).

    Parameters
    ----------
    rows : Result
        Rows in time order (``time`` (T,) s, ``stance`` (T, N)); two rows at one instant are the two sides of
        a jump (left limit first).
    values : (T, ...) array
        The integrand at every row, in its unit.

    Returns
    -------
    ndarray of shape ``values.shape[1:]``
        The integral [unit of values x s]; 0 for fewer than two rows.
    """
    t = np.asarray(rows.time, dtype=float)
    y = np.asarray(values, dtype=float)
    if len(t) < 2:
        return np.zeros(y.shape[1:])
    dt = np.diff(t)
    same = np.all(rows.stance[1:] == rows.stance[:-1], axis=1)
    w = dt.reshape((-1,) + (1,) * (y.ndim - 1))
    seg = np.where(same.reshape(w.shape), 0.5 * (y[:-1] + y[1:]), y[:-1]) * w
    return np.sum(np.where(w > 0, seg, 0.0), axis=0)


def _worst(values, rows, names, largest=True):
    """``{"value", "leg", "time"}`` of the largest (smallest) finite-or-inf entry of a (T, N) array, NaN
    ignored; None when every entry is NaN."""
    v = np.asarray(values, dtype=float)
    if v.size == 0 or np.all(np.isnan(v)):
        return None
    fill = -np.inf if largest else np.inf
    v = np.where(np.isnan(v), fill, v)
    k, j = np.unravel_index(int(np.argmax(v) if largest else np.argmin(v)), v.shape)
    return {"value": float(v[k, j]), "leg": names[j], "time": float(rows.time[k])}


def _cycles(result) -> int:
    from .sampling import plan_of

    try:
        return int(plan_of(result).program.n_cycles) if isinstance(result.summary.get("plan"), dict) else 1
    except (GaitoptError, AttributeError):
        return 1


def _weights(result) -> np.ndarray:
    rec = result.summary.get("plan") if isinstance(result.summary, dict) else None
    if isinstance(rec, dict) and "weights" in rec:
        w = np.asarray(rec["weights"], dtype=float)
        if w.shape == (result.n_legs, 3):
            return w
    return result.machine.default_weights()


@dataclass(frozen=True)
class Figures:
    """The headline figures of a plan (see the module docstring for each definition and unit).

    Per-joint figures are ``{joint name: value}`` in the machine's joint order (legs in order, joints body
    outwards); ``*_time`` the instant [s] of the peak; ``motor_usage`` is None for a joint without both an
    effort and a velocity limit.

    Attributes
    ----------
    source : str
        ``"dense"`` (the plan at every instant, :meth:`Result.dense`) or ``"rows"`` (the rows as given).
    per_interval : int or None
        Instants per interval of the dense evaluation.
    instants : int
        Rows the figures were computed over.
    duration : float
        T [s].
    cycles : int
        Gait cycles of the plan.
    integral_J, integral_J_quadrature : float, float or None
    peak_gdf, peak_gdf_time, rms_gdf, peak_dq, peak_power, mean_positive_power, positive_work_by_joint,
    motor_usage : dict
    positive_work, positive_work_total, mean_positive_power_total, peak_positive_power, joule, distance : float
    cost_of_transport : float or None
    worst_friction_usage, min_normal_force : dict or None
        ``{"value", "leg", "time"}``.
    """

    source: str
    per_interval: int | None
    instants: int
    duration: float
    cycles: int
    integral_J: float
    integral_J_quadrature: float | None
    peak_gdf: dict
    peak_gdf_time: dict
    rms_gdf: dict
    peak_dq: dict
    peak_power: dict
    mean_positive_power: dict
    positive_work_by_joint: dict
    motor_usage: dict
    positive_work: float
    positive_work_total: float
    mean_positive_power_total: float
    peak_positive_power: float
    joule: float
    distance: float
    cost_of_transport: float | None
    worst_friction_usage: dict | None
    min_normal_force: dict | None
    units: dict = field(default_factory=lambda: dict(UNITS))

    def to_dict(self) -> dict:
        """The ``headline`` block of ``summary.json`` (JSON types; the field names above, plus ``units``)."""
        out = {k: getattr(self, k) for k in self.__dataclass_fields__}
        return {k: (dict(v) if isinstance(v, dict) else v) for k, v in out.items()}

    @property
    def peak_gdf_max(self) -> float:
        """The largest peak |Q| over the joints [N m or N] (NaN without joints)."""
        vals = [v for v in self.peak_gdf.values() if math.isfinite(v)]
        return max(vals) if vals else math.nan


def figures(result, per_interval: int | None = None, dense=None) -> Figures:
    """The headline figures of ``result`` from its plan at every instant.

    Parameters
    ----------
    result : Result
        A node result with a plan record (else its rows are used as they are, see :func:`dense_rows`).
    per_interval : int, optional
        Instants per interval (default :func:`per_interval_of`).
    dense : Result, optional
        ``result.dense(per_interval)`` if already computed.

    Returns
    -------
    Figures
        Cached on ``result`` per ``per_interval``.
    """
    n = per_interval_of(result) if per_interval is None else int(per_interval)
    cache = result.__dict__.get("_figures")
    if cache is None:
        cache = {}
        object.__setattr__(result, "_figures", cache)  # a cache on the frozen result, like its plan
    if dense is None and n in cache:
        return cache[n]
    rows, source = (dense, "dense") if dense is not None else dense_rows(result, n)
    out = _compute(result, rows, source, n if source == "dense" else None)
    cache[n] = out
    return out


def _compute(result, rows, source, per_interval) -> Figures:
    m = result.machine
    names, legs = m.joint_names, m.leg_names
    T = float(rows.time[-1] - rows.time[0]) if rows.n_nodes else 0.0
    Q, dq = rows.gdf, rows.dq
    P = Q * dq  # (T, N, 3) W
    Ppos = np.maximum(P, 0.0)
    flat = lambda a: {n: float(v) for n, v in zip(names, np.asarray(a).reshape(-1))}
    absQ = np.abs(Q)
    kpk = np.argmax(np.where(np.isnan(absQ), -np.inf, absQ), axis=0)  # (N, 3)
    peak = np.nanmax(absQ, axis=0) if rows.n_nodes else np.full((m.n_legs, 3), np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        rms = np.sqrt(integrate(rows, Q * Q) / T) if T > 0 else np.sqrt(np.nanmean(Q * Q, axis=0))
        work_j = integrate(rows, Ppos)  # (N, 3) J over the plan
        mean_p = work_j / T if T > 0 else np.zeros_like(work_j)
    eff, vel = m.limits("effort"), m.limits("velocity")
    usage = {}
    for j, leg in enumerate(m.legs):
        for i, joint in enumerate(leg.joints):
            E, V = eff[j, i], vel[j, i]
            if not (np.isfinite(E) and np.isfinite(V) and E > 0 and V > 0):
                usage[joint.name] = None
                continue
            a, b = np.abs(Q[:, j, i]) / E, np.abs(dq[:, j, i]) / V
            u = np.where(P[:, j, i] > 0, a + b, np.maximum(a, b))
            usage[joint.name] = float(np.max(u))
    cycles = _cycles(result)
    work = float(np.sum(work_j))
    k = _weights(result)
    joule = float(integrate(rows, np.einsum("tji,ji->t", Q * Q, k)))
    up = result.up
    p = rows.base_position - (rows.base_position @ up)[:, None] * up
    distance = float(np.linalg.norm(p[-1] - p[0])) if rows.n_nodes else 0.0
    Mg = m.total_mass * float(np.linalg.norm(m.gravity))
    cot = work / (Mg * distance) if distance >= MIN_DISTANCE_PER_CYCLE * cycles and Mg > 0 else None
    own = (result.summary.get("solver") or {}).get("integral_J") if isinstance(result.summary, dict) else None
    friction = None
    if rows.mu is not None:
        fu = rows.friction_usage()
        friction = _worst(fu, rows, legs)
        if friction is not None and not np.isfinite(friction["value"]):  # a pulling foot: its normal force
            k, j = np.unravel_index(int(np.argmax(np.where(np.isnan(fu), -np.inf, fu))), fu.shape)
            friction["normal_force"] = float(rows.normal_force[k, j])
    fn = _worst(np.where(rows.stance, rows.normal_force, np.nan), rows, legs, largest=False)
    return Figures(
        source=source, per_interval=per_interval, instants=int(rows.n_nodes), duration=T, cycles=cycles,
        integral_J=float(integrate(rows, rows.cost_density)),
        integral_J_quadrature=None if own is None else float(own),
        peak_gdf=flat(peak), peak_gdf_time=flat(rows.time[kpk]), rms_gdf=flat(rms), peak_dq=flat(np.nanmax(
            np.abs(dq), axis=0)), peak_power=flat(np.nanmax(Ppos, axis=0)), mean_positive_power=flat(mean_p),
        positive_work_by_joint=flat(work_j / cycles), motor_usage=usage, positive_work=work / cycles,
        positive_work_total=work, mean_positive_power_total=work / T if T > 0 else 0.0,
        peak_positive_power=float(np.max(np.sum(Ppos, axis=(1, 2)))), joule=joule, distance=distance,
        cost_of_transport=cot, worst_friction_usage=friction, min_normal_force=fn)
