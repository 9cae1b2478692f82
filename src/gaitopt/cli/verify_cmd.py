"""The ``verify`` command: the dense check of a result folder (does the plan hold between its nodes?)."""
from __future__ import annotations

from pathlib import Path

from .core import command, passes_text


@command("verify")
def _add_verify(subparsers):
    p = subparsers.add_parser(
        "verify", help="check a result's plan at many instants between its nodes",
        description="Evaluate the plan of RESULT_DIR at SAMPLES instants of every shooting interval and on "
                    "both sides of every node and stance switch (body from the interval's integration, feet from the "
                    "program, joints by inverse kinematics, the optimal distribution at each instant) and "
                    "report the worst friction usage, normal force, joint positions, velocities and efforts "
                    "against their limits, body height and tilt against their bounds, the motion conditions "
                    "of supports of fewer than three feet and how far a leg misses its foothold, with time and "
                    "amount. Exit 0 when every bound holds within the tolerance, 1 when one does not.")
    p.add_argument("result", type=Path, metavar="RESULT_DIR")
    p.add_argument("--samples", type=int, default=10, metavar="N",
                   help="instants per shooting interval (default 10)")
    p.add_argument("--tol", type=float, default=None, metavar="TOL",
                   help="relative tolerance (default: the problem's solver.dense_tol, else 0.01)")
    p.set_defaults(run=_run_verify)
    return p


def _run_verify(args) -> int:
    from ..errors import GaitoptError, SolveError
    from ..results.checks import dense_check
    from ..results.result import load_result

    if args.samples < 1:
        raise GaitoptError(f"--samples must be an integer >= 1, got {args.samples}")
    res = load_result(args.result)
    tol = args.tol
    if tol is None:
        tol = res.summary.get("dense_check", {}).get("tol", 0.01)
    check = dense_check(res, args.samples, tol)
    print(check.report())
    if not check.holds:
        worst = check.violations[0]
        raise SolveError(f"{args.result}: the plan does not hold between its nodes: {passes_text(worst)}")
    return 0
