"""``solver.hessian``: the Gauss-Newton Hessian reaches the exact Hessian's optimum; the assembled derivatives
agree with finite differences; the other values map to IPOPT as documented; a wrong value is refused."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitopt.errors import ProblemFileError
from gaitopt.optimize.assemble import assemble
from gaitopt.optimize.blocks.point import PointSpec
from gaitopt.optimize.evaluator import HESSIANS, Evaluator
from gaitopt.optimize.problem import load_problem
from gaitopt.optimize.solver import Solver
from gaitopt.optimize.units import Mapped, unit_for

PROBLEMS = Path(__file__).resolve().parents[1] / "problems"
TRIPOD = PROBLEMS / "hexapod_tripod.toml"
TOL = ["solver.tol=1e-9"]  # both converged tightly (at 1e-6 the body rates agree to ~1e-4 only)
SMALL = ["solver.nodes_per_phase=1", "solver.sub_instants=1"]


@pytest.fixture(scope="module")
def solves():
    out = {}
    for h in ("exact", "gauss-newton"):
        solver = Solver(load_problem(TRIPOD, TOL + [f"solver.hessian={h}"]))
        out[h] = (solver, solver.solve())
    return out


@pytest.mark.slow
def test_gauss_newton_reaches_the_exact_optimum(solves):
    (se, e), (sg, g) = solves["exact"], solves["gauss-newton"]
    assert e.success and g.success, (e.status, g.status)
    assert g.integral == pytest.approx(e.integral, rel=1e-8)
    Xe, Xg = se.nlp.unpack(e.x)["X"], sg.nlp.unpack(g.x)["X"]
    assert np.max(np.abs(Xe - Xg)) < 1e-5
    assert sg.nlpsol.stats()["n_call_nlp_hess_l"] > 0  # IPOPT used the Hessian it was given


def _nlp(file=TRIPOD, extra=()):
    p = load_problem(file, SMALL + list(extra))
    return assemble(p.machine, p.settings, p.grid)


def _point(nlp, x, rng):
    """A point near ``x``: every variable moved a little (the joints within their limits)."""
    y = x + rng.normal(0.0, 1e-3, x.shape)
    return np.clip(y, nlp.lbx + 1e-6, nlp.ubx - 1e-6)


@pytest.mark.parametrize("file, extra", [("hexapod_tripod.toml", []), ("quadruped_trot.toml", []),
                                         pytest.param("hexapod_ripple.toml", [], marks=pytest.mark.slow),
                                         ("hexapod_tripod.toml", ["cost.force_rate=0.1", "solver.nodes_per_phase=2"]),
                                         pytest.param("hexapod_free.toml", [], marks=pytest.mark.slow)])
def test_assembled_derivatives_agree_with_finite_differences(file, extra):
    """The gradient, the constraint Jacobian and the exact Hessian of the Lagrangian that IPOPT is handed,
    assembled from the units' own, against central differences of the assembled values and gradients."""
    nlp = _nlp(PROBLEMS / file, extra)
    ev = Evaluator(nlp, "exact")
    rng = np.random.default_rng(3)
    x = _point(nlp, nlp.nominal(), rng)
    p = nlp.parameters(0.9)
    f, g, grad, jac, _ = ev.derivatives(x, p)
    J = np.zeros((nlp.n_g, nlp.n_x))
    sp = ev.jac_sparsity
    J[np.asarray(sp.row()), np.asarray(sp.get_col())] = jac
    lam = rng.normal(0.0, 1.0, nlp.n_g)
    sigma = 0.7
    Hu = np.zeros((nlp.n_x, nlp.n_x))
    hs = ev.hess_sparsity
    Hu[np.asarray(hs.row()), np.asarray(hs.get_col())] = ev.hessian_values(x, p, sigma, lam)
    H = Hu + np.triu(Hu, 1).T
    assert np.all(np.asarray(hs.row()) <= np.asarray(hs.get_col()))  # the upper triangle IPOPT expects
    eps = 1e-6
    worst = {"grad": 0.0, "jac": 0.0, "hess": 0.0}
    cols = rng.choice(nlp.n_x, size=min(60, nlp.n_x), replace=False)
    for c in cols:
        e = np.zeros(nlp.n_x)
        e[c] = eps
        fp, gp = ev._values(x + e, p)
        fm, gm = ev._values(x - e, p)
        worst["grad"] = max(worst["grad"], abs((fp - fm) / (2 * eps) - grad[c]) / max(1.0, abs(grad[c])))
        dg = (gp - gm) / (2 * eps)
        worst["jac"] = max(worst["jac"], np.max(np.abs(dg - J[:, c])) / max(1.0, np.max(np.abs(J[:, c]))))
        lp = ev._derivatives(x + e, p)
        lm = ev._derivatives(x - e, p)
        dL = (sigma * (lp[2] - lm[2]) + _jt(ev, lp[3], lam) - _jt(ev, lm[3], lam)) / (2 * eps)
        worst["hess"] = max(worst["hess"], np.max(np.abs(dL - H[:, c])) / max(1.0, np.max(np.abs(H[:, c]))))
    assert worst["grad"] < 1e-6 and worst["jac"] < 1e-6 and worst["hess"] < 1e-5, worst


def _jt(ev, jac, lam):
    """J' lam from the Jacobian's nonzeros."""
    sp = ev.jac_sparsity
    out = np.zeros(ev.nx)
    np.add.at(out, np.asarray(sp.get_col()), jac * lam[np.asarray(sp.row())])
    return out


def test_residual_squares_are_the_scaled_criterion():
    """Each point's objective is the sum of squares of its Gauss-Newton residual, ``w k Q^2`` over the stance
    GDF, at J_ref = 0.7 and away from the nominal; the kinds whose curvature Gauss-Newton keeps."""
    nlp = _nlp()
    rng = np.random.default_rng(5)
    x = _point(nlp, nlp.nominal(), rng)
    p = nlp.parameters(0.7)
    total = 0.0
    for b, ps in zip(nlp.blocks, nlp.p_slices()):
        if not isinstance(b.spec, PointSpec):
            continue
        der = Mapped(unit_for(b.spec).function("der"), b.m)
        der.ins[0][:], der.ins[1][:] = x[b.vars], p[ps].reshape(b.m, -1)
        F = der()[0][:, 0]
        sym = unit_for(b.spec).symbolic()
        import casadi as ca

        r = ca.Function("r", [sym.w, sym.p], [sym.r]).map(b.m)(x[b.vars].T, p[ps].reshape(b.m, -1).T)
        assert np.allclose(np.sum(np.asarray(r) ** 2, axis=0), F, rtol=1e-12, atol=0)
        kinds = set(b.spec.rows()["kind"][sym.curvature])
        assert kinds <= {"foot position", "motion condition", "height", "tilt"} and "foot position" in kinds
        total += F.sum()
    assert total == pytest.approx(nlp.integral(x) / 0.7, rel=1e-12)


@pytest.mark.parametrize("file", [TRIPOD, PROBLEMS / "quadruped_trot.toml", PROBLEMS / "quadruped_slope.toml"])
def test_no_inequality_row_rests_on_a_bound_with_a_vanishing_gradient(file):
    """At the nominal program (a level body) no inequality row lies on a finite bound of its own where its
    gradient vanishes: such a bound holds everywhere near there (cos(tilt) <= 1 once did, at every level
    instant), so it only degrades IPOPT's steps. Its multiplier gave the Gauss-Newton Hessian the wrong inertia
    (the tripod: 31 factorisations redone with a regularisation in 52 iterations) and its barrier held the
    plan off the level attitude (the tripod's optimum 0.25 % above the one without the bound)."""
    nlp = _nlp(file)
    x, p = nlp.nominal(), nlp.parameters(1.0)
    ev = Evaluator(nlp, "exact")
    _, g, _, J, _ = ev.derivatives(x, p)
    sp = ev.jac_sparsity
    norm = np.sqrt(np.bincount(np.asarray(sp.row()), weights=np.asarray(J) ** 2, minlength=nlp.n_g))
    inequality = nlp.lbg < nlp.ubg
    on_bound = ((np.isfinite(nlp.lbg) & (np.abs(g - nlp.lbg) <= 1e-9))
                | (np.isfinite(nlp.ubg) & (np.abs(g - nlp.ubg) <= 1e-9)))
    flat = inequality & on_bound & (norm <= 1e-12)
    assert not flat.any(), (int(flat.sum()), sorted({str(nlp.rows[i]) for i in np.flatnonzero(flat)[:5]}))


@pytest.mark.parametrize("file", [TRIPOD, PROBLEMS / "hexapod_free.toml"])
def test_gauss_newton_hessian_is_psd_without_constraint_curvature(file):
    """Positive semi-definite and finite, also where free phase durations scale the points' weights (a point of
    weight 0, constraints only, once gave 0/0 in its residual's Jacobian: IPOPT stopped at iteration 0)."""
    nlp = _nlp(file)
    ev = Evaluator(nlp, "gauss-newton")
    x = nlp.nominal() + 0.01
    p = nlp.parameters(1.0)
    ev.derivatives(x, p)
    Hu = np.zeros((nlp.n_x, nlp.n_x))
    hs = ev.hess_sparsity
    Hu[np.asarray(hs.row()), np.asarray(hs.get_col())] = ev.hessian_values(x, p, 1.0, np.zeros(nlp.n_g))
    M = Hu + np.triu(Hu, 1).T
    assert np.isfinite(M).all()
    assert np.min(np.linalg.eigvalsh(M)) > -1e-9 * np.max(np.abs(M))


def test_limited_memory_and_wrong_values():
    assert HESSIANS == ("auto", "exact", "gauss-newton", "limited-memory")
    with pytest.raises(ProblemFileError, match="solver.hessian"):
        load_problem(TRIPOD, ["solver.hessian=newton"])
    with pytest.raises(ProblemFileError, match="solver.hessian.*analytic"):
        load_problem(TRIPOD, ["solver.hessian=gauss-newton", "solver.formulation=full"])
    p = load_problem(TRIPOD, ["solver.hessian=limited-memory", "solver.nodes_per_phase=1", "solver.max_iter=3",
                              "solver.sub_instants=0"])
    solver = Solver(p)
    solver.solve()
    assert solver.nlpsol.stats().get("n_call_nlp_hess_l", 0) == 0  # IPOPT's own approximation, no Hessian evaluated


def test_force_rate_term_is_the_mean_square_of_the_reaction_rates():
    """cost.force_rate adds ``w / (M^2 g^2 T) sum |F_k+1 - F_k|^2 / h_k`` over consecutive nodes of one stance
    set (the reactions the nodes' distributions give), and nothing else."""
    over = ["solver.nodes_per_phase=3"]
    base, rate = _nlp(TRIPOD, over), _nlp(TRIPOD, over + ["cost.force_rate=0.5"])
    rng = np.random.default_rng(11)
    x0 = _point(base, base.nominal(), rng)
    n_extra = rate.n_x - base.n_x
    assert n_extra == 0 and rate.n_g == base.n_g  # a cost term: no variables, no rows
    p0, p1 = base.parameters(1.0), rate.parameters(1.0)
    f0, _ = Evaluator(base, "exact")._values(x0, p0)
    f1, _ = Evaluator(rate, "exact")._values(x0, p1)
    ev = base.evaluate(x0)
    F, st, K = ev["reactions"], base.grid.stance, base.grid.n_intervals
    h, T = np.diff(base.grid.times), float(base.grid.times[-1])
    Mg = base.machine.total_mass * 9.81
    want = 0.0
    for k in range(K):
        j = (k + 1) % K
        if np.array_equal(st[k], st[j]):
            d = (F[j] - F[k])[st[k]]
            want += 0.5 * np.sum(d * d) / (Mg * Mg * h[k] * T)
    assert want > 0
    assert f1 - f0 == pytest.approx(want, rel=1e-9)


@pytest.mark.slow
def test_criterion_over_all_legs():
    """cost.legs = "all": the objective counts the swing legs' k H^2 too; the plan's J* at every instant is then
    the Joule figure over all legs, and the plan's Joule figure is no worse than the stance criterion's plan's."""
    from gaitopt.optimize.solver import solve

    over = ["solver.hessian=gauss-newton", "solver.nodes_per_phase=3"]
    stance = solve(load_problem(TRIPOD, over))
    every = solve(load_problem(TRIPOD, over + ["cost.legs=all"]))
    assert stance.success and every.success
    hs, ha = stance.result.summary["headline"], every.result.summary["headline"]
    assert ha["integral_J"] == pytest.approx(ha["joule"], rel=1e-9)
    assert hs["integral_J"] < hs["joule"]  # the swing legs' share, outside the stance criterion
    assert every.integral > stance.integral
    # what the all-legs plan minimises, the optimiser's quadrature of every leg's k Q^2, is no larger than the
    # stance plan's (the same NLP layout: only the criterion differs)
    p = load_problem(TRIPOD, over + ["cost.legs=all"])
    nlp = assemble(p.machine, p.settings, p.grid)
    assert nlp.integral(every.x) == pytest.approx(every.integral, rel=1e-12)
    assert every.integral <= nlp.integral(stance.x) * (1 + 1e-7)


def test_auto_goes_on_with_the_exact_hessian_when_gauss_newton_gives_up():
    """``solver.hessian = "auto"``: a Gauss-Newton solve that runs out of iterations goes on from its iterate with
    the exact Hessian (the iterations add up); one that asked for Gauss-Newton by name stops there."""
    from gaitopt.optimize.solver import solve

    over = ["solver.nodes_per_phase=1", "solver.max_iter=6", "solver.refinements=0"]
    auto = solve(load_problem(TRIPOD, over))
    rec = auto.result.summary["solver"]
    assert rec["gauss_newton_iterations"] == 6 and rec["hessian"] == "exact"
    assert auto.iterations == 6 + rec["iterations"] and rec["iterations"] > 0
    named = solve(load_problem(TRIPOD, over + ["solver.hessian=gauss-newton"]))
    assert named.status == "Maximum_Iterations_Exceeded" and named.iterations == 6
    assert "gauss_newton_iterations" not in named.result.summary["solver"]
