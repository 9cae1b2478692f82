"""The plan at any instant: :func:`sample` and :func:`dense` (also :meth:`Result.sample`, :meth:`Result.dense`).

A result holds the plan at its shooting nodes; between them the plan is defined by the optimiser's own
transcription, and this module evaluates it there:

- body: on interval ``[t_k, t_k+1)`` the linear and angular accelerations ``W_k`` and ``eps_k`` are
  constant, so with ``s = t - t_k`` the body origin is ``p_k + V_k s + W_k s^2 / 2``, its velocity
  ``V_k + W_k s``, the angular velocity ``omega_k + eps_k s`` (all exact); a plan with the body's jerks
  (``base_jerk``, ``solver.body_acceleration = "linear"``) adds their cubic and quadratic terms
  (``J_k s^3 / 6``, ``J_k s^2 / 2``, ...); the roll-pitch-yaw angles
  integrate ``d(rpy)/dt = T(rpy)^{-1} omega(t)`` by the same two Runge-Kutta-4 steps over ``[0, s]``
  that the optimiser uses over ``[0, h]`` (so ``s = h`` reproduces node ``k + 1``), one implementation for both
  (:func:`gaitopt.mechanics.attitude.integrate_rpy`);
- feet: the gait program stored with the result (``summary["plan"]["program"]``);
- joints: the legs' inverse kinematics of those feet (positions), and the exact joint rates and
  accelerations through the leg bases (:func:`gaitopt.mechanics.dynamics.joint_rates_function`);
- driving forces and reactions: the optimal distribution (the paper's (6)-(12) for three stance legs,
  the KKT form for more: they agree to round-off) with the plan's weights.

Stance follows the half-open convention: at a stance switch an instant belongs to the new stance set.
:func:`dense` and :func:`sample_with_nodes` return both sides of every node (two rows at the node's time, the
left limit first): the left limit is the end of the interval before it, from that interval's own integration
and controls (a piecewise-constant body acceleration jumps at every node, and with it the joints'
accelerations and the driving forces), with that interval's stance set; so both sides of every stance switch,
which always lies on a node, are there too.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import threading
from collections import OrderedDict

import numpy as np

from ..conventions import SINGULAR_TOL, rpy_to_matrix
from ..errors import GaitoptError
from ..mechanics.attitude import RPY_SUBSTEPS, integrate_rpy
from ..mechanics.state import state_size, state_vector

__all__ = ["sample", "dense", "sample_with_nodes", "joints_at", "plan_of", "RPY_SUBSTEPS", "DENSE_CACHE_SIZE",
           "REACH_TOL"]

#: Dense evaluations kept (:func:`dense`): the figures, the dense check and the plots of one result share one.
DENSE_CACHE_SIZE = 4
#: How far [m] a sampled foot may sit from its program's target (the legs' inverse kinematics): beyond it the leg
#: cannot reach its foothold there (a strict sampling raises; the dense check counts it as a bound passed).
REACH_TOL = 1e-6
_DENSE_CACHE: OrderedDict = OrderedDict()
_DENSE_LOCK = threading.Lock()


class _Plan:
    """What evaluating a result between its nodes needs, built once per result (cached on it)."""

    def __init__(self, result):
        from ..gait.ik import LegIK
        from ..gait.serialize import program_from_dict
        from ..mechanics.dynamics import joint_rates_function

        rec = result.summary.get("plan")
        if result.summary.get("sampled"):
            raise GaitoptError("this result is itself a sample of a plan; sample the node result instead")
        if not isinstance(rec, dict) or "program" not in rec:
            raise GaitoptError("this result carries no plan record (summary.json 'plan'): it was written by an "
                               "older gaitopt; solve the problem again to evaluate it between the nodes",
                               key="plan")
        self.machine = result.machine
        self.program = program_from_dict(rec["program"])
        self.weights = np.asarray(rec["weights"], dtype=float)
        self.record = rec
        self.ik = LegIK(result.machine)
        self.rates = joint_rates_function(result.machine)
        self.projected = rec.get("underactuated") == "projected" and result.base_control is not None
        self._phi, self._proj = {}, {}

    def integrator(self, stance, linear):
        """The NLP's integration of a support of fewer than three feet (projected accelerations), numerically."""
        key = (tuple(bool(b) for b in stance), linear)
        if key not in self._phi:
            from ..mechanics.interval import projected_integrator_function

            self._phi[key] = projected_integrator_function(self.machine, key[0], linear)
        return self._phi[key]

    def projection(self, stance):
        """``(x, foot_vel, foot_acc, u) -> a``: the accelerations the support ``stance`` allows nearest ``u``."""
        key = tuple(bool(b) for b in stance)
        if key not in self._proj:
            import casadi as ca

            from ..mechanics.projection import projected_accelerations

            n = self.machine.n_legs
            x, fv, fa, u = ca.SX.sym("x", 24 + 9 * n), ca.SX.sym("fv", 3, n), ca.SX.sym("fa", 3, n), ca.SX.sym("u", 6)
            self._proj[key] = ca.Function("projection", [x, fv, fa, u],
                                          [projected_accelerations(self.machine, x, fv, fa, key, u)])
        return self._proj[key]


def plan_of(result) -> _Plan:
    """The cached evaluation data of ``result`` (raises GaitoptError for a result without a plan record)."""
    plan = result.__dict__.get("_plan")
    if plan is None:
        plan = _Plan(result)
        object.__setattr__(result, "_plan", plan)
    return plan


def _body(result, k, s):
    """Body state at offset ``s`` [s] into interval ``k``: (p, rpy, v, omega, a, eps)."""
    p0, r0 = result.base_position[k], result.base_rpy[k]
    v0, w0 = result.base_velocity[k], result.base_angular_velocity[k]
    a, e = result.base_acceleration[k], result.base_angular_acceleration[k]
    z = np.zeros(3)
    ja, je = (z, z) if result.base_jerk is None else (result.base_jerk[k], result.base_angular_jerk[k])
    r = integrate_rpy(r0, w0, e, s, jerk=None if result.base_jerk is None else je, substeps=RPY_SUBSTEPS)
    return (p0 + v0 * s + a * s * s / 2 + ja * s ** 3 / 6, r, v0 + a * s + ja * s * s / 2, w0 + e * s + je * s * s / 2,
            a + ja * s, e + je * s)


def _control(result, k, s) -> np.ndarray:
    """The control (the wanted accelerations, 6) of interval ``k`` at offset ``s`` of a plan with projected
    accelerations: constant on the interval, or linear with the stored rates."""
    u = np.concatenate([result.base_control[k], result.base_angular_control[k]])
    if result.base_jerk is not None:
        u = u + s * np.concatenate([result.base_jerk[k], result.base_angular_jerk[k]])
    return u


def _projected_body(result, plan, k, s):
    """Body state at offset ``s`` of interval ``k`` of a support of fewer than three feet moving under projected
    accelerations: the NLP's own integration (:func:`gaitopt.mechanics.interval.projected_integrator_function`)
    from node ``k``, the legs following the feet from the joints of its nodes. Returns (p, rpy, v, omega) and
    placeholders for the accelerations (the projection at the row's own state gives them)."""
    from ..mechanics.interval import STAGES

    linear = result.base_jerk is not None
    h = result.time[k + 1] - result.time[k]
    X = np.concatenate([result.base_position[k], result.base_rpy[k], result.base_velocity[k],
                        result.base_angular_velocity[k]])
    u0 = np.concatenate([result.base_control[k], result.base_angular_control[k]])
    U = np.concatenate([u0, _control(result, k, h)]) if linear else u0
    t = result.time[k] + np.asarray(STAGES) * s
    pos, vel, acc, _ = plan.program.foot_motion(t)
    cols = lambda arr: np.stack([arr[i].reshape(-1) for i in range(len(t))], axis=1)
    Xs = np.asarray(plan.integrator(result.stance[k], linear)(X, U, result.q[k].reshape(-1), result.q[k + 1].reshape(-1),
                                                             h, s, cols(pos), cols(vel), cols(acc))).ravel()
    z = np.zeros(3)
    return Xs[0:3], Xs[3:6], Xs[6:9], Xs[9:12], z, z


def _bodies(result, plan, ks, ss, restart):
    """The body's state at each row (dict of (T, 3) arrays, :func:`_body`) and the rows' IK seeds (T, N, 3): the
    joint positions interpolated between the interval's nodes."""
    T, n = len(ks), result.n_legs
    out = {name: np.empty((T, 3)) for name in ("base_position", "base_rpy", "base_velocity",
                                                "base_angular_velocity", "base_acceleration",
                                                "base_angular_acceleration")}
    last = result.n_nodes - 1
    seeds = np.empty((T, n, 3))
    for r, (k, s) in enumerate(zip(ks, ss)):
        projected = plan.projected and int(np.sum(result.stance[k])) < 3
        p, rpy, v, w, a, e = _projected_body(result, plan, k, s) if projected else _body(result, k, s)
        if restart[r]:  # the acceleration jumps at the period like at any node
            Rp = plan.program.cycle_motion(plan.program.n_cycles)[0]  # the next cycle's start, turned with a turn
            a, e = Rp @ result.base_acceleration[0], Rp @ result.base_angular_acceleration[0]
        for name, val in zip(out, (p, rpy, v, w, a, e)):
            out[name][r] = val
        h = result.time[k + 1] - result.time[k] if k < last else 1.0
        lam = 0.0 if h <= 0 else s / h
        seeds[r] = (1 - lam) * result.q[k] + lam * result.q[min(k + 1, last)]
    return out, seeds


def _evaluate(result, ks, ss, times, stance, restart=None, strict=True) -> "object":
    """A Result whose rows are the plan at offsets ``ss`` into intervals ``ks`` with stance masks ``stance``.

    ``restart``: (T,) bool, the rows at the end of the last interval that start the next cycle (the right
    limit at the period): their body accelerations are those of the cycle's first interval, not of its last.
    ``strict``: raise where a leg cannot reach its foot's target (:data:`REACH_TOL`) or stands at a singular
    posture; else the Result carries ``reach_error``, (T, N) m, each row's and leg's miss, its joints the inverse
    kinematics' nearest. Either way it carries ``leg_conditioning``, (T, N), each row's and leg's normalised basis
    determinant (:meth:`gaitopt.gait.ik.LegIK.conditioning`)."""
    restart = np.zeros(len(times), bool) if restart is None else np.asarray(restart, bool)
    from ..mechanics.pointwise import distribute_batch

    plan = plan_of(result)
    m, n = result.machine, result.n_legs
    T = len(times)
    pos, vel, acc, _ = plan.program.foot_motion(times)
    out, seeds = _bodies(result, plan, ks, ss, restart)
    q, dq, ddq = np.empty((T, n, 3)), np.empty((T, n, 3)), np.empty((T, n, 3))
    X = np.empty((T, state_size(n)))
    # a stop passed is measured, not prevented
    q[:], err = plan.ik.solve_batch(out["base_position"], out["base_rpy"], pos, seeds, limits=False)
    if strict:
        _check_reach(m, err, times)
    for r, (k, s) in enumerate(zip(ks, ss)):
        projected = plan.projected and int(np.sum(result.stance[k])) < 3
        p, rpy, v, w, a, e = (out[name][r] for name in out)
        qq = q[r]
        if projected and not restart[r]:  # the control projected onto what the support allows at this state
            xs = np.concatenate([p, rpy_to_matrix(rpy).reshape(-1, order="F"), v, w, np.zeros(6), qq.reshape(-1),
                                 np.zeros(6 * n)])
            a6 = np.asarray(plan.projection(result.stance[k])(xs, vel[r].T, acc[r].T, _control(result, k, s))).ravel()
            a, e = a6[0:3], a6[3:6]
            out["base_acceleration"][r], out["base_angular_acceleration"][r] = a, e
        R = rpy_to_matrix(rpy)
        zero = np.zeros((n, 3))  # the joint rates follow from the feet's (joint_rates_function ignores them)
        d1, d2 = plan.rates(state_vector(p, R, v, w, a, e, qq, zero, zero), vel[r].T, acc[r].T)
        dq[r], ddq[r] = np.asarray(d1).T, np.asarray(d2).T
        X[r] = state_vector(p, R, v, w, a, e, qq, dq[r], ddq[r])
    # the motion conditions of states with at most two stance legs are measured (motion_conditions), not
    # enforced here: between the nodes they hold only approximately, and the dense check judges by how much.
    # A leg at a singular posture is measured too (leg_conditioning, the dense check's "leg conditioning"):
    # a non-strict evaluation distributes there without the checks that would raise for it.
    conditioning = plan.ik.conditioning(q)
    singular = bool(np.any(~(np.abs(conditioning) >= SINGULAR_TOL)))
    dist = distribute_batch(m, X, stance, plan.weights, method="kkt", motion_tol=None,
                            check=strict or not singular)
    foot = pos  # the stance and swing feet as planned (equal to the legs' kinematics through the IK above)
    if result.ground_normal is not None or not plan.program.terrain.plain:  # the ground under the feet
        out["ground_normal"] = plan.program.foot_normals(np.asarray(times, float))
    if result.base_control is not None:  # each row's control: what the plan projects (its acceleration elsewhere)
        u = np.array([_control(result, 0 if rs else k, 0.0 if rs else s) for k, s, rs in zip(ks, ss, restart)])
        if plan.program.turning and np.any(restart):
            Rp = plan.program.cycle_motion(plan.program.n_cycles)[0]
            u[restart] = np.concatenate([u[restart, 0:3] @ Rp.T, u[restart, 3:6] @ Rp.T], axis=1)
        out["base_control"], out["base_angular_control"] = u[:, 0:3], u[:, 3:6]
    if result.base_jerk is not None:  # each row keeps its interval's jerks (the next cycle's first at a restart)
        kk = np.where(restart, 0, np.asarray(ks, int))
        out["base_jerk"], out["base_angular_jerk"] = result.base_jerk[kk], result.base_angular_jerk[kk]
    rows = dataclasses.replace(
        result, time=np.asarray(times, float), phase=plan.program.schedule.phase_index(np.asarray(times)) * 1,
        stance=stance, q=q, dq=dq, ddq=ddq, gdf=dist.gdf, reactions=dist.reactions, foot_position=foot,
        cost_density=_criterion(plan, dist, stance), motion_conditions=dist.conditions,
        summary={**result.summary, "sampled": True}, **out)
    object.__setattr__(rows, "reach_error", np.asarray(err, float))
    object.__setattr__(rows, "leg_conditioning", conditioning)
    return rows


def _check_reach(machine, err, times) -> None:
    """Raise where a row's leg misses its foot's target by more than :data:`REACH_TOL` (the worst one)."""
    err = np.asarray(err, float)
    if err.size and err.max() > REACH_TOL:
        r, j = np.unravel_index(int(np.argmax(err)), err.shape)
        raise GaitoptError(f"inverse kinematics of leg {machine.leg_names[j]} misses its foot by {err[r, j]:.3g} m",
                           instant=float(times[r]))


def _check_singular(machine, conditioning, stance, times) -> None:
    """Raise :class:`~gaitopt.errors.SingularLegError` for the first row with a stance leg at a singular posture
    (what the distribution raises for it)."""
    from ..mechanics.records import singular_error, singular_legs

    bad = singular_legs(np.asarray(stance, bool), np.asarray(conditioning, float))
    if bad.any():
        r = int(np.argmax(bad.any(axis=1)))
        j = int(np.argmax(bad[r]))
        raise singular_error(machine, j, float(conditioning[r, j]), float(times[r]))


def _criterion(plan, dist, stance) -> np.ndarray:
    """J at the sampled instants: the distribution's J* over the stance legs, plus the swing legs' sum k Q^2
    when the plan's criterion counts every leg (``cost_legs`` "all")."""
    J = np.asarray(dist.cost, dtype=float)
    if plan.record.get("cost_legs", "stance") == "all":
        swing = ~np.asarray(stance, dtype=bool)
        J = J + np.einsum("kj,kji->k", swing.astype(float), plan.weights[None] * np.asarray(dist.gdf) ** 2)
    return J


def _locate(result, times):
    """Interval index and offset of each time; an instant on a node starts that node's interval."""
    t = np.asarray(times, dtype=float).reshape(-1)
    tn = result.time
    eps = 1e-12 * max(1.0, float(abs(tn[-1])))
    if np.any(t < tn[0] - eps) or np.any(t > tn[-1] + eps) or not np.all(np.isfinite(t)):
        bad = t[(t < tn[0] - eps) | (t > tn[-1] + eps) | ~np.isfinite(t)][0]
        raise GaitoptError(f"instant {bad!r} s is outside the plan [{tn[0]:.6g}, {tn[-1]:.6g}] s")
    k = np.clip(np.searchsorted(tn, t + eps, side="right") - 1, 0, len(tn) - 2)
    return k, np.clip(t - tn[k], 0.0, None), t


def sample(result, times):
    """The plan at ``times`` [s] (non-decreasing, within ``[time[0], time[-1]]``), as a :class:`Result` with one
    row per instant.

    At a stance switch an instant belongs to the new stance set (use :func:`dense` or :func:`sample_with_nodes`
    for both sides of every node).

    Raises
    ------
    GaitoptError
        An instant outside the plan, a result without a plan record, or a foot out of reach.
    """
    k, s, t = _locate(result, times)
    program = plan_of(result).program
    stance = program.stance_at(t)
    tn = result.time
    end = t >= tn[-1] - 1e-12 * max(1.0, float(abs(tn[-1])))
    if not program.periodic:  # the plan ends there: the left limit of its last interval
        stance[end] = result.stance[-2]
        return _evaluate(result, k, s, t, stance)
    return _evaluate(result, k, s, t, stance, restart=end)


def joints_at(result, times) -> np.ndarray:
    """(T, N, 3) joint positions of the plan at ``times`` [s] (as :func:`sample`): the legs' inverse kinematics
    of the program's feet from the body of each instant's interval, and where a foot is out of its leg's reach
    the nearest the inverse kinematics finds (no error, no force distribution: e.g. an initial guess)."""
    k, s, t = _locate(result, times)
    plan = plan_of(result)
    end = t >= result.time[-1] - 1e-12 * max(1.0, float(abs(result.time[-1])))
    out, seeds = _bodies(result, plan, k, s, end & plan.program.periodic)
    pos = plan.program.foot_motion(t)[0]
    q, _ = plan.ik.solve_batch(out["base_position"], out["base_rpy"], pos, seeds, limits=False)
    return np.asarray(q)


def _interval_stance(program, tn, k):
    """The stance set of interval ``k`` (that of its midpoint)."""
    return program.stance_at(np.array([tn[k] + 0.5 * (tn[k + 1] - tn[k])]))[0]


def _node_rows(result, k, plan):
    """``[(interval, offset, time, stance, restart), ...]``: the rows of node ``k``: its left limit (the end of
    interval ``k - 1``; none at the first node) and its right side (the start of interval ``k``; at the last
    node the next cycle's start of a periodic plan, none for a plan that ends there)."""
    tn, K = result.time, result.n_nodes - 1
    out = []
    if k > 0:
        out.append((k - 1, tn[k] - tn[k - 1], tn[k], _interval_stance(plan.program, tn, k - 1), False))
    if k < K:
        out.append((k, 0.0, tn[k], plan.program.stance_at(np.array([tn[k]]))[0], False))
    elif plan.program.periodic:
        out.append((K - 1, tn[K] - tn[K - 1], tn[K], plan.program.stance_at(np.array([tn[K]]))[0], True))
    return out


def _rows_of(result, specs, strict=True):
    """Evaluate ``[(interval, offset, time, stance, restart), ...]``; the Result has ``grid_index``."""
    ks, ss, ts, st, rs = zip(*specs)
    ks, ss = np.array(ks, int), np.array(ss, float)
    out = _evaluate(result, ks, ss, np.array(ts, float), np.array(st, dtype=bool), restart=np.array(rs, bool),
                    strict=strict)
    # where each row lies on the grid: (interval, offset); 0 < offset <= h, offset h the interval's end
    object.__setattr__(out, "grid_index", (ks, ss))
    return out


def _digest(result, per_interval) -> tuple:
    """What a dense evaluation of ``result`` depends on: its rows, the plan record, the machine (by identity)."""
    h = hashlib.sha1()
    for name in ("time", "base_position", "base_rpy", "base_velocity", "base_angular_velocity", "base_acceleration",
                 "base_angular_acceleration", "base_jerk", "base_angular_jerk", "base_control", "base_angular_control",
                 "q", "ground_normal", "up"):
        a = getattr(result, name)
        h.update(b"-" if a is None else np.ascontiguousarray(a, dtype=float).tobytes())
    h.update(repr(result.mu).encode())
    h.update(json.dumps(result.summary.get("plan"), sort_keys=True, default=str).encode())
    return id(result.machine), h.hexdigest(), int(per_interval)


def dense(result, per_interval: int = 10, strict: bool = True):
    """The plan at ``per_interval`` equally spaced instants of every shooting interval (``s = h i / n``,
    ``i = 0 .. n - 1``), the left limit of every node (``s = h``: the end of the interval, with that
    interval's integration, controls and stance set; two rows at every node, the left limit first, so both
    sides of every stance switch too), and the final instant (the next cycle's start of a periodic plan; a plan
    that starts or stops ends at its last interval's left limit).

    Parameters
    ----------
    per_interval : int >= 1
    strict : bool
        Raise :class:`~gaitopt.errors.GaitoptError` (naming the leg and the instant) where a leg cannot reach its
        foot's target or a stance leg stands at a singular posture; if False, the rows carry what they measure
        instead (``reach_error`` and ``leg_conditioning``: the dense check's "foot reach" and "leg conditioning").

    Returns
    -------
    Result
        Rows in time order; ``time`` is non-decreasing (``K (per_interval + 1) + 1`` rows for a periodic plan
        of K intervals, one less for one that ends). ``grid_index``: ``(interval, offset)`` of every row,
        ``0 <= offset <= h``; ``reach_error``: (rows, N) m; ``leg_conditioning``: (rows, N). The evaluation is cached (:data:`DENSE_CACHE_SIZE`
        of them) by the result's rows, plan and machine, so the figures, the dense check and the plots of a result share one.
    """
    if isinstance(per_interval, bool) or not isinstance(per_interval, (int, np.integer)) or per_interval < 1:
        raise GaitoptError(f"per_interval must be an integer >= 1, got {per_interval!r}")
    plan = plan_of(result)
    key = _digest(result, per_interval)
    with _DENSE_LOCK:
        hit = _DENSE_CACHE.get(key)
        if hit is not None:
            _DENSE_CACHE.move_to_end(key)
    if hit is not None:
        rows = dataclasses.replace(hit[1], summary={**result.summary, "sampled": True})
        for name in ("grid_index", "reach_error", "leg_conditioning"):
            object.__setattr__(rows, name, getattr(hit[1], name))
        if strict:
            _check_reach(result.machine, rows.reach_error, rows.time)
            _check_singular(result.machine, rows.leg_conditioning, rows.stance, rows.time)
        return rows
    tn = result.time
    K = result.n_nodes - 1
    specs = []
    for k in range(K):
        h = tn[k + 1] - tn[k]
        mask = _interval_stance(plan.program, tn, k)
        specs += [(k, j * h / per_interval, tn[k] + j * h / per_interval, mask, False) for j in range(per_interval)]
        specs += _node_rows(result, k + 1, plan)[:1]  # the left limit of node k + 1
    specs += _node_rows(result, K, plan)[1:]  # the next cycle's start of a periodic plan
    out = _rows_of(result, specs, strict=False)
    with _DENSE_LOCK:
        _DENSE_CACHE[key] = (result.machine, out)  # the machine kept alive: its id stays its own
        while len(_DENSE_CACHE) > DENSE_CACHE_SIZE:
            _DENSE_CACHE.popitem(last=False)
    if strict:
        _check_reach(result.machine, out.reach_error, out.time)
        _check_singular(result.machine, out.leg_conditioning, out.stance, out.time)
    return out


def sample_with_nodes(result, times):
    """The plan at ``times`` [s] and on both sides of every node (left limit first), as one Result.

    The rows at ``times`` are those of :func:`sample`; every node adds its left limit (the end of the interval
    before it, with that interval's integration, controls and stance set) and its right side (the start of the
    interval after it; at the last node the next cycle's start of a periodic plan), two rows at the node's
    exact time. An instant of ``times`` within 1e-9 s of a node is that node's right side (its left limit at
    the end of a plan that starts or stops), at the node's exact time. Nodes outside the span of ``times``
    are included too (every node of the plan).

    Parameters
    ----------
    times : (T,) s
        Non-decreasing, within ``[time[0], time[-1]]``.

    Returns
    -------
    Result
        Rows in time order, with ``grid_index`` (interval, offset) per row.

    Raises
    ------
    GaitoptError
        An instant outside the plan, a result without a plan record, or a foot out of reach.
    """
    plan = plan_of(result)
    k, s, t = _locate(result, times)
    if np.any(np.diff(t) < 0):
        raise GaitoptError("the instants must be non-decreasing")
    tn = result.time
    tol = 1e-9 * max(1.0, float(abs(tn[-1])))
    near = np.abs(t[:, None] - tn[None, :]) <= tol  # (T, K + 1)
    on_node = near.any(axis=1)
    stance = plan.program.stance_at(t)
    keyed = []  # (time, order, spec): at one instant the left limit (0) before the right side (1)
    for r in np.flatnonzero(~on_node):
        keyed.append((t[r], 0.5, (int(k[r]), float(s[r]), t[r], stance[r], False)))
    for n in range(result.n_nodes):
        rows = _node_rows(result, n, plan)
        for spec in rows:
            side = 0 if spec[1] > 0 and not spec[4] else 1
            keyed.append((tn[n], side, spec))
        extra = int(near[:, n].sum()) - 1  # an instant given twice on a node: its right side (or end) repeated
        for _ in range(max(extra, 0)):
            keyed.append((tn[n], 2, rows[-1]))
    keyed.sort(key=lambda e: (e[0], e[1]))
    return _rows_of(result, [e[2] for e in keyed])
