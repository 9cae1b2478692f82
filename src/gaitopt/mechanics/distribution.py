"""Optimal distribution of the driving forces among the support legs (Statements 3-6).

Two builders, both returning named ``casadi.Function`` objects:

- :func:`kkt_function`, the general method for any stance set of three or more
  legs, given as a 0/1 mask input: minimise the paper's criterion
  ``J = sum_stance sum_i k_ji Q_ji^2`` subject to the six body equations (1)-(2),
  in closed form through its KKT system. With unknowns the stance reactions
  ``F_j`` and ``Q_j = H_j - E_j^T F_j`` (3), the stationarity conditions give
  ``F_j = E_j^{-T} H_j - P_j^{-1} G_j^T lambda``, ``P_j^{-1} = E_j^{-T} K_j^{-1} E_j^{-1}``,
  ``G_j = [I; [O_tj]x]``, and the 6x6 Schur system
  ``(sum_j G_j P_j^{-1} G_j^T) lambda = sum_j G_j E_j^{-T} H_j - [E_01; E_11]``.
  Swing legs (mask 0) get ``F_j = 0`` and ``Q_j = H_j``.
- :func:`paper_function`, the paper's method for a three-support state with a
  given three-support basis: the dependent GDF (9)-(10), the first leg's GDF
  (11) and the optimal independent GDF from the 3x3 linear system (12).

For three stance legs both give the same optimum (tested to 1e-9).
"""
from __future__ import annotations

from itertools import combinations

import casadi as ca
import numpy as np

from .dynamics import dynamics_expressions, state_symbols
from ..machine.model import Machine

#: The 20 candidate three-support bases: indices into the six vectors
#: ``[r12 x e_2^1, r12 x e_2^2, r12 x e_2^3, r13 x e_3^1, r13 x e_3^2, r13 x e_3^3]``.
BASIS_CHOICES = tuple(combinations(range(6), 3))


def _skew(v):
    return ca.vertcat(ca.horzcat(0, -v[2], v[1]), ca.horzcat(v[2], 0, -v[0]), ca.horzcat(-v[1], v[0], 0))


def kkt_expressions(machine: Machine, ex: dict, stance, k) -> dict:
    """Symbolic KKT optimum for dynamics expressions ``ex``, stance mask (N,) and weights k (3, N)."""
    n = machine.n_legs
    A = ca.SX.zeros(6, 6)
    rhs = -ca.vertcat(ex["E01"], ex["E11"])
    F0, PinvG = [], []
    for j in range(n):
        Rj = ex["e_recip"][:, 3 * j:3 * j + 3]  # columns e_j^i: E_j^{-T}
        Hj = ex["H"][:, j]
        Gj = ca.vertcat(ca.SX.eye(3), _skew(ex["foot"][:, j]))
        Pinv = ca.mtimes([Rj, ca.diag(1.0 / k[:, j]), Rj.T])
        f0 = ca.mtimes(Rj, Hj)
        PG = ca.mtimes(Pinv, Gj.T)
        A += stance[j] * ca.mtimes(Gj, PG)
        rhs += stance[j] * ca.mtimes(Gj, f0)
        F0.append(f0)
        PinvG.append(PG)
    lam = ca.solve(A, rhs)
    F_cols, Q_cols, cost = [], [], 0
    for j in range(n):
        Fj = stance[j] * (F0[j] - ca.mtimes(PinvG[j], lam))
        Ej = ex["e"][:, 3 * j:3 * j + 3]
        Qj = ex["H"][:, j] - ca.mtimes(Ej.T, Fj)
        cost += stance[j] * ca.dot(k[:, j], Qj * Qj)
        F_cols.append(Fj)
        Q_cols.append(Qj)
    return {"gdf": ca.horzcat(*Q_cols), "reactions": ca.horzcat(*F_cols), "cost": cost}


def kkt_function(machine: Machine) -> ca.Function:
    """Named ``casadi.Function`` "distribution_kkt".

    Inputs: ``x`` (24 + 9N) state vector, ``stance`` (N) 0/1 mask, ``k`` (3, N)
    weights, ``f_ext`` and ``m_ext`` (3) external force and moment on the body.
    Outputs: ``gdf`` (3, N) [N or N m], ``reactions`` (3, N) world-frame ground
    forces [N], ``cost`` J (scalar), ``d_norm`` (1, N) normalised leg-basis determinants and
    ``foot`` (3, N) positions, for the caller's singularity checks.
    """
    x, f, m = state_symbols(machine)
    stance = ca.SX.sym("stance", machine.n_legs)
    k = ca.SX.sym("k", 3, machine.n_legs)
    ex = dynamics_expressions(machine, x, f, m)
    out = kkt_expressions(machine, ex, stance, k)
    return ca.Function("distribution_kkt", [x, stance, k, f, m],
                       [out["gdf"], out["reactions"], out["cost"], ex["d_norm"], ex["foot"]],
                       ["x", "stance", "k", "f_ext", "m_ext"], ["gdf", "reactions", "cost", "d_norm", "foot"])


def support_vectors(ex: dict, triple) -> tuple:
    """The six vectors ``r_1j x e_j^k`` of legs 2 and 3 of ``triple`` and their factors ``e_j^k``."""
    j1, j2, j3 = triple
    foot = ex["foot"]
    vecs, factors = [], []
    for j in (j2, j3):
        r = foot[:, j] - foot[:, j1]
        for kk in range(3):
            ek = ex["e_recip"][:, 3 * j + kk]
            vecs.append(ca.cross(r, ek))
            factors.append(ek)
    return vecs, factors


def basis_quality_function(machine: Machine, triple) -> ca.Function:
    """``(x) -> quality (20,)``: normalised |s| = |s1 . s2 x s3| / (|s1||s2||s3|) of each of the 20 bases."""
    x, f, m = state_symbols(machine)
    ex = dynamics_expressions(machine, x, f, m)
    v, _ = support_vectors(ex, triple)
    qual = []
    for a, b, c in BASIS_CHOICES:
        s = ca.dot(v[a], ca.cross(v[b], v[c]))
        qual.append(ca.fabs(s) / (ca.norm_2(v[a]) * ca.norm_2(v[b]) * ca.norm_2(v[c]) + 1e-300))
    return ca.Function("basis_quality", [x], [ca.vertcat(*qual)], ["x"], ["quality"])


def paper_elimination(machine: Machine, ex: dict, triple, basis) -> dict:
    """The paper's elimination of six GDF (6)-(11) for stance legs ``triple``.

    ``triple`` holds leg indices (the first is the paper's leg 1); ``basis`` is a
    triple of indices into the six support vectors (see :data:`BASIS_CHOICES`),
    the remaining three carry the independent GDF Q_1..Q_3. Returns the pieces
    of (9)-(11): ``Hs`` (H_i of (10)), ``ec`` (e_i . c_k), ``h`` and ``e1q``
    (h_i and e_1i . q_k of (11)), and the owners of each GDF.
    """
    j1, j2, j3 = triple
    H, e, er, foot = ex["H"], ex["e"], ex["e_recip"], ex["foot"]
    E01, E11 = ex["E01"], ex["E11"]
    vecs, factors = support_vectors(ex, triple)
    owner = [(j2, 0), (j2, 1), (j2, 2), (j3, 0), (j3, 1), (j3, 2)]  # (leg, joint) of each vector
    free = [m for m in range(6) if m not in basis]
    s_vec = [vecs[m] for m in basis]
    s_o = [factors[m] for m in basis]
    c_vec = [vecs[m] for m in free]
    c_o = [factors[m] for m in free]
    s = ca.dot(s_vec[0], ca.cross(s_vec[1], s_vec[2]))
    e_r = [ca.cross(s_vec[1], s_vec[2]) / s, ca.cross(s_vec[2], s_vec[0]) / s, ca.cross(s_vec[0], s_vec[1]) / s]
    # (10): H_i = e_i . [r_01 x E_01 + sum_k (H_2k r12 x e_2^k + H_3k r13 x e_3^k) - E_11]
    B = ca.cross(foot[:, j1], E01) - E11
    for mm, (j, i) in enumerate(owner):
        B += H[i, j] * vecs[mm]
    Hs = [ca.dot(e_r[i], B) for i in range(3)]
    # (11): h_i = H_1i - e_1i . (E_01 - sum_j sum_k H_jk e_j^k + sum_j H_j s_oj),
    #       q_k = c_ok - sum_j (e_j . c_k) s_oj
    sumHe = ca.SX.zeros(3)
    for j in (j2, j3):
        for i in range(3):
            sumHe += H[i, j] * er[:, 3 * j + i]
    inner = E01 - sumHe + sum((Hs[i] * s_o[i] for i in range(3)), ca.SX.zeros(3))
    e1 = [e[:, 3 * j1 + i] for i in range(3)]
    h = [H[i, j1] - ca.dot(e1[i], inner) for i in range(3)]
    qv = [c_o[kk] - sum((ca.dot(e_r[i], c_vec[kk]) * s_o[i] for i in range(3)), ca.SX.zeros(3)) for kk in range(3)]
    e1q = [[ca.dot(e1[i], qv[jj]) for jj in range(3)] for i in range(3)]
    ec = [[ca.dot(e_r[i], c_vec[jj]) for jj in range(3)] for i in range(3)]
    return {"triple": tuple(triple), "basis": tuple(basis), "free": tuple(free), "owner": owner,
            "Hs": Hs, "h": h, "ec": ec, "e1q": e1q, "s": s}


def paper_gdf(machine: Machine, ex: dict, elim: dict, Qc, k) -> dict:
    """All GDF, reactions (5) and J from the independent GDF ``Qc`` (3,) by (9) and (11)."""
    j1 = elim["triple"][0]
    H, er = ex["H"], ex["e_recip"]
    ec, e1q, owner = elim["ec"], elim["e1q"], elim["owner"]
    Qs = [elim["Hs"][i] - sum(ec[i][kk] * Qc[kk] for kk in range(3)) for i in range(3)]  # (9)
    Q1 = [elim["h"][i] - sum(e1q[i][kk] * Qc[kk] for kk in range(3)) for i in range(3)]  # (11)
    Q = {(j1, i): Q1[i] for i in range(3)}
    for idx, m in enumerate(elim["basis"]):
        Q[owner[m]] = Qs[idx]
    for idx, m in enumerate(elim["free"]):
        Q[owner[m]] = Qc[idx]
    gdf_cols, F_cols, cost = [], [], 0
    for j in range(machine.n_legs):
        if j in elim["triple"]:
            Qj = ca.vertcat(*[Q[(j, i)] for i in range(3)])
            Fj = ca.mtimes(er[:, 3 * j:3 * j + 3], H[:, j] - Qj)  # (5)
            cost += ca.dot(k[:, j], Qj * Qj)
        else:
            Qj, Fj = H[:, j], ca.SX.zeros(3)
        gdf_cols.append(Qj)
        F_cols.append(Fj)
    return {"gdf": ca.horzcat(*gdf_cols), "reactions": ca.horzcat(*F_cols), "cost": cost}


def paper_optimum(elim: dict, k):
    """The optimal independent GDF: the 3x3 linear system (12), ``sum_k a_jk Q_k = a_j``."""
    owner, basis, free = elim["owner"], elim["basis"], elim["free"]
    j1 = elim["triple"][0]
    k1 = [k[i, j1] for i in range(3)]
    ks = [k[owner[m][1], owner[m][0]] for m in basis]
    kc = [k[owner[m][1], owner[m][0]] for m in free]
    ec, e1q, Hs, h = elim["ec"], elim["e1q"], elim["Hs"], elim["h"]
    a_mat = ca.SX.zeros(3, 3)
    a_vec = ca.SX.zeros(3)
    for jj in range(3):
        a_vec[jj] = sum(ks[i] * Hs[i] * ec[i][jj] + k1[i] * h[i] * e1q[i][jj] for i in range(3))
        for kk in range(3):
            a_mat[jj, kk] = (kc[jj] if jj == kk else 0) + sum(
                k1[i] * e1q[i][jj] * e1q[i][kk] + ks[i] * ec[i][jj] * ec[i][kk] for i in range(3))
    R = ca.chol(a_mat)  # (12) is symmetric positive definite: Cholesky, not ca.solve's 3x3 minor expansion
    return ca.solve(R, ca.solve(R.T, a_vec))


def paper_expressions(machine: Machine, ex: dict, triple, basis, k) -> dict:
    """The paper's optimum (6)-(12) for stance legs ``triple`` and a three-support ``basis``."""
    elim = paper_elimination(machine, ex, triple, basis)
    Qc = paper_optimum(elim, k)
    out = paper_gdf(machine, ex, elim, Qc, k)
    out.update(independent=Qc, s=elim["s"])
    return out


def paper_function(machine: Machine, triple, basis) -> ca.Function:
    """Named ``casadi.Function`` "distribution_paper" for stance legs ``triple`` and a three-support basis.

    Inputs ``x``, ``k`` (3, N), ``f_ext``, ``m_ext``; outputs ``gdf`` (3, N),
    ``reactions`` (3, N), ``cost``, ``independent`` (3,) the optimal independent
    GDF Q_1..Q_3 of (12), ``s`` the basis determinant, ``d_norm`` (1, N), ``foot`` (3, N).
    """
    triple = tuple(int(t) for t in triple)
    basis = tuple(int(b) for b in basis)
    x, f, m = state_symbols(machine)
    k = ca.SX.sym("k", 3, machine.n_legs)
    ex = dynamics_expressions(machine, x, f, m)
    out = paper_expressions(machine, ex, triple, basis, k)
    return ca.Function("distribution_paper", [x, k, f, m],
                       [out["gdf"], out["reactions"], out["cost"], out["independent"], out["s"], ex["d_norm"], ex["foot"]],
                       ["x", "k", "f_ext", "m_ext"],
                       ["gdf", "reactions", "cost", "independent", "s", "d_norm", "foot"])


def best_basis(quality) -> tuple:
    """The best-conditioned basis from :func:`basis_quality_function`'s output and its quality."""
    q = np.asarray(quality, dtype=float).reshape(-1)
    i = int(np.argmax(q))
    return BASIS_CHOICES[i], float(q[i])
