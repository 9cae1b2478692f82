"""Benchmark of the gait optimiser's solves (a script, not a test): ``python benchmarks/solve.py``.

Variants run side by side in one process, on the same problem and grid, each from a cold start of its own
(its units built or loaded, then one solve), and a second solve of the same solver (what a sweep pays per
point). CPU seconds (``time.process_time``) and wall seconds:

- ``legacy``: the transcription of gaitopt before the NLP was assembled from units (commit ``LEGACY``: one MX
  graph through ``map``, CasADi's exact Hessian of it; the default then), imported from git history as the
  package ``gaitopt_legacy``;
- ``exact/vm``, ``gn/vm``: the units interpreted (CasADi's virtual machine), exact and Gauss-Newton Hessians;
- ``exact/c``, ``gn/c``: the units compiled (``GAITOPT_COMPILE=wait``, -O1), timed with a warm cache; the
  first build with compilation is reported apart (``--cold``, it takes minutes).

Per point-iteration = solve CPU / (iterations x evaluation points). Ratios are against ``legacy``.

Sections (``--only``): ``points`` (the tripod at 5, 10 and 20 nodes per phase: 22, 42, 82 points),
``problems`` (every shipped problem at its resolution, exact against Gauss-Newton, compiled), ``memory``
(peak resident memory of each variant at 82 points, each in its own process), ``mainjob`` (the main job's
first run on an empty cache and its second run, ``gaitopt solve problems/hexapod_tripod.toml``), ``sweep`` (a
10-point sweep of the tripod's speed with one worker: the legacy engine against today's, compiled units),
``malloc`` (glibc's malloc giving freed memory back against the heap kept, each run in a process of its own).
``--write`` puts the tables in docs/benchmarks.md (between its markers).
"""
from __future__ import annotations

import argparse
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"
#: The last commit whose optimiser was one MX transcription (``solver.expand``, ``solver.hessian`` exact).
LEGACY = "57cad61"


def legacy_package() -> str:
    """Extract the legacy optimiser from git history into a cache folder; the folder to put on sys.path."""
    dest = Path(tempfile.gettempdir()) / f"gaitopt-legacy-{LEGACY}"
    if not (dest / "gaitopt_legacy" / "__init__.py").exists():
        tmp = Path(tempfile.mkdtemp())
        arch = subprocess.run(["git", "-C", str(ROOT), "archive", LEGACY, "src/gaitopt"], capture_output=True, check=True)
        subprocess.run(["tar", "-x", "-C", str(tmp)], input=arch.stdout, check=True)
        dest.mkdir(parents=True, exist_ok=True)
        shutil.rmtree(dest / "gaitopt_legacy", ignore_errors=True)
        (tmp / "src" / "gaitopt").rename(dest / "gaitopt_legacy")
    return str(dest)


def cpu() -> float:
    return time.process_time()


def run_legacy(file, overrides):
    sys.path.insert(0, legacy_package())
    from gaitopt_legacy.optimize.problem import load_problem as load_old
    from gaitopt_legacy.optimize.solver import Solver as OldSolver

    p = load_old(file, overrides)
    c0, w0 = cpu(), time.perf_counter()
    s = OldSolver(p)
    build = (cpu() - c0, time.perf_counter() - w0)
    out = []
    for _ in range(2):
        c0, w0 = cpu(), time.perf_counter()
        sol = s.solve()
        out.append((cpu() - c0, time.perf_counter() - w0, sol.iterations, sol.integral, sol.status))
    points = p.grid.n_intervals + p.grid.n_extra
    return {"build": build, "solves": out, "points": points}


def run_new(file, overrides, hessian, policy):
    from gaitopt.optimize import units
    from gaitopt.optimize.problem import load_problem
    from gaitopt.optimize.solver import Solver

    os.environ["GAITOPT_COMPILE"] = policy
    units.clear_memory()
    p = load_problem(file, list(overrides) + [f"solver.hessian={hessian}"])
    c0, w0 = cpu(), time.perf_counter()
    s = Solver(p)
    build = (cpu() - c0, time.perf_counter() - w0)
    out = []
    for _ in range(2):
        c0, w0 = cpu(), time.perf_counter()
        sol = s.solve()
        out.append((cpu() - c0, time.perf_counter() - w0, sol.iterations, sol.integral, sol.status))
    points = p.grid.n_intervals + p.grid.n_extra
    return {"build": build, "solves": out, "points": points}


VARIANTS = {"legacy": lambda f, o: run_legacy(f, o),
            "exact/vm": lambda f, o: run_new(f, o, "exact", "off"),
            "gn/vm": lambda f, o: run_new(f, o, "gauss-newton", "off"),
            "exact/c": lambda f, o: run_new(f, o, "exact", "wait"),
            "gn/c": lambda f, o: run_new(f, o, "gauss-newton", "wait")}


def row(name, r, ref=None):
    c1, w1, it, J, st = r["solves"][1]
    per = 1e3 * c1 / max(it, 1) / r["points"]
    ratio = "" if ref is None else f"{ref / per:6.1f}x"
    return (f"| {name} | {r['points']} | {r['build'][0]:.2f} | {r['solves'][0][0]:.2f} | {c1:.2f} | {it} | "
            f"{per:.3f} | {ratio} | {J:.10f} | {st} |")


HEADER = ("| variant | points | build CPU s | first solve CPU s | solve CPU s | iterations | ms per point-iteration | "
          "vs legacy | ∫J* | status |\n|---|---|---|---|---|---|---|---|---|---|")


def points_section(args):
    lines = ["### The tripod at three resolutions (CPU seconds, one process)", "", HEADER]
    for npp in args.npp:
        over = [f"solver.nodes_per_phase={npp}", "solver.refinements=0"]
        ref = None
        for name in args.variants:
            if name.endswith("/c"):  # the compiled variants with a warm cache: fill it first
                VARIANTS[name](PROBLEM, over)
            r = VARIANTS[name](PROBLEM, over)
            per = 1e3 * r["solves"][1][0] / max(r["solves"][1][2], 1) / r["points"]
            ref = per if name == "legacy" else ref
            lines.append(row(name, r, None if name == "legacy" else ref))
            print(lines[-1], flush=True)
    return lines


def problems_section(args):
    lines = ["### Every shipped problem, compiled units, exact against Gauss-Newton", "",
             "| problem | points | Hessian | iterations | solve CPU s | ∫J* | relative difference | status |",
             "|---|---|---|---|---|---|---|---|"]
    for file in sorted((ROOT / "problems").glob("*.toml")):
        res = {}
        for h in ("exact", "gauss-newton"):
            run_new(file, ["solver.refinements=0"], h, "wait")
            r = run_new(file, ["solver.refinements=0"], h, "wait")
            res[h] = r
        e = res["exact"]["solves"][1][3]
        for h, r in res.items():
            c1, _, it, J, st = r["solves"][1]
            lines.append(f"| {file.stem} | {r['points']} | {h} | {it} | {c1:.2f} | {J:.10g} | {abs(J - e) / abs(e):.1e} | {st} |")
            print(lines[-1], flush=True)
    return lines


def memory_section(args):
    lines = ["### Peak resident memory at 82 points (each variant in its own process)", "",
             "| variant | peak MB |", "|---|---|"]
    for name in args.variants:
        code = (f"import sys; sys.path.insert(0, {str(ROOT / 'benchmarks')!r}); import solve as b, resource; "
                f"b.VARIANTS[{name!r}](b.PROBLEM, ['solver.nodes_per_phase=20', 'solver.refinements=0']); "
                "print(resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True)
        mb = int(out.stdout.strip().splitlines()[-1]) / 1024 if out.returncode == 0 else float("nan")
        lines.append(f"| {name} | {mb:.0f} |")
        print(lines[-1], flush=True)
    return lines


def mainjob_section(args):
    lines = ["### The main job, first run (empty cache) and second run", "",
             "| run | wall s | CPU s (process and children) |", "|---|---|---|"]
    cache = Path(tempfile.mkdtemp())
    env = {**os.environ, "GAITOPT_CACHE": str(cache), "MPLBACKEND": "Agg"}
    env.pop("GAITOPT_COMPILE", None)
    gaitopt = str(Path(sys.executable).parent / "gaitopt")
    for label in ("first (empty cache)", "second (warm cache)"):
        if label.startswith("second"):  # the background compilations of the first run finish first
            while any((cache / "pending").glob("u*")):
                time.sleep(1)
        out = Path(tempfile.mkdtemp()) / "r"
        r0 = resource.getrusage(resource.RUSAGE_CHILDREN)
        w0 = time.perf_counter()
        subprocess.run([gaitopt, "solve", str(PROBLEM), "--out", str(out), "--quiet"], env=env, check=True,
                       capture_output=True)
        r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
        lines.append(f"| {label} | {time.perf_counter() - w0:.1f} | "
                     f"{r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime:.1f} |")
        print(lines[-1], flush=True)
    return lines


def _sweep_once(engine, problem, speeds, warm_start=False):
    """One sweep of ``problem`` over ``speeds`` with one worker: (wall s, CPU s of the process and its children,
    integral J per point)."""
    import concurrent.futures as cf
    import multiprocessing as mp

    from gaitopt.sweeps.engine import BLAS_THREADS

    out = Path(tempfile.mkdtemp()) / "sweep"
    r0, c0, w0 = resource.getrusage(resource.RUSAGE_CHILDREN), cpu(), time.perf_counter()
    # a pool of our own, waited for, so that its worker's CPU is counted here (a sweep's own pool is not joined);
    # its worker with one BLAS thread, as both engines' own pools have (a threaded BLAS spins on the other core)
    saved = {k: os.environ.get(k) for k in BLAS_THREADS}
    os.environ.update({k: "1" for k, v in saved.items() if v is None})
    try:
        with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
            res = engine(problem, {"gait.speed": speeds}, executor=pool, out=out, progress=False, plots=False,
                         warm_start=warm_start)
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
    r1 = resource.getrusage(resource.RUSAGE_CHILDREN)
    wall, used = time.perf_counter() - w0, cpu() - c0 + r1.ru_utime + r1.ru_stime - r0.ru_utime - r0.ru_stime
    if not res.complete:
        raise SystemExit(f"the sweep in {out} did not complete")
    shutil.rmtree(out.parent, ignore_errors=True)
    return wall, used, [float(r["integral_J"]) for r in res.rows]


def sweep_section(args):
    """A 10-point sweep of the tripod's speed at the file's resolution, one worker: the legacy engine against
    today's (compiled units, warm cache), in this process one after the other; then both with warm starts (each
    point from the nearest solved one, ``sweep(warm_start=True)``). Ratios against the legacy cold sweep."""
    import numpy as np

    speeds = [float(f"{v:.6g}") for v in np.linspace(0.06, 0.15, args.sweep_points)]
    sys.path.insert(0, legacy_package())
    from gaitopt_legacy.optimize.problem import load_problem as load_old
    from gaitopt_legacy.sweeps.engine import sweep as old_sweep

    from gaitopt.optimize import units
    from gaitopt.optimize.problem import load_problem
    from gaitopt.sweeps.engine import sweep as new_sweep

    os.environ["GAITOPT_COMPILE"] = "wait"
    units.clear_memory()
    new_problem = load_problem(PROBLEM)
    _sweep_once(new_sweep, new_problem, speeds[:1])  # fills the cache of compiled units
    old_problem = load_old(PROBLEM)
    runs = {"legacy": _sweep_once(old_sweep, old_problem, speeds),
            "today (compiled, warm cache)": _sweep_once(new_sweep, new_problem, speeds),
            "legacy, warm starts": _sweep_once(old_sweep, old_problem, speeds, True),
            "today, warm starts": _sweep_once(new_sweep, new_problem, speeds, True)}
    base = runs["legacy"][1]
    J0 = np.array(runs["legacy"][2])
    lines = [f"### A {len(speeds)}-point sweep of the tripod's speed ({speeds[0]:g} to {speeds[-1]:g} m/s), one worker",
             "", "| engine | wall s | CPU s | CPU s per point | vs legacy | largest relative difference of ∫J* |",
             "|---|---|---|---|---|---|"]
    for name, (wall, used, J) in runs.items():
        diff = float(np.max(np.abs(np.array(J) / J0 - 1)))
        lines.append(f"| {name} | {wall:.1f} | {used:.1f} | {used / len(speeds):.2f} | {base / used:.1f}x | {diff:.1e} |")
        print(lines[-1], flush=True)
    return lines


MALLOC_RUN = """
import resource, sys
from gaitopt.optimize.problem import load_problem
from gaitopt.optimize.solver import Solver
s = Solver(load_problem(sys.argv[1], ["solver.nodes_per_phase=20", "solver.refinements=0"]))
s.solve()
r0 = resource.getrusage(resource.RUSAGE_SELF)
sol = s.solve()
r1 = resource.getrusage(resource.RUSAGE_SELF)
print(sol.iterations, r1.ru_utime - r0.ru_utime, r1.ru_stime - r0.ru_stime, r1.ru_minflt - r0.ru_minflt)
"""


def malloc_section(args):
    """The tripod at 20 nodes per phase, compiled Gauss-Newton units (warm cache), its second solve in a process
    of its own: glibc's malloc as the system has it (``GAITOPT_MALLOC=system``) against the heap kept
    (``solver.keep_freed_memory``, the default), alternating, ``args.repeats`` times each."""
    env = {k: v for k, v in os.environ.items() if k != "GLIBC_TUNABLES" and not k.startswith("MALLOC_")}
    env["GAITOPT_COMPILE"] = "wait"
    run_new(PROBLEM, ["solver.nodes_per_phase=20", "solver.refinements=0"], "gauss-newton", "wait")  # the cache
    rows = {"system": [], "kept (default)": []}
    for _ in range(args.repeats):
        for name, value in (("system", "system"), ("kept (default)", "keep")):
            out = subprocess.run([sys.executable, "-c", MALLOC_RUN, str(PROBLEM)], capture_output=True, text=True,
                                 env={**env, "GAITOPT_MALLOC": value}, check=True)
            it, user, system, faults = out.stdout.split()[-4:]
            rows[name].append((int(it), float(user), float(system), int(faults)))
            print(name, rows[name][-1], flush=True)
    lines = ["### glibc's malloc: freed memory given back or kept (the tripod, 120 points, compiled Gauss-Newton)", "",
             "| malloc | iterations | user CPU s | system CPU s | user + system | page faults | runs (medians) |", "|---|---|---|---|---|---|---|"]
    for name, r in rows.items():
        it, user, system, faults = (sorted(c)[len(c) // 2] for c in zip(*r))  # medians
        lines.append(f"| {name} | {it} | {user:.2f} | {system:.2f} | {user + system:.2f} | {faults} | {len(r)} |")
    return lines


SECTIONS = {"sweep": sweep_section, "points": points_section, "problems": problems_section, "memory": memory_section,
            "mainjob": mainjob_section, "malloc": malloc_section}


def write_docs(lines, section, script="solve"):
    """Put ``lines`` into docs/benchmarks.md between ``<!-- script:section -->`` and its closing marker (appended
    when the file has none), atomically."""
    doc = ROOT / "docs" / "benchmarks.md"
    text = doc.read_text() if doc.exists() else "# Benchmarks\n"
    begin, end = f"<!-- {script}:{section} -->", f"<!-- /{script}:{section} -->"
    block = "\n".join([begin, *lines, end])
    if begin in text:
        a, b = text.index(begin), text.index(end) + len(end)
        text = text[:a] + block + text[b:]
    else:
        text = text.rstrip() + "\n\n" + block + "\n"
    tmp = doc.with_suffix(".md.part")
    tmp.write_text(text)
    os.replace(tmp, doc)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", choices=tuple(SECTIONS), action="append")
    ap.add_argument("--variants", nargs="+", default=list(VARIANTS), choices=tuple(VARIANTS))
    ap.add_argument("--npp", nargs="+", type=int, default=[5, 10, 20], help="nodes per phase of 'points'")
    ap.add_argument("--sweep-points", type=int, default=10, help="speeds of 'sweep'")
    ap.add_argument("--repeats", type=int, default=3, help="runs of each variant of 'malloc'")
    ap.add_argument("--write", action="store_true", help="write the tables into docs/benchmarks.md")
    args = ap.parse_args(argv)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    for name in args.only or ("points",):
        lines = SECTIONS[name](args)
        if args.write:
            write_docs(lines, name)


if __name__ == "__main__":
    main()
