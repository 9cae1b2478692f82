"""Benchmark of parameter sweeps: parallel speed-up, solver reuse and warm starts.

Run from the repository root::

    .venv/bin/python benchmarks/sweep.py [--nodes-per-phase 2] [--points 12] [--rebuild-points 12]

It prints, for a sweep of the hexapod tripod problem over ``--points`` speeds:

1. the wall time of the sweep with 1 and with 2 local worker processes
   (default process pool, fresh sweep folders, no plots; the fastest of
   ``--repeats`` runs) and the speed-up;
2. the time per point solving every point with one reused Solver against
   building a new Solver for every point (in this process, no pool);
3. the warm-started sweep with 1 worker: time per point and mean iterations.

The machine's load average is printed too: other busy processes on the same
CPUs lower the speed-up.
"""
from __future__ import annotations

import argparse
import os
import statistics
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"


def timed_sweep(problem, speeds, out, **kw):
    from gaitopt.sweeps.engine import sweep

    t0 = time.perf_counter()
    res = sweep(problem, {"gait.speed": speeds}, out=out, progress=False, plots=False, **kw)
    wall = time.perf_counter() - t0
    if not res.complete:
        raise SystemExit(f"the sweep in {out} did not complete")
    return wall, res


def steady_rate(res) -> float:
    """Points per second once every worker has finished its first point (so after its NLP build)."""
    import json

    done = {}
    for row in res.rows:
        info = json.loads((res.directory / row["point"] / "point.json").read_text())
        done.setdefault(info["worker"], []).append((res.directory / row["point"] / "point.json").stat().st_mtime)
    start = max(min(t) for t in done.values())
    later = [t for ts in done.values() for t in ts if t > start]
    return len(later) / (max(later) - start) if later else float("nan")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--nodes-per-phase", type=int, default=2)
    ap.add_argument("--points", type=int, default=12)
    ap.add_argument("--rebuild-points", type=int, default=12, help="points solved with a new Solver each")
    ap.add_argument("--repeats", type=int, default=2, help="runs of each parallel sweep; the fastest counts")
    args = ap.parse_args(argv)
    for k in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):  # as in the sweep's workers
        os.environ.setdefault(k, "1")

    import numpy as np

    from gaitopt.optimize.problem import load_problem
    from gaitopt.optimize.solver import Solver

    problem = load_problem(PROBLEM, [f"solver.nodes_per_phase={args.nodes_per_phase}"])
    speeds = [float(f"{v:.6g}") for v in np.linspace(0.05, 0.16, args.points)]
    n = len(speeds)
    print(f"gaitopt sweep benchmark: {problem.name}, {n} speeds {speeds[0]:g}..{speeds[-1]:g} m/s, "
          f"nodes_per_phase={args.nodes_per_phase}, {os.cpu_count()} CPUs, "
          f"load average {os.getloadavg()[0]:.2f} at start")

    with tempfile.TemporaryDirectory(prefix="gaitopt-sweep-bench-") as tmp:
        tmp = Path(tmp)
        runs = {w: [timed_sweep(problem, speeds, tmp / f"w{w}-{k}", workers=w) for k in range(max(1, args.repeats))]
                for w in (1, 2)}
        (t1, r1), (t2, r2) = (min(runs[w], key=lambda run: run[0]) for w in (1, 2))
        tw, rw = timed_sweep(problem, speeds, tmp / "warm", workers=1, warm_start=True)
        r1_rate, r2_rate = steady_rate(r1), steady_rate(r2)
    print(f"\n1. parallel sweep (default process pool, wall time incl. worker start-up and NLP builds; "
          f"fastest of {max(1, args.repeats)})")
    print(f"   1 worker : {t1:7.2f} s  ({t1 / n:.2f} s/point, {r1.stats['builds']} NLP build)")
    print(f"   2 workers: {t2:7.2f} s  ({t2 / n:.2f} s/point, {r2.stats['builds']} NLP builds)")
    print(f"   speed-up of 2 workers over 1: {t1 / t2:.2f}x   (target >= 1.7x on 2 cores)")
    print(f"   after the one-off NLP builds: {1 / r1_rate:.2f} s/point with 1 worker, {1 / r2_rate:.2f} s/point "
          f"with 2: throughput speed-up {r2_rate / r1_rate:.2f}x")
    agree = max(abs(a["integral_J"] / b["integral_J"] - 1) for a, b in zip(r1.rows, r2.rows))
    print(f"   largest relative difference of integral J between the two: {agree:.1e}")

    problems = [problem.with_overrides({"gait.speed": v}) for v in speeds]
    t0 = time.perf_counter()
    solver = Solver(problems[0])
    build = time.perf_counter() - t0
    for p in problems:
        solver.solve(p)
    reuse = (time.perf_counter() - t0) / n
    m = max(1, min(args.rebuild_points, n))
    t0 = time.perf_counter()
    for p in problems[:m]:
        Solver(p).solve()
    rebuild = (time.perf_counter() - t0) / m
    print(f"\n2. solver reuse (one process, {n} points reusing one Solver, {m} points rebuilding)")
    print(f"   reuse one Solver : {reuse:6.2f} s/point  (one {build:.2f} s build, then solves only)")
    print(f"   rebuild per point: {rebuild:6.2f} s/point")
    print(f"   reuse is {rebuild / reuse:.2f}x faster per point")
    solve = (reuse * n - build) / n
    print(f"   so the bound on the 2-worker speed-up of the whole sweep, with every worker building once, is "
          f"about ({build:.2f} + {n} x {solve:.2f}) / ({build:.2f} + {n / 2:g} x {solve:.2f}) = "
          f"{(build + n * solve) / (build + n / 2 * solve):.2f}x")

    cold_it = statistics.mean(r["iterations"] for r in r1.rows)
    warm_it = statistics.mean(r["iterations"] for r in rw.rows)
    dJ = max(abs(a["integral_J"] / b["integral_J"] - 1) for a, b in zip(r1.rows, rw.rows))
    print("\n3. warm start (1 worker, each point from the nearest solved one)")
    print(f"   cold: {t1 / n:.2f} s/point, {cold_it:.1f} iterations on average")
    print(f"   warm: {tw / n:.2f} s/point, {warm_it:.1f} iterations on average "
          f"(integral J within {dJ:.1e} relative of the cold sweep)")


if __name__ == "__main__":
    main()
