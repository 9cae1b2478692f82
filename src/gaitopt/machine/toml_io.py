"""The ``[machine]`` table of TOML machine and problem files.

Schema (every key is checked; unknown keys are errors)::

    [machine]
    name = "hexapod"
    gravity = [0, 0, -9.81]              # optional [m/s^2], default Z up
    # either a URDF (path relative to the TOML file):
    #   urdf = "robots/x.urdf"
    #   base = "trunk"                   # optional body link
    #   lock = { joint1 = 0.0 }          # optional: joints fixed at a position [rad or m] (an arm)
    #   foot_spheres = true              # optional: contact at the tip of each foot's collision sphere
    #   [machine.feet.FL]                # optional foot override per leg
    #   link = "FL_FOOT"
    #   offset = [0, 0, -0.02]
    # or the machine itself:
    [machine.body]
    name = "body"                        # optional, default "body"
    mass = 3.0                           # [kg]
    com = [0, 0, 0]                      # optional [m]
    inertia = [ixx, ixy, ixz, iyy, iyz, izz]   # [kg m^2] about the com; or 3x3,
                                         # or {ixx=.., iyy=.., izz=.., ixy=.., ixz=.., iyz=..},
                                         # or box = [x, y, z], or rod = length / {length, radius, axis}
    [[machine.legs]]
    name = "RF"
    foot = [0.15, 0, 0]                  # [m] in the third link's frame
    [[machine.legs.joints]]              # exactly three, from the body outwards
    name = "RF_coxa"
    type = "revolute"                    # or "continuous" (no lower/upper), "prismatic"
    axis = [0, 0, 1]                     # in the joint (child) frame, normalised
    xyz = [0.2, -0.1, 0]                 # optional origin [m] / [rad] in the parent frame
    rpy = [0, 0, -0.785]
    lower = -1                           # optional limits [rad or m], [rad/s or m/s], [N m or N]
    upper = 1
    velocity = 6
    effort = 6
    link = { name = "RF_coxa_link", mass = 0.08, rod = 0.05 }   # name defaults to "<joint>_link"
    # ... two more [[machine.legs.joints]]; an inline list ``joints = [{...}, ...]`` works too

    [[machine.legs]]
    name = "RM"
    like = "RF"                          # copy of a leg above, prefix "RF" -> "RM" in names
    xyz = [0, -0.1, 0]                   # optional overrides of joint 1's origin
    rpy = [0, 0, -1.5708]
    foot = [..]                          # optional override

Every problem raises :class:`gaitopt.errors.ProblemFileError` naming the file
and the dotted key (list indices from 0), e.g. ``machine.legs[2].joints[1].axis``.
"""
from __future__ import annotations

import json
import tomllib
from pathlib import Path

import numpy as np

from ..conventions import GRAVITY_DEFAULT
from ..errors import ModelError, ProblemFileError, URDFError
from .checks import check_machine_ranges, read_regular_file
from .generators import box_inertial, rod_inertial
from .model import Inertial, Joint, Leg, Link, Machine

__all__ = ["machine_from_table", "machine_to_table", "dump_machine_toml", "load_machine_toml", "MACHINE_TABLE_KEYS"]

_MACHINE_KEYS = ("name", "gravity", "urdf", "base", "feet", "lock", "foot_spheres", "body", "legs")
#: The keys of a ``[machine]`` table that describe a machine (those that vary one: :mod:`gaitopt.machine.variation`).
MACHINE_TABLE_KEYS = _MACHINE_KEYS
_INERTIAL_KEYS = ("mass", "com", "inertia", "box", "rod")
_BODY_KEYS = ("name",) + _INERTIAL_KEYS
_LINK_KEYS = _BODY_KEYS
_LEG_KEYS = ("name", "like", "foot", "joints", "xyz", "rpy")
_JOINT_KEYS = ("name", "type", "axis", "xyz", "rpy", "lower", "upper", "velocity", "effort", "link")
_JOINT_TYPES = ("revolute", "continuous", "prismatic")
_AXES = ("x", "y", "z")
#: Largest magnitude of any number of a [machine] table (the ranges of :data:`gaitopt.machine.checks.RANGES`
#: are checked on the machine too).
MAX_MAGNITUDE = 1e9


class _Reader:
    """Typed access to a table with errors naming the file and the dotted key."""

    def __init__(self, file):
        self.file = str(file)

    def error(self, message, key, leg=None):
        return ProblemFileError(message, file=self.file, key=key, leg=leg)

    def table(self, value, key, allowed, required=()):
        if not isinstance(value, dict):
            raise self.error(f"must be a table, got {value_kind(value)}", key)
        unknown = [k for k in value if k not in allowed]
        if unknown:
            raise self.error(f"unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(allowed)}",
                             key)
        missing = [k for k in required if k not in value]
        if missing:
            raise self.error(f"missing required key(s) {', '.join(map(repr, missing))}", key)
        return value

    def string(self, value, key):
        if not isinstance(value, str) or not value:
            raise self.error(f"must be a non-empty string, got {value_kind(value)}", key)
        return value

    def number(self, value, key):
        if isinstance(value, bool) or not isinstance(value, (int, float)):
            raise self.error(f"must be a finite number, got {value_kind(value)}", key)
        try:
            v = float(value)
        except OverflowError:
            v = float("inf")
        if not np.isfinite(v):
            raise self.error(f"must be a finite number, got {value_kind(value)}", key)
        if abs(v) > MAX_MAGNITUDE:
            raise self.error(f"must be within +-{MAX_MAGNITUDE:g}, got {v:g}", key)
        return v

    def vec3(self, value, key):
        if not isinstance(value, list) or len(value) != 3:
            raise self.error(f"must be a list of 3 numbers, got {value_kind(value)}", key)
        return tuple(self.number(v, f"{key}[{i}]") for i, v in enumerate(value))

    def inertia(self, value, key):
        """A 3x3 nested tuple from 6 numbers, a 3x3 list or a table of ixx..izz."""
        if isinstance(value, dict):
            value = self.table(value, key, ("ixx", "ixy", "ixz", "iyy", "iyz", "izz"), ("ixx", "iyy", "izz"))
            value = [value.get(k, 0.0) for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")]
        if isinstance(value, list) and len(value) == 6 and not any(isinstance(v, list) for v in value):
            ixx, ixy, ixz, iyy, iyz, izz = (self.number(v, f"{key}[{i}]") for i, v in enumerate(value))
            return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
        if isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) for r in value):
            return tuple(self.vec3(r, f"{key}[{i}]") for i, r in enumerate(value))
        raise self.error("must be 6 numbers [ixx, ixy, ixz, iyy, iyz, izz], a 3x3 list or a table "
                         f"{{ixx, iyy, izz, ixy, ixz, iyz}}, got {value_kind(value)}", key)

    def inertial(self, tbl, key, leg=None) -> Inertial:
        """An :class:`Inertial` from ``mass`` and ``com`` plus ``inertia``, ``box`` or ``rod``."""
        mass = self.number(tbl["mass"], f"{key}.mass")
        if mass < 0:
            raise self.error(f"mass must be >= 0, got {mass}", f"{key}.mass", leg)
        shapes = [k for k in ("inertia", "box", "rod") if k in tbl]
        if len(shapes) > 1:
            raise self.error(f"give only one of inertia, box, rod (got {', '.join(shapes)})", key, leg)
        com = self.vec3(tbl["com"], f"{key}.com") if "com" in tbl else (0.0, 0.0, 0.0)
        try:
            if "box" in tbl:
                size = self.vec3(tbl["box"], f"{key}.box")
                if min(size) <= 0:
                    raise self.error(f"box sizes must be > 0, got {list(size)}", f"{key}.box", leg)
                return box_inertial(mass, size, com)
            if "rod" in tbl:
                if "com" in tbl:
                    raise self.error("a rod places its centre of mass at half its length; drop 'com'", key, leg)
                return self._rod(mass, tbl["rod"], f"{key}.rod", leg)
            inertia = self.inertia(tbl["inertia"], f"{key}.inertia") if "inertia" in tbl else np.zeros((3, 3))
            return Inertial(mass, com, inertia)
        except ModelError as e:
            raise self.error(e.reason, key, leg) from None

    def _rod(self, mass, value, key, leg):
        if not isinstance(value, dict):
            return rod_inertial(mass, self._positive(value, key, leg))
        value = self.table(value, key, ("length", "radius", "axis"), ("length",))
        length = self._positive(value["length"], f"{key}.length", leg)
        radius = self._positive(value.get("radius", 0.01), f"{key}.radius", leg)
        axis = value.get("axis", "x")
        if axis not in _AXES:
            raise self.error(f"must be one of 'x', 'y', 'z', got {value_kind(axis)}", f"{key}.axis", leg)
        return rod_inertial(mass, length, radius, _AXES.index(axis))

    def _positive(self, value, key, leg):
        v = self.number(value, key)
        if v <= 0:
            raise self.error(f"must be > 0, got {v}", key, leg)
        return v


def value_kind(value) -> str:
    """How a value of the wrong type is named in an error: "a table", "a list of 2", "str 'x'"."""
    if isinstance(value, dict):
        return "a table"
    if isinstance(value, list):
        return f"a list of {len(value)}"
    return f"{type(value).__name__} {value!r}"


# --------------------------------------------------------------------------- reading

def _joint(r: _Reader, tbl, key, leg):
    tbl = r.table(tbl, key, _JOINT_KEYS, ("name", "type", "axis", "link"))
    name = r.string(tbl["name"], f"{key}.name")
    kind = r.string(tbl["type"], f"{key}.type")
    if kind not in _JOINT_TYPES:
        raise r.error(f"must be one of {', '.join(_JOINT_TYPES)}, got {kind!r}", f"{key}.type", leg)
    if kind == "continuous":
        given = [k for k in ("lower", "upper") if k in tbl]
        if given:
            raise r.error(f"a continuous joint has no position limits (got {', '.join(given)})", key, leg)
    axis = r.vec3(tbl["axis"], f"{key}.axis")
    if np.linalg.norm(axis) < 1e-9:
        raise r.error(f"joint '{name}': axis is zero", f"{key}.axis", leg)
    xyz = r.vec3(tbl["xyz"], f"{key}.xyz") if "xyz" in tbl else (0.0, 0.0, 0.0)
    rpy = r.vec3(tbl["rpy"], f"{key}.rpy") if "rpy" in tbl else (0.0, 0.0, 0.0)
    limits = {a: r.number(tbl[a], f"{key}.{a}") if a in tbl else None
              for a in ("lower", "upper", "velocity", "effort")}
    try:
        joint = Joint(name, kind, axis, xyz, rpy, **limits)
    except ModelError as e:
        raise r.error(e.reason, key, leg) from None
    lk = f"{key}.link"
    ltbl = r.table(tbl["link"], lk, _LINK_KEYS, ("mass",))
    lname = r.string(ltbl["name"], f"{lk}.name") if "name" in ltbl else f"{name}_link"
    inertial = r.inertial(ltbl, lk, leg)
    try:
        return joint, Link(lname, inertial)
    except ModelError as e:
        raise r.error(e.reason, lk, leg) from None


def _rename(r, name, src, dst, key, leg):
    if not name.startswith(src):
        raise r.error(f"cannot copy leg '{src}': name '{name}' does not start with '{src}'", key, leg)
    return dst + name[len(src):]


def _leg(r: _Reader, tbl, key, done: dict):
    tbl = r.table(tbl, key, _LEG_KEYS, ("name",))
    name = r.string(tbl["name"], f"{key}.name")
    if "like" not in tbl:
        for k in ("xyz", "rpy"):
            if k in tbl:
                raise r.error(f"'{k}' overrides joint 1 of a copied leg; without 'like' give it in joints[0]",
                              f"{key}.{k}", name)
        for k in ("joints", "foot"):
            if k not in tbl:
                raise r.error(f"missing required key '{k}'", key, name)
        joints = tbl["joints"]
        if not isinstance(joints, list) or len(joints) != 3:
            raise r.error(f"must be a list of exactly 3 joint tables, got {value_kind(joints)}", f"{key}.joints",
                          name)
        pairs = [_joint(r, j, f"{key}.joints[{i}]", name) for i, j in enumerate(joints)]
        foot = r.vec3(tbl["foot"], f"{key}.foot")
        js, ls = zip(*pairs)
    else:
        if "joints" in tbl:
            raise r.error("give either 'like' or 'joints', not both", key, name)
        src = r.string(tbl["like"], f"{key}.like")
        if src not in done:
            raise r.error(f"no leg '{src}' defined above (legs so far: {', '.join(done) or 'none'})",
                          f"{key}.like", name)
        base = done[src]
        js = [Joint(_rename(r, j.name, src, name, f"{key}.like", name), j.kind, j.axis, j.origin_xyz,
                    j.origin_rpy, j.lower, j.upper, j.velocity, j.effort) for j in base.joints]
        ls = [Link(_rename(r, k.name, src, name, f"{key}.like", name), k.inertial) for k in base.links]
        xyz = r.vec3(tbl["xyz"], f"{key}.xyz") if "xyz" in tbl else js[0].origin_xyz
        rpy = r.vec3(tbl["rpy"], f"{key}.rpy") if "rpy" in tbl else js[0].origin_rpy
        j0 = js[0]
        js[0] = Joint(j0.name, j0.kind, j0.axis, xyz, rpy, j0.lower, j0.upper, j0.velocity, j0.effort)
        foot = r.vec3(tbl["foot"], f"{key}.foot") if "foot" in tbl else base.foot
    try:
        return Leg(name, tuple(js), tuple(ls), foot)
    except ModelError as e:
        raise r.error(e.reason, key, name) from None


def _from_urdf(r: _Reader, tbl, key_prefix):
    from .urdf import load_urdf

    for k in ("body", "legs"):
        if k in tbl:
            raise r.error(f"'{k}' cannot be given together with 'urdf'", f"{key_prefix}.{k}")
    rel = r.string(tbl["urdf"], f"{key_prefix}.urdf")
    if rel.startswith("example-robot-data:"):  # a URDF shipped inside the example-robot-data wheel
        from .urdf import example_robot_data_path
        try:
            path = example_robot_data_path(rel)
        except URDFError as e:
            raise r.error(e.reason, f"{key_prefix}.urdf") from e
    else:
        path = Path(rel) if Path(rel).is_absolute() else Path(r.file).parent / rel
    feet = None
    if "feet" in tbl:
        fk = f"{key_prefix}.feet"
        if not isinstance(tbl["feet"], dict):
            raise r.error(f"must be a table of legs, got {value_kind(tbl['feet'])}", fk)
        feet = {}
        for leg, spec in tbl["feet"].items():
            spec = r.table(spec, f"{fk}.{leg}", ("link", "offset"))
            feet[leg] = {}
            if "link" in spec:
                feet[leg]["link"] = r.string(spec["link"], f"{fk}.{leg}.link")
            if "offset" in spec:
                feet[leg]["offset"] = r.vec3(spec["offset"], f"{fk}.{leg}.offset")
    base = r.string(tbl["base"], f"{key_prefix}.base") if "base" in tbl else None
    locked = None
    if "lock" in tbl:  # {joint = position}: joints fixed before the legs are sought (an arm, a head)
        lk = f"{key_prefix}.lock"
        if not isinstance(tbl["lock"], dict):
            raise r.error(f"must be a table of joint = position (rad or m), got {value_kind(tbl['lock'])}", lk)
        locked = {name: r.number(v, f"{lk}.{name}") for name, v in tbl["lock"].items()}
    try:
        spheres = tbl.get("foot_spheres", False)
        if not isinstance(spheres, bool):
            raise r.error(f"must be true or false, got {value_kind(spheres)}", f"{key_prefix}.foot_spheres")
        machine = load_urdf(path, feet=feet, base=base, locked=locked, foot_spheres=spheres)
    except URDFError as e:
        raise r.error(str(e), f"{key_prefix}.urdf") from e
    return machine


def machine_from_table(table: dict, file, key_prefix: str = "machine") -> Machine:
    """Build a :class:`Machine` from the ``[machine]`` table of a TOML file.

    Parameters
    ----------
    table : dict
        The parsed ``[machine]`` table (see the module docstring for its schema).
    file : str or Path
        The TOML file: named in errors, and the directory ``urdf`` paths are relative to.
    key_prefix : str
        Dotted key of ``table`` in its file, used in error keys.

    Returns
    -------
    Machine

    Raises
    ------
    ProblemFileError
        Naming the file and the dotted key at fault: unknown keys (with the allowed
        ones), missing keys, wrong types, and invalid values (negative mass,
        non-positive-definite inertia, triangle inequality, zero axis, ...).
    """
    r = _Reader(file)
    tbl = r.table(table, key_prefix, _MACHINE_KEYS)
    gravity = r.vec3(tbl["gravity"], f"{key_prefix}.gravity") if "gravity" in tbl else None
    name = r.string(tbl["name"], f"{key_prefix}.name") if "name" in tbl else None
    if "urdf" in tbl:
        m = _from_urdf(r, tbl, key_prefix)
        try:
            return Machine(name or m.name, m.body, m.legs, m.gravity if gravity is None else gravity)
        except ModelError as e:
            raise r.error(e.reason, key_prefix) from None
    for k in ("feet", "base", "lock", "foot_spheres"):
        if k in tbl:
            raise r.error(f"'{k}' applies only together with 'urdf'", f"{key_prefix}.{k}")
    missing = [k for k in ("name", "body", "legs") if k not in tbl]
    if missing:
        raise r.error(f"missing required key(s) {', '.join(map(repr, missing))} (or give 'urdf')", key_prefix)
    bk = f"{key_prefix}.body"
    btbl = r.table(tbl["body"], bk, _BODY_KEYS, ("mass",))
    bname = r.string(btbl["name"], f"{bk}.name") if "name" in btbl else "body"
    body = Link(bname, r.inertial(btbl, bk))
    legs_value = tbl["legs"]
    if not isinstance(legs_value, list) or not legs_value:
        raise r.error(f"must be a list of leg tables ([[{key_prefix}.legs]]), got {value_kind(legs_value)}",
                      f"{key_prefix}.legs")
    done: dict = {}
    for i, lt in enumerate(legs_value):
        leg = _leg(r, lt, f"{key_prefix}.legs[{i}]", done)
        if leg.name in done:
            raise r.error(f"leg name '{leg.name}' is used twice", f"{key_prefix}.legs[{i}].name", leg.name)
        done[leg.name] = leg
    try:
        return Machine(name, body, tuple(done.values()), GRAVITY_DEFAULT if gravity is None else gravity)
    except ModelError as e:
        key = f"{key_prefix}.legs[{list(done).index(e.leg)}]" if e.leg in done else key_prefix
        raise r.error(e.reason, key, e.leg) from None


# --------------------------------------------------------------------------- writing

def _inertial_table(name, inertial: Inertial) -> dict:
    I = inertial.inertia
    return {"name": name, "mass": inertial.mass, "com": list(inertial.com),
            "inertia": [I[0][0], I[0][1], I[0][2], I[1][1], I[1][2], I[2][2]]}


def machine_to_table(machine: Machine) -> dict:
    """The ``[machine]`` table of ``machine`` (explicit form, no ``like``/``box``/``rod``).

    ``machine_from_table(machine_to_table(m), file) == m`` holds exactly.
    """
    legs = []
    for leg in machine.legs:
        joints = []
        for j, k in zip(leg.joints, leg.links):
            jt = {"name": j.name, "type": j.kind, "axis": list(j.axis), "xyz": list(j.origin_xyz),
                  "rpy": list(j.origin_rpy)}
            jt.update({a: getattr(j, a) for a in ("lower", "upper", "velocity", "effort")
                       if getattr(j, a) is not None})
            jt["link"] = _inertial_table(k.name, k.inertial)
            joints.append(jt)
        legs.append({"name": leg.name, "foot": list(leg.foot), "joints": joints})
    return {"name": machine.name, "gravity": list(machine.gravity),
            "body": _inertial_table(machine.body.name, machine.body.inertial), "legs": legs}


def _toml(value) -> str:
    """A TOML inline value (str, float, int, list, dict)."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, str):
        return json.dumps(value)
    if isinstance(value, (int, float)):
        return repr(float(value))
    if isinstance(value, (list, tuple)):
        return "[" + ", ".join(_toml(v) for v in value) + "]"
    if isinstance(value, dict):
        return "{ " + ", ".join(f"{_key(k)} = {_toml(v)}" for k, v in value.items()) + " }"
    raise TypeError(f"cannot write {type(value).__name__} as TOML")


def _key(k: str) -> str:
    return k if k.replace("_", "").replace("-", "").isalnum() and k.isascii() else json.dumps(k)


def dump_machine_toml(machine: Machine) -> str:
    """A TOML machine file (``[machine]`` table) describing ``machine`` exactly.

    Floats are written with ``repr`` so that reading the text back gives the same
    machine bit for bit.
    """
    t = machine_to_table(machine)
    out = ["[machine]", f"name = {_toml(t['name'])}", f"gravity = {_toml(t['gravity'])}", "",
           "[machine.body]"]
    out += [f"{k} = {_toml(v)}" for k, v in t["body"].items()]
    for leg in t["legs"]:
        out += ["", "[[machine.legs]]", f"name = {_toml(leg['name'])}", f"foot = {_toml(leg['foot'])}"]
        for j in leg["joints"]:
            out += ["", "[[machine.legs.joints]]"]
            out += [f"{k} = {_toml(v)}" for k, v in j.items()]
    return "\n".join(out) + "\n"


def read_toml_document(path) -> dict:
    """The TOML document of a (regular, UTF-8) file; ProblemFileError naming the file and the fault."""
    path = Path(path)
    data = read_regular_file(path, ProblemFileError)
    try:
        text = data.decode("utf-8")
    except UnicodeDecodeError:
        raise ProblemFileError("not a text file (not UTF-8)", file=path) from None
    try:
        doc = tomllib.loads(text)
    except tomllib.TOMLDecodeError as e:
        raise ProblemFileError(f"malformed TOML: {e}", file=path) from None
    except RecursionError:
        raise ProblemFileError("arrays or tables nested too deeply", file=path) from None
    return doc


def load_machine_toml(path) -> Machine:
    """Read the ``[machine]`` table of a TOML machine or problem file.

    Raises
    ------
    ProblemFileError
        If the file is missing or malformed (naming the line), has no
        ``[machine]`` table, or the table is invalid.
    """
    path = Path(path)
    doc = read_toml_document(path)
    if "machine" not in doc:
        raise ProblemFileError(f"no [machine] table (top-level keys: {', '.join(doc) or 'none'})", file=path)
    machine = machine_from_table(doc["machine"], path)
    check_machine_ranges(machine, path, "machine")
    return machine
