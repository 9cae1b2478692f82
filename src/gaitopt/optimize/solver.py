"""IPOPT through ``casadi.nlpsol``: building, solving, warm starts and failure reports.

:class:`Solver` builds the NLP of a problem once; :meth:`Solver.solve` can then
solve any problem with the same structure (:meth:`Problem.structure_key`),
passing the numbers that differ as NLP parameters and bounds. This is what
parameter sweeps reuse. :func:`solve` is the one-call form; :func:`analyze`
evaluates the nominal program without optimising (the first problem of
dynamics).
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..conventions import rpy_to_matrix
from ..errors import GaitoptError, SolveError
from .hessian import HESSIANS, gauss_newton_hessian
from .problem import Problem
from ..results.result import Result
from .outcome import fixed_outcome, free_record, make_result, plan_record  # noqa: F401
from .transcription import build, initial_guess, parameters, point_states

#: Relative size of a violated bound that counts as infeasible in reports.
FEAS_TOL = 1e-6


class _Progress(ca.Callback):
    """IPOPT iteration callback: calls ``fn(iteration, objective, infeasibility)``."""

    def __init__(self, nx, ng, np_, lbg, ubg, fn):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.np_, self.fn = nx, ng, np_, fn
        self.lbg, self.ubg = lbg, ubg
        self.iteration = 0
        self.construct("progress", {})

    def get_n_in(self):
        return ca.nlpsol_n_out()

    def get_n_out(self):
        return 1

    def get_name_in(self, i):
        return ca.nlpsol_out(i)

    def get_name_out(self, i):
        return "ret"

    def get_sparsity_in(self, i):
        n = ca.nlpsol_out(i)
        if n == "f":
            return ca.Sparsity.scalar()
        if n in ("x", "lam_x"):
            return ca.Sparsity.dense(self.nx)
        if n in ("g", "lam_g"):
            return ca.Sparsity.dense(self.ng)
        return ca.Sparsity(0, 0)

    def eval(self, arg):
        names = [ca.nlpsol_out(i) for i in range(ca.nlpsol_n_out())]
        g = np.asarray(arg[names.index("g")]).reshape(-1)
        inf = float(np.max(np.concatenate([[0.0], self.lbg - g, g - self.ubg])))
        self.fn(self.iteration, float(arg[names.index("f")]), inf)
        self.iteration += 1
        return [0]


@dataclass
class Solution:
    """The outcome of a solve.

    Attributes
    ----------
    problem : Problem
    result : Result
        The trajectory at the final iterate (valid only if ``success``).
    success : bool
        IPOPT converged and no constraint is violated by more than FEAS_TOL.
    status : str
        IPOPT's return status.
    iterations : int
    wall_time : float
        Seconds in the solver (building excluded).
    build_time : float
        Seconds it took to build the solver's NLP (the same for every solve a Solver does).
    violations : list of dict
        The worst violated constraints: ``what``, ``node``, ``time``, ``amount``.
    nominal_integral : float
        The integral of J* over the nominal program.
    x : ndarray
        The final iterate (for warm starts).
    """

    problem: Problem
    result: Result
    success: bool
    status: str
    iterations: int
    wall_time: float
    build_time: float
    violations: list
    nominal_integral: float
    x: np.ndarray = field(repr=False, default=None)
    dense: object = None
    #: The problem whose program the plan follows: ``problem`` itself, or with free footholds or phase
    #: durations the problem with them fixed at the solution's values (:func:`fixed_outcome`).
    planned: Problem | None = None

    def __post_init__(self):
        if self.planned is None:
            self.planned = self.problem

    @property
    def integral(self) -> float:
        """The integral of J* the optimiser minimised: its quadrature over the nodes and the points between
        them (the left-point rule on every interval's ``sub_instants + 1`` sub-intervals)."""
        return float(self.result.summary["solver"]["integral_J"])

    def report(self) -> str:
        """A readable failure report: status and the violated constraints, where and by how much."""
        lines = [f"{self.problem.name}: {self.status} after {self.iterations} iterations"]
        if not self.violations:
            lines.append("no constraint is violated at the nodes or the points between them")
        for v in self.violations:
            unit = f" {v['unit']}" if v.get("unit") else ""
            lines.append(f"  {v['what']}: violated by {v['amount']:.3g}{unit} at node {v['node']} "
                         f"(t={v['time']:.4g} s)")
        if self.dense is not None:
            lines.append(self.dense.report())
        return "\n".join(lines)

    def save(self, directory, plots: bool = True, plot_options=None):
        """Write the result folder (atomically). Refuses an unsuccessful solve: nothing invalid is written."""
        if not self.success:
            if self.violations:
                why = (self.violations[0]["what"] + f" violated by {self.violations[0]['amount']:.3g} "
                       + self.violations[0].get("unit", ""))
            elif self.dense is not None and not self.dense.holds:
                bad = self.dense.violations[0]
                why = (f"the plan does not hold between its nodes: {bad.name} passes its bound by {bad.excess:.3g} "
                       f"{bad.unit} at t={bad.time:.4g} s ({bad.where})")
            elif self.result.summary.get("dense_check", {}).get("error"):
                why = "the dense check failed: " + self.result.summary["dense_check"]["error"]
            else:
                why = "no feasible point"
            raise SolveError(f"{self.problem.name}: not saved, the solve did not succeed ({self.status}); {why}",
                             report=self.report())
        return self.result.save(directory, plots=plots, plot_options=plot_options)


#: Points (nodes and evaluation points between them) up to which ``solver.expand = "auto"`` expands the NLP
#: of a solver that is reused (a sweep): about 80 MB of memory and 0.5 s of build per point expanded.
AUTO_EXPAND_POINTS = 60


def expand_nlp(value, grid, reuse: bool) -> bool:
    """Whether to expand the NLP to scalar operations (``solver.expand``: true, false or "auto").

    Expanded, an IPOPT iteration costs about half (tripod: 104 against 192 ms at 22 points), but the build
    grows with the points (12.5 s at 22, 45 s at 82, and about 80 MB each: 300 points fill 24 GB); not
    expanded, the build stays near 2-3 s whatever the grid. One solve is faster in total unexpanded
    (9.6 s against 16.6 s at 22 points, 48 s against 70 s at 82); a sweep that reuses the NLP for many
    points gains from the expansion ("auto": expanded when ``reuse`` and at most AUTO_EXPAND_POINTS)."""
    if isinstance(value, str):
        return bool(reuse and grid.n_intervals + grid.n_extra <= AUTO_EXPAND_POINTS)
    return bool(value)


class Solver:
    """The NLP of one problem structure and its IPOPT instance, built once."""

    def __init__(self, problem: Problem, progress=None, reuse: bool = False):
        t0 = time.perf_counter()
        self.problem = problem
        self.key = problem.structure_key()
        self.tr = build(problem.machine, problem.settings, problem.grid)
        opts = problem.solver_options
        ipopt = {"print_level": int(opts.get("print_level", 0)), "max_iter": int(opts.get("max_iter", 500)),
                 "tol": float(opts.get("tol", 1e-6)), "sb": "yes",
                 # a tighter tol is not cut short at the acceptable level (a linearly converging Hessian
                 # approximation stalls there for acceptable_iter iterations)
                 "acceptable_tol": min(1e-6, float(opts.get("tol", 1e-6))), "acceptable_iter": 10}
        nlp_opts = {"ipopt": ipopt, "print_time": False, "expand": expand_nlp(opts.get("expand", "auto"),
                                                                             problem.grid, reuse)}
        self.hessian = str(opts.get("hessian", "exact"))
        if self.hessian not in HESSIANS:
            raise GaitoptError(f"solver.hessian must be one of {', '.join(HESSIANS)}, got {self.hessian!r}",
                               key="solver.hessian")
        if self.hessian == "gauss-newton" and problem.settings.formulation != "analytic":
            raise GaitoptError('solver.hessian "gauss-newton" needs solver.formulation "analytic"',
                               key="solver.hessian")
        if self.hessian == "limited-memory":
            ipopt["hessian_approximation"] = "limited-memory"
        elif self.hessian == "gauss-newton":
            nlp_opts["hess_lag"] = gauss_newton_hessian(self.tr)
        self._progress_fn = progress
        if progress is not None:
            self._cb = _Progress(self.tr.nlp["x"].shape[0], self.tr.nlp["g"].shape[0], self.tr.nlp["p"].shape[0],
                                 self.tr.lbg, self.tr.ubg, self._on_iteration)
            nlp_opts["iteration_callback"] = self._cb
        self.nlpsol = ca.nlpsol("gait", "ipopt", self.tr.nlp, nlp_opts)
        self._g = _constraint_function(self.tr)
        self.build_time = time.perf_counter() - t0

    def _on_iteration(self, it, f, inf):
        if self._progress_fn is not None:
            self._progress_fn(it, f, inf)

    def compatible(self, problem: Problem) -> bool:
        return problem.structure_key() == self.key

    def solve(self, problem: Problem | None = None, x0=None, progress=None) -> Solution:
        """Solve ``problem`` (default: the one built for); ``x0`` warm-starts from a previous iterate."""
        problem = problem or self.problem
        if not self.compatible(problem):
            raise GaitoptError(f"problem {problem.name} does not share this solver's NLP structure")
        tr = self.tr
        grid = problem.grid
        p = parameters(problem.machine, problem.settings, grid)
        lbg, ubg = self._bounds(problem)
        view = _with_grid(tr, grid, p)
        x_nominal = initial_guess(view)
        nominal = self._integral(view, x_nominal)
        if not (np.isfinite(nominal) and nominal > 0):
            raise SolveError(f"{problem.name}: the nominal program's integral of J* is {nominal!r}; it must be "
                             "finite and > 0 to scale the objective (check the weights and the program)")
        p[-1] = nominal  # objective J / J_ref: scale-free, so IPOPT's tolerance is relative
        if x0 is None:
            x0 = x_nominal
        if progress is not None:
            self._progress_fn = progress
        if hasattr(self, "_cb"):
            self._cb.iteration = 0
            self._cb.lbg, self._cb.ubg = lbg, ubg
        t0 = time.perf_counter()
        try:
            out = self.nlpsol(x0=x0, p=p, lbx=tr.lbx, ubx=tr.ubx, lbg=lbg, ubg=ubg)
            stats = self.nlpsol.stats()
            status, iters = stats.get("return_status", "unknown"), int(stats.get("iter_count", -1))
            x = np.asarray(out["x"]).reshape(-1)
        except RuntimeError as e:  # an evaluation error inside IPOPT (NaN, ...)
            status, iters, x = f"solver error: {str(e).splitlines()[-1]}", -1, np.asarray(x0, dtype=float)
        wall = time.perf_counter() - t0
        violations = _violations(view, x, lbg, ubg, self._g)
        finite = np.all(np.isfinite(x))
        success = bool(finite and status in ("Solve_Succeeded", "Solved_To_Acceptable_Level") and
                       not [v for v in violations if v["amount"] > FEAS_TOL])
        if not finite:
            violations.insert(0, {"what": "the iterate is not finite (NaN)", "node": 0, "time": 0.0,
                                  "amount": float("nan")})
        xr = x if finite else x_nominal
        status_rec = {"status": status, "success": success, "iterations": iters, "wall_time": wall,
                      "build_time": self.build_time, "nominal_integral_J": nominal,
                      "integral_J": self._integral(view, xr)}
        planned, tr_r, x_r = problem, view, xr
        if "free" in tr.slices:  # free footholds or durations: the plan is that of the program they make
            planned, tr_r, x_r, residual = fixed_outcome(problem, view, xr, self._g)
        result = make_result(planned, tr_r, x_r, status_rec)
        if "free" in tr.slices:
            result = _with_summary(result, free=free_record(problem, view, xr, residual))
        result, dense, success = _with_dense_check(result, planned, success)
        if dense is not None and "free" in tr.slices and dense.refine:  # refinement points on the nominal grid
            dense = _nominal_refine(dense, view, xr)
        if finite:
            import dataclasses

            act = active_set(view, x, lbg, ubg, self._g)
            result = dataclasses.replace(result, summary={**result.summary, "active_set": act})
        points = None
        if finite and violations:
            ev = view.evaluate(x, extra=True)
            points = {"reactions": ev["reactions"], "gdf": ev["gdf"], "dq": ev["dq"],
                      "rpy": point_states(view, x)[0][:, 3:6]}
        return Solution(problem, result, success, status, iters, wall, self.build_time,
                        physical_violations(violations, result, problem, points), nominal, x, dense, planned)

    def _bounds(self, problem):
        lbg, ubg = self.tr.lbg.copy(), self.tr.ubg.copy()
        lo, hi = problem.settings.height_bounds
        cos_tilt = float(np.cos(min(problem.settings.attitude_bound, np.pi)))
        for i, lab in enumerate(self.tr.labels):
            if lab[0].startswith("body height"):
                lbg[i], ubg[i] = lo, hi
            elif lab[0].startswith("body tilt"):
                lbg[i] = cos_tilt
        return lbg, ubg

    def _integral(self, tr, x):
        """The optimiser's quadrature of J* at ``x``."""
        return tr.evaluate(x)["integral"]


#: A normalised inequality within this of one of its bounds counts as active.
ACTIVE_TOL = 1e-5


def active_set(tr, x, lbg, ubg, gfun) -> list:
    """Which inequality bounds are active at ``x``, where, and for what share of the horizon.

    Every evaluation point (node, interior instant, phase end) stands for its share of the horizon
    (its quadrature weight; a phase-end point for none, so it only counts its instant). Returns one dict
    per constraint that is active somewhere: ``what`` (the constraint, e.g. "friction cone of leg RF"),
    ``side`` ("lower" or "upper"), ``points`` (how many points), ``share`` (fraction of the horizon),
    ``first`` and ``last`` (instants) [s], sorted by share.
    """
    g = np.asarray(gfun(x, tr.p)).reshape(-1)
    K, S = tr.grid.n_intervals, int(tr.settings.sub_instants)
    h = np.diff(tr.grid.times)
    T = float(tr.grid.times[-1] - tr.grid.times[0])
    found = {}
    for i, (what, lo, hi, node, when, _) in enumerate(tr.labels):
        if lo == hi:
            continue
        # an infinite bound is never active (its tolerance would be infinite too)
        side = "lower" if np.isfinite(lbg[i]) and g[i] - lbg[i] <= ACTIVE_TOL * max(1.0, abs(lbg[i])) else \
            "upper" if np.isfinite(ubg[i]) and ubg[i] - g[i] <= ACTIVE_TOL * max(1.0, abs(ubg[i])) else None
        if side is None:
            continue
        base = what.replace(" (between nodes)", "")
        k = min(int(node), K - 1)
        weight = 0.0 if ("between nodes" in what and abs(when - tr.grid.times[k + 1]) < 1e-12) else h[k] / (S + 1)
        e = found.setdefault((base, side), {"what": base, "side": side, "points": 0, "time": 0.0,
                                            "first": when, "last": when})
        e["points"] += 1
        e["time"] += weight
        e["first"], e["last"] = min(e["first"], when), max(e["last"], when)
    out = []
    for e in found.values():
        share = e.pop("time") / T if T > 0 else 0.0
        out.append({**e, "share": float(share)})
    return sorted(out, key=lambda e: (-e["share"], e["what"]))


def _with_dense_check(result: Result, problem: Problem, success: bool):
    """``(result, check, success)``: the plan checked between its nodes (:func:`gaitopt.results.checks.dense_check`,
    in ``summary["dense_check"]``); a plan that does not hold there is not a success."""
    import dataclasses

    from ..results.checks import dense_check

    opts = problem.solver_options
    try:
        check = dense_check(result, int(opts.get("dense_samples", 10)), float(opts.get("dense_tol", 0.01)))
    except GaitoptError as e:
        summary = {**result.summary, "dense_check": {"holds": False, "error": str(e)}}
        solver = {**summary["solver"], "success": False}
        return dataclasses.replace(result, summary={**summary, "solver": solver}), None, False
    ok = bool(success and check.holds)
    summary = {**result.summary, "dense_check": check.to_dict(),
               "solver": {**result.summary["solver"], "success": ok}}
    return dataclasses.replace(result, summary=summary), check, ok


def _with_summary(result: Result, **items) -> Result:
    import dataclasses

    return dataclasses.replace(result, summary={**result.summary, **items})


def _nominal_refine(dense, tr, x):
    """``dense`` with its refinement points ``(interval, offset)`` taken back from the fixed program's scaled
    intervals to the free NLP's nominal ones."""
    import dataclasses

    from .freedom import split

    fd = tr.grid.free
    lam, _ = split(fd, np.asarray(x, dtype=float)[tr.slices["free"]])
    if lam is None:
        return dense
    scale = lam[fd.interval_phase]
    return dataclasses.replace(dense, refine=tuple((k, s / scale[k]) for k, s in dense.refine))


def _with_grid(tr, grid, p):
    """A shallow view of a transcription with another (structurally equal) grid and parameters."""
    from copy import copy

    view = copy(tr)
    view.grid, view.p = grid, p
    return view


def _constraint_function(tr) -> ca.Function:
    """``g(x, p)`` of the NLP, for the violation reports (built once per solver)."""
    return ca.Function("g", [tr.nlp["x"], tr.nlp["p"]], [tr.nlp["g"]])


def _violations(tr, x, lbg, ubg, gfun, top=10) -> list:
    g = np.asarray(gfun(x, tr.p)).reshape(-1)
    amount = np.maximum(lbg - g, g - ubg)
    amount = np.where(np.isnan(g), np.inf, amount)
    order = np.argsort(-amount)
    out, seen = [], set()
    for i in order:
        if amount[i] <= FEAS_TOL or len(out) >= top:
            break
        what, _, _, node, when, point = tr.labels[i]
        if (what, when) in seen:
            continue
        seen.add((what, when))
        out.append({"what": what, "node": int(node), "time": float(when), "amount": float(amount[i]),
                    "point": int(point)})
    lbx, ubx = tr.lbx, tr.ubx
    bx = np.maximum(lbx - x, x - ubx)
    if np.any(bx > FEAS_TOL):
        i = int(np.argmax(bx))
        out.append({"what": f"variable bound (index {i})", "node": 0, "time": 0.0, "amount": float(bx[i])})
    return out


def physical_violations(violations, result: Result, problem: Problem, points=None) -> list:
    """Violations in physical units (``amount`` and ``unit``), read off the plan at the violating point.

    Forces are resolved about the ground's normal under the foot. ``points`` holds the NLP's arrays at every evaluation point (``reactions``, ``gdf``, ``dq`` (P, N, 3) and
    ``rpy`` (P, 3)); without it, the node rows of ``result`` are used and a violation between nodes keeps
    the NLP's normalised amount.

    Friction: |F_t| - mu F_n [N]; normal force: f_min - F_n [N]; effort and velocity: excess over the
    limit [N m, N, rad/s, m/s]; tilt: excess angle [rad]; the others keep their own units.
    """
    m, st = problem.machine, problem.settings
    up = result.up
    grid = problem.grid
    normals = np.concatenate([grid.normals, grid.extra_normals])  # the ground's under every point's feet
    joints = {j.name: (a, i, j) for a, leg in enumerate(m.legs) for i, j in enumerate(leg.joints)}
    out = []
    for v in violations:
        v = dict(v)
        k, what = min(v["node"], result.n_nodes - 1), v["what"]
        unit = v.get("unit", "")
        arrays = {"reactions": result.reactions, "gdf": result.gdf, "dq": result.dq, "rpy": result.base_rpy}
        ip = k % grid.n_intervals
        if points is not None and v.get("point", -1) >= 0:
            k, arrays = v["point"], points
            ip = k
        elif what.endswith("(between nodes)"):  # no node row holds it: the NLP's own (normalised) amount
            v["unit"] = "(normalised)"
            out.append(v)
            continue
        what = what.removesuffix(" (between nodes)")
        if what.startswith(("friction cone of leg ", "minimum normal force of leg ")):
            leg = m.leg_index(what.rsplit(" ", 1)[-1])
            F, nrm = arrays["reactions"][k, leg], normals[ip, leg]
            fn = float(F @ nrm)
            ft = float(np.linalg.norm(F - fn * nrm))
            v["amount"] = ft - st.mu * fn if what.startswith("friction") else st.min_normal_force - fn
            unit = "N"
        elif what.startswith(("effort limit of joint ", "velocity limit of joint ")):
            a, i, joint = joints[what.rsplit(" ", 1)[-1]]
            if what.startswith("effort"):
                v["amount"] = abs(float(arrays["gdf"][k, a, i])) - joint.effort
                unit = "N m" if joint.revolute else "N"
            else:
                v["amount"] = abs(float(arrays["dq"][k, a, i])) - joint.velocity
                unit = "rad/s" if joint.revolute else "m/s"
        elif what.startswith("body tilt"):
            R = rpy_to_matrix(arrays["rpy"][k])
            v["amount"] = float(np.arccos(np.clip(up @ R @ up, -1, 1))) - st.attitude_bound
            unit = "rad"
        elif what.startswith("body height"):
            unit = "m"
        v["unit"] = unit
        out.append(v)
    return out


def solve(problem: Problem, progress=None, x0=None, refinements: int | None = None) -> Solution:
    """Build and solve ``problem`` with IPOPT (see :class:`Solver`), refining where the plan fails between nodes
    (see :func:`refine`)."""
    return refine(Solver(problem, progress=progress).solve(x0=x0), progress, refinements)


def refine(sol: Solution, progress=None, refinements: int | None = None) -> Solution:
    """Solve again where a converged plan passes a bound between the points the NLP evaluated.

    When IPOPT converged but the dense check finds a bound passed, the instants of the worst excess (one per
    failed check and interval) become further evaluation points (``settings.refine_points``) and the problem
    is solved again from the previous solution, up to ``refinements`` times (default ``solver.refinements``
    of the problem, 3). Each round builds a new NLP (its structure changed).

    Returns
    -------
    Solution
        The last solve's; ``result.summary["solver"]`` records the refinement rounds, the added points and
        the total build and solve times.
    """
    import dataclasses

    problem = sol.problem
    n_ref = int(problem.solver_options.get("refinements", 3) if refinements is None else refinements)
    build, wall, iters, rounds = sol.build_time, sol.wall_time, sol.iterations, 0
    while (rounds < n_ref and not sol.success and sol.dense is not None and not sol.dense.holds and sol.dense.refine
           and not sol.violations and sol.status in ("Solve_Succeeded", "Solved_To_Acceptable_Level")):
        pts = tuple(sorted(set(problem.settings.refine_points) | set(sol.dense.refine)))
        problem = dataclasses.replace(problem, settings=dataclasses.replace(problem.settings, refine_points=pts))
        solver = Solver(problem, progress=progress)
        sol = solver.solve(x0=warm_start(solver.tr, sol))
        build, wall, iters, rounds = build + sol.build_time, wall + sol.wall_time, iters + sol.iterations, rounds + 1
    info = {"refinements": rounds, "refine_points": [list(p) for p in problem.settings.refine_points],
            "total_build_time": build, "total_wall_time": wall, "total_iterations": iters}
    summary = {**sol.result.summary, "solver": {**sol.result.summary["solver"], **info}}
    return dataclasses.replace(sol, result=dataclasses.replace(sol.result, summary=summary))


def warm_start(tr, previous: Solution) -> np.ndarray:
    """An initial guess for ``tr`` from a previous solution on the same nodes (more points between them)."""
    x0 = initial_guess(tr)
    old = np.asarray(previous.x, dtype=float)
    K, n = tr.grid.n_intervals, tr.machine.n_legs
    for key in ("X", "U", "q"):
        x0[tr.slices[key]] = old[tr.slices[key]]
    # the extra points' joints: the previous plan there (inverse kinematics of its feet)
    times = tr.grid.extra_times
    if "free" in tr.slices:  # the free variables come last; the previous plan's instants are scaled
        from .freedom import scaled_times, split

        fd = tr.grid.free
        x0[tr.slices["free"]] = old[len(old) - fd.n_variables:]
        times = scaled_times(tr.grid.free, split(fd, x0[tr.slices["free"]])[0], times, previous.problem.program)
    if len(times):
        order = np.argsort(times, kind="stable")
        q = np.empty((len(times), n, 3))
        q[order] = previous.result.sample(np.minimum(times[order], previous.result.time[-1])).q
        x0[tr.slices["q_extra"]] = q.reshape(-1)
    return x0


def analyze(problem: Problem) -> Solution:
    """Evaluate the nominal program (no optimisation): the first problem of dynamics at every node."""
    t0 = time.perf_counter()
    tr = build(problem.machine, problem.settings, problem.grid)
    x0 = tr.x0
    lbg, ubg = tr.lbg.copy(), tr.ubg.copy()
    violations = _violations(tr, x0, lbg, ubg, _constraint_function(tr))
    nominal = tr.evaluate(x0)["integral"]
    wall = time.perf_counter() - t0
    ok = not [v for v in violations if v["amount"] > FEAS_TOL]
    result = make_result(problem, tr, x0, {"status": "nominal program", "success": ok, "iterations": 0,
                                            "wall_time": wall, "build_time": 0.0, "nominal_integral_J": nominal,
                                            "integral_J": nominal})
    result, dense, ok = _with_dense_check(result, problem, ok)
    status = "nominal program" + ("" if ok else " (violates constraints)")
    return Solution(problem, result, True, status, 0, wall, 0.0, physical_violations(violations, result, problem),
                    nominal, x0, dense)
