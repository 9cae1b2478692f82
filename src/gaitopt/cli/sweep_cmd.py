"""The ``sweep`` command."""
from __future__ import annotations

import sys
from pathlib import Path

from .core import command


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
    from ..errors import SweepError
    from ..optimize.problem import load_problem
    from ..sweeps.engine import parse_vary, sweep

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
    progress = False if args.quiet else (True if sys.stderr.isatty() else plain_progress())
    try:
        res = sweep(problem, grid, executor=client, out=args.out, warm_start=args.warm_start,
                    progress=progress, zip=args.zip, workers=args.workers,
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


def plain_progress():
    """A progress callable for a non-terminal stderr: one plain line per finished point."""
    seen = {"done": None}

    def report(state):
        if state["done"] != seen["done"]:
            seen["done"] = state["done"]
            print(f"sweep: {state['done']}/{state['total']} points done, {state['failed']} failed, "
                  f"{state['running']} running", file=sys.stderr, flush=True)

    return report
