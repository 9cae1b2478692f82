"""Cost terms of the objective besides the points' J*, each one unit (one line of the objective).

- :class:`ControlChangeSpec`: the regulariser, ``weight |S (R u_next - u_prev)|^2`` over consecutive control
  values (``S`` scales the linear accelerations by ``1/|g|`` and the angular ones by ``0.1/|g|``; ``R`` turns
  the next horizon's first control with a turning program), ``weight = cost.regularization / K``;
- :class:`BodyMotionSpec`: a calmer body, the mean squares over the horizon (left-point rule) of the body's
  angular velocity, linear and angular accelerations and heading error, each with its weight
  (``cost.angular_velocity``, ``cost.linear_acceleration``, ``cost.angular_acceleration``, ``cost.heading``);
- :class:`ForceRateSpec`: a smoother loading of the feet, ``cost.force_rate`` times the mean square of the
  stance feet's reaction rates over ``M |g|``, by differences between two consecutive nodes of one stance set:
  ``weight |F_b - F_a|^2`` with ``weight = cost.force_rate / (M^2 |g|^2 h T)``.

Each term is one unit and one block builder (``term(ctx) -> [Block]``, listed in :data:`COST_TERMS`, which the
assembler runs); a new term is one more of each. The first two are quadratic in the NLP's variables: every Hessian keeps them exactly. The force rate is a sum of
squares of the reactions, which the two points' distributions give: its Gauss-Newton residual is
``sqrt(weight) (F_b - F_a)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ..units import Symbolic, UnitSpec
from .base import Block, Context, Fields
from .point import PointSpec
from .shooting import identity9

__all__ = ["ControlChangeSpec", "BodyMotionSpec", "ForceRateSpec", "COST_TERMS", "regulariser", "body_motion",
           "force_rate"]


class _Cost(UnitSpec):
    def sizes(self) -> tuple:
        return self.var_fields().size, self.param_fields().size, 0

    def rows(self) -> dict:
        from ..rows import templates

        return templates("continuity", 0)

    def identity(self) -> str:
        return repr(self)


@dataclass(frozen=True)
class ControlChangeSpec(_Cost):
    """``weight sumsqr(scale * (R6 next - prev))`` of two 6-vectors of accelerations."""

    family = "control change"

    def var_fields(self) -> Fields:
        return Fields((("prev", 6), ("next", 6)))

    def param_fields(self) -> Fields:
        return Fields((("weight", 1), ("R", 9), ("scale", 6)))

    def build(self) -> Symbolic:
        w, V = self.var_fields().symbols("w")
        p, P = self.param_fields().symbols("p")
        R, u = ca.reshape(P["R"], 3, 3), V["next"]
        d = ca.vertcat(ca.mtimes(R, u[0:3]), ca.mtimes(R, u[3:6])) - V["prev"]
        return Symbolic(w=w, p=p, g=ca.SX(0, 1), f=P["weight"] * ca.sumsqr(P["scale"] * d))


@dataclass(frozen=True)
class BodyMotionSpec(_Cost):
    """``(w_om |omega|^2 + w_acc |W|^2 + w_eps |eps|^2 + w_yaw (yaw - yaw_nom)^2) h / T`` on one interval
    (``h = h0 lambda_p`` with free phase durations)."""

    n_lambda: int = 0
    family = "body motion"

    def var_fields(self) -> Fields:
        return Fields((("omega", 3), ("acc", 3), ("eps", 3), ("yaw", 1), ("lam", self.n_lambda)))

    def param_fields(self) -> Fields:
        return Fields((("weights", 4), ("h", 1), ("T", 1), ("yaw_nom", 1), ("phase", self.n_lambda)))

    def build(self) -> Symbolic:
        w, V = self.var_fields().symbols("w")
        p, P = self.param_fields().symbols("p")
        h = P["h"] * (ca.dot(P["phase"], V["lam"]) if self.n_lambda else 1.0)
        k = P["weights"]
        f = (k[0] * ca.sumsqr(V["omega"]) + k[1] * ca.sumsqr(V["acc"]) + k[2] * ca.sumsqr(V["eps"])
             + k[3] * (V["yaw"] - P["yaw_nom"]) ** 2) * h / P["T"]
        return Symbolic(w=w, p=p, g=ca.SX(0, 1), f=f)


@dataclass(frozen=True)
class ForceRateSpec(_Cost):
    """``weight sumsqr(F_b - F_a)`` over the stance feet of two nodes ``a``, ``b`` of one stance set (``point``:
    the unit of those nodes)."""

    point: PointSpec
    family = "force rate"

    def var_fields(self) -> Fields:
        n = self.point.var_fields().size
        return Fields((("a", n), ("b", n)))

    def param_fields(self) -> Fields:
        n = self.point.param_fields().size
        return Fields((("pa", n), ("pb", n), ("weight", 1)))

    def identity(self) -> str:
        return repr(("force rate", self.point.identity()))

    def __hash__(self):
        return hash(self.identity())

    def describe(self) -> str:
        return f"force rate of {self.point.describe()}"

    def build(self) -> Symbolic:
        w, V = self.var_fields().symbols("w")
        p, P = self.param_fields().symbols("p")
        Fa = self.point.expressions(V["a"], P["pa"])["F"]
        Fb = self.point.expressions(V["b"], P["pb"])["F"]
        mask = ca.DM(np.tile(np.array(self.point.stance, dtype=float), (3, 1)))
        r = ca.sqrt(P["weight"]) * ca.vec(mask * (Fb - Fa))
        return Symbolic(w=w, p=p, g=ca.SX(0, 1), f_res=ca.sumsqr(r), r=r)


# -- the terms' blocks ----------------------------------------------------------------------------------------------
def regulariser(ctx: Context) -> list:
    """The change of the accelerations between consecutive control values (``cost.regularization / K``)."""
    grid, settings, U = ctx.grid, ctx.settings, ctx.layout.groups["U"]
    K = grid.n_intervals
    g = float(np.linalg.norm(ctx.machine.gravity))
    R = identity9() if grid.period_yaw == 0.0 else np.asarray(grid.rotation, float).reshape(-1, order="F")
    pairs, turned = [], []  # (prev, next) index pairs of 6 accelerations; whether next is turned
    if settings.body_acceleration == "linear":  # the change within the intervals and the jumps at the switches
        pairs += [(U[k, 0:6], U[k, 6:12]) for k in range(K)]
        pairs += [(U[k, 6:12], U[k + 1, 0:6]) for k in range(K - 1)]
        turned += [False] * (2 * K - 1)
        if grid.periodic:
            pairs.append((U[K - 1, 6:12], U[0, 0:6]))
            turned.append(True)
    else:
        pairs += [(U[k], U[k + 1]) for k in range(K - 1)]
        turned += [False] * (K - 1)
        if grid.periodic:
            pairs.append((U[K - 1], U[0]))
            turned.append(True)
    if not pairs:
        return []
    spec = ControlChangeSpec()
    m = len(pairs)
    V = np.stack([np.concatenate(pq) for pq in pairs])
    P = spec.param_fields().pack(m, weight=settings.regularization / K,
                                 R=np.stack([R if t else identity9() for t in turned]),
                                 scale=np.array([1 / g] * 3 + [0.1 / g] * 3))
    return [Block.of("regulariser", spec, V, P, np.zeros((m, 0)), np.zeros((m, 0)), np.zeros(m), np.zeros(m))]


def body_motion(ctx: Context) -> list:
    """The body-motion terms on every interval (their weights are parameters: 0 weighs nothing)."""
    grid, X, U = ctx.grid, ctx.layout.groups["X"], ctx.layout.groups["U"]
    K = grid.n_intervals
    spec = BodyMotionSpec(ctx.n_lambda)
    V = spec.var_fields().index(K, omega=X[:K, 9:12], acc=U[:, 0:3], eps=U[:, 3:6], yaw=X[:K, 5],
                                lam=np.tile(ctx.lam(), (K, 1)))
    yaw_nom = grid.body_rpy[:-1, 2] if grid.period_yaw != 0.0 else np.zeros(K)
    P = spec.param_fields().pack(K, weights=np.asarray(ctx.settings.body_weights, float), h=np.diff(grid.times),
                                 T=float(grid.times[-1] - grid.times[0]), yaw_nom=yaw_nom, phase=ctx.phases())
    return [Block.of("body motion", spec, V, P, np.zeros((K, 0)), np.zeros((K, 0)), np.arange(K), grid.times[:-1])]


def force_rate(ctx: Context) -> list:
    """The reaction rates between consecutive nodes of one stance set (``cost.force_rate`` > 0): one block per
    stance set (with the wrap from the last node to the first for a straight periodic program)."""
    settings, grid, machine = ctx.settings, ctx.grid, ctx.machine
    if not settings.force_rate > 0:
        return []
    K = grid.n_intervals
    h = np.diff(grid.times)
    T = float(grid.times[-1] - grid.times[0])
    Mg = machine.total_mass * float(np.linalg.norm(machine.gravity))
    wrap = grid.periodic and grid.period_yaw == 0.0
    out = []
    for b in ctx.points:
        if b.spec.interior:
            continue
        row = {int(k): r for r, k in enumerate(b.points)}  # node -> instance of the block
        pairs = [(k, (k + 1) % K) for k in row if (k + 1 < K or wrap) and (k + 1) % K in row]
        if not pairs:
            continue
        spec = ForceRateSpec(b.spec)
        ia, ib = [row[a] for a, _ in pairs], [row[c] for _, c in pairs]
        V = np.concatenate([b.vars[ia], b.vars[ib]], axis=1)
        weight = np.array([settings.force_rate / (Mg * Mg * h[a] * T) for a, _ in pairs])
        m = len(pairs)
        P = spec.param_fields().pack(m, pa=b.params[ia], pb=b.params[ib], weight=weight)
        out.append(Block.of(f"force rate {b.name}", spec, V, P, np.zeros((m, 0)), np.zeros((m, 0)),
                            [a for a, _ in pairs], grid.times[[a for a, _ in pairs]]))
    return out


#: The objective's terms besides the points' J*, each a block builder ``term(ctx) -> [Block]``.
COST_TERMS = (regulariser, body_motion, force_rate)
