"""The shipped quadruped dynamic and terrain problems copied onto other robots of example-robot-data (test data,
shared by tests/test_cross_robot.py and benchmarks/cross_robot.py).

A copy changes what docs/your-own-robot.md tells a user to change to take a problem onto their own robot, and
nothing else: the URDF (``machine.urdf``), the problem's ``name`` and the nominal posture ``gait.nominal_q``.
The stride, step height, cycle, bounds, cost and solver settings stay those of the A1 file. The body height
follows from ``nominal_q`` (its default, the mean depth of the nominal feet), as it does in the A1 files.

The postures (found with :func:`gaitopt.gait.ik.LegIK.feet`, forward kinematics of each robot as gaitopt loads
it): the feet straight under the hips (the foot's x and y those of the leg stretched straight down, q = 0, the
hip abduction at 0) with the knees bent to a depth of about 0.7 of the stretched leg, as the A1 stands at
``[0.0, 0.8, -1.6]`` (0.279 m of 0.400 m). ``nominal_q`` is one triple for every leg or a table per leg and
gaitopt mirrors nothing: on the A1 the same triple suits every leg (its joints' axes are alike on every leg), but
ANYmal, Solo12 and HyQ bend their front knees backwards and their hind knees forwards (the ``standing`` postures
of their SRDF files), with the hind legs' thigh and knee angles of opposite sign, so they need a table per leg.

- ANYmal C (``anymal_c_simple_description/urdf/anymal.urdf``, 52.1 kg, legs LF, RF, LH, RH, 80 N m, 7.5 rad/s):
  front ``[0, 0.73, -1.4]``, hind ``[0, -0.73, 1.4]``: the feet 0.423 m below the hips (0.68 of 0.623 m); its
  thigh (0.285 m) is shorter than its shank, so the thigh angle is not half the knee's.
- Solo12 (``solo_description/robots/solo12.urdf``, 2.5 kg, legs FL, FR, HL, HR): front ``[0, 0.8, -1.6]``, hind
  ``[0, -0.8, 1.6]`` (equal segments of 0.16 m; feet 0.223 m below the hips, 0.70 of 0.32 m). Its URDF gives every
  joint placeholder limits (1000 N m, 1000 rad/s, +-10 rad), kept as they are: ``machine.effort_scale`` cannot
  bring them to the real machine's few N m (its range is [0.01, 100]), so on Solo12 the limits never bind.
- HyQ (``hyq_description/robots/hyq_no_sensors.urdf``, 86.8 kg, legs lf, rf, lh, rh, 150 N m, 12 rad/s): front
  ``[0, 0.8, -1.6]``, hind ``[0, -0.8, 1.6]`` (segments of 0.35 m; feet 0.54 m below the hips, 0.70 of 0.776 m),
  within the joints' limits (the front knees in [-2.44, -0.35], the hind ones in [0.35, 2.44]).

The feet are the URDFs' foot points as gaitopt finds them (``gaitopt check``), the contact at their centre as on
the A1 files (no ``foot_spheres``).
"""
from __future__ import annotations

from pathlib import Path

PROBLEMS_DIR = Path(__file__).resolve().parents[1] / "problems"

#: The shipped quadruped dynamic and terrain problems (file stems in problems/).
PROBLEMS = ("quadruped_trot", "quadruped_pace", "quadruped_bound", "quadruped_pronk", "quadruped_gallop",
            "quadruped_rotary_gallop", "quadruped_trot_start_stop", "quadruped_slope", "quadruped_crawl")


def _legs(front, hind, names):
    """A ``gait.nominal_q`` table: ``front`` for the front legs, ``hind`` for the hind ones (``names`` = front
    names, hind names)."""
    f, h = names
    return "{" + ", ".join([f"{n} = {list(front)}" for n in f] + [f"{n} = {list(hind)}" for n in h]) + "}"


#: robot -> (URDF, nominal_q as a TOML value)
ROBOTS = {
    "anymal_c": ("example-robot-data:anymal_c_simple_description/urdf/anymal.urdf",
                 _legs((0.0, 0.73, -1.4), (0.0, -0.73, 1.4), (("LF", "RF"), ("LH", "RH")))),
    "solo12": ("example-robot-data:solo_description/robots/solo12.urdf",
               _legs((0.0, 0.8, -1.6), (0.0, -0.8, 1.6), (("FL", "FR"), ("HL", "HR")))),
    "hyq": ("example-robot-data:hyq_description/robots/hyq_no_sensors.urdf",
            _legs((0.0, 0.8, -1.6), (0.0, -0.8, 1.6), (("lf", "rf"), ("lh", "rh")))),
}

#: Every (robot, problem) pair.
CASES = [(r, p) for r in ROBOTS for p in PROBLEMS]


def overrides(robot: str, problem: str) -> list:
    """The ``--set`` overrides that copy problems/<problem>.toml onto ``robot``."""
    urdf, q = ROBOTS[robot]
    return [f'machine.urdf="{urdf}"', f'name="{problem}-{robot}"', f"gait.nominal_q={q}"]


def problem_file(problem: str) -> Path:
    return PROBLEMS_DIR / f"{problem}.toml"


def load(robot: str, problem: str, *extra):
    """The copy as a :class:`gaitopt.optimize.problem.Problem` (``extra``: further overrides)."""
    from gaitopt.optimize.problem import load_problem

    return load_problem(problem_file(problem), overrides(robot, problem) + list(extra))
