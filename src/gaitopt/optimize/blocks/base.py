"""What every block of the NLP is: a unit evaluated at instances, with its variables, parameters, bounds and rows.

A :class:`Block` is one unit (:class:`gaitopt.optimize.units.UnitSpec`) and its ``m`` instances: the indices of
each instance's variables in the NLP's x (``vars``, (m, nw)), its parameter values (``params``, (m, np)), the
bounds of its rows (``lower``, ``upper``, (m, ng)) and their records (``rows``). The assembler
(:mod:`gaitopt.optimize.assemble`) lays out g, p and the derivative sparsity from the blocks alone.

:class:`Fields` names the parts of a unit's variable or parameter vector, so that builders and numbers agree
by name (never by position).
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ..rows import instance_rows
from ..units import UnitSpec

if TYPE_CHECKING:  # annotations only
    from ...machine.model import Machine
    from ..assemble import Layout
    from ..freedom import FreeData
    from ..grid import Grid
    from ..settings import Settings

__all__ = ["Fields", "Block", "Context", "phase_onehot"]


@dataclass(frozen=True)
class Fields:
    """Named parts of a vector: ``items`` is a tuple of ``(name, size)``."""

    items: tuple

    @property
    def size(self) -> int:
        return int(sum(n for _, n in self.items))

    def slices(self) -> dict:
        out, a = {}, 0
        for name, n in self.items:
            out[name] = slice(a, a + n)
            a += n
        return out

    def __contains__(self, name) -> bool:
        return any(n == name for n, _ in self.items)

    def split(self, v) -> dict:
        """The parts of a symbolic vector ``v`` by name."""
        return {name: v[s] for name, s in self.slices().items()}

    def symbols(self, prefix: str) -> tuple:
        """``(v, parts)``: a fresh SX vector of this size and its parts by name."""
        v = ca.SX.sym(prefix, self.size)
        return v, self.split(v)

    def pack(self, m: int, **parts) -> np.ndarray:
        """(m, size) numbers from the parts by name: a scalar (every instance), (n,) (every instance; with
        n = 1: (m,), one per instance) or (m, n) / (m, ...) of n numbers per instance."""
        out = np.zeros((m, self.size))
        for name, s in self.slices().items():
            n = s.stop - s.start
            if not n:
                continue
            if name not in parts:
                raise KeyError(f"no values for {name}")
            v = np.asarray(parts[name], dtype=float)
            if v.ndim == 0:
                out[:, s] = v
            elif n == 1 and v.ndim == 1:
                out[:, s] = v.reshape(m, 1)
            elif v.ndim == 1:
                out[:, s] = v.reshape(1, n)
            else:
                out[:, s] = v.reshape(m, n)
        return out

    def index(self, m: int, **parts) -> np.ndarray:
        """(m, size) integer indices into x from the parts by name (each (m, n))."""
        out = np.zeros((m, self.size), dtype=np.int64)
        for name, s in self.slices().items():
            if s.stop > s.start:
                out[:, s] = np.asarray(parts[name], dtype=np.int64).reshape(m, -1)
        return out


@dataclass
class Block:
    """One unit and its instances (see the module docstring).

    Attributes
    ----------
    name : str
        What the block is, e.g. ``"points RF, LM, RH (interior)"``.
    spec : UnitSpec
    vars : (m, nw) int
        Indices into x of every instance's variables.
    params : (m, np) float
    lower, upper : (m, ng) float
        Bounds of the rows.
    rows : dict
        Row records (:func:`gaitopt.optimize.rows.instance_rows`), instance-major.
    points : (m,) int
        The evaluation point of each instance (-1 for none).
    """

    name: str
    spec: UnitSpec
    vars: np.ndarray
    params: np.ndarray
    lower: np.ndarray
    upper: np.ndarray
    rows: dict
    points: np.ndarray | None = field(default=None)

    def __post_init__(self):
        m = self.vars.shape[0]
        if self.points is None:
            self.points = -np.ones(m, int)

    @property
    def m(self) -> int:
        return int(self.vars.shape[0])

    @classmethod
    def of(cls, name, spec, vars, params, lower, upper, node, time, point=None, between=None) -> "Block":
        """A block whose rows are the spec's templates at each instance's ``node``, ``time``, ``point`` and
        ``between`` (each (m,); point -1 and between False by default)."""
        m = vars.shape[0]
        point = -np.ones(m, int) if point is None else np.asarray(point, int)
        between = np.zeros(m, bool) if between is None else np.asarray(between, bool)
        rows = instance_rows(spec.rows(), node, point, time, between)
        ng = spec.sizes()[2]
        return cls(name, spec, np.asarray(vars, np.int64).reshape(m, -1), np.asarray(params, float).reshape(m, -1),
                   np.broadcast_to(np.asarray(lower, float), (m, ng)).copy() if ng else np.zeros((m, 0)),
                   np.broadcast_to(np.asarray(upper, float), (m, ng)).copy() if ng else np.zeros((m, 0)),
                   rows, point)


@dataclass
class Context:
    """What a block builder reads: the machine, the settings, the grid, the layout of x, the point blocks
    (built first: other terms may read their variables and parameters) and the free program's data."""

    machine: Machine
    settings: Settings
    grid: Grid
    layout: Layout
    points: list
    free: FreeData | None = None

    @property
    def n_lambda(self) -> int:
        return self.free.n_lambda if self.free is not None else 0

    def lam(self) -> np.ndarray:
        """The indices of the free phase durations in x (empty for fixed durations)."""
        return self.layout.groups["free"][:self.n_lambda] if self.n_lambda else np.zeros(0, int)

    def phases(self) -> np.ndarray:
        """(K, n_lambda) the one-hot phase of every interval (for free phase durations)."""
        K = self.grid.n_intervals
        return phase_onehot(self.free, K) if self.n_lambda else np.zeros((K, 0))


def phase_onehot(fd, K) -> np.ndarray:
    """(K, P) one-hot rows: the phase of each of the K intervals of the free program's data ``fd``."""
    S = np.zeros((K, fd.n_lambda))
    S[np.arange(K), fd.interval_phase] = 1.0
    return S
