"""The ``solve``, ``analyze`` and ``plot`` commands."""
from __future__ import annotations

from pathlib import Path

from .core import command


# --------------------------------------------------------------------------- solve, analyze, plot

def _add_problem_args(p):
    p.add_argument("problem", type=Path, metavar="PROBLEM", help="a problem .toml file")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="result folder (default results/<problem name>/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a value of the problem file by its dotted key, e.g. gait.speed=0.2")
    p.add_argument("--no-plots", action="store_true", help="write trajectory.csv and summary.json only")


@command("solve")
def _add_solve(subparsers):
    p = subparsers.add_parser(
        "solve", help="optimise the body motion of a gait program (IPOPT)",
        description="Find the body trajectory minimising the integral of the optimal criterion J* "
                    "of the force distribution, and write the result folder.")
    _add_problem_args(p)
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(run=_run_solve)
    return p


@command("analyze")
def _add_analyze(subparsers):
    p = subparsers.add_parser(
        "analyze", help="evaluate the nominal program without optimising",
        description="Evaluate the nominal gait program (the first problem of dynamics) and write the "
                    "same kind of result folder as solve.")
    _add_problem_args(p)
    p.set_defaults(run=_run_analyze)
    return p


@command("plot")
def _add_plot(subparsers):
    p = subparsers.add_parser("plot", help="redraw the plots of a result folder",
                              description="Redraw the PNG plots and the animation of RESULT_DIR.")
    p.add_argument("result", type=Path, metavar="RESULT_DIR")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF")
    p.set_defaults(run=_run_plot)
    return p


def _result_dir(args, problem) -> Path:
    return args.out if args.out is not None else Path("results") / problem.name


def _print_solution(console, sol) -> None:
    from rich.table import Table

    res = sol.result
    head = res.summary.get("headline", {})
    t = Table(title=f"{sol.problem.name}: {sol.problem.settings.formulation}", show_header=False)
    t.add_column("")
    t.add_column("")
    t.add_row("status", sol.status)
    t.add_row("iterations", str(sol.iterations))
    t.add_row("time", f"{sol.wall_time:.3f} s solve + {sol.build_time:.3f} s build")
    t.add_row("integral of J*", f"{res.integral_J():.6g} (nominal program {sol.nominal_integral:.6g}, "
                                f"{100 * (res.integral_J() / sol.nominal_integral - 1):+.2f} %)"
              if sol.nominal_integral else f"{res.integral_J():.6g}")
    worst = head.get("worst_friction_usage")
    if worst:
        t.add_row("worst friction-cone usage", f"{worst['value']:.3f} (leg {worst['leg']}, t={worst['time']:.3g} s)")
    if sol.dense is not None:
        d = sol.dense
        t.add_row("between the nodes", f"{'holds' if d.holds else 'FAILS'} ({d.samples} instants per interval, "
                                       f"tolerance {d.tol:g}); dense integral of J* {d.integral_J:.6g}")
        for item in d.items:
            t.add_row(f"  {item.name}", f"worst {item.value:.4g} {item.unit} ({item.where}, t={item.time:.3g} s), "
                                        f"{'excess' if item.excess > 0 else 'margin'} {abs(item.excess):.3g} {item.unit}"
                                        + ("" if item.holds else "  VIOLATED"))
    console.print(t)
    active = res.summary.get("active_set") or []
    if active:
        a = Table(title="active bounds (share of the horizon they are active for)")
        for col in ("bound", "side", "share", "points", "from", "to"):
            a.add_column(col)
        for e in active[:12]:
            a.add_row(e["what"], e["side"], f"{100 * e['share']:.0f} %", str(e["points"]), f"{e['first']:.3g} s",
                      f"{e['last']:.3g} s")
        if len(active) > 12:
            a.add_row(f"... {len(active) - 12} more in summary.json", "", "", "", "", "")
        console.print(a)
    g = Table(title="peak |GDF| per joint")
    g.add_column("leg")
    for i in range(3):
        g.add_column(f"joint {i + 1}")
    for leg in sol.problem.machine.legs:
        cells = []
        for j in leg.joints:
            unit = "N m" if j.revolute else "N"
            cells.append(f"{j.name}: {res.peak_gdf()[j.name]:.3g} {unit}")
        g.add_row(leg.name, *cells)
    console.print(g)


def _run_solve(args) -> int:
    from rich.console import Console

    from ..errors import SolveError
    from ..optimize.problem import load_problem
    from ..optimize.solver import solve

    problem = load_problem(args.problem, args.overrides)
    err = Console(stderr=True)
    quiet = args.quiet or not err.is_terminal

    def progress(it, f, inf):
        if not quiet:
            err.print(f"  iter {it:4d}  objective {f:.6e}  infeasibility {inf:.2e}", highlight=False)

    if not quiet:
        err.print(f"building the NLP of {problem.name} ...", highlight=False)
    sol = solve(problem, progress=progress)
    console = Console()
    _print_solution(console, sol)
    if not sol.success:
        console.print(sol.report(), markup=False, highlight=False)
        first = sol.violations[0] if sol.violations else None
        where = (f"; worst: {first['what']} violated by {first['amount']:.3g} {first.get('unit', '')} at "
                 f"t={first['time']:.4g} s" if first else "")
        if not first and sol.dense is not None and not sol.dense.holds:
            bad = sol.dense.violations[0]
            where = (f"; it holds at its points but not between them: {bad.name} passes its bound by "
                     f"{bad.excess:.3g} {bad.unit} at t={bad.time:.4g} s ({bad.where})")
        raise SolveError(f"{problem.name}: no valid result ({sol.status}){where}; nothing was written")
    out = sol.save(_result_dir(args, problem), plots=not args.no_plots)
    console.print(f"result written to {out}", markup=False, highlight=False)
    return 0


def _run_analyze(args) -> int:
    from rich.console import Console

    from ..optimize.problem import load_problem
    from ..optimize.solver import analyze

    problem = load_problem(args.problem, args.overrides)
    sol = analyze(problem)
    console = Console()
    _print_solution(console, sol)
    if sol.violations:
        console.print("the nominal program violates constraints:", markup=False)
        console.print(sol.report(), markup=False, highlight=False)
    out = sol.result.save(_result_dir(args, problem).with_name(_result_dir(args, problem).name + "_nominal")
                          if args.out is None else args.out, plots=not args.no_plots)
    console.print(f"result written to {out}", markup=False, highlight=False)
    return 0


def _run_plot(args) -> int:
    from ..results.animation import stick_figure_gif
    from ..results.plots import save_all
    from ..results.result import load_result

    res = load_result(args.result)
    paths = save_all(res, args.result)
    if not args.no_animation:
        paths.append(stick_figure_gif(res, Path(args.result) / "animation.gif"))
    for p in paths:
        print(p)
    return 0
