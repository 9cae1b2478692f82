"""Every shipped problem solved at its file's resolution: what it gains against its nominal program and how it holds
at every instant (a script, not a test): ``python benchmarks/problems.py [--only NAME ...] [--write]``.

For each problems/*.toml (default settings, the default compile policy; CPU seconds of this process): nodes,
evaluation points, refinement rounds, iterations, build and solve time, the Hessian used, the integral of J* of the
nominal program and of the plan (the plan at every instant, and the optimiser's quadrature), and between the nodes:
the worst friction usage, the least normal force, the tilt; for a plan with supports of fewer than three feet the
worst residual of the body's equations at 1 kHz against Pinocchio's RNEA (tests/reference.py), and the share of the
horizon's motion conditions.

``--write`` puts the table in docs/benchmarks.md between ``<!-- problems:solved -->`` markers; the JSON of every
row goes to results/benchmarks/problems.json (git-ignored) so a run can resume (``--resume``).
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
OUT = ROOT / "results" / "benchmarks" / "problems.json"
PLANS = ROOT / "results" / "benchmarks" / "plans"  # the solved plans (git-ignored), for gaitopt verify/simulate


def balance(result, program) -> float:
    """Worst residual of the body's equations at 1 kHz away from switches, over M|g| and M|g|L (Pinocchio:
    tests/reference.py's ``balance``)."""
    sys.path.insert(0, str(ROOT / "tests"))
    from reference import balance as residuals

    force, moment, _ = residuals(result, program)
    return float(max(force, moment))


def run(file: Path) -> dict:
    from gaitopt.optimize.problem import load_problem
    from gaitopt.optimize.solver import solve

    problem = load_problem(file)
    c0, w0 = time.process_time(), time.perf_counter()
    sol = solve(problem)
    cpu, wall = time.process_time() - c0, time.perf_counter() - w0
    s, head = sol.result.summary["solver"], sol.result.summary.get("headline", {})
    items = {i.name: i for i in sol.dense.items} if sol.dense is not None else {}
    row = {"problem": file.stem, "success": sol.success, "status": sol.status,
           "nodes": int(problem.grid.n_intervals), "points": int(problem.grid.n_intervals + problem.grid.n_extra),
           "refinements": s.get("refinements"), "iterations": s.get("total_iterations"), "hessian": s.get("hessian"),
           "build": s.get("total_build_time"), "solve": s.get("total_wall_time"), "cpu": cpu, "wall": wall,
           "nominal_quadrature": sol.nominal_integral, "quadrature": sol.integral,
           "integral_J": head.get("integral_J"),
           "nominal_integral_J": sol.result.summary.get("nominal", {}).get("integral_J"),
           "friction": items["friction"].value if "friction" in items else None,
           "normal_force": items["normal force"].value if "normal force" in items else None,
           "tilt": items["body tilt"].value if "body tilt" in items else None,
           "dynamic": bool(np.any(problem.grid.stance.sum(axis=1) < 3))}
    if row["dynamic"] and sol.success:
        row["balance"] = balance(sol.result, problem.program)
    from gaitopt.errors import GaitoptError

    try:
        sol.save(PLANS / file.stem, plots=False)
    except GaitoptError as e:  # an unsuccessful solve: what it found is in <name>.failed/
        row["failed"] = str(e)
    if sol.success:
        row.update(simulate(sol.result))
    return row


def simulate(result, cycles: int = 5) -> dict:
    """The plan replayed in MuJoCo with the default (weak) PD gains over ``cycles`` cycles (one for a plan that
    starts or stops): the share of the planned distance walked, the PD's share of the RMS torque, a fall."""
    try:
        from gaitopt.simulate.replay import replay
    except ImportError:  # mujoco not installed
        return {}
    from gaitopt.gait.serialize import program_from_dict

    periodic = program_from_dict(result.summary["plan"]["program"]).periodic
    rep = replay(result, cycles=cycles if periodic else 1).report
    shares = rep.get("pd_share_per_cycle") or [float("nan")]
    return {"walked": float(rep["distance_ratio"]), "pd_share": float(rep["pd_share"]), "fell": bool(rep["fell"]),
            "replay_cycles": cycles if periodic else 1, "pd_share_first": float(shares[0]),
            "error_growth": float(rep.get("error_growth_per_cycle", float("nan")))}


def _periods(r) -> str:
    """``"; first 1.0 %, error x2.1 per cycle"``: the replay's first period's PD share and the growth of the body's
    error per period (a replay of two periods or more, and a row that has them)."""
    first, growth = r.get("pd_share_first"), r.get("error_growth")
    if first is None or growth is None or not np.isfinite(growth) or r.get("replay_cycles", 1) < 2:
        return ""
    return f"; first {100 * first:.1f} %, error x{growth:.2g} per cycle"


def table(rows) -> list:
    lines = ["| problem | nodes | points | rounds | iterations | Hessian | build + solve, wall [s] | CPU [s] | ∫J* nominal (quadrature) | "
             "∫J* plan, every instant (quadrature) | change (quadrature) | friction | min F_n [N] | tilt [rad] | body equations at 1 kHz | holds | MuJoCo: walked, "
             "PD share |",
             "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        if "error" in r:
            lines.append(f"| `{r['problem']}` | | | | | | | | | | | | | | | error: {r['error'][:80]} | |")
            continue
        nom, J, Jq = r["nominal_quadrature"], r.get("integral_J"), r["quadrature"]
        change = f"{100 * (Jq / nom - 1):+.1f} %" if nom else ""
        bal = f"{r['balance']:.1e}" if r.get("balance") is not None else ("" if not r["dynamic"] else "-")
        sim = (f"{100 * r['walked']:.1f} %, {100 * r['pd_share']:.1f} %{', fell' if r.get('fell') else ''} "
               f"({r['replay_cycles']} cycles{_periods(r)})" if "walked" in r else "")
        lines.append(f"| `{r['problem']}` | {r['nodes']} | {r['points']} | {r['refinements']} | {r['iterations']} | "
                     f"{r['hessian']} | {r['build']:.1f} + {r['solve']:.1f} | {r['cpu']:.0f} | {nom:.5g} | {J if J is None else f'{J:.5g}'} "
                     f"({Jq:.5g}) | {change} | {r['friction']:.3f} | {r['normal_force']:.3g} | "
                     f"{r['tilt']:.4f} | {bal} | {'yes' if r['success'] else 'no: ' + r['status']} | {sim} |")
    return lines


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", nargs="+", help="problem names (file stems)")
    ap.add_argument("--resume", action="store_true", help="skip the problems of results/benchmarks/problems.json")
    ap.add_argument("--write", action="store_true", help="write the table into docs/benchmarks.md")
    ap.add_argument("--json", type=Path, default=OUT, help=f"the rows' JSON file (default {OUT.relative_to(ROOT)})")
    args = ap.parse_args(argv)
    out = args.json
    files = sorted((ROOT / "problems").glob("*.toml"))
    if args.only:
        files = [f for f in files if f.stem in args.only]
    done = json.loads(out.read_text()) if (args.resume and out.exists()) else {}
    out.parent.mkdir(parents=True, exist_ok=True)
    print(f"load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores", flush=True)
    for f in files:
        if f.stem in done:
            continue
        try:
            done[f.stem] = run(f)
        except Exception as e:  # noqa: BLE001 - a benchmark reports every problem, failing ones too
            done[f.stem] = {"problem": f.stem, "error": repr(e)}
        tmp = out.with_suffix(".part")
        tmp.write_text(json.dumps(done, indent=1, default=float))
        os.replace(tmp, out)
        print(table([done[f.stem]])[-1], flush=True)
    rows = [done[k] for k in sorted(done)]
    lines = ["### Every shipped problem at its file's resolution", "",
             "Default settings; CPU and wall seconds on this shared 2-core machine, two problems at a time (compile "
             f"policy GAITOPT_COMPILE={os.environ.get('GAITOPT_COMPILE', 'background')}); ∫J* of the plan at every instant and, in brackets, the optimiser's quadrature; "
             "between the nodes the worst friction usage, least normal force and tilt of the dense check; for a plan "
             "with supports of fewer than three feet the worst residual of the whole body's equations at 1 kHz "
             "against Pinocchio, over M|g| and M|g|L; the MuJoCo replay with the default weak PD: the share of the "
             "planned distance walked, the PD's share of the RMS torque over the whole replay and in its first "
             "period, and the growth per period of the body's largest distance from the plan.", ""] + table(rows)
    print("\n".join(lines))
    if args.write:
        sys.path.insert(0, str(ROOT / "benchmarks"))
        from solve import write_docs

        write_docs(lines, "solved", script="problems")


if __name__ == "__main__":
    main()
