"""Benchmark of the gait optimiser (a script, not a test): ``python benchmarks/solve.py``.

Prints, in one run, for problems/hexapod_tripod.toml:

1. wall time, IPOPT iterations and time per iteration of the three
   formulations ("analytic", "free", "full") at the default resolution, with
   the optimum each reaches (they agree where no bound is active);
2. solve time against node count (20, 40, 80, 160 nodes) with the fitted
   scaling exponent of time ~ nodes^p;
3. the Hessian options side by side (``solver.hessian`` = exact, gauss-newton,
   limited-memory) at 10, 20 and 40 nodes: build, iterations, solve time, time
   per iteration, the Hessian's share of the solve time (IPOPT's
   ``t_wall_nlp_hess_l``), the size of the Hessian function and the optimum;
4. the same for every shipped problem (problems/*.toml) at its default
   resolution (``--only problems``).

Build times (the NLP's assembly and its units' derivatives) are reported apart.
Use ``--quick`` to stop the scaling study at 80 nodes, ``--only hessian`` (or
``formulations``, ``scaling``, ``problems``) to run one section.
"""
from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

from gaitopt.optimize.problem import load_problem  # noqa: E402
from gaitopt.optimize.solver import Solver  # noqa: E402

PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"


def run(overrides, repeats=1, file=PROBLEM):
    problem = load_problem(file, overrides)
    solver = Solver(problem)
    best = None
    for _ in range(repeats):
        t = time.perf_counter()
        sol = solver.solve()
        wall = time.perf_counter() - t
        best = wall if best is None else min(best, wall)
    return problem, solver, sol, best


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true")
    ap.add_argument("--repeats", type=int, default=2)
    ap.add_argument("--only", choices=("formulations", "scaling", "hessian", "problems"))
    args = ap.parse_args(argv)
    if args.only in (None, "formulations"):
        formulations(args)
    if args.only in (None, "scaling"):
        scaling(args)
    if args.only in (None, "hessian"):
        hessians(args)
    if args.only in (None, "problems"):
        hessians_per_problem(args)


def formulations(args):
    print("formulations, problems/hexapod_tripod.toml at its default resolution")
    print(f"{'formulation':<10} {'nodes':>5} {'status':<18} {'iter':>5} {'solve s':>8} {'ms/iter':>8} "
          f"{'build s':>8} {'integral J*':>12}")
    rows = {}
    for form in ("analytic", "free", "full"):
        problem, solver, sol, wall = run([f"solver.formulation={form}"], args.repeats)
        K = problem.grid.n_intervals
        rows[form] = (wall, sol)
        print(f"{form:<10} {K:>5} {sol.status:<18} {sol.iterations:>5} {wall:>8.3f} "
              f"{1e3 * wall / max(sol.iterations, 1):>8.1f} {solver.build_time:>8.2f} {sol.integral:>12.8f}")
    a, f = rows["analytic"], rows["full"]
    print(f"full / analytic solve time: {f[0] / a[0]:.2f}x;  |integral difference| "
          f"{abs(f[1].integral - a[1].integral) / a[1].integral:.2e} relative")
    print(f"free / analytic solve time: {rows['free'][0] / a[0]:.2f}x")


def scaling(args):
    print("\nscaling with node count (analytic)")
    print(f"{'nodes':>5} {'nodes/phase':>11} {'iter':>5} {'solve s':>8} {'ms/iter':>8} {'build s':>8}")
    counts = (20, 40, 80) if args.quick else (20, 40, 80, 160)
    ns, ts, tis = [], [], []
    for n in counts:
        npp = n // 2  # the tripod has two phases per cycle
        problem, solver, sol, wall = run([f"solver.nodes_per_phase={npp}"], 1)
        ns.append(n)
        ts.append(wall)
        tis.append(wall / max(sol.iterations, 1))
        print(f"{n:>5} {npp:>11} {sol.iterations:>5} {wall:>8.3f} {1e3 * tis[-1]:>8.1f} {solver.build_time:>8.2f}"
              f"  {sol.status}")
    p = np.polyfit(np.log(ns), np.log(ts), 1)[0]
    pi = np.polyfit(np.log(ns), np.log(tis), 1)[0]
    print(f"fitted exponent: solve time ~ nodes^{p:.2f}; time per iteration ~ nodes^{pi:.2f}")


HEADER = (f"{'nodes':>5} {'hessian':<15} {'build s':>8} {'iter':>5} {'ipopt s':>8} {'ms/iter':>8} {'hess %':>7} "
          f"{'hess ops':>10} {'integral J*':>12} {'vs exact':>9}  status")


def hessians(args):
    """Exact, Gauss-Newton and limited-memory Hessians side by side, one solver of each per resolution."""
    print("\nHessian options side by side (analytic), problems/hexapod_tripod.toml")
    print(HEADER)
    for npp in (5, 10, 20):
        hessian_rows([f"solver.nodes_per_phase={npp}"])


def hessians_per_problem(args):
    """The Hessian options on every shipped problem at its default resolution."""
    for file in sorted((ROOT / "problems").glob("*.toml")):
        print(f"\nHessian options side by side, problems/{file.name}")
        print(HEADER)
        hessian_rows([], file)


def hessian_rows(overrides, file=PROBLEM):
    """One row per Hessian option (exact first: the others' optimum is compared with its)."""
    exact = None
    for h in ("exact", "gauss-newton", "limited-memory"):
        problem, solver, sol, wall = run(overrides + [f"solver.hessian={h}"], 1, file)
        st = solver.nlpsol.stats()
        share = st.get("t_wall_nlp_hess_l", 0.0) / sol.wall_time if sol.wall_time > 0 else float("nan")
        ops = solver.nlpsol.get_function("nlp_hess_l").n_instructions() if h != "limited-memory" else 0
        exact = sol.integral if exact is None else exact
        dev = abs(sol.integral - exact) / exact
        ipopt = sol.wall_time  # in IPOPT only (the result's post-processing left out)
        print(f"{problem.grid.n_intervals:>5} {h:<15} {solver.build_time:>8.2f} {sol.iterations:>5} {ipopt:>8.3f} "
              f"{1e3 * ipopt / max(sol.iterations, 1):>8.1f} {100 * share:>6.0f}% {ops:>10} {sol.integral:>12.8f} "
              f"{dev:>9.1e}  {sol.status}", flush=True)


if __name__ == "__main__":
    main()
