"""The ground a gait program walks on: its height and normal at every horizontal place.

Heights are measured along the world's ``up`` from the plane through the world origin perpendicular to it
(the flat ground of a program without terrain); a horizontal place is a world point, whose component along
``up`` is ignored. Four kinds (``[terrain]`` of a problem file, :func:`terrain_from_table`):

- ``flat``: height 0, normal ``up``;
- ``step``: height 0 before the edge, ``rise`` beyond it: ``h(p) = rise`` where ``p . d >= edge``
  (``d`` = ``direction``, a horizontal unit vector, by default the gait's ``forward``); the normal is
  ``up`` on both levels; a foothold closer than ``edge_margin`` to the edge is refused;
- ``slope``: a plane through the origin rising at ``angle`` [rad] along ``direction``:
  ``h(p) = tan(angle) (p . d)``, normal ``(up - tan(angle) d) / sqrt(1 + tan^2)``;
- ``heightmap`` (``up`` along +Z only): heights ``heights[i][j]`` [m] at ``x = origin[0] + i spacing[0]``,
  ``y = origin[1] + j spacing[1]``, bilinear between the grid points (normal from the gradient of the
  bilinear patch); outside the grid the nearest edge value.

:class:`Terrain` is a frozen value (hashable, serialisable by :meth:`Terrain.to_dict`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..errors import GaitError
from .checks import check_real

__all__ = ["Terrain", "TERRAIN_KINDS", "terrain_from_table", "FLAT"]

TERRAIN_KINDS = ("flat", "step", "slope", "heightmap")
#: Keys of each kind in ``[terrain]`` (besides ``type``).
KIND_KEYS = {"flat": (), "step": ("edge", "rise", "direction", "edge_margin"),
             "slope": ("angle", "direction"), "heightmap": ("origin", "spacing", "heights")}


def _real(value, key) -> float:
    if isinstance(value, bool):  # TOML true/false is no height
        raise GaitError(f"must be a number, got {value!r}", key=key)
    return check_real(value, key, key.rsplit(".", 1)[-1])


def _vector(value, n, key) -> tuple:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise GaitError(f"must be a list of {n} numbers, got {value!r}", key=key)
    return tuple(_real(v, key) for v in value)


@dataclass(frozen=True)
class Terrain:
    """The ground: ``kind`` (one of :data:`TERRAIN_KINDS`) and its numbers (see the module docstring).

    Attributes
    ----------
    kind : str
    up : tuple (3,)
        Unit vertical of the world.
    direction : tuple (3,)
        Horizontal unit vector of a step's or a slope's rise (zero for the other kinds).
    edge, rise, edge_margin : float
        Step: distance of the edge from the origin along ``direction`` [m], the height beyond it [m], the
        closest a foothold may stand to the edge [m].
    angle : float
        Slope [rad], in (-pi/2, pi/2).
    origin, spacing : tuple (2,)
        Height map: world x, y of ``heights[0][0]`` [m] and the grid steps [m] (> 0).
    heights : tuple of tuples
        Height map [m], at least 2 x 2.
    """

    kind: str = "flat"
    up: tuple = (0.0, 0.0, 1.0)
    direction: tuple = (0.0, 0.0, 0.0)
    edge: float = 0.0
    rise: float = 0.0
    edge_margin: float = 0.01
    angle: float = 0.0
    origin: tuple = (0.0, 0.0)
    spacing: tuple = (1.0, 1.0)
    heights: tuple = field(default=())

    def __post_init__(self):
        if self.kind not in TERRAIN_KINDS:
            raise GaitError(f"unknown terrain type {self.kind!r}; one of {', '.join(TERRAIN_KINDS)}",
                            key="terrain.type")
        unit = lambda v: v if abs(np.linalg.norm(v) - 1.0) < 1e-14 else v / np.linalg.norm(v)  # idempotent
        up = unit(np.asarray(self.up, float))
        object.__setattr__(self, "up", tuple(float(c) for c in up))
        if self.kind in ("step", "slope"):
            d = np.asarray(self.direction, float)
            if abs(d @ up) > 1e-14:
                d = d - (d @ up) * up
            if np.linalg.norm(d) < 1e-9:
                raise GaitError("must be a horizontal direction (perpendicular to up), not the vertical",
                                key="terrain.direction")
            object.__setattr__(self, "direction", tuple(float(c) for c in unit(d)))
        if self.kind == "step" and not self.edge_margin >= 0:
            raise GaitError(f"must be >= 0 m, got {self.edge_margin!r}", key="terrain.edge_margin")
        if self.kind == "slope" and not abs(self.angle) < np.pi / 2 - 1e-6:
            raise GaitError(f"must lie in (-pi/2, pi/2) rad, got {self.angle!r}", key="terrain.angle")
        if self.kind == "heightmap":
            if abs(up[2] - 1.0) > 1e-12:
                raise GaitError("a height map needs the world's up along +Z (gravity (0, 0, -g))",
                                key="terrain.type")
            H = np.asarray(self.heights, dtype=float) if self.heights else np.zeros((0, 0))
            if H.ndim != 2 or H.shape[0] < 2 or H.shape[1] < 2 or not np.all(np.isfinite(H)):
                raise GaitError("must be a table of at least 2 x 2 finite heights [m] (a list of equal rows)",
                                key="terrain.heights")
            if not all(s > 0 for s in self.spacing):
                raise GaitError(f"must be two steps > 0 m, got {list(self.spacing)!r}", key="terrain.spacing")
            object.__setattr__(self, "heights", tuple(tuple(float(v) for v in row) for row in H))

    # -- evaluation -------------------------------------------------------------------------------
    @property
    def is_flat(self) -> bool:
        return self.kind == "flat" or (self.kind == "step" and self.rise == 0.0) or \
            (self.kind == "slope" and self.angle == 0.0)

    def height(self, points) -> np.ndarray:
        """Height [m] along ``up`` of the ground under ``points`` (..., 3)."""
        return self.height_and_normal(points)[0]

    def normal(self, points) -> np.ndarray:
        """Unit ground normal (..., 3) under ``points`` (..., 3)."""
        return self.height_and_normal(points)[1]

    def height_and_normal(self, points):
        """``(height (...), normal (..., 3))`` of the ground under ``points`` (..., 3)."""
        p = np.asarray(points, dtype=float)
        shape = p.shape[:-1]
        up = np.asarray(self.up)
        if self.kind == "flat":
            return np.zeros(shape), np.broadcast_to(up, shape + (3,)).copy()
        if self.kind == "step":
            d = np.asarray(self.direction)
            h = np.where(p @ d >= self.edge, self.rise, 0.0)
            return h, np.broadcast_to(up, shape + (3,)).copy()
        if self.kind == "slope":
            d, t = np.asarray(self.direction), np.tan(self.angle)
            n = (up - t * d) / np.sqrt(1.0 + t * t)
            return t * (p @ d), np.broadcast_to(n, shape + (3,)).copy()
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

    def check_foothold(self, point, leg: str, time: float) -> None:
        """GaitError naming the leg and the instant if a foothold stands on a step's edge (within
        ``edge_margin``)."""
        if self.kind == "step" and self.rise != 0.0:
            gap = float(np.asarray(point, float) @ np.asarray(self.direction)) - self.edge
            if abs(gap) < self.edge_margin:
                raise GaitError(f"the foothold of leg {leg} at t={time:.4g} s stands {abs(gap) * 1000:.3g} mm from "
                                f"the step's edge (terrain.edge_margin {self.edge_margin:g} m): move the edge or "
                                "change the stride", key="terrain.edge")

    # -- files ----------------------------------------------------------------------------------------
    def to_dict(self) -> dict:
        """The ``[terrain]`` table of this terrain (with ``up``), read back by :func:`terrain_from_table`."""
        out = {"type": self.kind, "up": list(self.up)}
        if self.kind == "step":
            out.update(edge=self.edge, rise=self.rise, direction=list(self.direction), edge_margin=self.edge_margin)
        elif self.kind == "slope":
            out.update(angle=self.angle, direction=list(self.direction))
        elif self.kind == "heightmap":
            out.update(origin=list(self.origin), spacing=list(self.spacing), heights=[list(r) for r in self.heights])
        return out


FLAT = Terrain()


def terrain_from_table(table, up=(0.0, 0.0, 1.0), forward=(1.0, 0.0, 0.0)) -> Terrain:
    """A :class:`Terrain` from a ``[terrain]`` table (None: flat); GaitError naming ``terrain.<key>``.

    ``up`` is the world's vertical (``-gravity / |gravity|``); a step's or slope's ``direction`` defaults to
    ``forward`` (the gait's direction of travel)."""
    if table is None:
        return Terrain(up=tuple(up))
    if not isinstance(table, dict):
        raise GaitError(f"must be a table, got {type(table).__name__}", key="terrain")
    kind = table.get("type", "flat")
    if kind not in TERRAIN_KINDS:
        raise GaitError(f"unknown terrain type {kind!r}; one of {', '.join(TERRAIN_KINDS)}", key="terrain.type")
    allowed = KIND_KEYS[kind] + ("type", "up")
    for k in table:
        if k not in allowed:
            raise GaitError(f"unknown key for a {kind} terrain; its keys are {', '.join(allowed[:-1])}",
                            key=f"terrain.{k}")
    up = _vector(table["up"], 3, "terrain.up") if "up" in table else tuple(up)
    kw = {"kind": kind, "up": up}
    if kind in ("step", "slope"):
        kw["direction"] = _vector(table.get("direction", list(forward)), 3, "terrain.direction")
    if kind == "step":
        for k in ("edge", "rise"):
            if k not in table:
                raise GaitError(f"a step needs {k} [m]", key=f"terrain.{k}")
            kw[k] = _real(table[k], f"terrain.{k}")
        if "edge_margin" in table:
            kw["edge_margin"] = _real(table["edge_margin"], "terrain.edge_margin")
    elif kind == "slope":
        if "angle" not in table:
            raise GaitError("a slope needs angle [rad]", key="terrain.angle")
        kw["angle"] = _real(table["angle"], "terrain.angle")
    elif kind == "heightmap":
        for k in ("origin", "spacing", "heights"):
            if k not in table:
                raise GaitError(f"a height map needs {k}", key=f"terrain.{k}")
        kw["origin"] = _vector(table["origin"], 2, "terrain.origin")
        kw["spacing"] = _vector(table["spacing"], 2, "terrain.spacing")
        rows = table["heights"]
        if not isinstance(rows, list) or not all(isinstance(r, list) for r in rows) or \
                len({len(r) for r in rows}) > 1:
            raise GaitError("must be a list of equal-length rows of heights [m]", key="terrain.heights")
        kw["heights"] = tuple(tuple(_real(v, "terrain.heights") for v in r) for r in rows)
    return Terrain(**kw)
