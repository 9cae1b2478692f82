"""The public pointwise API: ``distribute`` one state, ``distribute_batch`` many.

A :class:`Distributor` holds the named CasADi functions built once for one
machine (the KKT form, the paper's form per stance triple and basis, and the
forms of :mod:`.general` for two, one and no stance legs) and
evaluates them with CasADi's virtual machine (``backend="vm"``) or as generated,
compiled C (``backend="c"``). :func:`distribute` keeps a few distributors in a
small cache so that repeated calls on one machine build nothing.

The batched path maps the functions over chunks of states and evaluates them
through ``casadi.Function.buffer`` on numpy memory: a (K, n) C-ordered numpy
array is exactly the mapped function's (n, K) column-major input or output, so
states go in and distributions come out without conversion or transposes. Its
checks (stance, singular legs, the basis, collinear feet) are vectorised.
"""
from __future__ import annotations

import threading
from functools import lru_cache

import casadi as ca
import numpy as np

from ..conventions import BASIS_TOL, SINGULAR_TOL
from .distribution import BASIS_CHOICES, basis_quality_function, best_basis, kkt_function, paper_function
from .dynamics import dynamics_function
from .general import CONDITION_SIZE, general_function, stance_class
from ..errors import GaitoptError, NoSupportBasisError, SingularLegError, StanceError
from ..machine.model import Machine
from .state import State
from .records import (MOTION_TOL, BatchDistribution, Distribution, as_state_matrix, chunk_sizes,  # noqa: F401
                      check_few, collinear_feet, singular_error, singular_legs, parse_stance, parse_weights)

METHODS = ("auto", "paper", "kkt")
#: Bound on the cached mapped functions and buffers of one distributor.
_CACHE_MAX = 256


class Distributor:
    """Evaluators of the optimal distribution for one machine, built once.

    Parameters
    ----------
    machine : Machine
    backend : {"vm", "c"}
        CasADi's virtual machine, or generated C compiled with the system compiler.

    Notes
    -----
    :meth:`distribute_batch` evaluates mapped copies of the functions through
    ``casadi.Function.buffer`` directly on numpy memory (no conversion to
    ``casadi.DM``). The mapped functions are shared; the buffers, which hold
    the evaluation memory, are per thread, so one distributor may serve
    several threads.
    """

    def __init__(self, machine: Machine, backend: str = "vm"):
        if backend not in ("vm", "c"):
            raise GaitoptError(f"backend must be 'vm' or 'c', got {backend!r}")
        self.machine, self.backend = machine, backend
        self._funcs: dict = {}
        self._maps: dict = {}
        self._io: dict = {}
        self._local = threading.local()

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

    def general(self, cls: str) -> ca.Function:
        """The distribution of stance class ``cls`` ("flight", "single", "pair"), see :mod:`.general`."""
        return self._get(("general", cls), lambda: general_function(self.machine, cls))

    # -- buffered, mapped evaluation -------------------------------------------------
    def _layout(self, f: ca.Function):
        """``(g, nnz_in, nnz_out)``: ``g`` is ``f``, or a densifying wrapper if ``f`` has sparse inputs or outputs."""
        io = self._io.get(id(f))
        if io is None:
            g = f
            if not (all(f.sparsity_in(i).is_dense() for i in range(f.n_in())) and
                    all(f.sparsity_out(i).is_dense() for i in range(f.n_out()))):
                ins = [ca.MX.sym(f.name_in(i), *f.size_in(i)) for i in range(f.n_in())]
                g = ca.Function(f.name() + "_dense", ins, [ca.densify(o) for o in f.call(ins)],
                                f.name_in(), f.name_out())
            # f is kept with its entry: its id, the key here and of the mapped copies, stays its own
            io = self._io[id(f)] = (g, [g.nnz_in(i) for i in range(g.n_in())],
                                    [g.nnz_out(i) for i in range(g.n_out())], f)
        return io[:3]

    def _buffer(self, f: ca.Function, g: ca.Function, n: int, shared: tuple):
        """This thread's ``(FunctionBuffer, evaluate)`` of ``g`` (the layout of ``f``) mapped over ``n`` states."""
        key = (id(f), n, shared)
        buffers = getattr(self._local, "buffers", None)
        if buffers is None:
            buffers = self._local.buffers = {}
        entry = buffers.get(key)
        if entry is None:
            mapped = self._maps.get(key)
            if mapped is None:
                if len(self._maps) >= _CACHE_MAX:
                    self._maps.clear()
                mapped = self._maps[key] = g.map(f"{g.name()}_map{n}", "serial", n, list(shared), [])
            if len(buffers) >= _CACHE_MAX:
                buffers.clear()
            entry = buffers[key] = mapped.buffer()
        return entry

    def _run(self, f: ca.Function, n: int, args, per_state, outs) -> None:
        """Evaluate ``f`` at ``n`` states through ``casadi.Function.buffer``, in place.

        ``args[i]`` is a C-contiguous float64 array: (n, ...) with ``f.nnz_in(i)`` entries per state if
        ``per_state[i]``, else the ``f.nnz_in(i)`` entries shared by all states (each in CasADi's
        column-major order). ``outs[i]`` are C-contiguous float64 arrays (n, ...) with ``f.nnz_out(i)``
        entries per state, written in place. A (K, m) C-ordered array is the mapped function's (m, K)
        column-major input or output, so nothing is transposed.
        """
        g, nin, nout = self._layout(f)
        shared = tuple(i for i, p in enumerate(per_state) if not p)
        flat_shared = {i: memoryview(args[i].reshape(-1)) for i in shared}
        lo = 0
        for size in chunk_sizes(n):
            buf, evaluate = self._buffer(f, g, size, shared)
            hi = lo + size
            for i, a in enumerate(args):
                buf.set_arg(i, flat_shared[i] if i in flat_shared else memoryview(a[lo:hi].reshape(-1)))
            for i, o in enumerate(outs):
                o = o[lo:hi]
                if not o.flags.c_contiguous:  # reshape would copy, and the results would be lost
                    raise RuntimeError("mapped outputs must be C-contiguous")
                buf.set_res(i, memoryview(o.reshape(-1)))
            evaluate()
            lo = hi

    # -- checks -------------------------------------------------------------
    def _singular_error(self, j, d, instant=None) -> SingularLegError:
        return singular_error(self.machine, j, d, instant)

    def _collinear_error(self, stance, instant=None) -> NoSupportBasisError:
        return NoSupportBasisError("stance feet " + ", ".join(np.array(self.machine.leg_names)[stance]) +
                                   " are collinear: no three-support basis", instant=instant)

    def _basis_error(self, triple, q, instant=None) -> NoSupportBasisError:
        legs = ", ".join(self.machine.leg_names[j] for j in triple)
        return NoSupportBasisError(f"no three-support basis for legs {legs} (normalised |s| = {q:.3g})",
                                   instant=instant)

    def _check(self, stance, d_norm, foot, instant=None):
        """Raise for singular stance legs or collinear stance feet; ``foot`` is (3, N)."""
        for j in np.flatnonzero(stance):
            if not np.isfinite(d_norm[j]) or abs(d_norm[j]) < SINGULAR_TOL:
                raise self._singular_error(j, d_norm[j], instant)
        pts = foot[:, stance].T
        span = max(np.ptp(pts, axis=0).max(), 1e-12)
        rel = pts - pts[0]
        best = max((np.linalg.norm(np.cross(rel[a], rel[b])) for a in range(len(rel)) for b in range(a + 1, len(rel))),
                   default=0.0)
        if best / span ** 2 < BASIS_TOL:
            raise self._collinear_error(stance, instant)

    def _check_few(self, X, S, d_norm, foot, gdf, F, cond, tol, rows=None) -> None:
        check_few(self.machine, X, S, d_norm, foot, gdf, F, cond, tol, rows)

    def _check_batch(self, S, common, d_norm, foot, gdf, F, bad_basis=None, quality=None, triple_of=None) -> None:
        """Vectorised :meth:`_check` (plus the finiteness and basis checks of :meth:`distribute`) over K states.

        Raises, for the first offending state (named ``instant="state k"``), the error :meth:`distribute`
        raises for it, in its order: a singular stance leg (the first in leg order), collinear stance feet,
        (paper) a chosen basis of quality below BASIS_TOL, a non-finite distribution.
        """
        K = S.shape[0]
        if K == 0:
            return
        singular = singular_legs(S, d_norm)
        any_singular = np.any(singular, axis=1)
        finite = np.isfinite(gdf.reshape(K, -1)).all(axis=1) & np.isfinite(F.reshape(K, -1)).all(axis=1)
        bad = any_singular | ~finite | collinear_feet(S, foot, common)
        if bad_basis is not None:
            bad |= bad_basis
        if not bad.any():
            return
        kk = int(np.argmax(bad))
        instant = f"state {kk}"
        if any_singular[kk]:
            j = int(np.argmax(singular[kk]))
            raise self._singular_error(j, d_norm[kk, j], instant)
        if collinear_feet(S[kk:kk + 1], foot[kk:kk + 1], True)[0]:
            raise self._collinear_error(S[kk], instant)
        if bad_basis is not None and bad_basis[kk]:
            raise self._basis_error(triple_of(kk), quality[kk], instant)
        raise NoSupportBasisError("the distribution is not finite: degenerate stance geometry", instant=instant)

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
            raise self._basis_error(triple, q)
        return basis

    # -- evaluation -------------------------------------------------------------
    def distribute(self, state: State, stance, weights=None, method="auto", basis=None,
                   f_ext=(0, 0, 0), m_ext=(0, 0, 0), motion_tol=MOTION_TOL) -> Distribution:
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
        if method == "kkt" and mask.sum() <= 2:
            cls = stance_class(mask.sum())
            gdf, F, J, cond, d_norm, foot = self.general(cls)(x, mask.astype(float), k, f_ext, m_ext)
            gdf, F, cond = np.asarray(gdf).T, np.asarray(F).T, np.asarray(cond).reshape(-1)
            padded = np.zeros((1, 6))
            padded[0, :cond.size] = cond
            self._check_few(x[None], mask[None], np.asarray(d_norm).reshape(1, -1), np.asarray(foot).T[None],
                            gdf, F, padded, motion_tol)
            return Distribution(gdf, F, float(J), method, mask, m.leg_names, m.joint_names, None, cond)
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

    def _batch_stance(self, stance, K: int):
        """``(S, mask)``: the (K, N) bool stance of every state, and the (N,) mask all share (else None)."""
        m = self.machine
        N = m.n_legs
        try:
            A = np.asarray(stance)
        except ValueError:  # ragged lists: let parse_stance explain
            A = None
        if A is not None and A.ndim == 2 and A.dtype.kind in "biuf":
            if A.shape != (K, N):
                raise StanceError(f"a per-state stance must have shape (K, N) = ({K}, {N}), got {A.shape}")
            S = A.astype(bool)
            return S, (S[0].copy() if K and (S == S[0]).all() else None)
        mask = parse_stance(m, stance)
        return np.tile(mask, (K, 1)), mask

    def distribute_batch(self, states, stance, weights=None, method="auto", check=True,
                         motion_tol=MOTION_TOL) -> BatchDistribution:
        """Evaluate K states in one call; ``stance`` is (N,) (bools or leg names) for all or (K, N).

        ``method="paper"`` (or "auto" with three legs everywhere) groups the
        states by stance triple and best-conditioned basis, one mapped call per group.

        ``check=True`` raises, for the first offending state (``instant="state k"``),
        what :meth:`distribute` raises for it: :class:`SingularLegError` for a
        singular stance leg, :class:`NoSupportBasisError` for collinear stance
        feet, a chosen basis of quality below BASIS_TOL (paper) or a non-finite
        result; for states with at most two stance legs also :class:`MotionConditionError`
        for a violated motion condition (see :mod:`.general`; ``motion_tol=None``: measured in
        ``conditions``, not judged) and :class:`NoSupportBasisError` for coincident feet of a pair. The checks are vectorised; ``check=False`` skips them
        (and the results of such states are meaningless).
        """
        m = self.machine
        if method not in METHODS:
            raise GaitoptError(f"method must be one of {', '.join(METHODS)}, got {method!r}")
        X = as_state_matrix(m, states)
        K, N = X.shape[0], m.n_legs
        S, mask = self._batch_stance(stance, K)
        common = mask is not None
        counts = S.sum(axis=1)
        k = np.ascontiguousarray(parse_weights(m, weights))  # (N, 3) C-ordered = CasADi's (3, N) column-major
        zero = np.zeros(3)
        if method == "auto":
            method = "paper" if np.all(counts == 3) else "kkt"
        gdf = np.empty((K, N, 3))
        F = np.empty((K, N, 3))
        J = np.empty(K)
        dn = np.empty((K, N))
        foot = np.empty((K, N, 3))
        cond = np.zeros((K, 6))
        if method == "kkt" and (counts <= 2).any():
            self._mixed_batch(X, S, counts, k, check, motion_tol, gdf, F, J, cond, dn, foot)
        elif method == "kkt":
            if common:  # one stance for all: a shared input
                args, per = [X, mask.astype(float), k, zero, zero], (True, False, False, False, False)
            else:
                args, per = [X, S.astype(float), k, zero, zero], (True, True, False, False, False)
            self._run(self.kkt(), K, args, per, [gdf, F, J, dn, foot])
            if check:
                self._check_batch(S, common, dn, foot, gdf, F)
        else:
            wrong = counts != 3
            if wrong.any():
                kk = int(np.argmax(wrong))
                raise StanceError(f"the paper's method needs exactly three stance legs, got {int(counts[kk])}",
                                  instant=f"state {kk}")
            self._paper_batch(X, S, mask, k, check, gdf, F, J, dn, foot)
        return BatchDistribution(gdf, F, J, method, S, m.leg_names, m.joint_names, cond)

    def _mixed_batch(self, X, S, counts, k, check, tol, gdf, F, J, cond, dn, foot) -> None:
        """K states of any stance counts, one mapped call per stance class, into the output arrays."""
        zero = np.zeros(3)
        classes = {"multi": counts >= 3, "pair": counts == 2, "single": counts == 1, "flight": counts == 0}
        for cls, sel in classes.items():
            idx = np.flatnonzero(sel)
            n = idx.size
            if not n:
                continue
            Xi, Si = np.ascontiguousarray(X[idx]), np.ascontiguousarray(S[idx], dtype=float)
            out = [np.empty((n,) + gdf.shape[1:]), np.empty((n,) + F.shape[1:]), np.empty(n)]
            tail = [np.empty((n,) + dn.shape[1:]), np.empty((n,) + foot.shape[1:])]
            if cls == "multi":
                self._run(self.kkt(), n, [Xi, Si, k, zero, zero], (True, True, False, False, False), out + tail)
            else:
                ci = np.empty((n, CONDITION_SIZE[cls]))
                self._run(self.general(cls), n, [Xi, Si, k, zero, zero], (True, True, False, False, False),
                          out + [ci] + tail)
                cond[idx, :ci.shape[1]] = ci
            for dst, src in zip((gdf, F, J, dn, foot), out + tail):
                dst[idx] = src
        if not check:
            return
        # the first offending state over both kinds of checks
        many, few = np.flatnonzero(counts >= 3), np.flatnonzero(counts <= 2)
        errors = []
        for rows, run in ((many, lambda r: self._check_batch(S[r], False, dn[r], foot[r], gdf[r], F[r])),
                          (few, lambda r: self._check_few(X[r], S[r], dn[r], foot[r], gdf[r], F[r], cond[r], tol,
                                                          lambda kk: kk))):
            try:
                run(rows)
            except GaitoptError as e:
                local = e.instant if isinstance(e.instant, int) else int(str(e.instant).split()[-1])
                errors.append((int(rows[local]), e))
        if errors:
            kk, first = min(errors, key=lambda t: t[0])
            raise type(first)(first.reason, leg=first.leg, instant=f"state {kk}", **_extra(first))

    def _basis_quality(self, X, group, triples):
        """The quality (K, len(BASIS_CHOICES)) of every basis at every state, evaluated per stance triple."""
        K = X.shape[0]
        quality = np.empty((K, len(BASIS_CHOICES)))
        if len(triples) == 1:
            self._run(self.basis_quality(triples[0]), K, [X], (True,), [quality])
        elif triples:
            order = np.argsort(group, kind="stable")
            Xg, Qg = X[order], np.empty_like(quality)
            bounds = np.searchsorted(group[order], np.arange(len(triples) + 1))
            for g, triple in enumerate(triples):
                lo, hi = bounds[g], bounds[g + 1]
                self._run(self.basis_quality(triple), hi - lo, [Xg[lo:hi]], (True,), [Qg[lo:hi]])
            quality[order] = Qg
        return quality

    def _paper_batch(self, X, S, mask, k, check, gdf, F, J, dn, foot) -> None:
        """The paper's method at K three-support states, into ``gdf, F, J, dn, foot``; ``mask`` as from
        :meth:`_batch_stance`."""
        K = S.shape[0]
        common = mask is not None
        zero = np.zeros(3)
        group, triples = _stance_triples(S, mask)
        choice, best = _best_basis(self._basis_quality(X, group, triples))
        bad_basis = ~(best >= BASIS_TOL)  # NaN (a singular leg 2 or 3) counts as bad
        # -- one run of states per (triple, basis), contiguous after a stable sort --------------------------
        nb = len(BASIS_CHOICES)
        key = group * nb + choice
        if check:
            key[bad_basis] = -1  # rejected below; not evaluated (which may need compiling another basis)
        if K == 0 or (key[1:] >= key[:-1]).all():
            order = None
            Xs, outs = X, [gdf, F, J, np.empty((K, 3)), np.empty(K), dn, foot]
        else:
            order = np.argsort(key, kind="stable")
            Xs = X[order]
            outs = [np.empty_like(gdf), np.empty_like(F), np.empty_like(J), np.empty((K, 3)), np.empty(K),
                    np.empty_like(dn), np.empty_like(foot)]
        ks = key if order is None else key[order]
        starts = np.flatnonzero(np.r_[True, ks[1:] != ks[:-1]]) if K else np.zeros(0, int)
        ends = np.r_[starts[1:], K].astype(int)
        for lo, hi in zip(starts, ends):
            c = int(ks[lo])
            if c < 0:  # rejected bases (check=True): their d_norm and feet, for the errors, from the KKT function
                rows = slice(lo, hi)
                Ss = S[order[rows]] if order is not None else S[rows]
                self._run(self.kkt(), hi - lo, [Xs[rows], Ss.astype(float), k, zero, zero],
                          (True, True, False, False, False),
                          [outs[0][rows], outs[1][rows], outs[2][rows], outs[5][rows], outs[6][rows]])
                continue
            g, b = divmod(c, nb)
            self._run(self.paper(triples[g], BASIS_CHOICES[b]), hi - lo, [Xs[lo:hi], k, zero, zero],
                      (True, False, False, False), [o[lo:hi] for o in outs])
        if order is not None:
            for dst, src in zip((gdf, F, J, dn, foot), (outs[0], outs[1], outs[2], outs[5], outs[6])):
                dst[order] = src
        if check:
            self._check_batch(S, common, dn, foot, gdf, F, bad_basis, best, lambda kk: triples[group[kk]])


def _stance_triples(S, mask):
    """``(group (K,), triples)``: the stance triples of the rows of ``S`` and the index of each row's; one
    triple, that of ``mask``, if the rows share it. Bit codes of the rows (np.unique(S, axis=0) is some 30x
    slower)."""
    K, N = S.shape
    if mask is not None:
        return np.zeros(K, dtype=np.intp), [tuple(int(j) for j in np.flatnonzero(mask))]
    codes = S @ (1 << np.arange(N, dtype=np.int64))
    _, first, group = np.unique(codes, return_index=True, return_inverse=True)
    return group.reshape(-1), [tuple(int(j) for j in np.flatnonzero(S[i])) for i in first]


def _best_basis(quality):
    """``(choice, best)``: the best basis of each state and its quality. argmax stops at a NaN (a singular
    leg 2 or 3): the best finite one then."""
    K = quality.shape[0]
    choice = np.argmax(quality, axis=1)
    best = quality[np.arange(K), choice]
    nan = np.flatnonzero(np.isnan(best))
    if nan.size:
        choice[nan] = np.argmax(np.where(np.isnan(quality[nan]), -np.inf, quality[nan]), axis=1)
        best[nan] = quality[nan, choice[nan]]
    return choice, best


def _extra(e) -> dict:
    """The keyword arguments beyond the place of an error (those of MotionConditionError)."""
    return {a: getattr(e, a) for a in ("condition", "value", "tolerance") if hasattr(e, a)}


@lru_cache(maxsize=8)
def distributor(machine: Machine, backend: str = "vm") -> Distributor:
    """A cached :class:`Distributor` for ``machine`` (machines compare by value)."""
    return Distributor(machine, backend)


def distribute(machine: Machine, state: State, stance, weights=None, method: str = "auto", *,
               basis=None, f_ext=(0, 0, 0), m_ext=(0, 0, 0), motion_tol: float = MOTION_TOL) -> Distribution:
    """The optimal distribution of the driving forces at one state.

    Any number 0..N of stance legs: with three or more non-collinear feet any
    body motion can be supported; with two, one or none the ground cannot
    produce the whole body wrench and the motion must satisfy the motion
    conditions of :mod:`gaitopt.mechanics.general` (two feet: no moment about
    the line through them; one: none about the foot; flight: the momentum
    evolves under gravity alone).

    Parameters
    ----------
    machine : Machine
    state : State
    stance : sequence of N bools, or of leg names
        The support legs, any number of them.
    weights : None, (N, 3) array or {joint_name: k}
        Weights k_ji of J; default 1/effort^2 where the effort limit is known, else 1.
    method : {"auto", "paper", "kkt"}
        "paper": the paper's (6)-(12), three stance legs only; "kkt": the
        general closed form (restricted to the producible wrench for at most
        two legs); "auto": paper for three legs, else kkt.
    basis : three indices in 0..5, optional
        A user-given three-support basis for the paper's method (default: the
        best-conditioned one).
    f_ext, m_ext : (3,)
        External force and moment (about the world origin) on the body [N, N m].
    motion_tol : float
        Relative tolerance of the motion conditions (force residuals against
        ``motion_tol M |g|``, moments against ``motion_tol M |g| L``, L the
        largest distance of a foot from the body origin).

    Returns
    -------
    Distribution

    Raises
    ------
    MotionConditionError
        At most two stance legs and a motion condition violated beyond tolerance
        (the message names the legs, the condition and its value with units).
    SingularLegError, NoSupportBasisError, StanceError
        A singular stance leg; collinear feet of three or more, or coincident
        feet of two; a bad stance.
    """
    return distributor(machine).distribute(state, stance, weights, method, basis, f_ext, m_ext, motion_tol)


def distribute_batch(machine: Machine, states, stance, weights=None, method: str = "auto",
                     backend: str = "vm", check: bool = True, motion_tol: float | None = MOTION_TOL) -> BatchDistribution:
    """The optimal distribution at many states in one call (see :meth:`Distributor.distribute_batch`).

    ``check=True`` (the default, vectorised and cheap) raises for the first state
    with a singular stance leg, collinear stance feet or (paper) no usable
    three-support basis, and for a violated motion condition where at most two legs
    stand (:class:`MotionConditionError`); ``check=False`` skips these checks.
    """
    return distributor(machine, backend).distribute_batch(states, stance, weights, method, check, motion_tol)
