"""The NLP's values and sparse derivatives, assembled from its blocks' units, as IPOPT's callbacks.

For every block the :class:`Evaluator` gathers each instance's variables from x (``x[block.vars]``), runs the
unit's function over all instances at once (:class:`gaitopt.optimize.units.Mapped`) and scatters the results
into the global vectors and sparse matrices (CSC) by index arrays computed once:

- ``f`` and ``g``: the units' ``val``;
- ``grad f`` and ``jac g``: the units' ``der`` (one evaluation serves both, and the Gauss-Newton residual's
  Jacobian);
- the Hessian of the Lagrangian (upper triangle): the units' exact ``hess``, or the Gauss-Newton form
  ``2 sigma Jr' Jr`` (from the last ``der``) plus the curvature its rows keep (``hess_gn``).

IPOPT evaluates f and g, then their derivatives, at the same point: each function's results are kept for the
last x, so a unit runs once per point and kind. The callbacks are ``casadi.Callback`` objects evaluated
through buffers (no conversion of the arguments), passed to ``nlpsol`` as ``grad_f``, ``jac_g`` and
``hess_lag``.
"""
from __future__ import annotations

import casadi as ca
import numpy as np

from .keys import HESSIANS  # the choices of solver.hessian
from .units import Mapped, unit_for

__all__ = ["Evaluator", "HESSIANS"]


def _pattern(sp: ca.Sparsity) -> tuple:
    """``(rows, cols)`` of a sparsity's nonzeros in CSC order."""
    return np.asarray(sp.row(), dtype=np.int64), np.asarray(sp.get_col(), dtype=np.int64)


def _csc(n_rows: int, n_cols: int, rows: np.ndarray, cols: np.ndarray) -> tuple:
    """``(sparsity, position)``: the CSC pattern of the entries (rows, cols) (duplicates merged) and each entry's
    index among its nonzeros."""
    key = cols * n_rows + rows
    uniq, pos = np.unique(key, return_inverse=True)
    r, c = uniq % n_rows, uniq // n_rows
    colind = np.zeros(n_cols + 1, dtype=np.int64)
    np.add.at(colind, c + 1, 1)
    colind = np.cumsum(colind)
    return ca.Sparsity(int(n_rows), int(n_cols), colind.tolist(), r.tolist()), pos


class _Part:
    """One block: its unit's functions over its instances, and where their results go."""

    #: Set by :class:`Evaluator` for the Gauss-Newton Hessian: the block's local Hessian pattern (rows, columns),
    #: the positions of the unit's Hessian entries in it, and the residual Jacobian's (rows, columns, count).
    hess_local: tuple
    gn_from_hess: np.ndarray
    gn_residual: tuple

    def __init__(self, block, g_slice, p_slice, hessian: str, notify=None):
        self.block, self.g, self.p = block, g_slice, p_slice
        self.unit = unit_for(block.spec)
        self.notify = notify
        self.m, self.ng = block.m, block.lower.shape[1]
        self.hessian = hessian
        self._mapped: dict = {}

    def mapped(self, fn: str) -> Mapped:
        f = self._mapped.get(fn)
        if f is None:
            shared = (2,) if fn in ("hess", "hess_gn") else ()
            f = self._mapped[fn] = Mapped(self.function(fn), self.m, shared)
        return f

    def function(self, fn: str):
        return self.unit.function(fn, notify=self.notify)

    def load(self, fn, x, p, sigma=None, lam=None):
        f = self.mapped(fn)
        f.ins[0][:] = x[self.block.vars]
        f.ins[1][:] = p[self.p].reshape(self.m, -1)
        if sigma is not None:
            f.ins[2][:] = sigma
            f.ins[3][:] = lam[self.g].reshape(self.m, -1)
        return f()


class Evaluator:
    """Values and derivatives of an :class:`~gaitopt.optimize.assemble.NLP`'s structure (see the module docstring).

    Parameters
    ----------
    nlp : NLP
    hessian : str
        "exact", "gauss-newton" or "limited-memory" (no Hessian).
    notify : callable, optional
        ``notify(text)`` hears of compilations that the build waits for.
    """

    def __init__(self, nlp, hessian: str = "exact", notify=None):
        if hessian not in HESSIANS:
            raise ValueError(hessian)
        self.nx, self.ng, self.np = nlp.n_x, nlp.n_g, nlp.n_p
        self.hessian = hessian
        self.parts = [_Part(b, gs, ps, hessian, notify) for b, gs, ps in zip(nlp.blocks, nlp.g_slices(), nlp.p_slices())]
        self._cache: dict = {}
        self._jacobian_layout()
        if hessian != "limited-memory":
            self._hessian_layout()
        for part in self.parts:  # every function in place before IPOPT starts (build time, not solve time)
            for fn in ("val", "der") + ({"exact": ("hess",), "gauss-newton": ("hess_gn",)}.get(hessian, ())):
                part.mapped(fn)

    # -- layouts (once) ----------------------------------------------------------------------------------------
    def _jacobian_layout(self):
        rows, cols = [], []
        for part in self.parts:
            lr, lc = _pattern(part.function("der").sparsity_out(3))
            part.jac_local = (lr, lc)
            offs = part.g.start + part.ng * np.arange(part.m)[:, None]
            rows.append((offs + lr[None]).reshape(-1))
            cols.append(part.block.vars[:, lc].reshape(-1))
            part.grad_index = part.block.vars.reshape(-1)
        R, C = np.concatenate(rows), np.concatenate(cols)
        self.jac_sparsity, pos = _csc(self.ng, self.nx, R, C)
        a = 0
        for part, r in zip(self.parts, rows):
            part.jac_pos = pos[a:a + len(r)]
            a += len(r)

    def _hessian_layout(self):
        rows, cols, factors = [], [], []
        for part in self.parts:
            nw = part.block.vars.shape[1]
            if self.hessian == "exact":
                local = np.zeros((nw, nw), bool)
                hr, hc = _pattern(part.function("hess").sparsity_out(0))
                local[hr, hc] = True
            else:
                hr, hc = _pattern(part.function("hess_gn").sparsity_out(0))
                jsp = part.function("der").sparsity_out(4)
                jr, jc = _pattern(jsp)
                B = np.zeros((jsp.size1(), nw), bool)
                B[jr, jc] = True
                local = np.triu(B.T.astype(int) @ B.astype(int) > 0)
                local[hr, hc] = True
                part.gn_residual = (jr, jc, B.shape[0])
            lr, lc = np.nonzero(local.T)  # column-major order of the local upper triangle
            lr, lc = lc, lr
            part.hess_local = (lr, lc)
            if self.hessian != "exact":
                where = {(int(a), int(b)): i for i, (a, b) in enumerate(zip(lr, lc))}
                part.gn_from_hess = np.array([where[(int(a), int(b))] for a, b in zip(hr, hc)], dtype=np.int64)
            gi, gj = part.block.vars[:, lr], part.block.vars[:, lc]
            rows.append(np.minimum(gi, gj).reshape(-1))
            cols.append(np.maximum(gi, gj).reshape(-1))
            # an off-diagonal local entry on one global variable counts twice (the local lower triangle)
            factors.append(np.where((gi == gj) & (lr != lc)[None], 2.0, 1.0).reshape(-1))
        R, C = np.concatenate(rows), np.concatenate(cols)
        self.hess_sparsity, pos = _csc(self.nx, self.nx, R, C)
        self.hess_factor = np.concatenate(factors)
        a = 0
        for part, r in zip(self.parts, rows):
            part.hess_pos = pos[a:a + len(r)]
            a += len(r)
        self.hess_pos = pos

    # -- evaluations -------------------------------------------------------------------------------------------------
    def _cached(self, name, x, p, compute):
        hit = self._cache.get(name)
        if hit is not None and np.array_equal(hit[0], x) and np.array_equal(hit[1], p):
            return hit[2]
        value = compute(x, p)
        self._cache[name] = (x.copy(), p.copy(), value)
        return value

    def values(self, x, p) -> tuple:
        """``(f, g)`` at x."""
        der = self._cache.get("der")
        if der is not None and np.array_equal(der[0], x) and np.array_equal(der[1], p):
            return der[2][0], der[2][1]
        return self._cached("val", x, p, self._values)

    def _values(self, x, p):
        f, g = 0.0, np.empty(self.ng)
        for part in self.parts:
            F, gv = part.load("val", x, p)
            f += float(F.sum())
            g[part.g] = gv.reshape(-1)
        return f, g

    def derivatives(self, x, p) -> tuple:
        """``(f, g, grad f, jac g nonzeros, residual Jacobians)`` at x."""
        return self._cached("der", x, p, self._derivatives)

    def _derivatives(self, x, p):
        f, g = 0.0, np.empty(self.ng)
        grad = np.zeros(self.nx)
        pos, vals, jr = [], [], []
        for part in self.parts:
            F, gv, dF, Jg, Jr = part.load("der", x, p)
            f += float(F.sum())
            g[part.g] = gv.reshape(-1)
            grad += np.bincount(part.grad_index, weights=dF.reshape(-1), minlength=self.nx)
            pos.append(part.jac_pos)
            vals.append(Jg.reshape(-1))
            jr.append(Jr.copy() if self.hessian == "gauss-newton" else None)
        jac = np.bincount(np.concatenate(pos), weights=np.concatenate(vals), minlength=self.jac_sparsity.nnz())
        return f, g, grad, jac, jr

    def hessian_values(self, x, p, sigma, lam) -> np.ndarray:
        """The nonzeros of the Hessian of the Lagrangian's upper triangle at x."""
        contributions = []
        if self.hessian == "exact":
            for part in self.parts:
                contributions.append(part.load("hess", x, p, sigma, lam)[0].reshape(-1))
        else:
            jr_all = self.derivatives(x, p)[4]
            for part, Jr in zip(self.parts, jr_all):
                lr, lc = part.hess_local
                out = np.zeros((part.m, len(lr)))
                Hc = part.load("hess_gn", x, p, sigma, lam)[0]
                out[:, part.gn_from_hess] += Hc
                rr, rc, nr = part.gn_residual
                if nr and Jr.size:
                    nw = part.block.vars.shape[1]
                    D = np.zeros((part.m, nr, nw))
                    D[:, rr, rc] = Jr
                    JtJ = np.einsum("mri,mrj->mij", D, D)
                    out += 2.0 * sigma * JtJ[:, lr, lc]
                contributions.append(out.reshape(-1))
        return np.bincount(self.hess_pos, weights=np.concatenate(contributions) * self.hess_factor,
                           minlength=self.hess_sparsity.nnz())

    # -- IPOPT's callbacks -----------------------------------------------------------------------------------------
    def callbacks(self) -> dict:
        """``{"nlp", "grad_f", "jac_g", "hess_lag"}``: the callbacks for ``casadi.nlpsol`` (no ``hess_lag`` with a
        limited-memory Hessian)."""
        d = ca.Sparsity.dense
        nx, ng, n_p = self.nx, self.ng, self.np

        def nlp(a, r):
            f, g = self.values(a[0], a[1])
            if r[0] is not None:
                r[0][0] = f
            if r[1] is not None:
                r[1][:] = g

        def grad(a, r):
            f, _, gr, _, _ = self.derivatives(a[0], a[1])
            if r[0] is not None:
                r[0][0] = f
            if r[1] is not None:
                r[1][:] = gr

        def jac(a, r):
            _, g, _, J, _ = self.derivatives(a[0], a[1])
            if r[0] is not None:
                r[0][:] = g
            if r[1] is not None:
                r[1][:] = J

        def hess(a, r):
            r[0][:] = self.hessian_values(a[0], a[1], float(a[2][0]), a[3])

        out = {"nlp": _Callback("gait_nlp", nlp, [d(nx), d(n_p)], [d(1), d(ng)], ["x", "p"], ["f", "g"]),
               "grad_f": _Callback("gait_grad_f", grad, [d(nx), d(n_p)], [d(1), d(nx)], ["x", "p"], ["f", "grad_f_x"]),
               "jac_g": _Callback("gait_jac_g", jac, [d(nx), d(n_p)], [d(ng), self.jac_sparsity], ["x", "p"],
                                  ["g", "jac_g_x"])}
        if self.hessian != "limited-memory":
            out["hess_lag"] = _Callback("gait_hess_lag", hess, [d(nx), d(n_p), d(1), d(ng)], [self.hess_sparsity],
                                        ["x", "p", "lam_f", "lam_g"], ["triu_hess_gamma_x_x"])
        return out


class _Callback(ca.Callback):
    """A ``casadi.Callback`` evaluated in place on the buffers of its arguments and results."""

    def __init__(self, name, fn, sp_in, sp_out, names_in, names_out):
        ca.Callback.__init__(self)
        self._fn, self._in, self._out, self._ni, self._no = fn, sp_in, sp_out, names_in, names_out
        self.construct(name, {})

    def get_n_in(self):
        return len(self._in)

    def get_n_out(self):
        return len(self._out)

    def get_name_in(self, i):
        return self._ni[i]

    def get_name_out(self, i):
        return self._no[i]

    def get_sparsity_in(self, i):
        return self._in[i]

    def get_sparsity_out(self, i):
        return self._out[i]

    def has_eval_buffer(self):
        return True

    def eval_buffer(self, arg, res):
        a = [np.frombuffer(v, dtype=float) if v is not None else np.zeros(self._in[i].nnz()) for i, v in enumerate(arg)]
        r = [np.frombuffer(v, dtype=float) if v is not None else None for v in res]
        self._fn(a, r)
        return 0
