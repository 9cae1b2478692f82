"""Design variations of a loaded machine: a payload, scaled leg segments and hips, scaled limits.

The keys of a ``[machine]`` table that change the machine a problem file resolves (a table, a TOML machine
file or a URDF), applied after the machine is built, in this order:

1. ``scale = {coxa = s1, femur = s2, tibia = s3}``: every leg's k-th segment stretched by its factor
   (:func:`scale_segments`);
2. ``hip_scale = [sx, sy]`` or ``[sx, sy, sz]``: the first joints' origins (the hips) scaled along the
   body axes (:func:`scale_hips`);
3. ``effort_scale``, ``velocity_scale``: the joints' effort and velocity limits multiplied, one factor for
   every joint or three (first, second, third joint of every leg) (:func:`scale_limits`);
4. ``payload = {mass, position, inertia}``: a rigid payload fixed to the body (:func:`add_payload`).

A problem file whose machine is a file gives it as ``file`` beside these keys::

    [machine]
    file = "machines/hexapod.toml"          # or a .urdf, or "example-robot-data:<path>"
    payload = { mass = 2.0, position = [0.0, 0.0, 0.05] }
    scale = { femur = 1.2, tibia = 0.8667 }

and ``--set machine.payload.mass=2`` on a problem with ``machine = "file"`` makes that table
(:func:`gaitopt.optimize.problem.apply_overrides`). The keys' types, units and ranges are declared in
:data:`gaitopt.optimize.keys.KEYS` (with the constants of this module); this module checks what the key table
cannot (shapes, the payload's box, zero-length segments) and raises
:class:`~gaitopt.errors.ProblemFileError` naming the key.

Segment scaling (the stretch model)
-----------------------------------
Segment k of a leg runs from the origin of link k's frame (on joint k's axis) to the next joint's origin
(``joints[k + 1].origin_xyz``) or, for the third link, to the foot (``leg.foot``): the vector ``d`` in link k's
frame, of length ``|d|`` and direction ``a = d / |d|``. Scaling it by ``s`` moves the next joint (or the foot)
to ``s d`` and stretches the link's material by ``s`` along ``a`` from the link origin, every point ``r``
moving to ``S r`` with ``S = 1 + (s - 1) a a^T``, its density kept (the cross-section is unchanged):

- mass ``m' = s m`` (the linear density kept);
- centre of mass ``c' = S c`` (its component along the segment times ``s``, the transverse ones kept);
- second moment about the CoM ``E = integral of (r - c)(r - c)^T dm = tr(I) / 2 * 1 - I`` becomes
  ``E' = s S E S`` (every mass element ``s`` times heavier, its offset stretched), and the inertia about the
  CoM ``I' = tr(E') 1 - E'``.

For a link along its segment axis this is: the moment about the segment axis times ``s``, the moments about
the transverse axes ``s^3`` times their along-axis part plus ``s`` times their cross-section part. For a
uniform box (the ``rod`` of a TOML machine) of length L along ``a`` it is exactly the box of length ``s L``
and mass ``s m``; for a thin rod the transverse moments scale as ``s^3``. The rule is defined for any inertia
(the stretched second moment stays positive semi-definite, so the inertia stays physical). A scale of 1 leaves
the machine as it is (the same objects). The joints' axes, placements' rotations, position, velocity and
effort limits are kept. A URDF machine is scaled the same way, each link as the merged rigid body the
reader made of it; a segment of zero length (the next joint's origin at the link origin, as in legs whose
first two axes meet) cannot be stretched and is refused naming the key and the leg.

Payload
-------
A payload of mass ``m_p`` with its centre at ``p`` (body frame, default the body link's centre of mass) and
inertia ``I_p`` about its own centre (body axes, default zero: a point mass) is merged into the body link by
the parallel-axis theorem: ``M = m_b + m_p``, ``c = (m_b c_b + m_p p) / M`` and
``I = I_b + m_b X(c_b - c) + I_p + m_p X(p - c)`` with ``X(d) = |d|^2 1 - d d^T``. ``p`` must lie within
:data:`PAYLOAD_BOX` times the body's size (the largest distance of a hip, a first joint's origin, from the
body frame's origin) of the body's centre of mass along each body axis.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import ModelError, ProblemFileError
from .model import Inertial, Leg, Link, Machine
from .toml_io import value_kind

__all__ = ["Variation", "VARIATION_KEYS", "SEGMENTS", "PAYLOAD_MASS_RANGE", "SCALE_RANGE", "LIMIT_SCALE_RANGE",
           "PAYLOAD_BOX", "PAYLOAD_POSITION_RANGE", "PAYLOAD_INERTIA_RANGE", "split_variation", "parse_variation",
           "apply_variation", "add_payload", "combine_inertials", "scale_segments", "stretch_inertial",
           "segment_vector", "scale_hips", "scale_limits", "body_size"]

#: The segments of a leg, in order: the links of its first, second and third joints (``machine.scale.<name>``).
SEGMENTS = ("coxa", "femur", "tibia")
#: The keys of a ``[machine]`` table that vary the machine (and ``file``, the machine file they vary).
VARIATION_KEYS = ("file", "payload", "scale", "hip_scale", "effort_scale", "velocity_scale")
#: Keys of ``machine.payload``.
PAYLOAD_KEYS = ("mass", "position", "inertia")
#: Allowed payload mass [kg].
PAYLOAD_MASS_RANGE = (0.0, 1000.0)
#: Allowed range of every payload position coordinate [m] (before the box of :data:`PAYLOAD_BOX`).
PAYLOAD_POSITION_RANGE = (-1000.0, 1000.0)
#: Allowed range of every entry of the payload's inertia [kg m^2].
PAYLOAD_INERTIA_RANGE = (-1000.0, 1000.0)
#: Allowed segment and hip scales (``machine.scale.*``, ``machine.hip_scale``) [1].
SCALE_RANGE = (0.01, 10.0)
#: Allowed effort and velocity scales [1].
LIMIT_SCALE_RANGE = (0.01, 100.0)
#: The payload's centre must lie within this many body sizes of the body's centre of mass, along each axis.
PAYLOAD_BOX = 10.0


@dataclass(frozen=True)
class Variation:
    """What :func:`apply_variation` does to a machine (defaults: nothing).

    Attributes
    ----------
    segment_scales : (3,) tuple of float
        Scale of the first, second and third segment of every leg [1].
    hip_scale : (3,) tuple of float
        Scale of the first joints' origins along the body's x, y, z axes [1].
    effort_scale, velocity_scale : (3,) tuple of float
        Factors of the effort and velocity limits of the first, second and third joint of every leg [1].
    payload_mass : float
        [kg].
    payload_position : (3,) tuple of float or None
        [m], body frame; None: the body link's centre of mass.
    payload_inertia : 3x3 tuple or None
        [kg m^2] about the payload's centre, body axes; None: a point mass.
    """

    segment_scales: tuple = (1.0, 1.0, 1.0)
    hip_scale: tuple = (1.0, 1.0, 1.0)
    effort_scale: tuple = (1.0, 1.0, 1.0)
    velocity_scale: tuple = (1.0, 1.0, 1.0)
    payload_mass: float = 0.0
    payload_position: tuple | None = None
    payload_inertia: tuple | None = None

    @property
    def has_payload(self) -> bool:
        """Whether the payload adds anything (a mass or an inertia)."""
        return self.payload_mass > 0.0 or (self.payload_inertia is not None and np.any(self.payload_inertia))

    @property
    def is_identity(self) -> bool:
        """Whether the variation leaves every machine as it is."""
        ones = (1.0, 1.0, 1.0)
        return (self.segment_scales == ones and self.hip_scale == ones and self.effort_scale == ones
                and self.velocity_scale == ones and not self.has_payload and self.payload_position is None)


# --------------------------------------------------------------------------- reading

def split_variation(table: dict) -> tuple:
    """``(base, variation)``: a ``[machine]`` table without its variation keys, and those keys.

    Parameters
    ----------
    table : dict
        A ``[machine]`` table.

    Returns
    -------
    (dict or str, dict)
        The base: the table without :data:`VARIATION_KEYS`, or the string of its ``file`` key; the variation
        keys (without ``file``), ``{}`` when there are none.
    """
    var = {k: v for k, v in table.items() if k in VARIATION_KEYS and k != "file"}
    if "file" in table:
        return table["file"], var
    return {k: v for k, v in table.items() if k not in VARIATION_KEYS}, var


def _err(file, key, message, leg=None):
    return ProblemFileError(message, file=file, key=key, leg=leg)


def _number(value, key, file, rng, unit="") -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise _err(file, key, f"must be a number, got {value_kind(value)}")
    try:
        v = float(value)
    except OverflowError:
        v = float("inf")
    if not np.isfinite(v):
        raise _err(file, key, f"must be finite, got {value!r}")
    lo, hi = rng
    if not lo <= v <= hi:
        raise _err(file, key, f"must be in [{lo:g}, {hi:g}]{' ' + unit if unit else ''}, got {v:g}")
    return v


def _factors(value, key, file, rng, sizes=(1, 3)) -> tuple:
    """Factors as 3 floats: a number (every joint or axis), or a list of one of ``sizes`` numbers (one
    broadcast to all three; two for x, y with z kept at 1)."""
    if isinstance(value, list):
        if len(value) not in sizes:
            raise _err(file, key, f"must be a list of {' or '.join(map(str, sizes))} numbers, got {value_kind(value)}")
        vals = tuple(_number(v, f"{key}[{i}]", file, rng) for i, v in enumerate(value))
        return vals * 3 if len(vals) == 1 else vals + (1.0,) * (3 - len(vals))
    if 1 not in sizes:
        raise _err(file, key, f"must be a list of {' or '.join(map(str, sizes))} numbers, got {value_kind(value)}")
    v = _number(value, key, file, rng)
    return (v, v, v)


def _inertia(value, key, file) -> tuple:
    """A 3x3 tuple from 6 numbers [ixx, ixy, ixz, iyy, iyz, izz], a 3x3 list or {ixx, iyy, izz, ...}."""
    rng = PAYLOAD_INERTIA_RANGE
    names = ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")
    if isinstance(value, dict):
        unknown = [k for k in value if k not in names]
        if unknown:
            raise _err(file, key, f"unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(names)}")
        value = [value.get(k, 0.0) for k in names]
    if isinstance(value, list) and len(value) == 6 and not any(isinstance(v, list) for v in value):
        ixx, ixy, ixz, iyy, iyz, izz = (_number(v, f"{key}[{i}]", file, rng) for i, v in enumerate(value))
        return ((ixx, ixy, ixz), (ixy, iyy, iyz), (ixz, iyz, izz))
    if isinstance(value, list) and len(value) == 3 and all(isinstance(r, list) and len(r) == 3 for r in value):
        return tuple(tuple(_number(v, f"{key}[{i}][{j}]", file, rng) for j, v in enumerate(r))
                     for i, r in enumerate(value))
    raise _err(file, key, "must be 6 numbers [ixx, ixy, ixz, iyy, iyz, izz] [kg m^2], a 3x3 list or a table "
                          f"{{ixx, iyy, izz, ixy, ixz, iyz}}, got {value_kind(value)}")


def _payload(pay, pk: str, file) -> dict:
    """The payload keywords of :class:`Variation` from the table ``pay`` at key ``pk``."""
    kw = {}
    if not isinstance(pay, dict):
        raise _err(file, pk, f"must be a table {{mass, position, inertia}}, got {value_kind(pay)}")
    unknown = [k for k in pay if k not in PAYLOAD_KEYS]
    if unknown:
        raise _err(file, pk, f"unknown key(s) {', '.join(map(repr, unknown))}; allowed: {', '.join(PAYLOAD_KEYS)}")
    if "mass" in pay:
        kw["payload_mass"] = _number(pay["mass"], f"{pk}.mass", file, PAYLOAD_MASS_RANGE, "kg")
    if "position" in pay:
        pos = pay["position"]
        if not isinstance(pos, list) or len(pos) != 3:
            raise _err(file, f"{pk}.position", f"must be 3 numbers [m] in the body frame, got {value_kind(pos)}")
        kw["payload_position"] = tuple(_number(v, f"{pk}.position[{i}]", file, PAYLOAD_POSITION_RANGE, "m")
                                       for i, v in enumerate(pos))
    if "inertia" in pay:
        inertia = _inertia(pay["inertia"], f"{pk}.inertia", file)
        try:
            Inertial(0.0, (0.0, 0.0, 0.0), inertia)
        except ModelError as e:
            raise _err(file, f"{pk}.inertia", e.reason) from None
        kw["payload_inertia"] = inertia
    return kw


def _segment_scales(sc, sk: str, file) -> tuple:
    """The factor of each segment from the table ``sc`` at key ``sk`` (1 for a segment it does not name)."""
    if not isinstance(sc, dict):
        raise _err(file, sk, f"must be a table {{{', '.join(SEGMENTS)}}} of factors, got {value_kind(sc)}")
    unknown = [k for k in sc if k not in SEGMENTS]
    if unknown:
        raise _err(file, sk, f"unknown segment(s) {', '.join(map(repr, unknown))}; the segments are "
                             f"{', '.join(SEGMENTS)} (the links of the first, second and third joint)")
    return tuple(_number(sc[s], f"{sk}.{s}", file, SCALE_RANGE) if s in sc else 1.0 for s in SEGMENTS)


def parse_variation(table: dict, file=None, key_prefix: str = "machine") -> Variation:
    """The :class:`Variation` of the variation keys of a ``[machine]`` table (see :func:`split_variation`).

    Parameters
    ----------
    table : dict
        ``{payload, scale, hip_scale, effort_scale, velocity_scale}`` (any of them).
    file : path, optional
        Named in errors.
    key_prefix : str
        The dotted key of the ``[machine]`` table.

    Returns
    -------
    Variation

    Raises
    ------
    ProblemFileError
        Naming the key: an unknown key, a wrong type or shape, a value out of range (a negative payload mass,
        a scale of zero or below :data:`SCALE_RANGE`), an invalid payload inertia.
    """
    kw = {}
    if "payload" in table:
        kw.update(_payload(table["payload"], f"{key_prefix}.payload", file))
    if "scale" in table:
        kw["segment_scales"] = _segment_scales(table["scale"], f"{key_prefix}.scale", file)
    if "hip_scale" in table:
        kw["hip_scale"] = _factors(table["hip_scale"], f"{key_prefix}.hip_scale", file, SCALE_RANGE, (2, 3))
    for name in ("effort_scale", "velocity_scale"):
        if name in table:
            kw[name] = _factors(table[name], f"{key_prefix}.{name}", file, LIMIT_SCALE_RANGE)
    unknown = [k for k in table if k not in VARIATION_KEYS]
    if unknown:
        raise _err(file, f"{key_prefix}.{unknown[0]}", "not a key that varies the machine (those are "
                   + ", ".join(k for k in VARIATION_KEYS if k != "file") + ")")
    return Variation(**kw)


# --------------------------------------------------------------------------- the physics

def combine_inertials(a: Inertial, b: Inertial) -> Inertial:
    """Two rigid bodies fixed together, in one frame: the parallel-axis theorem about their common centre.

    Parameters
    ----------
    a, b : Inertial
        Mass [kg], centre of mass [m] and inertia about it [kg m^2], in the same frame and axes.

    Returns
    -------
    Inertial
        ``M = m_a + m_b``, ``c = (m_a c_a + m_b c_b) / M`` (``c_a`` if M = 0) and
        ``I = I_a + m_a X(c_a - c) + I_b + m_b X(c_b - c)``, ``X(d) = |d|^2 1 - d d^T``.
    """
    ma, mb = a.mass, b.mass
    ca, cb = a.com_array, b.com_array
    m = ma + mb
    c = (ma * ca + mb * cb) / m if m > 0 else ca

    def shift(mass, d):
        return mass * (float(d @ d) * np.eye(3) - np.outer(d, d))

    inertia = a.inertia_array + shift(ma, ca - c) + b.inertia_array + shift(mb, cb - c)
    return Inertial(m, tuple(c), 0.5 * (inertia + inertia.T))


def body_size(machine: Machine) -> float:
    """The body's size [m]: the largest distance of a hip (a first joint's origin) from the body frame's origin
    (1 m if every hip is at the origin)."""
    d = max(float(np.linalg.norm(leg.joints[0].origin_xyz)) for leg in machine.legs)
    return d if d > 1e-9 else 1.0


def add_payload(machine: Machine, mass: float, position=None, inertia=None, *, file=None,
                key: str = "machine.payload") -> Machine:
    """``machine`` with a rigid payload fixed to its body, merged into the body link (see the module docstring).

    Parameters
    ----------
    machine : Machine
    mass : float
        Payload mass [kg], >= 0.
    position : 3 numbers, optional
        Centre of the payload [m] in the body frame; default the body link's centre of mass.
    inertia : 3x3 or 6 numbers, optional
        Inertia of the payload about its centre [kg m^2], body axes; default zero (a point mass).
    file, key : optional
        Named in errors (the payload's dotted key).

    Returns
    -------
    Machine
        The same machine (the same object) when the payload adds nothing.

    Raises
    ------
    ProblemFileError
        A negative mass, a position beyond :data:`PAYLOAD_BOX` body sizes of the body's centre of mass, an
        invalid inertia.
    """
    if not np.isfinite(mass) or mass < 0:
        raise _err(file, f"{key}.mass", f"must be >= 0 kg, got {mass!r}")
    body = machine.body.inertial
    p = body.com_array if position is None else np.asarray(position, float).reshape(3)
    size = body_size(machine)
    off = np.abs(p - body.com_array)
    if not np.all(np.isfinite(p)) or off.max() > PAYLOAD_BOX * size:
        axis = "xyz"[int(np.argmax(off))] if np.all(np.isfinite(p)) else "?"
        raise _err(file, f"{key}.position", f"{p.tolist()} m is {off.max():.4g} m from the body's centre of mass "
                   f"along {axis}, beyond {PAYLOAD_BOX:g} x the body's size ({size:.4g} m, the farthest hip from "
                   f"the body origin): {PAYLOAD_BOX * size:.4g} m")
    try:
        pay = Inertial(float(mass), tuple(p), np.zeros((3, 3)) if inertia is None else inertia)
    except ModelError as e:
        raise _err(file, f"{key}.inertia", e.reason) from None
    if pay.mass == 0.0 and not np.any(pay.inertia_array):
        return machine
    try:
        merged = combine_inertials(body, pay)
    except ModelError as e:
        raise _err(file, key, f"the body with the payload: {e.reason}") from None
    return replace(machine, body=Link(machine.body.name, merged))


def segment_vector(leg: Leg, k: int) -> np.ndarray:
    """Segment ``k`` (0, 1, 2) of ``leg`` [m] in link k's frame: the next joint's origin, or the foot."""
    return np.asarray(leg.joints[k + 1].origin_xyz if k < 2 else leg.foot, float)


def stretch_inertial(inertial: Inertial, direction, s: float) -> Inertial:
    """``inertial`` stretched by ``s`` along ``direction`` from its frame's origin, density kept.

    Parameters
    ----------
    inertial : Inertial
        Mass [kg], centre of mass [m] and inertia about it [kg m^2], in link axes.
    direction : 3 numbers
        The stretch's axis (normalised here).
    s : float
        The factor, > 0.

    Returns
    -------
    Inertial
        Mass ``s m``, centre ``S c``, inertia ``tr(E') 1 - E'`` with ``E' = s S E S``, ``E = tr(I)/2 1 - I``,
        ``S = 1 + (s - 1) a a^T`` (the module docstring); ``inertial`` itself for ``s == 1``.
    """
    if s == 1.0:
        return inertial
    a = np.asarray(direction, float)
    a = a / np.linalg.norm(a)
    S = np.eye(3) + (s - 1.0) * np.outer(a, a)
    I = inertial.inertia_array
    E = 0.5 * np.trace(I) * np.eye(3) - I
    E2 = s * S @ E @ S
    I2 = np.trace(E2) * np.eye(3) - E2
    return Inertial(s * inertial.mass, tuple(S @ inertial.com_array), 0.5 * (I2 + I2.T))


def scale_segments(machine: Machine, scales, *, file=None, key: str = "machine.scale") -> Machine:
    """``machine`` with segment k of every leg scaled by ``scales[k]`` (the stretch model, module docstring).

    Parameters
    ----------
    machine : Machine
    scales : 3 numbers
        Factors of the coxa, femur and tibia segments (the links of the first, second, third joint) [1], > 0.
    file, key : optional
        Named in errors (``<key>.<segment>``).

    Returns
    -------
    Machine
        The same machine when every factor is 1.

    Raises
    ------
    ProblemFileError
        A factor <= 0, or a segment of zero length scaled (naming the leg).
    """
    scales = tuple(float(s) for s in scales)
    if scales == (1.0, 1.0, 1.0):
        return machine
    legs = []
    for leg in machine.legs:
        joints, links, foot = list(leg.joints), list(leg.links), leg.foot
        for k, s in enumerate(scales):
            if s == 1.0:
                continue
            skey = f"{key}.{SEGMENTS[k]}"
            if not np.isfinite(s) or s <= 0:
                raise _err(file, skey, f"must be > 0, got {s!r}")
            d = segment_vector(leg, k)
            if np.linalg.norm(d) < 1e-9:
                what = f"joint '{leg.joints[k + 1].name}' has its origin" if k < 2 else "the foot is"
                raise _err(file, skey, f"segment {k + 1} (link '{leg.links[k].name}') has no length: {what} at "
                           "the link's origin, so it cannot be scaled along its length", leg=leg.name)
            try:
                links[k] = Link(links[k].name, stretch_inertial(links[k].inertial, d, s))
            except ModelError as e:
                raise _err(file, skey, f"link '{leg.links[k].name}': {e.reason}", leg=leg.name) from None
            if k < 2:
                joints[k + 1] = replace(joints[k + 1], origin_xyz=tuple(s * d))
            else:
                foot = tuple(s * d)
        legs.append(Leg(leg.name, tuple(joints), tuple(links), foot))
    return replace(machine, legs=tuple(legs))


def scale_hips(machine: Machine, factors, *, file=None, key: str = "machine.hip_scale") -> Machine:
    """``machine`` with every first joint's origin (hip) scaled by ``factors`` along the body's x, y, z axes.

    Parameters
    ----------
    machine : Machine
    factors : 2 or 3 numbers
        [sx, sy] (z kept) or [sx, sy, sz] [1], > 0.

    Returns
    -------
    Machine
        The same machine for factors of 1.
    """
    f = np.ones(3)
    f[:len(factors)] = np.asarray(factors, float)
    if not np.all(np.isfinite(f)) or np.any(f <= 0):
        raise _err(file, key, f"must be > 0, got {list(factors)}")
    if np.all(f == 1.0):
        return machine
    legs = tuple(Leg(leg.name, (replace(leg.joints[0], origin_xyz=tuple(f * np.asarray(leg.joints[0].origin_xyz))),)
                     + leg.joints[1:], leg.links, leg.foot) for leg in machine.legs)
    return replace(machine, legs=legs)


def scale_limits(machine: Machine, effort=(1.0, 1.0, 1.0), velocity=(1.0, 1.0, 1.0), *, file=None,
                 key: str = "machine") -> Machine:
    """``machine`` with the effort and velocity limits of joint i of every leg times ``effort[i]``,
    ``velocity[i]`` (a joint without a limit keeps none).

    Parameters
    ----------
    machine : Machine
    effort, velocity : 3 numbers
        Factors [1], > 0.

    Returns
    -------
    Machine
        The same machine for factors of 1.
    """
    effort, velocity = tuple(map(float, effort)), tuple(map(float, velocity))
    for name, f in (("effort_scale", effort), ("velocity_scale", velocity)):
        if len(f) != 3 or not all(np.isfinite(v) and v > 0 for v in f):
            raise _err(file, f"{key}.{name}", f"must be > 0, got {list(f)}")
    if effort == (1.0,) * 3 and velocity == (1.0,) * 3:
        return machine

    def scaled(j, i):
        return replace(j, effort=None if j.effort is None else j.effort * effort[i],
                       velocity=None if j.velocity is None else j.velocity * velocity[i])

    legs = tuple(Leg(leg.name, tuple(scaled(j, i) for i, j in enumerate(leg.joints)), leg.links, leg.foot)
                 for leg in machine.legs)
    return replace(machine, legs=legs)


def apply_variation(machine: Machine, variation: Variation, *, file=None, key_prefix: str = "machine") -> Machine:
    """``machine`` varied: segments, hips, limits, then the payload (the module docstring's order).

    Parameters
    ----------
    machine : Machine
    variation : Variation
    file, key_prefix : optional
        Named in errors.

    Returns
    -------
    Machine
        ``machine`` itself when the variation is the identity.

    Raises
    ------
    ProblemFileError
        Naming the key (and the leg): see :func:`scale_segments`, :func:`add_payload`.
    """
    if variation.is_identity:
        return machine
    m = scale_segments(machine, variation.segment_scales, file=file, key=f"{key_prefix}.scale")
    m = scale_hips(m, variation.hip_scale, file=file, key=f"{key_prefix}.hip_scale")
    m = scale_limits(m, variation.effort_scale, variation.velocity_scale, file=file, key=key_prefix)
    if variation.has_payload or variation.payload_position is not None:  # a position is checked even without mass
        m = add_payload(m, variation.payload_mass, variation.payload_position, variation.payload_inertia,
                        file=file, key=f"{key_prefix}.payload")
    return m
