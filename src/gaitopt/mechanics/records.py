"""Inputs and outputs of the distribution API: result records, stance and weight parsing, batch checks.

:class:`Distribution` (one state) and :class:`BatchDistribution` (K states) are
what :mod:`gaitopt.mechanics.pointwise` returns; :func:`parse_stance` and :func:`parse_weights`
validate user input; the private helpers vectorise the batch checks.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from ..conventions import BASIS_TOL, SINGULAR_TOL
from ..errors import GaitoptError, MotionConditionError, NoSupportBasisError, SingularLegError, StanceError
from .general import CONDITION_LABELS, CONDITION_SIZE, CONDITION_UNITS, stance_class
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
    conditions : (c,) ndarray
        Residuals of the motion conditions of the stance class
        (:mod:`gaitopt.mechanics.general`): none for three or more legs; with two
        the moment about the line through the feet [N m]; with one the moment
        about the foot (3) [N m]; in flight ``E_01`` [N] and ``E_11`` [N m].
        :func:`~gaitopt.mechanics.pointwise.distribute` returns only states whose
        residuals are within tolerance.
    """

    gdf: np.ndarray
    reactions: np.ndarray
    cost: float
    method: str
    stance: np.ndarray
    leg_names: tuple
    joint_names: tuple
    basis: tuple | None = None
    conditions: np.ndarray = field(default_factory=lambda: np.zeros(0))

    def gdf_by_joint(self) -> dict:
        """``{joint_name: Q}``."""
        return dict(zip(self.joint_names, self.gdf.reshape(-1).tolist()))


@dataclass(frozen=True, eq=False)
class BatchDistribution:
    """The optimal distribution at K states: ``gdf`` and ``reactions`` (K, N, 3), ``cost`` (K,), ``stance`` (K, N).

    ``conditions`` (K, 6): the motion-condition residuals of each state (see
    :attr:`Distribution.conditions`) in its first ``CONDITION_SIZE`` entries
    (0, 1, 3 or 6 by the state's stance count), zeros after them.
    """

    gdf: np.ndarray
    reactions: np.ndarray
    cost: np.ndarray
    method: str
    stance: np.ndarray
    leg_names: tuple
    joint_names: tuple
    conditions: np.ndarray | None = None

    def __len__(self):
        return self.cost.shape[0]


def parse_stance(machine: Machine, stance, instant=None) -> np.ndarray:
    """(N,) bool mask from N booleans or a list of leg names; any number 0..N of stance legs."""
    names = machine.leg_names
    if isinstance(stance, str):
        stance = [stance]
    items = list(np.asarray(stance).reshape(-1)) if not isinstance(stance, (list, tuple)) else list(stance)
    if not items:  # an empty list: no stance leg (flight)
        return np.zeros(len(names), dtype=bool)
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


#: Relative tolerance of the motion conditions: a force residual is compared with ``MOTION_TOL M |g|``,
#: a moment residual with ``MOTION_TOL M |g| L`` (M the machine's mass, L the largest distance of a foot
#: from the body origin in that state).
MOTION_TOL = 1e-6


def condition_tolerances(machine: Machine, X: np.ndarray, foot: np.ndarray, tol: float = MOTION_TOL) -> tuple:
    """``(force_tol (K,) [N], moment_tol (K,) [N m])`` for states ``X`` (K, nx) with feet ``foot`` (K, N, 3)."""
    f = tol * machine.total_mass * float(np.linalg.norm(machine.gravity_array))
    L = np.sqrt(((foot - X[:, None, 0:3]) ** 2).sum(axis=2)).max(axis=1) if foot.shape[1] else np.zeros(len(X))
    return np.full(len(X), f), f * np.maximum(L, 1e-3)


def condition_excess(counts: np.ndarray, cond: np.ndarray, force_tol, moment_tol) -> np.ndarray:
    """(K, 6) ratio |residual| / tolerance of every motion condition (0 for unused entries); above 1 fails."""
    ratio = np.zeros(cond.shape)
    flight, pair, single = counts == 0, counts == 2, counts == 1
    ratio[pair, 0] = np.abs(cond[pair, 0]) / moment_tol[pair]
    ratio[single, :3] = np.abs(cond[single, :3]) / moment_tol[single, None]
    ratio[flight, :3] = np.abs(cond[flight, :3]) / force_tol[flight, None]
    ratio[flight, 3:] = np.abs(cond[flight, 3:]) / moment_tol[flight, None]
    return np.where(np.isnan(cond), np.inf, ratio)


def motion_condition_error(machine: Machine, stance, cond, ratio, force_tol, moment_tol,
                           instant=None) -> MotionConditionError:
    """The error for one state whose worst motion condition (largest ``ratio``) is violated."""
    cls = stance_class(int(np.sum(stance)))
    n = CONDITION_SIZE[cls]
    i = int(np.argmax(ratio[:n]))
    label, unit = CONDITION_LABELS[cls][i], CONDITION_UNITS[cls][i]
    tol = force_tol if unit == "N" else moment_tol
    legs = [nm for nm, s in zip(machine.leg_names, stance) if s]
    value = float(cond[i])
    if cls == "pair":
        what = f"legs {legs[0]}, {legs[1]} (two-support): the {label}"
        why = "two feet cannot produce it"
    elif cls == "single":
        what = f"leg {legs[0]} (one-support): the {label}"
        why = "one foot cannot produce it"
    else:
        what = f"flight (no stance leg): the {label}"
        why = "in flight the momentum must evolve under gravity and the external wrench alone"
    return MotionConditionError(f"{what} is {value:.6g} {unit} (tolerance {tol:.3g} {unit}): {why}; "
                                "the body motion violates this motion condition",
                                condition=label, value=value, tolerance=tol, instant=instant)


def singular_error(machine: Machine, j: int, d: float, instant=None) -> SingularLegError:
    """The error for stance leg ``j`` with a singular basis (normalised determinant ``d``)."""
    return SingularLegError(f"singular leg basis (d_j/|e_j1||e_j2||e_j3| = {d:.3g}): the reaction is undefined",
                            leg=machine.leg_names[j], instant=instant)


def check_few(machine: Machine, X, S, d_norm, foot, gdf, F, cond, tol=MOTION_TOL, rows=None) -> None:
    """Checks of K states with at most two stance legs, in this order: a singular stance leg, coincident
    feet of a pair, a non-finite result, a violated motion condition.

    ``X`` (K, nx), ``S`` (K, N) bool, ``d_norm`` (K, N), ``foot`` (K, N, 3), ``gdf`` and ``F`` (K, N, 3),
    ``cond`` (K, 6) as in :class:`BatchDistribution`. Raises for the first offending state, its instant
    ``rows(k)`` (default: none, one state). ``tol=None``: the motion conditions are measured, not judged
    (the other checks stay).
    """
    K = S.shape[0]
    if K == 0:
        return
    counts = S.sum(axis=1)
    singular = singular_legs(S, d_norm)
    judge = tol is not None
    ftol, mtol = condition_tolerances(machine, X, foot, MOTION_TOL if tol is None else tol)
    pair = np.flatnonzero(counts == 2)
    coincident = np.zeros(K, bool)
    if pair.size:
        fp = foot[pair][S[pair]].reshape(pair.size, 2, 3)
        coincident[pair] = ~(np.linalg.norm(fp[:, 1] - fp[:, 0], axis=1) >= BASIS_TOL * mtol[pair] / ftol[pair])
    finite = np.isfinite(gdf.reshape(K, -1)).all(axis=1) & np.isfinite(F.reshape(K, -1)).all(axis=1)
    excess = condition_excess(counts, cond, ftol, mtol) if judge else np.zeros(cond.shape)
    bad = singular.any(axis=1) | coincident | ~finite | (excess > 1).any(axis=1)
    if not bad.any():
        return
    kk = int(np.argmax(bad))
    instant = None if rows is None else rows(kk)
    if singular[kk].any():
        j = int(np.argmax(singular[kk]))
        raise singular_error(machine, j, d_norm[kk, j], instant)
    if coincident[kk]:
        raise NoSupportBasisError("the feet of stance legs " + ", ".join(np.array(machine.leg_names)[S[kk]]) +
                                  " coincide: no line through them", instant=instant)
    if not finite[kk]:
        raise NoSupportBasisError("the distribution is not finite: degenerate stance geometry", instant=instant)
    raise motion_condition_error(machine, S[kk], cond[kk], excess[kk], ftol[kk], mtol[kk], instant)
