"""The shipped quadruped dynamic and terrain problems on ANYmal C, Solo12 and HyQ, solved at their files' resolution (a
script, not a test): ``python benchmarks/cross_robot.py [--only ROBOT:PROBLEM ...] [--resume] [--write]``.

Each copy is the A1 problem file with the URDF, the name and the nominal posture of another example-robot-data
robot (tests/cross_robots.py, what docs/your-own-robot.md tells a user to change). For each copy (default settings,
the default compile policy; CPU seconds of this process): nodes, refinement rounds, iterations, CPU and wall time,
the integral of J* of the nominal program (the optimiser's quadrature) and of the plan (at every instant, and the
quadrature), the dense check's worst friction usage, for a plan with
supports of fewer than three feet the worst residual of the whole body's equations at 1 kHz against Pinocchio
(benchmarks/problems.py's ``balance``), and the worst excess of a 1 kHz sampling over the URDF's joint position and
velocity limits (tests/test_cross_robot.py's check).

``--write`` puts the table in docs/benchmarks.md between ``<!-- cross_robot:solved -->`` markers; the JSON of every
row goes to results/benchmarks/cross_robot.json (git-ignored; ``--json PATH`` for another) so a run can resume
(``--resume``). A failed solve is a row too (its status, and no balance).
"""
from __future__ import annotations

import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
OUT = ROOT / "results" / "benchmarks" / "cross_robot.json"
sys.path.insert(0, str(ROOT / "tests"))
sys.path.insert(0, str(ROOT / "benchmarks"))

import cross_robots as cr

from problems import balance


def run(robot: str, problem_name: str) -> dict:
    from test_cross_robot import limits_at_1khz

    from gaitopt.optimize.solver import solve

    problem = cr.load(robot, problem_name)
    c0, w0 = time.process_time(), time.perf_counter()
    sol = solve(problem)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    s, head = sol.result.summary["solver"], sol.result.summary.get("headline", {})
    items = {i.name: i for i in sol.dense.items} if sol.dense is not None else {}
    row = {"robot": robot, "problem": problem_name, "success": bool(sol.success), "status": sol.status,
           "nodes": int(problem.grid.n_intervals), "refinements": s.get("refinements"),
           "iterations": s.get("total_iterations"), "hessian": s.get("hessian"), "cpu": cpu, "wall": wall,
           "integral_J": head.get("integral_J"), "nominal_quadrature": sol.nominal_integral,
           "quadrature": sol.integral,
           "friction": items["friction"].value if "friction" in items else None,
           "dense_holds": all(i.holds for i in items.values()) if items else None,
           "dense_failing": [i.name for i in items.values() if not i.holds],
           "dynamic": bool(np.any(problem.grid.stance.sum(axis=1) < 3))}
    if row["dynamic"] and sol.success:
        row["balance"] = balance(sol.result, problem.program)
    if sol.success:
        row["position_excess"], row["velocity_excess"] = limits_at_1khz(sol.result)
    else:
        row["report"] = sol.report()[:4000]
    return row


def _f(v, fmt):
    return "" if v is None else format(v, fmt)


def table(rows) -> list:
    lines = [("| robot | problem | nodes | rounds | iterations | CPU [s] | ∫J* nominal | ∫J* plan (quadrature) | "
              "change | friction | body equations at 1 kHz | joint limits at 1 kHz | holds |"),
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| {r['robot']} | `{r['problem']}` | | | | | | | | | | | error: {r['error'][:80]} |")
            continue
        nom, J, Jq = r.get("nominal_quadrature"), r.get("integral_J"), r.get("quadrature")
        change = f"{100 * (Jq / nom - 1):+.1f} %" if nom and Jq and r["success"] else ""
        bal = f"{r['balance']:.1e}" if r.get("balance") is not None else ("" if not r["dynamic"] else "-")
        lim = ("" if r.get("position_excess") is None else
               ("within" if max(r["position_excess"], r["velocity_excess"]) <= 1e-6 else
                f"past by {max(r['position_excess'], r['velocity_excess']):.2g}"))
        holds = "yes" if r["success"] else "no: " + r["status"] + (
            f" ({', '.join(r['dense_failing'])} between the nodes)" if r.get("dense_failing") else "")
        lines.append(f"| {r['robot']} | `{r['problem']}` | {r['nodes']} | {r['refinements']} | {r['iterations']} | "
                     f"{r['cpu']:.0f} | {_f(nom, '.5g')} | {_f(J, '.5g')} ({_f(Jq, '.5g')}) | {change} | {_f(r['friction'], '.3f')} | "
                     f"{bal} | {lim} | {holds} |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", metavar="ROBOT:PROBLEM",
                    help=f"copies to solve (robots {', '.join(cr.ROBOTS)}; problems are file stems)")
    ap.add_argument("--resume", action="store_true", help="skip the copies already in the JSON file")
    ap.add_argument("--write", action="store_true", help="write the table into docs/benchmarks.md")
    ap.add_argument("--json", type=Path, default=OUT, help=f"the rows' JSON file (default {OUT.relative_to(ROOT)})")
    args = ap.parse_args(argv)
    out = args.json
    cases = list(cr.CASES)
    if args.only:
        want = [tuple(o.split(":", 1)) for o in args.only]
        bad = [":".join(w) for w in want if w not in cases]
        if bad:
            ap.error(f"unknown copies {', '.join(bad)} (ROBOT:PROBLEM, robots {', '.join(cr.ROBOTS)}, "
                     f"problems {', '.join(cr.PROBLEMS)})")
        cases = [c for c in cases if c in want]
    done = json.loads(out.read_text()) if out.exists() else {}  # rows of earlier runs stay in the table
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    for robot, name in cases:
        key = f"{robot}:{name}"
        if args.resume and key in done:
            continue
        try:
            done[key] = run(robot, name)
        except Exception as e:  # noqa: BLE001 - a benchmark reports every copy, failing ones too
            done[key] = {"robot": robot, "problem": name, "error": repr(e)}
        tmp = out.with_suffix(".part")
        tmp.write_text(json.dumps(done, indent=1, default=float))
        os.replace(tmp, out)
        print(table([done[key]])[-1], flush=True)
    order = {c: i for i, c in enumerate(cr.CASES)}
    rows = [done[k] for k in sorted(done, key=lambda k: order.get(tuple(k.split(":", 1)), len(order)))]
    policy = os.environ.get("GAITOPT_COMPILE", "background")
    lines = [("Each A1 problem file with another robot's URDF, name and nominal posture (tests/cross_robots.py); "
              "default settings at the file's resolution, CPU seconds on this shared 2-core machine, one solve at a "
              f"time (compile policy GAITOPT_COMPILE={policy}); ∫J* of the nominal program (the optimiser's "
              "quadrature), of the plan at every instant and, in brackets, the optimiser's quadrature, the change of "
              "the quadrature; friction: the dense check's worst friction usage; for a plan with supports of fewer "
              "than three feet the worst residual of the whole body's equations at 1 kHz against Pinocchio, over "
              "M|g| and M|g|L; the URDF's joint position and velocity limits over a 1 kHz sampling. Copies not "
              "listed have not been run yet (`python benchmarks/cross_robot.py --resume --write`)."), ""] + table(rows)
    print("\n".join(lines))
    if args.write:
        from solve import write_docs

        write_docs(lines, "solved", script="cross_robot")


if __name__ == "__main__":
    main()
