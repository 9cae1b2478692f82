"""Problem = machine + gait program + costs + constraints + solver options, read from TOML.

A problem file has the tables ``[machine]`` (see :mod:`gaitopt.machine.toml_io`),
``[gait]``, ``[terrain]``, ``[constraints]``, ``[cost]`` and ``[solver]``, whose keys are declared once
in :data:`gaitopt.optimize.keys.KEYS` (:data:`TABLES` and :data:`DEFAULTS` here are derived from it);
every key is validated and an error names the file and the dotted key. ``--set key=value``
overrides use the same dotted keys (:func:`apply_overrides`).

Example::

    name = "hexapod_tripod"
    [machine]                      # ... the machine
    [gait]
    pattern = "tripod"             # tripod, ripple/tetrapod, wave, crawl, or offsets/phases
    cycle_time = 1.0               # s
    speed = 0.1                    # m/s (or step_length, m)
    step_height = 0.03             # m
    nominal_q = [0.0, 0.3, -1.9]   # joint guess for every leg (or a table per leg)
    [constraints]
    mu = 0.6                       # friction coefficient
    min_normal_force = 2.0         # N
    body_height = [0.08, 0.14]     # m, or height_margin = 0.02
    attitude = 0.15                # rad, bound on the tilt (body up axis to world up)
    [cost]
    weights = "effort"             # 1/effort^2 ("effort"), "uniform", a number, or {joint = k}
    regularization = 1e-3
    [solver]
    formulation = "analytic"       # analytic, free, full
    nodes_per_phase = 5
    hessian = "auto"               # auto, exact, gauss-newton, limited-memory
    body_acceleration = "constant" # or "linear" on every interval (gaits with flight)
    node_spacing = "uniform"       # or "cosine": shorter intervals at the ends of every phase
"""
from __future__ import annotations

import copy
import tomllib
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import GaitError, ProblemFileError
from ..machine.checks import check_machine_ranges
from ..machine.model import Machine
from .keys import (DEFAULTS, KEYS, MACHINE_KEYS, MAX_DEPTH, TABLES, check_depth, check_name, check_number, check_size,
                   check_value, structural_keys)

if TYPE_CHECKING:  # annotations only
    from ..gait.program import GaitProgram
    from .settings import Settings

__all__ = ["Problem", "TABLES", "DEFAULTS", "load_problem", "problem_from_dict", "apply_overrides", "parse_value",
           "build_grid", "SEGMENT_KEYS"]


def _err(file, key, message):
    return ProblemFileError(message, file=file, key=key)


def _number(raw, file, key):
    """A number checked against the key table (:func:`gaitopt.optimize.keys.check_number`)."""
    return check_number(raw, key, file)


def parse_value(text: str, key=None):
    """A ``--set`` value: a TOML value (number, bool, string, array, inline table), else a bare string.

    Raises
    ------
    ProblemFileError
        For arrays or tables nested deeper than :data:`gaitopt.optimize.keys.MAX_DEPTH` (naming ``key``).
    """
    if text.count("[") + text.count("{") > 4 * MAX_DEPTH:
        raise _err(None, key, f"arrays or tables nested more than {MAX_DEPTH} deep")
    try:
        return tomllib.loads(f"v = {text}")["v"]
    except tomllib.TOMLDecodeError:
        return text
    except RecursionError:
        raise _err(None, key, f"arrays or tables nested more than {MAX_DEPTH} deep") from None


def apply_overrides(raw: dict, overrides, file=None) -> dict:
    """A deep copy of ``raw`` with dotted ``key=value`` overrides (strings or a dict) applied.

    A ``machine.*`` key set on a problem whose machine is a file name (``machine = "FILE"``) makes the machine
    the table ``{file = "FILE", ...}`` (:mod:`gaitopt.machine.variation`), so ``machine.payload.mass=2`` varies
    the machine of that file.
    """
    out = copy.deepcopy(raw)
    items = overrides.items() if isinstance(overrides, dict) else [_split(o, file) for o in overrides]
    for key, value in items:
        parts = key.split(".")
        if parts[0] not in TABLES:
            raise _err(file, key, f"unknown key; top-level keys are {', '.join(TABLES)}")
        allowed = TABLES[parts[0]]
        if allowed is not None and (len(parts) < 2 or parts[1] not in allowed):
            raise _err(file, key, f"unknown key; keys of [{parts[0]}] are {', '.join(allowed)}")
        node = out
        if parts[0] == "machine" and len(parts) > 1 and isinstance(out.get("machine"), str):
            out["machine"] = {"file": out["machine"]}  # machine = "FILE" varied: [machine] file = "FILE", ...
        for p in parts[:-1]:
            if p not in node or not isinstance(node[p], dict):
                if isinstance(node.get(p), list):
                    raise _err(file, key, "cannot set inside a list")
                node[p] = {}
            node = node[p]
        if isinstance(value, str) and not isinstance(overrides, dict):
            try:
                value = parse_value(value, key)
            except ProblemFileError as e:
                raise _err(file, key, e.reason) from None
        check_value(key, value, file)
        node[parts[-1]] = value
    return out


def _split(item, file):
    if "=" not in item:
        raise _err(file, item, "an override must be KEY=VALUE")
    k, v = item.split("=", 1)
    return k.strip(), v.strip()


@dataclass(frozen=True, eq=False)
class Problem:
    """A validated gait-optimisation problem.

    Attributes
    ----------
    name : str
    file : Path or None
    raw : dict
        The problem as read (after overrides), for ``summary.json``.
    machine : Machine
    program : gaitopt.gait.GaitProgram
    nominal_q : (N, 3) ndarray
        Joint-space guess of the nominal posture (inverse kinematics seed).
    settings : gaitopt.optimize.settings.Settings
    nodes_per_phase : int
    solver_options : dict
    """

    name: str
    file: Path | None
    raw: dict
    machine: Machine
    program: GaitProgram
    nominal_q: np.ndarray
    settings: Settings
    nodes_per_phase: int
    solver_options: dict = field(default_factory=dict)

    @cached_property
    def grid(self):
        """The program sampled on the shooting grid, with inverse kinematics (raises if a foot is out of reach)."""
        return build_grid(self)

    def value(self, key: str):
        """The value of dotted ``key`` in the problem's tables (after overrides), else the key's default.

        Parameters
        ----------
        key : str
            A key of :data:`gaitopt.optimize.keys.KEYS`, e.g. ``"gait.n_cycles"``.

        Returns
        -------
        object
            As read from the file (a TOML value), or :attr:`Key.default` (None: absent and without a default).
        """
        node = self.raw
        for part in key.split("."):
            if not isinstance(node, dict) or part not in node:
                return KEYS[key].default
            node = node[part]
        return node

    def structure_key(self) -> tuple:
        """What a built solver fixes: the machine, the value of every structural key
        (:func:`gaitopt.optimize.keys.structural_keys`) and the settings' refinement points.

        Problems with equal keys share one NLP and one IPOPT instance: only the NLP's parameters, bounds and
        initial guess differ. The values are the tables' (:meth:`value`), so for a problem changed otherwise
        than through them (e.g. by :func:`dataclasses.replace`) only
        :meth:`gaitopt.optimize.solver.Solver.compatible`, which compares the assembled NLPs, can tell.

        Returns
        -------
        tuple
            ``(machine, ((key, value), ...), refine_points)``, hashable.
        """
        values = tuple((k, _frozen(self.value(k))) for k in structural_keys() if k != "machine")
        return (self.machine, values, tuple(self.settings.refine_points))

    def with_overrides(self, overrides) -> "Problem":
        """A new problem from this one's raw tables with dotted overrides applied."""
        return problem_from_dict(apply_overrides(self.raw, overrides, self.file), self.file, self.name)

    def describe(self) -> str:
        p, s = self.program, self.settings
        lo, hi = s.height_bounds
        return "\n".join([
            f"problem {self.name}: machine {self.machine.name}, {self.machine.n_legs} legs, "
            f"{self.machine.total_mass:.4g} kg",
            ("gait sequence: " + ", ".join(f"{n} {v:.4g} m/s x {c}" for n, v, c in zip(
                p.sequence.patterns, p.sequence.speeds, p.sequence.cycles)) + f" cycles of {p.sequence.cycle_time:.4g} s, "
             if p.sequence is not None else
             f"gait {getattr(p.table, 'name', 'custom')}: cycle {p.cycle_time:.4g} s x "
             f"{p.n_cycles}, speed {p.speed:.4g} m/s, stride {p.stride:.4g} m, ")
            + (f"yaw rate {p.yaw_rate:.4g} rad/s ({np.degrees(p.yaw_rate * p.cycle_time):.4g} deg per cycle), "
               if p.turning else "") + f"step height {p.step_height:.4g} m, "
            f"body height {p.body_height:.4g} m, {p.schedule.n_phases} phases",
            f"constraints: mu {s.mu:.3g}, min normal force {s.min_normal_force:.3g} N, body height "
            f"[{lo:.4g}, {hi:.4g}] m, tilt <= {s.attitude_bound:.3g} rad",
            f"solver: {s.formulation}, {self.nodes_per_phase} nodes per phase",
        ])


def _frozen(value):
    """``value`` hashable: lists as tuples, tables as sorted tuples of items."""
    if isinstance(value, dict):
        return tuple(sorted((k, _frozen(v)) for k, v in value.items()))
    if isinstance(value, (list, tuple)):
        return tuple(_frozen(v) for v in value)
    return value


def load_problem(path, overrides=()) -> Problem:
    """Read and validate a problem TOML file; ``overrides`` are ``"key=value"`` strings or a dict."""
    from ..machine.checks import read_regular_file

    path = Path(path)
    data = read_regular_file(path, ProblemFileError)
    try:
        raw = tomllib.loads(data.decode("utf-8"))
    except tomllib.TOMLDecodeError as e:
        raise ProblemFileError(f"malformed TOML: {e}", file=path) from None
    except UnicodeDecodeError:
        raise ProblemFileError("not a text file", file=path) from None
    except RecursionError:
        raise ProblemFileError(f"arrays or tables nested more than {MAX_DEPTH} deep", file=path) from None
    if overrides:
        raw = apply_overrides(raw, overrides, path)
    return problem_from_dict(raw, path, raw.get("name", path.stem))


def _table(raw, name, file):
    t = raw.get(name, {})
    if not isinstance(t, dict):
        raise _err(file, name, f"must be a table, got {type(t).__name__}")
    allowed = TABLES[name]
    for k in t:
        if k not in allowed:
            raise _err(file, f"{name}.{k}", f"unknown key; keys of [{name}] are {', '.join(allowed)}")
    for k, v in t.items():
        check_value(f"{name}.{k}", v, file)
    return {**DEFAULTS.get(name, {}), **t}


def problem_from_dict(raw: dict, file=None, name=None) -> Problem:
    """Validate the tables of a problem (see the module docstring)."""
    from .settings import BODY_WEIGHT_KEYS, FIELD_KEYS, Settings

    if not isinstance(raw, dict):
        raise _err(file, None, f"a problem must be a table, got {type(raw).__name__}")
    for k in raw:
        if k not in TABLES:
            raise _err(file, k, f"unknown key; top-level keys are {', '.join(TABLES)}")
    if "machine" not in raw:
        raise _err(file, "machine", "no [machine] table (give the machine inline, or machine = \"file\")")
    for k, v in raw.items():
        check_depth(v, k, file)
        if k in KEYS:
            check_value(k, v, file)
    _check_machine_keys(raw["machine"], file)
    gait, cons, cost, solver = (_table(raw, t, file) for t in ("gait", "constraints", "cost", "solver"))
    if "name" in raw:
        name = raw["name"]
    from ..machine.load import resolve_machine  # a table, or a file name relative to the problem file
    machine = resolve_machine(raw["machine"], file)
    check_machine_ranges(machine, file, "machine")
    name = check_name(str(name or (Path(file).stem if file else machine.name)), "name", file)
    nominal_q = _nominal_q(machine, gait.get("nominal_q"), file)
    terrain = _table(raw, "terrain", file) if "terrain" in raw else None
    program = _program(machine, gait, nominal_q, file, terrain)
    # constraints
    mu = _number(cons["mu"], file, "constraints.mu")
    fmin = _number(cons["min_normal_force"], file, "constraints.min_normal_force")
    att = _number(cons["attitude"], file, "constraints.attitude")
    lo, hi = _height_bounds(cons, program.body_height, file)
    for k in ("effort_limits", "velocity_limits"):
        check_value(f"constraints.{k}", cons[k], file)
    # cost
    weights = _weights(machine, cost["weights"], file)
    # the cost table's weights that are Settings fields (cost.regularization, cost.force_rate, ...)
    cost_fields = {f: _number(cost[k.split(".", 1)[1]], file, k) for f, k in FIELD_KEYS.items()
                   if k.startswith("cost.") and KEYS[k].kind == "float"}
    body_w = tuple(_number(cost[k.split(".", 1)[1]], file, k) for k in BODY_WEIGHT_KEYS)
    # solver
    form = check_value("solver.formulation", solver["formulation"], file)  # one of FORMULATIONS
    npp = _number(solver["nodes_per_phase"], file, "solver.nodes_per_phase")
    sub = _number(solver["sub_instants"], file, "solver.sub_instants")
    n_phases, n_cycles = program.schedule.n_phases, program.n_cycles
    check_size(npp * n_phases * n_cycles * (1 + sub), machine.n_legs, file,
               f" ({npp} per phase x {n_phases} phases x {n_cycles} cycles"
               + (f" x {1 + sub} for the sub-instants" if sub else "") + ")")
    opts = _solver_options(solver, file)
    if opts["hessian"] == "gauss-newton" and form != "analytic":
        raise _err(file, "solver.hessian", f'"gauss-newton" needs solver.formulation = "analytic", got {form!r} '
                   "(there the criterion is quadratic in the GDF variables and the curvature IPOPT needs is the "
                   "constraints'; use \"exact\")")
    settings = Settings(weights=tuple(map(tuple, weights)), formulation=form, mu=mu, min_normal_force=fmin,
                        height_bounds=(lo, hi), attitude_bound=att, **cost_fields,
                        joint_margin=_number(cons["joint_margin"], file, "constraints.joint_margin"),
                        leg_conditioning=_number(cons["leg_conditioning"], file, "constraints.leg_conditioning"),
                        cost_legs=check_value("cost.legs", cost["legs"], file),
                        effort_limits=cons["effort_limits"], velocity_limits=cons["velocity_limits"],
                        sub_instants=sub, body_weights=body_w,
                        condition_band=0.5 * float(opts["dense_tol"]),  # half the dense check's allowance
                        body_acceleration=check_value("solver.body_acceleration", solver["body_acceleration"], file),
                        underactuated=check_value("solver.underactuated", solver["underactuated"], file),
                        freedom=_freedom(gait, file))
    prob = Problem(name, Path(file) if file else None, raw, machine, program, nominal_q, settings, int(npp), opts)
    from .advice import check_feasibility

    check_feasibility(prob)  # bounds no plan can meet, from statics: before any work on the program's grid
    _ = prob.grid  # inverse kinematics of the whole program: reach errors surface here
    return prob


def _height_bounds(cons: dict, body_height: float, file) -> tuple:
    """``(min, max)`` of the body height: ``constraints.body_height`` (holding the program's height), else the
    program's height +- ``constraints.height_margin``."""
    if "body_height" not in cons:
        mg = _number(cons["height_margin"], file, "constraints.height_margin")
        return body_height - mg, body_height + mg
    bh = cons["body_height"]
    if not (isinstance(bh, list) and len(bh) == 2):
        raise _err(file, "constraints.body_height", "must be [min, max] in m")
    lo, hi = (_number(v, file, "constraints.body_height") for v in bh)
    if lo > hi:
        raise _err(file, "constraints.body_height", f"min {lo} exceeds max {hi}")
    if not lo <= body_height <= hi:
        raise _err(file, "constraints.body_height",
                   f"the program's body height {body_height:.4g} m is outside [{lo}, {hi}]")
    return lo, hi


def _solver_options(solver: dict, file) -> dict:
    """The solve's options of the ``[solver]`` table (:attr:`Problem.options`)."""
    return {"max_iter": _number(solver["max_iter"], file, "solver.max_iter"),
            "tol": _number(solver["tol"], file, "solver.tol"),
            "dense_samples": _number(solver["dense_samples"], file, "solver.dense_samples"),
            "dense_tol": _number(solver["dense_tol"], file, "solver.dense_tol"),
            "refinements": _number(solver["refinements"], file, "solver.refinements"),
            "print_level": _number(solver["print_level"], file, "solver.print_level"),
            "hessian": check_value("solver.hessian", solver["hessian"], file),
            "node_spacing": check_value("solver.node_spacing", solver["node_spacing"], file)}


def _check_machine_keys(machine, file) -> None:
    """The values of the machine's variation keys (:data:`gaitopt.optimize.keys.MACHINE_KEYS`, e.g.
    ``machine.payload.mass``) in a ``[machine]`` table, checked against the key table (type, range)."""
    if not isinstance(machine, dict):
        return
    for key in MACHINE_KEYS:
        node: Any = machine
        for part in key.split(".")[1:]:
            node = node.get(part) if isinstance(node, dict) else None
        if node is not None:
            check_value(key, node, file)


def _freedom(gait: dict, file):
    """The :class:`~gaitopt.optimize.freedom.Freedom` of ``gait.foothold_box`` and ``gait.phase_durations``."""
    from .freedom import Freedom

    out = {}
    for key, name in (("foothold_box", "[forward, lateral] half widths in m"),
                      ("phase_durations", "[min, max] factors of the nominal durations")):
        v = gait.get(key)
        if v is None:
            continue
        if not (isinstance(v, list) and len(v) == 2):
            raise _err(file, f"gait.{key}", f"must be {name}, got {v!r}")
        out[key] = tuple(_number(x, file, f"gait.{key}") for x in v)
    if "phase_durations" in out and not out["phase_durations"][0] <= 1.0 <= out["phase_durations"][1]:
        raise _err(file, "gait.phase_durations", f"must hold 1 (the nominal), got {list(out['phase_durations'])}")
    return Freedom(**out)


def _nominal_q(machine: Machine, value, file) -> np.ndarray:
    n = machine.n_legs
    if value is None:
        lo, hi = machine.limits("lower"), machine.limits("upper")
        known = np.isfinite(lo) & np.isfinite(hi) & (np.abs(lo) < 1e6) & (np.abs(hi) < 1e6)  # 1e16: "none"
        mid = np.where(known, 0.5 * (np.where(known, lo, 0.0) + np.where(known, hi, 0.0)), 0.0)
        return mid
    if isinstance(value, dict):
        q = _nominal_q(machine, None, file)
        for leg, v in value.items():
            if leg not in machine.leg_names:
                raise _err(file, f"gait.nominal_q.{leg}", f"no such leg (legs: {', '.join(machine.leg_names)})")
            q[machine.leg_index(leg)] = _vector3(v, file, f"gait.nominal_q.{leg}")
        return q
    arr = np.asarray(value, dtype=object)
    if arr.shape == (3,):
        return np.tile(_vector3(value, file, "gait.nominal_q"), (n, 1))
    if arr.shape == (n, 3):
        return np.array([_vector3(v, file, f"gait.nominal_q[{j}]") for j, v in enumerate(value)])
    raise _err(file, "gait.nominal_q", f"must be 3 numbers (every leg), {n} x 3 numbers, or a table per leg")


def _vector3(v, file, key):
    if not isinstance(v, list) or len(v) != 3:
        raise _err(file, key, f"must be 3 numbers, got {v!r}")
    return np.array([_number(x, file, key) for x in v])


def _weights(machine: Machine, value, file) -> np.ndarray:
    key = "cost.weights"
    if value == "effort":
        return machine.default_weights()
    if value == "uniform":
        return np.ones((machine.n_legs, 3))
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return np.full((machine.n_legs, 3), _number(value, file, key))
    if isinstance(value, dict):
        k = machine.default_weights()
        index = {n: (j, i) for j, leg in enumerate(machine.legs) for i, n in enumerate(leg.joint_names)}
        for name, v in value.items():
            if name not in index:
                raise _err(file, f"{key}.{name}", "no joint of that name")
            k[index[name]] = _number(v, file, f"{key}.{name}")
        return k
    raise _err(file, key, f"must be 'effort', 'uniform', a positive number or a table of joints, got {value!r}")


def _gait(gait: dict, key: str):
    """``gait[key]``, else the default of ``gait.<key>`` (:data:`gaitopt.optimize.keys.KEYS`)."""
    return gait.get(key, KEYS[f"gait.{key}"].default)


def _check_speed(gait: dict, file) -> None:
    """A speed or a step length is given, and neither is negative."""
    if "speed" not in gait and "step_length" not in gait:
        raise _err(file, "gait.speed", "give the body speed (m/s) or the step length (m)")
    for k in ("speed", "step_length"):  # a negative value would walk backwards without saying so
        v = gait.get(k)
        if isinstance(v, (int, float)) and not isinstance(v, bool) and v < 0:
            raise _err(file, f"gait.{k}", f"is negative ({v}), which walks backwards; give a positive "
                       "value and reverse gait.forward instead (e.g. forward = [-1, 0, 0])")


def _gait_table(machine: Machine, gait: dict, file):
    """The pattern name, :class:`~gaitopt.gait.phases.PhaseTable` or contact schedule that the gait table gives
    (exactly one of ``gait.pattern``, ``gait.offsets`` and ``gait.phases``)."""
    from ..gait import ContactSchedule, PhaseTable

    given = [k for k in ("pattern", "offsets", "phases") if k in gait]
    if len(given) != 1:
        raise _err(file, "gait.pattern", "give exactly one of pattern, offsets (with duty_factor) or phases")
    if "pattern" in gait:
        table = gait["pattern"]
        if not isinstance(table, str):
            raise _err(file, "gait.pattern", f"must be a string, got {table!r}")
        return table
    if "offsets" in gait:
        off = gait["offsets"]
        if not isinstance(off, dict) or set(off) != set(machine.leg_names):
            raise _err(file, "gait.offsets", f"must give a phase offset for every leg: {', '.join(machine.leg_names)}")
        if "duty_factor" not in gait:
            raise _err(file, "gait.duty_factor", "required with offsets")
        return PhaseTable(machine.leg_names, gait["duty_factor"], tuple(off[n] for n in machine.leg_names))
    ph = gait["phases"]
    if not isinstance(ph, list) or not all(isinstance(p, dict) and set(p) == {"stance", "duration"} for p in ph):
        raise _err(file, "gait.phases", "must be a list of {stance = [legs], duration = s}")
    return ContactSchedule.from_sets([(p["stance"], p["duration"]) for p in ph], machine.leg_names)


def _program(machine: Machine, gait: dict, nominal_q, file, terrain=None):
    from ..gait import GaitParameters, GaitProgram, make_program
    from ..gait.ik import LegIK
    from ..gait.terrain import terrain_from_table

    feet = gait.get("nominal_feet")
    if feet is None:
        feet = LegIK(machine).feet(np.zeros(3), np.zeros(3), nominal_q)
    try:
        for k in ("cycle_time", "step_height"):
            if k not in gait:
                raise _err(file, f"gait.{k}", "missing required key")
        if "segments" in gait:  # a gait sequence (gaitopt.gait.sequence)
            return _sequence(machine, gait, feet, file, terrain)
        _check_speed(gait, file)
        params = GaitParameters(
            cycle_time=gait["cycle_time"], step_height=gait["step_height"],
            nominal_feet=feet,  # type: ignore[arg-type]  # array_like (N, 3): GaitParameters makes it a tuple
            speed=gait.get("speed"), step_length=gait.get("step_length"), n_cycles=_gait(gait, "n_cycles"),
            body_height=gait.get("body_height"), duty_factor=gait.get("duty_factor"),
            forward=_gait(gait, "forward"), yaw_rate=gait.get("yaw_rate"),  # None: from turn_radius, else 0
            turn_radius=gait.get("turn_radius"), start=_gait(gait, "start"), stop=_gait(gait, "stop"))
        program = make_program(machine, _gait_table(machine, gait, file), params)
        if terrain is not None:
            ground = terrain_from_table(terrain, up=program.up, forward=program.forward)
            program = GaitProgram(program.schedule, program.params, program.table, ground, (), program.sequence)
    except GaitError as e:
        raise ProblemFileError(e.reason, file=file, key=e.key or "gait", instant=e.instant) from None
    return program


#: Keys of one segment of ``[[gait.segments]]``.
SEGMENT_KEYS = ("pattern", "speed", "cycles", "duty_factor")


def _sequence(machine, gait, feet, file, terrain):
    """The program of ``[[gait.segments]]`` (:func:`gaitopt.gait.sequence.make_sequence`)."""
    from ..gait import GaitParameters, GaitProgram
    from ..gait.sequence import Segment, make_sequence
    from ..gait.terrain import terrain_from_table

    for k in ("pattern", "offsets", "phases", "speed", "step_length", "n_cycles", "duty_factor", "yaw_rate",
              "turn_radius", "foothold_box", "phase_durations"):
        if k in gait:
            raise _err(file, f"gait.{k}", "not with gait.segments (each segment gives its pattern, speed and "
                       "cycles; a sequence walks straight with fixed footholds)")
    raw = gait["segments"]
    if not (isinstance(raw, list) and raw and all(isinstance(sg, dict) for sg in raw)):
        raise _err(file, "gait.segments", "must be a list of tables {pattern = name, speed = m/s, cycles = n}")
    segs = []
    for i, sg in enumerate(raw):
        key = f"gait.segments[{i}]"
        for k in sg:
            if k not in SEGMENT_KEYS:
                raise _err(file, f"{key}.{k}", f"unknown key; keys of a segment are {', '.join(SEGMENT_KEYS)}")
        for k in ("pattern", "speed", "cycles"):
            if k not in sg:
                raise _err(file, f"{key}.{k}", "missing required key")
        if not isinstance(sg["pattern"], str):
            raise _err(file, f"{key}.pattern", f"must be a pattern name, got {sg['pattern']!r}")
        cyc = sg["cycles"]
        if isinstance(cyc, bool) or not isinstance(cyc, int) or not 1 <= cyc <= 50:
            raise _err(file, f"{key}.cycles", f"must be an integer in [1, 50], got {cyc!r}")
        speed = _number(sg["speed"], file, f"{key}.speed")
        if not 0.0 <= speed <= 10.0:
            raise _err(file, f"{key}.speed", f"must be in [0, 10] m/s, got {speed}")
        beta = None if "duty_factor" not in sg else _number(sg["duty_factor"], file, f"{key}.duty_factor")
        segs.append(Segment(sg["pattern"], speed, cyc, beta))
    params = GaitParameters(cycle_time=gait["cycle_time"], step_height=gait["step_height"], nominal_feet=feet,
                            speed=segs[0].speed, body_height=gait.get("body_height"),
                            forward=_gait(gait, "forward"), start=_gait(gait, "start"),
                            stop=_gait(gait, "stop"))
    program = make_sequence(machine, segs, params)
    if terrain is not None:
        ground = terrain_from_table(terrain, up=program.up, forward=program.forward)
        program = GaitProgram(program.schedule, program.params, None, ground, (), program.sequence)
    return program


def build_grid(problem: Problem):
    """The program sampled on the shooting grid (see :func:`gaitopt.optimize.grid.build_grid`)."""
    from .grid import build_grid as build

    grid = build(problem)
    for what, attr in (("node times", "times"), ("foot positions", "foot_pos"), ("foot velocities", "foot_vel"),
                       ("foot accelerations", "foot_acc"), ("body positions", "body_pos"),
                       ("body velocities", "body_vel"), ("joint angles", "q_guess")):
        arr = np.asarray(getattr(grid, attr), dtype=float)
        bad = ~np.isfinite(arr)
        if np.any(bad):
            k = int(np.argwhere(bad)[0][0])
            t = np.asarray(grid.times, dtype=float)
            raise ProblemFileError(f"the program's {what} are not finite at node {k} (t={t[min(k, len(t) - 1)]:.4g} s)",
                                   file=problem.file, key="gait")
    return grid
