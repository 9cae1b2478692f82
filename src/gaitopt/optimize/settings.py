"""The numbers of the optimal-control problem that the NLP is built from (:class:`Settings`).

Problem files fill it (:mod:`gaitopt.optimize.problem`); the assembler (:mod:`gaitopt.optimize.assemble`) reads it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .freedom import Freedom

__all__ = ["FORMULATIONS", "BODY_ACCELERATIONS", "Settings"]

#: NLP formulations (``solver.formulation``): the closed-form optimum embedded, or GDF as variables.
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
