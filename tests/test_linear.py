"""Piecewise-linear body accelerations (``solver.body_acceleration = "linear"``) and the cosine node spacing:
the interval integration against an independent propagation, a linear plan's sampling against finite
differences, its files, and the keys' errors."""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pinocchio as pin
import pytest


from gaitopt.conventions import rpy_to_matrix
from gaitopt.errors import GaitError, ProblemFileError
from gaitopt.gait.phases import pattern
from gaitopt.gait.schedule import ContactSchedule
from gaitopt.mechanics.interval import (integrator_function, linear_control_at,
                                         linear_integrator_function)
from gaitopt.optimize.problem import load_problem
from gaitopt.optimize.solver import solve
from gaitopt.results.result import load_result

ROOT = Path(__file__).resolve().parents[1]
TRIPOD = ROOT / "problems" / "hexapod_tripod.toml"
LINEAR = ["solver.nodes_per_phase=2", "solver.body_acceleration=linear"]

RNG = np.random.default_rng(7)
X0 = np.concatenate([[0.1, -0.2, 0.3], [0.1, -0.15, 0.4], [0.3, 0.1, -0.2], [0.5, -0.4, 0.8]])
U = np.concatenate([[1.0, -2.0, 0.5], [2.0, -1.0, 3.0], [-1.5, 0.5, 2.0], [-3.0, 2.5, 1.0]])


def propagate(X, U, h, s, steps=4000):
    """Independent reference: a(t) = W0 + (W1 - W0) t / h integrated in closed form by numpy polynomials for
    p and V, the attitude by midpoint exponential steps dR/dt = [omega(t)]x R (Pinocchio's exp3)."""
    a0, e0, a1, e1 = U[0:3], U[3:6], U[6:9], U[9:12]
    ja, je = (a1 - a0) / h, (e1 - e0) / h
    p, v, w = X[0:3], X[6:9], X[9:12]
    P = np.polynomial.Polynomial
    pos = np.array([P([p[i], v[i], a0[i] / 2, ja[i] / 6])(s) for i in range(3)])
    vel = np.array([P([v[i], a0[i], ja[i] / 2]).deriv(0)(s) for i in range(3)])
    om = lambda t: w + e0 * t + je * t * t / 2
    R = rpy_to_matrix(X[3:6])
    dt = s / steps
    for i in range(steps):
        R = pin.exp3(om((i + 0.5) * dt) * dt) @ R
    return pos, R, vel, om(s)


@pytest.mark.parametrize("s_frac", [0.37, 1.0])
def test_linear_integration_against_an_independent_propagation(s_frac):
    h = 0.04
    s = s_frac * h
    out = np.asarray(linear_integrator_function()(X0, U, h, s)).reshape(-1)
    pos, R, vel, om = propagate(X0, U, h, s)
    assert np.abs(out[0:3] - pos).max() < 1e-14
    assert np.abs(out[6:9] - vel).max() < 1e-14
    assert np.abs(out[9:12] - om).max() < 1e-14
    # RK4 (two steps) on the roll-pitch-yaw rates: its truncation error, not a convention error (~1e-1)
    assert np.abs(rpy_to_matrix(out[3:6]) - R).max() < 1e-7


def test_linear_integration_with_equal_ends_is_the_constant_one():
    Uc = np.concatenate([U[0:6], U[0:6]])
    a = np.asarray(linear_integrator_function()(X0, Uc, 0.05, 0.05)).reshape(-1)
    b = np.asarray(integrator_function()(X0, U[0:6], 0.05)).reshape(-1)
    assert np.abs(a - b).max() < 1e-15


def test_linear_integration_derivatives_by_finite_differences():
    """d X(s) / d U of the CasADi function (used by IPOPT) against central differences."""
    f = linear_integrator_function()
    Us = ca.SX.sym("U", 12)
    jac = ca.Function("j", [Us], [ca.jacobian(f(X0, Us, 0.04, 0.03), Us)])
    J = np.asarray(jac(U))
    eps = 1e-6
    fd = np.empty_like(J)
    for i in range(12):
        d = np.zeros(12)
        d[i] = eps
        fd[:, i] = (np.asarray(f(X0, U + d, 0.04, 0.03)) - np.asarray(f(X0, U - d, 0.04, 0.03))).reshape(-1) / (2 * eps)
    assert np.abs(J - fd).max() < 1e-8 * max(1.0, np.abs(J).max())
    # the position's dependence on the end values is exactly s^3 / (6 h)
    assert J[0, 6] == pytest.approx(0.03 ** 3 / (6 * 0.04), rel=1e-12)


def test_linear_control_at():
    assert np.allclose(linear_control_at(U, 0.04, 0.0), U[0:6])
    assert np.allclose(linear_control_at(U, 0.04, 0.04), U[6:12])
    assert np.allclose(linear_control_at(U, 0.04, 0.01), 0.75 * U[0:6] + 0.25 * U[6:12])
    cols = linear_control_at(ca.DM(np.stack([U, 2 * U], axis=1)), ca.DM([[0.04, 0.04]]), ca.DM([[0.01, 0.03]]))
    assert np.allclose(np.asarray(cols)[:, 1], 2 * (0.25 * U[0:6] + 0.75 * U[6:12]))


@pytest.fixture(scope="module")
def linear_tripod():
    problem = load_problem(TRIPOD, LINEAR)
    sol = solve(problem)
    assert sol.success, sol.report()
    return problem, sol


def test_linear_plan_has_jerks_and_continuous_accelerations(linear_tripod):
    problem, sol = linear_tripod
    r = sol.result
    assert r.base_jerk is not None and r.base_angular_jerk is not None
    assert np.abs(r.base_jerk).max() > 1e-3  # the accelerations do vary on the intervals
    h = np.diff(r.time)
    K = r.n_nodes - 1
    for k in range(K - 1):
        if np.array_equal(r.stance[k], r.stance[k + 1]):
            assert np.allclose(r.base_acceleration[k] + r.base_jerk[k] * h[k], r.base_acceleration[k + 1],
                               atol=1e-7)


def test_linear_plan_sampled_between_nodes_by_finite_differences(linear_tripod):
    """dp/dt = v, dv/dt = a, da/dt = jerk, d(omega)/dt = eps inside an interval, and the sample at the end of
    an interval (its left limit, from the dense rows) is the next node's body state."""
    _, sol = linear_tripod
    r = sol.result
    k = 1
    h = r.time[k + 1] - r.time[k]
    dt = 1e-6
    t = r.time[k] + np.array([0.6 * h - dt, 0.6 * h, 0.6 * h + dt])
    s = r.sample(t)
    fd = lambda name: (getattr(s, name)[2] - getattr(s, name)[0]) / (2 * dt)
    assert np.allclose(fd("base_position"), s.base_velocity[1], atol=1e-7)
    assert np.allclose(fd("base_velocity"), s.base_acceleration[1], atol=1e-6)
    assert np.allclose(fd("base_acceleration"), r.base_jerk[k], atol=1e-5)
    assert np.allclose(fd("base_angular_velocity"), s.base_angular_acceleration[1], atol=1e-6)
    assert np.allclose(s.base_acceleration[1], r.base_acceleration[k] + 0.6 * h * r.base_jerk[k], atol=1e-12)
    d = r.dense(1)
    ks, ss = d.grid_index
    i = next(i for i in range(len(ks) - 1) if ss[i] > 0)  # the left limit of node 1 (every node has one)
    j = ks[i] + 1
    for name in ("base_position", "base_velocity", "base_angular_velocity"):
        assert np.abs(getattr(d, name)[i] - getattr(r, name)[j]).max() < 1e-9, name


def test_linear_result_round_trip(linear_tripod, tmp_path):
    _, sol = linear_tripod
    r = sol.result
    r.save(tmp_path / "res", plots=False)
    header = (tmp_path / "res" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert "base_jx" in header and "base_jalphaz" in header
    back = load_result(tmp_path / "res")
    assert np.allclose(back.base_jerk, r.base_jerk, rtol=1e-12, atol=0)
    assert np.allclose(back.base_angular_jerk, r.base_angular_jerk, rtol=1e-12, atol=0)
    t = 0.5 * (r.time[2] + r.time[3])
    assert np.allclose(back.sample([t]).base_position, r.sample([t]).base_position, atol=1e-12)


def test_constant_result_has_no_jerk_columns(tmp_path):
    problem = load_problem(TRIPOD, ["solver.nodes_per_phase=2"])
    from gaitopt.optimize.solver import analyze

    r = analyze(problem).result
    assert r.base_jerk is None
    r.save(tmp_path / "res", plots=False)
    header = (tmp_path / "res" / "trajectory.csv").read_text().splitlines()[0].split(",")
    assert not [c for c in header if c.startswith("base_j")]
    assert load_result(tmp_path / "res").base_jerk is None


def test_cosine_node_spacing():
    sched = ContactSchedule.from_table(pattern("tripod", ["RF", "RM", "RH", "LF", "LM", "LH"]), 1.0)
    g = sched.node_times(4, spacing="cosine")
    first = g.times[:5]  # phase [0, 0.5)
    expected = 0.5 * (1 - np.cos(np.pi * np.arange(5) / 4)) / 2
    assert np.allclose(first, expected, atol=1e-15)
    assert g.times[-1] == 1.0 and np.all(np.diff(g.times) > 0)
    uniform = sched.node_times(4)
    assert np.allclose(uniform.times[:5], np.linspace(0, 0.5, 5))
    with pytest.raises(GaitError) as e:
        sched.node_times(4, spacing="chebyshev")
    assert e.value.key == "solver.node_spacing"


@pytest.mark.parametrize("key,value", [("solver.body_acceleration", "quadratic"),
                                       ("solver.node_spacing", "random")])
def test_bad_keys_name_themselves(key, value):
    with pytest.raises(ProblemFileError) as e:
        load_problem(TRIPOD, [f"{key}={value}"])
    assert e.value.key == key and "hexapod_tripod.toml" in str(e.value)
