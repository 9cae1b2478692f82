"""One evaluation point of the NLP as a small unit (:func:`node_function`): its cost J*, its constraints and
their bounds (:func:`node_labels`), for a stance set; and the numbers of the optimal-control problem
(:class:`Settings`). :mod:`gaitopt.optimize.transcription` assembles the NLP from these units.
"""
from __future__ import annotations

from dataclasses import dataclass
from itertools import combinations

import casadi as ca
import numpy as np

from ..conventions import ca_rpy_to_matrix
from ..mechanics.distribution import kkt_expressions, paper_elimination, paper_expressions, paper_gdf
from ..mechanics.dynamics import dynamics_expressions
from ..mechanics.general import (CONDITION_LABELS, condition_scale, general_expressions, motion_condition_length,
                                 stance_class)
from ..mechanics.kinematics import forward
from ..machine.model import Machine
from .freedom import Freedom
from .integrator import state_vector as _state_vector

__all__ = ["FORMULATIONS", "BODY_ACCELERATIONS", "Settings", "point_parameters", "node_layout", "node_function", "node_labels",
           "support_triple"]

FORMULATIONS = ("analytic", "free", "full")
#: How the body's accelerations vary on a shooting interval (``solver.body_acceleration``).
BODY_ACCELERATIONS = ("constant", "linear")


@dataclass(frozen=True)
class Settings:
    """Numbers of the optimal-control problem (weights (N, 3), friction, bounds)."""

    weights: tuple
    formulation: str = "analytic"
    mu: float = 0.6
    min_normal_force: float = 1.0
    height_bounds: tuple = (-np.inf, np.inf)
    attitude_bound: float = 0.3
    regularization: float = 1e-3
    effort_limits: bool = True
    velocity_limits: bool = True
    sub_instants: int = 1
    #: Further evaluation points ``((interval, offset s), ...)``, added where a dense check found a violation.
    refine_points: tuple = ()
    #: Weights of the optional body-motion terms of the objective, each times the mean square over the horizon:
    #: angular velocity [s^2/rad^2], linear acceleration [s^4/m^2], angular acceleration [s^4/rad^2],
    #: heading (yaw from the program's) [1/rad^2].
    body_weights: tuple = (0.0, 0.0, 0.0, 0.0)
    #: Band of the motion condition of two-support phases at the points between the nodes, relative to its
    #: natural scale ``M |g| L``: exact at the nodes, within +-band between them (a constant body
    #: acceleration cannot meet it at every instant of an interval while the legs move). The conditions of
    #: one-support and flight phases are exact at the nodes only.
    condition_band: float = 0.005
    #: "constant": the body's accelerations are constant on every interval; "linear": they vary linearly on
    #: it (continuous inside a phase). With "linear" the motion conditions hold exactly at the phase ends
    #: (the left limit of the last interval of a phase) as well as at the nodes.
    body_acceleration: str = "constant"
    #: Footholds and phase durations as decision variables (:mod:`gaitopt.optimize.freedom`).
    freedom: Freedom = Freedom()

    @property
    def n_controls(self) -> int:
        """Controls per interval: 6 ("constant") or 12 ("linear")."""
        return 12 if self.body_acceleration == "linear" else 6


def point_parameters(n_legs: int) -> int:
    """Length of a point's parameter vector: ``[foot_pos (3N), foot_vel (3N), foot_acc (3N), k (3N), mu, f_min,
    ground normal (3N), body lift (1)]``."""
    return 15 * n_legs + 3


def node_layout(machine: Machine, stance, formulation):
    """Number of formulation extras of a node with stance mask ``stance``."""
    m = int(np.sum(stance))
    return {"analytic": 0, "free": 3 * m - 6 if m >= 3 else 0, "full": 3 * m}[formulation]


def node_function(machine: Machine, settings: Settings, stance, triple, basis) -> ca.Function:
    """One node: ``(X, U, q, Z, P) -> (J, g_eq, g_in, gdf, F, dq, ddq, r)``.

    P = [foot_pos (3N), foot_vel (3N), foot_acc (3N), k (3N), mu, f_min, normal (3N), lift]
    (:func:`point_parameters`): the ground normal under each foot (the friction cone's axis) and the
    terrain's lift of the nominal body (the body height is bounded relative to it). g_eq
    must be zero; g_in is bounded by :func:`node_labels`. ``r`` (3, N) is the
    weighted stance GDF ``sqrt(k) Q`` (zero for swing legs): ``J = sumsqr(r)``.

    With fewer than three stance legs (formulations "analytic" and "free") the distribution is
    :func:`gaitopt.mechanics.general.general_expressions` and ``g_eq`` ends with the stance class's
    motion conditions (two feet: the moment about their line; one foot: the moment about it; flight:
    the net force and moment), each divided by its natural scale (``M |g|`` or ``M |g| L``,
    :func:`gaitopt.mechanics.general.motion_condition_length`). The "full" formulation imposes the six body equations (1)-(2),
    which contain them.
    """
    n = machine.n_legs
    stance = np.asarray(stance, dtype=bool)
    legs = list(np.flatnonzero(stance))
    nz = node_layout(machine, stance, settings.formulation)
    X, U, q = ca.SX.sym("X", 12), ca.SX.sym("U", 6), ca.SX.sym("q", 3, n)
    Z, P = ca.SX.sym("Z", nz), ca.SX.sym("P", point_parameters(n))
    fp, fv, fa = (ca.reshape(P[i * 3 * n:(i + 1) * 3 * n], 3, n) for i in range(3))
    k = ca.reshape(P[9 * n:12 * n], 3, n)
    mu, fmin = P[12 * n], P[12 * n + 1]
    normal = ca.reshape(P[12 * n + 2:15 * n + 2], 3, n)  # the ground normal under each foot
    lift = P[15 * n + 2]  # the terrain's lift of the nominal body: the height bounds move with it
    zero = ca.SX.zeros(3, n)
    g_vec = ca.DM(machine.gravity)
    up = -g_vec / ca.norm_2(g_vec)
    nil = ca.SX.zeros(3)
    # exact inverse velocity and acceleration kinematics through the leg bases
    ex0 = dynamics_expressions(machine, _state_vector(X, U, q, zero, zero), nil, nil)
    _, _, _, lm0 = forward(machine, _state_vector(X, U, q, zero, zero))
    dq = ca.horzcat(*[ca.mtimes(ex0["e_recip"][:, 3 * j:3 * j + 3].T, fv[:, j] - lm0[j].foot[1]) for j in range(n)])
    _, _, _, lm1 = forward(machine, _state_vector(X, U, q, dq, zero))
    ddq = ca.horzcat(*[ca.mtimes(ex0["e_recip"][:, 3 * j:3 * j + 3].T, fa[:, j] - lm1[j].foot[2]) for j in range(n)])
    x = _state_vector(X, U, q, dq, ddq)
    ex = dynamics_expressions(machine, x, nil, nil)
    g_eq = [ca.vec(ex["foot"] - fp)]
    Mg = machine.total_mass * float(np.linalg.norm(machine.gravity))
    cls = stance_class(len(legs))
    if cls != "multi" and settings.formulation != "full":
        out = general_expressions(machine, ex, ca.DM(stance.astype(float)), k, cls)
        scale = ca.DM(condition_scale(machine, cls, motion_condition_length(machine)))
        g_eq.append(out["conditions"] / scale)
    elif settings.formulation == "analytic":
        out = paper_expressions(machine, ex, triple, basis, k) if len(legs) == 3 else \
            kkt_expressions(machine, ex, ca.DM(stance.astype(float)), k)
    elif settings.formulation == "free":
        rest = [j for j in legs if j not in triple]
        F_rest = []
        for r_i, j in enumerate(rest):
            Qj = Z[3 + 3 * r_i:6 + 3 * r_i]
            F_rest.append((j, Qj, ca.mtimes(ex["e_recip"][:, 3 * j:3 * j + 3], ex["H"][:, j] - Qj)))
        ex_b = dict(ex)
        for j, _, Fj in F_rest:  # the other stance legs' reactions act on the base triple as known forces
            ex_b["E01"] = ex_b["E01"] - Fj
            ex_b["E11"] = ex_b["E11"] - ca.cross(ex["foot"][:, j], Fj)
        elim = paper_elimination(machine, ex_b, triple, basis)
        out = paper_gdf(machine, ex_b, elim, Z[0:3], k)
        gdf_cols = [out["gdf"][:, j] for j in range(n)]
        F_cols = [out["reactions"][:, j] for j in range(n)]
        cost = out["cost"]
        for j, Qj, Fj in F_rest:
            gdf_cols[j], F_cols[j] = Qj, Fj
            cost += ca.dot(k[:, j], Qj * Qj)
        out = {"gdf": ca.horzcat(*gdf_cols), "reactions": ca.horzcat(*F_cols), "cost": cost}
    else:  # full
        gdf_cols = [ex["H"][:, j] for j in range(n)]
        F_cols = [ca.SX.zeros(3) for _ in range(n)]
        cost = 0
        for r_i, j in enumerate(legs):
            Qj = Z[3 * r_i:3 * r_i + 3]
            gdf_cols[j] = Qj
            F_cols[j] = ca.mtimes(ex["e_recip"][:, 3 * j:3 * j + 3], ex["H"][:, j] - Qj)  # (5)
            cost += ca.dot(k[:, j], Qj * Qj)
        Fsum = sum(F_cols, ca.SX.zeros(3))
        Msum = sum((ca.cross(ex["foot"][:, j], F_cols[j]) for j in legs), ca.SX.zeros(3))
        g_eq.append((Fsum - ex["E01"]) / Mg)
        g_eq.append((Msum - ex["E11"]) / Mg)
        out = {"gdf": ca.horzcat(*gdf_cols), "reactions": ca.horzcat(*F_cols), "cost": cost}
    g_in = []
    for j in legs:  # friction cone and minimum normal force about the ground's normal under the foot
        F = out["reactions"][:, j]
        Fn = ca.dot(F, normal[:, j])
        Ft2 = ca.sumsqr(F - Fn * normal[:, j])
        g_in += [(Fn - fmin) / Mg, (mu * mu * Fn * Fn - Ft2) / (Mg * Mg)]
    eff = machine.limits("effort")
    vel = machine.limits("velocity")
    for j in range(n):
        for i in range(3):
            if settings.effort_limits and np.isfinite(eff[j, i]):
                g_in.append(out["gdf"][i, j] / eff[j, i])
            if settings.velocity_limits and np.isfinite(vel[j, i]):
                g_in.append(dq[i, j] / vel[j, i])
    g_in.append(ca.dot(X[0:3], up) - lift)
    # tilt of the body from its nominal (level) attitude, whatever the vertical: cos(tilt) = up . R up
    g_in.append(ca.dot(up, ca.mtimes(ca_rpy_to_matrix(X[3:6]), up)))
    # the weighted stance GDF: J* = sumsqr(r) (the residual of the Gauss-Newton Hessian)
    mask = ca.DM(np.tile(stance.astype(float), (3, 1)))
    r = mask * ca.sqrt(k) * out["gdf"]
    return ca.Function("node", [X, U, ca.vec(q), Z, P],
                       [out["cost"], ca.vertcat(*g_eq), ca.vertcat(*g_in), out["gdf"], out["reactions"], dq, ddq, r],
                       ["X", "U", "q", "Z", "P"], ["J", "g_eq", "g_in", "gdf", "F", "dq", "ddq", "r"],
                       {"cse": True})  # the repeated kinematic passes share their subexpressions


def node_labels(machine: Machine, settings: Settings, stance) -> tuple:
    """Labels and bounds of a node's (g_eq, g_in): lists of (label, lower, upper)."""
    n = machine.n_legs
    legs = list(np.flatnonzero(stance))
    eq = [(f"foot position of leg {machine.leg_names[j]} ({'xyz'[c]})", 0.0, 0.0) for j in range(n) for c in range(3)]
    cls = stance_class(len(legs))
    if cls != "multi" and settings.formulation != "full":
        names = ", ".join(machine.leg_names[j] for j in legs)
        what = {"pair": f"two-support on {names}", "single": f"one-support on {names}", "flight": "flight"}[cls]
        eq += [(f"motion condition ({what}): {lab}", 0.0, 0.0) for lab in CONDITION_LABELS[cls]]
    if settings.formulation == "full":
        eq += [(f"body force equation (1) ({'xyz'[c]})", 0.0, 0.0) for c in range(3)]
        eq += [(f"body moment equation (2) ({'xyz'[c]})", 0.0, 0.0) for c in range(3)]
    ineq = []
    for j in legs:
        name = machine.leg_names[j]
        ineq += [(f"minimum normal force of leg {name}", 0.0, np.inf), (f"friction cone of leg {name}", 0.0, np.inf)]
    eff, vel = machine.limits("effort"), machine.limits("velocity")
    for j, leg in enumerate(machine.legs):
        for i, joint in enumerate(leg.joints):
            if settings.effort_limits and np.isfinite(eff[j, i]):
                ineq.append((f"effort limit of joint {joint.name}", -1.0, 1.0))
            if settings.velocity_limits and np.isfinite(vel[j, i]):
                ineq.append((f"velocity limit of joint {joint.name}", -1.0, 1.0))
    lo, hi = settings.height_bounds
    ineq.append(("body height", float(lo), float(hi)))
    ineq.append(("body tilt (attitude bound)", float(np.cos(min(settings.attitude_bound, np.pi))), 1.0))
    return eq, ineq


def support_triple(machine: Machine, stance, feet) -> tuple | None:
    """The stance triple with the largest support triangle (feet (N, 3)), in machine order; None with
    fewer than three stance legs."""
    legs = list(np.flatnonzero(stance))
    if len(legs) < 3:
        return None
    best, area = None, -1.0
    for t in combinations(legs, 3):
        a = np.linalg.norm(np.cross(feet[t[1]] - feet[t[0]], feet[t[2]] - feet[t[0]]))
        if a > area + 1e-12:
            best, area = t, a
    return tuple(int(i) for i in best)
