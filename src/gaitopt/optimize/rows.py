"""What every constraint row of the NLP is: a record, not a label.

A row is a :class:`Row` (its :class:`Kind`, the leg, joint or axis it concerns, the evaluation point, node
and instant it stands at, and whether it lies between the nodes); it prints itself (``str(row)``) and
reports, failure messages and the active set dispatch on ``row.kind``, never on its text. The NLP keeps
its rows as a :class:`RowTable` (one entry per row of g, built from each block's row templates and
instances), which answers vectorised questions (``table.select("friction")``) without building records.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Kind", "KINDS", "Row", "RowTable", "STATE_COMPONENTS"]

#: The body state's components, in the order of the NLP's state vector X (12).
STATE_COMPONENTS = ("x", "y", "z", "roll", "pitch", "yaw", "vx", "vy", "vz", "wx", "wy", "wz")


@dataclass(frozen=True)
class Kind:
    """One kind of constraint row.

    Attributes
    ----------
    name : str
        Identifier, e.g. ``"friction"``.
    text : str
        How a row of this kind reads, with ``{leg}``, ``{joint}``, ``{axis}``, ``{node}`` fields.
    curvature : bool
        Whether the Gauss-Newton Hessian keeps this kind's exact curvature (``solver.hessian``).
    physical : str
        How a violation converts to physical units (:mod:`gaitopt.optimize.report`): ``"normal force"``,
        ``"friction"``, ``"effort"``, ``"velocity"``, ``"tilt"``, ``"height"`` or ``""`` (its own unit).
    unit : str
        The unit of the row's value as the NLP holds it ("" for normalised rows).
    """

    name: str
    text: str
    curvature: bool = False
    physical: str = ""
    unit: str = ""


#: Every kind of row, by name.
KINDS: dict[str, Kind] = {k.name: k for k in (
    Kind("continuity", "continuity of the body state at node {node} ({axis})"),
    Kind("periodicity", "periodicity of the body state ({axis})"),
    Kind("acceleration continuity", "continuity of the body acceleration at node {node} ({axis})"),
    Kind("rest", "{leg} state at rest: {axis}"),
    Kind("cycle time", "cycle time of the free phase durations"),
    Kind("foot position", "foot position of leg {leg} ({axis})", curvature=True, unit="m"),
    Kind("motion condition", "motion condition ({leg}): {axis}", curvature=True),
    Kind("body equation", "body {axis}"),
    Kind("normal force", "minimum normal force of leg {leg}", physical="normal force"),
    Kind("friction", "friction cone of leg {leg}", physical="friction"),
    Kind("effort", "effort limit of joint {joint}", physical="effort"),
    Kind("velocity", "velocity limit of joint {joint}", physical="velocity"),
    Kind("height", "body height", curvature=True, physical="height", unit="m"),
    Kind("tilt", "body tilt (attitude bound)", curvature=True, physical="tilt"),
    Kind("leg conditioning", "conditioning of leg {leg} (away from a singular posture)"),
)}


@dataclass(frozen=True)
class Row:
    """One constraint row of the NLP.

    Attributes
    ----------
    kind : str
        A key of :data:`KINDS`.
    node : int
        The node it stands at (a continuity row: the node it joins to), or the interval of its point.
    time : float
        Its instant [s].
    point : int
        Its evaluation point (nodes 0..K-1, then the points between them), -1 for none.
    leg, joint, axis : str
        What it concerns ("" where nothing): a leg name (a motion condition: the stance legs), a joint name,
        a component (x, y, z; a state component; a motion condition's label).
    between : bool
        Whether its point lies between the nodes.
    """

    kind: str
    node: int = -1
    time: float = float("nan")
    point: int = -1
    leg: str = ""
    joint: str = ""
    axis: str = ""
    between: bool = False

    @property
    def spec(self) -> Kind:
        return KINDS[self.kind]

    @property
    def what(self) -> str:
        """The row's description without its place: e.g. ``"friction cone of leg RF"``."""
        return self.spec.text.format(leg=self.leg, joint=self.joint, axis=self.axis, node=self.node)

    def __str__(self) -> str:
        return self.what + (" (between nodes)" if self.between else "")


class RowTable:
    """The rows of g as column arrays (one entry per row): ``kind``, ``leg``, ``joint``, ``axis`` (object),
    ``node``, ``point`` (int), ``time`` (float), ``between`` (bool). ``table[i]`` is row i's :class:`Row`."""

    FIELDS = ("kind", "leg", "joint", "axis", "node", "point", "time", "between")
    kind: np.ndarray
    leg: np.ndarray
    joint: np.ndarray
    axis: np.ndarray
    node: np.ndarray
    point: np.ndarray
    time: np.ndarray
    between: np.ndarray

    def __init__(self, parts):
        """``parts``: sequence of dicts of equal-length arrays, one per block (in the order of g)."""
        parts = list(parts)
        for f in self.FIELDS:
            arrays = [np.asarray(p[f]) for p in parts]
            setattr(self, f, np.concatenate(arrays) if arrays else np.zeros(0))
        self.kind = self.kind.astype(object)

    def __len__(self) -> int:
        return len(self.kind)

    def __getitem__(self, i) -> Row:
        i = int(i)
        return Row(str(self.kind[i]), int(self.node[i]), float(self.time[i]), int(self.point[i]), str(self.leg[i]),
                   str(self.joint[i]), str(self.axis[i]), bool(self.between[i]))

    def select(self, *kinds) -> np.ndarray:
        """Indices of the rows of the given kinds (every name must be a key of :data:`KINDS`)."""
        for k in kinds:
            if k not in KINDS:
                raise KeyError(f"no row kind {k!r}; kinds are {', '.join(KINDS)}")
        return np.flatnonzero(np.isin(self.kind, list(kinds)))

    def mask(self, *kinds) -> np.ndarray:
        """(n_g,) bool of the rows of the given kinds."""
        out = np.zeros(len(self), bool)
        out[self.select(*kinds)] = True
        return out


def templates(kind, n, **fields) -> dict:
    """Row templates of one unit: ``n`` rows of ``kind``, each field a scalar or a length-``n`` sequence."""
    out = {"kind": np.array([kind] * n, dtype=object) if isinstance(kind, str) else np.asarray(kind, dtype=object)}
    for f in ("leg", "joint", "axis"):
        v = fields.get(f, "")
        out[f] = np.array([v] * n, dtype=object) if isinstance(v, str) else np.asarray(v, dtype=object)
    return out


def concat_templates(*parts) -> dict:
    """Row templates one after the other."""
    return {f: np.concatenate([p[f] for p in parts]) if parts else np.zeros(0, object)
            for f in ("kind", "leg", "joint", "axis")}


def instance_rows(tmpl: dict, node, point, time, between) -> dict:
    """A block's rows: its unit's templates repeated for each instance (instance-major), with the instances'
    ``node``, ``point``, ``time`` and ``between`` (each (m,))."""
    ng = len(tmpl["kind"])
    node, point, time, between = (np.asarray(v) for v in (node, point, time, between))
    m = len(node)
    out = {f: np.tile(tmpl[f], m) for f in ("kind", "leg", "joint", "axis")}
    out.update(node=np.repeat(node.astype(int), ng), point=np.repeat(point.astype(int), ng),
               time=np.repeat(time.astype(float), ng), between=np.repeat(between.astype(bool), ng))
    return out
