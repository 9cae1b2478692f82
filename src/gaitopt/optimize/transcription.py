"""The one place the multiple-shooting NLP over the body trajectory is assembled.

Decision variables (K shooting intervals, nodes k = 0..K):

- body state ``X_k = [p, rpy, V, omega]`` (12) at every node: position of the
  body frame's origin, URDF roll-pitch-yaw, world linear and angular velocity;
- control on every interval: the body's linear and angular acceleration (world), with
  ``settings.body_acceleration`` "constant" ``U_k = [W, eps]`` (6), constant on the interval, or "linear"
  ``U_k = [W_0, eps_0, W_1, eps_1]`` (12), its values at the interval's start and end, linear in between
  and continuous at the nodes inside a phase (it may jump where the stance set changes);
- joint positions ``q_k`` (3N) at nodes 0..K-1, with foot equality constraints
  (stance feet on their footholds, swing feet on the program's profile); the
  joint velocities and accelerations follow exactly from the foot motion by
  the leg bases: ``dq_j = E_j^{-1} (v_foot - v_0)``, ``ddq_j = E_j^{-1} (a_foot - a_0)``;
- formulation extras: ``"free"`` adds the independent GDF (3 per three-support
  node, ``3m - 6`` with m stance legs), ``"full"`` all stance GDF (``3m``) with
  the six body equations as constraints.

Each node is a small unit (:func:`node_function`) that knows its cost J*,
its constraints and their bounds; nodes sharing a stance set share one
``casadi.Function`` evaluated through ``map``. Continuity is exact for the
position and velocity (piecewise-constant or piecewise-linear acceleration) and RK4 for the
roll-pitch-yaw kinematics ``d(rpy)/dt = T(rpy)^{-1} omega`` (:mod:`gaitopt.optimize.integrator`).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import casadi as ca
import numpy as np

from ..conventions import rpy_to_matrix
from ..mechanics.distribution import BASIS_CHOICES, basis_quality_function
from ..errors import GaitoptError
from ..machine.model import Machine
from .grid import Grid
from .freedom import free_feet, interval_scale, split
from .integrator import integrator_function, linear_control_at, linear_integrator_function
from .node import (BODY_ACCELERATIONS, FORMULATIONS, Settings, node_function, node_labels,  # noqa: F401
                   node_layout, point_parameters, support_triple)


@dataclass
class Transcription:
    """The assembled NLP and how to read it: ``nlp`` (x, p, f, g), bounds, guess, labels, evaluator."""

    machine: Machine
    settings: Settings
    grid: Grid
    nlp: dict
    lbx: np.ndarray
    ubx: np.ndarray
    lbg: np.ndarray
    ubg: np.ndarray
    x0: np.ndarray
    p: np.ndarray
    labels: list
    slices: dict
    groups: list
    evaluator: ca.Function
    structure: tuple = field(default=())
    #: For a Gauss-Newton Hessian: ``residual`` (J / J_ref = sumsqr(residual)), ``regularizer`` (the rest of the
    #: objective, quadratic) and ``rows``: the indices of g by kind, ``dynamics`` (continuity, periodicity),
    #: ``kinematics`` (foot positions), ``attitude`` (body height and tilt), ``body`` (the body equations of
    #: formulation "full") and ``node`` (the rest of the node constraints: forces, joint limits).
    gn: dict = field(default_factory=dict)

    def unpack(self, x) -> dict:
        """Arrays of a solution vector: X (K+1, 12), U (K, 6 or 12: see Settings.n_controls), q (K, N, 3)."""
        x = np.asarray(x, dtype=float).reshape(-1)
        K, n = self.grid.n_intervals, self.machine.n_legs
        X = x[self.slices["X"]].reshape(K + 1, 12)
        U = x[self.slices["U"]].reshape(K, self.settings.n_controls)
        q = x[self.slices["q"]].reshape(K, n, 3)
        return {"X": X, "U": U, "q": q}

    def evaluate(self, x, extra: bool = False) -> dict:
        """Per-node J (K,), gdf, reactions, dq, ddq (K, N, 3) at a solution vector, and ``integral``: the
        optimiser's quadrature of J*. With ``extra`` the arrays cover the K nodes then the M extra points."""
        out = self.evaluator(x, self.p)
        K, n = self.grid.n_intervals, self.machine.n_legs
        NP = K + self.grid.n_extra
        res = {"J": np.empty(NP), "gdf": np.empty((NP, n, 3)), "reactions": np.empty((NP, n, 3)),
               "dq": np.empty((NP, n, 3)), "ddq": np.empty((NP, n, 3))}
        for gi, (_, idx, _) in enumerate(self.groups):
            o = out[5 * gi:5 * gi + 5]
            m = len(idx)
            res["J"][idx] = np.asarray(o[0]).reshape(-1)
            for name, M in zip(("gdf", "reactions", "dq", "ddq"), o[1:]):
                res[name][idx] = np.asarray(M).reshape(3, m, n).transpose(1, 2, 0)
        if not extra:
            res = {k: v[:K] for k, v in res.items()}
        res["integral"] = float(out[-1])
        return res


def _point_arrays(grid: Grid) -> dict:
    """Per-point arrays of the K nodes followed by the M extra points."""
    return {"stance": np.concatenate([grid.stance, grid.extra_stance]),
            "foot_pos": np.concatenate([grid.foot_pos, grid.extra_foot_pos]),
            "foot_vel": np.concatenate([grid.foot_vel, grid.extra_foot_vel]),
            "foot_acc": np.concatenate([grid.foot_acc, grid.extra_foot_acc]),
            "q_guess": np.concatenate([grid.q_guess, grid.extra_q_guess]),
            "interval": np.concatenate([np.arange(grid.n_intervals), grid.extra_interval]),
            "offset": np.concatenate([np.zeros(grid.n_intervals), grid.extra_offset]),
            "time": np.concatenate([grid.times[:-1], grid.extra_times]),
            "normal": np.concatenate([grid.normals, grid.extra_normals]),
            "lift": np.concatenate([grid.height_offset, grid.extra_height_offset])}


def parameters(machine: Machine, settings: Settings, grid: Grid) -> np.ndarray:
    """The NLP parameter vector: per point (K nodes, then M extra points) [foot pos, vel, acc, k, mu, f_min,
    ground normals, body lift] (:func:`gaitopt.optimize.node.point_parameters`),
    then h (K), the periodic shift (3), the extra points' offsets into their intervals (M), the periodic
    rotation (9, column-major), the yaw increment over the horizon (1) and the nominal yaw at the nodes (K)
    (a turning program's; the identity and zeros straight), and the scale of the objective J_ref (1:
    :class:`~gaitopt.optimize.solver.Solver` sets it to the nominal program's integral)."""
    pts = _point_arrays(grid)
    k = np.asarray(settings.weights, dtype=float).reshape(-1)
    P = [np.concatenate([pts["foot_pos"][i].reshape(-1), pts["foot_vel"][i].reshape(-1),
                         pts["foot_acc"][i].reshape(-1), k, [settings.mu, settings.min_normal_force],
                         pts["normal"][i].reshape(-1), [pts["lift"][i]]])
         for i in range(len(pts["time"]))]
    turn = [np.asarray(grid.rotation, float).reshape(-1, order="F"), [grid.period_yaw], grid.body_rpy[:-1, 2]]
    return np.concatenate([np.concatenate(P), np.diff(grid.times), grid.shift, grid.extra_offset, *turn, [1.0]])


def build(machine: Machine, settings: Settings, grid: Grid, symbolic: str = "MX") -> Transcription:
    """Assemble the multiple-shooting NLP (see the module docstring)."""
    if settings.formulation not in FORMULATIONS:
        raise GaitoptError(f"formulation must be one of {', '.join(FORMULATIONS)}, got {settings.formulation!r}",
                           key="solver.formulation")
    if settings.body_acceleration not in BODY_ACCELERATIONS:
        raise GaitoptError(f"body_acceleration must be one of {', '.join(BODY_ACCELERATIONS)}, got "
                           f"{settings.body_acceleration!r}", key="solver.body_acceleration")
    n, K, M = machine.n_legs, grid.n_intervals, grid.n_extra
    linear, nu = settings.body_acceleration == "linear", settings.n_controls
    S = int(settings.sub_instants)
    nP = point_parameters(n)
    pts = _point_arrays(grid)
    NP = K + M
    SYM = ca.SX if symbolic == "SX" else ca.MX
    Xs, Us, Qs = SYM.sym("X", 12, K + 1), SYM.sym("U", nu, K), SYM.sym("q", 3 * n, NP)
    Pall = SYM.sym("P", nP * NP + K + 3 + M + 10 + K + 1)
    Pn = ca.reshape(Pall[0:nP * NP], nP, NP)
    h = Pall[nP * NP:nP * NP + K].T  # (1, K)
    shift = Pall[nP * NP + K:nP * NP + K + 3]
    s_extra = Pall[nP * NP + K + 3:nP * NP + K + 3 + M].T  # (1, M)
    i_turn = nP * NP + K + 3 + M  # a turning program's periodic rotation, yaw increment and nominal yaw
    Rg, dyaw, yaw_nom = ca.reshape(Pall[i_turn:i_turn + 9], 3, 3), Pall[i_turn + 9], Pall[i_turn + 10:-1].T
    turning = bool(grid.period_yaw != 0.0)
    fd = grid.free  # free footholds and phase durations: the feet and the intervals are expressions of them
    if fd is not None:
        Zf = SYM.sym("free", fd.n_variables)
        lam, delta = split(fd, Zf)
        scale = interval_scale(fd, lam)
        h = h * scale
        s_extra = s_extra * scale[:, [int(k) for k in grid.extra_interval]] if M else s_extra
        Pn = ca.vertcat(free_feet(fd, lam, delta), Pn[9 * n:, :])
    # accelerations (6 x n) at the start of the next horizon: turned with the program
    rot6 = (lambda u: ca.vertcat(ca.mtimes(Rg, u[0:3, :]), ca.mtimes(Rg, u[3:6, :]))) if turning else (lambda u: u)
    J_ref = Pall[-1]  # the objective is J / J_ref: the optimum does not depend on the weights' absolute scale
    phi = linear_integrator_function() if linear else integrator_function()
    ke = [int(k) for k in grid.extra_interval]
    U_nodes = Us[0:6, :]  # the accelerations at the nodes (the interval's start)
    if M:  # the body state at an extra point: the interval's own integration from its node
        if linear:
            Xe = phi.map(M)(Xs[:, ke], Us[:, ke], h[:, ke], s_extra)
            Ue = linear_control_at(Us[:, ke], h[:, ke], s_extra)
        else:
            Xe, Ue = phi.map(M)(Xs[:, ke], Us[:, ke], s_extra), Us[:, ke]
        Xall, Uall = ca.horzcat(Xs[:, :K], Xe), ca.horzcat(U_nodes, Ue)
    else:
        Xall, Uall = Xs[:, :K], U_nodes
    # quadrature of the integral of J*: the left-point rule on the intervals' S + 1 sub-intervals (nodes and
    # interior points); the phase-end and refinement points carry constraints only
    wq = ca.horzcat(h / (S + 1), (h[:, ke] if M else ca.DM.zeros(1, 0)) * ca.DM(grid.extra_weight).T)
    # group points by stance set, in order of first appearance
    groups = []
    seen = {}
    for i in range(NP):
        key = tuple(bool(b) for b in pts["stance"][i])
        if key not in seen:
            seen[key] = len(groups)
            groups.append([key, []])
        groups[seen[key]][1].append(i)
    x_parts = [ca.vec(Xs), ca.vec(Us), ca.vec(Qs)]
    nx0 = 12 * (K + 1) + nu * K + 3 * n * NP
    q0 = 12 * (K + 1) + nu * K
    slices = {"X": slice(0, 12 * (K + 1)), "U": slice(12 * (K + 1), q0),
              "q": slice(q0, q0 + 3 * n * K), "q_extra": slice(q0 + 3 * n * K, nx0)}
    offset = nx0
    g = [ca.vec((phi.map(K)(Xs[:, :K], Us, h, h) if linear else phi.map(K)(Xs[:, :K], Us, h)) - Xs[:, 1:])]
    # labels: (what, lower, upper, node or interval, time [s], point index or -1)
    labels = [(f"continuity of the body state at node {i + 1}", 0.0, 0.0, i + 1, float(grid.times[i + 1]), -1)
              for i in range(K) for _ in range(12)]
    u_end = Us[6:12, K - 1] if linear else Us[0:6, K - 1]  # the accelerations at the end of the horizon
    if not grid.periodic:  # a start or a stop: the ends at rest (zero twist and accelerations) or free
        start, stop = grid.boundary
        for end, node, acc, t_end in (("initial", 0, Us[0:6, 0], grid.times[0]), ("final", K, u_end, grid.times[K])):
            if (start if end == "initial" else stop) == "rest":
                g += [Xs[6:12, node], acc]
                labels += [(f"{end} state at rest: twist", 0.0, 0.0, node, float(t_end), -1)] * 6
                labels += [(f"{end} state at rest: accelerations", 0.0, 0.0, node, float(t_end), -1)] * 6
    elif turning:  # periodic up to the turn about the vertical: X_K = g(X_0)
        g.append(Xs[:, K] - ca.vertcat(ca.mtimes(Rg, Xs[0:3, 0]) + shift, Xs[3:5, 0], Xs[5, 0] + dyaw,
                                       ca.mtimes(Rg, Xs[6:9, 0]), ca.mtimes(Rg, Xs[9:12, 0])))
    else:
        g.append(Xs[:, K] - ca.vertcat(Xs[0:3, 0] + shift, Xs[3:12, 0]))
    if grid.periodic:
        labels += [("periodicity of the body state", 0.0, 0.0, K, float(grid.times[K]), -1)] * 12
    if linear:  # the accelerations are continuous at the nodes inside a phase (and at the period)
        joins = [k for k in range(K) if np.array_equal(grid.stance[k], grid.stance[k - 1])
                 and (k > 0 or grid.periodic)]
        if joins:  # the next cycle starts turned with the program
            starts = ca.horzcat(*[rot6(Us[0:6, k]) if k == 0 else Us[0:6, k] for k in joins])
            g.append(ca.vec(starts - Us[6:12, [(k - 1) % K for k in joins]]))
            labels += [(f"continuity of the body acceleration at node {k}", 0.0, 0.0, k, float(grid.times[k]), -1)
                       for k in joins for _ in range(6)]
    n_dyn = int(sum(v.shape[0] for v in g))
    J = 0
    evals = []
    group_info = []
    # what a Gauss-Newton Hessian needs: the residual (J / J_ref = sumsqr) and the rows of g by kind
    residual = []
    rows = {"dynamics": [(0, n_dyn)], "kinematics": [], "attitude": [], "body": [], "node": []}
    ng = n_dyn
    quality_cache = {}
    for key, idx in groups:
        stance = np.array(key)
        legs = np.flatnonzero(stance)
        triple = support_triple(machine, stance, pts["foot_pos"][idx[0]])
        basis = None
        if (settings.formulation == "free" and len(legs) >= 3) or len(legs) == 3:
            # best-conditioned basis at the nominal state of the group's first point
            if triple not in quality_cache:
                quality_cache[triple] = basis_quality_function(machine, triple)
            x_nom = _nominal_state_vector(grid, idx[0])
            qual = np.asarray(quality_cache[triple](x_nom)).reshape(-1)
            basis = BASIS_CHOICES[int(np.argmax(qual))]
        f = node_function(machine, settings, stance, triple, basis)
        nz = node_layout(machine, stance, settings.formulation)
        m = len(idx)
        Zg = SYM.sym(f"Z{len(group_info)}", nz, m)
        if nz:
            x_parts.append(ca.vec(Zg))
        fm = f.map(m)
        out = fm(Xall[:, idx], Uall[:, idx], Qs[:, idx], Zg, Pn[:, idx])
        J += ca.dot(out[0], wq[:, idx])
        g += [ca.vec(out[1]), ca.vec(out[2])]
        residual.append(ca.vec(out[7]) * ca.vec(ca.repmat(ca.sqrt(wq[:, idx] / J_ref), 3 * n, 1)))
        n_eq, n_in = out[1].shape[0], out[2].shape[0]
        for i in range(m):  # per point: the foot positions (3N) lead its g_eq
            rows["kinematics"].append((ng + i * n_eq, ng + i * n_eq + 3 * n))
            rows["body"].append((ng + i * n_eq + 3 * n, ng + (i + 1) * n_eq))  # "full": the body equations
        for i in range(m):  # and its g_in ends with the body height and tilt
            start = ng + m * n_eq + i * n_in
            rows["node"].append((start, start + n_in - 2))
            rows["attitude"].append((start + n_in - 2, start + n_in))
        ng += m * (n_eq + n_in)
        eq, ineq = node_labels(machine, settings, stance)
        where = lambda i: (int(pts["interval"][i]), float(pts["time"][i]), int(i))
        # two-support: a band between the nodes; one-support and flight: their 3 or 6 conditions fix the
        # interval's acceleration at its node, so between the nodes they are measured only (by the dense
        # check). A linear acceleration meets every condition exactly at the phase ends too.
        band = float(settings.condition_band) if len(legs) == 2 else np.inf
        exact = lambda i: linear and _is_phase_end(grid, i - K)
        labels += [(lab, lo, hi, *where(i)) if i < K else
                   ((f"{lab} (between nodes)", -band, band, *where(i))
                    if lab.startswith("motion condition") and not exact(i) else
                    (f"{lab} (between nodes)", lo, hi, *where(i)))
                   for i in idx for (lab, lo, hi) in eq]
        labels += [(lab if i < K else f"{lab} (between nodes)", lo, hi, *where(i)) for i in idx
                   for (lab, lo, hi) in ineq]
        evals += [out[0], out[3], out[4], out[5], out[6]]
        group_info.append((key, idx, {"triple": triple, "basis": basis, "nz": nz,
                                      "slice": slice(offset, offset + nz * m)}))
        offset += nz * m
    if fd is not None:  # the free variables last; the free phase durations keep the cycle time
        x_parts.append(Zf)
        slices["free"] = slice(offset, offset + fd.n_variables)
        offset += fd.n_variables
        if fd.n_lambda:
            g.append((ca.dot(ca.DM(fd.durations), lam) - float(np.sum(fd.durations))) / float(np.sum(fd.durations)))
            labels.append(("cycle time of the free phase durations", 0.0, 0.0, K, float(grid.times[K]), -1))
    # small regulariser on the change of control (periodic)
    g_acc = float(np.linalg.norm(machine.gravity))
    if linear:  # the change within the intervals and the jumps at the phase switches
        dU = ca.horzcat(Us[6:12, :] - Us[0:6, :], ca.horzcat(Us[0:6, 1:], rot6(Us[0:6, 0])) - Us[6:12, :])
    else:
        dU = ca.horzcat(Us[:, 1:], rot6(Us[:, 0])) - Us
    if not grid.periodic:  # no wrap from the end to the start
        dU = dU[:, :-1] if not linear else ca.horzcat(Us[6:12, :] - Us[0:6, :], Us[0:6, 1:] - Us[6:12, :-1])
    scale = ca.DM([1 / g_acc] * 3 + [0.1 / g_acc] * 3)
    reg = settings.regularization * ca.sumsqr(ca.diag(scale) @ dU) / K
    w_om, w_acc, w_eps, w_yaw = (float(v) for v in settings.body_weights)
    T = float(grid.times[-1] - grid.times[0])
    if w_om or w_acc or w_eps or w_yaw:  # a calmer body: mean squares over the horizon (left-point rule)
        hh = ca.repmat(h, 3, 1)
        reg += (w_om * ca.sum2(ca.sum1(Xs[9:12, :K] ** 2 * hh)) + w_acc * ca.sum2(ca.sum1(Us[0:3, :] ** 2 * hh))
                + w_eps * ca.sum2(ca.sum1(Us[3:6, :] ** 2 * hh))
                + w_yaw * ca.sum2((Xs[5, :K] - yaw_nom if turning else Xs[5, :K]) ** 2 * h)) / T
    x = ca.vertcat(*x_parts)
    nlp = {"x": x, "p": Pall, "f": J / J_ref + reg, "g": ca.vertcat(*g)}
    evaluator = ca.Function("evaluate", [x, Pall], evals + [J])
    # bounds
    nx = x.shape[0]
    lbx, ubx = -np.inf * np.ones(nx), np.inf * np.ones(nx)
    lo, hi = machine.limits("lower").reshape(-1), machine.limits("upper").reshape(-1)
    qlo = np.where(np.isfinite(lo), lo, -np.inf)
    qhi = np.where(np.isfinite(hi), hi, np.inf)
    lbx[q0:nx0] = np.tile(qlo, NP)
    ubx[q0:nx0] = np.tile(qhi, NP)
    # the tilt itself is a node constraint; the rpy pitch stays away from its singularity at +-pi/2
    Xlb = -np.inf * np.ones((K + 1, 12))
    Xub = np.inf * np.ones((K + 1, 12))
    Xlb[:, 4], Xub[:, 4] = -1.4, 1.4
    lbx[slices["X"]], ubx[slices["X"]] = Xlb.reshape(-1), Xub.reshape(-1)
    if fd is not None:
        lbx[slices["free"]], ubx[slices["free"]] = fd.bounds()
    lbg = np.array([l[1] for l in labels], dtype=float)
    ubg = np.array([l[2] for l in labels], dtype=float)
    tr = Transcription(machine, settings, grid, nlp, lbx, ubx, lbg, ubg, np.zeros(nx),
                       parameters(machine, settings, grid), labels, slices, group_info, evaluator,
                       structure=(K, M, tuple(tuple(gk) for gk, _ in groups)),
                       gn={"residual": ca.vertcat(*residual), "regularizer": reg,
                           "rows": {k: np.concatenate([np.arange(a, b) for a, b in v] + [np.zeros(0, int)])
                                    for k, v in rows.items()}})
    tr.x0 = initial_guess(tr)
    return tr


def _is_phase_end(grid: Grid, e: int) -> bool:
    """Whether extra point ``e`` is the end of its interval at the end of a phase (or of the horizon)."""
    k = int(grid.extra_interval[e])
    h = grid.times[k + 1] - grid.times[k]
    K = grid.n_intervals
    return bool(abs(grid.extra_offset[e] - h) <= 1e-12 * max(1.0, h) and grid.extra_weight[e] == 0.0
                and (k == K - 1 or not np.array_equal(grid.stance[k + 1], grid.stance[k])))


def _nominal_state_vector(grid: Grid, i: int) -> np.ndarray:
    """The nominal state vector of point ``i`` (a node for i < K, else extra point i - K)."""
    z = np.zeros(3)
    K = grid.n_intervals
    if i < K:
        p, v, q, rpy = grid.body_pos[i], grid.body_vel[i], grid.q_guess[i], grid.body_rpy[i]
    else:
        e = i - K
        k, s = grid.extra_interval[e], grid.extra_offset[e]
        p, v, q = grid.body_pos[k] + grid.body_vel[k] * s, grid.body_vel[k], grid.extra_q_guess[e]
        rpy = grid.body_rpy[k] + (grid.body_rpy[k + 1] - grid.body_rpy[k]) * s / (grid.times[k + 1] - grid.times[k])
    if grid.period_yaw != 0.0:  # a turning program: the nominal heading and yaw rate
        R = rpy_to_matrix(rpy).reshape(-1, order="F")
        return np.concatenate([p, R, v, grid.body_omega, z, z, q.reshape(-1), np.zeros(q.size), np.zeros(q.size)])
    return np.concatenate([p, np.eye(3).reshape(-1), v, z, z, z, q.reshape(-1), np.zeros(q.size), np.zeros(q.size)])


def initial_guess(tr: Transcription, X=None, U=None, q=None) -> np.ndarray:
    """The nominal program (constant speed and level outside flights, ballistic in them; IK joints); analytic
    GDF for the extras."""
    grid, K = tr.grid, tr.grid.n_intervals
    x0 = np.zeros(tr.nlp["x"].shape[0])
    if X is None:
        X = np.zeros((K + 1, 12))
        X[:, 0:3] = grid.body_pos
        X[:, 3:6] = grid.body_rpy  # a turning program's heading (zero straight)
        X[:, 6:9] = grid.body_vel
        X[:, 9:12] = grid.body_omega
    x0[tr.slices["X"]] = np.asarray(X).reshape(-1)
    if U is None:  # the nominal body's acceleration (ballistic in flight), no angular acceleration
        U = np.zeros((K, tr.settings.n_controls))
        U[:, 0:3] = grid.body_acc
        if tr.settings.n_controls == 12:  # linear: the nominal's (continuous) values at both ends
            U[:, 0:3], U[:, 6:9] = grid.body_acc_nodes[:-1], grid.body_acc_nodes[1:]
    x0[tr.slices["U"]] = np.asarray(U).reshape(-1)
    x0[tr.slices["q"]] = (grid.q_guess if q is None else np.asarray(q)).reshape(-1)
    x0[tr.slices["q_extra"]] = grid.extra_q_guess.reshape(-1)
    if "free" in tr.slices:  # the nominal program's durations and footholds
        x0[tr.slices["free"]] = grid.free.nominal()
    if grid.n_extra:
        # the interval's integration between the nodes need not be the program's own body profile (a linear
        # acceleration's cubic, a ramp's or a flight's piecewise-constant acceleration): the extra points'
        # joints follow the body the NLP integrates there, so that the nominal is one consistent state at
        # every point (where the two agree the grid's joints already put the feet in place and stay)
        from ..gait.ik import LegIK

        ik = LegIK(tr.machine)
        Xp, _, _ = point_states(tr, x0)
        qe = grid.extra_q_guess.copy()
        for e in range(grid.n_extra):
            qq, err = ik.solve(Xp[K + e, 0:3], Xp[K + e, 3:6], grid.extra_foot_pos[e], qe[e])
            if err.max() <= 1e-9:
                qe[e] = qq
        x0[tr.slices["q_extra"]] = qe.reshape(-1)
    if any(info["nz"] for _, _, info in tr.groups):
        ana = build_analytic_evaluator(tr)  # the extras start at the analytic optimum of each node
        gdf = ana(x0)
        for key, idx, info in tr.groups:
            if not info["nz"]:
                continue
            legs = list(np.flatnonzero(key))
            Z = []
            for i in idx:
                if tr.settings.formulation == "full":
                    Z.append(np.concatenate([gdf[i, j] for j in legs]))
                else:
                    triple = info["triple"]
                    owner = [(triple[1], 0), (triple[1], 1), (triple[1], 2), (triple[2], 0), (triple[2], 1), (triple[2], 2)]
                    free = [mm for mm in range(6) if mm not in info["basis"]]
                    qc = [gdf[i, owner[mm][0], owner[mm][1]] for mm in free]
                    rest = [gdf[i, j] for j in legs if j not in triple]
                    Z.append(np.concatenate([qc] + rest))
            x0[info["slice"]] = np.concatenate(Z)
    return x0


def point_states(tr: Transcription, x):
    """Body state X (K + M, 12), control U (K + M, 6) and joints q (K + M, N, 3) of every point at ``x``."""
    parts = tr.unpack(x)
    grid, K, n = tr.grid, tr.grid.n_intervals, tr.machine.n_legs
    xv = np.asarray(x, dtype=float).reshape(-1)
    ke = grid.extra_interval
    h, offsets = np.diff(grid.times), grid.extra_offset
    if "free" in tr.slices:  # free phase durations scale the intervals
        scale = np.asarray(interval_scale(grid.free, split(grid.free, xv[tr.slices["free"]])[0])).reshape(-1)
        h, offsets = h * scale, offsets * scale[ke]
    Uk = parts["U"]
    if tr.settings.body_acceleration == "linear":
        phi = linear_integrator_function()
        Xe = [phi(parts["X"][k], Uk[k], h[k], s) for k, s in zip(ke, offsets)]
        Ue = [Uk[k, 0:6] + (Uk[k, 6:12] - Uk[k, 0:6]) * s / h[k] for k, s in zip(ke, offsets)]
    else:
        phi = integrator_function()
        Xe = [phi(parts["X"][k], Uk[k], s) for k, s in zip(ke, offsets)]
        Ue = [Uk[k] for k in ke]
    Xe = np.array([np.asarray(v).reshape(-1) for v in Xe]).reshape(-1, 12)
    X = np.concatenate([parts["X"][:K], Xe])
    U = np.concatenate([Uk[:, 0:6], np.array(Ue).reshape(-1, 6)])
    q = np.concatenate([parts["q"], xv[tr.slices["q_extra"]].reshape(-1, n, 3)])
    return X, U, q


def build_analytic_evaluator(tr: Transcription):
    """A function x -> (K + M, N, 3) optimal GDF of the analytic distribution at the points of ``tr``."""
    from dataclasses import replace

    s = replace(tr.settings, formulation="analytic")
    n = tr.machine.n_legs
    P = parameters(tr.machine, s, tr.grid)
    nP = point_parameters(n)
    funcs = {}

    def run(x):
        X, U, q = point_states(tr, x)
        out = np.empty((len(X), n, 3))
        for key, idx, info in tr.groups:
            if key not in funcs:
                funcs[key] = node_function(tr.machine, s, np.array(key), info["triple"], info["basis"])
            f = funcs[key]
            for i in idx:
                r = f(X[i], U[i], q[i].reshape(-1), np.zeros(0), P[i * nP:(i + 1) * nP])
                out[i] = np.asarray(r[3]).T
        return out

    return run
