"""Self-checks of the Pinocchio reference (tests/reference.py), independent of gaitopt's own dynamics."""
from __future__ import annotations


import numpy as np
import pinocchio as pin
import pytest


import reference as ref
from gaitopt.machine import generators as machines
from gaitopt.machine.model import Inertial, Joint, Leg, Link, Machine
from gaitopt.mechanics.state import State

MACHINES = {
    "hexapod": machines.hexapod,
    "cartesian_y": lambda: machines.cartesian_hexapod(up="y"),
    "cartesian_z": lambda: machines.cartesian_hexapod(up="z"),
    "mixed": machines.mixed_hexapod,
}
SEEDS = [0, 1, 2]


@pytest.fixture(scope="module", params=sorted(MACHINES))
def pm(request):
    return ref.PinMachine.from_machine(MACHINES[request.param]())


def trajectory(pm, state):
    """``t -> (q(t), v(t))`` through ``state`` at t = 0 with the state's velocity and acceleration.

    ``q(t) = integrate(q0, v t + a t^2 / 2)`` and ``v(t) = v + a t``; the
    discrepancy with the exact velocity is even in t, so central differences
    at t = 0 stay second-order accurate.
    """
    q0, v, a = pm.state_to_pin(state)
    return lambda t: (pin.integrate(pm.model, q0, v * t + 0.5 * a * t * t), v + a * t)


def central(f, h):
    return (f(h) - f(-h)) / (2 * h), (f(h) - 2 * f(0.0) + f(-h)) / (h * h)


# -- (a) state conversion ---------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_state_roundtrip(pm, seed):
    s = ref.random_state(pm.machine, np.random.default_rng(seed))
    s2 = pm.pin_to_state(*pm.state_to_pin(s))
    for name in ("base_position", "base_rotation", "base_velocity", "base_angular_velocity",
                 "base_acceleration", "base_angular_acceleration", "q", "dq", "ddq"):
        np.testing.assert_allclose(getattr(s2, name), getattr(s, name), atol=1e-12, err_msg=name)


@pytest.mark.parametrize("seed", SEEDS)
def test_state_conversion_by_finite_differences(pm, seed):
    s = ref.random_state(pm.machine, np.random.default_rng(seed))
    traj = trajectory(pm, s)
    pose = lambda t: pm.pin_to_state(traj(t)[0])  # noqa: E731
    h = 1e-4
    vel, acc = central(lambda t: pose(t).base_position, h)
    np.testing.assert_allclose(vel, s.base_velocity, atol=1e-7)
    np.testing.assert_allclose(acc, s.base_acceleration, atol=1e-5)

    def omega(t, d=1e-6):
        return pin.log3(pose(t + d).base_rotation @ pose(t - d).base_rotation.T) / (2 * d)

    np.testing.assert_allclose(omega(0.0), s.base_angular_velocity, atol=1e-7)
    eps, _ = central(omega, 1e-3)
    np.testing.assert_allclose(eps, s.base_angular_acceleration, atol=1e-4)
    qd, qdd = central(lambda t: pose(t).q, h)
    np.testing.assert_allclose(qd, s.dq, atol=1e-7)
    np.testing.assert_allclose(qdd, s.ddq, atol=1e-5)
    # Pinocchio's own classical acceleration of the body origin
    q, v, a = pm.state_to_pin(s)
    pin.forwardKinematics(pm.model, pm.data, q, v, a)
    np.testing.assert_allclose(pm.data.v[pm.root_id].linear, s.base_rotation.T @ s.base_velocity, atol=1e-12)
    acc_lwa = pin.getFrameClassicalAcceleration(pm.model, pm.data, pm.root_id, pin.SE3.Identity(), ref.LWA)
    np.testing.assert_allclose(acc_lwa.linear, s.base_acceleration, atol=1e-12)
    np.testing.assert_allclose(acc_lwa.angular, s.base_angular_acceleration, atol=1e-12)


# -- (b) body equations ------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_body_equations_at_rest_are_gravity(pm, seed):
    rng = np.random.default_rng(seed)
    s = ref.random_state(pm.machine, rng)
    rest = State.at_rest(s.q, s.base_position, s.base_rotation)
    M, g = pm.machine.total_mass, pm.machine.gravity_array
    H, E01, E11, _ = pm.rnea(rest)
    np.testing.assert_allclose(E01, -M * g, atol=1e-10)
    np.testing.assert_allclose(E11, np.cross(pm.center_of_mass(rest), -M * g), atol=1e-10)
    # an external wrench enters with a minus sign: E01 = ... - F, E11 = ... - M
    f, m = rng.normal(size=3), rng.normal(size=3)
    _, E01f, E11f, _ = pm.rnea(rest, f, m)
    np.testing.assert_allclose(E01f, E01 - f, atol=1e-10)
    np.testing.assert_allclose(E11f, E11 - m, atol=1e-10)


@pytest.mark.parametrize("seed", SEEDS)
def test_body_equations_are_momentum_rates(pm, seed):
    s = ref.random_state(pm.machine, np.random.default_rng(seed))
    traj = trajectory(pm, s)
    M, g = pm.machine.total_mass, pm.machine.gravity_array

    def momentum(t):
        q, v = traj(t)
        hg = pin.computeCentroidalMomentum(pm.model, pm.data, q, v)
        c = pm.data.com[0]
        return np.r_[hg.linear, hg.angular + np.cross(c, hg.linear)]  # about the world origin

    rate, _ = central(momentum, 1e-4)
    c = pm.center_of_mass(s)
    _, E01, E11, _ = pm.rnea(s)
    scale = 1 + np.abs(rate).max()
    np.testing.assert_allclose(E01, rate[0:3] - M * g, atol=1e-6 * scale)
    np.testing.assert_allclose(E11, rate[3:6] - np.cross(c, M * g), atol=1e-6 * scale)


# -- (c) feet -------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_foot_jacobian_columns(pm, seed):
    s = ref.random_state(pm.machine, np.random.default_rng(seed))
    E = pm.foot_jacobians(s)
    h = 1e-6
    for j in range(pm.machine.n_legs):
        for i in range(3):
            dq = np.zeros_like(s.q)
            dq[j, i] = h
            plus = pm.foot_positions(State.at_rest(s.q + dq, s.base_position, s.base_rotation))
            minus = pm.foot_positions(State.at_rest(s.q - dq, s.base_position, s.base_rotation))
            np.testing.assert_allclose((plus - minus)[j] / (2 * h), E[j][:, i], atol=1e-8)
            np.testing.assert_allclose(np.delete(plus - minus, j, axis=0), 0.0, atol=1e-14)
    # the paper's leg basis: e = p for a prismatic joint, p x (O_t - O) for a revolute one
    feet = pm.foot_positions(s)
    for j, leg in enumerate(pm.machine.legs):
        for i, joint in enumerate(leg.joints):
            oMi = pm.data.oMi[int(pm.joint_ids[j, i])]
            p = oMi.rotation @ joint.axis_array
            e = np.cross(p, feet[j] - oMi.translation) if joint.revolute else p
            np.testing.assert_allclose(E[j][:, i], e, atol=1e-12)


@pytest.mark.parametrize("seed", SEEDS)
def test_foot_velocity_and_acceleration(pm, seed):
    s = ref.random_state(pm.machine, np.random.default_rng(seed))
    traj = trajectory(pm, s)
    vel, acc = central(lambda t: pm.foot_positions(pm.pin_to_state(traj(t)[0])), 1e-4)
    np.testing.assert_allclose(pm.foot_velocities(s), vel, atol=1e-7)
    np.testing.assert_allclose(pm.foot_accelerations(s), acc, atol=1e-5)
    Jc = pm.contact_jacobians(s)
    np.testing.assert_allclose(Jc @ pm.state_to_pin(s)[1], vel, atol=1e-7)


# -- (d) KKT distribution --------------------------------------------------------------
STANCES = [(1, 0, 1, 0, 1, 0), (0, 1, 0, 1, 0, 1), (1, 1, 0, 0, 1, 1), (1, 1, 1, 1, 1, 0), (1,) * 6]


def _constraints(pm, s, legs):
    feet = pm.foot_positions(s)
    return np.hstack([np.vstack([np.eye(3), ref.skew(feet[j])]) for j in legs])


@pytest.mark.parametrize("stance", STANCES)
@pytest.mark.parametrize("seed", SEEDS)
def test_kkt_distribution_is_admissible_and_optimal(pm, stance, seed):
    rng = np.random.default_rng(seed)
    s = ref.random_state(pm.machine, rng)
    stance = np.array(stance, dtype=bool)
    k = rng.uniform(0.2, 5.0, (6, 3)) * pm.machine.default_weights()
    d = pm.kkt_distribution(s, stance, k)
    H, E01, E11, tau = pm.rnea(s)
    scale = 1 + np.abs(tau).max()
    assert np.abs(pm.residual(s, stance, d.gdf, d.reactions)).max() < 1e-9 * scale
    np.testing.assert_allclose(d.gdf[~stance], H[~stance], atol=0)
    assert np.all(d.reactions[~stance] == 0)
    # null-space perturbations keep admissibility and never lower the cost
    legs = np.flatnonzero(stance)
    A = _constraints(pm, s, legs)
    N = np.linalg.svd(A)[2][6:].T
    E = pm.foot_jacobians(s)
    F0 = d.reactions[legs].ravel()
    for _ in range(10):
        F = (F0 + N @ rng.normal(0, 1 + np.abs(F0).max(), N.shape[1])).reshape(-1, 3)
        R = np.zeros_like(d.reactions)
        R[legs] = F
        Q = H - np.einsum("jab,ja->jb", E, R)
        assert np.abs(pm.residual(s, stance, Q, R)).max() < 1e-9 * scale
        assert np.sum(k[legs] * Q[legs] ** 2) >= d.cost * (1 - 1e-12)
    # the same optimum by a null-space parametrisation (a different method)
    Fp = np.linalg.lstsq(A, np.r_[E01, E11], rcond=None)[0]
    W = np.zeros((3 * len(legs), 3 * len(legs)))
    for n, j in enumerate(legs):
        W[3 * n:3 * n + 3, 3 * n:3 * n + 3] = E[j] @ np.diag(k[j]) @ E[j].T
    h = np.concatenate([E[j] @ (k[j] * H[j]) for j in legs])
    z = np.linalg.solve(N.T @ W @ N, N.T @ (h - W @ Fp))
    np.testing.assert_allclose((Fp + N @ z).reshape(-1, 3), d.reactions[legs], atol=1e-8 * scale)


def test_residual_flags_wrong_distributions(pm):
    s = ref.random_state(pm.machine, np.random.default_rng(5))
    stance = np.array(STANCES[0], dtype=bool)
    d = pm.kkt_distribution(s, stance, pm.machine.default_weights())
    gdf = d.gdf.copy()
    gdf[0, 1] += 1e-3
    assert np.abs(pm.residual(s, stance, gdf, d.reactions)).max() > 1e-4
    reactions = d.reactions.copy()
    reactions[1] = (0, 0, 1.0)  # a force on a swing foot
    assert np.abs(pm.residual(s, stance, d.gdf, reactions)).max() >= 1.0


# -- (e) the paper's example -------------------------------------------------------------
@pytest.mark.parametrize("moving", [False, True])
def test_paper_example_cartesian_tripod(moving):
    m = machines.cartesian_hexapod(up="y")
    pm = ref.PinMachine.from_machine(m)
    rng = np.random.default_rng(3)
    q = ref.nominal_q(m) + rng.uniform(-0.04, 0.04, (6, 3))
    q[:, 2] = 0.15  # feet at one height
    s = State.at_rest(q, base_position=(0.1, 0.4, -0.05))
    if moving:  # uniform straight motion: W = 0, omega = eps = 0, ddq = 0
        s = State(s.base_position, s.base_rotation, (0.3, 0.0, 0.1), np.zeros(3), np.zeros(3), np.zeros(3),
                  q, rng.normal(0, 0.1, q.shape), np.zeros_like(q))
    stance = np.array([n in ("RF", "LM", "RH") for n in m.leg_names])
    d = pm.kkt_distribution(s, stance, m.default_weights())
    legs = np.flatnonzero(stance)
    np.testing.assert_allclose(d.gdf[legs, :2], 0.0, atol=1e-9)
    H = pm.rnea(s).H
    np.testing.assert_allclose(H[:, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(H[:, 2], -m.legs[0].links[2].mass * 9.81, rtol=1e-12)
    feet, c = pm.foot_positions(s), pm.center_of_mass(s)
    lam = np.linalg.solve(np.vstack([feet[legs][:, [0, 2]].T, np.ones(3)]), np.r_[c[[0, 2]], 1.0])
    assert np.all((lam > 0) & (lam < 1)), "CoM projection must lie inside the support triangle"
    np.testing.assert_allclose(d.reactions[legs, 1], lam * m.total_mass * 9.81, atol=1e-9)
    np.testing.assert_allclose(d.reactions[legs][:, [0, 2]], 0.0, atol=1e-9)


# -- from_machine against Pinocchio's URDF parser ------------------------------------------
def _urdf_text(machine: Machine) -> str:
    """A minimal URDF of a machine, written here from the URDF specification."""
    def num(v):
        return " ".join(repr(float(x)) for x in v)

    def link(lk):
        I, c = lk.inertial.inertia, lk.inertial.com
        return (f'<link name="{lk.name}"><inertial><origin xyz="{num(c)}" rpy="0 0 0"/>'
                f'<mass value="{lk.mass!r}"/><inertia ixx="{I[0][0]!r}" ixy="{I[0][1]!r}" ixz="{I[0][2]!r}" '
                f'iyy="{I[1][1]!r}" iyz="{I[1][2]!r}" izz="{I[2][2]!r}"/></inertial></link>')

    parts = [f'<robot name="{machine.name}">', link(machine.body)]
    for leg in machine.legs:
        parent = machine.body.name
        for jt, lk in zip(leg.joints, leg.links):
            parts += [link(lk), f'<joint name="{jt.name}" type="{jt.kind}"><parent link="{parent}"/>'
                      f'<child link="{lk.name}"/><origin xyz="{num(jt.origin_xyz)}" rpy="{num(jt.origin_rpy)}"/>'
                      f'<axis xyz="{num(jt.axis)}"/><limit lower="-10" upper="10" effort="100" velocity="10"/>'
                      '</joint>']
            parent = lk.name
    return "\n".join(parts + ["</robot>"])


def _compare(a, b, s, stance):
    ra, rb = a.rnea(s), b.rnea(s)
    for x, y in zip(ra[:3], rb[:3]):
        np.testing.assert_allclose(x, y, atol=1e-10)
    np.testing.assert_allclose(a.foot_positions(s), b.foot_positions(s), atol=1e-12)
    np.testing.assert_allclose(a.foot_jacobians(s), b.foot_jacobians(s), atol=1e-12)
    np.testing.assert_allclose(a.foot_accelerations(s), b.foot_accelerations(s), atol=1e-10)
    w = a.machine.default_weights()
    np.testing.assert_allclose(a.kkt_distribution(s, stance, w).gdf, b.kkt_distribution(s, stance, w).gdf,
                               atol=1e-8)


@pytest.mark.parametrize("seed", SEEDS)
def test_from_machine_matches_urdf_parser(pm, seed, tmp_path):
    path = tmp_path / "machine.urdf"
    path.write_text(_urdf_text(pm.machine))
    pu = ref.PinMachine.from_urdf(path, pm.machine)
    assert pu.total_mass == pytest.approx(pm.machine.total_mass, rel=1e-12)
    _compare(pm, pu, ref.random_state(pm.machine, np.random.default_rng(seed)), np.array(STANCES[0], bool))


# -- real URDFs --------------------------------------------------------------------------------
def _machine_from_pinocchio(path) -> Machine:
    """A gaitopt Machine read off Pinocchio's parse of a quadruped URDF (fixed links merged)."""
    model = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    body_frames = {f.parentJoint: f.name for f in reversed(model.frames)
                   if f.type == pin.FrameType.BODY and f.placement.isIdentity()}

    def inertial(jid):
        Y = model.inertias[jid]
        return Inertial(Y.mass, Y.lever, Y.inertia)

    legs = []
    for top in (j for j in range(2, model.njoints) if model.parents[j] == 1):
        chain = [top, *(j for j in range(model.njoints) if model.parents[j] == top)]
        chain.append(next(j for j in range(model.njoints) if model.parents[j] == chain[1]))
        joints = []
        for jid in chain:
            jm, X = model.joints[jid], model.jointPlacements[jid]
            axis = {"X": (1, 0, 0), "Y": (0, 1, 0), "Z": (0, 0, 1)}[jm.shortname()[-1]]
            joints.append(Joint(model.names[jid], "revolute", axis, X.translation, pin.rpy.matrixToRpy(X.rotation)))
        foot = next(f for f in model.frames if f.parentJoint == chain[2] and f.type == pin.FrameType.BODY
                    and not f.placement.isIdentity())
        legs.append(Leg(model.names[top][:2], tuple(joints),
                        tuple(Link(body_frames[j], inertial(j)) for j in chain), foot.placement.translation))
    return Machine(model.name or "robot", Link(body_frames[1], inertial(1)), tuple(legs))


@pytest.mark.parametrize("relpath", ["solo_description/robots/solo12.urdf", "a1_description/urdf/a1.urdf"])
def test_from_urdf_on_example_robots(relpath):
    path = ref.example_robot_urdf(relpath)
    assert path.is_file()
    machine = _machine_from_pinocchio(path)
    pu = ref.PinMachine.from_urdf(path, machine)
    plain = pin.buildModelFromUrdf(str(path), pin.JointModelFreeFlyer())
    assert pu.total_mass == pytest.approx(pin.computeTotalMass(plain), rel=1e-12)
    assert machine.total_mass == pytest.approx(pu.total_mass, rel=1e-12)
    s = ref.random_state(machine, np.random.default_rng(0), q0=np.tile([0.0, 0.8, -1.6], (4, 1)))
    # the foot contact frames sit where the URDF's foot links are
    feet = pu.foot_positions(s)
    leaf = [f for f in pu.model.frames if f.type == pin.FrameType.BODY and f.name.lower().endswith("foot")]
    np.testing.assert_allclose(sorted(map(tuple, feet)),
                               sorted(tuple(pu.data.oMf[pu.model.getFrameId(f.name)].translation) for f in leaf),
                               atol=1e-12)
    _compare(pu, ref.PinMachine.from_machine(machine), s, np.array([1, 1, 1, 0], bool))


def test_from_urdf_rejects_a_link_that_is_not_its_joint_frame():
    path = ref.example_robot_urdf("solo_description/robots/solo12.urdf")
    machine = _machine_from_pinocchio(path)
    leg = machine.legs[0]
    wrong = Leg(leg.name, leg.joints, (leg.links[0], leg.links[1], Link("FL_FOOT", leg.links[2].inertial)), leg.foot)
    bad = Machine(machine.name, machine.body, (wrong,) + machine.legs[1:])
    with pytest.raises(ValueError, match="FL_FOOT"):
        ref.PinMachine.from_urdf(path, bad)


@pytest.mark.parametrize("relpath", ["solo_description/robots/solo12.urdf", "a1_description/urdf/a1.urdf"])
def test_gaitopt_urdf_loader(relpath):
    from gaitopt.machine.urdf import load_urdf

    path = ref.example_robot_urdf(relpath)
    machine = load_urdf(path)
    pu = ref.PinMachine.from_urdf(path, machine)
    assert pu.total_mass == pytest.approx(machine.total_mass, rel=1e-9)
    s = ref.random_state(machine, np.random.default_rng(1), q0=np.tile([0.0, 0.8, -1.6], (machine.n_legs, 1)))
    _compare(pu, ref.PinMachine.from_machine(machine), s, np.array([1, 1, 1] + [0] * (machine.n_legs - 3), bool))


def test_gaitopt_urdf_writer(pm, tmp_path):
    from gaitopt.machine.urdf_writer import machine_to_urdf

    path = tmp_path / "written.urdf"
    path.write_text(machine_to_urdf(pm.machine))
    _compare(pm, ref.PinMachine.from_urdf(path, pm.machine), ref.random_state(pm.machine, np.random.default_rng(2)),
             np.array(STANCES[1], bool))


def test_example_robot_urdf_missing():
    with pytest.raises(FileNotFoundError):
        ref.example_robot_urdf("no_such_robot/robot.urdf")


@pytest.mark.parametrize("name", sorted(MACHINES))
def test_nominal_and_random_states_respect_limits(name):
    m = MACHINES[name]()
    lo, hi = m.limits("lower"), m.limits("upper")
    for q in [ref.nominal_q(m)] + [ref.random_state(m, np.random.default_rng(i)).q for i in range(20)]:
        assert np.all(q >= lo) and np.all(q <= hi)
    pmach = ref.PinMachine.from_machine(m)
    feet = pmach.foot_positions(State.at_rest(ref.nominal_q(m)))
    up = -m.gravity_array / np.linalg.norm(m.gravity_array)
    assert np.all(feet @ up < -0.05), "nominal posture: feet below the body"
