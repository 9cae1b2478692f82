"""The ``export`` command: the plan of a result at a controller's rate."""
from __future__ import annotations

from pathlib import Path

from .core import command, derived_folder


def _make_folder(folder: Path) -> None:
    from ..errors import GaitoptError

    if folder.exists() and not folder.is_dir():
        raise GaitoptError("exists and is not a directory (give -o OUT)", file=folder)
    try:
        folder.mkdir(exist_ok=True)
    except OSError as e:
        raise GaitoptError(f"cannot create the folder ({e.strerror}); give -o OUT", file=folder) from None


@command("export")
def _add_export(subparsers):
    p = subparsers.add_parser(
        "export", help="write the plan at a controller's rate (CSV, NPZ or JSON)",
        description="Evaluate the plan of RESULT_DIR at RATE samples per second (the body from the interval's "
                    "integration, the joints from the feet by inverse kinematics, the driving forces from the "
                    "distribution at each instant, stance flags per leg; at a stance switch an instant belongs "
                    "to the new stance set), with every node as two rows at its time, the left limit (the end of "
                    "the interval before it) first, and write it atomically. Columns as in trajectory.csv.")
    p.add_argument("result", type=Path, metavar="RESULT_DIR")
    p.add_argument("--rate", type=float, required=True, metavar="HZ", help="samples per second [Hz]")
    p.add_argument("--format", dest="fmt", choices=("csv", "npz", "json"), default=None,
                   help="file format (default: from the suffix of -o, else csv)")
    p.add_argument("-o", "--output", type=Path, default=None, metavar="OUT",
                   help="output file (default RESULT_DIR.export/plan_<RATE>hz.<format>, a folder beside the "
                        "result: the result folder itself is never written to)")
    p.set_defaults(run=_run_export)
    return p


def _run_export(args) -> int:
    from ..results.export import write_export
    from ..results.result import load_result

    res = load_result(args.result)
    fmt = args.fmt or (args.output.suffix.lstrip(".").lower() if args.output is not None
                       and args.output.suffix.lstrip(".").lower() in ("csv", "npz", "json") else "csv")
    if args.output is not None:
        out = args.output
    else:
        folder = derived_folder(args.result, "export")
        _make_folder(folder)
        out = folder / f"plan_{args.rate:g}hz.{fmt}"
    path = write_export(res, out, args.rate, fmt)
    print(f"plan at {args.rate:g} Hz written to {path}")
    return 0
