"""The keys of a problem file: type, unit, allowed range, default and meaning, and the checks of their values.

:data:`KEYS` is the single table of every key of a problem file (top level,
``[gait]``, ``[constraints]``, ``[cost]``, ``[solver]``; the ``[machine]``
table is described in :mod:`gaitopt.machine.toml_io`). Problem files,
``--set`` overrides and ``--vary`` values are all checked through it by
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

import math
from dataclasses import dataclass

from ..errors import ProblemFileError

__all__ = ["Key", "KEYS", "MAX_NODES", "MAX_VARIABLES", "MAX_SWEEP_POINTS", "MAX_DEPTH", "check_value",
           "check_number", "check_bool", "check_name", "check_depth", "check_size", "variables_per_node",
           "key_reference"]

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
        Dotted key, e.g. ``"gait.cycle_time"``.
    kind : str
        ``"int"``, ``"float"``, ``"bool"``, ``"str"``, ``"array"`` (of numbers), ``"table"``, or several
        joined by ``"|"`` (e.g. ``"str|float|table"``).
    unit : str
        SI unit of the numbers ("" for none).
    low, high : float or None
        Allowed range of every number of the value (None: unbounded on that side).
    low_open, high_open : bool
        Whether the range excludes ``low`` / ``high``.
    default : object
        The value taken when the key is absent (None: required, or derived as the description says).
    description : str
        One line.
    choices : tuple
        Allowed strings, if the value may be a string from a fixed set (empty: any string).
    """

    name: str
    kind: str
    unit: str
    low: float | None
    high: float | None
    default: object
    description: str
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()

    def range_text(self) -> str:
        """The range in interval notation, e.g. ``(0, 60]``; "" when unbounded."""
        if self.low is None and self.high is None:
            return ""
        lo = "-inf" if self.low is None else f"{self.low:g}"
        hi = "inf" if self.high is None else f"{self.high:g}"
        return ("(" if self.low_open or self.low is None else "[") + f"{lo}, {hi}" + \
            (")" if self.high_open or self.high is None else "]")

    def kinds(self) -> tuple:
        return tuple(self.kind.split("|"))


def _k(name, kind, unit, rng, default, description, **kw):
    lo, hi = rng if rng is not None else (None, None)
    return Key(name, kind, unit, lo, hi, default, description, **kw)


_PI = math.pi
#: Every key of a problem file, by dotted name.
KEYS: dict[str, Key] = {k.name: k for k in (
    _k("name", "str", "", None, None, "result folder name under results/ (a file name, not a path); "
       "default the problem file's stem"),
    _k("description", "str", "", None, "", "free text"),
    _k("machine", "str|table", "", None, None, "the machine: a [machine] table, or the path of a machine "
       "TOML or URDF relative to the problem file"),
    # gait
    _k("gait.pattern", "str", "", None, None, "named gait: tripod, ripple/tetrapod, wave, crawl, "
       "fast_tripod (6 legs); trot, pace, bound, pronk, gallop/transverse_gallop, rotary_gallop (4 legs); or give "
       "offsets or phases"),
    _k("gait.duty_factor", "float", "", (0.01, 0.99), None, "fraction of the cycle each foot stands; required "
       "with offsets"),
    _k("gait.offsets", "table", "", (0.0, 1.0), None, "phase offset of every leg's touchdown, in cycles, "
       "{leg = offset}", high_open=True),
    _k("gait.phases", "array", "s", (0.001, 60.0), None, "explicit schedule: [{stance = [legs], duration = s}]"),
    _k("gait.cycle_time", "float", "s", (0.01, 60.0), None, "duration T of one gait cycle (required)"),
    _k("gait.speed", "float", "m/s", (-10.0, 10.0), None, "body speed along forward (or give step_length)"),
    _k("gait.step_length", "float", "m", (-10.0, 10.0), None, "stride L = speed x cycle_time (or give speed)"),
    _k("gait.step_height", "float", "m", (0.0, 1.0), None, "swing-foot clearance at mid-swing (required)"),
    _k("gait.n_cycles", "int", "", (1, 50), 1, "number of gait cycles of the program"),
    _k("gait.body_height", "float", "m", (0.001, 10.0), None, "body origin above the ground; default the mean "
       "depth of the nominal feet"),
    _k("gait.nominal_q", "array|table", "rad or m", (-100.0, 100.0), None, "joint guess: 3 numbers (every "
       "leg), N x 3, or {leg = [3 numbers]}; default the middle of the joint limits"),
    _k("gait.nominal_feet", "array", "m", (-10.0, 10.0), None, "N x 3 nominal foot positions in the body "
       "frame; default from nominal_q"),
    _k("gait.yaw_rate", "float", "rad/s", (-10.0, 10.0), 0.0, "turning rate of the body about up (positive "
       "left); with speed 0 a turn on the spot (or give turn_radius)"),
    _k("gait.turn_radius", "float", "m", (-1e3, 1e3), None, "signed radius of the body's path (positive: centre "
       "on the left), yaw_rate = speed / turn_radius; needs a speed (or give yaw_rate)"),
    _k("gait.start", "str", "", None, "periodic", "what the program does at its start: periodic (with "
       "stop periodic: the horizon repeats), rest (the body speeds up from rest over the first cycle; the NLP "
       "starts at rest) or free", choices=("periodic", "rest", "free")),
    _k("gait.stop", "str", "", None, "periodic", "what the program does at its end: periodic, rest (the body "
       "slows to rest over the last cycle; the NLP ends at rest) or free", choices=("periodic", "rest", "free")),
    _k("gait.forward", "array", "", (-1e3, 1e3), [1.0, 0.0, 0.0], "direction of travel in the body frame "
       "(3 numbers, normalised)"),
    _k("gait.segments", "array", "", (0.0, 50.0), None, "a gait sequence: [{pattern = name, speed = m/s, cycles = "
       "n, duty_factor = beta (optional)}, ...] in time order, from rest to rest (or free), instead of pattern "
       "and speed"),
    _k("gait.foothold_box", "array", "m", (0.0, 1.0), None, "[forward, lateral] half widths of a box about "
       "every foothold's nominal place: the footholds become decision variables (periodic, flat ground)"),
    _k("gait.phase_durations", "array", "", (0.05, 20.0), None, "[min, max] factors of every phase's nominal "
       "duration: the phase durations become decision variables, the cycle time kept (periodic, flat ground)"),
    # terrain
    _k("terrain.type", "str", "", None, "flat", "the ground: flat, step, slope or heightmap (see "
       "gaitopt.gait.terrain)", choices=("flat", "step", "slope", "heightmap")),
    _k("terrain.edge", "float", "m", (-1e3, 1e3), None, "step: distance of the edge from the origin along "
       "direction"),
    _k("terrain.rise", "float", "m", (-1.0, 1.0), None, "step: the height beyond the edge (negative: down)"),
    _k("terrain.edge_margin", "float", "m", (0.0, 1.0), 0.01, "step: the closest a foothold may stand to the "
       "edge"),
    _k("terrain.direction", "array", "", (-1e3, 1e3), None, "step or slope: horizontal direction of the rise "
       "(3 numbers, normalised); default gait.forward"),
    _k("terrain.angle", "float", "rad", (-1.5, 1.5), None, "slope: inclination along direction"),
    _k("terrain.origin", "array", "m", (-1e3, 1e3), None, "height map: world x, y of heights[0][0]"),
    _k("terrain.spacing", "array", "m", (1e-4, 1e3), None, "height map: grid steps along x and y"),
    _k("terrain.heights", "array", "m", (-10.0, 10.0), None, "height map: heights[i][j] at x = origin[0] + i "
       "spacing[0], y = origin[1] + j spacing[1] (at least 2 x 2)"),
    # constraints
    _k("constraints.mu", "float", "", (0.001, 10.0), 0.6, "friction coefficient of the ground"),
    _k("constraints.min_normal_force", "float", "N", (0.0, 1e6), 1.0, "least normal force on a stance foot"),
    _k("constraints.body_height", "array", "m", (-10.0, 10.0), None, "[min, max] body height; default "
       "nominal +- height_margin"),
    _k("constraints.height_margin", "float", "m", (0.0, 10.0), 0.02, "body height within nominal +- margin"),
    _k("constraints.attitude", "float", "rad", (1e-4, _PI), 0.15, "bound on |roll| and |pitch|"),
    _k("constraints.effort_limits", "bool", "", None, True, "enforce the joints' effort limits"),
    _k("constraints.velocity_limits", "bool", "", None, True, "enforce the joints' velocity limits"),
    # cost
    _k("cost.weights", "str|float|table", "1/(N m)^2 or 1/N^2", (1e-12, 1e12), "effort", "weights k of J: "
       "'effort' (1/effort^2), 'uniform', a number, or {joint = k}", choices=("effort", "uniform")),
    _k("cost.regularization", "float", "", (0.0, 1e6), 1e-3, "weight of the smoothness term"),
    _k("cost.angular_velocity", "float", "s^2/rad^2", (0.0, 1e6), 0.0, "weight of the mean square of the "
       "body's angular velocity in the objective (a calmer body)"),
    _k("cost.linear_acceleration", "float", "s^4/m^2", (0.0, 1e6), 0.0, "weight of the mean square of the "
       "body's linear acceleration"),
    _k("cost.angular_acceleration", "float", "s^4/rad^2", (0.0, 1e6), 0.0, "weight of the mean square of the "
       "body's angular acceleration"),
    _k("cost.heading", "float", "1/rad^2", (0.0, 1e6), 0.0, "weight of the mean square of the body's yaw"),
    # solver
    _k("solver.formulation", "str", "", None, "analytic", "NLP formulation: analytic, free or full (see "
       "gaitopt.optimize.settings.FORMULATIONS)"),
    _k("solver.nodes_per_phase", "int", "", (1, 200), 5, "shooting nodes per gait phase"),
    _k("solver.sub_instants", "int", "", (0, 10), 1, "interior instants of every interval where the "
       "constraints are imposed too"),
    _k("solver.dense_samples", "int", "", (1, 1000), 10, "instants per interval of the dense check of a "
       "solved plan"),
    _k("solver.dense_tol", "float", "", (0.0, 1e3), 0.01, "relative tolerance of the dense check"),
    _k("solver.refinements", "int", "", (0, 20), 3, "rounds of refinement: points added where the dense check "
       "fails, then solved again from the previous solution"),
    _k("solver.max_iter", "int", "", (1, 100_000), 500, "IPOPT iteration limit"),
    _k("solver.tol", "float", "", (1e-12, 1.0), 1e-6, "IPOPT convergence tolerance"),
    _k("solver.expand", "bool|str", "", None, "auto", "expand the NLP to scalar operations: true (faster "
       "iterations, a build and about 80 MB per point), false (a build of about 2 s whatever the grid), or auto "
       "(expanded for a sweep's reused NLP of at most 60 points, else not)", choices=("auto",)),
    _k("solver.print_level", "int", "", (0, 12), 0, "IPOPT output level"),
    _k("solver.hessian", "str", "", None, "exact", "Hessian of the Lagrangian IPOPT uses: exact, gauss-newton "
       "or limited-memory (see gaitopt.optimize.hessian)", choices=("exact", "gauss-newton", "limited-memory")),
    _k("solver.body_acceleration", "str", "", None, "constant", "how the body's linear and angular "
       "accelerations vary on a shooting interval: constant, or linear (continuous inside a phase; for gaits "
       "with flight or one-support phases)", choices=("constant", "linear")),
    _k("solver.node_spacing", "str", "", None, "uniform", "how the nodes of a phase are laid: uniform, or "
       "cosine (shorter intervals at the phase's ends)", choices=("uniform", "cosine")),
)}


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
        if isinstance(value, str) and value in spec.choices:  # e.g. solver.expand = "auto"
            return value
        if spec.choices and not isinstance(value, bool):
            raise _err(file, key, f"must be true or false (or {', '.join(map(repr, spec.choices))}), "
                                  f"got {_show(value)}")
        return check_bool(value, key, file)
    if key == "name":
        return check_name(value, key, file)
    if isinstance(value, str):
        if "str" not in kinds:
            raise _err(file, key, f"must be {_describe(spec)}, got the string {_show(value)}")
        if spec.choices and value not in spec.choices and kinds == ("str",):
            raise _err(file, key, f"must be one of {', '.join(spec.choices)}, got {_show(value)}")
        if spec.choices and value not in spec.choices:
            raise _err(file, key, f"must be {_describe(spec)}, got {_show(value)}")
        return value
    if isinstance(value, dict):
        if "table" not in kinds:
            raise _err(file, key, f"must be {_describe(spec)}, got a table")
        if key == "machine":
            return value
        for k, v in value.items():
            _numbers(v, f"{key}.{k}", file, spec, 1 if key == "gait.nominal_q" else 0)
        return value
    if isinstance(value, list):
        if "array" not in kinds:
            raise _err(file, key, f"must be {_describe(spec)}, got an array")
        if key == "gait.phases":
            for i, ph in enumerate(value):
                if not isinstance(ph, dict) or set(ph) != {"stance", "duration"}:
                    raise _err(file, f"{key}[{i}]", "must be {stance = [legs], duration = s}")
                if not isinstance(ph["stance"], list) or not all(isinstance(s, str) for s in ph["stance"]):
                    raise _err(file, f"{key}[{i}].stance", f"must be a list of leg names, got {_show(ph['stance'])}")
                check_number(ph["duration"], f"{key}[{i}].duration", file, spec=spec)
            return value
        if key == "gait.segments":  # tables of a pattern name and numbers, checked by the problem's parser
            for i, sg in enumerate(value):
                if not isinstance(sg, dict):
                    raise _err(file, f"{key}[{i}]", "must be {pattern = name, speed = m/s, cycles = n}")
                for k, v in sg.items():
                    if k != "pattern":
                        check_number(v, f"{key}[{i}].{k}", file, spec=spec)
            return value
        depth = 2 if key in ("gait.nominal_q", "gait.nominal_feet", "terrain.heights") else 1
        _numbers(value, key, file, spec, depth)
        return value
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
    """Rows ``(key, type, unit, range, default, description)`` of :data:`KEYS`, for documentation."""
    return [(k.name, k.kind, k.unit, k.range_text(), "" if k.default is None else repr(k.default), k.description)
            for k in KEYS.values()]
