"""Frozen dataclasses describing a walking machine, with validation.

A :class:`Machine` is a body and N >= 4 legs; each :class:`Leg` is a chain of
three :class:`Joint` (revolute or prismatic) carrying three :class:`Link`, with
a foot contact point fixed in the third link. Frames follow URDF (see
:mod:`gaitopt.conventions`). Numbers are stored as tuples so that machines are
immutable, hashable and compare by value.

Factories validate everything and raise :class:`gaitopt.errors.ModelError`
whose message names the leg, joint or link at fault.
"""
from __future__ import annotations

from dataclasses import dataclass, field, replace
from functools import cached_property

import numpy as np

from ..conventions import GRAVITY_DEFAULT, JOINT_KINDS, REVOLUTE, rpy_to_matrix
from ..errors import ModelError


def _vec3(value, what: str) -> tuple:
    try:
        arr = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise ModelError(f"{what} must be 3 numbers, got {value!r}") from None
    if arr.shape != (3,) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{what} must be 3 finite numbers, got {value!r}")
    return tuple(float(v) for v in arr)


def _mat3(value, what: str) -> tuple:
    try:
        arr = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise ModelError(f"{what} must be a 3x3 matrix, got {value!r}") from None
    if arr.shape == (6,):  # ixx, ixy, ixz, iyy, iyz, izz
        ixx, ixy, ixz, iyy, iyz, izz = arr
        arr = np.array([[ixx, ixy, ixz], [ixy, iyy, iyz], [ixz, iyz, izz]])
    if arr.shape != (3, 3) or not np.all(np.isfinite(arr)):
        raise ModelError(f"{what} must be a 3x3 matrix or 6 numbers (ixx ixy ixz iyy iyz izz)")
    return tuple(tuple(float(v) for v in row) for row in arr)


@dataclass(frozen=True)
class Inertial:
    """Mass [kg], centre of mass [m] in the link frame, inertia [kg m^2] about the CoM in link axes."""

    mass: float
    com: tuple = (0.0, 0.0, 0.0)
    inertia: tuple = ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0), (0.0, 0.0, 0.0))

    def __post_init__(self):
        try:
            m = float(self.mass)
        except (TypeError, ValueError):
            raise ModelError(f"mass must be a number, got {self.mass!r}") from None
        if not np.isfinite(m) or m < 0:
            raise ModelError(f"mass must be >= 0, got {self.mass!r}")
        object.__setattr__(self, "mass", m)
        object.__setattr__(self, "com", _vec3(self.com, "com"))
        I = np.array(_mat3(self.inertia, "inertia"))
        if not np.allclose(I, I.T, rtol=1e-9, atol=1e-12):
            raise ModelError("inertia must be symmetric")
        I = 0.5 * (I + I.T)
        scale = max(np.abs(I).max(), 1e-300)
        if np.abs(I).max() > 0:
            ev = np.linalg.eigvalsh(I)
            if ev.min() <= 1e-12 * scale:
                raise ModelError(f"inertia is not positive definite (eigenvalues {ev.tolist()})")
            a, b, c = ev
            if a + b < c * (1 - 1e-6):
                raise ModelError(
                    f"inertia breaks the triangle inequality (principal moments {ev.tolist()})"
                )
        elif m > 0:
            pass  # a point mass is allowed
        object.__setattr__(self, "inertia", tuple(tuple(r) for r in I.tolist()))

    @property
    def com_array(self) -> np.ndarray:
        return np.array(self.com)

    @property
    def inertia_array(self) -> np.ndarray:
        return np.array(self.inertia)


@dataclass(frozen=True)
class Link:
    """A rigid link: a name and its inertial properties (in its own frame)."""

    name: str
    inertial: Inertial = field(default_factory=lambda: Inertial(0.0))

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"link name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.inertial, Inertial):
            raise ModelError(f"link '{self.name}': inertial must be an Inertial")

    @property
    def mass(self) -> float:
        return self.inertial.mass


@dataclass(frozen=True)
class Joint:
    """A one-degree-of-freedom joint in URDF form.

    Parameters
    ----------
    name : str
    kind : {"revolute", "prismatic"}
    axis : 3 numbers
        Unit axis in the joint (child) frame; normalised on construction.
    origin_xyz, origin_rpy : 3 numbers
        Placement of the child frame in the parent frame at q = 0 [m, rad].
    lower, upper : float or None
        Position limits [rad or m].
    velocity, effort : float or None
        Velocity [rad/s or m/s] and effort [N m or N] limits.
    """

    name: str
    kind: str
    axis: tuple
    origin_xyz: tuple = (0.0, 0.0, 0.0)
    origin_rpy: tuple = (0.0, 0.0, 0.0)
    lower: float | None = None
    upper: float | None = None
    velocity: float | None = None
    effort: float | None = None

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"joint name must be a non-empty string, got {self.name!r}")
        where = f"joint '{self.name}'"
        if self.kind == "continuous":
            object.__setattr__(self, "kind", REVOLUTE)
        if self.kind not in JOINT_KINDS:
            raise ModelError(f"{where}: kind must be 'revolute' or 'prismatic', got {self.kind!r}")
        axis = np.array(_vec3(self.axis, f"{where}: axis"))
        n = np.linalg.norm(axis)
        if n < 1e-9:
            raise ModelError(f"{where}: axis is zero")
        object.__setattr__(self, "axis", tuple((axis / n).tolist()))
        object.__setattr__(self, "origin_xyz", _vec3(self.origin_xyz, f"{where}: origin_xyz"))
        object.__setattr__(self, "origin_rpy", _vec3(self.origin_rpy, f"{where}: origin_rpy"))
        for attr in ("lower", "upper", "velocity", "effort"):
            v = getattr(self, attr)
            if v is None:
                continue
            try:
                v = float(v)
            except (TypeError, ValueError):
                raise ModelError(f"{where}: {attr} must be a number, got {v!r}") from None
            if np.isnan(v):
                raise ModelError(f"{where}: {attr} is NaN")
            if attr in ("velocity", "effort") and v <= 0:
                raise ModelError(f"{where}: {attr} limit must be > 0, got {v}")
            object.__setattr__(self, attr, v)
        if self.lower is not None and self.upper is not None and self.lower > self.upper:
            raise ModelError(f"{where}: lower limit {self.lower} exceeds upper {self.upper}")

    @property
    def revolute(self) -> bool:
        """The paper's delta_ji: True for a revolute joint."""
        return self.kind == REVOLUTE

    @property
    def axis_array(self) -> np.ndarray:
        return np.array(self.axis)

    @property
    def origin_rotation(self) -> np.ndarray:
        return rpy_to_matrix(self.origin_rpy)


@dataclass(frozen=True)
class Leg:
    """A three-joint leg: joints from the body outwards, the links they carry, and the foot point.

    ``foot`` is the contact point O_tj in the frame of the third link [m].
    """

    name: str
    joints: tuple
    links: tuple
    foot: tuple = (0.0, 0.0, 0.0)

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"leg name must be a non-empty string, got {self.name!r}")
        joints, links = tuple(self.joints), tuple(self.links)
        if len(joints) != 3 or not all(isinstance(j, Joint) for j in joints):
            raise ModelError(f"leg '{self.name}': needs exactly 3 joints, got {len(joints)}")
        if len(links) != 3 or not all(isinstance(k, Link) for k in links):
            raise ModelError(f"leg '{self.name}': needs exactly 3 links, got {len(links)}")
        object.__setattr__(self, "joints", joints)
        object.__setattr__(self, "links", links)
        try:
            object.__setattr__(self, "foot", _vec3(self.foot, "foot"))
        except ModelError as e:
            raise ModelError(f"leg '{self.name}': {e}") from None

    @property
    def joint_names(self) -> tuple:
        return tuple(j.name for j in self.joints)

    @property
    def mass(self) -> float:
        return sum(k.mass for k in self.links)

    @property
    def foot_array(self) -> np.ndarray:
        return np.array(self.foot)


@dataclass(frozen=True)
class Machine:
    """A walking machine: body, N >= 4 three-joint legs, gravity.

    Parameters
    ----------
    name : str
    body : Link
        The body (paper's index 0); its frame is the base frame.
    legs : tuple of Leg
        In the machine's order.
    gravity : 3 numbers
        Gravity vector in the world frame [m/s^2].
    """

    name: str
    body: Link
    legs: tuple
    gravity: tuple = GRAVITY_DEFAULT

    def __post_init__(self):
        if not isinstance(self.name, str) or not self.name:
            raise ModelError(f"machine name must be a non-empty string, got {self.name!r}")
        if not isinstance(self.body, Link):
            raise ModelError("machine body must be a Link")
        legs = tuple(self.legs)
        if len(legs) < 4:
            raise ModelError(f"machine '{self.name}': needs at least 4 legs, got {len(legs)}")
        object.__setattr__(self, "legs", legs)
        object.__setattr__(self, "gravity", _vec3(self.gravity, "gravity"))
        seen: dict[str, str] = {}
        for leg in legs:
            if not isinstance(leg, Leg):
                raise ModelError(f"machine '{self.name}': legs must be Leg objects")
            for kind, n in [("leg", leg.name)] + [("joint", j.name) for j in leg.joints] + [
                ("link", k.name) for k in leg.links
            ]:
                key = f"{kind}:{n}"
                if key in seen:
                    raise ModelError(f"{kind} name '{n}' is used twice", leg=leg.name)
                seen[key] = leg.name
        if f"link:{self.body.name}" in seen:
            raise ModelError(f"body link name '{self.body.name}' is also a leg link")
        if self.total_mass <= 0:
            raise ModelError(f"machine '{self.name}': total mass must be > 0")

    # -- names -------------------------------------------------------------
    @property
    def n_legs(self) -> int:
        return len(self.legs)

    @property
    def leg_names(self) -> tuple:
        return tuple(leg.name for leg in self.legs)

    @property
    def joint_names(self) -> tuple:
        """All joint names, legs in order, joints body outwards (N*3)."""
        return tuple(n for leg in self.legs for n in leg.joint_names)

    def leg_index(self, name: str) -> int:
        try:
            return self.leg_names.index(name)
        except ValueError:
            raise ModelError(
                f"no leg named '{name}' (legs: {', '.join(self.leg_names)})"
            ) from None

    def leg(self, name: str) -> Leg:
        return self.legs[self.leg_index(name)]

    # -- numbers -------------------------------------------------------------
    @property
    def gravity_array(self) -> np.ndarray:
        return np.array(self.gravity)

    @property
    def total_mass(self) -> float:
        return self.body.mass + sum(leg.mass for leg in self.legs)

    def limits(self, attr: str) -> np.ndarray:
        """(N, 3) array of a joint limit (``lower``, ``upper``, ``velocity``, ``effort``); NaN where unknown."""
        return np.array(
            [[np.nan if getattr(j, attr) is None else getattr(j, attr) for j in leg.joints] for leg in self.legs]
        )

    def default_weights(self) -> np.ndarray:
        """(N, 3) weights k_ji of the criterion J: 1/effort^2 where known, else 1."""
        eff = self.limits("effort")
        return np.where(np.isfinite(eff), 1.0 / np.where(np.isfinite(eff), eff, 1.0) ** 2, 1.0)

    @property
    def revolute_mask(self) -> np.ndarray:
        return np.array([[j.revolute for j in leg.joints] for leg in self.legs])

    # -- conversions -----------------------------------------------------------
    def with_gravity(self, gravity) -> "Machine":
        return replace(self, gravity=gravity)

    def __hash__(self):  # dataclass(frozen) hash over nested tuples is fine but slow; cache it
        return self._hash

    @cached_property
    def _hash(self):
        return hash((self.name, self.body, self.legs, self.gravity))
