"""gaitopt's optimal distribution of the driving forces against the independent Pinocchio reference.

- :func:`gaitopt.mechanics.pointwise.distribute` (method "kkt") equals the reference's explicit
  KKT solution (:meth:`reference.PinMachine.kkt_distribution`) for every
  machine, random states and stance sets of 3 to N legs; its answer has a zero
  residual in Pinocchio's free-floating equations.
- With three stance legs the paper's method (6)-(12) gives the same optimum,
  for the best-conditioned three-support basis and for every admissible user-given one.
- Swing legs, weights, the paper's Section 5 example, invariance to a rigid
  motion of the scene, the batched evaluators (VM and compiled C) and the errors.

Errors are relative to ``max(1, max|reference|)`` over the compared array (the
cost: relative to the reference cost). Set ``GAITOPT_TEST_ERRORS=<file>`` to
append the worst error of every check to a file (JSON lines).
"""
from __future__ import annotations

from dataclasses import replace
from itertools import combinations

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

import reference as ref
from reference import build, check, check_cost, rel_err
from gaitopt.mechanics import pointwise as api
from gaitopt.machine import generators as machines
from gaitopt.mechanics.distribution import BASIS_CHOICES
from gaitopt.mechanics.dynamics import dynamics_function
from gaitopt.errors import MotionConditionError, NoSupportBasisError, SingularLegError, StanceError
from gaitopt.machine.model import Leg, Machine
from gaitopt.mechanics.state import State

TOL = 1e-9
# A user-given three-support basis with a small normalised |s| (down to 1e-3) makes the paper's 3x3 system (12)
# ill-conditioned; solved by Cholesky it still meets 1e-9 (worst seen ~3e-10), whereas CasADi's 3x3
# minor-expansion inverse (ca.solve) lost up to 1e-4 there.
USER_BASIS_TOL = TOL
SEEDS = (0, 1, 2)

MACHINE_NAMES = ref.TEST_MACHINE_NAMES

compiled = pytest.mark.compiled  # compiles generated C with gcc; deselect with -m "not compiled"


class Setup:
    def __init__(self, name):
        self.name = name
        self.machine, self.pm = build(name)
        self.n = self.machine.n_legs


@pytest.fixture(scope="module", params=MACHINE_NAMES)
def setup(request):
    return Setup(request.param)


def spread(feet) -> float:
    """Normalised non-collinearity of a set of points: max |a x b| / span^2 over pairs from the first point."""
    rel = feet - feet[0]
    span = np.ptp(feet, axis=0).max()
    best = max(np.linalg.norm(np.cross(rel[a], rel[b])) for a in range(len(rel)) for b in range(a + 1, len(rel)))
    return best / span ** 2


def stance_sets(n, rng, per_size=1):
    """All 3- and 4-leg sets of a quadruped; for more legs ``per_size`` random sets of each size 3..N."""
    if n == 4:
        return [np.isin(np.arange(4), c) for c in combinations(range(4), 3)] + [np.ones(4, bool)]
    out = []
    for size in range(3, n + 1):
        for _ in range(per_size if size < n else 1):
            out.append(np.isin(np.arange(n), rng.choice(n, size, replace=False)))
    return out


def random_case(setup, seed):
    """A random state and stance sets whose feet are far from collinear (resampled if needed)."""
    rng = np.random.default_rng(seed)
    for _ in range(20):
        s = ref.random_state(setup.machine, rng)
        sets = stance_sets(setup.n, rng)
        feet = setup.pm.foot_positions(s)
        if all(spread(feet[m]) > 0.05 for m in sets):
            return s, sets
    raise AssertionError("no well-spread stance sets found")


def swing_checks(tag, setup, s, stance, d):
    if stance.all():
        return
    H = setup.pm.rnea(s).H
    check(f"{tag} swing gdf = H", d.gdf[~stance], H[~stance])
    assert np.all(d.reactions[~stance] == 0), "a swing foot carries a force"


# -- the KKT method against the reference ---------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
def test_kkt_equals_reference(setup, seed):
    m, pm = setup.machine, setup.pm
    s, sets = random_case(setup, seed)
    w = m.default_weights()
    tau = pm.rnea(s).tau
    for stance in sets:
        names = [n for n, on in zip(m.leg_names, stance) if on]
        d = api.distribute(m, s, names if seed % 2 else stance, method="kkt")
        r = pm.kkt_distribution(s, stance, w)
        assert d.method == "kkt" and np.array_equal(d.stance, stance)
        check("kkt gdf", d.gdf, r.gdf)
        check("kkt reactions", d.reactions, r.reactions)
        check_cost("kkt cost", d.cost, r.cost)
        res = pm.residual(s, stance, d.gdf, d.reactions)
        check("kkt residual", res, np.zeros_like(res), scale=max(1.0, np.abs(tau).max()))
        swing_checks("kkt", setup, s, stance, d)
        assert d.gdf_by_joint()[m.legs[0].joints[1].name] == d.gdf[0, 1]


def test_kkt_with_external_wrench(setup):
    m, pm = setup.machine, setup.pm
    s, sets = random_case(setup, 10)
    rng = np.random.default_rng(10)
    f, mo = rng.normal(0, 0.3 * m.total_mass * 9.81, 3), rng.normal(0, 2.0, 3)
    w = m.default_weights()
    for stance in (sets[0], sets[-1]):  # three legs, all legs
        d = api.distribute(m, s, stance, method="kkt", f_ext=f, m_ext=mo)
        r = pm.kkt_distribution(s, stance, w, f, mo)
        assert rel_err(r.gdf, pm.kkt_distribution(s, stance, w).gdf) > 1e-3  # the wrench matters
        check("kkt gdf with f_ext", d.gdf, r.gdf)
        check("kkt reactions with f_ext", d.reactions, r.reactions)
        check_cost("kkt cost with f_ext", d.cost, r.cost)
        res = pm.residual(s, stance, d.gdf, d.reactions, f, mo)
        check("kkt residual with f_ext", res, np.zeros_like(res),
              scale=max(1.0, np.abs(pm.rnea(s, f, mo).tau).max()))
        if stance.sum() == 3:
            p = api.distribute(m, s, stance, method="paper", f_ext=f, m_ext=mo)
            check("paper gdf with f_ext", p.gdf, r.gdf)
            check("paper reactions with f_ext", p.reactions, r.reactions)


# -- the paper's method, three stance legs -------------------------------------------------------------
def triples(setup, rng):
    if setup.n == 4:
        return [np.isin(np.arange(4), c) for c in combinations(range(4), 3)]
    tripods = [[n in t for n in setup.machine.leg_names] for t in (("RF", "LM", "RH"), ("LF", "RM", "LH"))]
    return [np.array(t) for t in tripods] + [np.isin(np.arange(setup.n), rng.choice(setup.n, 3, replace=False))]


@pytest.mark.parametrize("seed", SEEDS)
def test_paper_equals_kkt(setup, seed):
    m, pm = setup.machine, setup.pm
    rng = np.random.default_rng(50 + seed)
    s = ref.random_state(m, rng)
    feet = pm.foot_positions(s)
    for stance in triples(setup, rng):
        if spread(feet[stance]) < 0.05:
            continue
        a = api.distribute(m, s, stance)  # "auto": the paper's method for three legs
        k = api.distribute(m, s, stance, method="kkt")
        r = pm.kkt_distribution(s, stance, m.default_weights())
        assert a.method == "paper" and a.basis in BASIS_CHOICES
        check("paper gdf vs kkt", a.gdf, k.gdf)
        check("paper reactions vs kkt", a.reactions, k.reactions)
        check_cost("paper cost vs kkt", a.cost, k.cost)
        check("paper gdf vs reference", a.gdf, r.gdf)
        res = pm.residual(s, stance, a.gdf, a.reactions)
        check("paper residual", res, np.zeros_like(res), scale=max(1.0, np.abs(pm.rnea(s).tau).max()))
        swing_checks("paper", setup, s, stance, a)


def test_every_basis_gives_the_same_optimum(setup):
    m, pm = setup.machine, setup.pm
    s, _ = random_case(setup, 20)
    feet = pm.foot_positions(s)
    stance = next(t for t in triples(setup, np.random.default_rng(20)) if spread(feet[t]) > 0.05)
    triple = tuple(np.flatnonzero(stance))
    quality = np.asarray(api.distributor(m).basis_quality(triple)(s.to_vector())).ravel()
    r = pm.kkt_distribution(s, stance, m.default_weights())
    used = 0
    for basis, q in zip(BASIS_CHOICES, quality):
        if basis in ((0, 1, 2), (3, 4, 5)):
            # r12 x e_2^k (or r13 x e_3^k) are all orthogonal to r12: never a basis
            assert q < 1e-12
            with pytest.raises(NoSupportBasisError, match="no three-support basis"):
                api.distribute(m, s, stance, method="paper", basis=basis)
            continue
        if q <= 1e-3:
            continue
        used += 1
        d = api.distribute(m, s, stance, method="paper", basis=basis)
        assert d.basis == basis
        check("user basis gdf", d.gdf, r.gdf, USER_BASIS_TOL)
        check("user basis reactions", d.reactions, r.reactions, USER_BASIS_TOL)
        check_cost("user basis cost", d.cost, r.cost, USER_BASIS_TOL)
    assert used >= (4 if setup.name.startswith("cartesian") else 10), f"only {used} admissible bases"


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.filter_too_much])
@given(name=st.sampled_from(["hexapod", "mixed", "cartesian_z", "a1"]), seed=st.integers(0, 2 ** 31),
       triple_index=st.integers(0, 100), basis=st.sampled_from(BASIS_CHOICES))
def test_random_basis_same_optimum_property(name, seed, triple_index, basis):
    m, pm = build(name)
    s = ref.random_state(m, np.random.default_rng(seed))
    all_triples = list(combinations(range(m.n_legs), 3))
    triple = all_triples[triple_index % len(all_triples)]
    stance = np.isin(np.arange(m.n_legs), triple)
    assume(spread(pm.foot_positions(s)[stance]) > 0.05)
    q = np.asarray(api.distributor(m).basis_quality(triple)(s.to_vector())).ravel()[BASIS_CHOICES.index(basis)]
    assume(q > 1e-3)
    d = api.distribute(m, s, stance, method="paper", basis=basis)
    k = api.distribute(m, s, stance, method="kkt")
    check("property basis gdf", d.gdf, k.gdf, USER_BASIS_TOL)
    check_cost("property basis cost", d.cost, k.cost, USER_BASIS_TOL)


# -- weights -----------------------------------------------------------------------------------------------
def _hexapod_with_unknown_efforts():
    """The hexapod with the effort limits of leg RF and of LM_femur removed."""
    m = machines.hexapod()
    legs = []
    for leg in m.legs:
        joints = tuple(replace(j, effort=None) if leg.name == "RF" or j.name == "LM_femur" else j
                       for j in leg.joints)
        legs.append(Leg(leg.name, joints, leg.links, leg.foot))
    return Machine(m.name + "_partial_effort", m.body, tuple(legs), m.gravity)


def test_default_weights_are_inverse_squared_efforts():
    m = _hexapod_with_unknown_efforts()
    pm = ref.PinMachine.from_machine(m)
    expected = np.array([[1.0 if j.effort is None else 1.0 / j.effort ** 2 for j in leg.joints] for leg in m.legs])
    assert expected[0].tolist() == [1, 1, 1] and expected[4, 1] == 1 and expected[1, 0] == pytest.approx(1 / 36)
    np.testing.assert_array_equal(m.default_weights(), expected)
    s = ref.random_state(m, np.random.default_rng(30))
    for stance in (np.array([1, 0, 1, 0, 1, 0], bool), np.array([1, 1, 0, 1, 1, 0], bool)):
        d = api.distribute(m, s, stance)  # weights=None: the defaults
        r = pm.kkt_distribution(s, stance, expected)
        check("default weights gdf", d.gdf, r.gdf)
        check_cost("default weights cost", d.cost, r.cost)
        # ignoring the unknown efforts (all 1/36) is a different optimum
        other = pm.kkt_distribution(s, stance, np.full((6, 3), 1 / 36))
        assert rel_err(other.gdf, r.gdf) > 1e-3


@pytest.mark.parametrize("name", ["go1", "hexapod"])
def test_custom_weights(name):
    m, pm = build(name)
    s = ref.random_state(m, np.random.default_rng(31))
    stance = np.array([1, 1, 1] + [1] + [0] * (m.n_legs - 4), bool)
    base = m.default_weights()
    if name == "go1":  # non-uniform efforts: the defaults are per joint
        assert len(np.unique(base)) == 2
        np.testing.assert_allclose(base, [[1 / j.effort ** 2 for j in leg.joints] for leg in m.legs], rtol=1e-15)
    names = m.joint_names
    custom = {names[1]: 50 * base[0, 1], names[5]: 0.02 * base[1, 2], names[9]: 5 * base[3, 0]}
    k = base.copy()
    k[0, 1], k[1, 2], k[3, 0] = custom[names[1]], custom[names[5]], custom[names[9]]
    d0 = api.distribute(m, s, stance)
    d = api.distribute(m, s, stance, weights=custom)
    r = pm.kkt_distribution(s, stance, k)
    check("custom weights gdf", d.gdf, r.gdf)
    check_cost("custom weights cost", d.cost, r.cost)
    assert rel_err(d.gdf, d0.gdf) > 1e-3  # the weights change the answer
    assert abs(d.gdf[0, 1]) < abs(d0.gdf[0, 1])  # a heavier weight lowers that GDF
    # an (N, 3) array, and the paper's method for three legs
    check("array weights gdf", api.distribute(m, s, stance, weights=k).gdf, r.gdf)
    three = np.array([1, 1, 1] + [0] * (m.n_legs - 3), bool)
    check("custom weights paper gdf", api.distribute(m, s, three, weights=custom).gdf,
          pm.kkt_distribution(s, three, k).gdf)


# -- the paper's example (Section 5) -------------------------------------------------------------------------
def _whole_com(pm, s):
    """CoM of the whole machine from the Machine's masses and the reference's forward kinematics."""
    m = pm.machine
    pm.foot_positions(s)  # forward kinematics
    total = m.body.mass * (s.base_position + s.base_rotation @ m.body.inertial.com_array)
    for j, leg in enumerate(m.legs):
        for i, link in enumerate(leg.links):
            total = total + link.mass * pm.data.oMi[int(pm.joint_ids[j, i])].act(link.inertial.com_array)
    return total / m.total_mass


@pytest.mark.parametrize("motion", ["base_only", "feet_still", "yawed"])
@pytest.mark.parametrize("tripod", [("RF", "LM", "RH"), ("LF", "RM", "LH")])
def test_paper_example_uniform_straight_motion(tripod, motion):
    m = machines.cartesian_hexapod(up="y")  # X forward, Y up, Z right; p_j3 = -j_1
    pm = ref.PinMachine.from_machine(m)
    rng = np.random.default_rng(["base_only", "feet_still", "yawed"].index(motion) + 10 * (tripod[0] == "LF"))
    up, g = np.array([0.0, 1.0, 0.0]), 9.81
    assert np.allclose(m.gravity_array, -g * up)
    stance = np.array([n in tripod for n in m.leg_names])
    q = ref.nominal_q(m) + rng.uniform(-0.04, 0.04, (6, 3))
    q[stance, 2] = 0.15  # stance feet at one height
    q[~stance, 2] = rng.uniform(0.0, 0.1, (~stance).sum())  # swing feet lifted
    R = ref.rpy_matrix((0, rng.uniform(-0.5, 0.5), 0)) if motion == "yawed" else np.eye(3)  # yaw about Y
    V = np.array([0.3, 0.0, 0.1])
    dq = np.zeros((6, 3))
    if motion == "feet_still":  # constant joint rates that keep the stance feet still: V + R sum(dq_i p_i) = 0
        for j, leg in enumerate(m.legs):
            P = np.array([R @ jt.axis_array for jt in leg.joints]).T
            dq[j] = np.linalg.solve(P, -V) if stance[j] else rng.normal(0, 0.1, 3)
    z = np.zeros(3)
    s = State((0.1, 0.4, -0.05), R, V, z, z, z, q, dq, np.zeros((6, 3)))
    if motion == "feet_still":
        np.testing.assert_allclose(pm.foot_velocities(s)[stance], 0.0, atol=1e-14)
    m03 = m.legs[0].links[2].mass
    assert all(leg.links[2].mass == m03 for leg in m.legs)  # all legs alike
    # closed-form statics: barycentric coordinates of the CoM's ground projection, M g shared out
    feet, c, M = pm.foot_positions(s), _whole_com(pm, s), m.total_mass
    np.testing.assert_allclose(c, pm.center_of_mass(s), atol=1e-14)
    legs = np.flatnonzero(stance)
    assert np.ptp(feet[legs] @ up) < 1e-14  # one height
    lam = np.linalg.solve(np.vstack([feet[legs][:, [0, 2]].T, np.ones(3)]), np.r_[c[[0, 2]], 1.0])
    assert np.all((lam > 0.05) & (lam < 0.95)), "the CoM projection must lie inside the support triangle"
    H = np.asarray(dynamics_function(m)(s.to_vector(), 0, 0)[2]).T
    np.testing.assert_allclose(H[:, :2], 0.0, atol=1e-12)  # H_j1 = H_j2 = 0
    np.testing.assert_allclose(H[:, 2], -m03 * g, rtol=1e-12)  # H_j3 = -m_03 g
    for method, weights in [("auto", None), ("kkt", None), ("paper", rng.uniform(0.1, 10, (6, 3)))]:
        d = api.distribute(m, s, stance, weights=weights, method=method)
        assert d.method == ("kkt" if method == "kkt" else "paper")
        # every horizontal GDF (lateral joint 1, longitudinal joint 2) of the stance legs is zero
        check("paper example horizontal gdf", d.gdf[legs, :2], np.zeros((3, 2)), scale=1.0)
        # Sign: the paper's F_j3 is gaitopt's Q_j3 of the vertical prismatic joint (axis -up, e_j3 = -up):
        # Q_j3 = H_j3 - e_j3 . F_rj = -m_03 g + F_rj . up, i.e. F_rj . up = m_03 g + F_j3 as in the paper.
        check("paper example vertical gdf", d.gdf[legs, 2] + m03 * g, lam * M * g)
        check("paper example reactions", d.reactions[legs], np.outer(lam * M * g, up))
        check("paper example swing gdf", d.gdf[~stance], H[~stance], scale=1.0)
    # the text's last line: sum_j (F_j3 + m_03 g) = M g
    assert np.sum(d.gdf[legs, 2] + m03 * g) == pytest.approx(M * g, rel=1e-12)


# -- invariance under a rigid motion of the whole scene ------------------------------------------------------------
def _rigid(s: State, Rg, t) -> State:
    return State(Rg @ s.base_position + t, Rg @ s.base_rotation, Rg @ s.base_velocity,
                 Rg @ s.base_angular_velocity, Rg @ s.base_acceleration, Rg @ s.base_angular_acceleration,
                 s.q, s.dq, s.ddq)


@settings(max_examples=20, deadline=None)
@given(name=st.sampled_from(["hexapod", "mixed", "cartesian_z", "solo12"]), seed=st.integers(0, 2 ** 31),
       quat=st.lists(st.floats(-1, 1), min_size=4, max_size=4), shift=st.lists(st.floats(-3, 3), min_size=3,
                                                                              max_size=3))
def test_cost_invariant_to_rigid_motion(name, seed, quat, shift):
    quat = np.array(quat)
    assume(np.linalg.norm(quat) > 0.1)
    m, pm = build(name)
    rng = np.random.default_rng(seed)
    s = ref.random_state(m, rng)
    stance = np.isin(np.arange(m.n_legs), rng.choice(m.n_legs, rng.integers(3, m.n_legs + 1), replace=False))
    assume(spread(pm.foot_positions(s)[stance]) > 0.05)
    Rg = pin.Quaternion(quat / np.linalg.norm(quat)).toRotationMatrix()
    moved = m.with_gravity(Rg @ m.gravity_array)
    s2 = _rigid(s, Rg, np.array(shift))
    d1 = api.distribute(m, s, stance, method="kkt")
    d2 = api.distribute(moved, s2, stance, method="kkt")
    check_cost("rigid motion cost", d2.cost, d1.cost)
    check("rigid motion gdf", d2.gdf, d1.gdf)
    check("rigid motion reactions", d2.reactions, d1.reactions @ Rg.T)
    if stance.sum() == 3:
        check_cost("rigid motion cost (paper)", api.distribute(moved, s2, stance, method="paper").cost, d1.cost)


# -- batched evaluation --------------------------------------------------------------------------------------
def _batch_vs_single(m, states, stance, method, backend, tag):
    b = api.distribute_batch(m, states, stance, method=method, backend=backend)
    assert len(b) == len(states) and b.method == method
    S = np.asarray(stance, bool)
    S = np.tile(S, (len(states), 1)) if S.ndim == 1 else S
    for kk, s in enumerate(states):
        d = api.distribute(m, s, S[kk], method=method)
        check(f"batch {tag} gdf", b.gdf[kk], d.gdf)
        check(f"batch {tag} reactions", b.reactions[kk], d.reactions)
        check_cost(f"batch {tag} cost", b.cost[kk], d.cost)
        assert np.array_equal(b.stance[kk], S[kk])


def _well_spread_states(m, pm, rng, n_states, stance_fn, **kw):
    states, stances = [], []
    while len(states) < n_states:
        s = ref.random_state(m, rng, **kw)
        stance = stance_fn(rng)
        if spread(pm.foot_positions(s)[stance]) > 0.05:
            states.append(s)
            stances.append(stance)
    return states, np.array(stances)


@pytest.mark.parametrize("name", ["hexapod", pytest.param("a1", marks=pytest.mark.slow)])
def test_batch_vm(name):
    m, pm = build(name)
    n = m.n_legs
    rng = np.random.default_rng(40)
    tripod = np.isin(np.arange(n), [0, 2, 4] if n == 6 else [0, 1, 3])
    states, _ = _well_spread_states(m, pm, rng, 50, lambda r: tripod)
    _batch_vs_single(m, states, tripod, "kkt", "vm", "vm kkt")
    _batch_vs_single(m, states, tripod, "paper", "vm", "vm paper")
    # a different stance per state: 3..N legs (kkt), and varying triples (paper)
    states, mixed = _well_spread_states(
        m, pm, rng, 50, lambda r: np.isin(np.arange(n), r.choice(n, r.integers(3, n + 1), replace=False)))
    _batch_vs_single(m, states, mixed, "kkt", "vm", "vm kkt")
    choices = [np.isin(np.arange(n), t) for t in (([0, 2, 4], [1, 3, 5], [0, 1, 5]) if n == 6 else
                                                  ([0, 1, 3], [0, 2, 3], [1, 2, 3]))]
    states, trip = _well_spread_states(m, pm, rng, 50, lambda r: choices[r.integers(3)])
    _batch_vs_single(m, states, trip, "paper", "vm", "vm paper")
    assert len({tuple(t) for t in trip}) == 3


@compiled
@pytest.mark.slow
def test_batch_compiled_c(tmp_path, monkeypatch):
    """The "c" backend (generated C compiled by gcc) on one quadruped; states near one pose so that
    few three-support bases (few compilations) are needed."""
    monkeypatch.setenv("GAITOPT_CACHE", str(tmp_path))  # really compile, in a private cache
    m, pm = build("solo12")
    rng = np.random.default_rng(0)
    s0 = ref.random_state(m, rng)
    stance = np.array([1, 0, 1, 1], bool)

    def near(r):
        s = ref.random_state(m, r, scale=0.3, q0=s0.q)
        return State(s0.base_position + s.base_position, s0.base_rotation, s.base_velocity, s.base_angular_velocity,
                     s.base_acceleration, s.base_angular_acceleration, s.q, s.dq, s.ddq)

    states = [near(rng) for _ in range(50)]
    assert all(spread(pm.foot_positions(s)[stance]) > 0.05 for s in states)
    api.distributor.cache_clear()  # a fresh "c" distributor compiles into tmp_path
    try:
        _batch_vs_single(m, states, stance, "kkt", "c", "c kkt")
        _batch_vs_single(m, states, stance, "paper", "c", "c paper")
        assert any(p.suffix == ".so" for p in tmp_path.iterdir()), "nothing was compiled"
    finally:
        api.distributor.cache_clear()  # do not leave functions that load .so files from tmp_path


# -- errors --------------------------------------------------------------------------------------------------
def test_fewer_than_three_stance_legs_at_rest_cannot_be_supported():
    """At rest on two feet, one foot or none the ground cannot hold the body: a motion condition fails."""
    m = machines.hexapod()
    s = State.at_rest(ref.nominal_q(m), (0.0, 0.0, 0.3))
    for stance in (["RF", "LM"], np.array([1, 0, 0, 0, 1, 0], bool)):
        with pytest.raises(MotionConditionError, match="moment about the line through the feet") as info:
            api.distribute(m, s, stance)
        assert "RF, LM" in str(info.value) and info.value.value != 0
        for other in ("RM", "RH", "LF", "LH"):
            assert other not in str(info.value)
    with pytest.raises(MotionConditionError, match="flight.*net force") as info:
        api.distribute(m, s, [False] * 6)
    # at rest the whole weight is unsupported: E_01 = -M g
    assert info.value.value == pytest.approx(m.total_mass * 9.81, rel=1e-12)
    with pytest.raises(MotionConditionError, match="at state 0: leg LH.*moment about the foot"):
        api.distribute_batch(m, [s], ["LH"])
    with pytest.raises(StanceError, match="exactly three"):
        api.distribute(m, s, ["RF", "LM"], method="paper")


def test_unknown_leg_names():
    m = machines.hexapod()
    s = State.at_rest(ref.nominal_q(m))
    with pytest.raises(StanceError, match="unknown leg") as info:
        api.distribute(m, s, ["RF", "LM", "XX", "RH"])
    assert "XX" in str(info.value) and "RF, RM, RH, LF, LM, LH" in str(info.value)
    with pytest.raises(StanceError, match="6 entries"):
        api.distribute(m, s, [True, True, True, False])
    with pytest.raises(StanceError, match="exactly three"):
        api.distribute(m, s, ["RF", "LM", "RH", "LF"], method="paper")


def _singular_state(m, leg):
    """The hexapod with ``leg``'s knee fully stretched (tibia 0): e_j2 and e_j3 are parallel."""
    q = ref.nominal_q(m)
    q[m.leg_index(leg)] = (0.2, -0.4, 0.0)
    return State.at_rest(q, (0.05, -0.02, 0.3), ref.rpy_matrix((0.1, -0.05, 0.3)))


TRIPOD = ["RF", "RH", "LM"]


# "auto" (the paper's method) with the singular leg as the paper's leg 1 of the triple; as leg 2 or 3 see
# test_singular_second_leg_paper_method_names_the_leg (a src bug)
SINGULAR_CASES = [(leg, "kkt", TRIPOD) for leg in TRIPOD] + [(leg, "kkt", TRIPOD + ["RM"]) for leg in TRIPOD] + [
    ("RF", "auto", TRIPOD), ("RH", "auto", ["RH", "LF", "LM"])]


@pytest.mark.parametrize("leg,method,stance", SINGULAR_CASES)
def test_singular_stance_leg(leg, method, stance):
    m = machines.hexapod()
    s = _singular_state(m, leg)
    j = m.leg_index(leg)
    E = ref.PinMachine.from_machine(m).foot_jacobians(s)[j]
    assert abs(np.linalg.det(E)) / np.prod(np.linalg.norm(E, axis=0)) < 1e-14  # the reference agrees: singular
    d = np.asarray(dynamics_function(m)(s.to_vector(), 0, 0)[5]).ravel()
    assert abs(d[j]) / np.prod(np.linalg.norm(E, axis=0)) < 1e-14
    with pytest.raises(SingularLegError, match="singular leg basis") as info:
        api.distribute(m, s, stance, method=method)
    assert info.value.leg == leg and f"leg '{leg}'" in str(info.value)
    # the same leg bent a little is fine
    q = s.q.copy()
    q[j, 2] = -0.5
    api.distribute(m, State.at_rest(q, s.base_position, s.base_rotation), stance, method=method)


def test_singular_second_leg_paper_method_names_the_leg():
    m = machines.hexapod()
    q = ref.nominal_q(m)
    q[m.leg_index("LM")] = 0.0  # LM straight out, knee stretched
    s = State.at_rest(q)
    triple = tuple(m.leg_index(n) for n in ("RF", "LM", "LH"))  # LM is the paper's leg 2
    d = np.asarray(dynamics_function(m)(s.to_vector(), 0, 0)[5]).ravel()
    assert d[m.leg_index("LM")] == 0.0  # exactly singular: every basis using leg 2 has NaN quality
    quality = np.asarray(api.distributor(m).basis_quality(triple)(s.to_vector())).ravel()
    assert np.isnan([q for b, q in zip(BASIS_CHOICES, quality) if min(b) < 3]).all()  # bases using e_LM^k
    with pytest.raises(SingularLegError, match="leg 'LM'"):  # the kkt method gets it right
        api.distribute(m, s, ["RF", "LM", "LH"], method="kkt")
    with pytest.raises(SingularLegError, match="leg 'LM'"):
        api.distribute(m, s, ["RF", "LM", "LH"])  # "auto" = paper: singular legs are checked before the basis


@pytest.mark.parametrize("leg", ["RH", "LM"])
def test_singular_leg_in_batch_is_named(leg):
    m = machines.hexapod()
    good = State.at_rest(ref.nominal_q(m))
    with pytest.raises(SingularLegError) as info:
        api.distribute_batch(m, [good, _singular_state(m, leg)], TRIPOD, method="kkt")
    assert info.value.leg == leg and "state 1" in str(info.value)


@pytest.mark.parametrize("method", ["auto", "kkt"])
def test_collinear_feet(method):
    m = machines.cartesian_hexapod()
    rng = np.random.default_rng(60)
    q = ref.nominal_q(m) + rng.uniform(-0.04, 0.04, (6, 3))
    side = [m.leg_index(n) for n in ("RF", "RM", "RH")]
    q[side, 0], q[side, 2] = 0.12, 0.2  # same lateral and vertical q: feet on one line
    s = State.at_rest(q, (0.1, 0.2, 0.3), ref.rpy_matrix((0.2, 0.1, -0.4)))
    feet = ref.PinMachine.from_machine(m).foot_positions(s)[side]
    assert np.linalg.norm(np.cross(feet[1] - feet[0], feet[2] - feet[0])) < 1e-15
    assert np.linalg.norm(feet[2] - feet[0]) > 0.3
    with pytest.raises(NoSupportBasisError) as info:
        api.distribute(m, s, ["RF", "RM", "RH"], method=method)
    assert all(n in str(info.value) for n in ("RF", "RM", "RH"))
    api.distribute(m, s, ["RF", "RM", "LH"], method=method)  # one foot off the line: fine
