"""gaitopt's symbolic kinematics and dynamics against the independent Pinocchio reference.

Every gaitopt ``casadi.Function`` is built once per machine (module-scoped
fixture). The reference is :mod:`reference` (Pinocchio + numpy only); for the
real quadrupeds Pinocchio reads the original URDF itself
(:meth:`reference.PinMachine.from_urdf`). Quantities that Pinocchio does not
give directly (link angular velocities and accelerations, CoM accelerations)
are checked against central finite differences along an exact trajectory
through the state.

Errors are relative to ``max(1, max|reference|)`` over the compared array. Set
``GAITOPT_TEST_ERRORS=<file>`` to append the worst error of every check to a
file (JSON lines) at the end of the module.
"""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest

import reference as ref
from reference import check, rel_err
from gaitopt.machine.urdf_writer import machine_to_urdf
from gaitopt.machine import generators as machines
from gaitopt.mechanics.dynamics import dynamics_function, reactions_function
from gaitopt.machine import load_machine
from gaitopt.machine.urdf import load_urdf
from gaitopt.mechanics.kinematics import foot_position_function, forward, kinematics_function, state_size
from gaitopt.mechanics.state import State

DATA = Path(__file__).resolve().parent / "data"
TOL = 1e-9  # against Pinocchio
FD_TOL = 1e-6  # against central finite differences, h = FD_H
FD_H = 1e-5
SEEDS = (0, 1, 2)

MACHINE_NAMES = ref.TEST_MACHINE_NAMES


# -- machines and their functions, built once ------------------------------------------------------
class Setup:
    """A machine, its reference and its gaitopt functions."""

    def __init__(self, name):
        self.machine, self.pm = ref.build(name)  # for a URDF, Pinocchio parses the original file
        m = self.machine
        self.name, self.n = name, m.n_legs
        self.dyn = dynamics_function(m)
        self.kin = kinematics_function(m)
        self.react = reactions_function(m)
        self.foot_pos = foot_position_function(m)
        # gaitopt's own link rotations and body-CoM velocity (not outputs of kinematics_function):
        # the positions that the finite differences differentiate
        x = ca.SX.sym("x", state_size(m.n_legs))
        _, base, body_com, legs = forward(m, x)
        self.frames = ca.Function("frames", [x], [ca.horzcat(*[f.R for lm in legs for f in lm.frames]),
                                                  body_com[1]])

    def kinematics(self, state):
        out = self.kin(x=state.to_vector())
        return {k: np.asarray(v) for k, v in out.items()}

    def dynamics(self, state, f_ext=None, m_ext=None):
        f_ext = np.zeros(3) if f_ext is None else f_ext
        m_ext = np.zeros(3) if m_ext is None else m_ext
        out = self.dyn(x=state.to_vector(), f_ext=f_ext, m_ext=m_ext)
        return {k: np.asarray(v) for k, v in out.items()}

    def link_rotations(self, state):
        R, _ = self.frames(state.to_vector())
        R = np.asarray(R)
        return [R[:, 3 * c:3 * c + 3] for c in range(3 * self.n)]

    def body_com_velocity(self, state):
        return np.asarray(self.frames(state.to_vector())[1]).ravel()


@pytest.fixture(scope="module", params=MACHINE_NAMES)
def setup(request):
    return Setup(request.param)


def random_state(setup, seed):
    return ref.random_state(setup.machine, np.random.default_rng(seed))


# -- an exact trajectory through a state ---------------------------------------------------------------
def _left_jacobian(phi):
    """World angular velocity of R(t) = exp([phi(t)]) R0 is J_l(phi) phi'."""
    th = np.linalg.norm(phi)
    K = ref.skew(phi)
    if th < 1e-8:
        return np.eye(3) + 0.5 * K + K @ K / 6.0
    return np.eye(3) + (1 - np.cos(th)) / th ** 2 * K + (th - np.sin(th)) / th ** 3 * K @ K


def along(state, t) -> State:
    """The state at time t of the motion with constant W, eps (at t = 0), ddq through ``state`` at t = 0.

    ``p(t) = p + V t + W t^2/2``, ``R(t) = exp([w t + eps t^2/2]) R``, ``q(t) = q + dq t + ddq t^2/2``;
    velocities are the exact derivatives (angular by the left Jacobian of SO(3)).
    Accelerations are copied from t = 0 (only positions and velocities are differentiated).
    """
    s = state
    phi = s.base_angular_velocity * t + 0.5 * s.base_angular_acceleration * t * t
    dphi = s.base_angular_velocity + s.base_angular_acceleration * t
    return State(s.base_position + s.base_velocity * t + 0.5 * s.base_acceleration * t * t,
                 pin.exp3(phi) @ s.base_rotation,
                 s.base_velocity + s.base_acceleration * t, _left_jacobian(phi) @ dphi,
                 s.base_acceleration, s.base_angular_acceleration,
                 s.q + s.dq * t + 0.5 * s.ddq * t * t, s.dq + s.ddq * t, s.ddq)


def central(f, state, h=FD_H):
    return (np.asarray(f(along(state, h))) - np.asarray(f(along(state, -h)))) / (2 * h)


def vee(W):
    return 0.5 * np.array([W[2, 1] - W[1, 2], W[0, 2] - W[2, 0], W[1, 0] - W[0, 1]])


def test_trajectory_helper_is_exact():
    """The helper's velocities are the derivatives of its positions (checked by Pinocchio's log3)."""
    s = ref.random_state(machines.hexapod(), np.random.default_rng(7))
    h = 1e-5
    a, b = along(s, h), along(s, -h)
    np.testing.assert_allclose(pin.log3(a.base_rotation @ b.base_rotation.T) / (2 * h), s.base_angular_velocity,
                               atol=1e-8)
    t = 0.3  # away from t = 0 too, where the left Jacobian matters
    a, b, c = along(s, t + h), along(s, t - h), along(s, t)
    np.testing.assert_allclose(pin.log3(a.base_rotation @ b.base_rotation.T) / (2 * h), c.base_angular_velocity,
                               atol=1e-7)
    assert np.abs(c.base_angular_velocity - (s.base_angular_velocity + t * s.base_angular_acceleration)).max() > 1e-3
    np.testing.assert_allclose((a.base_position - b.base_position) / (2 * h), c.base_velocity, atol=1e-8)
    np.testing.assert_allclose((a.q - b.q) / (2 * h), c.dq, atol=1e-8)


# -- equations of motion --------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_H_is_rnea(setup, seed):
    s = random_state(setup, seed)
    out = setup.dynamics(s)
    assert out["H"].shape == (3, setup.n)
    check("H", out["H"].T, setup.pm.rnea(s).H)


@pytest.mark.parametrize("seed", SEEDS)
def test_body_equations(setup, seed):
    rng = np.random.default_rng(100 + seed)
    s = random_state(setup, seed)
    r = setup.pm.rnea(s)
    out = setup.dynamics(s)
    check("E01", out["E01"].ravel(), r.E01)
    check("E11", out["E11"].ravel(), r.E11)
    f, m = rng.normal(0, 20, 3), rng.normal(0, 5, 3)
    rf = setup.pm.rnea(s, f, m)
    out = setup.dynamics(s, f, m)
    assert rel_err(rf.E01, r.E01) > 1e-3  # the external wrench matters
    check("E01 with f_ext", out["E01"].ravel(), rf.E01)
    check("E11 with m_ext", out["E11"].ravel(), rf.E11)
    check("H with f_ext", out["H"].T, rf.H)  # an external body wrench does not change H


@pytest.mark.parametrize("seed", SEEDS)
def test_leg_bases_and_reciprocal_bases(setup, seed):
    s = random_state(setup, seed)
    out = setup.dynamics(s)
    E = setup.pm.foot_jacobians(s)  # E[j][:, i] = e_ji
    n = setup.n
    e = out["e"].reshape(3, n, 3)  # column 3 j + i
    er = out["e_recip"].reshape(3, n, 3)
    for j in range(n):
        check("e", e[:, j, :], E[j])
        # e_j^i . e_jk = delta_ik, with the reference's e_jk
        check("reciprocal basis", er[:, j, :].T @ E[j], np.eye(3))
        norms = np.prod(np.linalg.norm(E[j], axis=0))  # d on the scale of the basis vectors
        check("d", out["d"][0, j] / norms, np.linalg.det(E[j]) / norms)
    # and the reference's own reciprocal basis (inverse transpose)
    for j in range(n):
        check("reciprocal basis vs inv", er[:, j, :], np.linalg.inv(E[j]).T)


@pytest.mark.parametrize("seed", SEEDS)
def test_reactions_of_the_reference_distribution(setup, seed):
    """(5): with Q from the reference's KKT optimum, F_rj = sum_i (H_ji - Q_ji) e_j^i equals its reactions."""
    rng = np.random.default_rng(200 + seed)
    s = random_state(setup, seed)
    n = setup.n
    stance = np.zeros(n, bool)
    stance[rng.choice(n, size=rng.integers(3, n + 1), replace=False)] = True
    d = setup.pm.kkt_distribution(s, stance, setup.machine.default_weights())
    F = np.asarray(setup.react(s.to_vector(), d.gdf.T))
    assert np.abs(d.reactions).max() > 1.0
    check("reactions (5)", F.T, d.reactions)


# -- kinematics -------------------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_feet_against_pinocchio(setup, seed):
    s = random_state(setup, seed)
    k = setup.kinematics(s)
    check("foot_pos", k["foot_pos"].T, setup.pm.foot_positions(s))
    check("foot_vel", k["foot_vel"].T, setup.pm.foot_velocities(s))
    check("foot_acc", k["foot_acc"].T, setup.pm.foot_accelerations(s))
    check("dynamics foot", setup.dynamics(s)["foot"].T, setup.pm.foot_positions(s))


@pytest.mark.parametrize("seed", SEEDS)
def test_link_frames_against_pinocchio(setup, seed):
    """Positions of the recursion: link rotations, CoMs, joint axes and axis points."""
    s = random_state(setup, seed)
    k = setup.kinematics(s)
    Rs = setup.link_rotations(s)
    pm = setup.pm
    pm.foot_positions(s)  # runs forward kinematics
    for j, leg in enumerate(setup.machine.legs):
        for i, (joint, link) in enumerate(zip(leg.joints, leg.links)):
            c = 3 * j + i
            oMi = pm.data.oMi[int(pm.joint_ids[j, i])]
            check("link rotation", Rs[c], oMi.rotation)
            check("link_com", k["link_com"][:, c], oMi.act(link.inertial.com_array))
            check("joint_axis", k["joint_axis"][:, c], oMi.rotation @ joint.axis_array)
            # joint_point lies on the joint axis through Pinocchio's joint frame origin
            off = k["joint_point"][:, c] - oMi.translation
            check("joint_point on axis", np.cross(off, oMi.rotation @ joint.axis_array), np.zeros(3))
    b = setup.machine.body.inertial.com_array
    check("body_com", k["body_com"].ravel(), s.base_position + s.base_rotation @ b)


@pytest.mark.parametrize("seed", SEEDS)
def test_link_motion_by_finite_differences(setup, seed):
    """omega_ji, eps_ji, CoM velocities and accelerations W_ji, W: central differences along q(t)."""
    s = random_state(setup, seed)
    k = setup.kinematics(s)
    R0 = setup.link_rotations(s)
    dR = central(lambda st: np.stack(setup.link_rotations(st)), s)
    omega_fd = np.stack([vee(dR[c] @ R0[c].T) for c in range(3 * setup.n)], axis=1)
    check("link_omega (FD)", k["link_omega"], omega_fd, FD_TOL)
    check("link_eps (FD)", k["link_eps"], central(lambda st: setup.kinematics(st)["link_omega"], s), FD_TOL)
    check("link_com_vel (FD)", k["link_com_vel"], central(lambda st: setup.kinematics(st)["link_com"], s), FD_TOL)
    check("link_com_acc (FD)", k["link_com_acc"],
          central(lambda st: setup.kinematics(st)["link_com_vel"], s), FD_TOL)
    check("body_com_vel (FD)", setup.body_com_velocity(s),
          central(lambda st: setup.kinematics(st)["body_com"].ravel(), s), FD_TOL)
    check("body_com_acc (FD)", k["body_com_acc"].ravel(), central(setup.body_com_velocity, s), FD_TOL)
    # the CoM accelerations straight from positions (second differences, larger step)
    h = 1e-4
    pos = lambda t: setup.kinematics(along(s, t))["link_com"]  # noqa: E731
    check("link_com_acc (FD2)", k["link_com_acc"], (pos(h) - 2 * pos(0.0) + pos(-h)) / h ** 2, FD_TOL)
    # the motion is not trivial
    assert np.abs(k["link_eps"]).max() > 0.1 and np.abs(k["link_com_acc"]).max() > 1.0


@pytest.mark.parametrize("seed", SEEDS)
def test_foot_position_function(setup, seed):
    rng = np.random.default_rng(300 + seed)
    s = random_state(setup, seed)
    rpy = rng.uniform(-1.2, 1.2, 3)
    R = ref.rpy_matrix(rpy)  # Pinocchio's exp3, not gaitopt's rpy conversion
    rest = State.at_rest(s.q, s.base_position, R)
    fp = np.asarray(setup.foot_pos(s.base_position, rpy, s.q.T))
    check("foot_position_function vs kinematics", fp, setup.kinematics(rest)["foot_pos"], 1e-12)
    check("foot_position_function vs pinocchio", fp.T, setup.pm.foot_positions(rest))


@pytest.mark.parametrize("seed", SEEDS)
def test_leg_conditioning_against_pinocchio(setup, seed):
    """Every leg's normalised basis determinant (the "leg conditioning" of the NLP's rows and of the dense check)
    is det(J) / (|J_1||J_2||J_3|) of the leg's foot Jacobian from Pinocchio, at any body pose; a straight knee
    has none (0), and the NLP's row, the signed d_j / (|e_j1||e_j2||e_j3|) of (5), is the same number."""
    from gaitopt.gait.ik import LegIK

    s = random_state(setup, seed)
    E = setup.pm.foot_jacobians(s)  # (N, 3, 3): the paper's e_ji as columns, from Pinocchio
    expected = np.linalg.det(E) / np.prod(np.linalg.norm(E, axis=1), axis=1)
    got = LegIK(setup.machine).conditioning(s.q[None])[0]
    check("leg conditioning vs pinocchio", got, expected, 1e-10, scale=1.0)
    d_norm = np.asarray(dynamics_expressions_function(setup.machine)(s.to_vector())).ravel()
    check("leg conditioning vs d_norm of (5)", got, d_norm, 1e-12, scale=1.0)
    assert np.all(np.abs(expected) <= 1 + 1e-12)


def dynamics_expressions_function(machine):
    """``x -> d_norm (1, N)`` of :func:`gaitopt.mechanics.dynamics.dynamics_expressions`."""
    from gaitopt.mechanics.dynamics import dynamics_expressions, state_symbols

    x, f, m = state_symbols(machine)
    return ca.Function("d_norm", [x], [dynamics_expressions(machine, x, f, m)["d_norm"]])


def test_a_straight_knee_has_no_conditioning():
    """Solo12 with its knees straight (q = 0 on every joint: the leg hangs straight down) is singular on every
    leg; with the knees bent by 1.6 rad it is far from it (Pinocchio's Jacobian)."""
    from gaitopt.gait.ik import LegIK

    m, pm = ref.build("solo12")
    ik = LegIK(m)
    straight = np.zeros((1, m.n_legs, 3))
    assert np.abs(ik.conditioning(straight)).max() < 1e-12
    bent = np.tile([0.0, 0.8, -1.6], (1, m.n_legs, 1))
    s = State.at_rest(bent[0], np.zeros(3), np.eye(3))
    E = pm.foot_jacobians(s)
    expected = np.linalg.det(E) / np.prod(np.linalg.norm(E, axis=1), axis=1)
    np.testing.assert_allclose(ik.conditioning(bent)[0], expected, atol=1e-12)
    assert np.abs(expected).min() > 0.5


# -- TOML -> Machine -> URDF -> Machine keeps the dynamics --------------------------------------------------------
def test_toml_urdf_round_trip_keeps_dynamics(tmp_path):
    m1 = load_machine(DATA / "hexapod.toml")
    path = tmp_path / "hexapod.urdf"
    path.write_text(machine_to_urdf(m1))
    m2 = load_urdf(path)
    assert m2.leg_names == m1.leg_names and m2.joint_names == m1.joint_names
    f1, f2 = dynamics_function(m1), dynamics_function(m2)
    k1, k2 = kinematics_function(m1), kinematics_function(m2)
    rng = np.random.default_rng(11)
    pm = ref.PinMachine.from_urdf(path, m2)
    for seed in range(3):
        s = ref.random_state(m1, np.random.default_rng(seed))
        f, m = rng.normal(0, 10, 3), rng.normal(0, 3, 3)
        o1, o2 = f1(x=s.to_vector(), f_ext=f, m_ext=m), f2(x=s.to_vector(), f_ext=f, m_ext=m)
        for key in o1:
            check(f"round trip {key}", np.asarray(o2[key]), np.asarray(o1[key]), 1e-12)
        for a, b in zip(k1(s.to_vector()), k2(s.to_vector())):
            check("round trip kinematics", np.asarray(b), np.asarray(a), 1e-12)
        # and the written URDF, read by Pinocchio, is the same machine
        check("round trip H vs pinocchio", np.asarray(o2["H"]).T, pm.rnea(s, f, m).H)
