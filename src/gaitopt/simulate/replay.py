"""The plan replayed in MuJoCo: :func:`replay`, :func:`default_gains`, :class:`Replay`.

The machine starts in the planned state at ``t = 0`` (positions and velocities) and is driven for ``cycles``
periods of the plan, period ``c`` shifted by ``c`` times the plan's stride vector (a turning plan's moved by
the rigid motion of ``c`` periods: turned about the vertical and shifted). Every motor applies

    tau = Q(t) + kp (q*(t) - q) + kd (dq*(t) - dq)

with ``Q`` the planned driving forces and ``q*``, ``dq*`` the planned joint motion at the simulation instant
(:class:`~gaitopt.simulate.table.PlanTable`). The default stiffness is ``kp = 0.5 M g L`` [N m/rad] per
revolute joint (``0.5 M g / L`` [N/m] per prismatic one), ``M`` the machine's mass, ``g = |gravity|``, ``L`` the
mean distance from a leg's first joint to its foot at the planned initial posture; ``kd = 0.05 s * kp``.

The machine has fallen when its body height (along ``up``, above the ground plane) drops below half the
program's nominal body height or its tilt (the angle between ``up`` and the body axis that is ``up`` at the
program's nominal, identity attitude) exceeds
:data:`FALL_TILT`; the simulation stops there.

The heading of the body is the angle about ``up`` of its ``forward`` axis projected on the ground plane,
followed continuously from the start: the turn walked is its change over the replay, the turn planned is
``cycles`` times the plan's turn per period. A straight plan is judged by the distance walked along
``forward``, a turning one also by its turn (and, moving, by the distance along the chord of its planned
displacement).
"""
from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np

from ..conventions import matrix_to_rpy, rpy_to_matrix
from ..errors import GaitoptError
from .model import SimModel, build_model, require_mujoco
from .table import PlanTable

__all__ = ["replay", "save_replay", "default_gains", "Replay", "FALL_TILT", "FALL_HEIGHT", "REPORT_FILE", "PLOT_FILE"]

#: Tilt [rad] beyond which the machine has fallen.
FALL_TILT = 0.8
#: Fraction of the nominal body height below which the machine has fallen.
FALL_HEIGHT = 0.5


def _leg_length(sim: SimModel, table: PlanTable) -> float:
    mujoco = require_mujoco()
    d = mujoco.MjData(sim.model)
    d.qpos[:] = sim.qpos(table.position[0], matrix_to_rpy(table.rotation[0]), table.q[0])
    mujoco.mj_kinematics(sim.model, d)
    mujoco.mj_comPos(sim.model, d)
    hips = sim.model.jnt_bodyid[[mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_JOINT, leg.joints[0].name)
                                 for leg in sim.machine.legs]]
    return float(np.mean(np.linalg.norm(d.site_xpos[sim.foot_site] - d.xpos[hips], axis=1)))


def default_gains(machine, leg_length: float, kp: float | None = None, kd: float | None = None):
    """Joint PD gains (N, 3): ``kp`` [N m/rad] for revolute joints (default ``0.5 M g L``), ``kp / L^2``
    [N/m] for prismatic ones; ``kd`` likewise (default ``0.05 s * kp``).

    Returns
    -------
    (kp, kd, kp_revolute, kd_revolute)
    """
    g = float(np.linalg.norm(machine.gravity_array))
    kp_r = 0.5 * machine.total_mass * g * leg_length if kp is None else float(kp)
    kd_r = 0.05 * kp_r if kd is None else float(kd)
    for name, v in (("kp", kp_r), ("kd", kd_r)):
        if not (math.isfinite(v) and v >= 0):
            raise GaitoptError(f"--{name} must be a number >= 0, got {v!r}")
    scale = np.where(machine.revolute_mask, 1.0, 1.0 / leg_length ** 2)
    return kp_r * scale, kd_r * scale, kp_r, kd_r


def _angle(c):
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


@dataclass(frozen=True, eq=False)
class Replay:
    """A simulated replay: time series (one row per simulation step) and the report.

    Attributes
    ----------
    time : (T,) s
    height_error : (T,) m
        Body origin minus plan, along ``up``.
    track_error : (T,) m
        Horizontal distance of the body origin from the plan.
    attitude_error : (T,) rad
        Rotation angle between the planned and the simulated attitude.
    tilt : (T,) rad
        Angle between ``up`` and the body axis that is ``up`` at the identity attitude.
    slip : (T,) m
        Largest horizontal displacement of any stance foot since its touchdown.
    report : dict
        JSON-serialisable figures (see :func:`replay`).
    """

    time: np.ndarray
    height_error: np.ndarray
    track_error: np.ndarray
    attitude_error: np.ndarray
    tilt: np.ndarray
    slip: np.ndarray
    report: dict = field(default_factory=dict)

    @property
    def walked(self) -> bool:
        """Walked at least 90 % of the planned distance (and turned 90 % of a planned turn) without falling."""
        return bool(self.report["success"])

    def summary_line(self) -> str:
        r = self.report
        fell = f"fell at t={r['fell_at']:.3g} s" if r["fell"] else "did not fall"
        turn = ""
        if r.get("planned_heading", 0.0):
            turn = (f"turned {math.degrees(r['walked_heading']):.4g} deg of {math.degrees(r['planned_heading']):.4g}"
                    f" deg ({100 * r['heading_ratio']:.1f} %, final position error "
                    f"{1e3 * r['position_error']:.3g} mm), ")
        return (f"walked {r['walked_distance']:.4g} m of {r['planned_distance']:.4g} m "
                f"({100 * r['distance_ratio']:.1f} %), {turn}{fell}; "
                f"height error {1e3 * r['max_height_error']:.3g} mm, "
                f"attitude error {r['max_attitude_error']:.3g} rad, slip {1e3 * r['max_slip']['value']:.3g} mm, "
                f"PD share {100 * r['pd_share']:.1f} % of the RMS torque" + _per_cycle_text(r))

    def figure(self):
        """A matplotlib Figure of the tracking errors against time (no pyplot)."""
        from matplotlib.figure import Figure

        fig = Figure(figsize=(8, 7), layout="constrained")
        ax = fig.subplots(3, 1, sharex=True)
        ax[0].plot(self.time, 1e3 * self.height_error, label="height error")
        ax[0].plot(self.time, 1e3 * self.track_error, label="horizontal error")
        ax[0].set_ylabel("body origin [mm]")
        ax[1].plot(self.time, self.attitude_error, label="attitude error")
        ax[1].plot(self.time, self.tilt, label="tilt")
        ax[1].set_ylabel("[rad]")
        ax[2].plot(self.time, 1e3 * self.slip, label="stance-foot slip")
        ax[2].set_ylabel("[mm]")
        ax[2].set_xlabel("time [s]")
        for a in ax:
            a.legend(loc="upper left")
            a.grid(True, alpha=0.3)
        r = self.report
        turn = (f"{100 * r['heading_ratio']:.1f} % of the planned turn, " if r.get("planned_heading", 0.0) else "")
        fig.suptitle(f"MuJoCo replay: {100 * r['distance_ratio']:.1f} % of the planned distance, {turn}"
                     + (f"fell at {r['fell_at']:.3g} s" if r["fell"] else "no fall"))
        return fig


def _replay_inputs(result, cycles, effort_limited: bool, rate: float, table: PlanTable | None,
                   sim: SimModel | None):
    """The checked arguments of :func:`replay`: (program, mu, sim, table), the model and table built if not given."""
    from ..gait.serialize import program_from_dict

    if isinstance(cycles, bool) or not isinstance(cycles, (int, np.integer)) or cycles < 1:
        raise GaitoptError(f"cycles must be an integer >= 1, got {cycles!r}")
    if cycles > 1 and not program_from_dict(result.summary["plan"]["program"]).periodic:
        raise GaitoptError(f"a plan that starts or stops is not periodic: it is replayed once (cycles 1), not "
                           f"{cycles} times", key="cycles")
    mu = result.summary.get("plan", {}).get("mu", result.mu)
    if mu is None:
        raise GaitoptError("the result has no friction coefficient mu", key="plan.mu")
    program = program_from_dict(result.summary["plan"]["program"])
    if sim is None:  # on the plan's own ground
        sim = build_model(result.machine, float(mu), effort_limited=effort_limited, terrain=program.terrain)
    if table is None:
        table = PlanTable.from_result(result, sim.model.opt.timestep, rate)
    return program, mu, sim, table


def _horizontal(v, up):
    """``v`` projected on the ground plane (normal ``up``)."""
    return v - (v @ up) * up


class _Heading:
    """The heading of the body about ``up``: the angle of its ``forward`` axis projected on the ground plane from
    its direction at the start, followed continuously (:attr:`value`)."""

    def __init__(self, up, fwd, R0):
        self.up, self.fwd = up, fwd
        self.f0 = _horizontal(R0 @ fwd, up)  # the body's forward axis at the start (world, on the ground plane)
        self.value, self.previous = 0.0, 0.0

    def update(self, Rm) -> None:
        f = _horizontal(Rm @ self.fwd, self.up)
        now = math.atan2(float(np.cross(self.f0, f) @ self.up), float(self.f0 @ f))
        self.value += (now - self.previous + math.pi) % (2 * math.pi) - math.pi  # followed continuously
        self.previous = now


class _Slip:
    """The horizontal displacement of every stance foot since its touchdown, and the largest one so far
    (:attr:`worst`: value [m], leg, time [s])."""

    def __init__(self, n_legs: int, up, leg_names):
        self.anchor = np.full((n_legs, 3), np.nan)
        self.up, self.leg_names = up, leg_names
        self.worst: tuple = (0.0, None, None)

    def update(self, feet, stance, t: float) -> float:
        """The largest slip of this instant's stance feet (0 without one)."""
        self.anchor[~stance] = np.nan
        new = stance & np.isnan(self.anchor[:, 0])
        self.anchor[new] = feet[new]
        dx = feet - self.anchor
        dx -= (dx @ self.up)[:, None] * self.up
        slips = np.where(stance, np.linalg.norm(dx, axis=1), 0.0)
        worst = int(np.argmax(slips))
        if slips[worst] > self.worst[0]:
            self.worst = (float(slips[worst]), self.leg_names[worst], float(t))
        return slips.max()


def _per_cycle_text(r: dict) -> str:
    """``" (first period 1.0 %, last 13.9 %; the body's error grows 2.1x per period)"``, for two periods or more."""
    shares = r.get("pd_share_per_cycle") or []
    if len(shares) < 2:
        return ""
    growth = r.get("error_growth_per_cycle", float("nan"))
    grows = f"; the body's error grows {growth:.2g}x per period" if math.isfinite(growth) else ""
    return f" (first period {100 * shares[0]:.1f} %, last {100 * shares[-1]:.1f} %{grows})"


@dataclass
class _Run:
    """What the stepping of :func:`replay` records: one row of ``series`` per step (height error, horizontal
    error, attitude error, tilt, slip) up to the last one simulated, the sums of squares of the PD and motor
    torques per period, the largest distance of the body origin from the plan's in each period, the
    fall and the heading walked."""

    series: np.ndarray
    times: np.ndarray
    slip: tuple
    fell_at: float | None
    heading: float
    pd2_cycle: np.ndarray
    tot2_cycle: np.ndarray
    error_cycle: np.ndarray


def _references(result, program, table: PlanTable, cycles: int):
    """``reference(i)``: the planned body position and attitude (p, R) at simulation step ``i`` of ``cycles``
    periods (period ``c`` moved by ``c`` periods of the plan; the last step of a plan that starts or stops its
    own end)."""
    n, total = table.n_steps, cycles * table.n_steps
    turning = table.heading != 0.0
    motions = [table.period_motion(c) for c in range(cycles + 1)] if turning else None

    def reference(i: int):
        if i == total and not program.periodic:  # the plan's own end, not a next cycle's start
            return result.base_position[-1], rpy_to_matrix(result.base_rpy[-1])
        c, j = divmod(i, n)
        if motions is not None:
            Rc, sc = motions[c]
            return Rc @ table.position[j] + sc, Rc @ table.rotation[j]
        return table.position[j] + c * table.shift, table.rotation[j]

    return reference


def _step(mujoco, sim: SimModel, d, result, program, table: PlanTable, cycles: int, kp_a, kd_a) -> _Run:
    """Drive the simulation ``d`` (in the planned initial state) through ``cycles`` periods of the plan, or up to
    a fall."""
    m, up = sim.model, sim.up
    fwd = np.asarray(program.forward, float)
    n, total = table.n_steps, cycles * table.n_steps
    b_up = up  # the body's up axis at the program's nominal (identity) attitude
    hmin = FALL_HEIGHT * float(program.body_height)
    qa, da, act = sim.qpos_adr, sim.dof_adr, sim.actuator
    series = np.zeros((total + 1, 5))
    times = np.arange(total + 1) * table.dt
    slip = _Slip(sim.machine.n_legs, up, sim.machine.leg_names)
    pd2_c, tot2_c, err_c = np.zeros(cycles), np.zeros(cycles), np.zeros(cycles)
    fell_at, last = None, total
    R = np.empty(9)
    reference = _references(result, program, table, cycles)
    heading = _Heading(up, fwd, table.rotation[0])
    for i in range(total + 1):
        mujoco.mj_step1(m, d)  # positions and velocities of the current state (sites, contacts)
        j = i % n
        p_ref, R_ref = reference(i)
        p = d.qpos[0:3]
        mujoco.mju_quat2Mat(R, d.qpos[3:7])
        Rm = R.reshape(3, 3)
        e = p - p_ref
        eh = float(e @ up)
        tilt = _angle((Rm @ b_up) @ up)
        att = _angle((np.trace(R_ref.T @ Rm) - 1) / 2)
        heading.update(Rm)
        worst_slip = slip.update(d.site_xpos[sim.foot_site], table.stance[j], times[i])
        series[i] = (eh, np.linalg.norm(e - eh * up), att, tilt, worst_slip)
        c = min(i // n, cycles - 1)  # the period of this step (the last step closes the last one)
        err_c[c] = max(err_c[c], float(np.linalg.norm(e)))
        if float(p @ up) < hmin or tilt > FALL_TILT:
            fell_at, last = float(times[i]), i
            break
        if i == total:
            break
        q, dq = d.qpos[qa], d.qvel[da]
        pd = kp_a * (table.q[j] - q) + kd_a * (table.dq[j] - dq)
        tau = table.gdf[j] + pd
        d.ctrl[act.reshape(-1)] = tau.reshape(-1)
        pd2_c[c] += float(np.sum(pd * pd))
        tot2_c[c] += float(np.sum(tau * tau))
        mujoco.mj_step2(m, d)
        if not np.all(np.isfinite(d.qpos)):
            fell_at, last = float(times[i + 1]), i + 1
            series[i + 1] = np.nan
            break
    done = min(last // n + 1, cycles) if fell_at is not None else cycles  # the periods the replay reached
    return _Run(series=series[:last + 1], times=times[:last + 1], slip=slip.worst,
                fell_at=fell_at, heading=heading.value, pd2_cycle=pd2_c[:done], tot2_cycle=tot2_c[:done],
                error_cycle=err_c[:done])


def _distances(table: PlanTable, cycles: int, up, fwd, p_final, finite: bool):
    """(planned, walked, position error) [m] of a replay that ended with the body at ``p_final`` (walked and
    error nan unless ``finite``, the final state): along ``fwd``, or along the chord of the planned displacement
    of a turning plan."""
    p0 = table.position[0]
    if table.heading != 0.0:  # along the chord of the planned displacement
        Rc, sc = table.period_motion(cycles)
        p_end = Rc @ p0 + sc
        chord = (p_end - p0) - ((p_end - p0) @ up) * up
        direction = chord / max(float(np.linalg.norm(chord)), 1e-300)
        planned = float(np.linalg.norm(chord))
        walked = float((p_final - p0) @ direction) if finite else float("nan")
    else:
        p_end = table.position[0] + cycles * table.shift
        walked = float((p_final - p0) @ fwd) if finite else float("nan")
        planned = float((p_end - p0) @ fwd)
    e_end = p_final - p_end
    pos_err = float(np.linalg.norm(e_end - (e_end @ up) * up)) if finite else float("nan")
    return planned, walked, pos_err


def _nanmax(v) -> float:
    """The largest absolute finite value of ``v``, nan if none is finite."""
    return float(np.nanmax(np.abs(v))) if np.any(np.isfinite(v)) else float("nan")


def replay(result, cycles: int = 2, *, kp: float | None = None, kd: float | None = None,
           effort_limited: bool = False, rate: float = 1000.0, table: PlanTable | None = None,
           sim: SimModel | None = None) -> Replay:
    """Simulate the periodic plan of ``result`` in MuJoCo for ``cycles`` periods.

    Parameters
    ----------
    result : Result
        A solved result with its plan record.
    cycles : int >= 1
    kp, kd : float, optional
        Revolute-joint stiffness [N m/rad] and damping [N m s/rad]; see :func:`default_gains`.
    effort_limited : bool
        Clamp the motors to the joints' effort limits (when the model is built here).
    rate : float
        Rate [Hz] at which the plan is evaluated (:class:`PlanTable`).
    table, sim : optional
        A precomputed table and model (to replay one plan with several gains).

    Returns
    -------
    Replay
        Its report holds ``planned_distance``, ``walked_distance`` [m] along the program's forward direction
        (turning: along the planned displacement) and their ratio ``distance_ratio``, ``planned_heading``,
        ``walked_heading`` [rad] (the turn about ``up``), ``heading_error`` (walked minus planned) and
        ``heading_ratio`` (nan without a planned turn), ``position_error`` [m] (horizontal distance of the final
        body origin from the plan's), ``max_height_error``, ``max_track_error`` [m],
        ``max_attitude_error``, ``max_tilt`` [rad], ``max_slip`` (``value`` [m], ``leg``, ``time``),
        ``pd_share`` (RMS of the PD torques over RMS of the motor torques, all joints and steps),
        ``pd_share_per_cycle`` (the same, period by period), ``body_error_per_cycle`` [m] (the largest distance
        of the body origin from the plan's in each period) and ``error_growth_per_cycle`` (the geometric mean
        ratio of consecutive periods' body errors: how fast the replay leaves the plan),
        ``fell``/``fell_at``, ``success`` (no fall, distance ratio >= 0.9 unless the plan turns on the spot,
        heading ratio >= 0.9 when it turns), the gains and settings.
    """
    mujoco = require_mujoco()
    program, mu, sim, table = _replay_inputs(result, cycles, effort_limited, rate, table, sim)
    up, fwd = sim.up, np.asarray(program.forward, float)
    L = _leg_length(sim, table)
    kp_a, kd_a, kp_r, kd_r = default_gains(result.machine, L, kp, kd)
    d = mujoco.MjData(sim.model)
    d.qpos[:] = sim.qpos(table.position[0], matrix_to_rpy(table.rotation[0]), table.q[0])
    d.qvel[:] = sim.qvel(matrix_to_rpy(table.rotation[0]), table.velocity[0],
                         _omega0(result), table.dq[0])
    run = _step(mujoco, sim, d, result, program, table, cycles, kp_a, kd_a)
    finite = bool(np.all(np.isfinite(d.qpos)))
    turning = table.heading != 0.0
    planned, walked, pos_err = _distances(table, cycles, up, fwd, d.qpos[0:3], finite)
    ratio = walked / planned if abs(planned) > 1e-12 else float("nan")
    planned_turn = float(cycles * table.heading)
    walked_turn = run.heading if finite and run.fell_at is None else float("nan")
    turn_ratio = walked_turn / planned_turn if turning else float("nan")
    series = run.series
    report = {
        "cycles": int(cycles), "duration": float(cycles * table.period), "timestep": float(table.dt),
        "plan_rate": float(rate), "kp": kp_r, "kd": kd_r, "leg_length": L,
        "effort_limited": bool(np.any(sim.model.actuator_forcelimited)),
        "mu": float(mu), "planned_distance": planned, "walked_distance": walked, "distance_ratio": ratio,
        "planned_heading": planned_turn, "walked_heading": walked_turn, "heading_error": walked_turn - planned_turn,
        "heading_ratio": turn_ratio, "position_error": pos_err,
        "max_height_error": _nanmax(series[:, 0]), "max_track_error": _nanmax(series[:, 1]),
        "max_attitude_error": _nanmax(series[:, 2]), "max_tilt": _nanmax(series[:, 3]),
        "max_slip": {"value": run.slip[0], "leg": run.slip[1], "time": run.slip[2]},
        "pd_share": (math.sqrt(run.pd2_cycle.sum() / run.tot2_cycle.sum()) if run.tot2_cycle.sum() > 0
                     else float("nan")),
        "pd_share_per_cycle": [math.sqrt(a / b) if b > 0 else float("nan")
                               for a, b in zip(run.pd2_cycle, run.tot2_cycle)],
        "body_error_per_cycle": [float(v) for v in run.error_cycle],
        "error_growth_per_cycle": _growth(run.error_cycle),
        "fell": run.fell_at is not None, "fell_at": run.fell_at,
    }
    on_spot = turning and float(program.speed) == 0.0  # no distance to walk: judged by the turn
    distance_ok = on_spot or (math.isfinite(ratio) and ratio >= 0.9)
    turn_ok = not turning or (math.isfinite(turn_ratio) and turn_ratio >= 0.9)
    report["success"] = bool(not report["fell"] and distance_ok and turn_ok)
    return Replay(time=run.times, height_error=series[:, 0], track_error=series[:, 1],
                  attitude_error=series[:, 2], tilt=series[:, 3], slip=series[:, 4], report=report)


def _growth(errors) -> float:
    """The geometric mean of the ratios of consecutive periods' largest body errors (nan for fewer than two
    periods): above 1, the replay drifts from the plan by that factor every period (an open-loop instability the
    weak PD does not hold, whatever the plan's accuracy); near 1, it tracks it."""
    e = np.asarray(errors, float)
    if e.size < 2 or not np.all(np.isfinite(e) & (e > 0)):
        return float("nan")
    return float(np.exp(np.mean(np.log(e[1:] / e[:-1]))))


def _omega0(result) -> np.ndarray:
    """The planned angular velocity at the plan's start (world)."""
    return np.asarray(result.base_angular_velocity[0], float)


#: Files written by :func:`save_replay`.
REPORT_FILE, PLOT_FILE = "simulation.json", "tracking.png"


def _atomic(path, write):
    import os
    import uuid

    tmp = path.parent / f".{path.name}.{uuid.uuid4().hex[:12]}.part"
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except OSError:
            pass
        raise


def save_replay(rep: Replay, directory, extra: dict | None = None):
    """Write ``simulation.json`` (the report, plus ``extra``) and ``tracking.png`` (:meth:`Replay.figure`)
    into ``directory`` (created if needed), each file atomically.

    Returns
    -------
    Path
        The directory.
    """
    import json
    from pathlib import Path

    from ..results.files import jsonable

    out = Path(directory)
    try:
        out.mkdir(parents=True, exist_ok=True)
        doc = jsonable({**rep.report, **(extra or {})}, "simulation")
        text = json.dumps(doc, indent=2, allow_nan=False) + "\n"
        _atomic(out / REPORT_FILE, lambda p: p.write_text(text, encoding="utf-8"))
        fig = rep.figure()
        _atomic(out / PLOT_FILE, lambda p: fig.savefig(p, dpi=100, format="png"))
    except OSError as e:
        raise GaitoptError(f"cannot write the simulation report ({e.strerror})", file=out) from None
    return out
