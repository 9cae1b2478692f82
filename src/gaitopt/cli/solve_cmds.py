"""The ``solve``, ``analyze`` and ``plot`` commands."""
from __future__ import annotations

import math
from pathlib import Path

from .core import command, console as make_console, interrupted, native_call, quantity


# --------------------------------------------------------------------------- solve, analyze, plot

#: The default result folder of each command, as its --out help gives it.
OUT_HELP = {
    "solve": "result folder (default results/<name>/, <name> the problem's name; with --set "
             "results/<name>-<6 hex digits>/, a hash of the overrides, so that other values never overwrite it)",
    "analyze": "result folder (default results/<name>_nominal/, <name> the problem's name; with --set "
               "results/<name>-<6 hex digits>_nominal/, a hash of the overrides)",
}


def _add_problem_args(p, command):
    p.add_argument("problem", type=Path, metavar="PROBLEM", help="a problem .toml file")
    p.add_argument("--out", type=Path, default=None, metavar="DIR", help=OUT_HELP[command])
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a value of the problem file by its dotted key, e.g. gait.speed=0.2")
    p.add_argument("--no-plots", action="store_true", help="write trajectory.csv and summary.json only")
    _add_output_args(p)


def _add_output_args(p):
    """Options of the plots, the animation and the report."""
    g = p.add_argument_group("plots and animation")
    g.add_argument("--format", dest="plot_format", choices=("png", "svg", "pdf"), default="png",
                   help="file format of the plots (default png)")
    g.add_argument("--dpi", type=_positive_int, default=None, metavar="N",
                   help="resolution of raster plots and of the animation [dots per inch] (default 150)")
    g.add_argument("--fps", type=_positive_int, default=None, metavar="N",
                   help="frames per second of the animation (default 20)")
    g.add_argument("--width", type=_positive_int, default=None, metavar="PX",
                   help="width of the animation [pixels] (default 800)")
    g.add_argument("--view", choices=("3d", "side", "top"), default="3d",
                   help="camera of the animation: 3-D perspective (default), side or top view")


def _positive_int(text):
    import argparse

    try:
        v = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}") from None
    if v < 1:
        raise argparse.ArgumentTypeError(f"must be a positive integer, got {text!r}")
    return v


def _plot_options(args) -> dict:
    """The keyword arguments of :func:`gaitopt.results.report.write_outputs` given on the command line."""
    opts = {"fmt": args.plot_format, "view": args.view}
    for k in ("dpi", "fps", "width"):
        if getattr(args, k) is not None:
            opts[k] = getattr(args, k)
    if getattr(args, "no_animation", False):
        opts["animation"] = False
    return opts


@command("solve")
def _add_solve(subparsers):
    p = subparsers.add_parser(
        "solve", help="optimise the body motion of a gait program (IPOPT)",
        description="Find the body trajectory minimising the integral of the optimal criterion J* "
                    "of the force distribution, and write the result folder.")
    _add_problem_args(p, "solve")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(run=_run_solve)
    return p


@command("analyze")
def _add_analyze(subparsers):
    p = subparsers.add_parser(
        "analyze", help="evaluate the nominal program without optimising",
        description="Evaluate the nominal gait program (the first problem of dynamics) and write the "
                    "same kind of result folder as solve.")
    _add_problem_args(p, "analyze")
    p.set_defaults(run=_run_analyze)
    return p


@command("plot")
def _add_plot(subparsers):
    p = subparsers.add_parser("plot", help="redraw the plots of a result folder",
                              description="Redraw the plots, the animation and report.html of RESULT_DIR (in "
                                          "place, or into --out DIR, leaving RESULT_DIR as it is).")
    p.add_argument("result", type=Path, metavar="RESULT_DIR")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="write the plots, the animation and report.html there instead (created if missing; "
                        "default RESULT_DIR itself)")
    p.add_argument("--no-animation", action="store_true", help="skip the GIF")
    _add_output_args(p)
    p.set_defaults(run=_run_plot)
    return p


def _result_dir(args, problem) -> Path:
    """``--out``, else ``results/<name>``; with ``--set`` overrides ``results/<name>-<6 hex digits>``.

    The suffix is a hash of the overrides (in the order given, whitespace
    around ``=`` ignored), so solves of one problem with different ``--set``
    values get different folders and the same values the same folder.
    """
    if args.out is not None:
        return args.out
    if not args.overrides:
        return Path("results") / problem.name
    import hashlib

    text = "\n".join("=".join(part.strip() for part in o.split("=", 1)) for o in args.overrides)
    return Path("results") / f"{problem.name}-{hashlib.sha1(text.encode()).hexdigest()[:6]}"


def _checked_output(path) -> Path:
    """Recover an interrupted replacement of ``path`` (saying so on stderr), then check it can be written."""
    import sys

    from ..results.files import check_output_dir, clean_partials, recover

    note = recover(path)
    if note:
        print(f"gaitopt: note: {note}", file=sys.stderr)
    for p in clean_partials(path):
        print(f"gaitopt: note: removed {p}, left by an interrupted write of {path}", file=sys.stderr)
    check_output_dir(path)
    return path


def _print_solution(console, sol) -> None:
    from rich.markup import escape
    from rich.table import Table

    from ..results.report import figure_rows, joint_table

    res = sol.result
    figs = res.figures()  # the plan at every instant: the dense check's instants, the headline's numbers
    t = Table(title=f"{sol.problem.name}: {sol.problem.settings.formulation}", show_header=False)
    t.add_column("")
    t.add_column("")
    t.add_row("status", sol.status)
    t.add_row("iterations", str(sol.iterations))
    t.add_row("time", f"{sol.wall_time:.3f} s solve + {sol.build_time:.3f} s build")
    for label, text in figure_rows(res, figs):
        t.add_row(escape(label), escape(text))
    if sol.dense is not None:
        d = sol.dense
        t.add_row("between the nodes", f"{'holds' if d.holds else 'FAILS'} ({d.samples} instants per interval, "
                                       f"both sides of every node, {d.n_instants} in all; tolerance {d.tol:g})")
        for item in d.items:
            t.add_row(f"  {item.name}", _item_text(item))
    free = res.summary.get("free")
    if free:  # free footholds and phase durations: the values the optimiser chose
        if "durations" in free:
            t.add_row("phase durations", ", ".join(f"{d:.4g}" for d in free["durations"]) + " s (nominal "
                      + ", ".join(f"{d:.4g}" for d in free["nominal_durations"]) + " s)")
        if "footholds" in free:
            t.add_row("foothold moves", "; ".join(f"{h['leg']} {100 * h['forward']:+.1f}, {100 * h['lateral']:+.1f}"
                                                  for h in free["footholds"]) + " cm (forward, lateral)")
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
    rows = joint_table(res, figs)
    where = "the plan at every instant" if figs.source == "dense" else "the result's rows"
    g = Table(title=f"per joint, over {where} (motor usage: |Q|/effort + |dq|/velocity where Q dq > 0, "
                    "else the larger of the two; above 1 outside the linear motor model)")
    for i, col in enumerate(rows[0]):
        g.add_column(escape(col), justify="left" if i == 0 else "right", overflow="fold")
    for r in rows[1:]:
        g.add_row(*map(escape, r))
    console.print(g)


def _item_text(item) -> str:
    """A dense-check item in the solve table: worst value, where and when, margin or excess."""
    if not math.isfinite(item.value):  # a stance foot that pulls: no friction cone holds it
        return f"worst: {item.note or 'infinite'} ({item.where}, t={item.time:.3g} s)" + \
            ("" if item.holds else "  VIOLATED")
    return (f"worst {quantity(item.value, item.unit)} ({item.where}, t={item.time:.3g} s), "
            f"{'excess' if item.excess > 0 else 'margin'} {quantity(abs(item.excess), item.unit, '.3g')}"
            + ("" if item.holds else "  VIOLATED"))


def _run_solve(args) -> int:
    from rich.console import Console

    from ..optimize.problem import load_problem
    from ..optimize.solver import solve

    problem = load_problem(args.problem, args.overrides)
    out = _checked_output(_result_dir(args, problem))  # before the solve: a bad place fails at once
    err = Console(stderr=True)
    progress = None if args.quiet else _progress_printer(problem.name, err, problem.solver_options.get("max_iter"))
    if progress is not None:
        progress.say("building the NLP ...")
    with native_call():
        sol = solve(problem, progress=progress)
    if interrupted():  # IPOPT's callback turned Ctrl-C into a status
        raise KeyboardInterrupt
    sol = _with_nominal_profile(sol)
    console = make_console()  # wide without a terminal: logs get whole lines
    _print_solution(console, sol)
    if not sol.success:  # what it found goes to <out>.failed/; the error says why and what to try
        console.print(sol.report(), markup=False, highlight=False, soft_wrap=True)
        for tip in sol.advice():
            console.print(f"try {tip}", markup=False, highlight=False, soft_wrap=True)
        sol.save(out, plots=not args.no_plots, plot_options=_plot_options(args))
    if progress is not None and not args.no_plots:
        progress.say("writing the trajectory, plots, animation and report ...")
    out = sol.result.save(out, plots=not args.no_plots, plot_options=_plot_options(args))
    print(f"result written to {out}", flush=True)  # one line, never wrapped (logs, scripts)
    return 0


class _progress_printer:
    """IPOPT progress on stderr: every iteration on a terminal, one plain line per
    :attr:`EVERY` iterations otherwise (logs, CI, nohup), flushed at once."""

    EVERY = 5

    def __init__(self, name, console, max_iter=None):
        import sys
        import time

        self.name, self.console, self.tty = name, console, console.is_terminal
        self.stream = sys.stderr
        self.max_iter = max_iter
        self.t0 = time.perf_counter()

    def elapsed(self) -> str:
        import time

        return f"{time.perf_counter() - self.t0:.0f} s"

    def say(self, text):
        if self.tty:
            self.console.print(f"{text} [{self.elapsed()}]", highlight=False, markup=False)
        else:
            print(f"gaitopt: {self.name}: {text} [{self.elapsed()}]", file=self.stream, flush=True)

    def __call__(self, it, f, inf):
        of = f" of at most {self.max_iter}" if self.max_iter else ""
        if self.tty:
            self.console.print(f"  iter {it:4d}{of}  objective {f:.6e}  infeasibility {inf:.2e}  [{self.elapsed()}]",
                               highlight=False, markup=False)
        elif it % self.EVERY == 0:
            print(f"gaitopt: {self.name}: iteration {it}{of}, objective {f:.6e}, infeasibility {inf:.2e} "
                  f"[{self.elapsed()}]", file=self.stream, flush=True)


def _with_nominal_profile(sol):
    """``sol`` whose result summary holds the nominal program's J* per node and its integral
    (``summary["nominal"]``: ``cost_density`` at the nodes, drawn by the cost plot; ``integral_J`` the trapezoid
    over the nominal plan at the same instants as the headline's, ``source`` "dense" then;
    ``integral_J_quadrature`` the optimiser's quadrature of it; ``dense``: ``time`` and ``cost_density`` at
    those instants, drawn by the cost plot) and the problem's bounds (``summary["bounds"]``, drawn by the plots).

    The nominal program is the one :func:`gaitopt.optimize.solver.analyze` evaluates: the body on the
    program's own motion (level; turning, its own heading), the joints from the feet by inverse kinematics; its J* is
    evaluated by the plan's own distribution at the node instants (:meth:`Result.sample`).
    """
    import dataclasses

    import numpy as np

    from ..errors import GaitoptError

    res, prob = sol.result, sol.problem
    summary = dict(res.summary)
    if "plan" in summary and "nominal" not in summary:
        t = res.time
        bp, bv, ba = prob.program.body_motion(t)
        z = np.zeros_like(bp)
        q = np.concatenate([prob.grid.q_guess, prob.grid.q_guess[:1]])
        rpy, om = prob.grid.body_rpy, np.broadcast_to(prob.grid.body_omega, bp.shape)  # zero unless turning
        rows = dataclasses.replace(res, base_position=bp, base_rpy=rpy, base_velocity=bv, base_angular_velocity=om,
                                   base_acceleration=ba, base_angular_acceleration=z, q=q,
                                   base_jerk=None, base_angular_jerk=None, summary={"plan": summary["plan"]})
        J = rows.sample(t).cost_density
        # the integral as the headline's (the trapezoid over the plan at every instant, the same instants), so
        # that the two compare; the nominal program as a plan: its nodes, integrated interval by interval
        from ..errors import GaitoptError
        from ..results.figures import figures, per_interval_of

        nominal = {"cost_density": [float(v) for v in J], "integral_J": None, "source": None,
                   "integral_J_quadrature": float(sol.nominal_integral)}
        try:
            n = per_interval_of(res)
            nf = figures(rows, n)
            nominal.update(integral_J=nf.integral_J, source=nf.source)
            if nf.source == "dense":  # its J* at those instants, drawn by the cost plot
                nd = rows.dense(n)
                nominal["dense"] = {"time": [float(v) for v in nd.time],
                                    "cost_density": [float(v) for v in nd.cost_density]}
        except GaitoptError:  # the nominal program between its nodes out of reach: no dense figure
            pass
        summary["nominal"] = nominal
    st = sol.problem.settings
    bounds = {"min_normal_force": float(st.min_normal_force), "body_height": [float(v) for v in st.height_bounds],
              "attitude": float(st.attitude_bound), "effort_limits": bool(st.effort_limits),
              "velocity_limits": bool(st.velocity_limits)}
    summary["bounds"] = bounds
    return dataclasses.replace(sol, result=dataclasses.replace(res, summary=summary))


def _run_analyze(args) -> int:
    from ..optimize.problem import load_problem
    from ..optimize.solver import analyze

    problem = load_problem(args.problem, args.overrides)
    default = _result_dir(args, problem)
    out = _checked_output(default.with_name(default.name + "_nominal") if args.out is None else args.out)
    sol = analyze(problem)
    if interrupted():
        raise KeyboardInterrupt
    sol = _with_nominal_profile(sol)
    console = make_console()  # wide without a terminal: logs get whole lines
    _print_solution(console, sol)
    if sol.violations:
        console.print("the nominal program violates constraints:", markup=False)
        console.print(sol.report(), markup=False, highlight=False, soft_wrap=True)
    out = sol.result.save(out, plots=not args.no_plots, plot_options=_plot_options(args))
    print(f"result written to {out}", flush=True)  # one line, never wrapped (logs, scripts)
    return 0


def _run_plot(args) -> int:
    from ..results.report import write_outputs
    from ..results.result import load_result

    res = load_result(args.result)
    out = args.result if args.out is None else _plot_folder(args.out, args.result)
    for p in write_outputs(res, out, **_plot_options(args)):
        print(p)
    return 0


def _plot_folder(out: Path, result: Path) -> Path:
    """``--out`` of ``plot``: a folder (made if missing) that is not the result itself and holds no other result."""
    from ..errors import GaitoptError

    if out.exists() and not out.is_dir():
        raise GaitoptError("exists and is not a directory", file=out)
    if out.exists() and out.resolve() != result.resolve() and (out / "summary.json").exists():
        raise GaitoptError("holds another result; redrawing into it would mix two results' plots", file=out)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise GaitoptError(f"cannot create the folder ({e.strerror})", file=out) from None
    return out
