"""Gait programs: the periodic program built from the numbers of a gait (:class:`GaitParameters`, in
:mod:`gaitopt.gait.parameters`), a contact schedule and the ground (:class:`GaitProgram`,
:func:`make_program`): nominal body motion, footholds and swing-foot motion. The conventions are those of
:mod:`gaitopt.gait`.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, NamedTuple

import numpy as np

from .checks import check_feet, check_names, check_offsets
from ..errors import GaitError
from .parameters import GaitParameters  # noqa: F401 (gaitopt.gait.program.GaitParameters)
from .phases import PhaseTable, pattern
from .schedule import ContactSchedule, NodeGrid
from .swing import LegPlan, leg_excursion, leg_runs_at, plan_leg
from .turning import ArcMotion, about_up
from .vertical import vertical_motion, vertical_profile
from .ground import body_lift, check_swing_clearance, foot_lift
from .motion import BodyMotion, Ramped, Straight
from .terrain import Flat, Terrain
from .startstop import SpeedProfile

if TYPE_CHECKING:  # annotations only
    from .sequence import Sequence

#: The default of a field that ``GaitProgram.__post_init__`` fills in.
_FILLED: Any = None


# --- programs ------------------------------------------------------------------------------

class Foothold(NamedTuple):
    """Where a stance foot stays: leg name, stance interval ``[t_start, t_end)`` [s], position (3,) [m]."""

    leg: str
    t_start: float
    t_end: float
    position: np.ndarray


@dataclass(frozen=True, eq=False)
class GaitProgram:
    """A periodic gait program: contact schedule, footholds, body and swing-foot motion.

    Build it with :func:`make_program` or :meth:`from_pattern`.

    Parameters
    ----------
    schedule : ContactSchedule
        Legs in the machine's order; its period must equal ``params.cycle_time``.
    params : GaitParameters
        Resolved on construction (``up``, ``body_height``).
    table : PhaseTable, optional
        The table the schedule came from, kept for reference.

    Notes
    -----
    - Body: ``p_b(t) = body_height up + v t forward + z(t) up``, identity
      attitude; turning (``yaw_rate`` w != 0), ``body_height up + P(t) + z(t) up``
      on the arc of :mod:`gaitopt.gait.turning` with the attitude ``R(t)``, the
      rotation by ``w t`` about ``up``. ``z = 0`` without flight phases (no leg
      down). In a flight
      phase of duration tau the body is ballistic, ``z'' = -|g|`` exactly, from
      ``z = 0`` at lift-off to ``z = 0`` at touch-down (apex ``|g| tau^2 / 8``);
      between flights, while some leg stands, ``z`` is the quintic matching
      the flights' position, velocity and acceleration at both ends, so the
      body's acceleration is continuous (the ground force starts and ends at
      zero). The nominal body is the body origin: the optimiser imposes the
      exact conditions on the whole machine.
    - Footholds: for every stance interval ``[t_td, t_lo)`` of leg j the foot
      stays at ``F = n_j + v t_mid forward`` with ``t_mid = (t_td + t_lo) / 2`` and
      ``n_j`` the horizontal part of the nominal foot position (on the ground
      plane), so the stance foot sweeps symmetrically about its nominal place
      relative to the body. Turning: ``F = R(t_mid) h_j + P(t_mid)``, the
      nominal body pose at mid-stance applied to the home point ``h_j = n_j +
      body_height up`` (the same for w = 0).
    - Swing: from the foothold it leaves to the next one, by the profile of
      :mod:`gaitopt.gait.swing` (zero velocity and acceleration at both ends,
      clearance exactly ``step_height`` at mid-swing).
    - Periodic for all t: ``pos(t + T) = pos(t) + L forward``; turning,
      ``pos(t + T) = R(T) pos(t) + P(T)`` (:meth:`cycle_motion`).
    - The body's horizontal motion is one object of :mod:`gaitopt.gait.motion` (:attr:`motion`):
      :class:`~gaitopt.gait.motion.Straight`, :class:`~gaitopt.gait.turning.ArcMotion` or, for a start, a
      stop or a sequence, :class:`~gaitopt.gait.motion.Ramped`; every method below asks it rather than
      the parameters what the body does.
    """

    schedule: ContactSchedule
    params: GaitParameters
    table: PhaseTable | None = None
    #: The ground (:mod:`gaitopt.gait.terrain`; :mod:`gaitopt.gait.ground` for what it changes); None: flat.
    terrain: Terrain = _FILLED
    #: Moves of single footholds, ``((leg, run, (x, y, z)), ...)`` [m]: the stance run ``run`` of
    #: ``leg.runs`` (counted over one cycle from the leg's first lift-off) holds the foot that much away from
    #: its nominal place, in every cycle (turned with the program when it turns); the swings to and from it
    #: follow. Periodic programs only (what :func:`gaitopt.optimize.freedom.fixed_program` writes).
    foothold_offsets: tuple = ()
    #: A gait sequence's speed profile (:class:`gaitopt.gait.sequence.Sequence`, built by
    #: :func:`gaitopt.gait.sequence.make_sequence`): the schedule then covers the whole horizon as one cycle.
    sequence: Sequence | None = None
    _plans: tuple = field(init=False, repr=False)
    _vertical: tuple = field(init=False, repr=False)
    _motion: BodyMotion = field(init=False, repr=False, default=None)
    _rise: float = field(init=False, repr=False, default=0.0)

    def __post_init__(self):
        if not isinstance(self.schedule, ContactSchedule):
            raise GaitError("schedule must be a ContactSchedule", key="gait.phases")
        p = self.params.resolved()
        object.__setattr__(self, "params", p)
        N, T = self.schedule.n_legs, p.cycle_time
        check_feet(p.nominal_feet, N)
        if abs(self.schedule.period - T) > 1e-9 * T:
            raise GaitError(f"the schedule lasts {self.schedule.period:.9g} s but cycle_time is {T:.9g} s",
                            key="gait.cycle_time")
        duty = self.schedule.duty_factors()
        if p.duty_factor is not None and np.any(np.abs(duty - p.duty_factor) > 1e-9):
            bad = [f"{n} {d:.6g}" for n, d in zip(self.schedule.leg_names, duty) if abs(d - p.duty_factor) > 1e-9]
            raise GaitError(f"duty factor {p.duty_factor:.6g} does not match the schedule's ({', '.join(bad)})",
                            key="gait.duty_factor")
        object.__setattr__(self, "_motion", self._make_motion(p))
        object.__setattr__(self, "foothold_offsets", check_offsets(self.foothold_offsets, self.schedule, p.start))
        object.__setattr__(self, "_plans", tuple(self._plan(j) for j in range(N)))
        object.__setattr__(self, "_vertical", vertical_profile(self.schedule, p.gravity))
        if not self._motion.periodic:
            if self.flight_phases:
                raise GaitError("a gait with flight phases cannot start or stop at rest yet", key="gait.start")
            if self.sequence is not None:  # a gait sequence: its own speed profile (gaitopt.gait.sequence)
                if p.start == "periodic" or p.yaw_rate != 0.0:
                    raise GaitError("a gait sequence starts and stops (\"rest\" or \"free\") and walks straight",
                                    key="gait.start")
            elif p.start == "rest" and p.stop == "rest" and p.n_cycles < 2:
                raise GaitError(f"starting and stopping at rest needs at least 2 cycles (one to speed up, one to "
                                f"slow down), got {p.n_cycles}", key="gait.n_cycles")
        if self.terrain is None:
            object.__setattr__(self, "terrain", Flat(up=tuple(self.up)))
        elif not isinstance(self.terrain, Terrain):
            raise GaitError(f"terrain must be a Terrain, got {type(self.terrain).__name__}", key="terrain")
        elif np.abs(np.asarray(self.terrain.up) - self.up).max() > 1e-9:
            raise GaitError(f"the terrain's up {list(self.terrain.up)} is not the gait's {self.up.tolist()}",
                            key="terrain.up")
        if not self.terrain.plain:  # nothing to check on the plain ground
            self._check_terrain()

    def _make_motion(self, p) -> BodyMotion:
        """The body's horizontal motion of the resolved parameters ``p`` (and the sequence)."""
        forward, up = np.array(p.forward), np.array(p.up)
        layout = Straight(p.speed, p.stride, forward)  # the footholds' layout of a start, a stop or a sequence
        if self.sequence is not None:
            return Ramped(self.sequence, layout)
        if p.start != "periodic":
            return Ramped(SpeedProfile(p.speed, p.cycle_time, p.n_cycles, p.start, p.stop), layout)
        if p.yaw_rate != 0.0:
            return ArcMotion(p.speed, p.yaw_rate, forward, up, p.cycle_time)
        return layout

    @property
    def motion(self) -> BodyMotion:
        """The body's horizontal motion (:mod:`gaitopt.gait.motion`): :class:`~gaitopt.gait.motion.Ramped` for a
        sequence (its :class:`~gaitopt.gait.sequence.Sequence`) or a start or a stop
        (:class:`~gaitopt.gait.startstop.SpeedProfile`), :class:`~gaitopt.gait.turning.ArcMotion` when it turns,
        else :class:`~gaitopt.gait.motion.Straight`."""
        return self._motion

    def _check_terrain(self) -> None:
        """The rise of the terrain over a cycle (:meth:`gaitopt.gait.terrain.Terrain.cycle_rise`), footholds off
        a step's edge, swings above the ground."""
        flat, moved = [], []
        for j, plan in enumerate(self._plans):
            for r, (_, _, s) in enumerate(plan.runs):
                if s and plan.mode == "cyclic":
                    F = plan.run_feet[r, 0]
                    flat.append((j, F))
                    moved.append((j, self._motion.transform(1, F)))
        if self.periodic:  # a start or a stop need not meet the ground it left
            object.__setattr__(self, "_rise", self.terrain.cycle_rise(self.leg_names, flat, moved))
        for f in self.footholds:
            self.terrain.check_foothold(f.position, f.leg, f.t_start)
        check_swing_clearance(self.terrain, self)

    # -- construction helpers --------------------------------------------------------------
    @classmethod
    def from_pattern(cls, machine_or_leg_names, name: str, params: GaitParameters, *, layout=None) -> "GaitProgram":
        """The program of a standard pattern (see :func:`pattern`) for a machine or list of leg names."""
        return make_program(machine_or_leg_names, name, params, layout=layout)

    def _plan(self, j) -> LegPlan:
        sch, p = self.schedule, self.params
        runs = sch.leg_runs(j)
        if len(runs) == 1 and runs[0][2] and (abs(p.stride) > 0 or p.yaw_rate != 0.0):
            raise GaitError(f"leg '{sch.leg_names[j]}' stands for the whole cycle and cannot follow the body "
                            f"moving {p.stride:.6g} m and turning {p.yaw_rate * p.cycle_time:.6g} rad per cycle",
                            key="gait.phases")
        home = self.nominal_feet_body[j] + p.body_height * self.up
        moves = {r: np.array(v) for leg, r, v in self.foothold_offsets if leg == sch.leg_names[j]}
        return plan_leg(runs, sch.boundaries, home, self._motion, moves)

    # -- numbers ---------------------------------------------------------------------------------
    @property
    def leg_names(self) -> tuple:
        return self.schedule.leg_names

    @property
    def n_legs(self) -> int:
        return self.schedule.n_legs

    @property
    def cycle_time(self) -> float:
        """T [s]."""
        return self.params.cycle_time

    period = cycle_time

    @property
    def n_cycles(self) -> int:
        return self.params.n_cycles

    @property
    def duration(self) -> float:
        """``n_cycles * T`` [s]."""
        return self.n_cycles * self.cycle_time

    @property
    def stride(self) -> float:
        """L [m], foot and body travel per cycle."""
        return self.params.stride

    @property
    def stride_vector(self) -> np.ndarray:
        """``L forward`` (3,) [m]: the shift of every position after one cycle; turning, the body origin's
        displacement ``P(T)`` over a cycle (positions move by :meth:`cycle_motion`)."""
        return self._motion.cycle(1)[1] + self._rise * self.up

    @property
    def yaw_rate(self) -> float:
        """w [rad/s] about ``up`` (0: straight)."""
        return self.params.yaw_rate

    @property
    def turning(self) -> bool:
        """Whether the program turns (``yaw_rate != 0``)."""
        return self._motion.turning

    @property
    def angular_velocity(self) -> np.ndarray:
        """The nominal body's angular velocity ``w up`` (3,) [rad/s], world frame, constant."""
        return self.yaw_rate * self.up

    def cycle_motion(self, cycles=1):
        """The rigid motion of the world carrying the program's instant t to ``t + cycles T``.

        Returns
        -------
        R : ndarray (3, 3)
            Rotation by ``w cycles T`` about ``up`` (identity when straight).
        shift : ndarray (3,)
            [m]: a position ``x`` becomes ``R x + shift`` (``cycles L forward`` when straight).
        """
        rise = cycles * self._rise * self.up  # a terrain climbed with the cycle
        R, shift = self._motion.cycle(cycles)
        return R, shift + rise

    @property
    def speed(self) -> float:
        return self.params.speed

    @property
    def up(self) -> np.ndarray:
        return np.array(self.params.up)

    @property
    def forward(self) -> np.ndarray:
        return np.array(self.params.forward)

    @property
    def body_height(self) -> float:
        return self.params.body_height

    @property
    def step_height(self) -> float:
        return self.params.step_height

    @property
    def nominal_feet_body(self) -> np.ndarray:
        """Nominal feet used by the program, body frame, (N, 3) [m]: the given ones projected
        horizontally and put ``body_height`` below the body."""
        u = self.up
        f = np.asarray(self.params.nominal_feet)
        return f - np.outer(f @ u, u) - self.body_height * u

    # -- motion ----------------------------------------------------------------------------------
    def body_motion(self, t):
        """Nominal body position, velocity and acceleration, each ``t.shape + (3,)`` [m, m/s, m/s^2].

        The horizontal part is the body motion's (:meth:`gaitopt.gait.motion.BodyMotion.offset`: straight, on the
        arc of :mod:`gaitopt.gait.turning`, or ramped); ballistic in flight phases; lifted by the terrain
        (see the class notes)."""
        t = np.asarray(t, dtype=float)
        z, dz, ddz = vertical_motion(self._vertical, t, self.cycle_time)
        u = self.up
        o, do, ddo = self._body_lift(t)
        z, dz, ddz = z + o, dz + do, ddz + ddo
        P, V, A = self._motion.offset(t)
        return self.body_height * u + P + z[..., None] * u, V + dz[..., None] * u, A + ddz[..., None] * u

    def _body_lift(self, t):
        """The terrain's lift of the nominal body and its rates (:func:`gaitopt.gait.ground.body_lift`)."""
        n = self.nominal_feet_body + self.body_height * self.up  # the nominal foot points, on the flat ground
        return body_lift(self.terrain, self._motion, n, np.asarray(t, dtype=float))

    def body_height_offset(self, t) -> np.ndarray:
        """The terrain's lift [m] of the nominal body at ``t`` (its height bounds move with it); 0 on flat
        ground."""
        return self._body_lift(t)[0]

    def foot_normals(self, t) -> np.ndarray:
        """The unit ground normal under each foot, ``t.shape + (N, 3)`` (at the foothold in stance, at the
        one it reaches while swinging); ``up`` on flat ground."""
        t = np.asarray(t, dtype=float)
        cyc, local, phase = self.schedule.locate(t.reshape(-1))
        return foot_lift(self.terrain, self._plans, cyc, local, phase)[3].reshape(
            t.shape + (self.n_legs, 3))

    def body_heading(self, t) -> np.ndarray:
        """The nominal heading ``psi(t) = w t`` [rad] about ``up``, shape of ``t``."""
        return self.yaw_rate * np.asarray(t, dtype=float)

    def body_attitude(self, t) -> np.ndarray:
        """The nominal attitude, the rotation by ``psi(t)`` about ``up``, ``t.shape + (3, 3)`` (identity straight)."""
        return about_up(self.up, self.body_heading(t))

    @property
    def flight_phases(self) -> tuple:
        """``(t_start, t_end)`` [s] of every flight (no leg down) of one cycle; a flight may end after T."""
        starts, ends, flight, _ = self._vertical
        return tuple((float(a), float(e)) for a, e, f in zip(starts, ends, flight) if f)

    def stance_at(self, t) -> np.ndarray:
        """Stance mask, ``t.shape + (N,)`` bool (see :meth:`ContactSchedule.stance_at`)."""
        return self.schedule.stance_at(t)

    def foot_motion(self, t):
        """Foot positions, velocities, accelerations and stance mask in the world frame.

        Parameters
        ----------
        t : float or array_like
            Time(s) [s]; any real value (the program is periodic).

        Returns
        -------
        pos, vel, acc : ndarray, shape ``t.shape + (N, 3)``
            [m], [m/s], [m/s^2]. A stance foot has zero velocity and acceleration.
        stance : ndarray of bool, shape ``t.shape + (N,)``
        """
        t = np.asarray(t, dtype=float)
        tf = t.reshape(-1)
        cyc, local, phase = self.schedule.locate(tf)
        K, N = tf.size, self.n_legs
        pos, vel, acc = np.zeros((K, N, 3)), np.zeros((K, N, 3)), np.zeros((K, N, 3))
        stance = self.schedule.mask_array[phase]
        for j, plan in enumerate(self._plans):  # on the flat ground, as the body motion moves the feet
            pos[:, j], vel[:, j], acc[:, j] = self._motion.leg_motion(plan, tf, cyc, local, phase, self.step_height,
                                                                       self.up)
        lift, dlift, ddlift, _ = foot_lift(self.terrain, self._plans, cyc, local, phase)  # zero on flat ground
        pos, vel, acc = pos + lift[..., None] * self.up, vel + dlift[..., None] * self.up, \
            acc + ddlift[..., None] * self.up
        shape = t.shape
        return (pos.reshape(shape + (N, 3)), vel.reshape(shape + (N, 3)), acc.reshape(shape + (N, 3)),
                stance.reshape(shape + (N,)))

    @property
    def periodic(self) -> bool:
        """Whether the program repeats (``start = stop = "periodic"``) rather than starting or ending at rest
        or free."""
        return self._motion.periodic

    @property
    def boundary(self) -> tuple:
        """``(start, stop)``: what the program does at its ends (:mod:`gaitopt.gait.startstop`)."""
        return self.params.start, self.params.stop

    def run_foothold(self, leg: str, run: int) -> np.ndarray:
        """The foothold (3,) [m] of stance run ``run`` of ``leg`` (:meth:`ContactSchedule.leg_runs`), cycle 0,
        on the flat ground."""
        return self._plans[self.leg_names.index(leg)].run_feet[run, 0].copy()

    def swing_state(self, t):
        """Where every leg is in its run at times ``t`` (K,): ``swing`` (K, N) bool, the normalised swing time
        ``tau`` and swing duration (K, N) [s] (0 and 1 in stance), and the footholds the run leaves and reaches
        (K, N, 3) [m] on the program's flat ground (equal in stance; NaN for a leg that never stands)."""
        t = np.asarray(t, dtype=float).reshape(-1)
        cyc, local, phase = self.schedule.locate(t)
        out = [leg_runs_at(plan, cyc, local, phase) for plan in self._plans]
        return tuple(np.stack([o[i] for o in out], axis=1) for i in range(5))

    def feet_in_body(self, t):
        """Foot motion relative to the nominal body, in body axes (= world axes at identity attitude; turning,
        the derivatives of ``R(t)^T (p_foot - p_b)``).

        Returns
        -------
        pos, vel, acc : ndarray, shape ``t.shape + (N, 3)``
        stance : ndarray of bool, shape ``t.shape + (N,)``
        """
        pos, vel, acc, stance = self.foot_motion(t)
        bp, bv, ba = self.body_motion(t)
        r, dr, ddr = pos - bp[..., None, :], vel - bv[..., None, :], acc - ba[..., None, :]
        return (*self._motion.to_body(np.asarray(t, dtype=float), r, dr, ddr), stance)

    @property
    def footholds(self) -> tuple:
        """Every stance interval overlapping ``[0, duration]``, as :class:`Foothold`, sorted by time.

        The first interval of a leg standing at t = 0 starts before 0.
        """
        out = []
        T, D = self.cycle_time, self.duration
        for name, plan in zip(self.leg_names, self._plans):
            if plan.mode == "stance":
                F = plan.feet[0, 0]
                out.append(Foothold(name, 0.0, D, F + self.terrain.height(F) * self.up))
                continue
            if plan.mode == "air":
                continue
            for r, (a, e, s) in enumerate(plan.runs):
                if not s:
                    continue
                for c in range(-1, self.n_cycles + 1):
                    t0, t1 = a + c * T, e + c * T
                    if t1 > 1e-12 * T and t0 < D - 1e-12 * T:
                        F = self._motion.remap(self._motion.transform(c, plan.run_feet[r, 0]), plan.home)
                        out.append(Foothold(name, t0, t1, F + self.terrain.height(F) * self.up))
        return tuple(sorted(out, key=lambda f: (f.t_start, self.leg_names.index(f.leg))))

    def max_foot_excursion(self) -> float:
        """Largest distance [m] of a foot from its nominal position relative to the body over the program.

        Covers footholds over their whole stance and every point of every swing
        (found exactly: the squared distance along a swing is a polynomial).
        """
        homes = self.nominal_feet_body + self.body_height * self.up
        return max(leg_excursion(plan, home, self.step_height, self.up) for plan, home in zip(self._plans, homes))

    def node_times(self, nodes_per_phase: int, n_cycles: int | None = None, *,
                   key="solver.nodes_per_phase", spacing: str = "uniform") -> NodeGrid:
        """Multiple-shooting grid over ``n_cycles`` cycles (default: the program's).

        See :meth:`ContactSchedule.node_times`; phase boundaries are grid points.
        """
        return self.schedule.node_times(nodes_per_phase, self.n_cycles if n_cycles is None else n_cycles, key=key,
                                        spacing=spacing)


def make_program(machine_leg_names, table, params: GaitParameters, *, layout=None) -> GaitProgram:
    """Build a :class:`GaitProgram`.

    Parameters
    ----------
    machine_leg_names : Machine or sequence of str
        The legs, in the machine's order. With a :class:`gaitopt.machine.model.Machine`
        and ``params.up`` None, ``up = -gravity / |gravity|``.
    table : str, PhaseTable or ContactSchedule
        A pattern name (see :func:`pattern`; the layout is inferred from
        ``params.nominal_feet`` unless ``layout`` is given), a phase table, or an
        explicit schedule (its period must equal ``params.cycle_time``). Its legs
        are put in the machine's order.
    params : GaitParameters
    layout : dict, optional
        Passed to :func:`pattern`.

    Returns
    -------
    GaitProgram
    """
    if not isinstance(params, GaitParameters):
        raise GaitError("params must be GaitParameters", key="gait")
    up = grav = None
    if hasattr(machine_leg_names, "leg_names") and hasattr(machine_leg_names, "gravity"):
        up = -np.asarray(machine_leg_names.gravity, dtype=float)
        grav = float(np.linalg.norm(up))
        names = tuple(machine_leg_names.leg_names)
        if params.up is None and not (np.all(np.isfinite(up)) and grav > 0):
            # the program's vertical is -gravity / |gravity|: the machine's gravity is what is wrong
            raise GaitError(f"gravity {[float(v) for v in -up]} m/s^2 gives no vertical: a gait program needs "
                            "gravity (e.g. [0, 0, -9.81]), whose opposite is up", key="machine.gravity")
    else:
        names = check_names(machine_leg_names)
    check_feet(params.nominal_feet, len(names))  # one row per leg, before anything is derived from them
    p = params.resolved(up, grav)
    src = None
    if isinstance(table, str):
        table = pattern(table, names, p.duty_factor, layout=layout, nominal_feet=p.nominal_feet,
                        forward=p.forward, up=p.up)
    if isinstance(table, PhaseTable):
        src = table
        if p.duty_factor is not None and abs(p.duty_factor - table.duty_factor) > 1e-12:
            raise GaitError(f"duty factor {p.duty_factor:.6g} differs from the phase table's "
                            f"{table.duty_factor:.6g}", key="gait.duty_factor")
        schedule = ContactSchedule.from_table(table, p.cycle_time)
    elif isinstance(table, ContactSchedule):
        schedule = table
    else:
        raise GaitError(f"gait must be a pattern name, PhaseTable or ContactSchedule, got {type(table).__name__}",
                        key="gait.pattern")
    return GaitProgram(schedule.reordered(names), p, src)
