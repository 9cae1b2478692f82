"""The pointwise state of a machine: the contract between dynamics, distribution and results.

The layout of its vector, declared once here (:data:`STATE_LAYOUT`, :func:`state_slices`, :func:`state_vector`)::

    [p(3), R(9, column-major), V(3), omega(3), W(3), eps(3), q(3N), dq(3N), ddq(3N)]

(joints leg by leg, each leg's joints from the body outwards).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import GaitoptError

__all__ = ["N_BASE", "STATE_LAYOUT", "State", "stack_states", "state_size", "state_slices", "state_vector"]

#: The parts of the state vector in order, with their sizes (``"3N"``: three per leg).
STATE_LAYOUT = (("p", 3), ("R", 9), ("V", 3), ("omega", 3), ("W", 3), ("eps", 3), ("q", "3N"), ("dq", "3N"),
                ("ddq", "3N"))
#: Entries of the body's part: p, R, V, omega, W, eps.
N_BASE = 24


def state_size(n_legs: int) -> int:
    """Length of the state vector of a machine with ``n_legs`` legs."""
    return N_BASE + 9 * n_legs


def state_slices(n_legs: int) -> dict:
    """``{part: slice}`` of the state vector of a machine with ``n_legs`` legs (the parts of
    :data:`STATE_LAYOUT`)."""
    out, i = {}, 0
    for name, size in STATE_LAYOUT:
        n = 3 * n_legs if size == "3N" else int(size)
        out[name] = slice(i, i + n)
        i += n
    return out


def state_vector(p, R, v, omega, a, eps, q, dq, ddq):
    """The state vector from its parts, for numpy arrays or CasADi expressions alike.

    Parameters
    ----------
    p, v, omega, a, eps : (3,)
        Body origin [m], its velocity and acceleration, the angular velocity and acceleration (world).
    R : (3, 3)
        World-from-body rotation.
    q, dq, ddq
        Joint positions, velocities and accelerations: ndarrays (N, 3), a row per leg, or CasADi expressions
        (3, N), a column per leg (as :func:`gaitopt.mechanics.kinematics.split_state` gives them).

    Returns
    -------
    ndarray (24 + 9N,) or CasADi column
        In the order of :data:`STATE_LAYOUT`.
    """
    if any(type(x).__module__.split(".")[0] == "casadi" for x in (p, R, v, omega, a, eps, q, dq, ddq)):
        import casadi as ca  # only for expressions: the numeric layout needs no CasADi

        return ca.vertcat(p, ca.vec(R), v, omega, a, eps, ca.vec(q), ca.vec(dq), ca.vec(ddq))
    flat = lambda x: np.asarray(x, dtype=float).reshape(-1)
    return np.concatenate([flat(p), np.asarray(R, dtype=float).reshape(-1, order="F"), flat(v), flat(omega),
                           flat(a), flat(eps), flat(q), flat(dq), flat(ddq)])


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
        """Flat vector in the order of the symbolic builders' inputs (:func:`state_vector`).

        ``[p(3), R(9, column-major), v(3), omega(3), a(3), eps(3), q(3N), dq(3N), ddq(3N)]``
        """
        return state_vector(self.base_position, self.base_rotation, self.base_velocity, self.base_angular_velocity,
                            self.base_acceleration, self.base_angular_acceleration, self.q, self.dq, self.ddq)

    @classmethod
    def from_vector(cls, x, n_legs: int) -> "State":
        """The state of a vector in the layout of :func:`state_vector`."""
        x = np.asarray(x, dtype=float).reshape(-1)
        if x.size != state_size(n_legs):
            raise GaitoptError(f"state vector must have {state_size(n_legs)} entries, got {x.size}")
        sl = state_slices(n_legs)
        joints = lambda name: x[sl[name]].reshape(n_legs, 3)
        return cls(x[sl["p"]], x[sl["R"]].reshape(3, 3, order="F"), x[sl["V"]], x[sl["omega"]], x[sl["W"]],
                   x[sl["eps"]], joints("q"), joints("dq"), joints("ddq"))


def stack_states(states) -> np.ndarray:
    """(K, 24 + 9N) matrix of state vectors, for the batched evaluators."""
    return np.stack([s.to_vector() for s in states])
