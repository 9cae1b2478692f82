"""Numerical agreement of the MuJoCo model with the machine and with the plan.

:func:`inertia_errors` compares masses, centres of mass and inertia tensors; :func:`foot_errors` the feet of
MuJoCo's kinematics with gaitopt's; :func:`inverse_dynamics_errors` checks that the plan satisfies MuJoCo's
inverse dynamics: with the planned ``qpos, qvel, qacc``, ``mj_inverse`` (constraints disabled) gives the planned
GDF on the leg joints plus ``J^T F`` of the planned stance reactions at the foot points.
"""
from __future__ import annotations

import numpy as np

from .model import SimModel, require_mujoco

__all__ = ["inertia_errors", "foot_errors", "inverse_dynamics_errors", "free_joint_errors"]


def _links(machine):
    yield machine.body
    for leg in machine.legs:
        yield from leg.links


def inertia_errors(sim: SimModel) -> dict:
    """Largest relative errors of body ``mass``, ``com`` [m, relative to the largest |com| or 1] and
    ``inertia`` (tensor about the CoM in link axes, relative to the largest entry) over all links."""
    mujoco = require_mujoco()
    m = sim.model
    mass_ref = max(l.mass for l in _links(sim.machine))
    I_ref = max(max(abs(l.inertial.inertia_array).max() for l in _links(sim.machine)), 1e-300)
    out = {"mass": 0.0, "com": 0.0, "inertia": 0.0}
    for link in _links(sim.machine):
        b = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, link.name)
        R = np.empty(9)
        mujoco.mju_quat2Mat(R, m.body_iquat[b])
        R = R.reshape(3, 3)
        I = R @ np.diag(m.body_inertia[b]) @ R.T
        out["mass"] = max(out["mass"], abs(m.body_mass[b] - link.mass) / mass_ref)
        if link.mass > 0:
            com = link.inertial.com_array
            out["com"] = max(out["com"], np.abs(m.body_ipos[b] - com).max() / max(np.abs(com).max(), 1.0))
        out["inertia"] = max(out["inertia"], np.abs(I - link.inertial.inertia_array).max() / I_ref)
    return {k: float(v) for k, v in out.items()}


def foot_errors(sim: SimModel, p, rpy, q) -> float:
    """Largest distance [m] between MuJoCo's foot sites and gaitopt's feet at one posture (q: (N, 3))."""
    mujoco = require_mujoco()
    from ..mechanics.kinematics import foot_position_function

    d = mujoco.MjData(sim.model)
    d.qpos[:] = sim.qpos(p, rpy, q)
    mujoco.mj_kinematics(sim.model, d)
    ref = np.asarray(foot_position_function(sim.machine)(p, rpy, np.asarray(q).T)).T
    return float(np.abs(d.site_xpos[sim.foot_site] - ref).max())


def _rotation(w) -> np.ndarray:
    """exp([w]x) by Rodrigues' formula."""
    th = np.linalg.norm(w)
    K = np.array([[0, -w[2], w[1]], [w[2], 0, -w[0]], [-w[1], w[0], 0]])
    if th < 1e-300:
        return np.eye(3) + K
    return np.eye(3) + np.sin(th) / th * K + (1 - np.cos(th)) / th ** 2 * K @ K


def free_joint_errors(sim: SimModel, plan, k: int, dt: float = 1e-5) -> dict:
    """Finite-difference check of the free joint's conventions at row ``k`` of ``plan``.

    The body's motion around the row is extended to second order (``p +- v dt + a dt^2/2``,
    ``R = exp([+-omega dt + eps dt^2/2]) R``, ``omega +- eps dt``), converted by :meth:`SimModel.qpos`
    (through roll-pitch-yaw) and :meth:`SimModel.qvel`; the central differences of ``qpos``
    (``mj_differentiatePos``) and of ``qvel`` are compared with :meth:`SimModel.qvel` and
    :meth:`SimModel.qacc` at the row. Returns the largest relative errors of the free joint's six entries.
    """
    mujoco = require_mujoco()
    from ..conventions import matrix_to_rpy, rpy_to_matrix

    p, rpy, q = plan.base_position[k], plan.base_rpy[k], plan.q[k]
    v, w = plan.base_velocity[k], plan.base_angular_velocity[k]
    a, e = plan.base_acceleration[k], plan.base_angular_acceleration[k]
    R = rpy_to_matrix(rpy)
    qp, qv = [], []
    for sgn in (-1.0, 1.0):
        Rs = _rotation(sgn * w * dt + e * dt * dt / 2) @ R
        rs = matrix_to_rpy(Rs)
        qp.append(sim.qpos(p + sgn * v * dt + a * dt * dt / 2, rs, q))
        qv.append(sim.qvel(rs, v + sgn * a * dt, w + sgn * e * dt, plan.dq[k]))
    fd = np.empty(sim.model.nv)
    mujoco.mj_differentiatePos(sim.model, fd, 2 * dt, qp[0], qp[1])
    vel, acc = sim.qvel(rpy, v, w, plan.dq[k]), sim.qacc(rpy, a, e, plan.ddq[k])
    fa = (qv[1] - qv[0]) / (2 * dt)
    return {"velocity": float(np.abs(fd - vel)[:6].max() / np.abs(vel[:6]).max()),
            "acceleration": float(np.abs(fa - acc)[:6].max() / np.abs(acc[:6]).max())}


def inverse_dynamics_errors(sim: SimModel, plan) -> np.ndarray:
    """(K,) relative residual of MuJoCo's inverse dynamics at each row of ``plan`` (a Result or a sample).

    ``|qfrc_inverse - (S^T Q + sum_stance J_j^T F_j)|_max / |S^T Q + sum J^T F|_max``, with contacts and all
    other constraints disabled so that the reactions enter only through the plan's ``F``.
    """
    mujoco = require_mujoco()
    m = sim.model
    saved = m.opt.disableflags
    m.opt.disableflags = saved | int(mujoco.mjtDisableBit.mjDSBL_CONSTRAINT)
    try:
        d = mujoco.MjData(m)
        jacp = np.zeros((3, m.nv))
        out = np.empty(plan.n_nodes)
        for k in range(plan.n_nodes):
            rpy = plan.base_rpy[k]
            d.qpos[:] = sim.qpos(plan.base_position[k], rpy, plan.q[k])
            d.qvel[:] = sim.qvel(rpy, plan.base_velocity[k], plan.base_angular_velocity[k], plan.dq[k])
            d.qacc[:] = sim.qacc(rpy, plan.base_acceleration[k], plan.base_angular_acceleration[k], plan.ddq[k])
            mujoco.mj_inverse(m, d)
            expected = np.zeros(m.nv)
            expected[sim.dof_adr.reshape(-1)] = plan.gdf[k].reshape(-1)
            for j in np.flatnonzero(plan.stance[k]):
                mujoco.mj_jac(m, d, jacp, None, d.site_xpos[sim.foot_site[j]], int(sim.foot_body[j]))
                expected += jacp.T @ plan.reactions[k, j]
            out[k] = np.abs(d.qfrc_inverse - expected).max() / np.abs(expected).max()
    finally:
        m.opt.disableflags = saved
    return out
