"""The :class:`~gaitopt.results.result.Result` of an NLP iterate (:func:`make_result`): one row per shooting
node and the horizon's periodic image, the summary with the problem and the plan record that evaluating the
plan between its nodes needs (:func:`plan_record`).
"""
from __future__ import annotations

import numpy as np

from .problem import Problem
from ..results.result import Result

__all__ = ["make_result", "plan_record", "fixed_outcome", "free_record"]


def fixed_outcome(problem: Problem, nlp, x):
    """The problem, NLP and iterate of a solution with free footholds or phase durations
    (:mod:`gaitopt.optimize.freedom`) as a problem that has them fixed at the solution's values.

    Returns
    -------
    problem, nlp, x
        The fixed problem (its program :func:`~gaitopt.optimize.freedom.fixed_program`), its NLP and the
        iterate without the free variables.
    residual : float
        The largest difference between the constraints of the two NLPs at the two iterates (round-off when
        the fixed program's feet are the free NLP's).
    """
    import dataclasses

    from .assemble import assemble
    from .freedom import Freedom, fixed_program, split

    fd = nlp.free
    x = np.asarray(x, dtype=float).reshape(-1)
    lam, delta = split(fd, nlp.free_values(x))
    program = fixed_program(problem.program, fd, lam, delta)
    scale = np.ones(len(fd.interval_phase)) if lam is None else np.asarray(lam)[fd.interval_phase]
    settings = dataclasses.replace(problem.settings, freedom=Freedom(),  # refinement points on the scaled grid
                                   refine_points=tuple((k, s * scale[int(k)]) for k, s in problem.settings.refine_points))
    fixed = dataclasses.replace(problem, program=program, settings=settings)
    nlp2 = assemble(fixed.machine, settings, fixed.grid)
    free = nlp.layout.slice("free")
    x2 = np.concatenate([x[:free.start], x[free.stop:]])
    a, b = nlp.constraints(x), nlp2.constraints(x2)
    residual = float(np.max(np.abs(a[:len(b)] - b))) if len(b) else 0.0
    return fixed, nlp2, x2, residual


def free_record(problem: Problem, nlp, x, residual: float) -> dict:
    """The summary's record of the free variables' values: the phase durations [s] against the nominal, and
    every free foothold's move [m] along its forward and lateral axes."""
    from .freedom import split

    fd = nlp.free
    lam, delta = split(fd, nlp.free_values(x))
    out = {"residual": residual, "nominal_durations": fd.durations.tolist()}
    if lam is not None:
        out["durations"] = (fd.durations * lam).tolist()
    if delta is not None:
        out["footholds"] = [{"leg": leg, "run": r, "forward": float(delta[2 * f]), "lateral": float(delta[2 * f + 1])}
                            for f, (leg, r) in enumerate(fd.footholds)]
    return out


def make_result(problem: Problem, nlp, x, status: dict) -> Result:
    """The Result of iterate ``x``: K + 1 rows; the last node is the periodic image of the first (turned by the
    grid's rotation for a turning program: world vectors rotated, joints and driving forces equal), or, for a
    program that starts or stops (not periodic), the end of the horizon: the left limit of the last interval,
    its NLP point (its joints, driving forces and reactions; the last interval's stance and accelerations).
    Its headline figures come with the dense check (:func:`gaitopt.optimize.solver.check_between_nodes`), from the
    same evaluation of the plan at every instant."""
    from ..gait.ik import LegIK

    parts = nlp.unpack(x)
    ev = nlp.evaluate(x, extra=True)
    grid, m = nlp.grid, problem.machine
    K = grid.n_intervals
    X, U, q = parts["X"], parts["U"], parts["q"]
    ik = LegIK(m)
    feet = np.stack([ik.feet(X[k, 0:3], X[k, 3:6], q[k]) for k in range(K)])
    dU = (U[:, 6:12] - U[:, 0:6]) / np.diff(grid.times)[:, None] if U.shape[1] == 12 else None  # jerks
    # the body's accelerations: the controls, or their projection at the node for a support of fewer than three
    # feet moving under projected accelerations (the controls are written too: what the plan projects)
    acc = ev["a"][:K]
    rows = {"phase": grid.phase, "stance": grid.stance, "q": q, "dq": ev["dq"][:K], "ddq": ev["ddq"][:K],
            "gdf": ev["gdf"][:K], "reactions": ev["reactions"][:K], "foot_position": feet, "cost_density": ev["J"][:K],
            "base_acceleration": acc[:, 0:3], "base_angular_acceleration": acc[:, 3:6], "ground_normal": grid.normals}
    if dU is not None:
        rows.update(base_jerk=dU[:, 0:3], base_angular_jerk=dU[:, 3:6])
    projected = any(getattr(b.spec, "projected", False) for b in nlp.blocks)
    if projected:
        rows.update(base_control=U[:, 0:3], base_angular_control=U[:, 3:6])
    if grid.periodic:  # row K: row 0 of the next horizon, its world vectors turned with the program
        R = grid.rotation if grid.period_yaw != 0.0 else np.eye(3)
        world = {"reactions", "foot_position", "base_acceleration", "base_angular_acceleration", "ground_normal",
                 "base_jerk", "base_angular_jerk", "base_control", "base_angular_control"}
        ends = {k: (v[0] @ R.T if k in world else v[0]) for k, v in rows.items()}
        ends["foot_position"] = ends["foot_position"] + grid.shift
    else:  # row K: the end of the horizon, the NLP's point there
        i = K + grid.end_point()
        # the body where the last interval's integration ends (node K itself at a solution, where the
        # continuity holds; the nominal program's own end may differ from it)
        X = np.concatenate([X[:K], nlp.point_states(x)[0][i][None]], axis=0)
        q_end = parts["q_extra"][i - K]
        u_end = U[K - 1, 6:12] if U.shape[1] == 12 else U[K - 1, 0:6]
        ends = {k: v[-1] for k, v in rows.items()}  # the last interval's phase and jerks
        ends.update({k: ev[k][i] for k in ("dq", "ddq", "gdf", "reactions")}, cost_density=ev["J"][i],
                    q=q_end, stance=grid.extra_stance[i - K], foot_position=ik.feet(X[K, 0:3], X[K, 3:6], q_end),
                    base_acceleration=ev["a"][i, 0:3], base_angular_acceleration=ev["a"][i, 3:6],
                    ground_normal=grid.extra_normals[i - K])
        if projected:
            ends.update(base_control=u_end[0:3], base_angular_control=u_end[3:6])
    arrays = {k: np.concatenate([v, ends[k][None]], axis=0) for k, v in rows.items()}
    if problem.program.terrain.plain:  # the ground's normals are written for a plan on terrain
        del arrays["ground_normal"]
    summary = {"problem": _jsonable_problem(problem), "solver": dict(status),
               "formulation": problem.settings.formulation, "n_nodes": K + 1, "plan": plan_record(problem)}
    res = Result(machine=m, time=grid.times, base_position=X[:, 0:3], base_rpy=X[:, 3:6], base_velocity=X[:, 6:9],
                 base_angular_velocity=X[:, 9:12], mu=problem.settings.mu, up=grid.up, summary=summary, **arrays)
    return res


def plan_record(problem: Problem) -> dict:
    """What evaluating the plan between its nodes needs (:mod:`gaitopt.results.sampling`): the gait program,
    the weights of J and the bounds the plan must hold."""
    from ..gait.serialize import program_to_dict

    s = problem.settings
    lo, hi = s.height_bounds
    return {"program": program_to_dict(problem.program), "weights": [list(map(float, r)) for r in s.weights],
            "mu": float(s.mu), "min_normal_force": float(s.min_normal_force), "height_bounds": [float(lo), float(hi)],
            "attitude_bound": float(s.attitude_bound), "effort_limits": bool(s.effort_limits),
            "velocity_limits": bool(s.velocity_limits), "formulation": s.formulation, "cost_legs": s.cost_legs,
            "joint_margin": float(s.joint_margin), "underactuated": s.underactuated,
            "leg_conditioning": float(s.leg_conditioning)}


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
