"""The :class:`~gaitopt.results.result.Result` of an NLP iterate (:func:`make_result`): one row per shooting
node and the horizon's periodic image, the summary with the problem and the plan record that evaluating the
plan between its nodes needs (:func:`plan_record`).
"""
from __future__ import annotations

import numpy as np

from .problem import Problem
from ..results.result import Result

__all__ = ["make_result", "plan_record"]


def make_result(problem: Problem, tr, x, status: dict) -> Result:
    """The Result of iterate ``x``: K + 1 rows; the last node is the periodic image of the first (turned by the
    grid's rotation for a turning program: world vectors rotated, joints and driving forces equal), or, for a
    program that starts or stops (not periodic), the end of the horizon: the left limit of the last interval,
    its NLP point."""
    from ..gait.ik import LegIK

    parts = tr.unpack(x)
    ev = tr.evaluate(x)
    grid, m = tr.grid, problem.machine
    K = grid.n_intervals
    X, U, q = parts["X"], parts["U"], parts["q"]
    wrap = lambda a: np.concatenate([a, a[:1]], axis=0)
    turn = wrap if grid.period_yaw == 0.0 else lambda a: np.concatenate([a, a[:1] @ grid.rotation.T], axis=0)
    ik = LegIK(m)
    if not grid.periodic:
        return _open_result(problem, tr, x, status, parts, ev, ik)
    feet = np.stack([ik.feet(X[k, 0:3], X[k, 3:6], q[k]) for k in range(K)])
    first = feet[:1] if grid.period_yaw == 0.0 else feet[:1] @ grid.rotation.T
    feet = np.concatenate([feet, first + grid.shift], axis=0)
    jerk = {}
    if U.shape[1] == 12:  # linear accelerations on the intervals: their rates of change
        dU = (U[:, 6:12] - U[:, 0:6]) / np.diff(grid.times)[:, None]
        jerk = {"base_jerk": turn(dU[:, 0:3]), "base_angular_jerk": turn(dU[:, 3:6])}
    if problem.program.terrain.kind != "flat":  # the ground's normals under the feet
        jerk["ground_normal"] = turn(grid.normals)
    stance = wrap(grid.stance)
    summary = {"problem": _jsonable_problem(problem), "solver": dict(status),
               "formulation": problem.settings.formulation, "n_nodes": K + 1, "plan": plan_record(problem)}
    res = Result(machine=m, time=grid.times, phase=wrap(grid.phase), stance=stance,
                 base_position=X[:, 0:3], base_rpy=X[:, 3:6], base_velocity=X[:, 6:9],
                 base_angular_velocity=X[:, 9:12], base_acceleration=turn(U[:, 0:3]),
                 base_angular_acceleration=turn(U[:, 3:6]), q=wrap(q), dq=wrap(ev["dq"]), ddq=wrap(ev["ddq"]),
                 gdf=wrap(ev["gdf"]), reactions=turn(ev["reactions"]), foot_position=feet,
                 cost_density=wrap(ev["J"]), mu=problem.settings.mu, up=grid.up, summary=summary, **jerk)
    return res.with_headline()


def _open_result(problem: Problem, tr, x, status: dict, parts, ev, ik) -> Result:
    """:func:`make_result` of a program that starts or stops: row K is the end of the horizon (the NLP's
    point there: its joints, driving forces and reactions; the last interval's stance and accelerations)."""
    grid, m = tr.grid, problem.machine
    K, n = grid.n_intervals, m.n_legs
    X, U, q = parts["X"], parts["U"], parts["q"]
    e = grid.end_point()
    from .transcription import point_states

    # row K: the body where the last interval's integration ends (node K itself at a solution, where the
    # continuity holds; the nominal program's own end may differ from it), with that point's joints
    X = np.concatenate([X[:K], point_states(tr, x)[0][K + e][None]], axis=0)
    evx = tr.evaluate(x, extra=True)
    q_end = np.asarray(x, dtype=float)[tr.slices["q_extra"]].reshape(-1, n, 3)[e]
    last = lambda a, b: np.concatenate([a, b[None]], axis=0)
    u_end = U[K - 1, 6:12] if U.shape[1] == 12 else U[K - 1, 0:6]
    feet = np.stack([ik.feet(X[k, 0:3], X[k, 3:6], q[k]) for k in range(K)] + [ik.feet(X[K, 0:3], X[K, 3:6], q_end)])
    extra = {}
    if U.shape[1] == 12:
        dU = (U[:, 6:12] - U[:, 0:6]) / np.diff(grid.times)[:, None]
        extra = {"base_jerk": last(dU[:, 0:3], dU[-1, 0:3]), "base_angular_jerk": last(dU[:, 3:6], dU[-1, 3:6])}
    if problem.program.terrain.kind != "flat":
        extra["ground_normal"] = last(grid.normals, grid.extra_normals[e])
    summary = {"problem": _jsonable_problem(problem), "solver": dict(status),
               "formulation": problem.settings.formulation, "n_nodes": K + 1, "plan": plan_record(problem)}
    pick = lambda name: last(ev[name], evx[name][K + e])
    res = Result(machine=m, time=grid.times, phase=last(grid.phase, grid.phase[-1]),
                 stance=last(grid.stance, grid.extra_stance[e]), base_position=X[:, 0:3], base_rpy=X[:, 3:6],
                 base_velocity=X[:, 6:9], base_angular_velocity=X[:, 9:12],
                 base_acceleration=last(U[:, 0:3], u_end[0:3]), base_angular_acceleration=last(U[:, 3:6], u_end[3:6]),
                 q=last(q, q_end), dq=pick("dq"), ddq=pick("ddq"), gdf=pick("gdf"), reactions=pick("reactions"),
                 foot_position=feet, cost_density=last(ev["J"], evx["J"][K + e]), mu=problem.settings.mu,
                 up=grid.up, summary=summary, **extra)
    return res.with_headline()


def plan_record(problem: Problem) -> dict:
    """What evaluating the plan between its nodes needs (:mod:`gaitopt.results.sampling`): the gait program,
    the weights of J and the bounds the plan must hold."""
    from ..gait.serialize import program_to_dict

    s = problem.settings
    lo, hi = s.height_bounds
    return {"program": program_to_dict(problem.program), "weights": [list(map(float, r)) for r in s.weights],
            "mu": float(s.mu), "min_normal_force": float(s.min_normal_force), "height_bounds": [float(lo), float(hi)],
            "attitude_bound": float(s.attitude_bound), "effort_limits": bool(s.effort_limits),
            "velocity_limits": bool(s.velocity_limits), "formulation": s.formulation}


def _jsonable_problem(problem: Problem) -> dict:
    import json

    def clean(v):
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, (str, int, float, bool)) or v is None:
            return v
        return str(v)

    raw = clean(problem.raw)
    json.dumps(raw)
    return {"name": problem.name, "file": str(problem.file) if problem.file else None, "tables": raw}
