"""Cost terms of the objective besides the points' J*, each one unit (one line of the objective).

- :class:`ControlChangeSpec`: the regulariser, ``weight |S (R u_next - u_prev)|^2`` over consecutive control
  values (``S`` scales the linear accelerations by ``1/|g|`` and the angular ones by ``0.1/|g|``; ``R`` turns
  the next horizon's first control with a turning program), ``weight = cost.regularization / K``;
- :class:`BodyMotionSpec`: a calmer body, the mean squares over the horizon (left-point rule) of the body's
  angular velocity, linear and angular accelerations and heading error, each with its weight
  (``cost.angular_velocity``, ``cost.linear_acceleration``, ``cost.angular_acceleration``, ``cost.heading``).

Both are quadratic: every Hessian keeps them exactly.
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca

from ..units import Symbolic, UnitSpec
from .base import Fields

__all__ = ["ControlChangeSpec", "BodyMotionSpec"]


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
