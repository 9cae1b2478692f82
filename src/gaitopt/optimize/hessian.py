"""The Hessian of the Lagrangian IPOPT is given (key ``solver.hessian``).

- ``"exact"``: CasADi's exact Hessian of ``lam_f f + lam_g' g`` (the default);
- ``"gauss-newton"``: :func:`gauss_newton_hessian`, passed as ``nlpsol``'s ``hess_lag``;
- ``"limited-memory"``: IPOPT's own L-BFGS approximation (``hessian_approximation``).

The KKT conditions do not involve the Hessian, so with any of them a converged solve is a KKT point of
the same NLP; they differ in the cost of an iteration and in the number of iterations, and on a problem
with several local optima they may end in different ones (hexapod_wave: Gauss-Newton finds one 0.3 %
lower than the exact Hessian's, and each, started at the other's, stays there).

The objective is ``f = J / J_ref + reg`` with ``J`` the quadrature of J* = sum of ``k Q^2`` over the
stance GDF Q, so ``J / J_ref = sumsqr(r)`` with the residual ``r = sqrt(w k / J_ref) Q`` (w the
quadrature weights). Its Gauss-Newton Hessian ``2 Jr' Jr`` (``Jr = dr/dx``) leaves out the curvature
of Q itself, the costly part of the exact Hessian (second derivatives of the dynamics and of the
force distribution); the regulariser and the body-motion terms are quadratic and enter exactly.
The constraints' curvature enters exactly for the kinds in ``curvature`` only.

It serves the formulation "analytic" only: in "free" and "full" the criterion is (nearly) quadratic in the GDF
variables and the nonlinearity sits in the body equations and the force bounds, so without their curvature
IPOPT stalled (the tripod at 2 nodes per phase: 500 iterations against 39 and 63), and with it the Hessian is
no cheaper than the exact one.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .keys import KEYS

#: Allowed values of ``solver.hessian``.
HESSIANS = KEYS["solver.hessian"].choices

#: The constraints whose exact curvature the Gauss-Newton Hessian keeps (see ``Transcription.gn``): the foot
#: positions (forward kinematics) and the body's height and tilt, cheap next to the force and effort constraints
#: (which depend on the dynamics). Without them IPOPT ran into its iteration limit on four of the five shipped
#: problems; adding the shooting continuity's (RK4 of the attitude) made no problem faster and two worse.
CURVATURE = ("kinematics", "attitude")


def gauss_newton_hessian(tr, curvature=None) -> ca.Function:
    """``(x, p, lam_f, lam_g) -> triu(H)``: the Gauss-Newton Hessian of the Lagrangian of ``tr.nlp``.

    ``H = lam_f (2 Jr' Jr + d2 reg / dx2) + sum over the constraint kinds in curvature of lam_g_i d2 g_i / dx2``,
    in scalar operations (SX), in the form ``casadi.nlpsol``'s ``hess_lag`` option takes. ``curvature``:
    default :data:`CURVATURE`.
    """
    curvature = CURVATURE if curvature is None else curvature
    nlp = tr.nlp
    nx, n_p, ng = nlp["x"].shape[0], nlp["p"].shape[0], nlp["g"].shape[0]
    sel = np.sort(np.concatenate([tr.gn["rows"][k] for k in curvature] + [np.zeros(0, int)])).astype(int)
    g_sel = nlp["g"][[int(i) for i in sel]] if sel.size else ca.DM.zeros(0, 1)
    parts = ca.Function("gn_parts", [nlp["x"], nlp["p"]], [tr.gn["residual"], tr.gn["regularizer"], g_sel])
    if not parts.is_a("SXFunction"):
        parts = parts.expand()
    x, p = ca.SX.sym("x", nx), ca.SX.sym("p", n_p)
    lam_f, lam_g = ca.SX.sym("lam_f"), ca.SX.sym("lam_g", ng)
    r, reg, gs = parts(x, p)
    # reverse mode: a point's residual has fewer entries (3 per stance leg) than it has variables
    Jr = ca.jacobian(r, x, {"helper_options": {"ad_weight": 1, "ad_weight_sp": 1}})
    H = lam_f * (2 * ca.mtimes(Jr.T, Jr) + ca.hessian(reg, x)[0])
    if sel.size:
        H = H + ca.hessian(ca.dot(lam_g[[int(i) for i in sel]], gs), x)[0]
    return ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [ca.triu(H)], ["x", "p", "lam_f", "lam_g"],
                       ["triu_hess_gamma_x_x"])
