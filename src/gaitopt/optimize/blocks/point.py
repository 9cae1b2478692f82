"""The evaluation point: the unit of one instant of the plan, with its cost J* and every bound of the plan.

At every evaluation point (the K shooting nodes and the points between them: interior instants, phase ends,
refinement points) the NLP evaluates, for the point's stance set,

- the body state: the node's own (a node), or the interval's integration from its node to the point's offset
  (an interior point: :mod:`gaitopt.mechanics.interval`);
- the joints' velocities and accelerations, exact from the feet's motion through the leg bases
  (:func:`gaitopt.mechanics.dynamics.joint_rates_expressions`);
- the machine's equations of motion (1)-(2), the free-leg GDF (4), the leg bases and reactions (5)
  (:func:`gaitopt.mechanics.dynamics.dynamics_expressions`);
- the distribution of the formulation: "analytic" embeds the closed form (the paper's (6)-(12) for three
  stance legs, the KKT form for more, :mod:`gaitopt.mechanics.general` for fewer, whose motion conditions
  become rows), "free" and "full" leave GDF to the NLP's variables (:mod:`gaitopt.mechanics.formulations`);

and its rows: the feet on the program, the motion conditions (fewer than three stance legs) or the body
equations ("full"), the minimum normal force and the friction cone about the ground's normal under every
stance foot, the effort and velocity limits, the body's height over the terrain and its tilt, and every leg's
distance from a singular posture (its normalised basis determinant d_j / (|e_j1||e_j2||e_j3|) of (5), signed by
the branch of its nominal posture). The point's
objective is its quadrature weight times J* (``f_res``, whose Gauss-Newton residual is the weighted stance
GDF ``sqrt(w k) Q``).
"""
from __future__ import annotations

from dataclasses import dataclass

import casadi as ca
import numpy as np

from ...conventions import ca_rpy_to_matrix
from ...machine.model import Machine
from ...mechanics.distribution import kkt_expressions, paper_expressions
from ...mechanics.dynamics import dynamics_expressions, joint_rates_expressions
from ...mechanics.formulations import free_expressions, free_size, full_expressions
from ...mechanics.general import (CONDITION_LABELS, condition_scale, general_expressions, motion_condition_length,
                                  stance_class)
from ..freedom import point_feet
from ...mechanics.interval import integrator_function, linear_control_at, linear_integrator_function, state_vector
from ..rows import KINDS, concat_templates, templates
from ..units import Symbolic, UnitSpec
from .base import Fields

__all__ = ["PointSpec", "limit_rows"]


def limit_rows(machine: Machine, effort: bool, velocity: bool) -> tuple:
    """``((leg, joint, "effort" | "velocity"), ...)``: the limit rows of a point, leg after leg, joint after joint,
    the effort row before the velocity row; only finite limits that are enforced."""
    eff, vel = machine.limits("effort"), machine.limits("velocity")
    out = []
    for j in range(machine.n_legs):
        for i in range(3):
            if effort and np.isfinite(eff[j, i]):
                out.append((j, i, "effort"))
            if velocity and np.isfinite(vel[j, i]):
                out.append((j, i, "velocity"))
    return tuple(out)


@dataclass(frozen=True)
class PointSpec(UnitSpec):
    """What shapes the unit of an evaluation point.

    Attributes
    ----------
    machine : Machine
    stance : tuple of bool (N,)
    interior : bool
        A point between the nodes (its body state integrated from the interval's node), or a node.
    formulation : str
        "analytic", "free" or "full".
    triple, basis : tuple or None
        The base triple of stance legs and its three-support basis (three stance legs, or "free").
    linear : bool
        The body's accelerations vary linearly on an interval (``solver.body_acceleration = "linear"``).
    limits : tuple
        The limit rows (:func:`limit_rows`).
    n_lambda, n_delta : int
        Free phase durations and foothold moves (:mod:`gaitopt.optimize.freedom`), 0 for a fixed program.
    """

    machine: Machine
    stance: tuple
    interior: bool
    formulation: str
    triple: tuple | None
    basis: tuple | None
    linear: bool
    limits: tuple
    n_lambda: int = 0
    n_delta: int = 0
    #: The legs of the criterion J: "stance" (the paper's) or "all" (the swing legs' GDF, their H (4), too).
    cost_legs: str = "stance"
    #: A support of fewer than three feet whose accelerations are projected onto what it allows
    #: (``solver.underactuated = "projected"``): the point's accelerations are the control's projection at its
    #: state (a point between the nodes: its state is a variable, the integration to it a block of its own,
    #: :class:`~gaitopt.optimize.blocks.shooting.ProjectedContinuitySpec`), and the motion conditions hold by
    #: construction (no rows).
    projected: bool = False

    family = "point"

    # -- layout ----------------------------------------------------------------------------------------------------
    @property
    def legs(self) -> list:
        return [j for j, s in enumerate(self.stance) if s]

    @property
    def n_z(self) -> int:
        return free_size(len(self.legs), self.formulation)

    @property
    def free(self) -> bool:
        return bool(self.n_lambda or self.n_delta)

    def var_fields(self) -> Fields:
        n = self.machine.n_legs
        nu = (12 if self.linear else 6) if self.interior else 6
        return Fields((("X", 12), ("U", nu), ("q", 3 * n), ("Z", self.n_z), ("lam", self.n_lambda),
                       ("delta", self.n_delta)))

    def param_fields(self) -> Fields:
        n, nl, nd = self.machine.n_legs, self.n_lambda, self.n_delta
        feet = ((("A0", 3 * n), ("B0", 3 * n), ("JA", 3 * n * nd), ("JB", 3 * n * nd), ("e0", n), ("D0", n),
                 ("Ce", n * nl), ("CD", n * nl), ("height", 1), ("up", 3)) if self.free else (("feet", 9 * n),))
        return Fields(feet + (("k", 3 * n), ("mu", 1), ("fmin", 1), ("normal", 3 * n), ("lift", 1), ("weight", 1), ("branch", n),
                              ("limit", len(self.limits))) + ((("h", 1), ("s", 1)) if self.interior else ())
                      + (("phase", nl),))

    def sizes(self) -> tuple:
        return self.var_fields().size, self.param_fields().size, len(self.rows()["kind"])

    def identity(self) -> str:
        return repr(("point", self.machine, self.stance, self.interior, self.formulation, self.triple, self.basis,
                     self.linear, self.limits, self.n_lambda, self.n_delta, self.cost_legs, self.projected))

    def __hash__(self):
        return hash(self.identity())

    def describe(self) -> str:
        legs = ", ".join(self.machine.leg_names[j] for j in self.legs) or "flight"
        return f"point {legs} ({'between nodes' if self.interior else 'node'})"

    # -- rows ------------------------------------------------------------------------------------------------------
    def rows(self) -> dict:
        m = self.machine
        names = m.leg_names
        parts = [templates("foot position", 3 * m.n_legs, leg=[names[j] for j in range(m.n_legs) for _ in "xyz"],
                           axis=[c for _ in range(m.n_legs) for c in "xyz"])]
        cls = stance_class(len(self.legs))
        if cls != "multi" and self.formulation != "full" and not self.projected:
            who = ", ".join(names[j] for j in self.legs)
            what = {"pair": f"two-support on {who}", "single": f"one-support on {who}", "flight": "flight"}[cls]
            labels = CONDITION_LABELS[cls]
            parts.append(templates("motion condition", len(labels), leg=what, axis=list(labels)))
        if self.formulation == "full":
            parts.append(templates("body equation", 6, axis=[f"force equation (1) ({c})" for c in "xyz"]
                                   + [f"moment equation (2) ({c})" for c in "xyz"]))
        for j in self.legs:
            parts.append(templates(["normal force", "friction"], 2, leg=names[j]))
        if self.limits:
            parts.append(templates([kind for _, _, kind in self.limits], len(self.limits),
                                   joint=[m.legs[j].joints[i].name for j, i, _ in self.limits]))
        parts.append(templates(["height", "tilt"], 2))
        parts.append(templates("leg conditioning", m.n_legs, leg=list(names)))
        return concat_templates(*parts)

    # -- expressions -----------------------------------------------------------------------------------------------
    def _feet(self, P, lam, delta):
        """The feet's positions, velocities and accelerations (3, N) each: parameters, or the free program's
        expression of the phase durations ``lam`` and foothold moves ``delta`` (:func:`~gaitopt.optimize.freedom.point_feet`)."""
        n = self.machine.n_legs
        if not self.free:
            f = P["feet"]
            return tuple(ca.reshape(f[i * 3 * n:(i + 1) * 3 * n], 3, n) for i in range(3))
        c = {"A0": P["A0"], "B0": P["B0"], "JA": ca.reshape(P["JA"], 3 * n, self.n_delta),
             "JB": ca.reshape(P["JB"], 3 * n, self.n_delta), "e0": P["e0"], "D0": P["D0"],
             "Ce": ca.reshape(P["Ce"], n, self.n_lambda), "CD": ca.reshape(P["CD"], n, self.n_lambda),
             "height": P["height"], "up": P["up"]}
        return point_feet(c, lam, delta, n)

    def _core(self, X, U, q, Z, fp, fv, fa, P) -> dict:
        """The point's expressions at body state X (12), accelerations U (6), joints q (3N)."""
        m, n = self.machine, self.machine.n_legs
        legs = self.legs
        stance = np.array(self.stance, dtype=bool)
        q = ca.reshape(q, 3, n)
        k = ca.reshape(P["k"], 3, n)
        normal = ca.reshape(P["normal"], 3, n)
        zero = ca.SX.zeros(3, n)
        g_vec = ca.DM(m.gravity)
        up = -g_vec / ca.norm_2(g_vec)
        nil = ca.SX.zeros(3)
        dq, ddq = joint_rates_expressions(m, state_vector(X, U, q, zero, zero), fv, fa)
        ex = dynamics_expressions(m, state_vector(X, U, q, dq, ddq), nil, nil)
        g = [ca.vec(ex["foot"] - fp)]
        Mg = m.total_mass * float(np.linalg.norm(m.gravity))
        cls = stance_class(len(legs))
        mask = ca.DM(stance.astype(float))
        if cls != "multi" and self.formulation != "full":
            out = general_expressions(m, ex, mask, k, cls)
            if not self.projected:  # projected accelerations meet the conditions by construction
                g.append(out["conditions"] / ca.DM(condition_scale(m, cls, motion_condition_length(m))))
        elif self.formulation == "analytic":
            out = (paper_expressions(m, ex, self.triple, self.basis, k) if len(legs) == 3
                   else kkt_expressions(m, ex, mask, k))
        elif self.formulation == "free":
            out = free_expressions(m, ex, legs, self.triple, self.basis, Z, k)
        else:
            out = full_expressions(m, ex, legs, Z, k)
            g.append(out["body"] / Mg)
        for j in legs:  # minimum normal force and friction cone about the ground's normal under the foot
            F = out["reactions"][:, j]
            Fn = ca.dot(F, normal[:, j])
            Ft2 = ca.sumsqr(F - Fn * normal[:, j])
            g += [(Fn - P["fmin"]) / Mg, (P["mu"] * P["mu"] * Fn * Fn - Ft2) / (Mg * Mg)]
        for r, (j, i, kind) in enumerate(self.limits):
            g.append((out["gdf"][i, j] if kind == "effort" else dq[i, j]) / P["limit"][r])
        g.append(ca.dot(X[0:3], up) - P["lift"])
        # tilt of the body from its nominal (level) attitude, whatever the vertical: cos(tilt) = up . R up
        g.append(ca.dot(up, ca.mtimes(ca_rpy_to_matrix(X[3:6]), up)))
        # every leg away from a singular posture, on its nominal branch: branch_j d_norm_j (branch +-1)
        g.append(ca.vec(P["branch"]) * ca.vec(ex["d_norm"]))
        cost = out["cost"]
        counted = stance.astype(float)
        if self.cost_legs == "all":  # the swing legs' GDF are their H (4), whatever the distribution
            swing = [j for j in range(n) if not stance[j]]
            cost = cost + sum((ca.dot(k[:, j], out["gdf"][:, j] * out["gdf"][:, j]) for j in swing), ca.SX(0))
            counted = np.ones(n)
        weighted = ca.DM(np.tile(counted, (3, 1))) * ca.sqrt(k) * out["gdf"]
        return {"g": ca.vertcat(*g), "cost": cost, "gdf": out["gdf"], "F": out["reactions"], "dq": dq,
                "ddq": ddq, "r": weighted, "a": U}

    def expressions(self, w, p) -> dict:
        """The point's expressions at variables ``w`` and parameters ``p`` (symbolic): ``g`` (its rows), ``cost``
        (J*), ``gdf``, ``F``, ``dq``, ``ddq`` (3, N), ``r`` (3, N) the weighted stance GDF, ``weight`` (its
        quadrature weight, scaled with free phase durations)."""
        V, P = self.var_fields().split(w), self.param_fields().split(p)
        lam = V["lam"] if self.n_lambda else None
        scale = ca.dot(P["phase"], V["lam"]) if self.n_lambda else 1.0
        X, U = V["X"], V["U"]
        if self.interior and self.projected:  # the state is the point's own; the control at its offset
            h, s = P["h"] * scale, P["s"] * scale
            U = linear_control_at(U, h, s) if self.linear else U
        elif self.interior:  # the interval's own integration from its node to the point
            h, s = P["h"] * scale, P["s"] * scale
            if self.linear:
                X, U = linear_integrator_function()(X, U, h, s), linear_control_at(U, h, s)
            else:
                X = integrator_function()(X, U, s)
        fp, fv, fa = self._feet(P, lam, V["delta"] if self.n_delta else None)
        if self.projected:  # the point's accelerations: the control's projection at its state
            from ...mechanics.projection import projected_accelerations

            zero = ca.SX.zeros(3, self.machine.n_legs)
            x = state_vector(X, ca.SX.zeros(6), ca.reshape(V["q"], 3, self.machine.n_legs), zero, zero)
            U = projected_accelerations(self.machine, x, fv, fa, self.stance, U)
        out = dict(zip(_CORE, self._core_function()(X, U, V["q"], V["Z"], fp, fv, fa, p)))
        out["weight"] = P["weight"] * scale
        # sqrt(weight) as sqrt(P weight) sqrt(scale): a point of weight 0 (constraints only) whose interval a free
        # duration scales would otherwise differentiate sqrt at 0 (0/0) in the Gauss-Newton residual's Jacobian
        out["sqrt_weight"] = ca.sqrt(P["weight"]) * ca.sqrt(scale)
        return out

    def _core_function(self) -> ca.Function:
        """``(X, U, q, Z, fp, fv, fa, p) ->`` the point's core expressions (:data:`_CORE`), one function so that
        the repeated kinematic passes share their subexpressions."""
        n = self.machine.n_legs
        ins = [ca.SX.sym("X", 12), ca.SX.sym("U", 6), ca.SX.sym("q", 3 * n), ca.SX.sym("Z", self.n_z),
               ca.SX.sym("fp", 3, n), ca.SX.sym("fv", 3, n), ca.SX.sym("fa", 3, n),
               ca.SX.sym("p", self.param_fields().size)]
        c = self._core(ins[0], ins[1], ins[2], ins[3], ins[4], ins[5], ins[6], self.param_fields().split(ins[7]))
        return ca.Function("point_core", ins, [c[k] for k in _CORE], {"cse": True})

    def build(self) -> Symbolic:
        w, _ = self.var_fields().symbols("w")
        p, _ = self.param_fields().symbols("p")
        out = self.expressions(w, p)
        weight = out["weight"]
        kinds = self.rows()["kind"]
        curvature = np.array([KINDS[k].curvature for k in kinds], dtype=bool)
        return Symbolic(w=w, p=p, g=out["g"], f_res=weight * out["cost"], r=out["sqrt_weight"] * ca.vec(out["r"]),
                        curvature=curvature,
                        outputs={"J": out["cost"], "gdf": out["gdf"], "F": out["F"], "dq": out["dq"], "ddq": out["ddq"],
                                 "a": out["a"]})


#: The point's core expressions, in the order of its core function's outputs.
_CORE = ("g", "cost", "gdf", "F", "dq", "ddq", "r", "a")
