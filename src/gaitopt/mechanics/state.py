"""The pointwise state of a machine: the contract between dynamics, distribution and results."""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GaitoptError


def _arr(value, shape, what):
    a = np.asarray(value, dtype=float)
    if a.shape != shape:
        try:
            a = a.reshape(shape)
        except ValueError:
            raise GaitoptError(f"State.{what} must have shape {shape}, got {np.shape(value)}") from None
    if not np.all(np.isfinite(a)):
        raise GaitoptError(f"State.{what} has non-finite entries")
    return a


@dataclass(frozen=True, eq=False)
class State:
    """Motion of the machine at one instant (the first problem of dynamics' data).

    All vectors are in the world frame.

    Parameters
    ----------
    base_position : (3,) m
        Origin of the body frame.
    base_rotation : (3, 3)
        World-from-body rotation matrix.
    base_velocity, base_acceleration : (3,) m/s, m/s^2
        Velocity and acceleration of the body frame's origin.
    base_angular_velocity, base_angular_acceleration : (3,) rad/s, rad/s^2
        The paper's omega and epsilon.
    q, dq, ddq : (N, 3)
        Joint positions, velocities and accelerations; legs in ``machine.legs``
        order, joints from the body outwards; rad or m.
    """

    base_position: np.ndarray
    base_rotation: np.ndarray
    base_velocity: np.ndarray
    base_angular_velocity: np.ndarray
    base_acceleration: np.ndarray
    base_angular_acceleration: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray

    def __post_init__(self):
        for name in ("base_position", "base_velocity", "base_angular_velocity",
                     "base_acceleration", "base_angular_acceleration"):
            object.__setattr__(self, name, _arr(getattr(self, name), (3,), name))
        R = _arr(self.base_rotation, (3, 3), "base_rotation")
        if np.abs(R.T @ R - np.eye(3)).max() > 1e-6 or np.linalg.det(R) < 0:
            raise GaitoptError("State.base_rotation is not a rotation matrix")
        object.__setattr__(self, "base_rotation", R)
        q = np.asarray(self.q, dtype=float)
        if q.ndim != 2 or q.shape[1] != 3:
            raise GaitoptError(f"State.q must have shape (N, 3), got {q.shape}")
        for name in ("q", "dq", "ddq"):
            object.__setattr__(self, name, _arr(getattr(self, name), q.shape, name))

    @property
    def n_legs(self) -> int:
        return self.q.shape[0]

    @classmethod
    def at_rest(cls, q, base_position=(0, 0, 0), base_rotation=None) -> "State":
        """A motionless state with joint positions ``q`` (N, 3)."""
        q = np.asarray(q, dtype=float)
        z = np.zeros(3)
        return cls(base_position, np.eye(3) if base_rotation is None else base_rotation,
                   z, z, z, z, q, np.zeros_like(q), np.zeros_like(q))

    def to_vector(self) -> np.ndarray:
        """Flat vector in the order of the symbolic builders' inputs.

        ``[p(3), R(9, column-major), v(3), omega(3), a(3), eps(3), q(3N), dq(3N), ddq(3N)]``
        """
        return np.concatenate([
            self.base_position, self.base_rotation.reshape(-1, order="F"), self.base_velocity,
            self.base_angular_velocity, self.base_acceleration, self.base_angular_acceleration,
            self.q.reshape(-1), self.dq.reshape(-1), self.ddq.reshape(-1),
        ])

    @classmethod
    def from_vector(cls, x, n_legs: int) -> "State":
        x = np.asarray(x, dtype=float).reshape(-1)
        n = 3 * n_legs
        if x.size != 24 + 3 * n:
            raise GaitoptError(f"state vector must have {24 + 3 * n} entries, got {x.size}")
        return cls(x[0:3], x[3:12].reshape(3, 3, order="F"), x[12:15], x[15:18], x[18:21], x[21:24],
                   x[24:24 + n].reshape(n_legs, 3), x[24 + n:24 + 2 * n].reshape(n_legs, 3),
                   x[24 + 2 * n:24 + 3 * n].reshape(n_legs, 3))


def stack_states(states) -> np.ndarray:
    """(K, 24 + 9N) matrix of state vectors, for the batched evaluators."""
    return np.stack([s.to_vector() for s in states])
