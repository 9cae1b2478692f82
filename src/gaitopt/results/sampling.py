"""The plan at any instant: :func:`sample` and :func:`dense` (also :meth:`Result.sample`, :meth:`Result.dense`).

A result holds the plan at its shooting nodes; between them the plan is defined by the optimiser's own
transcription, and this module evaluates it there:

- body: on interval ``[t_k, t_k+1)`` the linear and angular accelerations ``W_k`` and ``eps_k`` are
  constant, so with ``s = t - t_k`` the body origin is ``p_k + V_k s + W_k s^2 / 2``, its velocity
  ``V_k + W_k s``, the angular velocity ``omega_k + eps_k s`` (all exact); a plan with the body's jerks
  (``base_jerk``, ``solver.body_acceleration = "linear"``) adds their cubic and quadratic terms
  (``J_k s^3 / 6``, ``J_k s^2 / 2``, ...); the roll-pitch-yaw angles
  integrate ``d(rpy)/dt = T(rpy)^{-1} omega(t)`` by the same two Runge-Kutta-4 steps over ``[0, s]``
  that the optimiser uses over ``[0, h]`` (so ``s = h`` reproduces node ``k + 1``);
- feet: the gait program stored with the result (``summary["plan"]["program"]``);
- joints: the legs' inverse kinematics of those feet (positions), and the exact joint rates and
  accelerations through the leg bases (:func:`gaitopt.mechanics.dynamics.joint_rates_function`);
- driving forces and reactions: the optimal distribution (the paper's (6)-(12) for three stance legs,
  the KKT form for more: they agree to round-off) with the plan's weights.

Stance follows the half-open convention: at a stance switch an instant belongs to the new stance set.
:func:`dense` returns both sides of every switch (two rows at the same time, the left limit first).
"""
from __future__ import annotations

import dataclasses

import numpy as np

from ..conventions import rpy_rates_matrix, rpy_to_matrix
from ..errors import GaitoptError

__all__ = ["sample", "dense", "plan_of", "RPY_SUBSTEPS"]

#: Runge-Kutta-4 steps integrating the roll-pitch-yaw angles over a (part of a) shooting interval.
RPY_SUBSTEPS = 2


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
        self.program = program_from_dict(rec["program"])
        self.weights = np.asarray(rec["weights"], dtype=float)
        self.record = rec
        self.ik = LegIK(result.machine)
        self.rates = joint_rates_function(result.machine)


def plan_of(result) -> _Plan:
    """The cached evaluation data of ``result`` (raises GaitoptError for a result without a plan record)."""
    plan = result.__dict__.get("_plan")
    if plan is None:
        plan = _Plan(result)
        object.__setattr__(result, "_plan", plan)
    return plan


def _rpy_rate(rpy, omega):
    return np.linalg.solve(rpy_rates_matrix(rpy), omega)


def _body(result, k, s):
    """Body state at offset ``s`` [s] into interval ``k``: (p, rpy, v, omega, a, eps)."""
    p0, r0 = result.base_position[k], result.base_rpy[k]
    v0, w0 = result.base_velocity[k], result.base_angular_velocity[k]
    a, e = result.base_acceleration[k], result.base_angular_acceleration[k]
    z = np.zeros(3)
    ja, je = (z, z) if result.base_jerk is None else (result.base_jerk[k], result.base_angular_jerk[k])
    om = lambda t: w0 + e * t + je * t * t / 2
    dt = s / RPY_SUBSTEPS
    r = r0.copy()
    for i in range(RPY_SUBSTEPS):
        t0 = i * dt
        k1 = _rpy_rate(r, om(t0))
        k2 = _rpy_rate(r + dt / 2 * k1, om(t0 + dt / 2))
        k3 = _rpy_rate(r + dt / 2 * k2, om(t0 + dt / 2))
        k4 = _rpy_rate(r + dt * k3, om(t0 + dt))
        r = r + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
    return (p0 + v0 * s + a * s * s / 2 + ja * s ** 3 / 6, r, v0 + a * s + ja * s * s / 2, om(s), a + ja * s,
            e + je * s)


def _evaluate(result, ks, ss, times, stance, restart=None) -> "object":
    """A Result whose rows are the plan at offsets ``ss`` into intervals ``ks`` with stance masks ``stance``.

    ``restart``: (T,) bool, the rows at the end of the last interval that start the next cycle (the right
    limit at the period): their body accelerations are those of the cycle's first interval, not of its last."""
    restart = np.zeros(len(times), bool) if restart is None else np.asarray(restart, bool)
    from ..mechanics.pointwise import distribute_batch

    plan = plan_of(result)
    m, n = result.machine, result.n_legs
    T = len(times)
    pos, vel, acc, _ = plan.program.foot_motion(times)
    out = {name: np.empty((T, 3)) for name in ("base_position", "base_rpy", "base_velocity",
                                                "base_angular_velocity", "base_acceleration",
                                                "base_angular_acceleration")}
    q, dq, ddq = np.empty((T, n, 3)), np.empty((T, n, 3)), np.empty((T, n, 3))
    X = np.empty((T, 24 + 9 * n))
    last = result.n_nodes - 1
    for r, (k, s) in enumerate(zip(ks, ss)):
        p, rpy, v, w, a, e = _body(result, k, s)
        if restart[r]:  # the acceleration jumps at the period like at any node
            a, e = result.base_acceleration[0], result.base_angular_acceleration[0]
            if plan.program.turning:  # the next cycle's start, turned with the program
                Rp = plan.program.cycle_motion(plan.program.n_cycles)[0]
                a, e = Rp @ a, Rp @ e
        for name, val in zip(out, (p, rpy, v, w, a, e)):
            out[name][r] = val
        h = result.time[k + 1] - result.time[k] if k < last else 1.0
        lam = 0.0 if h <= 0 else s / h
        seed = (1 - lam) * result.q[k] + lam * result.q[min(k + 1, last)]
        qq, err = plan.ik.solve(p, rpy, pos[r], seed, limits=False)  # a stop passed is measured
        if err.max() > 1e-6:
            j = int(np.argmax(err))
            raise GaitoptError(f"inverse kinematics of leg {m.leg_names[j]} misses its foot by {err[j]:.3g} m",
                               instant=float(times[r]))
        q[r] = qq
        R = rpy_to_matrix(rpy)
        xs = np.concatenate([p, R.reshape(-1, order="F"), v, w, a, e, qq.reshape(-1), np.zeros(6 * n)])
        d1, d2 = plan.rates(xs, vel[r].T, acc[r].T)
        dq[r], ddq[r] = np.asarray(d1).T, np.asarray(d2).T
        X[r] = np.concatenate([xs[:24 + 3 * n], dq[r].reshape(-1), ddq[r].reshape(-1)])
    # the motion conditions of states with at most two stance legs are measured (motion_conditions), not
    # enforced here: between the nodes they hold only approximately, and the dense check judges by how much
    dist = distribute_batch(m, X, stance, plan.weights, method="kkt", motion_tol=None)
    foot = pos  # the stance and swing feet as planned (equal to the legs' kinematics through the IK above)
    if result.ground_normal is not None or plan.program.terrain.kind != "flat":  # the ground under the feet
        out["ground_normal"] = plan.program.foot_normals(np.asarray(times, float))
    if result.base_jerk is not None:  # each row keeps its interval's jerks (the next cycle's first at a restart)
        kk = np.where(restart, 0, np.asarray(ks, int))
        out["base_jerk"], out["base_angular_jerk"] = result.base_jerk[kk], result.base_angular_jerk[kk]
    return dataclasses.replace(
        result, time=np.asarray(times, float), phase=plan.program.schedule.phase_index(np.asarray(times)) * 1,
        stance=stance, q=q, dq=dq, ddq=ddq, gdf=dist.gdf, reactions=dist.reactions, foot_position=foot,
        cost_density=dist.cost, motion_conditions=dist.conditions, summary={**result.summary, "sampled": True}, **out)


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

    At a stance switch an instant belongs to the new stance set (use :func:`dense` for both sides).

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


def dense(result, per_interval: int = 10):
    """The plan at ``per_interval`` equally spaced instants of every shooting interval, and both sides of
    every stance switch (two rows at the switch time, the left limit first), and the final instant (the
    next cycle's start of a periodic plan, the left limit of the last interval of one that starts or stops).

    Parameters
    ----------
    per_interval : int >= 1

    Returns
    -------
    Result
        Rows in time order; ``time`` is non-decreasing.
    """
    if isinstance(per_interval, bool) or not isinstance(per_interval, (int, np.integer)) or per_interval < 1:
        raise GaitoptError(f"per_interval must be an integer >= 1, got {per_interval!r}")
    plan = plan_of(result)
    tn = result.time
    K = result.n_nodes - 1
    ks, ss, ts, st = [], [], [], []
    for k in range(K):
        h = tn[k + 1] - tn[k]
        mask = plan.program.stance_at(np.array([tn[k] + 0.5 * h]))[0]
        for j in range(per_interval):
            ks.append(k), ss.append(j * h / per_interval), ts.append(tn[k] + j * h / per_interval), st.append(mask)
        nxt = plan.program.stance_at(np.array([tn[k + 1]]))[0]
        if k == K - 1 or np.any(nxt != mask):  # left limit at the end of a phase (and of the plan)
            ks.append(k), ss.append(h), ts.append(tn[k + 1]), st.append(mask)
    restart = np.zeros(len(ts), bool)
    if plan.program.periodic:  # the next cycle's start (a plan that starts or stops ends at its left limit)
        ks.append(K - 1), ss.append(tn[K] - tn[K - 1]), ts.append(tn[K])
        st.append(plan.program.stance_at(np.array([tn[K]]))[0])
        restart = np.arange(len(ts)) == len(ts) - 1
    out = _evaluate(result, np.array(ks), np.array(ss), np.array(ts), np.array(st, dtype=bool), restart=restart)
    # where each row lies on the grid: (interval, offset); the last row is the next cycle's start
    object.__setattr__(out, "grid_index", (np.array(ks), np.array(ss)))
    return out
