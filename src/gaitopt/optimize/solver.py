"""IPOPT through ``casadi.nlpsol``: building, solving, warm starts and refinement.

:class:`Solver` assembles the NLP of a problem once (:func:`gaitopt.optimize.assemble.assemble`) and hands IPOPT
its values and sparse derivatives assembled from the units' (:mod:`gaitopt.optimize.evaluator`); the units'
functions are generated once and kept compiled on disk (:mod:`gaitopt.optimize.units`). :meth:`Solver.solve`
then solves any problem of the same structure (:meth:`Solver.compatible`: equal structural keys, IPOPT options and
:meth:`NLP.signature`), passing the numbers that differ as parameters, bounds and the initial guess: what
parameter sweeps reuse. :func:`solve` is the one-call form,
with refinement where the plan fails between its points (:func:`refine`); :func:`analyze` evaluates the
nominal program without optimising (the first problem of dynamics).
"""
from __future__ import annotations

import ctypes
import dataclasses
import os
import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..errors import GaitoptError, SolveError
from ..results.result import Result
from .assemble import NLP, assemble, initial_guess
from .evaluator import Evaluator
from .keys import HESSIANS
from .outcome import fixed_outcome, free_record, make_result
from .keys import KEYS
from .problem import Problem
from .report import FEAS_TOL, active_set, violations

if TYPE_CHECKING:  # annotations only
    from ..results.checks import DenseCheck
    from .assemble import Layout
    from .rows import RowTable

__all__ = ["Solver", "Solution", "solve", "refine", "analyze", "warm_start", "FEAS_TOL", "SUCCESS", "exact_if_gave_up", "GN_STALL", "GN_STALLED"]

#: IPOPT's return statuses of a converged solve.
SUCCESS = ("Solve_Succeeded", "Solved_To_Acceptable_Level")


class _Progress(ca.Callback):
    """IPOPT iteration callback: calls ``fn(iteration, objective, infeasibility)``; a true return value stops
    IPOPT (status ``User_Requested_Stop``)."""

    def __init__(self, nx, ng, lbg, ubg, fn):
        ca.Callback.__init__(self)
        self.nx, self.ng, self.fn = nx, ng, fn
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
        stop = self.fn(self.iteration, float(arg[names.index("f")]), inf)
        self.iteration += 1
        return [1 if stop else 0]


@dataclass
class Solution:
    """The outcome of a solve.

    Attributes
    ----------
    problem : Problem
    result : Result
        The trajectory at the final iterate (valid only if ``success``).
    success : bool
        IPOPT converged, no constraint is violated by more than FEAS_TOL, and the plan holds between its points.
    status : str
        IPOPT's return status.
    iterations : int
    wall_time : float
        Seconds in the solver (building excluded).
    build_time : float
        Seconds it took to build the solver's NLP (the same for every solve a Solver does).
    violations : list of dict
        The worst violated constraints: ``what``, ``kind``, ``node``, ``time``, ``amount``, ``unit``.
    nominal_integral : float
        The integral of J* over the nominal program.
    x : ndarray
        The final iterate (for warm starts); ``lam_g``, ``lam_x`` its multipliers.
    dense : DenseCheck or None
    planned : Problem
        The problem whose program the plan follows: ``problem`` itself, or with free footholds or phase
        durations the problem with them fixed at the solution's values (:func:`fixed_outcome`).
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
    x: np.ndarray | None = field(repr=False, default=None)
    dense: DenseCheck | None = None
    planned: Problem | None = None
    lam_g: np.ndarray | None = field(repr=False, default=None)
    lam_x: np.ndarray | None = field(repr=False, default=None)
    #: The layout of x of the NLP this solution solved (:class:`gaitopt.optimize.assemble.Layout`) and its rows
    #: (:class:`gaitopt.optimize.rows.RowTable`).
    layout: Layout | None = field(repr=False, default=None)
    rows: RowTable | None = field(repr=False, default=None)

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
        elif self.result.summary.get("dense_check", {}).get("error"):
            lines.append("dense check: could not be evaluated: " + self.result.summary["dense_check"]["error"])
        return "\n".join(lines)

    def advice(self) -> list:
        """What to try when the solve failed (:func:`gaitopt.optimize.advice.advice`)."""
        from .advice import advice

        return advice(self)

    def failure(self) -> str:
        """One line: why the solve failed (empty for a success)."""
        if self.success:
            return ""
        if self.violations:
            v = self.violations[0]
            return f"{v['what']} violated by {v['amount']:.3g} {v.get('unit', '')}".rstrip() + \
                f" at t={v['time']:.4g} s ({self.status})"
        if self.dense is not None and not self.dense.holds:
            return "the plan holds at its points but not between them: " + self.dense.violations[0].describe()
        if self.result.summary.get("dense_check", {}).get("error"):
            return "the dense check failed: " + self.result.summary["dense_check"]["error"]
        if self.dense is not None and self.status not in SUCCESS:  # feasible and holding: IPOPT's end is the miss
            return (f"IPOPT ended ({self.status}) at a plan that violates no constraint and holds between its "
                    "points, but is not shown optimal")
        return f"no feasible point ({self.status})"

    def save(self, directory, plots: bool = True, plot_options=None):
        """Write the result folder (atomically).

        An unsuccessful solve is not written as a result: what it found (the plan at its last iterate, the report,
        the plots and the dense check) goes to ``<directory>.failed/`` with ``failure.txt`` (why, and what to
        try), and :class:`SolveError` is raised naming that folder. A ``.failed`` folder is never a result of
        this problem: its ``summary.json`` says ``"success": false`` and its name says so.
        """
        from pathlib import Path

        if self.success:
            return self.result.save(directory, plots=plots, plot_options=plot_options)
        failed = Path(str(Path(directory)) + ".failed")
        tips = self.advice()
        text = "\n".join([self.report(), "", "what to try:"] + [f"  {t}" for t in tips] if tips else [self.report()])
        summary = {**self.result.summary, "failure": {"why": self.failure(), "advice": [str(t) for t in tips]}}
        where = ""
        try:
            written = dataclasses.replace(self.result, summary=summary).save(
                failed, plots=plots, plot_options=plot_options, extra={"failure.txt": text + "\n"})
            where = f"; what it found is in {written}"
        except GaitoptError as e:  # a plan that cannot be written (not finite): the report alone
            where = f"; nothing written ({e})"
        hint = f"; try {tips[0]}" if tips else ""
        raise SolveError(f"{self.problem.name}: the solve did not succeed: {self.failure()}{where}{hint}",
                         report=text)


def auto_hessian(problem: Problem, nlp: NLP) -> str:
    """What ``solver.hessian = "auto"`` takes: Gauss-Newton (an iteration several times cheaper, the same optimum
    on the statically stable shipped problems) for the formulation "analytic" without projected supports; the
    exact Hessian where supports of fewer than three feet move under projected accelerations (Gauss-Newton, even
    with the projected dynamics' curvature, converges only linearly there: the trot, 500 iterations against 29)
    and for the formulations "free" and "full" (whose curvature sits in the body equations and force bounds)."""
    projected = any(getattr(b.spec, "projected", False) for b in nlp.blocks)
    return "gauss-newton" if problem.settings.formulation == "analytic" and not projected else "exact"


#: IPOPT's options of a warm start (:class:`Solver` ``warm=True``): the given point and multipliers kept, barely
#: pushed from their bounds, and a small initial barrier.
WARM_START_OPTIONS = {"warm_start_init_point": "yes", "warm_start_bound_push": 1e-8,
                      "warm_start_slack_bound_push": 1e-8, "warm_start_mult_bound_push": 1e-8, "mu_init": 1e-4}

#: A Gauss-Newton solve that ``solver.hessian = "auto"`` chose has stalled at iteration k (at least
#: ``min_iterations``) when its iterate is feasible (IPOPT's primal infeasibility below ``infeasibility``) and its
#: objective has changed by at most ``objective`` (relative) over the last ``window`` iterations: it is in the
#: linear tail of an approximate Hessian, and the solve goes on with the exact one (:func:`exact_if_gave_up`).
GN_STALL = {"min_iterations": 300, "window": 50, "objective": 1e-6, "infeasibility": 1e-6}
#: The status of a Gauss-Newton solve stopped by the stall rule (:data:`GN_STALL`).
GN_STALLED = "Gauss_Newton_Stalled"

#: NLPs of fewer variables run IPOPT's linear algebra on one BLAS thread (:func:`blas_threads`).
ONE_BLAS_THREAD_BELOW = 5000


@lru_cache(maxsize=1)
def _openblas():
    """(library, its thread count at load) of the OpenBLAS in CasADi's wheel, which MUMPS uses; None when
    ``OPENBLAS_NUM_THREADS`` sets the count or the library is not there (another build of CasADi)."""
    if os.environ.get("OPENBLAS_NUM_THREADS"):
        return None
    try:
        lib = ctypes.CDLL(str(Path(ca.__file__).parent / "libcasadi-tp-openblas.so"))
        return lib, int(lib.openblas_get_num_threads())
    except (OSError, AttributeError):
        return None


def blas_threads(n_x: int) -> int | None:
    """The BLAS threads of IPOPT's linear solver (MUMPS) for an NLP of ``n_x`` variables, set and returned
    (None: left as ``OPENBLAS_NUM_THREADS`` or the library has them). One below :data:`ONE_BLAS_THREAD_BELOW`
    variables, where a second thread costs CPU and saves no wall time (the tripod at 20 nodes per phase,
    2,892 variables: 3.6 against 5.0 CPU s, 3.7 against 4.6 s of wall; hexapod_step, 3,468: 33.7 against 44.7
    CPU s); the library's own count above (hexapod_sequence, 7,356: 56.7 s of wall with two threads, 73.6 with
    one, for 105 against 72 CPU s)."""
    lib = _openblas()
    if lib is None:
        return None
    n = 1 if n_x < ONE_BLAS_THREAD_BELOW else lib[1]
    lib[0].openblas_set_num_threads(n)
    return n


#: glibc's malloc settings of :func:`keep_freed_memory` [bytes]: blocks below the first come from the heap, not
#: from fresh mappings, and the heap is returned to the system only when more than the second lies free at its top.
HEAP_MMAP_THRESHOLD, HEAP_TRIM_THRESHOLD = 256 << 20, 1 << 30


@lru_cache(maxsize=1)
def keep_freed_memory() -> bool:
    """Keep the memory a solve frees in the process's heap for its next iteration (glibc's ``mallopt``), once per
    process; whether it was set.

    By default glibc gives large freed blocks back to the system and maps them again on the next allocation:
    on the tripod at 20 nodes per phase with compiled units, 170,000 page faults per solve against 1,400 and
    6-10 % of its CPU (``benchmarks/solve.py --only malloc``). The process keeps its peak heap instead
    (up to :data:`HEAP_TRIM_THRESHOLD` free). Left alone where ``GAITOPT_MALLOC=system``, where glibc's own
    ``GLIBC_TUNABLES`` or ``MALLOC_*_`` variables are set, and off glibc."""
    if os.environ.get("GAITOPT_MALLOC") == "system" or os.environ.get("GLIBC_TUNABLES") or any(
            k.startswith("MALLOC_") and k.endswith("_") for k in os.environ):
        return False
    try:
        mallopt = ctypes.CDLL("libc.so.6").mallopt
    except (OSError, AttributeError):
        return False
    M_TRIM_THRESHOLD, M_MMAP_THRESHOLD = -1, -3  # glibc's malloc.h
    return bool(mallopt(M_MMAP_THRESHOLD, HEAP_MMAP_THRESHOLD)) and bool(mallopt(M_TRIM_THRESHOLD, HEAP_TRIM_THRESHOLD))


def _ipopt_options(opts: dict) -> dict:
    tol = float(opts.get("tol", 1e-6))
    return {"print_level": int(opts.get("print_level", 0)), "max_iter": int(opts.get("max_iter", 500)),
            "tol": tol, "sb": "yes",
            # a tighter tol is not cut short at the acceptable level (a linearly converging Hessian
            # approximation stalls there for acceptable_iter iterations)
            "acceptable_tol": min(1e-6, tol), "acceptable_iter": 10}


class Solver:
    """The NLP of one problem structure and its IPOPT instance, built once.

    Parameters
    ----------
    problem : Problem
    progress : callable, optional
        ``progress(iteration, objective, infeasibility)`` after every IPOPT iteration.
    reuse : bool
        Accepted for compatibility (the NLP is always reusable).
    warm : bool
        Start IPOPT from the given multipliers too (its warm start: a refinement round near the previous optimum).
    """

    def __init__(self, problem: Problem, progress=None, reuse: bool = False, warm: bool = False):
        t0 = time.perf_counter()
        self.problem = problem
        self.key = problem.structure_key()
        opts = problem.solver_options
        self.hessian = str(opts.get("hessian", "auto"))
        if self.hessian not in HESSIANS:
            raise GaitoptError(f"solver.hessian must be one of {', '.join(HESSIANS)}, got {self.hessian!r}",
                               key="solver.hessian")
        if self.hessian == "gauss-newton" and problem.settings.formulation != "analytic":  # refused by the file too
            raise GaitoptError('solver.hessian "gauss-newton" needs solver.formulation "analytic"',
                               key="solver.hessian")
        self.nlp = assemble(problem.machine, problem.settings, problem.grid)
        self.hessian_option = self.hessian  # as the problem says it; "auto" resolved for this NLP
        if self.hessian == "auto":
            self.hessian = auto_hessian(problem, self.nlp)
        self.signature = self.nlp.signature()
        notify = getattr(progress, "say", None)
        self.evaluator = Evaluator(self.nlp, self.hessian, notify)
        cb = self.evaluator.callbacks()
        ipopt = _ipopt_options(opts)
        if warm:  # near the previous optimum: keep its point and multipliers, start with a small barrier
            ipopt.update(WARM_START_OPTIONS)
        #: The IPOPT options this solver was built with (before the Hessian approximation is added).
        self.ipopt_options = dict(ipopt)
        nlp_opts = {"ipopt": ipopt, "print_time": False, "no_nlp_grad": True, "calc_lam_p": False,
                    "grad_f": cb["grad_f"], "jac_g": cb["jac_g"]}
        if "hess_lag" in cb:
            nlp_opts["hess_lag"] = cb["hess_lag"]
        else:
            ipopt["hessian_approximation"] = "limited-memory"
        self._progress_fn = progress
        self._stall: list | None = None  # the objectives of a solve watched for a stall (GN_STALL)
        self._stalled = False
        self._cb = _Progress(self.nlp.n_x, self.nlp.n_g, self.nlp.lbg, self.nlp.ubg, self._on_iteration)
        nlp_opts["iteration_callback"] = self._cb
        self._callbacks = cb  # the callbacks live as long as the solver that calls them
        self._assembled: tuple | None = None  # (problem, NLP): the last problem assembled on this solver's structure
        self.nlpsol = ca.nlpsol("gait", "ipopt", cb["nlp"], nlp_opts)
        self.build_time = time.perf_counter() - t0
        self.warm = bool(warm)
        self._warm_solver: Solver | None = None
        self.units = {id(p.unit): p.unit for p in self.evaluator.parts}
        if notify is not None:
            notify(self.compile_summary())

    @property
    def tr(self) -> NLP:
        return self.nlp

    def compile_events(self) -> list:
        """``(unit, function, what)`` of this solver's units: loaded from the cache, compiled, compiling in
        the background, notices."""
        return [(u.describe(), fn, what) for u in self.units.values() for fn, what in u.events]

    def compile_summary(self) -> str:
        """One line: how this solver's units run (compiled from the cache, compiled now, interpreted while they
        compile in the background for the next run), and any notice about the cache."""
        used = [(u, fn) for u in self.units.values() for fn in u.compiled]
        n = len(used)
        compiled = sum(1 for u, fn in used if u.compiled[fn])
        events = [what for _, _, what in self.compile_events()]
        queued = sum(1 for w in events if w == "compiling in the background")
        large = sum(1 for w in events if w.endswith("too large to compile)"))
        waited = [float(w.split()[2]) for w in events if w.startswith("compiled in")]
        parts = [f"NLP of {self.nlp.n_x} variables and {self.nlp.n_g} constraints from {len(self.units)} units, "
                 f"built in {self.build_time:.1f} s"]
        if compiled:
            parts.append(f"{compiled} of {n} functions compiled" + (f" ({len(waited)} now, {sum(waited):.0f} s)"
                                                                    if waited else " (from the cache)"))
        if large:
            parts.append(f"{large} too large to compile, interpreted")
        if queued:
            parts.append(f"{n - compiled - large} interpreted this run, {queued} compiling in the background for "
                         "the next")
        elif compiled + large < n:
            why = "no C compiler" if any(w == "no compiler" for w in events) else "GAITOPT_COMPILE=off"
            parts.append(f"{n - compiled - large} interpreted ({why})")
        notices = [w[len("notice: "):] for w in events if w.startswith("notice: ")]
        return "; ".join(parts + notices)

    def _on_iteration(self, it, f, inf) -> bool:
        if self._progress_fn is not None:
            self._progress_fn(it, f, inf)
        if self._stall is None:
            return False
        self._stall.append(f)
        rule, k = GN_STALL, len(self._stall) - 1
        window = int(rule["window"])
        if k < max(int(rule["min_iterations"]), window) or inf > rule["infeasibility"]:
            return False
        self._stalled = abs(f - self._stall[k - window]) <= rule["objective"] * abs(f)
        return self._stalled

    @property
    def auto_gauss_newton(self) -> bool:
        """Whether ``solver.hessian = "auto"`` chose the Gauss-Newton Hessian: a solve that gives up or stalls
        goes on with the exact one (:func:`exact_if_gave_up`)."""
        return self.hessian_option == "auto" and self.hessian == "gauss-newton"

    def warm_solver(self) -> "Solver":
        """This NLP with IPOPT's warm start (the given multipliers kept, a small initial barrier), built once: for
        a problem near one solved on this structure (a sweep's next point), :meth:`solve` with ``lam``."""
        if self.warm:
            return self
        if self._warm_solver is None:
            self._warm_solver = Solver(self.problem, progress=self._progress_fn, warm=True)
        return self._warm_solver

    def compatible(self, problem: Problem) -> bool:
        """Whether this solver can solve ``problem``: only the numbers of its NLP differ.

        Compares, in order: the structure keys (:meth:`Problem.structure_key`), the IPOPT options and the
        Hessian (baked into the IPOPT instance), and the signatures of the assembled NLPs
        (:meth:`gaitopt.optimize.assemble.NLP.signature`). The last two do not rely on the keys' structural
        flags: a key wrongly marked non-structural makes a solver incompatible, not a wrong answer.

        Parameters
        ----------
        problem : Problem

        Returns
        -------
        bool
        """
        if problem is self.problem:
            return True
        if problem.structure_key() != self.key:
            return False
        opts = problem.solver_options
        if _ipopt_options(opts) != _ipopt_options(self.problem.solver_options) or str(opts.get("hessian", "auto")) != self.hessian_option:
            return False
        return self._nlp_of(problem).signature() == self.signature

    def _nlp_of(self, problem: Problem) -> NLP:
        if problem is self.problem:
            return self.nlp
        if self._assembled is not None and self._assembled[0] is problem:
            return self._assembled[1]
        try:
            nlp = assemble(problem.machine, problem.settings, problem.grid, like=self.nlp)
        except KeyError:  # a stance set this solver's NLP does not have
            nlp = assemble(problem.machine, problem.settings, problem.grid)
        else:
            nlp._evaluator = self.evaluator
        self._assembled = (problem, nlp)
        return nlp

    def solve(self, problem: Problem | None = None, x0=None, progress=None, lam=None, stall: bool = False) -> Solution:
        """Solve ``problem`` (default: the one built for); ``x0`` warm-starts from a previous iterate, ``lam`` =
        ``(lam_g, lam_x)`` from its multipliers. ``stall``: a Gauss-Newton solve that ``solver.hessian = "auto"``
        chose stops where it stalls (:data:`GN_STALL`, status :data:`GN_STALLED`), for the caller to go on with
        the exact Hessian (:func:`exact_if_gave_up`)."""
        problem = problem or self.problem
        if not self.compatible(problem):
            raise GaitoptError(f"problem {problem.name} does not share this solver's NLP structure and IPOPT "
                               "options (Solver.compatible)")
        nlp = self._nlp_of(problem)
        x_nominal = nlp.nominal()
        nominal = nlp.integral(x_nominal)
        if not (np.isfinite(nominal) and nominal > 0):
            raise SolveError(f"{problem.name}: the nominal program's integral of J* is {nominal!r}; it must be "
                             "finite and > 0 to scale the objective (check the weights and the program)")
        p = nlp.parameters(nominal)  # objective J / J_ref: scale-free, so IPOPT's tolerance is relative
        x0 = x_nominal if x0 is None else np.asarray(x0, dtype=float)
        if progress is not None:
            self._progress_fn = progress
        self._cb.iteration = 0
        self._cb.lbg, self._cb.ubg = nlp.lbg, nlp.ubg
        self._stall, self._stalled = ([] if stall and self.auto_gauss_newton else None), False
        args = dict(x0=x0, p=p, lbx=nlp.lbx, ubx=nlp.ubx, lbg=nlp.lbg, ubg=nlp.ubg)
        ipopt_warm = lam is not None
        if ipopt_warm:
            args.update(lam_g0=lam[0], lam_x0=lam[1])
        t0 = time.perf_counter()
        lam_g = lam_x = None
        blas_threads(self.nlp.n_x)
        keep_freed_memory()
        try:
            out = self.nlpsol(**args)
            stats = self.nlpsol.stats()
            status, iters = stats.get("return_status", "unknown"), int(stats.get("iter_count", -1))
            if self._stalled and status == "User_Requested_Stop":
                status = GN_STALLED
            x = np.asarray(out["x"]).reshape(-1)
            lam_g, lam_x = np.asarray(out["lam_g"]).reshape(-1), np.asarray(out["lam_x"]).reshape(-1)
        except RuntimeError as e:  # an evaluation error inside IPOPT (NaN, ...)
            status, iters, x = f"solver error: {str(e).splitlines()[-1]}", -1, np.asarray(x0, dtype=float)
        wall = time.perf_counter() - t0
        return self._outcome(problem, nlp, x, status, iters, wall, nominal, x_nominal, lam_g, lam_x)

    def _outcome(self, problem, nlp, x, status, iters, wall, nominal, x_nominal, lam_g, lam_x) -> Solution:
        finite = bool(np.all(np.isfinite(x)))
        viol: list = violations(nlp, x, nlp.lbg, nlp.ubg) if finite else \
            [{"what": "the iterate is not finite (NaN)", "kind": "variable", "node": 0, "time": 0.0, "point": -1,
              "amount": float("nan"), "unit": ""}]
        success = bool(finite and status in SUCCESS and not [v for v in viol if v["amount"] > FEAS_TOL])
        xr = x if finite else x_nominal
        status_rec = {"status": status, "success": success, "iterations": iters, "wall_time": wall,
                      "build_time": self.build_time, "nominal_integral_J": nominal, "integral_J": nlp.integral(xr),
                      "hessian": self.hessian}
        planned, nlp_r, x_r = problem, nlp, xr
        if nlp.free is not None:  # free footholds or durations: the plan is that of the program they make
            planned, nlp_r, x_r, residual = fixed_outcome(problem, nlp, xr)
        result = make_result(planned, nlp_r, x_r, status_rec)
        if nlp.free is not None:
            result = _with_summary(result, free=free_record(problem, nlp, xr, residual))
        result, dense, success = check_between_nodes(result, planned, success)
        if dense is not None and nlp.free is not None and dense.refine:  # refinement points on the nominal grid
            dense = _nominal_refine(dense, nlp, xr)
        if finite:
            result = _with_summary(result, active_set=active_set(nlp, x, nlp.lbg, nlp.ubg))
        return Solution(problem, result, success, status, iters, wall, self.build_time, viol, nominal, x, dense, planned,
                        lam_g, lam_x, nlp.layout, nlp.rows)


def check_between_nodes(result: Result, problem: Problem, success: bool):
    """``(result, check, success)``: the plan checked between its nodes (:func:`gaitopt.results.checks.dense_check`,
    in ``summary["dense_check"]``) and its headline figures (:func:`gaitopt.results.figures.figures`, in
    ``summary["headline"]``), both from one evaluation of the plan at every instant; a plan that does not hold
    between its nodes is not a success."""
    from ..results.checks import dense_check
    from ..results.figures import figures
    from ..results.sampling import dense

    opts = problem.solver_options
    n = int(opts.get("dense_samples", KEYS["solver.dense_samples"].default))
    try:
        d = dense(result, n, strict=False)  # a foot out of reach between the points: a bound passed ("foot reach")
        check = dense_check(result, n, float(opts.get("dense_tol", KEYS["solver.dense_tol"].default)), dense_result=d)
        head = figures(result, n, dense=d).to_dict()
    except GaitoptError as e:
        summary = {**result.with_headline().summary, "dense_check": {"holds": False, "error": str(e)}}
        solver = {**summary["solver"], "success": False}
        return dataclasses.replace(result, summary={**summary, "solver": solver}), None, False
    ok = bool(success and check.holds)
    summary = {**result.summary, "headline": head, "dense_check": check.to_dict(),
               "solver": {**result.summary["solver"], "success": ok}}
    return dataclasses.replace(result, summary=summary), check, ok


def _with_summary(result: Result, **items) -> Result:
    return dataclasses.replace(result, summary={**result.summary, **items})


def _nominal_refine(dense, nlp, x):
    """``dense`` with its refinement points ``(interval, offset)`` taken back from the fixed program's scaled
    intervals to the free NLP's nominal ones."""
    fd = nlp.free
    if not fd.n_lambda:
        return dense
    lam = nlp.free_values(x)[:fd.n_lambda]
    scale = lam[fd.interval_phase]
    return dataclasses.replace(dense, refine=tuple((k, s / scale[k]) for k, s in dense.refine))


def solve(problem: Problem, progress=None, x0=None, refinements: int | None = None) -> Solution:
    """Build and solve ``problem`` with IPOPT (see :class:`Solver`), refining where the plan fails between nodes
    (see :func:`refine`)."""
    solver = Solver(problem, progress=progress)
    return refine(exact_if_gave_up(solver, solver.solve(x0=x0, stall=True), progress), progress, refinements)


#: IPOPT's statuses after which a Gauss-Newton solve that ``solver.hessian = "auto"`` chose goes on with the exact
#: Hessian (Gauss-Newton converges linearly where the constraints' curvature it leaves out matters: the paper's
#: Cartesian machine ran out of its 500 iterations).
GN_GAVE_UP = ("Maximum_Iterations_Exceeded", "Restoration_Failed", "Search_Direction_Becomes_Too_Small",
              "Error_In_Step_Computation", "Maximum_CpuTime_Exceeded", GN_STALLED)


def _warm_solve(problem: Problem, previous: Solution, progress=None) -> tuple:
    """``(solver, solution)``: ``problem`` solved from a previous solution's point and multipliers (IPOPT's warm
    start), on a solver built for it."""
    solver = Solver(problem, progress=progress, warm=True)
    return solver, solver.solve(x0=warm_start(solver.nlp, previous), lam=_multipliers(solver.nlp, previous),
                                stall=True)


def exact_if_gave_up(solver: Solver, sol: Solution, progress=None) -> Solution:
    """``sol``, or where it is a Gauss-Newton solve that ``solver.hessian = "auto"`` chose and that gave up
    (:data:`GN_GAVE_UP`: its iteration limit, a failed restoration, a stall), its continuation with the exact
    Hessian."""
    if solver.auto_gauss_newton and sol.status in GN_GAVE_UP:
        return _continue_exact(sol, progress)
    return sol


def _continue_exact(sol: Solution, progress=None) -> Solution:
    """The solve continued from ``sol``'s iterate (its multipliers too) with the exact Hessian; its times and
    iterations include the Gauss-Newton solve's (``summary["solver"]["gauss_newton_iterations"]``)."""
    _stage(progress, f"Gauss-Newton stopped ({sol.status} after {sol.iterations} iterations): going on with the "
           "exact Hessian")
    problem = dataclasses.replace(sol.problem, solver_options={**sol.problem.solver_options, "hessian": "exact"})
    _, out = _warm_solve(problem, sol, progress)
    summary = {**out.result.summary, "solver": {**out.result.summary["solver"],
                                                "gauss_newton_iterations": int(sol.iterations)}}
    return dataclasses.replace(out, build_time=out.build_time + sol.build_time, wall_time=out.wall_time + sol.wall_time,
                               iterations=out.iterations + sol.iterations,
                               result=dataclasses.replace(out.result, summary=summary))


#: How far past its measured excess a bound is backed off at the points, when a dense check finds it passed.
BACKOFF_SAFETY = 1.5


def backoff(problem: Problem, dense) -> tuple:
    """The settings' back-off (:meth:`Settings.at_points`) grown by the excess of every bound ``dense`` (a
    :class:`~gaitopt.results.checks.DenseCheck`) finds passed between the points: each bound tightened at the
    points by ``BACKOFF_SAFETY`` times what the plan misses it by between them (in the bound's own terms)."""
    b = dict(problem.settings.backoff)
    m = problem.machine
    lo_h, hi_h = problem.settings.height_bounds
    for item in dense.violations:
        e = BACKOFF_SAFETY * max(float(item.excess), 0.0)
        if not np.isfinite(e):
            continue
        if item.name == "friction":
            b["friction"] = b.get("friction", 0.0) + e
        elif item.name == "normal force":
            b["normal force"] = b.get("normal force", 0.0) + e
        elif item.name == "joint position":
            j, i = next((a, c) for a, leg in enumerate(m.legs) for c, jt in enumerate(leg.joints) if jt.name == item.where)
            span = m.legs[j].joints[i].upper - m.legs[j].joints[i].lower
            b["joint position"] = b.get("joint position", 0.0) + e / span
        elif item.name in ("joint velocity", "effort"):
            b["joint rate"] = b.get("joint rate", 0.0) + e / float(item.bound)
        elif item.name == "body height":
            side = "body height high" if abs(item.bound - hi_h) <= abs(item.bound - lo_h) else "body height low"
            b[side] = b.get(side, 0.0) + e
        elif item.name == "body tilt":
            b["body tilt"] = b.get("body tilt", 0.0) + e
        elif item.name == "leg conditioning":
            b["leg conditioning"] = b.get("leg conditioning", 0.0) + e
        elif item.name == "motion condition":
            b["motion condition"] = 0.5 * b.get("motion condition", 1.0)
    return tuple(sorted(b.items()))


def _stage(progress, text):
    say = getattr(progress, "say", None)
    if say is not None:
        say(text)


def refine(sol: Solution, progress=None, refinements: int | None = None) -> Solution:
    """Solve again where a converged plan passes a bound between the points the NLP evaluated.

    When IPOPT converged but the dense check finds a bound passed, every round (up to ``refinements``, default
    ``solver.refinements`` of the problem)

    - adds the instants of the worst excess (one per failed check and interval) as evaluation points
      (``settings.refine_points``),
    - backs off every failed bound at the points by 1.5 times what the plan misses it by between them
      (:func:`backoff`), and
    - solves again from the previous solution, its multipliers too (IPOPT's warm start, the rows matched by
      their records).

    If the plan still fails after the last round, one more round also raises ``solver.sub_instants`` by one
    (the bounds imposed at more instants of every interval) before giving up. A round's Gauss-Newton solve that
    gives up goes on with the exact Hessian, as a first solve does (:func:`solve`). A round whose solve does not
    converge (backed off too far: e.g. IPOPT's restoration fails) is solved again from the same plan with the
    sub-instants raised instead of the bounds backed off further. Each round assembles a new NLP from the same
    units (nothing is compiled again).

    Returns
    -------
    Solution
        The last solve's; ``result.summary["solver"]`` records the refinement rounds, the added points, the
        back-off, the sub-instants and the total build and solve times.
    """
    problem = sol.problem
    n_ref = int(problem.solver_options.get("refinements", 3) if refinements is None else refinements)
    build, wall, iters, rounds = sol.build_time, sol.wall_time, sol.iterations, 0

    def failing(s):
        return (not s.success and s.dense is not None and not s.dense.holds and not s.violations
                and s.status in SUCCESS)

    def round_from(previous, settings):  # a round's Gauss-Newton solve that gives up goes on exact, as in solve()
        return exact_if_gave_up(*_warm_solve(dataclasses.replace(problem, settings=settings), previous, progress),
                                 progress)

    while rounds < n_ref + (1 if n_ref else 0) and failing(sol):
        escalate = rounds == n_ref  # the last chance: more instants in every interval
        dense = sol.dense
        assert dense is not None  # failing(sol)
        pts = tuple(sorted(set(problem.settings.refine_points) | set(dense.refine)))
        settings = dataclasses.replace(problem.settings, refine_points=pts, backoff=backoff(problem, dense))
        if escalate:
            settings = dataclasses.replace(settings, sub_instants=int(settings.sub_instants) + 1)
        bad = dense.violations[0]
        _stage(progress, f"round {rounds + 2} of at most {n_ref + 2}: the plan passes {len(dense.violations)} "
               f"bound(s) between its points ({bad.name} by {bad.excess:.3g} {bad.unit} at t={bad.time:.4g} s); "
               f"{len(pts)} points added, bounds backed off" + (", sub-instants raised" if escalate else ""))
        new = round_from(sol, settings)
        build, wall, iters = build + new.build_time, wall + new.wall_time, iters + new.iterations
        if new.status not in SUCCESS and not escalate:  # backed off too far: more instants instead
            _stage(progress, f"round {rounds + 2} ended {new.status}: again from the same plan with the "
                   f"sub-instants raised to {settings.sub_instants + 1} instead of the bounds backed off further")
            settings = dataclasses.replace(problem.settings, refine_points=pts,
                                           sub_instants=int(problem.settings.sub_instants) + 1)
            new = round_from(sol, settings)
            build, wall, iters = build + new.build_time, wall + new.wall_time, iters + new.iterations
        problem, sol, rounds = dataclasses.replace(problem, settings=settings), new, rounds + 1
    info = {"refinements": rounds, "refine_points": [list(p) for p in problem.settings.refine_points],
            "backoff": {k: float(v) for k, v in problem.settings.backoff},
            "sub_instants": int(problem.settings.sub_instants),
            "total_build_time": build, "total_wall_time": wall, "total_iterations": iters}
    summary = {**sol.result.summary, "solver": {**sol.result.summary["solver"], **info}}
    return dataclasses.replace(sol, result=dataclasses.replace(sol.result, summary=summary))


def _row_key(rows, i) -> tuple:
    return (rows.kind[i], rows.leg[i], rows.joint[i], rows.axis[i], int(rows.node[i]), round(float(rows.time[i]), 9),
            bool(rows.between[i]))


def _multipliers(nlp: NLP, previous: Solution):
    """``(lam_g, lam_x)`` for ``nlp`` from a previous solution's multipliers: each row's of the row with the same
    record (kind, leg, joint, axis, node, instant), the variables' by their layout (X, U, the nodes' joints); zero
    for what the previous NLP did not have. None without previous multipliers."""
    if previous.lam_g is None or previous.lam_x is None or previous.rows is None or previous.layout is None:
        return None
    old = {_row_key(previous.rows, i): float(previous.lam_g[i]) for i in range(len(previous.rows))}
    lam_g = np.array([old.get(_row_key(nlp.rows, i), 0.0) for i in range(nlp.n_g)])
    lam_x = np.zeros(nlp.n_x)
    K = nlp.grid.n_intervals
    for key in ("X", "U"):
        lam_x[nlp.layout.groups[key]] = previous.lam_x[previous.layout.groups[key]]
    lam_x[nlp.layout.groups["q"][:K]] = previous.lam_x[previous.layout.groups["q"][:K]]
    return lam_g, lam_x


def warm_start(nlp: NLP, previous: Solution) -> np.ndarray:
    """An initial guess for ``nlp`` from a previous solution on the same nodes (more points between them): its
    body states, controls, nodes' joints and free variables, and the previous plan at the new points."""
    from .freedom import scaled_times

    x0 = initial_guess(nlp)
    old = np.asarray(previous.x, dtype=float)
    prev = previous.problem
    old_layout = previous.layout if previous.layout is not None else \
        assemble(prev.machine, prev.settings, prev.grid).layout
    K, n = nlp.grid.n_intervals, nlp.machine.n_legs
    for key in ("X", "U"):
        x0[nlp.layout.groups[key]] = old[old_layout.groups[key]]
    x0[nlp.layout.groups["q"][:K]] = old[old_layout.groups["q"][:K]]
    times = nlp.grid.extra_times
    if nlp.free is not None:  # the previous plan's instants are scaled by its phase durations
        x0[nlp.layout.groups["free"]] = old[old_layout.groups["free"]]
        fd = nlp.free
        lam = x0[nlp.layout.groups["free"]][:fd.n_lambda] if fd.n_lambda else None
        times = scaled_times(fd, lam, times, prev.program)
    if len(times):
        order = np.argsort(times, kind="stable")
        q = np.empty((len(times), n, 3))
        from ..results.sampling import joints_at  # the IK's nearest where the previous plan misses a foot

        q[order] = joints_at(previous.result, np.minimum(times[order], previous.result.time[-1]))
        x0[nlp.layout.groups["q"][K:]] = q.reshape(len(times), -1)
    return x0


def analyze(problem: Problem) -> Solution:
    """Evaluate the nominal program (no optimisation): the first problem of dynamics at every node."""
    t0 = time.perf_counter()
    nlp = assemble(problem.machine, problem.settings, problem.grid)
    x0 = nlp.nominal()
    viol = violations(nlp, x0, nlp.lbg, nlp.ubg)
    nominal = nlp.integral(x0)
    wall = time.perf_counter() - t0
    ok = not [v for v in viol if v["amount"] > FEAS_TOL]
    result = make_result(problem, nlp, x0, {"status": "nominal program", "success": ok, "iterations": 0,
                                             "wall_time": wall, "build_time": 0.0, "nominal_integral_J": nominal,
                                             "integral_J": nominal})
    result, dense, ok = check_between_nodes(result, problem, ok)
    status = "nominal program" + ("" if ok else " (violates constraints)")
    return Solution(problem, result, True, status, 0, wall, 0.0, viol, nominal, x0, dense, layout=nlp.layout,
                    rows=nlp.rows)
