"""The ``check`` and ``export-urdf`` commands."""
from __future__ import annotations

import sys
from pathlib import Path

from .core import command, console as make_console, num, vec, write_atomic


def _com_at_zero(machine):
    """Whole-machine centre of mass [m] at q = 0 with the body frame at the world origin (so in body axes)."""
    import numpy as np

    from ..mechanics.kinematics import kinematics_function
    from ..mechanics.state import State

    x = State.at_rest(np.zeros((machine.n_legs, 3))).to_vector()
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
            ("total mass", num(machine.total_mass, "kg")),
            ("body mass", f"{num(machine.body.mass, 'kg')}  (link '{machine.body.name}')"),
            ("CoM at q = 0", f"{vec(com)} m in the body frame"),
            ("gravity", f"{vec(machine.gravity)} m/s^2")]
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
            legs.add_row(leg.name if i == 0 else "", num(leg.mass) if i == 0 else "", j.name, j.kind,
                         vec(j.axis), num(j.lower), num(j.upper), num(j.velocity), num(j.effort),
                         vec(leg.foot) if i == 0 else "", end_section=(i == 2))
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
        inertia.add_row(link.name, num(link.mass), vec(link.inertial.com),
                        *(num(I[a][b]) for a, b in ((0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2))))
    console.print(inertia)


def _other_tables(path: Path) -> list:
    """Top-level keys of a TOML file besides ``machine`` (the file is known to parse)."""
    import tomllib

    if path.suffix.lower() != ".toml":
        return []
    with open(path, "rb") as f:
        doc = tomllib.load(f)
    return [k for k in doc if k != "machine"]


def _checked_text(path: Path) -> str:
    """The top-level keys of the problem file checked, in file order: ``name, [machine], [gait], ...``
    (tables bracketed; ``machine = "file"`` is the [machine] table of that file)."""
    import tomllib

    with open(path, "rb") as f:
        doc = tomllib.load(f)
    return ", ".join(f"[{k}]" if isinstance(v, dict) or k == "machine" else k for k, v in doc.items())


# --------------------------------------------------------------------------- check

@command("check")
def _add_check(subparsers):
    p = subparsers.add_parser(
        "check", help="validate a machine or problem file and print a summary",
        description="Validate FILE (a problem TOML, a machine TOML or a URDF) and print the machine: "
                    "masses, centre of mass, gravity, legs and joints with their limits, inertias. "
                    "For a problem file the rest of the problem is validated too.")
    p.add_argument("file", type=Path, metavar="FILE", help="a .toml problem or machine file, or a .urdf")
    p.add_argument("--set", dest="overrides", action="append", default=[], metavar="KEY=VALUE",
                   help="override a value of the file by its dotted key, as solve does (e.g. gait.speed=0.2); "
                        "a machine file takes machine.* keys")
    p.set_defaults(run=_run_check)
    return p


def _run_check(args) -> int:
    from ..machine.load import load_machine

    path = args.file
    try:
        others = _other_tables(path) if path.suffix.lower() == ".toml" and path.is_file() else []
    except (ValueError, UnicodeDecodeError, RecursionError):  # malformed TOML: the reader reports it
        others = []
    overrides = list(args.overrides)
    if overrides and not others:
        machine = _machine_with_overrides(path, overrides)
    else:
        machine = None
    problem = None
    if others:
        from ..optimize.problem import load_problem

        problem = load_problem(path, overrides) if overrides else load_problem(path)
    machine = machine or getattr(problem, "machine", None) or load_machine(path)
    console = make_console()
    _machine_summary(console, machine, path)
    if others:
        console.print()
        console.print(problem.describe(), markup=False, highlight=False)
        console.print(f"problem: valid ({_checked_text(path)} checked"
                      + (f"; with {len(overrides)} --set override{'s' if len(overrides) > 1 else ''}"
                         if overrides else "") + ")", markup=False)
    return 0


def _machine_with_overrides(path: Path, overrides: list):
    """The machine of a machine file (TOML) with ``machine.*`` overrides applied; other files refuse --set."""
    import tomllib

    from ..errors import ProblemFileError
    from ..machine.load import load_machine, resolve_machine
    from ..optimize.problem import apply_overrides

    if path.suffix.lower() != ".toml":
        raise ProblemFileError("--set applies to the keys of a TOML problem or machine file, not to a "
                               f"{path.suffix or 'extensionless'} file; write the machine as a problem file's "
                               "[machine] table (machine.urdf = ...) to override its keys", file=path)
    load_machine(path)  # the file as it is: its own errors first, named as usual
    for item in overrides:
        key = item.split("=", 1)[0].strip()
        if "=" in item and key.split(".")[0] != "machine":  # (no "=": apply_overrides says KEY=VALUE)
            raise ProblemFileError(f"a machine file takes --set machine.* keys only, got {key!r}; the other keys "
                                   "belong to a problem file", file=path, key=key)
    with open(path, "rb") as f:
        raw = tomllib.load(f)
    raw = apply_overrides(raw, overrides, path)
    return resolve_machine(raw["machine"], path)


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
    from ..machine.load import load_machine

    from ..machine.urdf_writer import machine_to_urdf

    machine = load_machine(args.file)
    text = machine_to_urdf(machine)
    if args.output in (None, "-"):
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    else:
        write_atomic(args.output, text)
        print(f"machine {machine.name} ({machine.n_legs} legs) written as URDF to {args.output}")
    return 0
