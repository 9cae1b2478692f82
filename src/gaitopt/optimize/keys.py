"""The keys of a problem file: the one declaration of their type, unit, range, default and meaning.

:data:`KEYS` is the single table of every key of a problem file (top level,
``[gait]``, ``[terrain]``, ``[constraints]``, ``[cost]``, ``[solver]``, and the keys of ``[machine]`` that vary
the machine: ``machine.payload.mass``, ``machine.scale.femur``, ... (:mod:`gaitopt.machine.variation`); the
keys that describe a machine are those of :mod:`gaitopt.machine.toml_io`). Everything
else about the keys is derived from it:

- :data:`TABLES` and :data:`DEFAULTS` (the keys of every table, the defaults filled in), which
  :mod:`gaitopt.optimize.problem` reads files with; :data:`MACHINE_KEYS`, the machine's variation keys;
- the defaults of :class:`gaitopt.optimize.settings.Settings`;
- the domains :data:`FORMULATIONS`, :data:`BODY_ACCELERATIONS` and :data:`HESSIANS` (the choices of their
  keys); the gait layer's own domains (:data:`gaitopt.gait.terrain.TERRAIN_KINDS`,
  :data:`gaitopt.gait.schedule.NODE_SPACINGS`, :data:`gaitopt.gait.startstop.BOUNDARIES`) are the choices of
  theirs;
- :data:`STRUCTURAL`: the keys whose value shapes the NLP (:meth:`gaitopt.optimize.problem.Problem.structure_key`,
  the sweeps' grouping of points);
- the key tables of ``docs/problem-files.md`` (:func:`write_docs`;
  ``python -m gaitopt.optimize.keys --write-docs docs/problem-files.md``).

Problem files, ``--set`` overrides and ``--vary`` values are all checked through it by
:func:`check_value` before any work is done:

- booleans are not numbers and numbers are not booleans;
- an integer key takes integers only (``5``, not ``5.5``, ``5.0`` or ``nan``);
- every number is finite and within the key's range;
- arrays and tables hold numbers (not nested arrays, not booleans) where numbers belong.

Sizes are bounded too: :data:`MAX_NODES` points (shooting nodes and sub-instants) and
:data:`MAX_VARIABLES` NLP variables per problem (:func:`check_size`),
:data:`MAX_SWEEP_POINTS` points per sweep, :data:`MAX_DEPTH` levels of
nested arrays and tables in any value.
"""
from __future__ import annotations

import dataclasses
import math
import re
import sys
from dataclasses import dataclass
from typing import Any

from ..errors import ProblemFileError
from ..gait.schedule import NODE_SPACINGS
from ..gait.startstop import BOUNDARIES
from ..gait.terrain import TERRAIN_KINDS, Flat, Step
from ..machine.variation import (LIMIT_SCALE_RANGE, PAYLOAD_BOX, PAYLOAD_INERTIA_RANGE, PAYLOAD_MASS_RANGE,
                                 PAYLOAD_POSITION_RANGE, SCALE_RANGE, SEGMENTS)

__all__ = ["Key", "KEYS", "TABLES", "DEFAULTS", "FILLED_TABLES", "MACHINE_KEYS", "STRUCTURAL", "FORMULATIONS", "BODY_ACCELERATIONS",
           "HESSIANS", "MAX_NODES", "MAX_VARIABLES", "MAX_SWEEP_POINTS", "MAX_DEPTH", "check_value", "check_number",
           "check_bool", "check_name", "check_depth", "check_size", "variables_per_node", "key_reference",
           "structural_keys", "is_structural", "key_table", "write_docs"]

#: Largest number of points of one problem: shooting nodes and their sub-instants (nodes per phase x phases per
#: cycle x cycles x (1 + sub-instants)).
MAX_NODES = 5000
#: Largest (estimated) number of NLP variables of one problem.
MAX_VARIABLES = 500_000
#: Largest number of points of one sweep (the product of the ``--vary`` counts, or the zipped length).
MAX_SWEEP_POINTS = 10_000
#: Deepest nesting of arrays and inline tables in any value of a problem file.
MAX_DEPTH = 16


@dataclass(frozen=True)
class Key:
    """One key of a problem file.

    Attributes
    ----------
    name : str
        Dotted key, e.g. ``"gait.cycle_time"`` (no dot: a top-level key).
    kind : str
        ``"int"``, ``"float"``, ``"bool"``, ``"str"``, ``"array"`` (of numbers), ``"table"``, or several
        joined by ``"|"`` (e.g. ``"str|float|table"``).
    unit : str
        SI unit of the numbers ("" for none); error messages name it.
    low, high : float or None
        Allowed range of every number of the value (None: unbounded on that side).
    default : object
        The value taken when the key is absent (None: required, or derived as the description says).
    description : str
        One line.
    low_open, high_open : bool
        Whether the range excludes ``low`` / ``high``.
    choices : tuple
        Allowed strings, if the value may be a string from a fixed set (empty: any string).
    structural : bool
        Whether the key's value shapes the NLP (its variables, constraints, units) or is baked into the
        IPOPT instance (its options), so that a solver built for one value cannot solve a problem with
        another: part of :meth:`gaitopt.optimize.problem.Problem.structure_key`. A key that is not
        structural is a number of the same NLP (a parameter, a bound or the initial guess) or is read
        after the solve.
    meaning : str
        What the documentation says of the key (markdown; default: ``description``).
    default_text, allowed_text, unit_text : str
        The documentation's default, allowed values and unit where the rendering of ``default``, of the
        kind, range and choices, or of ``unit`` is not enough (:meth:`default_cell`, :meth:`allowed_cell`,
        :meth:`unit_cell`). ``allowed_text`` may hold ``{range}``, ``{low}`` and ``{high}``, replaced by
        the key's range.
    """

    name: str
    kind: str
    unit: str
    low: float | None
    high: float | None
    default: Any
    description: str
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    structural: bool = False
    meaning: str = ""
    default_text: str = ""
    allowed_text: str = ""
    unit_text: str = ""

    @property
    def table(self) -> str:
        """The table the key belongs to (``"gait"``, ...; ``""`` for a top-level key)."""
        return self.name.split(".", 1)[0] if "." in self.name else ""

    @property
    def field(self) -> str:
        """The key's name inside its table (``"cycle_time"``)."""
        return self.name.rsplit(".", 1)[-1]

    def range_text(self) -> str:
        """The range in interval notation, e.g. ``(0, 60]``; "" when unbounded."""
        if self.low is None and self.high is None:
            return ""
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        return ("(" if self.low_open or self.low is None else "[") + f"{lo}, {hi}" + \
            (")" if self.high_open or self.high is None else "]")

    def kinds(self) -> tuple:
        """The kinds of value the key takes (``kind`` split at ``"|"``)."""
        return tuple(self.kind.split("|"))

    # -- the documentation's cells ---------------------------------------------------------------------------
    def unit_cell(self) -> str:
        """The unit column: ``unit_text``, else ``unit``, else ``1`` for a number and ``-`` for the rest."""
        if self.unit_text or self.unit:
            return self.unit_text or self.unit
        return "1" if set(self.kinds()) <= {"int", "float"} else "-"

    def default_cell(self) -> str:
        """The default column: ``default_text``, else ``default`` rendered (``-`` for none)."""
        if self.default_text:
            return self.default_text
        return _render(self.default)

    def allowed_cell(self) -> str:
        """The allowed-values column: ``allowed_text`` (its ``{range}``, ``{low}``, ``{high}`` filled in), else
        the kind, range and choices (``integer in [1, 200]``, ``"uniform"``, ``"cosine"``, ``true, false``)."""
        if self.allowed_text:
            text = self.allowed_text.replace("{range}", self.range_text())
            return text.replace("{low}", f"{self.low:g}" if self.low is not None else "-inf").replace(
                "{high}", f"{self.high:g}" if self.high is not None else "inf")
        rng = self.range_text()
        words = {"int": f"integer in {rng}" if rng else "integer", "float": rng or "number",
                 "bool": "true, false", "array": f"numbers in {rng}" if rng else "array", "table": "table",
                 "str": ", ".join(f'`"{c}"`' for c in self.choices) if self.choices else "string"}
        return "; ".join(words[k] for k in self.kinds())

    def meaning_cell(self) -> str:
        """The meaning column: ``meaning``, else the one-line ``description``."""
        return self.meaning or (self.description[:1].upper() + self.description[1:] + ".")


def _render(value) -> str:
    """A default as the documentation shows it: ``-`` (none), ``true``, ``"text"``, ``[1, 0, 0]``, ``0.6``."""
    if value is None:
        return "-"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return f'`"{value}"`'
    if isinstance(value, (list, tuple)):
        return "`[" + ", ".join(f"{v:g}" for v in value) + "]`"
    return repr(value)


def _k(name, kind, unit, rng, default, description, **kw):
    lo, hi = rng if rng is not None else (None, None)
    return Key(name, kind, unit, lo, hi, default, description, **kw)


def _default_of(cls, name):
    """The default of field ``name`` of dataclass ``cls`` (a fact of the layer that defines it)."""
    return next(f.default for f in dataclasses.fields(cls) if f.name == name)


_PI = math.pi
#: Every key of a problem file, by dotted name, in the order of the documentation's tables.
KEYS: dict[str, Key] = {k.name: k for k in (
    _k("name", "str", "", None, None, "result folder name under results/ (a file name, not a path); "
       "default the problem file's stem", default_text="the file's stem",
       meaning="Name of the problem; the default result folder is `results/<name>/` (with `--set` values: "
       "`results/<name>-<6 hex digits>/`, a hash of the overrides, so different overrides never overwrite "
       "each other)."),
    _k("description", "str", "", None, "", "free text", default_text="none", meaning="One line shown in reports."),
    _k("machine", "str|table", "", None, None, "the machine: a [machine] table, or the path of a machine "
       "TOML or URDF relative to the problem file", structural=True, default_text="(required)",
       allowed_text="a `[machine]` table, or a string",
       meaning="The machine. A string names a machine `.toml` file or a `.urdf` file, **relative to the folder "
       "of the problem file** unless absolute, or `\"example-robot-data:<path>\"` for a URDF shipped with the "
       "`example-robot-data` package (e.g. `\"example-robot-data:go1_description/urdf/go1.urdf\"`). If you copy "
       "a problem file elsewhere, copy its machine file along (the error message says where it looked)."),
    # machine: the keys that vary the machine a problem resolves (gaitopt.machine.variation), after it is built;
    # the keys that describe a machine (body, legs, urdf, file, ...) are the [machine] table's (machine.toml_io)
    _k("machine.payload.mass", "float", "kg", PAYLOAD_MASS_RANGE, 0.0, "mass of a rigid payload fixed to the "
       "body, merged into the body link by the parallel-axis theorem", structural=True,
       meaning="A payload fixed to the body: its mass, centre and inertia merged into the body link "
       "(`M = m_b + m`, the centre of mass `(m_b c_b + m p) / M`, the inertia `I_b + m_b X(c_b - c) + I_p + "
       "m X(p - c)` about it, `X(d) = abs(d)^2 1 - d d^T`)."),
    _k("machine.payload.position", "array", "m", PAYLOAD_POSITION_RANGE, None, "the payload's centre in the body "
       "frame; default the body's centre of mass", structural=True,
       default_text="the body link's centre of mass", allowed_text="3 numbers, body frame, within "
       f"{PAYLOAD_BOX:g} x the body's size of its centre of mass",
       meaning=f"The payload's centre of mass. Refused beyond {PAYLOAD_BOX:g} times the body's size (the farthest "
       "hip, a first joint's origin, from the body origin: 0.224 m for the hexapod) from the body's centre of "
       "mass along any body axis."),
    _k("machine.payload.inertia", "array|table", "kg m^2", PAYLOAD_INERTIA_RANGE, None, "the payload's inertia "
       "about its own centre, body axes; default a point mass", structural=True,
       default_text="0 (a point mass)",
       allowed_text="`[ixx, ixy, ixz, iyy, iyz, izz]`, a 3x3 list, or `{ixx=.., ...}`; positive definite",
       meaning="The payload's inertia about its own centre of mass, in body axes (e.g. a uniform box of mass m "
       "and sides a, b, c: `m/12 [b^2+c^2, 0, 0, a^2+c^2, 0, a^2+b^2]`)."),
    *(_k(f"machine.scale.{seg}", "float", "", SCALE_RANGE, 1.0, f"factor of the length of every leg's {seg} "
         f"(segment {i + 1})", structural=True,
         meaning=f"Every leg's segment {i + 1} ({seg}: the link of joint {i + 1}, from its joint to "
         + ("the next joint" if i < 2 else "the foot") + ") stretched by this factor along its length: the "
         + ("next joint's origin" if i < 2 else "foot point") + " in that link's frame, the link's mass (its "
         "linear density kept), its centre of mass along the segment and its inertia with it (see \"Scaling "
         "a segment\" below).") for i, seg in enumerate(SEGMENTS)),
    _k("machine.hip_scale", "array", "", SCALE_RANGE, [1.0, 1.0], "factors of the hips' (first joints' origins') "
       "x and y (and z) in the body frame", structural=True, unit_text="1",
       allowed_text="`[sx, sy]` or `[sx, sy, sz]`, each in {range}",
       meaning="The hips (every first joint's origin in the body frame) scaled along the body's x and y axes "
       "(and z, if given): `[1.2, 1]` makes the body 20 % longer between its front and hind hips. The body's own "
       "mass and inertia are kept."),
    _k("machine.effort_scale", "float|array", "", LIMIT_SCALE_RANGE, 1.0, "factor of the joints' effort limits: "
       "one for every joint, or three (first, second, third joint of every leg)", structural=True, unit_text="1",
       allowed_text="a number, or 3 numbers (first, second, third joint of every leg), in {range}",
       meaning="The joints' effort limits multiplied (a joint without a limit keeps none). With "
       "`cost.weights = \"effort\"` the weights 1/effort^2 change with them, and J* with the weights."),
    _k("machine.velocity_scale", "float|array", "", LIMIT_SCALE_RANGE, 1.0, "factor of the joints' velocity "
       "limits: one for every joint, or three", structural=True, unit_text="1",
       allowed_text="a number, or 3 numbers (first, second, third joint of every leg), in {range}",
       meaning="The joints' velocity limits multiplied (a joint without a limit keeps none)."),
    # gait
    _k("gait.pattern", "str", "", None, None, "named gait: tripod, ripple/tetrapod, wave, crawl, "
       "fast_tripod (6 legs); trot, pace, bound, pronk, gallop/transverse_gallop, rotary_gallop (4 legs); or give "
       "offsets or phases", structural=True,
       default_text="one of `pattern`, `offsets`, `phases` is required",
       allowed_text='`"tripod"`, `"ripple"` (= `"tetrapod"`), `"wave"`, `"fast_tripod"` (6 legs), `"crawl"`, '
       '`"trot"`, `"pace"`, `"bound"`, `"pronk"`, `"gallop"` (= `"transverse_gallop"`), `"rotary_gallop"` (4 legs)',
       meaning="A standard gait; the legs' places (front/rear, left/right) are read from the nominal feet. Gaits "
       "with fewer than three legs down (all but the walks tripod, ripple, wave, crawl) add motion conditions to "
       "the body motion, exact at the nodes; see the README's \"Between the nodes\"."),
    _k("gait.duty_factor", "float", "", (0.01, 0.99), None, "fraction of the cycle each foot stands; required "
       "with offsets", structural=True,
       default_text="the pattern's (tripod 1/2, ripple 2/3, wave 5/6, crawl 3/4)",
       allowed_text="in {range}, at least the pattern's minimum",
       meaning="Fraction of the cycle each leg stands. Required with `offsets`."),
    _k("gait.offsets", "table", "", (0.0, 1.0), None, "phase offset of every leg's touchdown, in cycles, "
       "{leg = offset}", high_open=True, structural=True, unit_text="1 (fraction of the cycle)",
       allowed_text="`{LEG = phase, ...}` for every leg, phases in {range}",
       meaning="A custom gait: each leg lifts off at `phase x cycle_time` and stays up `(1 - duty_factor) x "
       "cycle_time`."),
    _k("gait.phases", "array", "s", (0.001, 60.0), None, "explicit schedule: [{stance = [legs], duration = s}]",
       structural=True, allowed_text='`[{stance = ["RF", ...], duration = 0.25}, ...]`',
       meaning="A custom contact schedule: the stance legs of every phase and its duration; 0 to N legs down in "
       "each (a phase with fewer than 3 adds its motion conditions to the body motion). The durations sum to the "
       "cycle time."),
    _k("gait.cycle_time", "float", "s", (0.01, 60.0), None, "duration T of one gait cycle (required)",
       default_text="(required)", meaning="T, one gait cycle."),
    _k("gait.speed", "float", "m/s", (-10.0, 10.0), None, "body speed along forward (or give step_length)",
       default_text="give `speed` or `step_length`", allowed_text="[0, {high}]",
       meaning="Body speed along `forward`. A negative value is refused: to walk backwards give a positive speed "
       "and `forward = [-1, 0, 0]` (explicit, and the gait's leg order then follows the real direction of "
       "travel)."),
    _k("gait.step_length", "float", "m", (-10.0, 10.0), None, "stride L = speed x cycle_time (or give speed)",
       default_text="`speed x cycle_time`", allowed_text="[0, {high}]",
       meaning="The stride: foot travel relative to the ground per cycle. If both are given they must agree."),
    _k("gait.step_height", "float", "m", (0.0, 1.0), None, "swing-foot clearance at mid-swing (required)",
       default_text="(required)", meaning="Clearance of a swinging foot at mid-swing."),
    _k("gait.n_cycles", "int", "", (1, 50), 1, "number of gait cycles of the program", structural=True,
       meaning="Number of cycles planned; the plan is periodic over them."),
    _k("gait.body_height", "float", "m", (0.001, 10.0), None, "body origin above the ground; default the mean "
       "depth of the nominal feet", default_text="mean depth of the nominal feet below the body",
       meaning="Nominal height of the body origin above the ground."),
    _k("gait.nominal_q", "array|table", "rad or m", (-100.0, 100.0), None, "joint guess: 3 numbers (every "
       "leg), N x 3, or {leg = [3 numbers]}; default the middle of the joint limits",
       default_text="mid-range of each joint's limits (0 without limits)",
       allowed_text="3 numbers (every leg), N x 3 numbers, or `{LEG = [q1, q2, q3]}`",
       meaning="The nominal posture: gives the nominal feet (by forward kinematics) and seeds the inverse "
       "kinematics."),
    _k("gait.nominal_feet", "array", "m", (-10.0, 10.0), None, "N x 3 nominal foot positions in the body "
       "frame; default from nominal_q", default_text="from `nominal_q`", allowed_text="N x 3 numbers, body frame",
       meaning="The nominal foot positions (their horizontal part sets the stance width and length)."),
    _k("gait.forward", "array", "", (-1e3, 1e3), [1.0, 0.0, 0.0], "direction of travel in the body frame "
       "(3 numbers, normalised)", allowed_text="3 numbers, body frame, perpendicular to up",
       meaning="Direction of travel."),
    _k("gait.start", "str", "", None, "periodic", "what the program does at its start: periodic (with "
       "stop periodic: the horizon repeats), rest (the body speeds up from rest over the first cycle; the NLP "
       "starts at rest) or free", choices=BOUNDARIES, structural=True,
       meaning="What the program does at its start. `\"periodic\"` (with `gait.stop` `\"periodic\"`): the horizon "
       "of `n_cycles` cycles repeats and the NLP's last state is the first one moved by the horizon's stride (and "
       "turn). `\"rest\"`: the nominal body speeds up from rest over the first cycle (minimum-jerk speed ramp, "
       "`gaitopt.gait.startstop`), the footholds follow the ramped body (short first steps; legs standing at the "
       "start stand at their home places), and the NLP starts with zero twist and zero accelerations. "
       "`\"free\"`: the steady gait, and the NLP leaves the first state free. Periodic at both ends or at "
       "neither; not with flight phases or turning."),
    _k("gait.stop", "str", "", None, "periodic", "what the program does at its end: periodic, rest (the body "
       "slows to rest over the last cycle; the NLP ends at rest) or free", choices=BOUNDARIES, structural=True,
       meaning="What the program does at its end: as `gait.start`, the body slowing to rest over the last cycle "
       "with `\"rest\"` (the NLP ends with zero twist and zero accelerations). Starting and stopping at rest needs "
       "`n_cycles >= 2`."),
    _k("gait.yaw_rate", "float", "rad/s", (-10.0, 10.0), 0.0, "turning rate of the body about up (positive "
       "left); with speed 0 a turn on the spot (or give turn_radius)", default_text="0 (straight)",
       allowed_text="finite, in {range}; give `yaw_rate` or `turn_radius`",
       meaning="A turning gait: the body turns at this constant rate about the vertical (positive turns left, "
       "counter-clockwise seen from above). With `speed = 0` it turns on the spot. See \"Turning gaits\" below."),
    _k("gait.turn_radius", "float", "m", (-1e3, 1e3), None, "signed radius of the body's path (positive: centre "
       "on the left), yaw_rate = speed / turn_radius; needs a speed (or give yaw_rate)",
       default_text="none (straight)", allowed_text="non-zero, in {range}; needs `speed` > 0",
       meaning="The radius of the body's path: `yaw_rate = speed / turn_radius`, positive with the centre on the "
       "left, negative on the right. If both are given they must agree."),
    _k("gait.segments", "array", "", (0.0, 50.0), None, "a gait sequence: [{pattern = name, speed = m/s, cycles = "
       "n, duty_factor = beta (optional)}, ...] in time order, from rest to rest (or free), instead of pattern "
       "and speed", structural=True, default_text="none (one pattern)",
       allowed_text="a list of `{pattern = name, speed = m/s, cycles = n, duty_factor = beta}` tables (duty_factor "
       "optional), with `start` and `stop` `\"rest\"` or `\"free\"`",
       meaning="A gait sequence instead of `pattern`, `speed`, `n_cycles`: the segments in time order, each "
       "walking its pattern at its speed for its cycles of the shared `cycle_time`. See \"Gait sequences\" below."),
    _k("gait.foothold_box", "array", "m", (0.0, 1.0), None, "[forward, lateral] half widths of a box about "
       "every foothold's nominal place: the footholds become decision variables (periodic, flat ground)",
       structural=True, default_text="none (fixed footholds)", allowed_text="`[forward, lateral]`, each in {range}",
       meaning="Free footholds: every foothold of the cycle becomes a pair of decision variables, its move along "
       "the forward and lateral axes of the nominal body at its mid-stance, within +-these half widths (every "
       "cycle's copy moves with it). See \"Free footholds and phase durations\" below."),
    _k("gait.phase_durations", "array", "", (0.05, 20.0), None, "[min, max] factors of every phase's nominal "
       "duration: the phase durations become decision variables, the cycle time kept (periodic, flat ground)",
       structural=True, default_text="none (fixed durations)",
       allowed_text="`[min, max]` with {low} <= min <= 1 <= max <= {high}",
       meaning="Free phase durations: every phase of the cycle lasts `lambda_p` times its nominal duration, "
       "`min <= lambda_p <= max`, with the cycle time kept (so the speed and the stride are the file's)."),
    # terrain
    _k("terrain.type", "str", "", None, Flat.kind, "the ground: flat, step, slope or heightmap "
       "(see gaitopt.gait.terrain)", choices=TERRAIN_KINDS, meaning="The kind of ground."),
    _k("terrain.edge", "float", "m", (-1e3, 1e3), None, "step: distance of the edge from the origin along "
       "direction", meaning="Step: the edge is the line `p . direction = edge`; beyond it the ground is at `rise`."),
    _k("terrain.rise", "float", "m", (-1.0, 1.0), None, "step: the height beyond the edge (negative: down)",
       meaning="Step: the height beyond the edge (negative: a step down)."),
    _k("terrain.edge_margin", "float", "m", (0.0, 1.0), _default_of(Step, "edge_margin"), "step: the closest a "
       "foothold may stand to the edge",
       meaning="Step: a foothold closer than this to the edge is refused (naming the leg and the instant)."),
    _k("terrain.direction", "array", "", (-1e3, 1e3), None, "step or slope: horizontal direction of the rise "
       "(3 numbers, normalised); default gait.forward", default_text="`gait.forward`",
       allowed_text="3 numbers, horizontal",
       meaning="Step or slope: the direction in which the ground rises (normalised; its vertical part is removed)."),
    _k("terrain.angle", "float", "rad", (-1.5, 1.5), None, "slope: inclination along direction",
       meaning="Slope: the inclination, `h = tan(angle) (p . direction)`."),
    _k("terrain.origin", "array", "m", (-1e3, 1e3), None, "height map: world x, y of heights[0][0]",
       allowed_text="2 numbers", meaning="Height map: world x, y of `heights[0][0]` (needs up = +Z)."),
    _k("terrain.spacing", "array", "m", (1e-4, 1e3), None, "height map: grid steps along x and y",
       allowed_text="2 numbers in {range}", meaning="Height map: the grid steps along x and y."),
    _k("terrain.heights", "array", "m", (-10.0, 10.0), None, "height map: heights[i][j] at x = origin[0] + i "
       "spacing[0], y = origin[1] + j spacing[1] (at least 2 x 2)",
       allowed_text="a table of at least 2 x 2 numbers in {range}",
       meaning="Height map: `heights[i][j]` at `x = origin[0] + i spacing[0]`, `y = origin[1] + j spacing[1]`, "
       "bilinear between (the normal from the bilinear patch; outside the grid the nearest edge value)."),
    # constraints
    _k("constraints.mu", "float", "", (0.001, 10.0), 0.6, "friction coefficient of the ground",
       meaning="Friction coefficient: every stance foot's reaction stays in its friction cone."),
    _k("constraints.min_normal_force", "float", "N", (0.0, 1e6), 1.0, "least normal force on a stance foot",
       meaning="Minimum normal force of every stance foot (no pull, no lift-off)."),
    _k("constraints.body_height", "array", "m", (-10.0, 10.0), None, "[min, max] body height; default "
       "nominal +- height_margin", allowed_text="`[min, max]` containing the program's body height",
       meaning="Bounds of the body height; alternative to `height_margin`."),
    _k("constraints.height_margin", "float", "m", (0.0, 10.0), 0.02, "body height within nominal +- margin",
       meaning="Body height within nominal +- margin (when `body_height` is not given)."),
    _k("constraints.attitude", "float", "rad", (1e-4, _PI), 0.15, "bound on the body's tilt: the angle between "
       "its up axis and the world's up",
       meaning="Bound on the tilt: the angle between the body's up axis and the world's up."),
    _k("constraints.effort_limits", "bool", "", None, True, "enforce the joints' effort limits", structural=True,
       meaning="Impose the joints' effort limits on the GDF."),
    _k("constraints.velocity_limits", "bool", "", None, True, "enforce the joints' velocity limits",
       structural=True, meaning="Impose the joints' velocity limits."),
    _k("constraints.joint_margin", "float", "", (0.0, 0.2), 0.01, "share of every joint limit the NLP keeps "
       "free", meaning="The NLP keeps every joint this share of its range inside its position limits, and this "
       "share of its velocity and effort limits below them, at every point it evaluates: the plan between the "
       "points then stays within the machine's own limits (the check between the nodes judges against those, "
       "with no allowance)."),
    _k("constraints.leg_conditioning", "float", "", (0.0, 0.9), 0.1, "least normalised determinant of every "
       "leg's foot Jacobian (its distance from a singular posture such as a straight knee)",
       meaning="Every leg keeps its normalised basis determinant (d_j of (5), the determinant of its foot "
       "Jacobian, over the product of its columns' lengths: 1 for orthogonal columns, 0 at a straight knee) at "
       "least this at every point the NLP evaluates, on the side of its nominal posture. Next to a "
       "singular posture the leg bases (5) degenerate: the joints' velocities and the reactions grow without "
       "bound, and the criterion J, which a straight leg lowers, would draw the plan there. 0.1 keeps a knee of "
       "equal segments bent by about 11 degrees; 0 keeps only the branch (no knee bends through straight to the other "
       "side)."),
    # cost
    _k("cost.weights", "str|float|table", "1/(N m)^2 or 1/N^2", (1e-12, 1e12), "effort", "weights k of J: "
       "'effort' (1/effort^2), 'uniform', a number, or {joint = k}", choices=("effort", "uniform"),
       allowed_text='`"effort"` (1/effort^2, 1 without a limit), `"uniform"` (all 1), a number > 0 (all equal), '
       '`{JOINT = k, ...}` (named joints, the others by effort)',
       meaning="The weights k of the criterion J = sum k Q^2 over the stance joints."),
    _k("cost.legs", "str", "", None, "stance", "the legs of the criterion J: stance (the paper's) or all",
       choices=("stance", "all"), structural=True,
       meaning="The legs whose driving forces the criterion J = sum k Q^2 sums: `\"stance\"`, the support legs (the "
       "paper's J*: the optimum of the distribution), or `\"all\"`, the swing legs too, whose GDF are their H (4): "
       "they depend on the body's motion, not on the distribution, so the distribution stays the stance optimum "
       "while the body motion also lightens the swinging legs. With `\"all\"` the results' J* and its integrals "
       "include the swing legs' terms."),
    _k("cost.angular_velocity", "float", "s^2/rad^2", (0.0, 1e6), 0.0, "weight of the mean square of the "
       "body's angular velocity in the objective (a calmer body)",
       meaning="Weight of the mean square of the body's angular velocity, added to the objective (0: off)."),
    _k("cost.linear_acceleration", "float", "s^4/m^2", (0.0, 1e6), 0.0, "weight of the mean square of the "
       "body's linear acceleration",
       meaning="Weight of the mean square of the body's linear acceleration."),
    _k("cost.angular_acceleration", "float", "s^4/rad^2", (0.0, 1e6), 0.0, "weight of the mean square of the "
       "body's angular acceleration",
       meaning="Weight of the mean square of the body's angular acceleration."),
    _k("cost.heading", "float", "1/rad^2", (0.0, 1e6), 0.0, "weight of the mean square of the body's yaw",
       meaning="Weight of the mean square of the yaw's departure from the program's heading."),
    _k("cost.force_rate", "float", "s^2", (0.0, 1e6), 0.0, "weight of the mean square of the rate of change of "
       "the stance feet's reactions over M |g| (a smoother loading of the feet)", structural=True,
       meaning="Weight of the mean square, over the horizon, of the rate of change of every stance foot's reaction "
       "divided by the machine's weight (by differences between consecutive nodes of one stance set): a "
       "smoother loading and unloading of the feet. 0 leaves the term out; any other value adds it to the NLP "
       "(it evaluates every node's distribution a second time)."),
    _k("cost.regularization", "float", "", (0.0, 1e6), 1e-3, "weight of the smoothness term",
       meaning="Weight of a small penalty on the change of the body's accelerations from one interval to the "
       "next (keeps the motion smooth), relative to the criterion scaled by its nominal value."),
    # solver
    _k("solver.formulation", "str", "", None, "analytic", "NLP formulation: analytic (J* in closed form), free "
       "or full (GDF as variables)", choices=("analytic", "free", "full"), structural=True,
       allowed_text='`"analytic"` (J* in closed form), `"free"` (independent GDF as variables), `"full"` (all '
       'stance GDF as variables)',
       meaning="How the force distribution enters the NLP."),
    _k("solver.nodes_per_phase", "int", "", (1, 200), 5, "shooting nodes per gait phase", structural=True,
       meaning="Shooting nodes per phase of the gait."),
    _k("solver.sub_instants", "int", "", (0, 10), 1, "interior instants of every interval where the "
       "constraints are imposed too", structural=True,
       meaning="Extra instants per shooting interval where the constraints are imposed too."),
    _k("solver.dense_samples", "int", "", (1, 1000), 10, "instants per interval of the dense check of a "
       "solved plan",
       meaning="Instants per interval of the check after the solve (is the plan valid between the nodes?), "
       "besides both sides of every node; the headline figures (summary.json, the solve table, report, plot "
       "titles, a sweep's summary.csv) are of the same instants."),
    _k("solver.dense_tol", "float", "", (0.0, 1e3), 0.01, "relative tolerance of the dense check",
       meaning="Relative tolerance of that check."),
    _k("solver.refinements", "int", "", (0, 20), 3, "rounds of refinement: points added where the dense check "
       "fails, then solved again from the previous solution",
       meaning="When the plan fails the check between the nodes, the worst instants are added as evaluation "
       "points and the problem is solved again, up to this many times."),
    _k("solver.max_iter", "int", "", (1, 100_000), 500, "IPOPT iteration limit", structural=True,
       meaning="IPOPT iteration limit."),
    _k("solver.tol", "float", "", (1e-12, 1.0), 1e-6, "IPOPT convergence tolerance", structural=True,
       meaning="IPOPT convergence tolerance (below 1e-6 also its acceptable level)."),
    _k("solver.print_level", "int", "", (0, 12), 0, "IPOPT output level", structural=True,
       meaning="IPOPT's output level."),
    _k("solver.hessian", "str", "", None, "auto", "Hessian of the Lagrangian IPOPT uses: auto, exact, "
       "gauss-newton or limited-memory (see gaitopt.optimize.evaluator)",
       choices=("auto", "exact", "gauss-newton", "limited-memory"), structural=True,
       allowed_text='`"auto"` (Gauss-Newton for the formulation `"analytic"` where every support has three or more '
       'feet or moves with its motion conditions in a band, exact otherwise), `"exact"` (the exact Hessian of the '
       'Lagrangian), `"gauss-newton"` (J* = sum k Q^2 by its Gauss-Newton form, the constraints\' curvature kept '
       'for the foot positions, the motion conditions, the body\'s height and tilt and the projected dynamics; '
       'formulation `"analytic"` only), `"limited-memory"` (IPOPT\'s L-BFGS)',
       meaning="The Hessian IPOPT uses. The optimum (the KKT conditions) does not depend on it, the cost of an "
       "iteration and the number of iterations do; where a problem has several local optima, two choices may end "
       "in different ones (see gaitopt.optimize.evaluator and the README's speed section)."),
    _k("solver.underactuated", "str", "", None, "projected", "how a support of fewer than three feet moves: "
       "projected or band", choices=("projected", "band"), structural=True,
       meaning="How the body moves on the intervals of a support of fewer than three feet (trot, pace, bound, "
       "pronk, gallops, flights). `\"projected\"`: the wanted accelerations (the controls) are projected, at every "
       "stage of the interval's integration and at every point, onto the accelerations that support allows (its "
       "motion conditions), with the legs following the feet: the body's motion obeys the machine's dynamics at "
       "every instant, between the nodes too. `\"band\"`: the controls are the accelerations, the motion "
       "conditions are imposed at the points (within `dense_tol / 2` between the nodes) and hold approximately in "
       "between."),
    _k("solver.body_acceleration", "str", "", None, "constant", "how the body's linear and angular "
       "accelerations vary on a shooting interval: constant, or linear (continuous inside a phase; for gaits "
       "with flight or one-support phases)", choices=("constant", "linear"), structural=True,
       meaning="How the body's linear and angular accelerations (the controls) vary on a shooting interval. "
       "`\"constant\"`: one value per interval. `\"linear\"`: the values at the interval's two ends, linear in "
       "between, continuous at the nodes inside a phase and free to jump where the stance set changes (a foot "
       "touching down or lifting off). With `\"linear\"` the motion conditions of one-support and flight phases "
       "hold exactly at the nodes and at the end of every phase, and within `dense_tol / 2` between them; a "
       "constant acceleration cannot follow what a flight demands while the legs swing, which is why gaits with "
       "flight phases (pronk, bound with flight) use `\"linear\"`."),
    _k("solver.node_spacing", "str", "", None, "uniform", "how the nodes of a phase are laid: uniform, or "
       "cosine (shorter intervals at the phase's ends)", choices=NODE_SPACINGS,
       meaning="How the `nodes_per_phase` nodes are laid within every phase: equal intervals, or at "
       "`(1 - cos(pi i / n)) / 2` of the phase, which shortens the intervals at its ends (by about 1 / n^2 of the "
       "phase next to a switch) where a swing that starts or ends with the phase changes its acceleration "
       "fastest."),
)}

#: NLP formulations (``solver.formulation``): the closed-form optimum embedded, or GDF as variables.
FORMULATIONS: tuple = KEYS["solver.formulation"].choices
#: How the body's accelerations vary on a shooting interval (``solver.body_acceleration``).
BODY_ACCELERATIONS: tuple = KEYS["solver.body_acceleration"].choices
#: The Hessians of the Lagrangian IPOPT may use (``solver.hessian``).
HESSIANS: tuple = KEYS["solver.hessian"].choices

#: The keys of every table: ``{table: (key, ...)}`` in :data:`KEYS` order, None for the top-level keys
#: (``name``, ``description``, ``machine``).
TABLES: dict = {}
for _key in KEYS.values():
    if not _key.table:
        TABLES[_key.name] = None
    elif _key.table not in KEYS:  # not the keys inside a top-level key (machine.payload.mass, ...)
        TABLES[_key.table] = TABLES.get(_key.table, ()) + (_key.field,)
del _key
#: The keys inside the top-level key ``machine`` that vary the machine it resolves (:mod:`gaitopt.machine.variation`),
#: in :data:`KEYS` order; the ``[machine]`` table's other keys describe the machine (:mod:`gaitopt.machine.toml_io`).
MACHINE_KEYS: tuple = tuple(k for k in KEYS if k.startswith("machine."))
#: The tables whose absent keys are filled with their defaults when a problem is read. ``[gait]`` and
#: ``[terrain]`` are read key by key (a gait sequence refuses some keys if present, a terrain's keys depend on
#: its type), with the same defaults.
FILLED_TABLES = ("constraints", "cost", "solver")
#: ``{table: {key: default}}`` of :data:`FILLED_TABLES`: the keys with a default.
DEFAULTS: dict = {t: {f: KEYS[f"{t}.{f}"].default for f in TABLES[t] if KEYS[f"{t}.{f}"].default is not None}
                  for t in FILLED_TABLES}


def structural_keys() -> tuple:
    """The keys marked structural (:attr:`Key.structural`), in :data:`KEYS` order, read now."""
    return tuple(k.name for k in KEYS.values() if k.structural)


#: The keys whose value shapes the NLP or the IPOPT instance (:attr:`Key.structural`).
STRUCTURAL: tuple = structural_keys()


def is_structural(key: str) -> bool:
    """Whether dotted ``key`` (or the key it lies inside, e.g. ``machine.body.mass`` in ``machine``) is
    structural, as :data:`KEYS` says now."""
    parts = key.split(".")
    for i in range(len(parts), 0, -1):
        spec = KEYS.get(".".join(parts[:i]))
        if spec is not None:
            return spec.structural
    return False


def _err(file, key, message):
    return ProblemFileError(message, file=file, key=key)


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."


def _in_range(v, spec: Key, file, key):
    lo, hi = spec.low, spec.high
    bad = (lo is not None and (v < lo or (spec.low_open and v == lo))) or \
          (hi is not None and (v > hi or (spec.high_open and v == hi)))
    if bad:
        unit = f" {spec.unit}" if spec.unit else ""
        raise _err(file, key, f"must be in {spec.range_text()}{unit}, got {_show(v)}")


def check_number(value, key, file=None, *, spec: Key | None = None, integer=None):
    """``value`` as a float (or int), checked: a number, not a boolean, finite, in the range of ``spec``.

    Parameters
    ----------
    value : object
    key : str
        Dotted key named in errors; its :data:`KEYS` entry is the default ``spec``.
    file : path, optional
    spec : Key, optional
    integer : bool, optional
        Require an integer; default: whether ``spec.kind`` is ``"int"``.

    Raises
    ------
    ProblemFileError
        Naming the file and the key.
    """
    spec = spec if spec is not None else KEYS.get(key)
    integer = (spec is not None and spec.kind == "int") if integer is None else integer
    if isinstance(value, bool):
        raise _err(file, key, f"must be a number, got the boolean {str(value).lower()}")
    if not isinstance(value, (int, float)):
        raise _err(file, key, f"must be a number, got {_show(value)}")
    if isinstance(value, float) and not math.isfinite(value):
        raise _err(file, key, f"must be finite, got {_show(value)}")
    if integer:
        if not isinstance(value, int):
            raise _err(file, key, f"must be an integer, got {_show(value)}")
    else:
        try:
            value = float(value)
        except OverflowError:
            raise _err(file, key, f"is too large ({len(str(value))} digits)") from None
    if spec is not None:
        _in_range(value, spec, file, key)
    return value


def check_bool(value, key, file=None) -> bool:
    """``value`` if it is ``true`` or ``false`` (not 0/1, not a string)."""
    if not isinstance(value, bool):
        raise _err(file, key, f"must be true or false, got {_show(value)}")
    return value


def check_name(value, key="name", file=None) -> str:
    """A result name: a non-empty file name (no ``/``, ``\\``, ``..``, NUL, leading dot or path)."""
    if not isinstance(value, str):
        raise _err(file, key, f"must be a string, got {_show(value)}")
    bad = (not value.strip() or value in (".", "..") or any(c in value for c in "/\\\0")
           or value.startswith(".") or len(value.encode("utf-8", "replace")) > 200
           or any(ord(c) < 32 for c in value))
    if bad:
        raise _err(file, key, f"must be a file name (no '/', '\\', '..', leading '.', or control characters; "
                              f"at most 200 bytes), got {_show(value)}")
    return value


def check_depth(value, key, file=None, depth=0):
    """Refuse arrays or tables nested deeper than :data:`MAX_DEPTH` (naming the key)."""
    stack = [(value, key, depth)]
    while stack:
        v, k, d = stack.pop()
        if isinstance(v, (list, dict)):
            if d >= MAX_DEPTH:
                raise _err(file, k, f"arrays or tables nested more than {MAX_DEPTH} deep")
            items = v.items() if isinstance(v, dict) else enumerate(v)
            for i, x in items:
                stack.append((x, f"{k}.{i}" if isinstance(v, dict) else f"{k}[{i}]", d + 1))


def _numbers(value, key, file, spec, depth):
    """Check every number of a nested array/table value; at most ``depth`` levels of nesting."""
    if isinstance(value, (list, dict)):
        if depth == 0:
            raise _err(file, key, f"nested too deep: expected a number, got {_show(value)}")
        items = value.items() if isinstance(value, dict) else enumerate(value)
        for i, x in items:
            _numbers(x, f"{key}.{i}" if isinstance(value, dict) else f"{key}[{i}]", file, spec, depth - 1)
        return
    check_number(value, key, file, spec=spec)


def _check_string(key, value: str, file, spec: Key) -> str:
    """A string value of ``key``: a string key's, one of its choices if it has some."""
    kinds = spec.kinds()
    if "str" not in kinds:
        raise _err(file, key, f"must be {_describe(spec)}, got the string {_show(value)}")
    if spec.choices and value not in spec.choices and kinds == ("str",):
        raise _err(file, key, f"must be one of {', '.join(spec.choices)}, got {_show(value)}")
    if spec.choices and value not in spec.choices:
        raise _err(file, key, f"must be {_describe(spec)}, got {_show(value)}")
    return value


def _check_table(key, value: dict, file, spec: Key) -> dict:
    """A table value of ``key``: its numbers (the machine table is checked where it is read)."""
    if "table" not in spec.kinds():
        raise _err(file, key, f"must be {_describe(spec)}, got a table")
    if key == "machine":
        return value
    for k, v in value.items():
        _numbers(v, f"{key}.{k}", file, spec, 1 if key == "gait.nominal_q" else 0)
    return value


def _check_phases(key, value: list, file, spec: Key) -> None:
    for i, ph in enumerate(value):
        if not isinstance(ph, dict) or set(ph) != {"stance", "duration"}:
            raise _err(file, f"{key}[{i}]", "must be {stance = [legs], duration = s}")
        if not isinstance(ph["stance"], list) or not all(isinstance(s, str) for s in ph["stance"]):
            raise _err(file, f"{key}[{i}].stance", f"must be a list of leg names, got {_show(ph['stance'])}")
        check_number(ph["duration"], f"{key}[{i}].duration", file, spec=spec)


def _check_segments(key, value: list, file, spec: Key) -> None:
    """Tables of a pattern name and numbers, checked further by the problem's parser."""
    for i, sg in enumerate(value):
        if not isinstance(sg, dict):
            raise _err(file, f"{key}[{i}]", "must be {pattern = name, speed = m/s, cycles = n}")
        for k, v in sg.items():
            if k != "pattern":
                check_number(v, f"{key}[{i}].{k}", file, spec=spec)


def _check_array(key, value: list, file, spec: Key) -> list:
    """An array value of ``key``: the phases' and segments' tables, or nested numbers."""
    if "array" not in spec.kinds():
        raise _err(file, key, f"must be {_describe(spec)}, got an array")
    if key == "gait.phases":
        _check_phases(key, value, file, spec)
    elif key == "gait.segments":
        _check_segments(key, value, file, spec)
    else:
        depth = 2 if key in ("gait.nominal_q", "gait.nominal_feet", "terrain.heights", "machine.payload.inertia") else 1
        _numbers(value, key, file, spec, depth)
    return value


def check_value(key, value, file=None):
    """Check the value of one key against :data:`KEYS` (type, finiteness, range); returns it.

    Unknown keys are left to the caller. Structured values (``gait.phases``,
    ``gait.offsets``, ``gait.nominal_q`` ...) are checked for their numbers;
    their shape is checked where they are used.

    Raises
    ------
    ProblemFileError
        Naming the file and the dotted key (with an index or sub-key inside arrays and tables).
    """
    spec = KEYS.get(key)
    if spec is None or value is None:  # None (never read from TOML): the key is unset, as if absent
        return value
    check_depth(value, key, file)
    kinds = spec.kinds()
    if "bool" in kinds:
        return check_bool(value, key, file)
    if key == "name":
        return check_name(value, key, file)
    if isinstance(value, str):
        return _check_string(key, value, file, spec)
    if isinstance(value, dict):
        return _check_table(key, value, file, spec)
    if isinstance(value, list):
        return _check_array(key, value, file, spec)
    if "int" in kinds or "float" in kinds:
        return check_number(value, key, file, spec=spec)
    raise _err(file, key, f"must be {_describe(spec)}, got {_show(value)}")


def _describe(spec: Key) -> str:
    words = {"int": "an integer", "float": "a number", "bool": "true or false", "str": "a string",
             "array": "an array", "table": "a table"}
    parts = [words[k] for k in spec.kinds()]
    if spec.choices:
        parts = [f"one of {', '.join(spec.choices)}" if p == "a string" else p for p in parts]
    return " or ".join(parts)


def variables_per_node(n_legs: int) -> int:
    """An upper estimate of the NLP variables per shooting node: body state 12, controls 6, joints 3N,
    driving forces and reactions 9N."""
    return 18 + 12 * n_legs


def check_size(n_nodes: int, n_legs: int, file=None, detail: str = "") -> None:
    """Refuse a problem of more than :data:`MAX_NODES` points (shooting nodes and sub-instants) or
    :data:`MAX_VARIABLES` NLP variables.

    Raises
    ------
    ProblemFileError
        Saying how big the request is (key ``solver.nodes_per_phase``).
    """
    nvar = n_nodes * variables_per_node(n_legs)
    if n_nodes > MAX_NODES or nvar > MAX_VARIABLES:
        raise _err(file, "solver.nodes_per_phase",
                   f"the problem is too big: {n_nodes} points{detail} and about {nvar} NLP variables; "
                   f"the limits are {MAX_NODES} points and {MAX_VARIABLES} variables")


def key_reference() -> list:
    """Rows ``(key, type, unit, range, default, description)`` of :data:`KEYS`."""
    return [(k.name, k.kind, k.unit, k.range_text(), "" if k.default is None else repr(k.default), k.description)
            for k in KEYS.values()]


# -- the documentation's tables ----------------------------------------------------------------------------------
#: The name of the top-level keys' table in the documentation's markers (``<!-- keys: top-level -->``).
TOP_LEVEL = "top-level"
_OPEN = re.compile(r"<!-- keys: ([a-z-]+) -->")
_CLOSE = "<!-- /keys -->"


def _cell(text: str) -> str:
    return text.replace("|", "\\|")


def key_table(table: str) -> str:
    """The markdown table of the keys of ``table`` (``"gait"``, ...; :data:`TOP_LEVEL` for the top-level keys):
    key, unit, default, allowed values, meaning; or, for ``"structural"``, the list of :data:`STRUCTURAL`.

    Raises
    ------
    KeyError
        An unknown table.
    """
    if table == "structural":
        return ", ".join(f"`{k}`" for k in structural_keys()) + "."
    name = "" if table == TOP_LEVEL else table
    keys = [k for k in KEYS.values() if k.table == name]
    if not keys:
        raise KeyError(f"no keys in table {table!r}; tables are {', '.join(_doc_tables())} (and structural)")
    lines = ["| key | unit | default | allowed values | meaning |", "|---|---|---|---|---|"]
    lines += [f"| `{k.name}` | " + " | ".join(_cell(c) for c in (k.unit_cell(), k.default_cell(), k.allowed_cell(),
                                                                  k.meaning_cell())) + " |" for k in keys]
    return "\n".join(lines)


def _doc_tables() -> list:
    """The documentation's table names of :data:`KEYS`, in order (:data:`TOP_LEVEL` first)."""
    return list(dict.fromkeys(k.table or TOP_LEVEL for k in KEYS.values()))


def write_docs(text: str) -> str:
    """``text`` (a markdown document) with every block between ``<!-- keys: TABLE -->`` and ``<!-- /keys -->``
    replaced by :func:`key_table` of that table; the rest is kept as it is.

    Raises
    ------
    ValueError
        A marker without its end, an unknown table, or a table of :data:`KEYS` that has no block.
    """
    out, pos, seen = [], 0, set()
    for m in _OPEN.finditer(text):
        if m.start() < pos:
            raise ValueError(f"'{m.group(0)}' inside another keys block")
        end = text.find(_CLOSE, m.end())
        if end < 0:
            raise ValueError(f"'{m.group(0)}' has no '{_CLOSE}'")
        try:
            table = key_table(m.group(1))
        except KeyError as e:
            raise ValueError(e.args[0]) from None
        out += [text[pos:m.end()], "\n", table, "\n"]
        seen.add(m.group(1))
        pos = end
    missing = [t for t in _doc_tables() if t not in seen]
    if missing:
        raise ValueError(f"no '<!-- keys: TABLE -->' block for {', '.join(missing)}")
    return "".join(out) + text[pos:]


def main(argv=None) -> int:
    """``python -m gaitopt.optimize.keys --write-docs FILE`` (or ``--check FILE``): write the key tables of a
    markdown file from :data:`KEYS` (or exit 1 if they differ from it)."""
    import argparse
    from pathlib import Path

    ap = argparse.ArgumentParser(prog="python -m gaitopt.optimize.keys",
                                 description="Write the key tables of a markdown file (docs/problem-files.md) "
                                             "from gaitopt.optimize.keys.KEYS, between <!-- keys: TABLE --> and "
                                             "<!-- /keys -->.")
    group = ap.add_mutually_exclusive_group(required=True)
    group.add_argument("--write-docs", metavar="FILE", type=Path, help="rewrite the key tables of FILE")
    group.add_argument("--check", metavar="FILE", type=Path, help="exit 1 if the key tables of FILE are stale")
    args = ap.parse_args(argv)
    path = args.write_docs or args.check
    text = path.read_text(encoding="utf-8")
    try:
        new = write_docs(text)
    except ValueError as e:
        print(f"{path}: {e}", file=sys.stderr)
        return 2
    if args.check:
        if new != text:
            print(f"{path}: the key tables differ from gaitopt.optimize.keys.KEYS; run "
                  f"python -m gaitopt.optimize.keys --write-docs {path}", file=sys.stderr)
            return 1
        return 0
    if new != text:
        path.write_text(new, encoding="utf-8")
        print(f"{path}: key tables written")
    return 0


if __name__ == "__main__":
    sys.exit(main())
