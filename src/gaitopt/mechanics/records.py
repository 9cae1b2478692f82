"""Inputs and outputs of the distribution API: result records, stance and weight parsing, batch checks.

:class:`Distribution` (one state) and :class:`BatchDistribution` (K states) are
what :mod:`gaitopt.mechanics.pointwise` returns; :func:`parse_stance` and :func:`parse_weights`
validate user input; the private helpers vectorise the batch checks.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import BASIS_TOL, SINGULAR_TOL
from ..errors import GaitoptError, StanceError
from ..machine.model import Machine
from .state import State


@dataclass(frozen=True, eq=False)
class Distribution:
    """The optimal distribution at one state.

    Attributes
    ----------
    gdf : (N, 3) ndarray
        Generalised driving forces Q_ji [N or N m]; swing legs carry H_ji.
    reactions : (N, 3) ndarray
        World-frame force of the ground on each foot [N]; zero for swing legs.
    cost : float
        The criterion J over the stance legs.
    method : str
        "paper" or "kkt", the method actually used.
    stance : (N,) bool ndarray
    leg_names, joint_names : tuples
    basis : tuple or None
        The three-support basis used by the paper's method.
    """

    gdf: np.ndarray
    reactions: np.ndarray
    cost: float
    method: str
    stance: np.ndarray
    leg_names: tuple
    joint_names: tuple
    basis: tuple | None = None

    def gdf_by_joint(self) -> dict:
        """``{joint_name: Q}``."""
        return dict(zip(self.joint_names, self.gdf.reshape(-1).tolist()))


@dataclass(frozen=True, eq=False)
class BatchDistribution:
    """The optimal distribution at K states: ``gdf`` and ``reactions`` (K, N, 3), ``cost`` (K,), ``stance`` (K, N)."""

    gdf: np.ndarray
    reactions: np.ndarray
    cost: np.ndarray
    method: str
    stance: np.ndarray
    leg_names: tuple
    joint_names: tuple

    def __len__(self):
        return self.cost.shape[0]


def parse_stance(machine: Machine, stance, instant=None) -> np.ndarray:
    """(N,) bool mask from N booleans or a list of leg names; at least three legs."""
    names = machine.leg_names
    if isinstance(stance, str):
        stance = [stance]
    items = list(np.asarray(stance).reshape(-1)) if not isinstance(stance, (list, tuple)) else list(stance)
    if items and all(isinstance(s, str) for s in items):
        unknown = [s for s in items if s not in names]
        if unknown:
            raise StanceError(f"unknown leg(s) {', '.join(unknown)} in stance (legs: {', '.join(names)})",
                              instant=instant)
        mask = np.array([n in items for n in names])
    else:
        mask = np.asarray(stance, dtype=bool).reshape(-1)
        if mask.size != len(names):
            raise StanceError(f"stance must have {len(names)} entries (one per leg), got {mask.size}",
                              instant=instant)
    if mask.sum() < 3:
        legs = [n for n, s in zip(names, mask) if s]
        raise StanceError(f"fewer than three stance legs ({', '.join(legs) or 'none'}): the body equations "
                          "cannot be balanced", instant=instant)
    return mask


def parse_weights(machine: Machine, weights) -> np.ndarray:
    """(N, 3) positive weights k_ji: None (defaults), an (N, 3) array, or ``{joint_name: k}`` overrides."""
    k = machine.default_weights()
    if weights is None:
        return k
    if isinstance(weights, dict):
        index = {n: (j, i) for j, leg in enumerate(machine.legs) for i, n in enumerate(leg.joint_names)}
        for name, v in weights.items():
            if name not in index:
                raise GaitoptError(f"weights: no joint named '{name}'")
            k[index[name]] = float(v)
    else:
        k = np.array(weights, dtype=float)
        if k.shape != (machine.n_legs, 3):
            raise GaitoptError(f"weights must have shape ({machine.n_legs}, 3), got {k.shape}")
    if not np.all(np.isfinite(k)) or np.any(k <= 0):
        raise GaitoptError("weights k_ji must be finite and > 0")
    return k


def as_state_matrix(machine: Machine, states) -> np.ndarray:
    """(K, 24 + 9N) C-contiguous float64 matrix from States or a state matrix (one state if 1-D)."""
    nx = 24 + 9 * machine.n_legs
    if isinstance(states, State):
        states = [states]
    if isinstance(states, (list, tuple)) and all(isinstance(s, State) for s in states):
        X = np.stack([s.to_vector() for s in states]) if len(states) else np.empty((0, nx))
    else:  # a (K, nx) matrix, or nested sequences of numbers
        X = np.asarray(states, dtype=float)
        if X.ndim == 1:
            X = X[None, :]
    if X.ndim != 2 or X.shape[1] != nx:
        raise GaitoptError(f"states must have {nx} entries each, got shape {X.shape}")
    return np.ascontiguousarray(X, dtype=np.float64)


#: States per mapped call: a batch is evaluated in chunks of this many states plus a binary decomposition of
#: the rest (256, 128, ..., 1), so that each function needs at most log2(CHUNK) + 1 mapped copies whatever K.
CHUNK = 512


def chunk_sizes(K: int) -> list:
    """The chunk sizes covering K states: ``CHUNK`` repeated, then the binary digits of the remainder."""
    sizes = [CHUNK] * (K // CHUNK)
    r, b = K % CHUNK, CHUNK >> 1
    while r:
        if r >= b:
            sizes.append(b)
            r -= b
        b >>= 1
    return sizes


def singular_legs(S: np.ndarray, d_norm: np.ndarray) -> np.ndarray:
    """(K, N) bool: stance legs whose normalised basis determinant is non-finite or below SINGULAR_TOL."""
    a = np.abs(d_norm)
    return S & ~((a >= SINGULAR_TOL) & (a < np.inf))


def collinear_feet(S: np.ndarray, foot: np.ndarray, common: bool) -> np.ndarray:
    """(K,) bool: states whose stance feet are collinear, the criterion of ``Distributor._check`` vectorised.

    ``foot`` is (K, N, 3). Collinear: the largest ``|r_a x r_b|`` over pairs of stance feet relative to
    the first stance foot, divided by the squared span of the stance feet (at least 1e-12), is below
    BASIS_TOL. A cheap pass clears nearly every state: the second and third stance feet against an upper
    bound of the span (twice the largest |coordinate| of a stance foot relative to the first). Only the
    states it leaves undecided get the exact test.
    """
    K = S.shape[0]
    if K == 0:
        return np.zeros(0, dtype=bool)
    if common:  # one stance set: take its columns, no masking
        rel = foot[:, np.flatnonzero(S[0])]
        rel = rel - rel[:, :1]
        r1, r2 = rel[:, 1], rel[:, 2]
    else:
        ar = np.arange(K)
        pos = np.cumsum(S, axis=1)
        rel = np.where(S[..., None], foot - foot[ar, S.argmax(axis=1)][:, None], 0.0)
        r1, r2 = rel[ar, (pos >= 2).argmax(axis=1)], rel[ar, (pos >= 3).argmax(axis=1)]
    bound = np.maximum(2.0 * np.abs(rel).reshape(K, -1).max(axis=1), 1e-12)
    c = np.cross(r1, r2)
    collinear = ~(np.sqrt((c * c).sum(axis=1)) >= 2.0 * BASIS_TOL * bound * bound)  # NaN: undecided
    todo = np.flatnonzero(collinear)
    if todo.size:  # exact: the span of the stance feet and all pairs (swing legs contribute zero)
        f, s = foot[todo], S[todo][..., None]
        span = (np.where(s, f, -np.inf).max(axis=1) - np.where(s, f, np.inf).min(axis=1)).max(axis=1)
        span = np.maximum(span, 1e-12)
        first = f[np.arange(todo.size), S[todo].argmax(axis=1)]
        rel = np.where(s, f - first[:, None], 0.0)
        a, b = np.triu_indices(S.shape[1], 1)
        c = np.cross(rel[:, a], rel[:, b])
        collinear[todo] = np.sqrt((c * c).sum(axis=2).max(axis=1)) / (span * span) < BASIS_TOL  # NaN: no
    return collinear
