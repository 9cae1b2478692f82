"""The ``check`` and ``export-urdf`` commands."""
from __future__ import annotations

import sys
from pathlib import Path

from .core import command, console as make_console, num, vec, write_atomic


def _com_at_zero(machine):
    """Whole-machine centre of mass [m] at q = 0 with the body frame at the world origin (so in body axes)."""
    import numpy as np

    from ..mechanics.kinematics import kinematics_function, state_size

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


# --------------------------------------------------------------------------- check

@command("check")
def _add_check(subparsers):
    p = subparsers.add_parser(
        "check", help="validate a machine or problem file and print a summary",
        description="Validate FILE (a problem TOML, a machine TOML or a URDF) and print the machine: "
                    "masses, centre of mass, gravity, legs and joints with their limits, inertias. "
                    "For a problem file the rest of the problem is validated too.")
    p.add_argument("file", type=Path, metavar="FILE", help="a .toml problem or machine file, or a .urdf")
    p.set_defaults(run=_run_check)
    return p


def _run_check(args) -> int:
    from ..machine.load import load_machine

    path = args.file
    try:
        others = _other_tables(path) if path.suffix.lower() == ".toml" and path.is_file() else []
    except (ValueError, UnicodeDecodeError, RecursionError):  # malformed TOML: the reader reports it
        others = []
    problem = None
    if others:
        from ..optimize.problem import load_problem

        problem = load_problem(path)
    machine = getattr(problem, "machine", None) or load_machine(path)
    console = make_console()
    _machine_summary(console, machine, path)
    if others:
        console.print()
        console.print(problem.describe(), markup=False, highlight=False)
        console.print(f"problem: valid ({', '.join('[' + k + ']' for k in others)} checked)", markup=False)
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
    from ..machine.load import load_machine

    from ..machine.urdf_writer import machine_to_urdf

    text = machine_to_urdf(load_machine(args.file))
    if args.output in (None, "-"):
        sys.stdout.write(text if text.endswith("\n") else text + "\n")
    else:
        write_atomic(args.output, text)
    return 0
