"""The batched distribution, ``Distributor.distribute_batch`` (mapped functions evaluated through
``casadi.Function.buffer``), against the per-state :func:`gaitopt.mechanics.pointwise.distribute`.

- The batched KKT and paper variants equal the per-state ones (to 1e-9, relative to the size of the
  forces) with CasADi's virtual machine on a hexapod and a quadruped, and with compiled C on the hexapod;
  for one stance set, for a different stance set per state (3..N legs, several triples) and across the
  chunks a batch is cut into.
- The vectorised checks raise the class :func:`distribute` raises, for the first offending state, named
  ``state k``, with the leg for a singular leg and the same reason as the per-state error.
"""
from __future__ import annotations

import threading
import warnings

import casadi as ca
import numpy as np
import pytest


import reference as ref
from gaitopt.mechanics import pointwise as api
from gaitopt.machine import generators as machines
from gaitopt.mechanics.records import CHUNK, chunk_sizes, collinear_feet, singular_legs
from gaitopt.errors import (GaitoptError, MotionConditionError, NoSupportBasisError, SingularLegError,
                            StanceError)
from gaitopt.machine.urdf import load_urdf
from gaitopt.mechanics.state import State, stack_states

with warnings.catch_warnings():
    warnings.simplefilter("ignore", pytest.PytestUnknownMarkWarning)
    compiled = pytest.mark.compiled  # compiles generated C with gcc; deselect with -m "not compiled"

TOL = 1e-9
TRIPOD = ["RF", "RH", "LM"]
_MACHINES: dict = {}


def machine(name):
    if name not in _MACHINES:
        _MACHINES[name] = (machines.hexapod() if name == "hexapod" else
                           load_urdf(ref.example_robot_urdf("a1_description/urdf/a1.urdf")))
    return _MACHINES[name]


def feet(m, states) -> np.ndarray:
    """(K, N, 3) foot positions from gaitopt's dynamics function."""
    f = api.distributor(m).dynamics()
    return np.array([np.asarray(f(s.to_vector(), 0, 0)[6]).T for s in states])


def spread(pts) -> float:
    rel = pts - pts[0]
    best = max(np.linalg.norm(np.cross(rel[a], rel[b])) for a in range(len(rel)) for b in range(a + 1, len(rel)))
    return best / np.ptp(pts, axis=0).max() ** 2


def well_spread(m, rng, n, stance_fn, **kw):
    """``n`` random states and their stance masks (N,), feet far from collinear."""
    states, stances = [], []
    while len(states) < n:
        s, mask = ref.random_state(m, rng, **kw), stance_fn(rng)
        if spread(feet(m, [s])[0][mask]) > 0.05:
            states.append(s)
            stances.append(mask)
    return states, np.array(stances)


def rel_err(a, b) -> float:
    a, b = np.asarray(a), np.asarray(b)
    assert a.shape == b.shape, (a.shape, b.shape)
    return float(np.abs(a - b).max() / max(1.0, np.abs(b).max()))


def assert_per_state(m, b, states, S, method, tol=TOL):
    """``b`` equals :func:`api.distribute` state by state (VM, the default basis)."""
    assert len(b) == len(states) and b.gdf.shape == (len(states), m.n_legs, 3)
    assert b.reactions.shape == b.gdf.shape and b.cost.shape == (len(states),) and b.stance.shape == S.shape
    assert b.leg_names == m.leg_names and b.joint_names == m.joint_names
    for kk, s in enumerate(states):
        d = api.distribute(m, s, S[kk], method=method)
        assert rel_err(b.gdf[kk], d.gdf) <= tol, kk
        assert rel_err(b.reactions[kk], d.reactions) <= tol, kk
        assert abs(b.cost[kk] - d.cost) <= tol * d.cost, kk
        assert np.array_equal(b.stance[kk], S[kk])


def triple_mask(m, legs):
    return np.isin(np.arange(m.n_legs), legs)


# -- the batch equals the per-state distribution ------------------------------------------------------------
@pytest.mark.parametrize("check", [True, False])
@pytest.mark.parametrize("name", ["hexapod", pytest.param("a1", marks=pytest.mark.slow)])
def test_vm_one_stance(name, check):
    m = machine(name)
    tri = triple_mask(m, [0, 2, 4] if m.n_legs == 6 else [0, 1, 3])
    states, _ = well_spread(m, np.random.default_rng(1), 40, lambda r: tri)
    d = api.Distributor(m, "vm")
    for method, stance in (("kkt", tri), ("paper", tri), ("kkt", np.ones(m.n_legs, bool))):
        b = d.distribute_batch(states, stance, method=method, check=check)
        assert b.method == method
        assert_per_state(m, b, states, np.tile(stance, (len(states), 1)), method)
    b = api.distribute_batch(m, states, tri, check=check)  # the module-level function; "auto" = paper
    assert b.method == "paper"
    assert_per_state(m, b, states, np.tile(tri, (len(states), 1)), "paper")


@pytest.mark.parametrize("name", ["hexapod", pytest.param("a1", marks=pytest.mark.slow)])
def test_vm_mixed_stance_sets(name):
    """A different stance set per state: the states are grouped (and put back in order) correctly."""
    m = machine(name)
    n = m.n_legs
    rng = np.random.default_rng(2)
    states, S = well_spread(m, rng, 60, lambda r: triple_mask(m, r.choice(n, r.integers(3, n + 1), replace=False)))
    assert len({tuple(s) for s in S}) >= 5  # all five of a quadruped; more of a hexapod
    b = api.distribute_batch(m, states, S)
    assert b.method == "kkt"  # "auto" with more than three legs somewhere
    assert_per_state(m, b, states, S, "kkt")
    triples = [triple_mask(m, t) for t in ([[0, 2, 4], [1, 3, 5], [0, 1, 5], [2, 3, 4]] if n == 6 else
                                           [[0, 1, 3], [0, 2, 3], [1, 2, 3], [0, 1, 2]])]
    states, S = well_spread(m, rng, 80, lambda r: triples[r.integers(len(triples))])
    b = api.distribute_batch(m, states, S)
    assert b.method == "paper"
    assert_per_state(m, b, states, S, "paper")
    b2 = api.distribute_batch(m, stack_states(states), S.astype(float), method="kkt", check=False)
    assert max(rel_err(b2.gdf, b.gdf), rel_err(b2.reactions, b.reactions)) <= TOL


def test_chunks():
    for K in (0, 1, 2, 3, 255, 511, 512, 513, 1000, 2000, 4097):
        sizes = chunk_sizes(K)
        assert sum(sizes) == K
        assert all(s <= CHUNK and s & (s - 1) == 0 for s in sizes)
        assert len(sizes) <= K // CHUNK + int(np.log2(CHUNK))


def test_results_do_not_depend_on_the_chunking():
    """513 states (one chunk of 512 and one of 1), state by state and in one batch: identical bits."""
    m = machine("hexapod")
    rng = np.random.default_rng(3)
    X = stack_states([ref.random_state(m, rng) for _ in range(CHUNK + 1)])
    d = api.Distributor(m, "vm")
    tri = triple_mask(m, [0, 2, 4])
    for method in ("kkt", "paper"):
        whole = d.distribute_batch(X, tri, method=method, check=False)
        for kk in (0, 1, 511, 512):
            one = d.distribute_batch(X[kk], tri, method=method, check=False)
            assert np.array_equal(one.gdf[0], whole.gdf[kk]) and np.array_equal(one.cost[0], whole.cost[kk])
        part = d.distribute_batch(X[5:300], tri, method=method, check=False)
        assert np.array_equal(part.reactions, whole.reactions[5:300])


def test_input_forms():
    m = machine("hexapod")
    rng = np.random.default_rng(4)
    states = [ref.random_state(m, rng) for _ in range(7)]
    X = stack_states(states)
    d = api.Distributor(m, "vm")
    base = d.distribute_batch(X, TRIPOD, method="kkt", check=False)  # leg names
    for form in (states, tuple(states), np.asfortranarray(X), np.repeat(X, 2, axis=0)[::2], X.tolist()):
        b = d.distribute_batch(form, triple_mask(m, [0, 2, 4]), method="kkt", check=False)
        assert np.array_equal(b.gdf, base.gdf) and np.array_equal(b.cost, base.cost)
    one = d.distribute_batch(states[3], TRIPOD)
    assert one.gdf.shape == (1, 6, 3) and np.allclose(one.gdf[0], base.gdf[3], atol=1e-9, rtol=0)
    for method in ("auto", "kkt", "paper"):
        empty = d.distribute_batch(np.empty((0, X.shape[1])), TRIPOD, method=method)
        assert empty.gdf.shape == (0, 6, 3) and empty.cost.shape == (0,) and empty.stance.shape == (0, 6)
    with pytest.raises(GaitoptError, match="78 entries"):
        d.distribute_batch(X[:, :-1], TRIPOD)
    with pytest.raises(GaitoptError, match="method must be"):
        d.distribute_batch(X, TRIPOD, method="fast")


def test_threads_share_a_distributor():
    m = machine("hexapod")
    rng = np.random.default_rng(5)
    Xs = [stack_states([ref.random_state(m, rng) for _ in range(150)]) for _ in range(4)]
    d = api.Distributor(m, "vm")
    serial = [d.distribute_batch(X, TRIPOD, method=me, check=False).gdf for X in Xs for me in ("kkt", "paper")]
    out = {}

    def work(i):
        for r in range(3):
            out[i, r] = [d.distribute_batch(X, TRIPOD, method=me, check=False).gdf for X in Xs
                         for me in ("kkt", "paper")]

    threads = [threading.Thread(target=work, args=(i,)) for i in range(3)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(out) == 9
    for got in out.values():
        assert all(np.array_equal(a, b) for a, b in zip(got, serial))


@compiled
@pytest.mark.slow
def test_compiled_c_hexapod(tmp_path, monkeypatch):
    """The "c" backend on the hexapod: a tripod near one pose (few bases to compile), more than one chunk."""
    monkeypatch.setenv("GAITOPT_CACHE", str(tmp_path))
    m = machine("hexapod")
    rng = np.random.default_rng(6)
    s0 = ref.random_state(m, rng)

    def near(r):
        s = ref.random_state(m, r, scale=0.3, q0=s0.q)
        return State(s0.base_position + s.base_position, s0.base_rotation, s.base_velocity, s.base_angular_velocity,
                     s.base_acceleration, s.base_angular_acceleration, s.q, s.dq, s.ddq)

    tri = triple_mask(m, [0, 2, 4])
    states = [near(rng) for _ in range(CHUNK + 8)]
    assert all(spread(p[tri]) > 0.05 for p in feet(m, states))
    d = api.Distributor(m, "c")
    S = np.tile(tri, (len(states), 1))
    S[::3] = True  # six legs in every third state
    for method, stance in (("paper", tri), ("kkt", tri), ("kkt", S)):
        for check in (True, False):
            b = d.distribute_batch(states, stance, method=method, check=check)
            sub = slice(0, None, 9)  # the per-state VM reference on every ninth state
            Sk = np.tile(stance, (len(states), 1)) if stance.ndim == 1 else stance
            assert_per_state(m, type(b)(b.gdf[sub], b.reactions[sub], b.cost[sub], b.method, b.stance[sub],
                                        b.leg_names, b.joint_names), states[sub], Sk[sub], method)
    assert any(p.suffix == ".so" for p in tmp_path.iterdir())


# -- errors ------------------------------------------------------------------------------------------------------
def _singular_state(m, leg, straight=False):
    """``leg``'s knee fully stretched (tibia 0): e_j2 and e_j3 are parallel."""
    q = ref.nominal_q(m)
    q[m.leg_index(leg)] = (0.0, 0.0, 0.0) if straight else (0.2, -0.4, 0.0)
    if straight:
        return State.at_rest(q)
    return State.at_rest(q, (0.05, -0.02, 0.3), ref.rpy_matrix((0.1, -0.05, 0.3)))


def _good_states(m, n):
    return [State.at_rest(ref.nominal_q(m), (0.01 * i, 0, 0.3)) for i in range(n)]


def _scalar_error(m, state, stance, method):
    with pytest.raises(GaitoptError) as info:
        api.distribute(m, state, stance, method=method)
    return info.value


def test_stance_errors_name_the_state():
    m = machine("hexapod")
    states = _good_states(m, 4)
    S = np.tile(triple_mask(m, [0, 2, 4]), (4, 1))
    S[2] = triple_mask(m, [1, 5])  # two legs standing at rest: the body tips about the line RM-LH
    with pytest.raises(MotionConditionError, match="moment about the line through the feet") as info:
        api.distribute_batch(m, states, S)
    assert info.value.instant == "state 2" and "RM, LH" in str(info.value) and "RF" not in str(info.value)
    S[2] = triple_mask(m, [0, 1, 2, 3])
    with pytest.raises(StanceError, match="exactly three") as info:
        api.distribute_batch(m, states, S, method="paper")
    assert info.value.instant == "state 2"
    with pytest.raises(StanceError, match=r"\(K, N\) = \(4, 6\)"):
        api.distribute_batch(m, states, np.ones((5, 6), bool))
    with pytest.raises(MotionConditionError, match="at state 0: legs RF, LM"):
        api.distribute_batch(m, states, ["RF", "LM"])


@pytest.mark.parametrize("method,stance,leg", [
    ("kkt", TRIPOD, "RH"), ("kkt", TRIPOD + ["LF"], "LM"), ("paper", TRIPOD, "RF"),  # RF: the paper's leg 1
    ("paper", TRIPOD, "RH"), ("auto", ["RF", "LM", "LH"], "LM")])  # RH, LM: leg 2 (NaN basis quality)
def test_singular_leg_names_leg_and_state(method, stance, leg):
    m = machine("hexapod")
    bad = _singular_state(m, leg, straight=(leg == "LM" and method == "auto"))
    states = _good_states(m, 5)
    states[3] = bad
    for d in (api.Distributor(m, "vm"), ):
        with pytest.raises(SingularLegError) as info:
            d.distribute_batch(states, stance, method=method)
        e = info.value
        assert e.leg == leg and e.instant == "state 3" and "state 3" in str(e) and f"leg '{leg}'" in str(e)
        scalar = _scalar_error(m, bad, stance, method)
        assert type(scalar) is SingularLegError and scalar.reason == e.reason and scalar.leg == leg
        d.distribute_batch(states, stance, method=method, check=False)  # no checks, no error
        api.distribute_batch(m, states, stance, method=method, check=False)


def test_first_offending_state_and_leg():
    m = machine("hexapod")
    states = _good_states(m, 6)
    states[4] = _singular_state(m, "RH")
    q = ref.nominal_q(m)
    q[[m.leg_index("RF"), m.leg_index("LM")]] = (0.2, -0.4, 0.0)  # two singular legs: the first is named
    states[2] = State.at_rest(q, (0.0, 0.0, 0.3))
    for method in ("kkt", "paper"):
        with pytest.raises(SingularLegError) as info:
            api.distribute_batch(m, states, TRIPOD, method=method)
        assert info.value.leg == "RF" and info.value.instant == "state 2"


def _collinear_state(rng):
    m = machines.cartesian_hexapod()
    q = ref.nominal_q(m) + rng.uniform(-0.04, 0.04, (6, 3))
    side = [m.leg_index(n) for n in ("RF", "RM", "RH")]
    q[side, 0], q[side, 2] = 0.12, 0.2  # same lateral and vertical q: feet on one line
    return m, State.at_rest(q, (0.1, 0.2, 0.3), ref.rpy_matrix((0.2, 0.1, -0.4)))


@pytest.mark.parametrize("method", ["kkt", "paper"])
def test_collinear_feet_name_the_state(method):
    rng = np.random.default_rng(7)
    m, bad = _collinear_state(rng)
    side = ["RF", "RM", "RH"]
    states = [State.at_rest(ref.nominal_q(m) + rng.uniform(-0.04, 0.04, (6, 3))) for _ in range(5)]
    states[2] = bad
    with pytest.raises(NoSupportBasisError) as info:
        api.distribute_batch(m, states, side, method=method)
    e = info.value
    assert e.instant == "state 2" and all(n in str(e) for n in side)
    scalar = _scalar_error(m, bad, side, method)
    assert type(scalar) is NoSupportBasisError and scalar.reason == e.reason
    # a different stance per state (the masked form of the check), the collinear set only in state 2
    S = np.tile(triple_mask(m, [0, 2, 4]), (5, 1))
    S[2] = triple_mask(m, [0, 1, 2])
    with pytest.raises(NoSupportBasisError, match="collinear") as info:
        api.distribute_batch(m, states, S, method=method)
    assert info.value.instant == "state 2"
    S[2] = triple_mask(m, [0, 1, 5])  # one foot off the line: fine
    api.distribute_batch(m, states, S, method=method)
    api.distribute_batch(m, states, side, method=method, check=False)


def test_paper_rejects_a_poor_basis():
    """A best basis of quality below BASIS_TOL: NoSupportBasisError for that state, as in distribute."""
    m = machine("hexapod")
    d = api.Distributor(m, "vm")
    triple = (0, 2, 4)
    x = ca.SX.sym("x", 24 + 9 * m.n_legs)
    q = d.basis_quality(triple)(x)
    d._funcs[("quality", triple)] = ca.Function("basis_quality", [x], [ca.if_else(x[0] > 5, 1e-9 * q, q)],
                                                ["x"], ["quality"])  # poor when the body is at x > 5 m
    states = _good_states(m, 5)
    good = d.distribute_batch(states, TRIPOD, method="paper")
    far = State.at_rest(ref.nominal_q(m), (10.0, 0.0, 0.3))
    states[1] = far
    with pytest.raises(NoSupportBasisError, match="no three-support basis for legs RF, RH, LM") as info:
        d.distribute_batch(states, TRIPOD, method="paper")
    assert info.value.instant == "state 1"
    with pytest.raises(NoSupportBasisError) as scalar:
        d.distribute(far, TRIPOD, method="paper")
    assert scalar.value.reason == info.value.reason
    b = d.distribute_batch(states, TRIPOD, method="paper", check=False)  # evaluated with the best, poor, basis
    assert np.allclose(b.gdf[[0, 2, 3, 4]], good.gdf[[0, 2, 3, 4]], rtol=0, atol=1e-9)


def test_vectorised_checks_match_the_scalar_check():
    """``singular_legs`` and ``collinear_feet`` flag exactly the states ``Distributor._check`` raises for,
    on random states with singular, non-finite, collinear and nearly collinear cases mixed in."""
    m = machine("hexapod")
    d = api.Distributor(m, "vm")
    rng = np.random.default_rng(8)
    K = 300
    X = stack_states([ref.random_state(m, rng) for _ in range(K)])
    b = d.distribute_batch(X, np.ones(6, bool), method="kkt", check=False)
    out = d.kkt().map(K)(X.T, np.ones((6, K)), np.tile(m.default_weights().T, (1, K)), 0, 0)
    foot0 = np.asarray(out[4]).reshape(3, K, 6).transpose(1, 2, 0)
    dn0 = np.asarray(out[3]).reshape(K, 6)
    assert np.array_equal(b.reactions, np.asarray(out[1]).reshape(3, K, 6).transpose(1, 2, 0))
    for trial in range(8):
        S = rng.random((K, 6)) < rng.uniform(0.4, 0.9)
        S[S.sum(axis=1) < 3, :3] = True
        f, dn = foot0.copy(), dn0.copy()
        line = rng.normal(size=3)
        on = rng.random(K) < 0.3
        f[on] = f[on, :1] + rng.normal(size=(on.sum(), 6, 1)) * line * rng.choice([1e-3, 1.0, 1e3])
        near = rng.random(K) < 0.2
        f[near] += rng.normal(size=(near.sum(), 6, 3)) * 10.0 ** rng.uniform(-9, -3, (near.sum(), 1, 1))
        dn[rng.random(K) < 0.05, 2] = 1e-9
        dn[rng.random(K) < 0.05, 4] = np.nan
        dn[rng.random(K) < 0.02, 1] = np.inf
        for common in (False, True):
            if common:
                S = np.tile(S[0], (K, 1))
            singular, collinear = singular_legs(S, dn), collinear_feet(S, f, common)
            for kk in range(K):
                try:
                    d._check(S[kk], dn[kk], f[kk].T)
                    raised = None
                except SingularLegError as e:
                    raised = e.leg
                except NoSupportBasisError:
                    raised = "collinear"
                mine = (m.leg_names[int(np.argmax(singular[kk]))] if singular[kk].any() else
                        "collinear" if collinear[kk] else None)
                assert mine == raised, (trial, common, kk, mine, raised)
