"""The public pointwise API: ``distribute`` one state, ``distribute_batch`` many.

A :class:`Distributor` holds the named CasADi functions built once for one
machine (the KKT form, and the paper's form per stance triple and basis) and
evaluates them with CasADi's virtual machine (``backend="vm"``) or as generated,
compiled C (``backend="c"``). :func:`distribute` keeps a few distributors in a
small cache so that repeated calls on one machine build nothing.
"""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import casadi as ca
import numpy as np

from .conventions import BASIS_TOL, SINGULAR_TOL
from .distribution import BASIS_CHOICES, basis_quality_function, best_basis, kkt_function, paper_function
from .dynamics import dynamics_function
from .errors import GaitoptError, NoSupportBasisError, SingularLegError, StanceError
from .model import Machine
from .state import State

METHODS = ("auto", "paper", "kkt")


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


def _as_state_matrix(machine: Machine, states) -> np.ndarray:
    if isinstance(states, State):
        states = [states]
    if isinstance(states, (list, tuple)):
        X = np.stack([s.to_vector() for s in states])
    else:
        X = np.asarray(states, dtype=float)
        if X.ndim == 1:
            X = X[None, :]
    nx = 24 + 9 * machine.n_legs
    if X.shape[1] != nx:
        raise GaitoptError(f"states must have {nx} entries each, got {X.shape[1]}")
    return X


class Distributor:
    """Evaluators of the optimal distribution for one machine, built once.

    Parameters
    ----------
    machine : Machine
    backend : {"vm", "c"}
        CasADi's virtual machine, or generated C compiled with the system compiler.
    """

    def __init__(self, machine: Machine, backend: str = "vm"):
        if backend not in ("vm", "c"):
            raise GaitoptError(f"backend must be 'vm' or 'c', got {backend!r}")
        self.machine, self.backend = machine, backend
        self._funcs: dict = {}
        self._maps: dict = {}

    def _get(self, key, build):
        f = self._funcs.get(key)
        if f is None:
            f = build()
            if self.backend == "c":
                from .codegen import compile_function
                f = compile_function(f)
            self._funcs[key] = f
        return f

    def kkt(self) -> ca.Function:
        return self._get("kkt", lambda: kkt_function(self.machine))

    def paper(self, triple, basis) -> ca.Function:
        return self._get(("paper", tuple(triple), tuple(basis)), lambda: paper_function(self.machine, triple, basis))

    def basis_quality(self, triple) -> ca.Function:
        return self._get(("quality", tuple(triple)), lambda: basis_quality_function(self.machine, triple))

    def dynamics(self) -> ca.Function:
        return self._get("dynamics", lambda: dynamics_function(self.machine))

    def _mapped(self, f: ca.Function, K: int) -> ca.Function:
        key = (id(f), K)
        g = self._maps.get(key)
        if g is None:
            if len(self._maps) > 64:
                self._maps.clear()
            g = self._maps[key] = f.map(K)
        return g

    # -- checks -------------------------------------------------------------
    def _check(self, stance, d_norm, foot, instant=None):
        names = self.machine.leg_names
        for j in np.flatnonzero(stance):
            if not np.isfinite(d_norm[j]) or abs(d_norm[j]) < SINGULAR_TOL:
                raise SingularLegError(f"singular leg basis (d_j/|e_j1||e_j2||e_j3| = {d_norm[j]:.3g}): "
                                       "the reaction is undefined", leg=names[j], instant=instant)
        pts = foot[:, stance].T
        span = max(np.ptp(pts, axis=0).max(), 1e-12)
        rel = pts - pts[0]
        best = max((np.linalg.norm(np.cross(rel[a], rel[b])) for a in range(len(rel)) for b in range(a + 1, len(rel))),
                   default=0.0)
        if best / span ** 2 < BASIS_TOL:
            raise NoSupportBasisError("stance feet " + ", ".join(np.array(names)[stance]) +
                                      " are collinear: no three-support basis", instant=instant)

    def choose_basis(self, triple, x, basis=None):
        """The given basis, or the best-conditioned of the 20; raises NoSupportBasisError if none is."""
        qual = np.asarray(self.basis_quality(triple)(x)).reshape(-1)
        if basis is not None:
            basis = tuple(sorted(int(b) for b in basis))
            if basis not in BASIS_CHOICES:
                raise GaitoptError(f"basis must be three distinct indices in 0..5, got {basis}")
            q = qual[BASIS_CHOICES.index(basis)]
        else:
            basis, q = best_basis(qual)
        if not np.isfinite(q) or q < BASIS_TOL:
            legs = ", ".join(self.machine.leg_names[j] for j in triple)
            raise NoSupportBasisError(f"no three-support basis for legs {legs} (normalised |s| = {q:.3g})")
        return basis

    # -- evaluation -------------------------------------------------------------
    def distribute(self, state: State, stance, weights=None, method="auto", basis=None,
                   f_ext=(0, 0, 0), m_ext=(0, 0, 0)) -> Distribution:
        m = self.machine
        if method not in METHODS:
            raise GaitoptError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        if not isinstance(state, State):
            raise GaitoptError("state must be a gaitopt.State")
        if state.n_legs != m.n_legs:
            raise GaitoptError(f"state has {state.n_legs} legs, machine '{m.name}' has {m.n_legs}")
        mask = parse_stance(m, stance)
        k = parse_weights(m, weights).T
        x = state.to_vector()
        if method == "auto":
            method = "paper" if mask.sum() == 3 else "kkt"
        if method == "paper":
            if mask.sum() != 3:
                raise StanceError(f"the paper's method needs exactly three stance legs, got {int(mask.sum())}")
            triple = tuple(np.flatnonzero(mask))
            _, _, _, d_norm, foot = self.kkt()(x, mask.astype(float), k, f_ext, m_ext)
            self._check(mask, np.asarray(d_norm).reshape(-1), np.asarray(foot))  # singular legs first
            basis = self.choose_basis(triple, x, basis)
            out = self.paper(triple, basis)(x, k, f_ext, m_ext)
            gdf, F, J, d_norm, foot = out[0], out[1], out[2], out[5], out[6]
        else:
            gdf, F, J, d_norm, foot = self.kkt()(x, mask.astype(float), k, f_ext, m_ext)
            basis = None
        self._check(mask, np.asarray(d_norm).reshape(-1), np.asarray(foot))
        gdf, F = np.asarray(gdf).T, np.asarray(F).T
        if not (np.all(np.isfinite(gdf)) and np.all(np.isfinite(F))):
            raise NoSupportBasisError("the distribution is not finite: degenerate stance geometry")
        return Distribution(gdf, F, float(J), method, mask, m.leg_names, m.joint_names, basis)

    def distribute_batch(self, states, stance, weights=None, method="auto", check=True) -> BatchDistribution:
        """Evaluate K states in one call; ``stance`` is (N,) for all or (K, N).

        ``method="paper"`` (or "auto" with three legs everywhere) groups the
        states by stance triple and chosen basis, one mapped call per group.
        """
        m = self.machine
        X = _as_state_matrix(m, states)
        K = X.shape[0]
        S = np.asarray(stance)
        if S.ndim == 1 and S.shape[0] == m.n_legs and not isinstance(S.flat[0], str):
            S = np.tile(S.astype(bool), (K, 1))
        elif S.ndim == 2 and S.shape == (K, m.n_legs):
            S = S.astype(bool)
        else:
            S = np.tile(parse_stance(m, stance), (K, 1))
        for kk in range(K):
            if S[kk].sum() < 3:
                parse_stance(m, S[kk], instant=f"state {kk}")
        k = parse_weights(m, weights).T
        if method == "auto":
            method = "paper" if np.all(S.sum(axis=1) == 3) else "kkt"
        gdf = np.empty((K, 3, m.n_legs))
        F = np.empty_like(gdf)
        J = np.empty(K)
        dn = np.empty((K, m.n_legs))
        foot = np.empty((K, 3, m.n_legs))
        if method == "kkt":
            out = self._mapped(self.kkt(), K)(X.T, S.T.astype(float), np.tile(k, (1, K)), 0, 0)
            gdf[:], F[:] = _unstack(out[0], K), _unstack(out[1], K)
            J[:], dn[:], foot[:] = np.asarray(out[2]).reshape(-1), np.asarray(out[3]).reshape(K, -1), _unstack(out[4], K)
        elif method == "paper":
            if not np.all(S.sum(axis=1) == 3):
                raise StanceError("the paper's method needs exactly three stance legs in every state")
            groups: dict = {}
            for kk in range(K):
                triple = tuple(np.flatnonzero(S[kk]))
                groups.setdefault(triple, []).append(kk)
            for triple, idx in list(groups.items()):
                Q = np.asarray(self._mapped(self.basis_quality(triple), len(idx))(X[idx].T))
                choice = np.argmax(Q, axis=0)
                for c in np.unique(choice):
                    sel = np.array(idx)[choice == c]
                    out = self._mapped(self.paper(triple, BASIS_CHOICES[c]), len(sel))(
                        X[sel].T, np.tile(k, (1, len(sel))), 0, 0)
                    gdf[sel], F[sel] = _unstack(out[0], len(sel)), _unstack(out[1], len(sel))
                    J[sel] = np.asarray(out[2]).reshape(-1)
                    dn[sel] = np.asarray(out[5]).reshape(len(sel), -1)
                    foot[sel] = _unstack(out[6], len(sel))
        else:
            raise GaitoptError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        if check:
            for kk in range(K):
                self._check(S[kk], dn[kk], foot[kk], instant=f"state {kk}")
        return BatchDistribution(gdf.transpose(0, 2, 1), F.transpose(0, 2, 1), J, method, S,
                                 m.leg_names, m.joint_names)


def _unstack(M, K):
    """(3, N*K) horizontally stacked -> (K, 3, N)."""
    M = np.asarray(M)
    return M.reshape(3, K, -1).transpose(1, 0, 2)


@lru_cache(maxsize=8)
def distributor(machine: Machine, backend: str = "vm") -> Distributor:
    """A cached :class:`Distributor` for ``machine`` (machines compare by value)."""
    return Distributor(machine, backend)


def distribute(machine: Machine, state: State, stance, weights=None, method: str = "auto", *,
               basis=None, f_ext=(0, 0, 0), m_ext=(0, 0, 0)) -> Distribution:
    """The optimal distribution of the driving forces at one state.

    Parameters
    ----------
    machine : Machine
    state : State
    stance : sequence of N bools, or of leg names
        The support legs (at least three).
    weights : None, (N, 3) array or {joint_name: k}
        Weights k_ji of J; default 1/effort^2 where the effort limit is known, else 1.
    method : {"auto", "paper", "kkt"}
        "paper": the paper's (6)-(12), three stance legs only; "kkt": the
        general closed form; "auto": paper for three legs, else kkt.
    basis : three indices in 0..5, optional
        A user-given three-support basis for the paper's method (default: the
        best-conditioned one).
    f_ext, m_ext : (3,)
        External force and moment (about the world origin) on the body [N, N m].

    Returns
    -------
    Distribution
    """
    return distributor(machine).distribute(state, stance, weights, method, basis, f_ext, m_ext)


def distribute_batch(machine: Machine, states, stance, weights=None, method: str = "auto",
                     backend: str = "vm") -> BatchDistribution:
    """The optimal distribution at many states in one call (see :meth:`Distributor.distribute_batch`)."""
    return distributor(machine, backend).distribute_batch(states, stance, weights, method)
