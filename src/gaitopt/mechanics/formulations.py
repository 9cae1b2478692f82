"""The force distribution of a support state with some driving forces given, rather than optimal.

The gait optimiser may leave part of the distribution to its own variables (``solver.formulation``):

- :func:`free_expressions` ("free"): the three independent GDF of the paper's elimination (Statements 3-5,
  (6)-(11)) of a base triple of stance legs, and all three GDF of every further stance leg, are given; the
  six dependent GDF of the triple follow from (9) and (11), every reaction from (5). The further legs'
  reactions act on the triple as known forces (they enter E_01 and E_11 with a minus sign).
- :func:`full_expressions` ("full"): every stance GDF is given; the reactions follow from (5) leg by leg and
  the six body equations (1)-(2) become the residuals ``sum F - E_01`` and ``sum p x F - E_11``.

Both return ``gdf`` (3, N), ``reactions`` (3, N) and ``cost`` (the paper's J over the stance legs), like
:func:`gaitopt.mechanics.distribution.paper_expressions`; ``full_expressions`` adds ``body`` (6,), the
residuals of (1)-(2) [N; N m].
"""
from __future__ import annotations

import casadi as ca

from ..machine.model import Machine
from .distribution import paper_elimination, paper_gdf

__all__ = ["free_size", "free_expressions", "full_expressions"]


def free_size(n_stance: int, formulation: str) -> int:
    """Number of given GDF of a support state of ``n_stance`` legs: ``3 m - 6`` ("free", m >= 3), ``3 m``
    ("full") or 0 ("analytic", and "free" with fewer than three legs)."""
    m = int(n_stance)
    return {"analytic": 0, "free": 3 * m - 6 if m >= 3 else 0, "full": 3 * m}[formulation]


def _reaction(ex, j, Qj):
    """(5): the reaction of leg ``j`` at GDF ``Qj``, ``F_j = sum_i (H_ji - Q_ji) e_j^i``."""
    return ca.mtimes(ex["e_recip"][:, 3 * j:3 * j + 3], ex["H"][:, j] - Qj)


def free_expressions(machine: Machine, ex: dict, legs, triple, basis, Z, k) -> dict:
    """The distribution with the independent GDF of ``triple`` and every other stance leg's GDF given.

    Parameters
    ----------
    ex : dict
        :func:`gaitopt.mechanics.dynamics.dynamics_expressions` of the state.
    legs : sequence of int
        The stance legs (at least three), in machine order.
    triple, basis : tuple
        The base triple (its first leg is the paper's leg 1) and its three-support basis.
    Z : SX (3 m - 6,)
        ``[Q_1, Q_2, Q_3]`` of (12)'s unknowns, then three GDF per stance leg outside the triple.
    k : SX (3, N)
        Weights of J.
    """
    rest = [j for j in legs if j not in triple]
    given = []
    for r_i, j in enumerate(rest):
        Qj = Z[3 + 3 * r_i:6 + 3 * r_i]
        given.append((j, Qj, _reaction(ex, j, Qj)))
    ex_b = dict(ex)
    for j, _, Fj in given:  # the other stance legs' reactions act on the base triple as known forces
        ex_b["E01"] = ex_b["E01"] - Fj
        ex_b["E11"] = ex_b["E11"] - ca.cross(ex["foot"][:, j], Fj)
    out = paper_gdf(machine, ex_b, paper_elimination(machine, ex_b, triple, basis), Z[0:3], k)
    gdf_cols = [out["gdf"][:, j] for j in range(machine.n_legs)]
    F_cols = [out["reactions"][:, j] for j in range(machine.n_legs)]
    cost = out["cost"]
    for j, Qj, Fj in given:
        gdf_cols[j], F_cols[j] = Qj, Fj
        cost += ca.dot(k[:, j], Qj * Qj)
    return {"gdf": ca.horzcat(*gdf_cols), "reactions": ca.horzcat(*F_cols), "cost": cost}


def full_expressions(machine: Machine, ex: dict, legs, Z, k) -> dict:
    """The distribution with every stance GDF given (``Z``: three per stance leg, in machine order), and the
    residuals ``body`` = [sum F - E_01, sum p x F - E_11] of the body equations (1)-(2)."""
    gdf_cols = [ex["H"][:, j] for j in range(machine.n_legs)]
    F_cols = [ca.SX.zeros(3) for _ in range(machine.n_legs)]
    cost = 0
    for r_i, j in enumerate(legs):
        Qj = Z[3 * r_i:3 * r_i + 3]
        gdf_cols[j] = Qj
        F_cols[j] = _reaction(ex, j, Qj)
        cost += ca.dot(k[:, j], Qj * Qj)
    Fsum = sum(F_cols, ca.SX.zeros(3))
    Msum = sum((ca.cross(ex["foot"][:, j], F_cols[j]) for j in legs), ca.SX.zeros(3))
    return {"gdf": ca.horzcat(*gdf_cols), "reactions": ca.horzcat(*F_cols), "cost": cost,
            "body": ca.vertcat(Fsum - ex["E01"], Msum - ex["E11"])}
