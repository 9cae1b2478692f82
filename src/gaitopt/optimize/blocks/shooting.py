"""The blocks of the body's motion between the nodes: continuity, periodicity and the ends of the horizon.

- :class:`ContinuitySpec`: ``X_k+1 = phi(X_k, U_k, h_k)``, the interval's integration (exact for the position,
  velocity and angular velocity under a constant or linear acceleration, RK4 for the roll-pitch-yaw angles,
  :mod:`gaitopt.mechanics.interval`), 12 rows per interval;
- :class:`PeriodicitySpec`: ``X_K`` the periodic image of ``X_0``: shifted by the stride, turned about the
  vertical by a turning program's turn (a rotation R and a yaw increment), 12 rows;
- :class:`JoinSpec`: with linear accelerations, the accelerations continuous at the nodes inside a phase (the
  next horizon's first turned by R), 6 rows per join;
- :class:`RestSpec`: an end of the horizon at rest (zero twist and accelerations), 12 rows;
- :class:`CycleTimeSpec`: free phase durations keep the cycle time, 1 row.

Every one is an exact equality (bounds 0).
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING

import casadi as ca
import numpy as np

from ...mechanics.interval import integrator_function, linear_integrator_function
from ..rows import STATE_COMPONENTS, templates
from ..units import Symbolic, UnitSpec
from .base import Fields

if TYPE_CHECKING:  # annotations only
    from ...machine.model import Machine

__all__ = ["ContinuitySpec", "ProjectedContinuitySpec", "stage_feet", "PeriodicitySpec", "JoinSpec", "RestSpec", "CycleTimeSpec", "ACCELERATION_COMPONENTS"]

#: The components of the body's accelerations [W, eps].
ACCELERATION_COMPONENTS = ("ax", "ay", "az", "alphax", "alphay", "alphaz")


class _Spec(UnitSpec):
    def sizes(self) -> tuple:
        return self.var_fields().size, self.param_fields().size, len(self.rows()["kind"])

    def identity(self) -> str:
        return repr(self)


@dataclass(frozen=True)
class ContinuitySpec(_Spec):
    """``phi(X_k, U_k, h) - X_k+1`` (12 rows); ``h = h0 lambda_p`` with free phase durations."""

    linear: bool
    n_lambda: int = 0
    family = "continuity"

    def var_fields(self) -> Fields:
        return Fields((("X", 12), ("U", 12 if self.linear else 6), ("Xn", 12), ("lam", self.n_lambda)))

    def param_fields(self) -> Fields:
        return Fields((("h", 1), ("phase", self.n_lambda)))

    def rows(self) -> dict:
        return templates("continuity", 12, axis=list(STATE_COMPONENTS))

    def build(self) -> Symbolic:
        w, V = self.var_fields().symbols("w")
        p, P = self.param_fields().symbols("p")
        h = P["h"] * (ca.dot(P["phase"], V["lam"]) if self.n_lambda else 1.0)
        end = linear_integrator_function()(V["X"], V["U"], h, h) if self.linear else integrator_function()(V["X"], V["U"], h)
        return Symbolic(w=w, p=p, g=end - V["Xn"])


@dataclass(frozen=True)
class ProjectedContinuitySpec(_Spec):
    """``phi(X_k, U_k, q_k, q_e, h, s) - X_s`` (12 rows) on an interval of a support of fewer than three feet: the
    body's motion under the accelerations that support allows at every stage of the integration
    (:func:`gaitopt.mechanics.interval.projected_integrator_function`), the legs following the feet from the
    joints at the interval's start (``q0``: its node's) and end (``q1``: its end point's), to ``X_s`` its state at
    offset ``s``: the next node's (``s = h``, the continuity of the shooting), or a point's between the nodes
    (whose state is then a variable of its own, so that its unit needs no integration)."""

    machine: Machine
    stance: tuple
    linear: bool
    family = "projected continuity"

    def var_fields(self) -> Fields:
        n = self.machine.n_legs
        return Fields((("X", 12), ("U", 12 if self.linear else 6), ("q0", 3 * n), ("q1", 3 * n), ("Xn", 12)))

    def param_fields(self) -> Fields:
        n = self.machine.n_legs
        return Fields((("h", 1), ("s", 1), ("feet", 27 * n)))

    def rows(self) -> dict:
        return templates("continuity", 12, axis=list(STATE_COMPONENTS))

    def identity(self) -> str:
        return repr(("projected continuity", self.machine, self.stance, self.linear))

    def __hash__(self):
        return hash(self.identity())

    def build(self) -> Symbolic:
        from ...mechanics.interval import projected_integrator_function

        w, V = self.var_fields().symbols("w")
        p, P = self.param_fields().symbols("p")
        FP, FV, FA = stage_feet(P["feet"], self.machine.n_legs)
        phi = projected_integrator_function(self.machine, self.stance, self.linear)
        end = phi(V["X"], V["U"], V["q0"], V["q1"], P["h"], P["s"], FP, FV, FA)
        # the projected dynamics are far from linear: even a Gauss-Newton Hessian keeps their curvature
        return Symbolic(w=w, p=p, g=end - V["Xn"], curvature=np.ones(12, bool))


def stage_feet(v, n_legs: int) -> tuple:
    """``(FP, FV, FA)`` (3N, 3) each from the 27N numbers of a stage-feet parameter: per stage (start, middle, end)
    the feet's positions, velocities, accelerations, leg after leg (:attr:`gaitopt.optimize.grid.Grid.stage_feet`
    flattened)."""
    n3 = 3 * n_legs
    cols = [[v[(st * 3 + kind) * n3:(st * 3 + kind + 1) * n3] for st in range(3)] for kind in range(3)]
    return tuple(ca.horzcat(*c) for c in cols)


@dataclass(frozen=True)
class PeriodicitySpec(_Spec):
    """``X_K - [R p_0 + shift, roll_0, pitch_0, yaw_0 + dyaw, R V_0, R omega_0]`` (12 rows)."""

    family = "periodicity"

    def var_fields(self) -> Fields:
        return Fields((("X0", 12), ("XK", 12)))

    def param_fields(self) -> Fields:
        return Fields((("shift", 3), ("R", 9), ("dyaw", 1)))

    def rows(self) -> dict:
        return templates("periodicity", 12, axis=list(STATE_COMPONENTS))

    def build(self) -> Symbolic:
        w, V = self.var_fields().symbols("w")
        p, P = self.param_fields().symbols("p")
        R, X0 = ca.reshape(P["R"], 3, 3), V["X0"]
        image = ca.vertcat(ca.mtimes(R, X0[0:3]) + P["shift"], X0[3:5], X0[5] + P["dyaw"], ca.mtimes(R, X0[6:9]),
                           ca.mtimes(R, X0[9:12]))
        return Symbolic(w=w, p=p, g=V["XK"] - image)


@dataclass(frozen=True)
class JoinSpec(_Spec):
    """``[R W_start, R eps_start] - [W_end, eps_end]`` (6 rows): the accelerations continuous at a node."""

    family = "join"

    def var_fields(self) -> Fields:
        return Fields((("start", 6), ("end", 6)))

    def param_fields(self) -> Fields:
        return Fields((("R", 9),))

    def rows(self) -> dict:
        return templates("acceleration continuity", 6, axis=list(ACCELERATION_COMPONENTS))

    def build(self) -> Symbolic:
        w, V = self.var_fields().symbols("w")
        p, P = self.param_fields().symbols("p")
        R, u = ca.reshape(P["R"], 3, 3), V["start"]
        return Symbolic(w=w, p=p, g=ca.vertcat(ca.mtimes(R, u[0:3]), ca.mtimes(R, u[3:6])) - V["end"])


@dataclass(frozen=True)
class RestSpec(_Spec):
    """An end at rest: its twist (6) and accelerations (6) zero."""

    end: str  # "initial" or "final"
    family = "rest"

    def var_fields(self) -> Fields:
        return Fields((("twist", 6), ("acc", 6)))

    def param_fields(self) -> Fields:
        return Fields(())

    def rows(self) -> dict:
        return templates("rest", 12, leg=self.end, axis=["twist"] * 6 + ["accelerations"] * 6)

    def build(self) -> Symbolic:
        w, _ = self.var_fields().symbols("w")
        return Symbolic(w=w, p=ca.SX.sym("p", 0), g=w)


@dataclass(frozen=True)
class CycleTimeSpec(_Spec):
    """``(sum_p lambda_p d_p - T) / T`` (1 row): free phase durations keep the cycle time."""

    n_lambda: int
    family = "cycle time"

    def var_fields(self) -> Fields:
        return Fields((("lam", self.n_lambda),))

    def param_fields(self) -> Fields:
        return Fields((("durations", self.n_lambda),))

    def rows(self) -> dict:
        return templates("cycle time", 1)

    def build(self) -> Symbolic:
        w, V = self.var_fields().symbols("w")
        p, P = self.param_fields().symbols("p")
        T = ca.sum1(P["durations"])
        return Symbolic(w=w, p=p, g=(ca.dot(P["durations"], V["lam"]) - T) / T)


def identity9() -> np.ndarray:
    """The identity rotation as 9 column-major numbers."""
    return np.eye(3).reshape(-1, order="F")
