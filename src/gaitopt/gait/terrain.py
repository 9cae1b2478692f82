"""The ground a gait program walks on: its height and normal at every horizontal place.

Heights are measured along the world's ``up`` from the plane through the world origin perpendicular to it
(the flat ground of a program without terrain); a horizontal place is a world point, whose component along
``up`` is ignored. One class per kind (``[terrain]`` of a problem file, :func:`terrain_from_table`), each a
:class:`Terrain`:

- :class:`Flat` (``flat``): height 0, normal ``up``;
- :class:`Step` (``step``): height 0 before the edge, ``rise`` beyond it: ``h(p) = rise`` where
  ``p . d >= edge`` (``d`` = ``direction``, a horizontal unit vector, by default the gait's ``forward``); the
  normal is ``up`` on both levels; a foothold closer than ``edge_margin`` to the edge is refused;
- :class:`Slope` (``slope``): a plane through the origin rising at ``angle`` [rad] along ``direction``:
  ``h(p) = tan(angle) (p . d)``, normal ``(up - tan(angle) d) / sqrt(1 + tan^2)``;
- :class:`HeightMap` (``heightmap``, ``up`` along +Z only): heights ``heights[i][j]`` [m] at
  ``x = origin[0] + i spacing[0]``, ``y = origin[1] + j spacing[1]``, bilinear between the grid points (normal
  from the gradient of the bilinear patch); outside the grid the nearest edge value.

Every kind answers what the program, the records and the simulator ask of the ground: its height and normal
(:meth:`Terrain.height_and_normal`), the lift of the nominal body (:meth:`Terrain.body_lift`), whether it
repeats with a gait's cycle (:meth:`Terrain.cycle_rise`), whether a foothold may stand somewhere
(:meth:`Terrain.check_foothold`), whether it is one plane (:attr:`Terrain.plane_angle`), its solids for a
simulator (:meth:`Terrain.solids`: :class:`GroundPlane`, :class:`GroundBox`, :class:`GroundGrid`) and its
``[terrain]`` table (:meth:`Terrain.to_dict`). ``Terrain.kind`` names the kind in records and messages; no
code dispatches on it.

A terrain is a frozen value (hashable, serialisable by :meth:`Terrain.to_dict`).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import ClassVar, NamedTuple

import numpy as np

from ..errors import GaitError
from .checks import check_real

__all__ = ["FLAT", "KINDS", "KIND_KEYS", "RISE_TOL", "TERRAIN_KINDS", "Flat", "GroundBox", "GroundGrid", "GroundPlane",
           "HeightMap", "Slope", "Step", "Terrain", "terrain_from_table"]

#: Tolerance [m] of the common rise of the footholds over a cycle (:meth:`Terrain.cycle_rise`).
RISE_TOL = 1e-9


def _real(value, key) -> float:
    if isinstance(value, bool):  # TOML true/false is no height
        raise GaitError(f"must be a number, got {value!r}", key=key)
    return check_real(value, key, key.rsplit(".", 1)[-1])


def _vector(value, n, key) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise GaitError(f"must be a list of {n} numbers, got {value!r}", key=key)
    return tuple(_real(v, key) for v in value)


def _unit(v) -> np.ndarray:
    """``v`` normalised (unchanged when already of unit length to 1e-14, so that normalising is idempotent)."""
    return v if abs(np.linalg.norm(v) - 1.0) < 1e-14 else v / np.linalg.norm(v)


def _required(table, keys, what) -> None:
    for k in keys:
        if k not in table:
            raise GaitError(f"{what} needs {k}", key=f"terrain.{k}")


# --- what a simulator builds ------------------------------------------------------------------

class GroundPlane(NamedTuple):
    """A solid half-space below the plane through ``height up`` with the unit ``normal`` (3,)."""

    name: str
    normal: np.ndarray
    height: float


class GroundBox(NamedTuple):
    """A solid box: ``centre`` (3,) [m], ``half_size`` (3,) [m] along its axes, the columns of ``rotation`` (3, 3)."""

    name: str
    centre: np.ndarray
    half_size: tuple
    rotation: np.ndarray


class GroundGrid(NamedTuple):
    """A height field over +Z: ``heights`` (nx, ny) [m] at ``x = origin[0] + i spacing[0]``,
    ``y = origin[1] + j spacing[1]``."""

    name: str
    origin: tuple
    spacing: tuple
    heights: np.ndarray


# --- the kinds -----------------------------------------------------------------------------------

@dataclass(frozen=True)
class Terrain:
    """The ground: the interface of every kind (:class:`Flat`, :class:`Step`, :class:`Slope`,
    :class:`HeightMap`); build one with :func:`terrain_from_table` or a kind's constructor.

    Attributes
    ----------
    up : tuple (3,)
        Unit vertical of the world (normalised on construction).
    kind : str
        The kind's name in ``[terrain]``'s ``type``, records and messages (a class attribute).
    keys : tuple of str
        The kind's keys in ``[terrain]`` besides ``type`` and ``up`` (a class attribute).
    plain : bool
        True for the flat kind only: the ground of a program without terrain, which adds nothing to the
        program (no lift, the normal ``up``) and is not written in the program's record or a result's arrays
        (a class attribute).
    """

    kind: ClassVar[str] = ""
    keys: ClassVar[tuple] = ()
    plain: ClassVar[bool] = False
    up: tuple = (0.0, 0.0, 1.0)

    def __post_init__(self):
        if not self.kind:
            raise GaitError("Terrain is the interface of the kinds: build a Flat, Step, Slope or HeightMap (or use "
                            "terrain_from_table)", key="terrain.type")
        up = _unit(np.asarray(self.up, float))
        object.__setattr__(self, "up", tuple(float(c) for c in up))
        self._check(up)

    def _check(self, up) -> None:
        """Validate and normalise the kind's own fields (GaitError naming ``terrain.<key>``)."""

    @classmethod
    def from_table(cls, table: dict, up: tuple, forward) -> Terrain:
        """The terrain of this kind from a ``[terrain]`` table whose keys are known to be the kind's;
        ``forward`` is the default of a ``direction``."""
        return cls(up=up)

    # -- evaluation -------------------------------------------------------------------------------
    @property
    def is_flat(self) -> bool:
        """Whether the ground is the plane through the origin everywhere (a step without rise, a slope without
        angle included)."""
        return False

    @property
    def plane_angle(self) -> float | None:
        """The inclination [rad] of a ground that is one plane (0 for flat ground, a slope's angle); None for a
        ground of several levels or a height map."""
        return None

    def height(self, points) -> np.ndarray:
        """Height [m] along ``up`` of the ground under ``points`` (..., 3)."""
        return self.height_and_normal(points)[0]

    def normal(self, points) -> np.ndarray:
        """Unit ground normal (..., 3) under ``points`` (..., 3)."""
        return self.height_and_normal(points)[1]

    def height_and_normal(self, points):
        """``(height (...), normal (..., 3))`` of the ground under ``points`` (..., 3)."""
        raise NotImplementedError

    def _level(self, points, normal):
        """Zero height and ``normal`` everywhere under ``points``."""
        shape = np.shape(points)[:-1]
        return np.zeros(shape), np.broadcast_to(np.asarray(normal, float), shape + (3,)).copy()

    def body_lift(self, points, velocities, accelerations):
        """The nominal body's lift by the ground: ``(o, do, ddo)`` [m, m/s, m/s^2], each ``points.shape[:-2]``.

        Parameters
        ----------
        points, velocities, accelerations : ndarray (..., N, 3)
            The legs' nominal foot points (the points below the hips that move with the body) and their rates.

        Returns
        -------
        o, do, ddo : ndarray
            The mean terrain height under the points and its rates by the terrain's gradient (exact on a
            slope, zero on the levels of a step).
        """
        up = np.asarray(self.up, float)
        h, n = self.height_and_normal(points)
        grad = n / np.sum(n * up, axis=-1, keepdims=True)
        grad = up - grad  # horizontal: h(p + d) = h(p) + grad . d
        o = h.mean(axis=-1)
        do = np.sum(grad * velocities, axis=-1).mean(axis=-1)
        ddo = np.sum(grad * accelerations, axis=-1).mean(axis=-1)
        return o, do, ddo

    def cycle_rise(self, leg_names, footholds, moved) -> float:
        """The common rise [m] of the ground over one cycle: ``h(moved) - h(footholds)`` for every flat foothold
        of the cycle.

        Parameters
        ----------
        leg_names : sequence of str
        footholds, moved : list of (leg index, (3,))
            The cycle's footholds on the flat ground and the same carried one cycle on.

        Raises
        ------
        GaitError
            Key ``terrain``: the ground does not repeat with the cycle (naming the leg and the places), or its
            normal changes between the two footholds.
        """
        if not footholds:
            return 0.0
        rises = []
        for (j, F), (_, G) in zip(footholds, moved):
            (hF, nF), (hG, nG) = self.height_and_normal(F), self.height_and_normal(G)
            rises.append((float(hG - hF), j, F, G, float(np.abs(nG - nF).max())))
        r0 = rises[0][0]
        for r, j, F, G, dn in rises:
            if abs(r - r0) > RISE_TOL or dn > 1e-9:
                raise GaitError(
                    f"the terrain does not repeat with the gait's cycle: under leg {leg_names[j]} it rises "
                    f"{r:.4g} m from the foothold at {np.round(F, 4).tolist()} to the next cycle's at "
                    f"{np.round(G, 4).tolist()}, under leg {leg_names[rises[0][1]]} {r0:.4g} m; a periodic program "
                    "needs ground that repeats with its cycle (flat ground or a slope); a single step or a rough "
                    "height map needs a non-periodic program", key="terrain")
        return r0

    def check_foothold(self, point, leg: str, time: float) -> None:
        """GaitError naming the leg and the instant if a foothold may not stand at ``point`` (on a step's edge);
        any foothold may stand on the other kinds."""

    def solids(self) -> tuple:
        """The ground as solids for a simulator: :class:`GroundPlane`, :class:`GroundBox` and
        :class:`GroundGrid` values, their surface the terrain's."""
        raise NotImplementedError

    # -- files ----------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The ``[terrain]`` table of this terrain (with ``up``), read back by :func:`terrain_from_table`."""
        return {"type": self.kind, "up": list(self.up), **self._table()}

    def _table(self) -> dict:
        """The kind's own keys of :meth:`to_dict`."""
        return {}


@dataclass(frozen=True)
class Flat(Terrain):
    """Flat ground: height 0, normal ``up`` (the ground of a program without terrain)."""

    kind: ClassVar[str] = "flat"
    plain: ClassVar[bool] = True

    @property
    def is_flat(self) -> bool:
        return True

    @property
    def plane_angle(self) -> float:
        return 0.0

    def height_and_normal(self, points):
        return self._level(points, self.up)

    def body_lift(self, points, velocities, accelerations):
        z = np.zeros(np.shape(points)[:-2])
        return z, z.copy(), z.copy()

    def cycle_rise(self, leg_names, footholds, moved) -> float:
        return 0.0

    def solids(self) -> tuple:
        return (GroundPlane("ground", np.asarray(self.up, float), 0.0),)


def _horizontal(direction, up) -> tuple:
    """``direction`` made horizontal (perpendicular to ``up``) and of unit length."""
    d = np.asarray(direction, float)
    if abs(d @ up) > 1e-14:
        d = d - (d @ up) * up
    if np.linalg.norm(d) < 1e-9:
        raise GaitError("must be a horizontal direction (perpendicular to up), not the vertical",
                        key="terrain.direction")
    return tuple(float(c) for c in _unit(d))


@dataclass(frozen=True)
class Step(Terrain):
    """A step: height 0 before the edge, ``rise`` beyond it (see the module notes).

    Attributes
    ----------
    direction : tuple (3,)
        Horizontal unit vector across the edge, towards the level at ``rise``.
    edge : float
        Distance of the edge from the origin along ``direction`` [m].
    rise : float
        The height beyond the edge [m] (negative: down).
    edge_margin : float
        The closest a foothold may stand to the edge [m] (>= 0).
    """

    kind: ClassVar[str] = "step"
    keys: ClassVar[tuple] = ("edge", "rise", "direction", "edge_margin")
    #: Half the extent [m] of the box of a step's upper level in a simulator (:meth:`solids`).
    BOX_HALF_EXTENT: ClassVar[float] = 50.0
    direction: tuple = (0.0, 0.0, 0.0)
    edge: float = 0.0
    rise: float = 0.0
    edge_margin: float = 0.01

    def _check(self, up) -> None:
        object.__setattr__(self, "direction", _horizontal(self.direction, up))
        if not self.edge_margin >= 0:
            raise GaitError(f"must be >= 0 m, got {self.edge_margin!r}", key="terrain.edge_margin")

    @classmethod
    def from_table(cls, table, up, forward) -> Step:
        kw = {"direction": _vector(table.get("direction", list(forward)), 3, "terrain.direction")}
        for k in ("edge", "rise"):
            if k not in table:
                raise GaitError(f"a step needs {k} [m]", key=f"terrain.{k}")
            kw[k] = _real(table[k], f"terrain.{k}")
        if "edge_margin" in table:
            kw["edge_margin"] = _real(table["edge_margin"], "terrain.edge_margin")
        return cls(up=up, **kw)

    @property
    def is_flat(self) -> bool:
        return self.rise == 0.0

    def height_and_normal(self, points):
        p = np.asarray(points, dtype=float)
        h = np.where(p @ np.asarray(self.direction) >= self.edge, self.rise, 0.0)
        return h, self._level(p, self.up)[1]

    def check_foothold(self, point, leg: str, time: float) -> None:
        """GaitError naming the leg and the instant if the foothold stands on the edge (within ``edge_margin``)."""
        if self.rise != 0.0:
            gap = float(np.asarray(point, float) @ np.asarray(self.direction)) - self.edge
            if abs(gap) < self.edge_margin:
                raise GaitError(f"the foothold of leg {leg} at t={time:.4g} s stands {abs(gap) * 1000:.3g} mm from "
                                f"the step's edge (terrain.edge_margin {self.edge_margin:g} m): move the edge or "
                                "change the stride", key="terrain.edge")

    def solids(self) -> tuple:
        """The lower level's plane and, for a step with a rise, a box whose top face is the upper level and whose
        side face stands on the edge."""
        up, d = np.asarray(self.up, float), np.asarray(self.direction)
        lo, hi = min(0.0, self.rise), max(0.0, self.rise)
        out = [GroundPlane("ground", up, lo)]
        if hi > lo:
            side = 1.0 if self.rise > 0 else -1.0  # the higher level lies beyond the edge for a rise
            L = self.BOX_HALF_EXTENT
            R = np.stack([d, np.cross(up, d), up], axis=1)
            out.append(GroundBox("step", (self.edge + side * L) * d + (lo + hi) / 2 * up, (L, L, (hi - lo) / 2), R))
        return tuple(out)

    def _table(self) -> dict:
        return {"edge": self.edge, "rise": self.rise, "direction": list(self.direction),
                "edge_margin": self.edge_margin}


@dataclass(frozen=True)
class Slope(Terrain):
    """A plane through the origin rising at ``angle`` [rad] along ``direction`` (see the module notes).

    Attributes
    ----------
    direction : tuple (3,)
        Horizontal unit vector of the fall line, uphill for a positive angle.
    angle : float
        [rad], in (-pi/2, pi/2).
    """

    kind: ClassVar[str] = "slope"
    keys: ClassVar[tuple] = ("angle", "direction")
    direction: tuple = (0.0, 0.0, 0.0)
    angle: float = 0.0

    def _check(self, up) -> None:
        object.__setattr__(self, "direction", _horizontal(self.direction, up))
        if not abs(self.angle) < np.pi / 2 - 1e-6:
            raise GaitError(f"must lie in (-pi/2, pi/2) rad, got {self.angle!r}", key="terrain.angle")

    @classmethod
    def from_table(cls, table, up, forward) -> Slope:
        direction = _vector(table.get("direction", list(forward)), 3, "terrain.direction")
        if "angle" not in table:
            raise GaitError("a slope needs angle [rad]", key="terrain.angle")
        return cls(up=up, direction=direction, angle=_real(table["angle"], "terrain.angle"))

    @property
    def is_flat(self) -> bool:
        return self.angle == 0.0

    @property
    def plane_angle(self) -> float:
        return self.angle

    def height_and_normal(self, points):
        p = np.asarray(points, dtype=float)
        up, d, t = np.asarray(self.up), np.asarray(self.direction), np.tan(self.angle)
        n = (up - t * d) / np.sqrt(1.0 + t * t)
        return t * (p @ d), self._level(p, n)[1]

    def solids(self) -> tuple:
        return (GroundPlane("ground", self.normal(np.zeros(3)), 0.0),)

    def _table(self) -> dict:
        return {"angle": self.angle, "direction": list(self.direction)}


@dataclass(frozen=True)
class HeightMap(Terrain):
    """Heights on a grid over +Z, bilinear between the grid points (see the module notes).

    Attributes
    ----------
    origin, spacing : tuple (2,)
        World x, y of ``heights[0][0]`` [m] and the grid steps [m] (> 0).
    heights : tuple of tuples
        [m], at least 2 x 2.
    """

    kind: ClassVar[str] = "heightmap"
    keys: ClassVar[tuple] = ("origin", "spacing", "heights")
    origin: tuple = (0.0, 0.0)
    spacing: tuple = (1.0, 1.0)
    heights: tuple = field(default=())

    def _check(self, up) -> None:
        if abs(up[2] - 1.0) > 1e-12:
            raise GaitError("a height map needs the world's up along +Z (gravity (0, 0, -g))", key="terrain.type")
        H = np.asarray(self.heights, dtype=float) if self.heights else np.zeros((0, 0))
        if H.ndim != 2 or H.shape[0] < 2 or H.shape[1] < 2 or not np.all(np.isfinite(H)):
            raise GaitError("must be a table of at least 2 x 2 finite heights [m] (a list of equal rows)",
                            key="terrain.heights")
        if not all(s > 0 for s in self.spacing):
            raise GaitError(f"must be two steps > 0 m, got {list(self.spacing)!r}", key="terrain.spacing")
        object.__setattr__(self, "heights", tuple(tuple(float(v) for v in row) for row in H))

    @classmethod
    def from_table(cls, table, up, forward) -> HeightMap:
        _required(table, ("origin", "spacing", "heights"), "a height map")
        origin = _vector(table["origin"], 2, "terrain.origin")
        spacing = _vector(table["spacing"], 2, "terrain.spacing")
        rows = table["heights"]
        if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows) or \
                len({len(r) for r in rows}) > 1:
            raise GaitError("must be a list of equal-length rows of heights [m]", key="terrain.heights")
        heights = tuple(tuple(_real(v, "terrain.heights") for v in r) for r in rows)
        return cls(up=up, origin=origin, spacing=spacing, heights=heights)

    def height_and_normal(self, points):
        p = np.asarray(points, dtype=float)
        H = np.asarray(self.heights)
        (x0, y0), (dx, dy) = self.origin, self.spacing
        u = np.clip((p[..., 0] - x0) / dx, 0.0, H.shape[0] - 1)
        v = np.clip((p[..., 1] - y0) / dy, 0.0, H.shape[1] - 1)
        i = np.minimum(np.floor(u).astype(int), H.shape[0] - 2)
        j = np.minimum(np.floor(v).astype(int), H.shape[1] - 2)
        a, b = u - i, v - j
        h00, h10, h01, h11 = H[i, j], H[i + 1, j], H[i, j + 1], H[i + 1, j + 1]
        h = h00 * (1 - a) * (1 - b) + h10 * a * (1 - b) + h01 * (1 - a) * b + h11 * a * b
        inside_x = ((p[..., 0] - x0) / dx > 0) & ((p[..., 0] - x0) / dx < H.shape[0] - 1)
        inside_y = ((p[..., 1] - y0) / dy > 0) & ((p[..., 1] - y0) / dy < H.shape[1] - 1)
        gx = np.where(inside_x, ((h10 - h00) * (1 - b) + (h11 - h01) * b) / dx, 0.0)
        gy = np.where(inside_y, ((h01 - h00) * (1 - a) + (h11 - h10) * a) / dy, 0.0)
        n = np.stack([-gx, -gy, np.ones_like(gx)], axis=-1)
        return h, n / np.linalg.norm(n, axis=-1, keepdims=True)

    def solids(self) -> tuple:
        return (GroundGrid("ground", self.origin, self.spacing, np.asarray(self.heights, float)),)

    def _table(self) -> dict:
        return {"origin": list(self.origin), "spacing": list(self.spacing), "heights": [list(r) for r in self.heights]}


#: The kinds by name, in the documentation's order.
KINDS = {cls.kind: cls for cls in (Flat, Step, Slope, HeightMap)}
TERRAIN_KINDS = tuple(KINDS)
#: Keys of each kind in ``[terrain]`` (besides ``type``).
KIND_KEYS = {name: cls.keys for name, cls in KINDS.items()}

FLAT = Flat()


def terrain_from_table(table, up=(0.0, 0.0, 1.0), forward=(1.0, 0.0, 0.0)) -> Terrain:
    """A :class:`Terrain` of the kind ``table["type"]`` from a ``[terrain]`` table (None: flat); GaitError naming
    ``terrain.<key>``.

    ``up`` is the world's vertical (``-gravity / |gravity|``); a step's or slope's ``direction`` defaults to
    ``forward`` (the gait's direction of travel)."""
    if table is None:
        return Flat(up=tuple(up))
    if not isinstance(table, dict):
        raise GaitError(f"must be a table, got {type(table).__name__}", key="terrain")
    kind = table.get("type", "flat")
    if kind not in TERRAIN_KINDS:
        raise GaitError(f"unknown terrain type {kind!r}; one of {', '.join(TERRAIN_KINDS)}", key="terrain.type")
    cls = KINDS[kind]
    allowed = cls.keys + ("type", "up")
    for k in table:
        if k not in allowed:
            raise GaitError(f"unknown key for a {kind} terrain; its keys are {', '.join(allowed[:-1])}",
                            key=f"terrain.{k}")
    up = _vector(table["up"], 3, "terrain.up") if "up" in table else tuple(up)
    return cls.from_table(table, up, forward)
