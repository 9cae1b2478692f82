"""The ``gaitopt`` command line.

Usage::

    gaitopt check FILE                 # validate a machine or problem file, print a summary
    gaitopt export-urdf FILE [-o OUT]  # write the machine of FILE as URDF

Subcommands live in one table, :data:`_commands`, that maps a command name to
the function adding its parser. To add a command, write that function and
register it with :func:`command`::

    @command("solve")
    def _add_solve(subparsers):
        p = subparsers.add_parser("solve", help="...", description="...")
        p.add_argument("problem", type=Path, metavar="FILE")
        p.set_defaults(run=_run_solve)
        return p

    def _run_solve(args) -> int:
        ...            # raise a GaitoptError on any user error; return the exit code
        return 0

Error contract: :func:`main` is the only place that handles errors. A
:class:`gaitopt.errors.GaitoptError`, an :class:`OSError` or a
:class:`KeyboardInterrupt` raised by a command is printed as one line
``gaitopt: error: <message>`` on stderr, never as a traceback, and mapped to an
exit code by :data:`EXIT_CODES` (the most specific class wins: 1 for a
:class:`~gaitopt.errors.SolveError`, 2 for other gaitopt and OS errors, 130 for
an interrupt). Usage errors found by argparse exit with 2 as argparse does.
Any other exception is a bug and keeps its traceback. ``--traceback`` shows
the traceback of handled errors too.
"""
from __future__ import annotations

import argparse
import os
import sys
import tempfile
from pathlib import Path
from typing import Callable

from .errors import GaitoptError, SolveError

PROG = "gaitopt"

#: Exit code of each handled exception class; the first class in an error's MRO found here applies.
EXIT_CODES: dict[type, int] = {
    SolveError: 1,
    GaitoptError: 2,
    OSError: 2,
    KeyboardInterrupt: 130,
}

#: Command name -> function ``add_parser(subparsers) -> argparse.ArgumentParser``, in help order.
#: The parser it adds must ``set_defaults(run=callable)``; ``run(args)`` returns the exit code.
_commands: dict[str, Callable[[argparse._SubParsersAction], argparse.ArgumentParser]] = {}


def command(name: str):
    """Decorator registering ``add_parser`` as the parser builder of subcommand ``name``.

    Parameters
    ----------
    name : str
        The subcommand, as typed on the command line.

    Returns
    -------
    callable
        The decorator; it returns the function unchanged.

    Raises
    ------
    ValueError
        If ``name`` is already registered.
    """
    def register(add_parser):
        if name in _commands:
            raise ValueError(f"command '{name}' is registered twice")
        _commands[name] = add_parser
        return add_parser

    return register


def exit_code(error: BaseException) -> int | None:
    """The exit code :data:`EXIT_CODES` gives ``error``, or None if it is not a handled error."""
    for cls in type(error).__mro__:
        if cls in EXIT_CODES:
            return EXIT_CODES[cls]
    return None


def error_message(error: BaseException) -> str:
    """One line describing a handled error (whitespace and newlines collapsed)."""
    if isinstance(error, KeyboardInterrupt):
        text = "interrupted"
    elif isinstance(error, OSError) and not isinstance(error, GaitoptError) and error.strerror:
        where = error.filename if error.filename is not None else None
        text = f"{where}: {error.strerror}" if where is not None else error.strerror
    else:
        text = str(error) or type(error).__name__
    return " ".join(text.split())


def build_parser() -> argparse.ArgumentParser:
    """The argument parser with every registered subcommand."""
    from . import __version__

    parser = argparse.ArgumentParser(
        prog=PROG,
        description="Gait programs and the optimal distribution of driving forces of walking machines "
                    "with three-joint legs.")
    parser.add_argument("--version", action="version", version=f"{PROG} {__version__}")
    parser.add_argument("--traceback", action="store_true",
                        help="show the full traceback of errors (for debugging)")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add_parser in _commands.values():
        add_parser(sub)
    return parser


def main(argv=None) -> int:
    """Run the command line.

    Parameters
    ----------
    argv : list of str, optional
        The arguments after the program name (default ``sys.argv[1:]``).

    Returns
    -------
    int
        The exit code: 0 on success, see :data:`EXIT_CODES` for errors, 2 for usage errors.
    """
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except SystemExit as e:  # usage error (2) or --help/--version (0): argparse has printed it
        return e.code if isinstance(e.code, int) else (0 if e.code is None else 2)
    if getattr(args, "run", None) is None:
        parser.print_usage(sys.stderr)
        print(f"{PROG}: error: a command is required (one of: {', '.join(_commands)})", file=sys.stderr)
        return 2
    try:
        code = args.run(args)
        sys.stdout.flush()
    except BrokenPipeError:  # e.g. `gaitopt check x.toml | head`: not an error of ours
        _silence_stdout()
        return 1
    except (Exception, KeyboardInterrupt) as e:
        code = exit_code(e)
        if code is None or args.traceback:
            raise
        print(f"{PROG}: error: {error_message(e)}", file=sys.stderr)
        return code
    return 0 if code is None else int(code)


def _silence_stdout():
    """Point the stdout descriptor at /dev/null so that the interpreter's final flush cannot fail."""
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):
        pass


# --------------------------------------------------------------------------- helpers

def write_atomic(path, text: str) -> None:
    """Write ``text`` to ``path`` through a temporary file in the same directory and ``os.replace``.

    The file gets the usual permissions (0666 less the umask); a failed write
    leaves ``path`` as it was.

    Raises
    ------
    GaitoptError
        If the file cannot be written, naming it.
    """
    path = Path(path)
    directory = path.parent if str(path.parent) else Path(".")
    try:
        fd, tmp = tempfile.mkstemp(dir=directory, prefix=f".{path.name}.", suffix=".part")
    except OSError as e:
        raise GaitoptError(f"cannot write the file ({e.strerror})", file=path) from None
    try:
        with os.fdopen(fd, "w", encoding="utf-8") as f:
            f.write(text)
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except OSError as e:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise GaitoptError(f"cannot write the file ({e.strerror})", file=path) from None


def _console():
    """A rich console on the current stdout; wide when stdout is not a terminal so that nothing is cut."""
    from rich.console import Console

    tty = sys.stdout.isatty()
    return Console(file=sys.stdout, width=None if tty else 160, highlight=False, markup=False,
                   soft_wrap=False, color_system="auto" if tty else None)


def _num(v, unit: str = "") -> str:
    if v is None:
        return "-"
    return f"{v:.6g}" + (f" {unit}" if unit else "")


def _vec(v, digits: int = 4) -> str:
    v = [float(x) for x in v]
    tiny = 1e-12 * max([abs(x) for x in v] + [1.0])
    return "(" + ", ".join(f"{(0.0 if abs(x) < tiny else x):.{digits}g}" for x in v) + ")"


def _com_at_zero(machine):
    """Whole-machine centre of mass [m] at q = 0 with the body frame at the world origin (so in body axes)."""
    import numpy as np

    from .kinematics import kinematics_function, state_size

    x = np.zeros(state_size(machine.n_legs))
    x[3:12] = np.eye(3).reshape(-1, order="F")
    kin = kinematics_function(machine)
    out = kin(x=x)
    link_com = np.asarray(out["link_com"])  # (3, 3N), column 3 j + i
    body_com = np.asarray(out["body_com"]).reshape(-1)
    masses = np.array([k.mass for leg in machine.legs for k in leg.links])
    total = machine.body.mass * body_com + link_com @ masses
    return total / machine.total_mass


def _machine_summary(console, machine, source) -> None:
    from rich.table import Table

    com = _com_at_zero(machine)
    rows = [("machine", f"{machine.name}  (from {source})"),
            ("legs", f"{machine.n_legs}: {', '.join(machine.leg_names)}"),
            ("total mass", _num(machine.total_mass, "kg")),
            ("body mass", f"{_num(machine.body.mass, 'kg')}  (link '{machine.body.name}')"),
            ("CoM at q = 0", f"{_vec(com)} m in the body frame"),
            ("gravity", f"{_vec(machine.gravity)} m/s^2")]
    for label, value in rows:
        console.print(f"{label:<14}{value}")
    console.print()

    legs = Table(title="Legs and joints", title_justify="left", show_lines=False)
    for name, justify in (("leg", "left"), ("mass [kg]", "right"), ("joint", "left"), ("kind", "left"),
                          ("axis", "left"), ("lower", "right"), ("upper", "right"),
                          ("velocity", "right"), ("effort", "right"), ("foot [m]", "left")):
        legs.add_column(name, justify=justify, no_wrap=True)
    for leg in machine.legs:
        for i, j in enumerate(leg.joints):
            legs.add_row(leg.name if i == 0 else "", _num(leg.mass) if i == 0 else "", j.name, j.kind,
                         _vec(j.axis), _num(j.lower), _num(j.upper), _num(j.velocity), _num(j.effort),
                         _vec(leg.foot) if i == 0 else "", end_section=(i == 2))
    console.print(legs)
    console.print("limits: lower/upper in rad (revolute) or m (prismatic), velocity in rad/s or m/s, "
                  "effort in N m or N; '-' means none")

    inertia = Table(title="Inertias (about the CoM, link axes)", title_justify="left")
    for name, justify in (("link", "left"), ("mass [kg]", "right"), ("CoM [m]", "left"),
                          ("ixx", "right"), ("iyy", "right"), ("izz", "right"),
                          ("ixy", "right"), ("ixz", "right"), ("iyz", "right")):
        inertia.add_column(name + (" [kg m^2]" if name == "ixx" else ""), justify=justify, no_wrap=True)
    for link in (machine.body,) + tuple(k for leg in machine.legs for k in leg.links):
        I = link.inertial.inertia
        inertia.add_row(link.name, _num(link.mass), _vec(link.inertial.com),
                        *(_num(I[a][b]) for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))))
    console.print(inertia)


def _other_tables(path: Path) -> list:
    """Top-level keys of a TOML file besides ``machine`` (the file is known to parse)."""
    import tomllib

    if path.suffix.lower() != ".toml":
        return []
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    return [k for k in doc if k != "machine"]


def _problem_module():
    """``gaitopt.problem`` if this gaitopt has it, else None (an import error inside it propagates)."""
    import importlib

    name = f"{__package__}.problem"
    try:
        return importlib.import_module(name)
    except ModuleNotFoundError as e:
        if e.name == name:
            return None
        raise


# --------------------------------------------------------------------------- check

@command("check")
def _add_check(subparsers):
    p = subparsers.add_parser(
        "check", help="validate a machine or problem file and print a summary",
        description="Validate FILE (a problem TOML, a machine TOML or a URDF) and print the machine: "
                    "masses, centre of mass, gravity, legs and joints with their limits, inertias. "
                    "For a problem file the rest of the problem is validated too when this gaitopt "
                    "can read problems.")
    p.add_argument("file", type=Path, metavar="FILE", help="a .toml problem or machine file, or a .urdf")
    p.set_defaults(run=_run_check)
    return p


def _run_check(args) -> int:
    from .io import load_machine

    path = args.file
    try:
        others = _other_tables(path) if path.suffix.lower() == ".toml" and path.is_file() else []
    except (ValueError, UnicodeDecodeError):  # malformed TOML: the machine reader reports it with its line
        others = []
    problem, problem_mod = None, None
    if others:
        problem_mod = _problem_module()
        if problem_mod is not None:
            problem = problem_mod.load_problem(path)
    machine = getattr(problem, "machine", None) or load_machine(path)
    console = _console()
    _machine_summary(console, machine, path)
    if others:
        console.print()
        if problem is not None:
            describe = getattr(problem, "describe", None)
            text = describe() if callable(describe) else None
            if isinstance(text, str) and text:
                console.print(text, markup=False, highlight=False)
            console.print(f"problem: valid ({', '.join('[' + k + ']' for k in others)} checked)", markup=False)
        else:
            console.print(f"note: tables {', '.join('[' + k + ']' for k in others)} were not validated "
                          "(this gaitopt cannot read problems yet); the [machine] table is valid", markup=False)
    return 0


# --------------------------------------------------------------------------- export-urdf

@command("export-urdf")
def _add_export_urdf(subparsers):
    p = subparsers.add_parser(
        "export-urdf", help="write the machine of a file as URDF",
        description="Read the machine of FILE (a problem or machine TOML, or a URDF) and write it as "
                    "URDF, with gravity and leg names kept in a <gaitopt> element.")
    p.add_argument("file", type=Path, metavar="FILE", help="a .toml problem or machine file, or a .urdf")
    p.add_argument("-o", "--output", metavar="OUT", default=None,
                   help="output file (written atomically); default or '-': stdout")
    p.set_defaults(run=_run_export_urdf)
    return p


def _run_export_urdf(args) -> int:
    from .io import load_machine

    text = load_machine(args.file).to_urdf()
    if args.output in (None, "-"):
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    else:
        write_atomic(args.output, text)
    return 0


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
    console.print(t)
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

    from .errors import SolveError
    from .problem import load_problem
    from .solver import Solver

    problem = load_problem(args.problem, args.overrides)
    err = Console(stderr=True)
    quiet = args.quiet or not err.is_terminal

    def progress(it, f, inf):
        if not quiet:
            err.print(f"  iter {it:4d}  objective {f:.6e}  infeasibility {inf:.2e}", highlight=False)

    if not quiet:
        err.print(f"building the NLP of {problem.name} ...", highlight=False)
    solver = Solver(problem, progress=progress)
    sol = solver.solve()
    console = Console()
    _print_solution(console, sol)
    if not sol.success:
        console.print(sol.report(), markup=False, highlight=False)
        first = sol.violations[0] if sol.violations else None
        where = (f"; worst: {first['what']} violated by {first['amount']:.3g} {first.get('unit', '')} at "
                 f"t={first['time']:.4g} s" if first else "")
        raise SolveError(f"{problem.name}: no valid result ({sol.status}){where}; nothing was written")
    out = sol.save(_result_dir(args, problem), plots=not args.no_plots)
    console.print(f"result written to {out}", markup=False, highlight=False)
    return 0


def _run_analyze(args) -> int:
    from rich.console import Console

    from .problem import load_problem
    from .solver import analyze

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
    from .animation import stick_figure_gif
    from .plots import save_all
    from .result import load_result

    res = load_result(args.result)
    paths = save_all(res, args.result)
    if not args.no_animation:
        paths.append(stick_figure_gif(res, Path(args.result) / "animation.gif"))
    for p in paths:
        print(p)
    return 0


# --------------------------------------------------------------------------- sweep

@command("sweep")
def _add_sweep(subparsers):
    p = subparsers.add_parser(
        "sweep", help="solve a problem over a grid of parameter values (in parallel, resumable)",
        description="Solve PROBLEM at every point of a grid of dotted-key values (the keys --set takes) and "
                    "write one result folder per point, summary.csv and plots into the sweep folder. "
                    "Rerunning the same command resumes: complete and failed points are skipped.")
    p.add_argument("problem", type=Path, metavar="PROBLEM", help="a problem .toml file")
    p.add_argument("--vary", action="append", default=[], metavar="KEY=SPEC",
                   help="a swept key: SPEC is start:stop:count (inclusive) or a comma list, e.g. "
                        "gait.speed=0.05:0.2:4 or constraints.mu=0.4,0.6; repeat for a grid")
    p.add_argument("--zip", action="store_true", help="zip the ranges (equal lengths) instead of their product")
    p.add_argument("--workers", type=int, default=None, metavar="N",
                   help="local worker processes (default: the number of CPUs)")
    p.add_argument("--scheduler", default=None, metavar="ADDRESS",
                   help="run on a Dask cluster, e.g. tcp://host:8786 (the workers must see the sweep folder)")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="sweep folder (default results/sweeps/<problem>_<keys>/)")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a value of the problem file for every point")
    p.add_argument("--warm-start", action="store_true",
                   help="start each point from the nearest solved point with the same NLP structure")
    p.add_argument("--retry-failed", action="store_true", help="solve the points that failed before again")
    p.add_argument("--point-plots", action="store_true", help="also write the plots of every point's folder")
    p.add_argument("--no-plots", action="store_true", help="skip the sweep plots")
    p.add_argument("--quiet", action="store_true", help="no progress display")
    p.set_defaults(run=_run_sweep)
    return p


def _run_sweep(args) -> int:
    from .errors import SweepError
    from .problem import load_problem
    from .sweep import parse_vary, sweep

    grid = parse_vary(args.vary)
    if args.workers is not None and args.workers < 1:
        raise SweepError(f"--workers must be >= 1, got {args.workers}")
    problem = load_problem(args.problem, args.overrides)
    client = None
    if args.scheduler:
        try:
            from distributed import Client
        except ImportError:
            raise SweepError("--scheduler needs dask.distributed: pip install 'gaitopt[dask]'") from None
        try:
            client = Client(args.scheduler, timeout="20s")
        except (OSError, ValueError) as e:
            raise SweepError(f"cannot connect to the Dask scheduler {args.scheduler}: {e}") from None
    try:
        res = sweep(problem, grid, executor=client, out=args.out, warm_start=args.warm_start,
                    progress=not args.quiet and sys.stderr.isatty(), zip=args.zip, workers=args.workers,
                    retry_failed=args.retry_failed, point_plots=args.point_plots, plots=not args.no_plots)
    finally:
        if client is not None:
            client.close()
    st = res.stats
    print(f"sweep {res.directory}: {len(res.points)} points, {res.n_solved} solved, {res.n_failed} failed; "
          f"this run: {st['solved']} solved, {st['failed']} failed, {st['skipped']} skipped, "
          f"{st['builds']} NLP builds, {st.get('wall_time', 0.0):.1f} s")
    print(f"summary: {res.directory / 'summary.csv'}")
    for path in res.plots:
        print(f"plot: {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
