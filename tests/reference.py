"""Independent Pinocchio reference for the dynamics and force distribution of gaitopt.

Everything here is computed with Pinocchio and numpy only. From gaitopt it uses
the data classes (:mod:`gaitopt.model`, :mod:`gaitopt.state`), the conventions
and the machine generators, never its kinematics, dynamics or distribution.

Conventions (checked in ``test_reference.py``):

- A gaitopt :class:`~gaitopt.state.State` gives the body pose ``(p, R)`` (world
  from body), the world-frame velocity ``v_o`` and classical acceleration
  ``a_o`` of the body origin, and the world-frame ``omega`` and ``eps``.
  Pinocchio's free flyer uses ``q = [p, quat(R) (x, y, z, w)]`` and the local
  spatial velocity ``v = [R^T v_o, R^T omega]``; its ``a`` is the time
  derivative of that local ``v``, which is not the classical acceleration:
  ``a_lin = R^T a_o - (R^T omega) x (R^T v_o)``, ``a_ang = R^T eps``.
- A Pinocchio joint frame is the URDF child-link frame of that joint (joint
  placement = URDF origin, motion applied after it, axis in the child frame).
- ``tau_free = rnea(q, v, a)``: the joint entries are the paper's ``H_ji``; the
  first six entries are the base wrench (force, moment about the body origin)
  in body axes. In the world frame about the world origin O they are the
  paper's ``E_01`` and ``E_11``.
"""
from __future__ import annotations

import importlib.metadata
from pathlib import Path
from typing import NamedTuple

import numpy as np
import pinocchio as pin

from gaitopt.machine import generators as machines
from gaitopt.machine.model import Machine
from gaitopt.mechanics.state import State

LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
_AXES = {(1.0, 0.0, 0.0): "X", (0.0, 1.0, 0.0): "Y", (0.0, 0.0, 1.0): "Z"}


def skew(v) -> np.ndarray:
    """Cross-product matrix, ``skew(a) @ b == a x b``."""
    x, y, z = v
    return np.array([[0.0, -z, y], [z, 0.0, -x], [-y, x, 0.0]])


def rpy_matrix(rpy) -> np.ndarray:
    """URDF roll-pitch-yaw ``Rz(y) Ry(p) Rx(r)`` built from Pinocchio's own exp3."""
    r, p, y = rpy
    return pin.exp3(np.array([0, 0, y])) @ pin.exp3(np.array([0, p, 0])) @ pin.exp3(np.array([r, 0, 0]))


def _joint_model(kind: str, axis) -> pin.JointModel:
    key = tuple(float(a) for a in np.round(axis, 15))
    if key in _AXES:
        return getattr(pin, ("JointModelR" if kind == "revolute" else "JointModelP") + _AXES[key])()
    if kind == "revolute":
        return pin.JointModelRevoluteUnaligned(np.asarray(axis, dtype=float))
    return pin.JointModelPrismaticUnaligned(np.asarray(axis, dtype=float))


def _inertia(inertial) -> pin.Inertia:
    return pin.Inertia(inertial.mass, inertial.com_array, inertial.inertia_array)


class RneaResult(NamedTuple):
    """Output of :meth:`PinMachine.rnea`."""

    H: np.ndarray  #: (N, 3) joint entries of tau_free [N m or N]
    E01: np.ndarray  #: (3,) body force equation left side, world frame [N]
    E11: np.ndarray  #: (3,) body moment equation left side about O, world frame [N m]
    tau: np.ndarray  #: (nv,) Pinocchio's tau_free


class Distribution(NamedTuple):
    """Output of :meth:`PinMachine.kkt_distribution`."""

    gdf: np.ndarray  #: (N, 3) optimal Q [N m or N]
    reactions: np.ndarray  #: (N, 3) ground-on-foot forces, world frame [N]; zero for swing legs
    cost: float  #: sum over stance legs of k_ji Q_ji^2


class PinMachine:
    """A Pinocchio model of a gaitopt machine, indexed by the machine's joint names.

    Build with :meth:`from_machine` or :meth:`from_urdf`.

    Attributes
    ----------
    model, data : pinocchio.Model, pinocchio.Data
    machine : gaitopt.model.Machine
    root_id : int
        Id of the free-flyer joint.
    joint_ids, idx_q, idx_v : (N, 3) int arrays
        Pinocchio joint id, configuration index and velocity index of joint i of leg j.
    foot_ids : list of int
        Frame id of each foot contact point.
    """

    def __init__(self, model: pin.Model, machine: Machine, foot_ids):
        self.model, self.machine = model, machine
        self.data = model.createData()
        self.root_id = int(model.getJointId("root_joint"))
        if self.root_id >= model.njoints or model.joints[self.root_id].shortname() != "JointModelFreeFlyer":
            raise ValueError("the model has no free-flyer joint named 'root_joint'")
        names = [leg.joint_names for leg in machine.legs]
        ids = [[int(model.getJointId(n)) for n in row] for row in names]
        self.joint_ids = np.array(ids, dtype=int)
        if np.any(self.joint_ids >= model.njoints):
            missing = [n for row in names for n in row if model.getJointId(n) >= model.njoints]
            raise ValueError(f"joints missing from the Pinocchio model: {missing}")
        if any(model.nvs[i] != 1 for row in ids for i in row):
            raise ValueError("every leg joint must have one degree of freedom")
        self.idx_q = np.array([[model.idx_qs[i] for i in row] for row in ids], dtype=int)
        self.idx_v = np.array([[model.idx_vs[i] for i in row] for row in ids], dtype=int)
        self.nq_joint = np.array([[model.nqs[i] for i in row] for row in ids], dtype=int)
        self.foot_ids = [int(f) for f in foot_ids]

    # -- construction --------------------------------------------------------
    @classmethod
    def from_machine(cls, machine: Machine) -> "PinMachine":
        """Build the model joint by joint from the machine's URDF-style data."""
        model = pin.Model()
        model.name = machine.name
        root = model.addJoint(0, pin.JointModelFreeFlyer(), pin.SE3.Identity(), "root_joint")
        model.appendBodyToJoint(root, _inertia(machine.body.inertial), pin.SE3.Identity())
        root_frame = model.addJointFrame(root, 0)
        model.addBodyFrame(machine.body.name, root, pin.SE3.Identity(), root_frame)
        feet = []
        for leg in machine.legs:
            parent, parent_frame = root, root_frame
            for joint, link in zip(leg.joints, leg.links):
                placement = pin.SE3(rpy_matrix(joint.origin_rpy), np.asarray(joint.origin_xyz))
                jid = model.addJoint(parent, _joint_model(joint.kind, joint.axis), placement, joint.name)
                model.appendBodyToJoint(jid, _inertia(link.inertial), pin.SE3.Identity())
                joint_frame = model.addJointFrame(jid, parent_frame)
                parent_frame = model.addBodyFrame(link.name, jid, pin.SE3.Identity(), joint_frame)
                parent = jid
            feet.append(model.addFrame(pin.Frame(f"{leg.name}_foot_contact", parent, parent_frame,
                                                 pin.SE3(np.eye(3), leg.foot_array), pin.FrameType.OP_FRAME)))
        model.gravity = pin.Motion(np.r_[machine.gravity_array, np.zeros(3)])
        return cls(model, machine, feet)

    @classmethod
    def from_urdf(cls, path, machine: Machine) -> "PinMachine":
        """Load ``path`` with Pinocchio's URDF parser and add the machine's foot points.

        The foot frame of leg j is placed at ``machine.legs[j].foot`` in the
        frame of the joint named ``machine.legs[j].joints[2].name``. Raises
        ValueError if a link of the machine exists in the URDF but its frame
        is not the frame of its joint (or of the root joint for the body).
        """
        model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
        model.gravity = pin.Motion(np.r_[machine.gravity_array, np.zeros(3)])
        checks = [(machine.body.name, "root_joint")] + [
            (link.name, joint.name) for leg in machine.legs for joint, link in zip(leg.joints, leg.links)]
        for link_name, joint_name in checks:
            if not model.existFrame(link_name):
                continue
            frame = model.frames[model.getFrameId(link_name)]
            if frame.parentJoint != model.getJointId(joint_name) or not frame.placement.isIdentity(1e-12):
                raise ValueError(f"link '{link_name}' is not the frame of joint '{joint_name}'")
        feet = []
        for leg in machine.legs:
            jid = model.getJointId(leg.joints[2].name)
            if jid >= model.njoints:
                raise ValueError(f"joint '{leg.joints[2].name}' is not in {path}")
            feet.append(model.addFrame(pin.Frame(f"{leg.name}_foot_contact", jid, 0,
                                                 pin.SE3(np.eye(3), leg.foot_array), pin.FrameType.OP_FRAME)))
        return cls(model, machine, feet)

    # -- state conversion ------------------------------------------------------
    def state_to_pin(self, state: State):
        """Pinocchio ``(q, v, a)`` of a gaitopt state (see the module docstring)."""
        R, p = state.base_rotation, state.base_position
        q = pin.neutral(self.model)
        v, a = np.zeros(self.model.nv), np.zeros(self.model.nv)
        q[0:3] = p
        q[3:7] = pin.Quaternion(R).normalized().coeffs()
        v_lin, w = R.T @ state.base_velocity, R.T @ state.base_angular_velocity
        v[0:3], v[3:6] = v_lin, w
        a[0:3] = R.T @ state.base_acceleration - np.cross(w, v_lin)
        a[3:6] = R.T @ state.base_angular_acceleration
        for (j, i), iq in np.ndenumerate(self.idx_q):
            if self.nq_joint[j, i] == 2:  # unbounded revolute: (cos, sin)
                q[iq:iq + 2] = np.cos(state.q[j, i]), np.sin(state.q[j, i])
            else:
                q[iq] = state.q[j, i]
        v[self.idx_v] = state.dq
        a[self.idx_v] = state.ddq
        return q, v, a

    def pin_to_state(self, q, v=None, a=None) -> State:
        """Inverse of :meth:`state_to_pin` (zero velocity/acceleration when omitted)."""
        v = np.zeros(self.model.nv) if v is None else np.asarray(v, dtype=float)
        a = np.zeros(self.model.nv) if a is None else np.asarray(a, dtype=float)
        R = pin.Quaternion(np.asarray(q[3:7], dtype=float)).normalized().toRotationMatrix()
        w = v[3:6]
        jq = np.where(self.nq_joint == 2, np.arctan2(q[np.minimum(self.idx_q + 1, len(q) - 1)], q[self.idx_q]),
                      q[self.idx_q])
        return State(q[0:3], R, R @ v[0:3], R @ w, R @ (a[0:3] + np.cross(w, v[0:3])), R @ a[3:6],
                     jq, v[self.idx_v], a[self.idx_v])

    # -- reference quantities --------------------------------------------------
    def rnea(self, state: State, f_ext=None, m_ext=None) -> RneaResult:
        """Free-floating inverse dynamics (no contacts) with an optional external body wrench.

        Parameters
        ----------
        state : State
        f_ext, m_ext : (3,)
            External force [N] on the body and its moment [N m] about the world
            origin O, world frame (the paper's F and M).

        Returns
        -------
        RneaResult
            ``H`` (N, 3), ``E01`` (3,) [N], ``E11`` (3,) [N m] (world frame,
            about O) and Pinocchio's ``tau`` (nv,).
        """
        f_ext = np.zeros(3) if f_ext is None else f_ext
        m_ext = np.zeros(3) if m_ext is None else m_ext
        q, v, a = self.state_to_pin(state)
        R, p = state.base_rotation, state.base_position
        f, m = np.asarray(f_ext, dtype=float), np.asarray(m_ext, dtype=float)
        fext = pin.StdVec_Force()
        for _ in range(self.model.njoints):
            fext.append(pin.Force.Zero())
        fext[self.root_id] = pin.Force(R.T @ f, R.T @ (m - np.cross(p, f)))
        tau = pin.rnea(self.model, self.data, q, v, a, fext).copy()
        E01 = R @ tau[0:3]
        E11 = R @ tau[3:6] + np.cross(p, E01)
        return RneaResult(tau[self.idx_v], E01, E11, tau)

    def _kinematics(self, state: State):
        q, v, a = self.state_to_pin(state)
        pin.forwardKinematics(self.model, self.data, q, v, a)
        pin.computeJointJacobians(self.model, self.data, q)
        pin.updateFramePlacements(self.model, self.data)

    def foot_positions(self, state: State) -> np.ndarray:
        """(N, 3) world positions of the feet [m]."""
        self._kinematics(state)
        return np.array([self.data.oMf[f].translation for f in self.foot_ids])

    def contact_jacobians(self, state: State) -> np.ndarray:
        """(N, 3, nv) translational foot Jacobians, LOCAL_WORLD_ALIGNED."""
        self._kinematics(state)
        return np.array([pin.getFrameJacobian(self.model, self.data, f, LWA)[:3] for f in self.foot_ids])

    def foot_jacobians(self, state: State) -> np.ndarray:
        """(N, 3, 3) leg bases: ``J[j][:, i]`` is the paper's e_ji (world frame) [m or 1]."""
        Jc = self.contact_jacobians(state)
        return np.array([Jc[j][:, self.idx_v[j]] for j in range(len(self.foot_ids))])

    def foot_velocities(self, state: State) -> np.ndarray:
        """(N, 3) world velocities of the foot points [m/s]."""
        self._kinematics(state)
        return np.array([pin.getFrameVelocity(self.model, self.data, f, LWA).linear for f in self.foot_ids])

    def foot_accelerations(self, state: State) -> np.ndarray:
        """(N, 3) classical world accelerations of the foot points [m/s^2]."""
        self._kinematics(state)
        return np.array([pin.getFrameClassicalAcceleration(self.model, self.data, f, LWA).linear
                         for f in self.foot_ids])

    def center_of_mass(self, state: State) -> np.ndarray:
        """(3,) world position of the whole machine's centre of mass [m]."""
        q, _, _ = self.state_to_pin(state)
        return pin.centerOfMass(self.model, self.data, q).copy()

    @property
    def total_mass(self) -> float:
        return float(pin.computeTotalMass(self.model))

    def kkt_distribution(self, state: State, stance, weights, f_ext=None, m_ext=None) -> Distribution:
        """Optimal GDF from the explicit KKT system of the equality-constrained least squares.

        Unknowns: the stance foot forces F_j (world, ground on foot). Minimises
        ``sum_stance sum_i k_ji (H_ji - e_ji . F_j)^2`` subject to
        ``sum F_j = E01`` and ``sum p_foot_j x F_j = E11``.

        Parameters
        ----------
        state : State
        stance : (N,) bool
            At least three stance legs with non-collinear feet.
        weights : (N, 3) positive
        f_ext, m_ext : (3,)
            External body wrench, as in :meth:`rnea`.

        Returns
        -------
        Distribution
        """
        f_ext = np.zeros(3) if f_ext is None else f_ext
        m_ext = np.zeros(3) if m_ext is None else m_ext
        stance = np.asarray(stance, dtype=bool)
        k = np.asarray(weights, dtype=float)
        legs = np.flatnonzero(stance)
        if len(legs) < 3:
            raise ValueError("need at least three stance legs")
        H, E01, E11, _ = self.rnea(state, f_ext, m_ext)
        E = self.foot_jacobians(state)
        feet = self.foot_positions(state)
        c0 = feet[legs].mean(axis=0)  # moments about a point near the feet: better conditioning
        n = 3 * len(legs)
        P, c, A = np.zeros((n, n)), np.zeros(n), np.zeros((6, n))
        for s, j in enumerate(legs):
            sl = slice(3 * s, 3 * s + 3)
            P[sl, sl] = E[j] @ np.diag(k[j]) @ E[j].T
            c[sl] = E[j] @ (k[j] * H[j])
            A[0:3, sl] = np.eye(3)
            A[3:6, sl] = skew(feet[j] - c0)
        scale = np.trace(P) / n
        kkt = np.block([[P / scale, A.T], [A, np.zeros((6, 6))]])
        rhs = np.r_[c / scale, E01, E11 - np.cross(c0, E01)]
        sol = np.linalg.solve(kkt, rhs)
        reactions = np.zeros_like(H)
        reactions[legs] = sol[:n].reshape(-1, 3)
        gdf = H - np.einsum("jab,ja->jb", E, reactions)
        cost = float(np.sum(k[legs] * gdf[legs] ** 2))
        return Distribution(gdf, reactions, cost)

    def residual(self, state: State, stance, gdf, reactions, f_ext=None, m_ext=None) -> np.ndarray:
        """Residual of ``tau_free = S^T Q + sum_stance J_c^T F`` for any distribution.

        Returns
        -------
        ndarray, shape (nv + 3 * n_swing,)
            ``tau_free - S^T Q - sum_stance J_c,j^T F_j`` (Pinocchio's velocity
            order, base part in body axes) followed by the reactions given for
            the swing legs, which must vanish too. Zero for an admissible
            distribution.
        """
        f_ext = np.zeros(3) if f_ext is None else f_ext
        m_ext = np.zeros(3) if m_ext is None else m_ext
        stance = np.asarray(stance, dtype=bool)
        gdf, reactions = np.asarray(gdf, dtype=float), np.asarray(reactions, dtype=float)
        tau = self.rnea(state, f_ext, m_ext).tau
        Jc = self.contact_jacobians(state)
        res = tau.copy()
        res[self.idx_v] -= gdf
        for j in np.flatnonzero(stance):
            res -= Jc[j].T @ reactions[j]
        return np.r_[res, reactions[~stance].ravel()]


# -- generators for tests -------------------------------------------------------
def few_leg_distribution(pm, s, stance, k, f_ext=None, m_ext=None):
    """Distribution and unproducible wrench of any stance set from Pinocchio's quantities only.

    With moments about the first stance foot: the wrench map G of the stance feet, its range and orthogonal
    complement from an SVD, the unproducible part of the base wrench as the projection on that complement,
    and the optimal reactions as a least-squares solve of J over the null space of G, on top of the
    minimum-norm reactions that produce the rest.

    Returns ``(gdf (N, 3), reactions (N, 3), cost, unproducible (6,), rank)``; the unproducible wrench is
    ``(force, moment)`` with moments about the first stance foot (about the world origin in flight).
    """
    f_ext = np.zeros(3) if f_ext is None else f_ext
    m_ext = np.zeros(3) if m_ext is None else m_ext
    H, E01, E11, _ = pm.rnea(s, f_ext, m_ext)
    legs = np.flatnonzero(stance)
    feet = pm.foot_positions(s)
    E = pm.foot_jacobians(s)
    c0 = feet[legs[0]] if legs.size else np.zeros(3)
    w = np.r_[E01, E11 - np.cross(c0, E01)]
    m = legs.size
    if m == 0:
        return H.copy(), np.zeros_like(H), 0.0, w, 0
    G = np.zeros((6, 3 * m))
    for a, j in enumerate(legs):
        G[:3, 3 * a:3 * a + 3] = np.eye(3)
        G[3:, 3 * a:3 * a + 3] = skew(feet[j] - c0)
    U, sv, Vt = np.linalg.svd(G)
    r = int(np.sum(sv > 1e-9 * sv[0]))
    perp = U[:, r:]
    unprod = perp @ (perp.T @ w)
    Fp = np.linalg.pinv(G, rcond=1e-9) @ (w - unprod)
    N = Vt[r:].T  # null space of G: the free components
    # J = sum_j sum_i k_ji (H_ji - e_ji . F_j)^2, affine residuals in z for F = Fp + N z
    A = np.zeros((3 * m, 3 * m))
    for a, j in enumerate(legs):
        A[3 * a:3 * a + 3, 3 * a:3 * a + 3] = np.sqrt(k[j])[:, None] * E[j].T
    b = np.concatenate([np.sqrt(k[j]) * H[j] for j in legs])
    z = np.linalg.lstsq(A @ N, b - A @ Fp, rcond=None)[0] if N.shape[1] else np.zeros(0)
    Fs = (Fp + N @ z).reshape(m, 3)
    F = np.zeros_like(H)
    F[legs] = Fs
    gdf = H - np.einsum("jab,ja->jb", E, F)
    return gdf, F, float(np.sum(k[legs] * gdf[legs] ** 2)), unprod, r


def nominal_q(machine: Machine) -> np.ndarray:
    """(N, 3) standing posture, by the joint-kind pattern of the legs, clipped to the limits.

    revolute-revolute-revolute (:func:`gaitopt.machine.generators.hexapod`): (0, 0.3, -1.9);
    prismatic x3 (:func:`gaitopt.machine.generators.cartesian_hexapod`): (0.1, 0.1, 0.15);
    revolute-revolute-prismatic (:func:`gaitopt.machine.generators.mixed_hexapod`): (0, 0, 0.07)
    (its shank points up at pitch 0, so a foot is below the hip only for pitch < -1.2);
    anything else: mid-range of finite limits, else 0.
    """
    pattern = {(True, True, True): (0.0, 0.3, -1.9), (False, False, False): (0.1, 0.1, 0.15),
               (True, True, False): (0.0, 0.0, 0.07)}
    lo, hi = machine.limits("lower"), machine.limits("upper")
    q = np.zeros((machine.n_legs, 3))
    for j, leg in enumerate(machine.legs):
        key = tuple(jt.revolute for jt in leg.joints)
        if key in pattern:
            q[j] = pattern[key]
        else:
            both = np.isfinite(lo[j]) & np.isfinite(hi[j])
            q[j] = np.where(both, 0.5 * (np.nan_to_num(lo[j]) + np.nan_to_num(hi[j])), 0.0)
    return np.clip(q, np.where(np.isfinite(lo), lo, -np.inf), np.where(np.isfinite(hi), hi, np.inf))


def random_rotation(rng) -> np.ndarray:
    """A uniformly random rotation matrix."""
    quat = rng.normal(size=4)
    return pin.Quaternion(quat / np.linalg.norm(quat)).toRotationMatrix()


def random_state(machine: Machine, rng, scale: float = 1.0, q0=None) -> State:
    """A random state: random pose, twist, accelerations and joint motion.

    Joint positions are drawn within +-0.5 rad (revolute) or +-0.05 m
    (prismatic) of ``q0`` (default :func:`nominal_q`), or over the whole limit
    range when that is narrower, and kept within the limits. ``scale``
    multiplies every random velocity, acceleration and offset.
    """
    q0 = nominal_q(machine) if q0 is None else np.asarray(q0, dtype=float)
    rev = machine.revolute_mask
    half = np.where(rev, 0.5, 0.05) * scale
    lo = np.fmax(machine.limits("lower"), q0 - half)
    hi = np.fmin(machine.limits("upper"), q0 + half)
    lo, hi = np.where(np.isnan(lo), q0 - half, lo), np.where(np.isnan(hi), q0 + half, hi)
    q = rng.uniform(np.minimum(lo, hi), np.maximum(lo, hi))
    unit = np.where(rev, 1.0, 0.1)
    return State(rng.normal(0.0, 0.3, 3) * scale, random_rotation(rng),
                 rng.normal(0.0, 0.5, 3) * scale, rng.normal(0.0, 1.0, 3) * scale,
                 rng.normal(0.0, 2.0, 3) * scale, rng.normal(0.0, 3.0, 3) * scale,
                 q, rng.normal(0.0, 1.0, q.shape) * unit * scale, rng.normal(0.0, 3.0, q.shape) * unit * scale)


def example_robot_urdf(relpath: str) -> Path:
    """Path of a URDF inside the example-robot-data distribution, e.g. ``"solo_description/robots/solo12.urdf"``."""
    suffix = "share/example-robot-data/robots/" + relpath.strip("/")
    for f in importlib.metadata.files("example-robot-data") or ():
        if str(f).replace("\\", "/").endswith(suffix):
            path = Path(f.locate())
            if path.is_file():
                return path
    raise FileNotFoundError(f"{relpath} is not in example-robot-data")


#: The machines the dynamics and distribution tests run on: real quadrupeds from example-robot-data
#: (URDF paths inside the wheel) and the generated hexapods.
TEST_URDFS = {
    "solo12": "solo_description/robots/solo12.urdf",
    "a1": "a1_description/urdf/a1.urdf",
    "go1": "go1_description/urdf/go1.urdf",
}
TEST_GENERATORS = {
    "hexapod": machines.hexapod,
    "cartesian_z": machines.cartesian_hexapod,
    "cartesian_y": lambda: machines.cartesian_hexapod(up="y"),
    "mixed": machines.mixed_hexapod,
}
TEST_MACHINE_NAMES = sorted(TEST_GENERATORS) + sorted(TEST_URDFS)


# -- the tests' shared comparisons --------------------------------------------------------------
#: The worst relative error of every named :func:`check` of the running test module (tests/conftest.py
#: writes it to ``GAITOPT_TEST_ERRORS``, one JSON line a module, and clears it).
WORST: dict = {}


def rel_err(actual, expected, scale=None) -> float:
    """``max |actual - expected| / scale``, the scale ``max(1, max |expected|)`` unless given; 0 for empty arrays.
    The shapes must agree."""
    actual, expected = np.asarray(actual, dtype=float), np.asarray(expected, dtype=float)
    assert actual.shape == expected.shape, (actual.shape, expected.shape)
    if not expected.size:
        return 0.0
    if scale is None:
        scale = max(1.0, float(np.abs(expected).max()))
    return float(np.abs(actual - expected).max() / scale)


def check(name, actual, expected, tol=1e-9, scale=None):
    """Assert that ``actual`` equals ``expected`` to ``tol`` (relative, :func:`rel_err`), and record the error
    under ``name`` in :data:`WORST`."""
    err = rel_err(actual, expected, scale)
    WORST[name] = max(WORST.get(name, 0.0), err)
    assert err <= tol, f"{name}: relative error {err:.3g} > {tol:g}"


def check_cost(name, actual, expected, tol=1e-9):
    """:func:`check` of a positive criterion value, relative to itself."""
    assert expected > 0, (name, expected)
    check(name, actual, expected, tol, scale=expected)


_BUILT: dict = {}


def build(name: str):
    """``(machine, PinMachine)`` of one of :data:`TEST_MACHINE_NAMES`, built once per process: a URDF of
    example-robot-data read by gaitopt (Pinocchio parses the original file), or a generated machine."""
    if name not in _BUILT:
        if name in TEST_URDFS:
            from gaitopt.machine.urdf import load_urdf

            path = example_robot_urdf(TEST_URDFS[name])
            m = load_urdf(path)
            _BUILT[name] = (m, PinMachine.from_urdf(path, m))
        else:
            m = TEST_GENERATORS[name]()
            _BUILT[name] = (m, PinMachine.from_machine(m))
    return _BUILT[name]


def balance(result, program, rate=1000.0, away=2e-3):
    """Worst residuals of the body's equations at ``rate`` samples at least ``away`` s from a stance switch:
    ``|E01 - sum F| / M|g|`` and ``|E11 - sum p x F| / (M|g|L)``, E01 and E11 from Pinocchio's RNEA of each
    sample's state (no contact), F the planned reactions at the planned feet."""
    from gaitopt.mechanics.general import motion_condition_length

    pm = PinMachine.from_machine(result.machine)
    b = np.asarray(program.schedule.boundaries)
    switches = np.concatenate([b + c * b[-1] for c in range(program.n_cycles)])
    t = np.arange(0.0, result.time[-1], 1.0 / rate)
    t = t[np.min(np.abs(t[:, None] - switches[None]), axis=1) > away]
    d = result.sample(t)
    Mg = result.machine.total_mass * float(np.linalg.norm(result.machine.gravity))
    L = motion_condition_length(result.machine)
    wf, wm = [], []
    for i in range(len(d.time)):
        rn = pm.rnea(d.state(i))
        st = d.stance[i]
        F, p = d.reactions[i][st], d.foot_position[i][st]
        wf.append(np.abs(rn.E01 - F.sum(0)).max() / Mg)
        wm.append(np.abs(rn.E11 - np.cross(p, F).sum(0)).max() / (Mg * L))
    return max(wf), max(wm), len(t)
