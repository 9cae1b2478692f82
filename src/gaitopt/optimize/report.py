"""What a solve reports about its constraints: the violated rows in physical units, and the active bounds.

Both read the NLP's row records (:mod:`gaitopt.optimize.rows`) and dispatch on their kind:

- :func:`violations`: the worst violated rows at an iterate, each a dict ``what`` (the row, printed),
  ``kind``, ``node``, ``time``, ``point``, ``amount`` and ``unit``, the amount in physical units where the row's
  kind has them (:func:`physical_amount`), with the row's ``leg``, ``joint`` and ``between``: friction ``|F_t| - mu F_n`` [N], normal force ``f_min - F_n`` [N],
  effort and velocity the excess over the limit [N m, N, rad/s, m/s], tilt the excess angle [rad], height [m];
  the others in the NLP's own normalised units;
- :func:`active_set`: which inequality bounds are active at the optimum, where, and for what share of the
  horizon.
"""
from __future__ import annotations

import numpy as np

from ..conventions import rpy_to_matrix
from .rows import KINDS

__all__ = ["FEAS_TOL", "ACTIVE_TOL", "violations", "active_set", "physical_amount"]

#: Relative size of a violated bound that counts as infeasible in reports.
FEAS_TOL = 1e-6
#: A normalised inequality within this of one of its bounds counts as active.
ACTIVE_TOL = 1e-5


def _point_arrays(nlp, x) -> dict:
    """What the physical amounts read at every point: reactions, GDF, dq (NP, N, 3) and the body's rpy (NP, 3)."""
    ev = nlp.evaluate(x, extra=True)
    return {"reactions": ev["reactions"], "gdf": ev["gdf"], "dq": ev["dq"], "rpy": nlp.point_states(x)[0][:, 3:6]}


def physical_amount(row, nlp, arrays, amount: float) -> tuple:
    """``(amount, unit)`` of a violated row in physical units (see the module docstring)."""
    kind = KINDS[row.kind]
    m, st = nlp.machine, nlp.settings
    i = row.point
    if kind.physical in ("friction", "normal force") and i >= 0:
        leg = m.leg_index(row.leg)
        F, nrm = arrays["reactions"][i, leg], nlp.points.normal[i, leg]
        fn = float(F @ nrm)
        ft = float(np.linalg.norm(F - fn * nrm))
        return (ft - st.mu * fn, "N") if kind.physical == "friction" else (st.min_normal_force - fn, "N")
    if kind.physical in ("effort", "velocity") and i >= 0:
        a, j, joint = next((a, j, jt) for a, leg in enumerate(m.legs) for j, jt in enumerate(leg.joints)
                           if jt.name == row.joint)
        if kind.physical == "effort":
            return abs(float(arrays["gdf"][i, a, j])) - joint.effort, ("N m" if joint.revolute else "N")
        return abs(float(arrays["dq"][i, a, j])) - joint.velocity, ("rad/s" if joint.revolute else "m/s")
    if kind.physical == "tilt" and i >= 0:
        up = nlp.grid.up
        R = rpy_to_matrix(arrays["rpy"][i])
        return float(np.arccos(np.clip(up @ R @ up, -1, 1))) - st.attitude_bound, "rad"
    if kind.physical == "height":
        return amount, "m"
    return amount, kind.unit


def violations(nlp, x, lbg, ubg, lbx=None, ubx=None, top: int = 10) -> list:
    """The worst violated rows at ``x`` (at most ``top``, one per row description and instant), in physical units."""
    x = np.asarray(x, dtype=float).reshape(-1)
    g = nlp.constraints(x)
    amount = np.maximum(lbg - g, g - ubg)
    amount = np.where(np.isnan(g), np.inf, amount)
    order = np.argsort(-amount, kind="stable")
    out: list = []
    seen, arrays = set(), None
    for i in order:
        if amount[i] <= FEAS_TOL or len(out) >= top:
            break
        row = nlp.rows[i]
        text = str(row)
        if (text, row.time) in seen:
            continue
        seen.add((text, row.time))
        if arrays is None and np.all(np.isfinite(x)):
            arrays = _point_arrays(nlp, x)
        value, unit = physical_amount(row, nlp, arrays, float(amount[i])) if arrays is not None else \
            (float(amount[i]), KINDS[row.kind].unit)
        out.append({"what": text, "kind": row.kind, "leg": row.leg, "joint": row.joint, "between": row.between,
                    "node": int(row.node), "time": float(row.time), "point": int(row.point), "amount": float(value),
                    "unit": unit})
    lbx = nlp.lbx if lbx is None else lbx
    ubx = nlp.ubx if ubx is None else ubx
    bx = np.maximum(lbx - x, x - ubx)
    if np.any(bx > FEAS_TOL):
        i = int(np.argmax(bx))
        name = next((n for n, idx in nlp.layout.groups.items() if i in idx), "x")
        out.append({"what": f"bound of the variable {name} (index {i})", "kind": "variable", "node": 0, "time": 0.0,
                    "point": -1, "amount": float(bx[i]), "unit": ""})
    return out


def active_set(nlp, x, lbg, ubg) -> list:
    """Which inequality bounds are active at ``x``, where, and for what share of the horizon.

    Every evaluation point stands for its share of the horizon: its quadrature weight (a phase end or a
    refinement point for none, so it only counts its instant), so a share is at most 1. Returns one dict per
    constraint that is active somewhere: ``what`` (e.g. "friction cone of leg RF"), ``kind``, ``leg``, ``joint``,
    ``side`` ("lower"
    or "upper"), ``points`` (how many points), ``share`` (fraction of the horizon), ``first`` and ``last``
    (instants) [s], sorted by share.
    """
    g = nlp.constraints(x)
    T = float(nlp.grid.times[-1] - nlp.grid.times[0])
    rows, weight = nlp.rows, nlp.points.weight
    found: dict = {}
    for i in np.flatnonzero(lbg != ubg):
        side = "lower" if np.isfinite(lbg[i]) and g[i] - lbg[i] <= ACTIVE_TOL * max(1.0, abs(lbg[i])) else \
            "upper" if np.isfinite(ubg[i]) and ubg[i] - g[i] <= ACTIVE_TOL * max(1.0, abs(ubg[i])) else None
        if side is None:
            continue
        row = rows[i]
        w = float(weight[row.point]) if row.point >= 0 else 0.0
        e = found.setdefault((row.what, side), {"what": row.what, "kind": row.kind, "leg": row.leg, "joint": row.joint,
                                                "side": side, "points": 0, "time": 0.0, "first": row.time,
                                                "last": row.time})
        e["points"] += 1
        e["time"] += w
        e["first"], e["last"] = min(e["first"], row.time), max(e["last"], row.time)
    out = []
    for e in found.values():
        share = min(e.pop("time") / T, 1.0) if T > 0 else 0.0
        out.append({**e, "share": float(share)})
    return sorted(out, key=lambda e: (-e["share"], e["what"]))
