"""The numbers of the optimal-control problem that the NLP is built from (:class:`Settings`).

Problem files fill it (:mod:`gaitopt.optimize.problem`); the assembler (:mod:`gaitopt.optimize.assemble`) reads it.
Every field that a key of a problem file sets takes that key's default (:data:`FIELD_KEYS`,
:data:`BODY_WEIGHT_KEYS`, :data:`gaitopt.optimize.keys.KEYS`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .freedom import Freedom
from .keys import KEYS

__all__ = ["Settings", "FIELD_KEYS", "BODY_WEIGHT_KEYS"]

#: The key of a problem file that sets each field of :class:`Settings` (its default is the key's).
FIELD_KEYS = {"formulation": "solver.formulation", "mu": "constraints.mu",
              "min_normal_force": "constraints.min_normal_force", "attitude_bound": "constraints.attitude",
              "regularization": "cost.regularization", "force_rate": "cost.force_rate", "cost_legs": "cost.legs",
              "effort_limits": "constraints.effort_limits", "joint_margin": "constraints.joint_margin",
              "leg_conditioning": "constraints.leg_conditioning",
              "underactuated": "solver.underactuated",
              "velocity_limits": "constraints.velocity_limits", "sub_instants": "solver.sub_instants",
              "body_acceleration": "solver.body_acceleration"}
#: The keys of :attr:`Settings.body_weights`, in order.
BODY_WEIGHT_KEYS = ("cost.angular_velocity", "cost.linear_acceleration", "cost.angular_acceleration",
                    "cost.heading")


def _default(field: str):
    return KEYS[FIELD_KEYS[field]].default


@dataclass(frozen=True)
class Settings:
    """Numbers of the optimal-control problem (weights (N, 3), friction, bounds).

    The fields a problem file sets default to their keys' defaults (:data:`FIELD_KEYS`); ``height_bounds``
    defaults to none (the file's default is derived from the program's body height), ``condition_band`` to
    half the default ``solver.dense_tol``.
    """

    weights: tuple
    formulation: str = _default("formulation")
    mu: float = _default("mu")
    min_normal_force: float = _default("min_normal_force")
    height_bounds: tuple = (-np.inf, np.inf)
    #: Bound on the tilt [rad]: the angle between the body's up axis and the world's up.
    attitude_bound: float = _default("attitude_bound")
    regularization: float = _default("regularization")
    #: Share of every joint's position range, and of its velocity and effort limits, kept free at the NLP's points.
    joint_margin: float = _default("joint_margin")
    #: The least normalised basis determinant of every leg at the NLP's points (away from a singular posture).
    leg_conditioning: float = _default("leg_conditioning")
    #: Weight [s^2] of the mean square of the stance feet's reaction rates over M |g| (0: no such term).
    force_rate: float = _default("force_rate")
    #: The legs of the criterion J: "stance" (the paper's J* over the support legs) or "all" (the swing legs too).
    cost_legs: str = _default("cost_legs")
    effort_limits: bool = _default("effort_limits")
    velocity_limits: bool = _default("velocity_limits")
    sub_instants: int = _default("sub_instants")
    #: Further evaluation points ``((interval, offset s), ...)``, added where a dense check found a violation.
    refine_points: tuple = ()
    #: Weights of the optional body-motion terms of the objective, each times the mean square over the horizon:
    #: angular velocity [s^2/rad^2], linear acceleration [s^4/m^2], angular acceleration [s^4/rad^2],
    #: heading (yaw from the program's) [1/rad^2].
    body_weights: tuple = tuple(KEYS[k].default for k in BODY_WEIGHT_KEYS)
    #: Band of the motion condition of two-support phases at the points between the nodes, relative to its
    #: natural scale ``M |g| L``: exact at the nodes, within +-band between them (a constant body
    #: acceleration cannot meet it at every instant of an interval while the legs move). The conditions of
    #: one-support and flight phases are exact at the nodes only.
    condition_band: float = 0.5 * KEYS["solver.dense_tol"].default
    #: "constant": the body's accelerations are constant on every interval; "linear": they vary linearly on
    #: it (continuous inside a phase). With "linear" the motion conditions hold exactly at the phase ends
    #: (the left limit of the last interval of a phase) as well as at the nodes.
    body_acceleration: str = _default("body_acceleration")
    #: How a support of fewer than three feet moves: "projected" (the accelerations projected onto what it allows
    #: at every stage of the integration: the dynamics exact at every instant) or "band" (the motion conditions
    #: imposed at the points, within a band between them).
    underactuated: str = _default("underactuated")
    #: Footholds and phase durations as decision variables (:mod:`gaitopt.optimize.freedom`).
    freedom: Freedom = Freedom()
    #: Back-off of the bounds at the NLP's points, ``((check, amount), ...)``, where a dense check found them
    #: passed between the points (:func:`gaitopt.optimize.solver.refine`): what :meth:`at_points` tightens.
    backoff: tuple = ()

    def at_points(self) -> "Settings":
        """The bounds the NLP imposes at its points: these settings with their back-off applied.

        Checks and amounts: ``friction`` (the usage past 1: mu / (1 + amount)), ``normal force`` [N] (added to
        the least normal force), ``joint position`` (a share of the range), ``joint rate`` (a share of the velocity
        and effort limits), ``body height low`` and ``body height high`` [m] (the band narrowed), ``body tilt``
        [rad], ``motion condition`` (a factor of the two-support band), ``leg conditioning`` (added to the least
        normalised basis determinant).
        """
        b = dict(self.backoff)
        if not b:
            return self
        from dataclasses import replace

        lo, hi = self.height_bounds
        mid = 0.5 * (lo + hi) if np.isfinite(lo + hi) else None
        lo, hi = lo + b.get("body height low", 0.0), hi - b.get("body height high", 0.0)
        if mid is not None and lo > hi:
            lo = hi = mid
        return replace(self, mu=self.mu / (1.0 + b.get("friction", 0.0)),
                       min_normal_force=self.min_normal_force + b.get("normal force", 0.0), height_bounds=(lo, hi),
                       attitude_bound=max(self.attitude_bound - b.get("body tilt", 0.0), 0.1 * self.attitude_bound),
                       condition_band=self.condition_band * b.get("motion condition", 1.0),
                       leg_conditioning=min(self.leg_conditioning + b.get("leg conditioning", 0.0), 0.9),
                       backoff=(("joint position", b.get("joint position", 0.0)), ("joint rate", b.get("joint rate", 0.0))))

    def margins(self) -> tuple:
        """``(position, rate)``: the shares of the joints' position ranges and of their velocity and effort limits the
        NLP keeps free (the joint margin plus any back-off)."""
        b = dict(self.backoff)
        return (min(self.joint_margin + b.get("joint position", 0.0), 0.45),
                min(self.joint_margin + b.get("joint rate", 0.0), 0.9))

    @property
    def n_controls(self) -> int:
        """Controls per interval: 6 ("constant") or 12 ("linear")."""
        return 12 if self.body_acceleration == "linear" else 6
