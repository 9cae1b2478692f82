"""The gait program sampled where the NLP evaluates it: the shooting nodes and the points between them.

The constraints of the plan (friction cones, minimum normal force, joint and effort limits, height and
tilt bounds) must hold at every instant, not only at the shooting nodes. Besides the K nodes the NLP
therefore evaluates the plan at

- ``sub_instants`` equally spaced interior instants of every interval (``s = j h / (S + 1)``,
  ``j = 1..S``), where the body state follows from the interval's own integration;
- the end of every interval (``s = h``) with its stance set: the left limit of the next node, where a
  piecewise-constant acceleration jumps, the instant a leg lifts off (its last instant of stance) and the end
  of the horizon, which no node sees;
- ``settings.refine_points``: instants where a dense check of a previous solve found a bound passed
  (:func:`gaitopt.optimize.solver.solve` adds them and solves again from the previous solution).

Each such point has its own joint positions (decision variables with the feet on the program), so
the node's unit (:func:`gaitopt.optimize.blocks.point.PointSpec`) serves it unchanged.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from ..errors import GaitError, ProblemFileError
from ..mechanics.interval import STAGES

if TYPE_CHECKING:  # annotations only
    from .freedom import FreeData

__all__ = ["Grid", "build_grid"]


#: The default of a field that ``Grid.__post_init__`` fills in (an array after construction).
_FILLED: Any = None


@dataclass(frozen=True, eq=False)
class Grid:
    """The gait program sampled on the shooting grid (K intervals, K + 1 nodes) and at M extra points.

    Attributes
    ----------
    times : (K + 1,) s
    stance : (K, N) bool
        Stance set of node k (the one of interval k).
    phase : (K,) int
    foot_pos, foot_vel, foot_acc : (K, N, 3)
        World-frame foot motion demanded by the program at node k.
    body_pos, body_vel : (K + 1, 3)
        Nominal body-origin trajectory (the initial guess).
    q_guess : (K, N, 3)
        Joint positions of the nominal program (inverse kinematics).
    shift : (3,)
        Periodicity: ``p_K = rotation p_0 + shift`` (the stride of the whole horizon).
    up : (3,)
        Unit vector against gravity (the ground normal).
    extra_interval : (M,) int
        Interval holding each extra point.
    extra_offset : (M,) s
        Its offset ``s`` into that interval (``0 < s <= h``).
    extra_stance : (M, N) bool
    extra_foot_pos, extra_foot_vel, extra_foot_acc, extra_q_guess : (M, N, 3)
    extra_weight : (M,)
        The point's share of its interval in the quadrature of J* (``1 / (S + 1)`` for an interior instant,
        0 for a phase end or a refinement point: those carry constraints only).
    """

    times: np.ndarray
    stance: np.ndarray
    phase: np.ndarray
    foot_pos: np.ndarray
    foot_vel: np.ndarray
    foot_acc: np.ndarray
    body_pos: np.ndarray
    body_vel: np.ndarray
    q_guess: np.ndarray
    shift: np.ndarray
    up: np.ndarray
    extra_interval: np.ndarray = _FILLED
    extra_offset: np.ndarray = _FILLED
    extra_stance: np.ndarray = _FILLED
    extra_foot_pos: np.ndarray = _FILLED
    extra_foot_vel: np.ndarray = _FILLED
    extra_foot_acc: np.ndarray = _FILLED
    extra_q_guess: np.ndarray = _FILLED
    extra_weight: np.ndarray = _FILLED
    #: (K, 3) the nominal body's acceleration on every interval [m/s^2] (at its midpoint: constant on a phase,
    #: the ballistic g in flight); None: zero.
    body_acc: np.ndarray = _FILLED
    #: (K + 1, 3) the nominal body's acceleration at the nodes [m/s^2] (continuous: the initial guess of linear
    #: accelerations); None: zero.
    body_acc_nodes: np.ndarray = _FILLED
    #: (K, N, 3) and (M, N, 3): the ground normal under each foot at the nodes and the extra points (None:
    #: ``up``, flat ground); (K,) and (M,): the terrain's lift of the nominal body there [m] (None: zero).
    normals: np.ndarray = _FILLED
    extra_normals: np.ndarray = _FILLED
    #: ``(start, stop)`` of the program (:mod:`gaitopt.gait.startstop`): ("periodic", "periodic"), or each
    #: "rest" or "free".
    boundary: tuple = ("periodic", "periodic")
    height_offset: np.ndarray = _FILLED
    extra_height_offset: np.ndarray = _FILLED
    #: (3, 3) the rotation of the horizon's periodicity (a turning program's turn over its cycles, about the
    #: vertical): ``p_K = rotation p_0 + shift``, ``V_K = rotation V_0``, ``omega_K = rotation omega_0``, the
    #: yaw ``rpy_K[2] = rpy_0[2] + period_yaw``; None: the identity (a straight program).
    rotation: np.ndarray = _FILLED
    #: The yaw increment [rad] of the roll-pitch-yaw angles over the horizon (0 straight).
    period_yaw: float = 0.0
    #: (K + 1, 3) the nominal body's roll-pitch-yaw [rad] (None: zero, level and heading 0) and its angular
    #: velocity (3,) [rad/s] (None: zero).
    body_rpy: np.ndarray = _FILLED
    body_omega: np.ndarray = _FILLED
    #: The coefficients of the feet's expression in free footholds and phase durations
    #: (:class:`gaitopt.optimize.freedom.FreeData`); None: the program's feet are fixed numbers.
    free: FreeData | None = None
    #: (K, 3, 3, N, 3) and (M, 3, 3, N, 3): the feet's position, velocity and acceleration at the stages of the
    #: integration of each interval (``t_k + [0, h/2, h]``) and of each extra point's part of its interval
    #: (``t_k + [0, s/2, s]``), for the motion of a support of fewer than three feet
    #: (:func:`gaitopt.mechanics.interval.projected_integrator_function`); stage, kind, leg, axis.
    stage_feet: np.ndarray | None = None
    extra_stage_feet: np.ndarray | None = None

    def __post_init__(self):
        n = self.stance.shape[1]
        if self.body_acc is None:
            object.__setattr__(self, "body_acc", np.zeros((len(self.times) - 1, 3)))
        if self.body_acc_nodes is None:
            object.__setattr__(self, "body_acc_nodes", np.zeros((len(self.times), 3)))
        K, M = len(self.times) - 1, len(self.extra_interval if self.extra_interval is not None else ())
        for name, shape in (("normals", (K, n, 3)), ("extra_normals", (M, n, 3))):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.broadcast_to(np.asarray(self.up, float), shape).copy())
        for name, size in (("height_offset", K), ("extra_height_offset", M)):
            if getattr(self, name) is None:
                object.__setattr__(self, name, np.zeros(size))
        for name, value in (("rotation", np.eye(3)), ("body_rpy", np.zeros((len(self.times), 3))),
                            ("body_omega", np.zeros(3))):
            if getattr(self, name) is None:
                object.__setattr__(self, name, value)
        if self.extra_interval is None:
            z3 = np.zeros((0, n, 3))
            for name, value in (("extra_interval", np.zeros(0, int)), ("extra_offset", np.zeros(0)),
                                ("extra_stance", np.zeros((0, n), bool)), ("extra_foot_pos", z3),
                                ("extra_foot_vel", z3), ("extra_foot_acc", z3), ("extra_q_guess", z3),
                                ("extra_weight", np.zeros(0))):
                object.__setattr__(self, name, value)

    @property
    def periodic(self) -> bool:
        """Whether the horizon repeats (its last node is the periodic image of the first)."""
        return self.boundary[0] == "periodic"

    def end_point(self) -> int:
        """Index of the extra point at the end of the horizon (the left limit of the last interval)."""
        K = self.n_intervals
        h = self.times[K] - self.times[K - 1]
        for e in range(self.n_extra):
            if self.extra_interval[e] == K - 1 and abs(self.extra_offset[e] - h) <= 1e-12 * max(1.0, h):
                return e
        raise ValueError("the grid has no point at the end of its horizon")

    @property
    def n_intervals(self) -> int:
        return len(self.times) - 1

    @property
    def n_extra(self) -> int:
        """M, the number of evaluation points besides the nodes."""
        return len(self.extra_interval)

    @property
    def extra_times(self) -> np.ndarray:
        """(M,) instants of the extra points [s]."""
        return self.times[self.extra_interval] + self.extra_offset


def _ik(ik, body_pos, feet, seed, times, machine, file, key="gait.step_length", rpy=None):
    q = np.empty((len(times), machine.n_legs, 3))
    qq = seed
    for k in range(len(times)):
        qq, err = ik.solve(body_pos[k], np.zeros(3) if rpy is None else rpy[k], feet[k], qq)
        if err.max() > 1e-6:
            j = int(np.argmax(err))
            e = ProblemFileError(
                f"leg {machine.leg_names[j]} cannot reach its foot target at t={times[k]:.4g} s (miss {err[j]:.3g} m "
                "within the joint limits): the step is longer than the leg reaches, or the body too high/low",
                file=file, key=key)
            e.consequence = True  # of a valid value (a sweep leaves it to fail as a point, not as a bad key)
            raise e
        q[k] = qq
    return q


def build_grid(problem):
    """Sample ``problem``'s program at the nodes and the extra points; inverse kinematics at every point.

    Raises
    ------
    ProblemFileError
        A foot out of reach (naming the leg and the instant).
    """
    from ..gait.ik import LegIK

    prog, m = problem.program, problem.machine
    try:
        ng = prog.node_times(problem.nodes_per_phase,
                             spacing=problem.solver_options.get("node_spacing", "uniform"))
    except GaitError as e:
        raise ProblemFileError(e.reason, file=problem.file, key=e.key) from None
    t = np.asarray(ng.times)
    K = len(t) - 1
    pos, vel, acc, _ = prog.foot_motion(t[:-1])
    bp, bv, _ = prog.body_motion(t)
    rpy, turn = _nominal_rpy(problem, t), {}
    if prog.turning:
        R, _ = prog.cycle_motion(prog.n_cycles)
        turn = dict(rotation=R, period_yaw=float(rpy[-1, 2] - rpy[0, 2]), body_rpy=rpy,
                    body_omega=prog.angular_velocity)
    ik = LegIK(m)
    q = _ik(ik, bp, pos, problem.nominal_q, t[:-1], m, problem.file, _stride_key(problem), rpy)
    S = int(getattr(problem.settings, "sub_instants", 0))
    stance = np.asarray(ng.stance, dtype=bool)
    ks, ss, st, wt = [], [], [], []
    for k in range(K):
        h = t[k + 1] - t[k]
        for j in range(1, S + 1):
            ks.append(k), ss.append(j * h / (S + 1)), st.append(stance[k]), wt.append(1.0 / (S + 1))
        # the end of every interval: the left limit of the next node (the last instant of a stance before a
        # lift-off, and where a piecewise acceleration jumps), which the node itself does not see
        ks.append(k), ss.append(h), st.append(stance[k]), wt.append(0.0)
    have = set(zip(ks, ss))
    for k, s in getattr(problem.settings, "refine_points", ()):  # points a dense check asked for
        k, s = int(k), float(s)
        if (k, s) in have or (0 <= k < K and abs(s - (t[k + 1] - t[k])) <= 1e-12 * max(1.0, s)):
            continue  # an interval's end is a point already
        if not (0 <= k < K and 0.0 < s <= t[k + 1] - t[k]):
            raise ProblemFileError(f"refinement point ({k}, {s}) lies outside the grid", file=problem.file)
        ks.append(k), ss.append(s), st.append(stance[k]), wt.append(0.0)
    ks, ss = np.array(ks, int), np.array(ss, float)
    te = t[ks] + ss
    epos, evel, eacc, _ = prog.foot_motion(te)
    ebp, _, _ = prog.body_motion(te)
    erpy = _nominal_rpy(problem, te)
    eq = np.empty((len(te), m.n_legs, 3))
    for i, k in enumerate(ks):  # seeded from the interval's node: the IK stays on the same branch
        eq[i] = _ik(ik, ebp[i:i + 1], epos[i:i + 1], q[k], te[i:i + 1], m, problem.file, _stride_key(problem),
                    erpy[i:i + 1])[0]
    ground = {}
    if not prog.terrain.plain:  # the normals under the feet and the body's lift by the terrain
        ground = dict(normals=prog.foot_normals(t[:-1]), extra_normals=prog.foot_normals(te),
                      height_offset=prog.body_height_offset(t[:-1]), extra_height_offset=prog.body_height_offset(te))
    freedom = getattr(problem.settings, "freedom", None)
    if freedom is not None and freedom.active:
        from .freedom import free_data

        try:
            ground["free"] = free_data(prog, freedom, np.concatenate([t[:-1], te]), ng.phase_index)
        except GaitError as e:
            raise ProblemFileError(e.reason, file=problem.file, key=e.key) from None
    ground.update(stage_feet=_stage_feet(prog, t[:-1], np.diff(t)), extra_stage_feet=_stage_feet(prog, t[ks], ss))
    return Grid(t, stance, np.asarray(ng.phase_index), pos, vel, acc, bp, bv, q, prog.cycle_motion(prog.n_cycles)[1],
                prog.up, ks, ss, np.array(st, bool).reshape(-1, m.n_legs), epos, evel, eacc, eq, np.array(wt, float),
                body_acc=prog.body_motion(0.5 * (t[:-1] + t[1:]))[2], body_acc_nodes=prog.body_motion(t)[2],
                boundary=prog.boundary, **turn, **ground)




def _stage_feet(prog, start, span) -> np.ndarray:
    """(len(start), 3, 3, N, 3): the feet's position, velocity and acceleration at ``start + STAGES x span``. The
    swing profiles start and end at rest without acceleration, so at a stance switch both sides agree."""
    start, span = np.asarray(start, float), np.asarray(span, float)
    t = (start[:, None] + np.asarray(STAGES)[None] * span[:, None]).reshape(-1)
    pos, vel, acc, _ = prog.foot_motion(t)
    out = np.stack([pos, vel, acc], axis=1)  # (T, 3, N, 3)
    return out.reshape(len(start), len(STAGES), 3, *pos.shape[1:])


def _nominal_rpy(problem, t) -> np.ndarray:
    """The nominal body's roll-pitch-yaw at times ``t`` (len(t), 3) [rad]: zero for a straight program, the
    heading as yaw (continuous, unwrapped) for a turning one.

    Raises
    ------
    ProblemFileError
        A turning program whose vertical is not +-Z (key ``gait.yaw_rate``): the periodicity of the
        roll-pitch-yaw angles up to the turn is exact only for a turn about the Z axis.
    """
    prog = problem.program
    out = np.zeros((len(t), 3))
    if not prog.turning:
        return out
    up = prog.up
    if abs(abs(up[2]) - 1.0) > 1e-12:
        raise ProblemFileError(f"a turning gait needs the vertical along +-Z (up is {(up + 0.0).tolist()}): the body's "
                               "roll-pitch-yaw angles repeat up to the turn only about Z", file=problem.file,
                               key="gait.yaw_rate")
    out[:, 2] = np.sign(up[2]) * prog.body_heading(t)
    return out


def _stride_key(problem) -> str:
    """The key the user set that fixes the stride: ``gait.speed`` if given, else ``gait.step_length``."""
    gait = problem.raw.get("gait", {}) if isinstance(problem.raw, dict) else {}
    return "gait.speed" if isinstance(gait, dict) and gait.get("speed") is not None else "gait.step_length"
