"""The distribution for two, one and no stance legs against the independent Pinocchio reference.

The reference here is assembled from Pinocchio's quantities only (RNEA: H, E_01, E_11; the feet and the
stance feet's Jacobians): with moments about the first stance foot, the wrench map G of the stance feet,
its range and the orthogonal complement from an SVD, the unproducible part of the base wrench as the
projection on that complement, and the optimal reactions as a least-squares solve of J over the null
space of G, on top of the minimum-norm reactions that produce the rest.

- On states corrected (through the body accelerations, with Pinocchio) to satisfy the motion
  conditions: gaitopt's GDF, reactions and J equal the reference, the conditions vanish and Pinocchio's
  free-floating equations hold with gaitopt's distribution.
- On random states: the conditions equal the unproducible part of the wrench, and the GDF follow the
  producible part.
- Finite differences of the new functions' derivatives; ``distribute`` / ``distribute_batch`` errors.

Errors are relative to ``max(1, max|reference|)`` over the compared array.
"""
from __future__ import annotations

from dataclasses import replace
from itertools import combinations

import casadi as ca
import numpy as np
import pytest

import reference as ref
from reference import build, check
from gaitopt.errors import MotionConditionError, NoSupportBasisError, SingularLegError
from gaitopt.mechanics import pointwise as api
from gaitopt.mechanics import records
from gaitopt.mechanics.distribution import kkt_function
from gaitopt.mechanics.general import (CONDITION_SIZE, condition_scale, general_function,
                                       stance_class)
from gaitopt.mechanics.state import State

TOL = 1e-9
MACHINES = ("hexapod", "mixed", "a1")
SEEDS = (0, 1, 2, 3)


# -- the reference -----------------------------------------------------------------------------------
reference = ref.few_leg_distribution


def expected_conditions(pm, s, stance, unprod):
    """Our conditions' meaning in terms of the reference's unproducible wrench (moments about the first foot)."""
    legs = np.flatnonzero(stance)
    if legs.size == 2:
        feet = pm.foot_positions(s)[legs]
        n = (feet[1] - feet[0]) / np.linalg.norm(feet[1] - feet[0])
        return n @ unprod[3:], np.r_[np.zeros(3), n * (n @ unprod[3:])]
    if legs.size == 1:
        return unprod[3:], np.r_[np.zeros(3), unprod[3:]]
    return unprod, unprod


def supported(pm, s, stance, f_ext=None, m_ext=None):
    """``s`` with body accelerations corrected (by Pinocchio) so that the motion conditions hold.

    Two feet: the angular acceleration along a fixed direction; one foot: the angular acceleration;
    flight: the linear and angular accelerations. The unproducible wrench is affine in them."""
    f_ext = np.zeros(3) if f_ext is None else f_ext
    m_ext = np.zeros(3) if m_ext is None else m_ext
    m = int(np.sum(stance))
    n_par = {2: 1, 1: 3, 0: 6}[m]
    dirs = np.eye(6)[:, 3:] if m == 1 else (np.eye(6) if m == 0 else np.array([[0, 0, 0, 0.6, 0.0, 0.8]]).T)

    def moved(t):
        d = dirs @ t
        return replace(s, base_acceleration=s.base_acceleration + d[:3],
                       base_angular_acceleration=s.base_angular_acceleration + d[3:])

    def residual(t):
        ones = np.ones((pm.machine.n_legs, 3))
        c, _ = expected_conditions(pm, moved(t), stance, reference(pm, moved(t), stance, ones, f_ext, m_ext)[3])
        return np.atleast_1d(c)

    r0 = residual(np.zeros(n_par))
    Jm = np.array([residual(np.eye(n_par)[i]) - r0 for i in range(n_par)]).T
    return moved(np.linalg.solve(Jm, -r0))


def stance_of(machine, legs):
    return np.isin(np.arange(machine.n_legs), [machine.leg_index(n) for n in legs])


def stance_sets(machine):
    """Pairs (diagonal, lateral, front), single legs and flight, in this order."""
    names = machine.leg_names
    if machine.n_legs == 4:  # every pair (diagonal, lateral, front, hind) and every single leg
        pairs = list(combinations(names, 2))
        singles = [(n,) for n in names]
    else:
        pairs = [("RF", "LH"), ("RF", "RH"), ("LM", "RM")]
        singles = [(names[0],), (names[-1],)]
    return [stance_of(machine, p) for p in pairs + singles] + [np.zeros(machine.n_legs, bool)]


def evaluate(machine, s, stance, k):
    f = general_function(machine, stance_class(stance.sum()))
    out = f(s.to_vector(), stance.astype(float), k.T, np.zeros(3), np.zeros(3))
    return (np.asarray(out[0]).T, np.asarray(out[1]).T, float(out[2]), np.asarray(out[3]).ravel())


def weights(machine, rng):
    return machine.default_weights() * rng.uniform(0.5, 2.0, (machine.n_legs, 3))


# -- against the reference -------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", MACHINES)
def test_supported_states_equal_reference(name, seed):
    m, pm = build(name)
    rng = np.random.default_rng(100 + seed)
    for stance in stance_sets(m):
        s = supported(pm, ref.random_state(m, rng), stance)
        k = weights(m, rng)
        gdf, F, J, cond = evaluate(m, s, stance, k)
        rg, rF, rJ, unprod, rank = reference(pm, s, stance, k)
        tag = stance_class(stance.sum())
        assert rank == {2: 5, 1: 3, 0: 0}[int(stance.sum())]
        assert cond.shape == (CONDITION_SIZE[tag],)
        mg = m.total_mass * 9.81
        check(f"{tag} supported: reference unproducible wrench", unprod, np.zeros(6), scale=mg)
        check(f"{tag} supported: conditions", cond, np.zeros_like(cond), scale=mg)
        check(f"{tag} gdf", gdf, rg)
        check(f"{tag} reactions", F, rF)
        if tag != "flight":
            check(f"{tag} cost", J, rJ, scale=rJ)
        else:
            assert J == 0.0
        res = pm.residual(s, stance, gdf, F)
        check(f"{tag} residual of the equations of motion", res, np.zeros_like(res),
              scale=max(1.0, np.abs(pm.rnea(s).tau).max()))
        if tag == "pair":  # the squeeze is a real optimum: moving along the line raises J
            legs = np.flatnonzero(stance)
            n = F[legs[1]] * 0 + (pm.foot_positions(s)[legs[1]] - pm.foot_positions(s)[legs[0]])
            n /= np.linalg.norm(n)
            E = pm.foot_jacobians(s)
            for eps in (-1.0, 1.0):
                F2 = F.copy()
                F2[legs[0]] -= eps * n
                F2[legs[1]] += eps * n
                Q2 = pm.rnea(s).H - np.einsum("jab,ja->jb", E, F2)
                assert np.sum(k[legs] * Q2[legs] ** 2) > J


@pytest.mark.parametrize("seed", SEEDS)
@pytest.mark.parametrize("name", MACHINES)
def test_conditions_are_the_unproducible_wrench(name, seed):
    m, pm = build(name)
    rng = np.random.default_rng(200 + seed)
    for stance in stance_sets(m):
        s = ref.random_state(m, rng)
        k = weights(m, rng)
        gdf, F, J, cond = evaluate(m, s, stance, k)
        rg, rF, rJ, unprod, _ = reference(pm, s, stance, k)
        tag = stance_class(stance.sum())
        c, wrench = expected_conditions(pm, s, stance, unprod)
        assert np.abs(unprod).max() > 1e-3 * m.total_mass  # the random state is not supported
        check(f"{tag} violated: conditions", cond, np.atleast_1d(c))
        check(f"{tag} violated: unproducible wrench is the conditions' couple", wrench, unprod)
        # the reactions produce exactly the rest of the wrench, optimally
        check(f"{tag} violated: gdf", gdf, rg)
        check(f"{tag} violated: reactions", F, rF)


@pytest.mark.parametrize("name", ["hexapod", "a1"])
def test_external_wrench(name):
    m, pm = build(name)
    rng = np.random.default_rng(8)
    f, mo = rng.normal(0, 0.3 * m.total_mass * 9.81, 3), rng.normal(0, 2.0, 3)
    k = m.default_weights()
    for stance in stance_sets(m):
        tag = stance_class(stance.sum())
        s = supported(pm, ref.random_state(m, rng), stance, f, mo)
        out = general_function(m, tag)(s.to_vector(), stance.astype(float), k.T, f, mo)
        rg, rF, _, unprod, _ = reference(pm, s, stance, k, f, mo)
        check(f"{tag} gdf with f_ext", np.asarray(out[0]).T, rg)
        check(f"{tag} reactions with f_ext", np.asarray(out[1]).T, rF)
        check(f"{tag} conditions with f_ext", np.asarray(out[3]).ravel(), np.zeros(CONDITION_SIZE[tag]),
              scale=m.total_mass * 9.81)
        res = pm.residual(s, stance, np.asarray(out[0]).T, np.asarray(out[1]).T, f, mo)
        check(f"{tag} residual with f_ext", res, np.zeros_like(res), scale=max(1.0, np.abs(pm.rnea(s, f, mo).tau).max()))
        d = api.distribute(m, s, stance, f_ext=f, m_ext=mo)
        check(f"{tag} distribute with f_ext", d.gdf, rg)
        with pytest.raises(MotionConditionError):  # without the wrench the same state is not supported
            api.distribute(m, s, stance)


@pytest.mark.parametrize("name", ["hexapod", "mixed"])
def test_rigid_motion_of_the_scene(name):
    """Rotating and shifting the whole scene (gravity included) keeps J and the GDF, rotates the reactions
    and the vector conditions and keeps the scalar one (with the line's direction rotated along)."""
    m, pm = build(name)
    rng = np.random.default_rng(9)
    Rg = ref.random_rotation(rng)
    t = rng.normal(0, 2.0, 3)
    moved = m.with_gravity(Rg @ m.gravity_array)
    k = m.default_weights()
    for stance in stance_sets(m):
        s = ref.random_state(m, rng)
        s2 = State(Rg @ s.base_position + t, Rg @ s.base_rotation, Rg @ s.base_velocity,
                   Rg @ s.base_angular_velocity, Rg @ s.base_acceleration, Rg @ s.base_angular_acceleration,
                   s.q, s.dq, s.ddq)
        a, b = evaluate(m, s, stance, k), evaluate(moved, s2, stance, k)
        tag = stance_class(stance.sum())
        check(f"{tag} rigid motion gdf", b[0], a[0])
        check(f"{tag} rigid motion reactions", b[1], a[1] @ Rg.T)
        check(f"{tag} rigid motion cost", b[2], a[2], scale=max(1.0, a[2]))
        if tag == "pair":
            check("pair rigid motion condition", b[3], a[3])
        elif tag == "single":
            check("single rigid motion conditions", b[3], Rg @ a[3])
        else:  # E_11 is about the world origin: it moves with the origin shift
            check("flight rigid motion force", b[3][:3], Rg @ a[3][:3])
            check("flight rigid motion moment", b[3][3:], Rg @ a[3][3:] + np.cross(t, b[3][:3]))


@pytest.mark.compiled
@pytest.mark.slow
def test_compiled_backend_few_legs(tmp_path, monkeypatch):
    monkeypatch.setenv("GAITOPT_CACHE", str(tmp_path))
    m, pm = build("a1")
    rng = np.random.default_rng(12)
    sets = stance_sets(m)
    S = np.array([sets[kk % len(sets)] for kk in range(12)])
    states = [supported(pm, ref.random_state(m, rng), st) for st in S]
    api.distributor.cache_clear()
    try:
        b = api.distribute_batch(m, states, S, backend="c")
        assert any(p.suffix == ".so" for p in tmp_path.iterdir()), "nothing was compiled"
        for kk, s in enumerate(states):
            d = api.distribute(m, s, S[kk])
            check("compiled few legs gdf", b.gdf[kk], d.gdf)
            check("compiled few legs reactions", b.reactions[kk], d.reactions)
    finally:
        api.distributor.cache_clear()


@pytest.mark.parametrize("name", MACHINES)
def test_conditions_independent_of_world_origin(name):
    """A shift of the whole scene changes E_11 about O but not the moments about feet or lines."""
    m, pm = build(name)
    rng = np.random.default_rng(7)
    s = ref.random_state(m, rng)
    t = np.array([3.0, -2.0, 0.5])
    s2 = replace(s, base_position=s.base_position + t)
    k = m.default_weights()
    for stance in stance_sets(m)[:-1]:
        a, b = evaluate(m, s, stance, k), evaluate(m, s2, stance, k)
        check("origin shift conditions", b[3], a[3])
        check("origin shift gdf", b[0], a[0])


@pytest.mark.parametrize("name", MACHINES)
def test_multi_class_is_the_kkt_function(name):
    m, pm = build(name)
    s = ref.random_state(m, np.random.default_rng(3))
    stance = np.ones(m.n_legs)
    stance[1] = 0
    k = m.default_weights().T
    a = general_function(m, "multi")(s.to_vector(), stance, k, np.zeros(3), np.zeros(3))
    b = kkt_function(m)(s.to_vector(), stance, k, np.zeros(3), np.zeros(3))
    for i, j in ((0, 0), (1, 1), (2, 2), (4, 3), (5, 4)):
        np.testing.assert_array_equal(np.asarray(a[i]), np.asarray(b[j]))
    assert a[3].shape == (0, 1)


def test_condition_scale():
    m, _ = build("hexapod")
    w = m.total_mass * 9.81
    assert condition_scale(m, 2, 0.5) == pytest.approx((0.5 * w,), rel=1e-12)
    assert condition_scale(m, "single", 0.5) == pytest.approx((0.5 * w,) * 3, rel=1e-12)
    assert condition_scale(m, 0, 0.5) == pytest.approx((w,) * 3 + (0.5 * w,) * 3, rel=1e-12)
    assert condition_scale(m, 5, 0.5) == ()


# -- derivatives ---------------------------------------------------------------------------------------
@pytest.mark.parametrize("name", MACHINES)
def test_derivatives_by_finite_differences(name):
    m, pm = build(name)
    rng = np.random.default_rng(11)
    for stance in stance_sets(m)[::2] + [stance_sets(m)[-1]]:
        cls = stance_class(stance.sum())
        f = general_function(m, cls)
        s = ref.random_state(m, rng, scale=0.5)
        x0 = s.to_vector()
        k = m.default_weights().T
        xs = ca.MX.sym("x", x0.size)
        outs = f(xs, stance.astype(float), k, np.zeros(3), np.zeros(3))[:4]
        flat = ca.vertcat(*[ca.vec(o) for o in outs])
        jac = ca.Function("d_outputs", [xs], [ca.jacobian(flat, xs)])
        val = ca.Function("outputs", [xs], [flat])
        Jx = np.asarray(jac(x0))
        h = 1e-5
        fd = np.empty_like(Jx)
        for i in range(x0.size):
            d = np.zeros(x0.size)
            d[i] = h
            fd[:, i] = (np.asarray(val(x0 + d)).ravel() - np.asarray(val(x0 - d)).ravel()) / (2 * h)
        # the rotation entries of x are a matrix: perturbations leave SO(3), the formulas stay smooth in them
        check(f"{cls} derivative vs central differences", Jx, fd, tol=2e-6, scale=max(1.0, np.abs(Jx).max()))


# -- distribute and distribute_batch -----------------------------------------------------------------------
@pytest.mark.parametrize("name", MACHINES)
def test_distribute_supported_and_violated(name):
    m, pm = build(name)
    rng = np.random.default_rng(300)
    for stance in stance_sets(m):
        legs = [n for n, on in zip(m.leg_names, stance) if on]
        s = supported(pm, ref.random_state(m, rng), stance)
        d = api.distribute(m, s, legs)
        rg, rF, _, _, _ = reference(pm, s, stance, m.default_weights())
        check("distribute gdf", d.gdf, rg)
        check("distribute reactions", d.reactions, rF)
        assert d.method == "kkt" and d.conditions.shape == (CONDITION_SIZE[stance_class(len(legs))],)
        assert np.abs(d.conditions).max(initial=0) < 1e-9 * m.total_mass
        bad = replace(s, base_angular_acceleration=s.base_angular_acceleration + (0.3, -0.4, 0.5),
                      base_acceleration=s.base_acceleration + (0.0, 0.0, 1.0))
        with pytest.raises(MotionConditionError) as info:
            api.distribute(m, bad, legs)
        e, text = info.value, str(info.value)
        assert isinstance(e, ArithmeticError) and e.condition in text and abs(e.value) > e.tolerance
        assert f"{e.value:.6g}" in text and (" N m " in text or " N " in text)
        for leg in m.leg_names:
            assert (leg in text.split(":")[0]) == (leg in legs)
        if not legs:
            assert "flight" in text
        # at the tolerance's scale: slightly violated passes with a looser tolerance
        api.distribute(m, bad, legs, motion_tol=1e6)


def test_distribute_batch_mixed_counts():
    m, pm = build("hexapod")
    rng = np.random.default_rng(400)
    sets = stance_sets(m) + [stance_of(m, ["RF", "LM", "RH"]), np.ones(6, bool)]
    states, S = [], []
    for kk in range(24):
        st = sets[kk % len(sets)]
        s = ref.random_state(m, rng)
        states.append(supported(pm, s, st) if st.sum() <= 2 else s)
        S.append(st)
    S = np.array(S)
    b = api.distribute_batch(m, states, S)
    assert b.method == "kkt" and b.conditions.shape == (24, 6)
    for kk, s in enumerate(states):
        d = api.distribute(m, s, S[kk])
        check("batch mixed gdf", b.gdf[kk], d.gdf)
        check("batch mixed reactions", b.reactions[kk], d.reactions)
        check("batch mixed cost", b.cost[kk], d.cost, scale=max(1.0, d.cost))
        check("batch mixed conditions", b.conditions[kk, :d.conditions.size], d.conditions, scale=m.total_mass)
        assert np.all(b.conditions[kk, d.conditions.size:] == 0)
    # one violated state is named
    states[13] = ref.random_state(m, rng)
    with pytest.raises(MotionConditionError, match="at state 13") as info:
        api.distribute_batch(m, states, S)
    assert info.value.instant == "state 13" and info.value.value is not None
    # a common two-leg stance for all states
    pair = stance_sets(m)[0]
    sts = [supported(pm, ref.random_state(m, rng), pair) for _ in range(5)]
    bp = api.distribute_batch(m, sts, ["RF", "LH"])
    for kk, s in enumerate(sts):
        check("batch pair gdf", bp.gdf[kk], api.distribute(m, s, pair).gdf)
    unchecked = api.distribute_batch(m, states, S, check=False)
    assert np.abs(unchecked.conditions[13]).max() > 1e-3


def test_singular_and_coincident_few_legs():
    m, pm = build("hexapod")
    q = ref.nominal_q(m)
    q[m.leg_index("RF")] = (0.2, -0.4, 0.0)  # RF's knee stretched
    s = State.at_rest(q, (0.0, 0.0, 0.3))
    with pytest.raises(SingularLegError, match="leg 'RF'"):
        api.distribute(m, s, ["RF", "LH"])
    single = stance_of(m, ["RF"])
    good = supported(pm, State.at_rest(ref.nominal_q(m), (0, 0, 0.3)), single)
    api.distribute_batch(m, [good], ["RF"])
    with pytest.raises(SingularLegError, match="state 1"):
        api.distribute_batch(m, [good, supported(pm, s, single)], ["RF"])
    # two feet at one point (shifted by less than BASIS_TOL of the length scale): no line through them
    pair = stance_of(m, ["RF", "LH"])
    x = good.to_vector()[None]
    foot = pm.foot_positions(good)[None]
    foot[0, m.leg_index("LH")] = foot[0, m.leg_index("RF")] + 1e-9
    z = np.zeros((1, 6, 3))
    with pytest.raises(NoSupportBasisError, match="RF, LH coincide"):
        records.check_few(m, x, pair[None], np.ones((1, 6)), foot, z, z, np.zeros((1, 6)))
    foot[0, m.leg_index("LH")] += 1e-3
    records.check_few(m, x, pair[None], np.ones((1, 6)), foot, z, z, np.zeros((1, 6)))
