"""``solver.hessian``: the Gauss-Newton Hessian reaches the exact Hessian's optimum; the other values map
to IPOPT as documented; a wrong value is refused with the key named."""
from __future__ import annotations

from pathlib import Path

import casadi as ca
import numpy as np
import pytest

from gaitopt.errors import ProblemFileError
from gaitopt.optimize.hessian import HESSIANS, gauss_newton_hessian
from gaitopt.optimize.problem import load_problem
from gaitopt.optimize.solver import Solver
from gaitopt.optimize.transcription import build

TRIPOD = Path(__file__).resolve().parents[1] / "problems" / "hexapod_tripod.toml"
TOL = ["solver.tol=1e-9"]  # both converged tightly (at 1e-6 the body rates agree to ~1e-4 only)


@pytest.fixture(scope="module")
def solves():
    out = {}
    for h in ("exact", "gauss-newton"):
        solver = Solver(load_problem(TRIPOD, TOL + [f"solver.hessian={h}"]))
        out[h] = (solver, solver.solve())
    return out


def test_gauss_newton_reaches_the_exact_optimum(solves):
    (se, e), (sg, g) = solves["exact"], solves["gauss-newton"]
    assert e.success and g.success, (e.status, g.status)
    assert g.integral == pytest.approx(e.integral, rel=1e-6)
    Xe, Xg = se.tr.unpack(e.x)["X"], sg.tr.unpack(g.x)["X"]
    assert np.max(np.abs(Xe - Xg)) < 1e-5
    assert sg.nlpsol.stats()["n_call_nlp_hess_l"] > 0  # IPOPT used the Hessian it was given


def test_residual_squares_are_the_scaled_criterion(solves):
    """J / J_ref = sumsqr(residual) exactly, at a point away from the optimum too; the constraint rows by kind."""
    solver, sol = solves["gauss-newton"]
    tr = solver.tr
    p = tr.p.copy()
    p[-1] = 0.7
    r = ca.Function("r", [tr.nlp["x"], tr.nlp["p"]], [tr.gn["residual"]])
    rows = np.concatenate(list(tr.gn["rows"].values()))  # every constraint row has exactly one kind
    assert np.array_equal(np.sort(rows), np.arange(tr.nlp["g"].shape[0]))
    assert len(tr.gn["rows"]["kinematics"]) == 18 * (tr.grid.n_intervals + tr.grid.n_extra)
    assert all("foot position" in tr.labels[i][0] for i in tr.gn["rows"]["kinematics"])
    assert all(tr.labels[i][0].startswith("body ") for i in tr.gn["rows"]["attitude"])
    for x in (sol.x, tr.x0):
        J = tr.evaluate(x)["integral"]
        assert float(ca.sumsqr(r(x, p))) == pytest.approx(J / 0.7, rel=1e-12)


def test_gauss_newton_hessian_is_psd_without_constraint_curvature():
    p = load_problem(TRIPOD, ["solver.nodes_per_phase=1", "solver.sub_instants=0"])
    tr = build(p.machine, p.settings, p.grid)
    H = gauss_newton_hessian(tr, curvature=())
    ng = tr.nlp["g"].shape[0]
    M = np.asarray(ca.DM(H(tr.x0 + 0.01, tr.p, 1.0, np.ones(ng))))
    M = M + np.triu(M, 1).T
    assert np.min(np.linalg.eigvalsh(M)) > -1e-9 * np.max(np.abs(M))


def test_limited_memory_and_wrong_values():
    assert HESSIANS == ("exact", "gauss-newton", "limited-memory")
    assert load_problem(TRIPOD).solver_options["hessian"] == "exact"
    with pytest.raises(ProblemFileError, match="solver.hessian"):
        load_problem(TRIPOD, ["solver.hessian=newton"])
    with pytest.raises(ProblemFileError, match="solver.hessian.*analytic"):
        load_problem(TRIPOD, ["solver.hessian=gauss-newton", "solver.formulation=full"])
    p = load_problem(TRIPOD, ["solver.hessian=limited-memory", "solver.nodes_per_phase=1", "solver.max_iter=3",
                              "solver.sub_instants=0"])
    solver = Solver(p)
    solver.solve()
    assert solver.nlpsol.stats().get("n_call_nlp_hess_l", 0) == 0  # IPOPT's own approximation, no Hessian evaluated
