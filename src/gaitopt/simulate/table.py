"""The plan tabulated for a simulation: :class:`PlanTable`.

Every shooting interval ``[t_k, t_k+1)`` of one period of the plan is cut into ``n_k`` equal sub-steps of at
most ``1 / rate`` seconds; :meth:`gaitopt.results.result.Result.sample` evaluates the plan at their ends (the
last end of the interval as its left limit, ``t_k+1 - 1e-9 s``, so that it still belongs to the interval's
stance set). Between two rows of one interval the joints follow the quintic that matches positions, rates
and accelerations at both rows, and the driving forces and body targets are linear; nothing is ever
interpolated across the end of an interval (where the body accelerations and the stance set may jump).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..conventions import rpy_to_matrix
from ..errors import GaitoptError

__all__ = ["PlanTable", "quintic"]

_LEFT_LIMIT = 1e-9  # s before the end of an interval: its left limit


def quintic(u, delta, q0, v0, a0, q1, v1, a1):
    """Quintic Hermite interpolation on ``[0, delta]`` at ``u = s / delta``: (position, rate).

    ``u`` has shape (T,); the end values (T, ...) broadcast against ``u[:, None, None]``.
    """
    u = np.asarray(u, float).reshape((-1,) + (1,) * (np.ndim(q0) - 1))
    u2, u3, u4, u5 = u * u, u ** 3, u ** 4, u ** 5
    h = [1 - 10 * u3 + 15 * u4 - 6 * u5, u - 6 * u3 + 8 * u4 - 3 * u5, 0.5 * u2 - 1.5 * u3 + 1.5 * u4 - 0.5 * u5,
         0.5 * u3 - u4 + 0.5 * u5, -4 * u3 + 7 * u4 - 3 * u5, 10 * u3 - 15 * u4 + 6 * u5]
    d = [-30 * u2 + 60 * u3 - 30 * u4, 1 - 18 * u2 + 32 * u3 - 15 * u4, u - 4.5 * u2 + 6 * u3 - 2.5 * u4,
         1.5 * u2 - 4 * u3 + 2.5 * u4, -12 * u2 + 28 * u3 - 15 * u4, 30 * u2 - 60 * u3 + 30 * u4]
    terms = [q0, delta * v0, delta ** 2 * a0, delta ** 2 * a1, delta * v1, q1]
    pos = sum(hi * ti for hi, ti in zip(h, terms))
    vel = sum(di * ti for di, ti in zip(d, terms)) / delta
    return pos, vel


@dataclass(frozen=True, eq=False)
class PlanTable:
    """The plan of one period at the simulation's instants ``j * dt``, ``j = 0 .. n - 1``.

    Attributes
    ----------
    period : float
        Duration of the plan [s] (it repeats, turned by ``turn`` and shifted by ``shift``).
    shift : (3,) m
        Displacement of every position after one period (the program's stride vector times its cycles;
        a turning program's: a position ``x`` of one period is ``turn x + shift`` in the next).
    dt : float
        Simulation time step [s]; ``period / dt`` is an integer ``n``.
    gdf, q, dq : (n, N, 3)
        Planned driving forces and joint motion.
    position, velocity : (n, 3)
        Planned body origin position [m] and velocity [m/s].
    rotation : (n, 3, 3)
        Planned body attitude.
    stance : (n, N) bool
    foot : (n, N, 3) m
        Planned feet.
    turn : (3, 3), optional
        Rotation of every position, vector and attitude after one period: a turning program's turn over its
        cycles about the vertical; None: the identity (straight).
    heading : float
        The turn [rad] about the vertical over one period (0 straight).
    """

    period: float
    shift: np.ndarray
    dt: float
    gdf: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    rotation: np.ndarray
    stance: np.ndarray
    foot: np.ndarray
    turn: np.ndarray = None
    heading: float = 0.0

    def __post_init__(self):
        if self.turn is None:
            object.__setattr__(self, "turn", np.eye(3))

    @property
    def n_steps(self) -> int:
        return self.gdf.shape[0]

    def period_motion(self, c: int):
        """The rigid motion of ``c`` periods: ``(R, s)`` with a position ``x`` of the first period at
        ``R x + s`` in period ``c`` (``R = turn^c``)."""
        R, sh = np.eye(3), np.zeros(3)
        for _ in range(int(c)):
            R, sh = self.turn @ R, self.turn @ sh + self.shift
        return R, sh

    @classmethod
    def from_result(cls, result, dt: float, rate: float = 1000.0) -> "PlanTable":
        """Tabulate ``result`` for a simulation with time step ``dt`` [s], evaluating the plan at ``rate`` [Hz].

        Raises
        ------
        GaitoptError
            The result has no plan record, or its duration is not a multiple of ``dt`` (within 1e-9 relative).
        """
        from ..gait.serialize import program_from_dict

        rec = result.summary.get("plan")
        if not isinstance(rec, dict) or "program" not in rec:
            raise GaitoptError("this result carries no plan record (summary.json 'plan'); solve it again",
                               key="plan")
        program = program_from_dict(rec["program"])
        t = result.time
        period = float(t[-1] - t[0])
        n = int(round(period / dt))
        if n < 1 or abs(n * dt - period) > 1e-9 * period:
            raise GaitoptError(f"the plan lasts {period:.9g} s, not a multiple of the time step {dt:.3g} s")
        if abs(program.duration - period) > 1e-9 * max(period, 1.0):
            raise GaitoptError(f"the plan lasts {period:.9g} s but its program {program.duration:.9g} s; "
                               "only a whole periodic program can be repeated")
        if not rate > 0:
            raise GaitoptError(f"the plan's sampling rate must be > 0 Hz, got {rate!r}")
        times, owner = [], []
        for k in range(len(t) - 1):
            h = t[k + 1] - t[k]
            if h <= 0:
                continue
            m = max(1, int(np.ceil(h * rate - 1e-9)))
            row = list(t[k] + h * np.arange(m) / m) + [t[k + 1] - min(_LEFT_LIMIT, h / 4)]
            times.extend(row)
            owner.extend([k] * len(row))
        times, owner = np.array(times), np.array(owner)
        try:
            plan = result.sample(times)
        except GaitoptError as e:
            raise GaitoptError(f"the plan cannot be evaluated between its nodes for the simulation: {e}") from None
        # the simulation instants: which interval, which sub-step, where in it
        sim_t = t[0] + dt * np.arange(n)
        k = np.clip(np.searchsorted(t, sim_t + 1e-12 * max(1.0, period), side="right") - 1, 0, len(t) - 2)
        first = np.searchsorted(owner, k, side="left")
        count = np.searchsorted(owner, k, side="right") - first - 1  # sub-steps of the interval
        h = t[k + 1] - t[k]
        delta = h / count
        x = np.clip((sim_t - t[k]) / delta, 0.0, None)
        i = np.minimum(np.floor(x + 1e-9).astype(int), count - 1)
        u = np.clip(x - i, 0.0, 1.0)
        a, b = first + i, first + i + 1
        lin = lambda arr: arr[a] + (arr[b] - arr[a]) * u.reshape((-1,) + (1,) * (arr.ndim - 1))
        dl = delta.reshape(-1, 1, 1)
        q, dq = quintic(u, dl, plan.q[a], plan.dq[a], plan.ddq[a], plan.q[b], plan.dq[b], plan.ddq[b])
        rpy = lin(plan.base_rpy)
        shift = np.asarray(program.stride_vector, float) * program.n_cycles
        if not program.periodic:  # a plan that starts or stops: the displacement it plans, replayed once
            shift = np.asarray(result.base_position[-1] - result.base_position[0], float)
        turn = {}
        if program.turning:
            R, shift = program.cycle_motion(program.n_cycles)
            turn = dict(turn=R, heading=float(program.yaw_rate * program.duration))
        return cls(period=period, shift=shift, dt=float(dt), gdf=lin(plan.gdf), q=q, dq=dq, **turn,
                   position=lin(plan.base_position), velocity=lin(plan.base_velocity),
                   rotation=np.array([rpy_to_matrix(r) for r in rpy]), stance=plan.stance[a],
                   foot=lin(plan.foot_position))
