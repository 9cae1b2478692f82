"""The plots of a sweep folder (:func:`plot_sweep`, :func:`figures`).

Every figure is a point's headline (the plan at every instant, :mod:`gaitopt.results.figures`):

- ``integral_J.png`` (the trapezoid over the plan at every instant), ``peak_gdf.png`` (the largest peak GDF
  over the joints), ``positive_work.png`` (positive mechanical work per cycle), ``cost_of_transport.png``
  and ``joule.png`` (∫ Σ k Q² dt over all legs) against the swept parameter: a line for one key or zipped
  keys, a heatmap for two, for more one panel per key with the others marginalised (mean over the solved
  points and the min-max band);
- ``peak_gdf_joints.png`` and ``rms_gdf_joints.png``: every joint, the maximum over the other keys;
- ``limits.png``: how much of each bound the plan uses between its nodes (the dense check): friction
  |F_t| / (mu F_n), joint velocity and effort against their limits, tilt against its bound, with the limit
  at 1; the bounds a point reaches (binding) are marked;
- ``feasibility.png``: solved, failed, not done.

Line plots of values that cannot be negative start at zero (a 1 % change looks like one); heatmaps of a
narrow range colour the % above the minimum on a scale of at least :data:`MIN_RELATIVE_SPAN` %. Driving
forces carry the machine's units (N m for revolute joints, N for prismatic ones).

Figures are :class:`matplotlib.figure.Figure` objects on the Agg canvas (no pyplot).
"""
from __future__ import annotations

import json
import os
import uuid
from pathlib import Path

import numpy as np

from .folder import MANIFEST, rebuild_summary

__all__ = ["plot_sweep", "figures", "PLOTS", "UNITS", "key_label", "colour_scale", "MIN_RELATIVE_SPAN"]

PLOTS = ("integral_J.png", "peak_gdf.png", "positive_work.png", "cost_of_transport.png", "joule.png",
         "peak_gdf_joints.png", "rms_gdf_joints.png", "limits.png", "feasibility.png")
_COLORS = {"solved": "tab:green", "failed": "tab:red", "not_done": "0.7"}
_KINDS = ("solved", "failed", "not_done")


# --------------------------------------------------------------------------- plots

def _figure(width, height):
    """A Figure on the Agg canvas (matplotlib is imported here: the worker processes never need it)."""
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure

    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _save(fig, path: Path) -> Path:
    tmp = path.parent / f".{path.name}.{uuid.uuid4().hex[:8]}.part"
    try:
        fig.savefig(tmp, format="png", dpi=100)
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)
    return path


#: Units of the keys a sweep varies (dotted problem-file keys); a key not listed is shown without one.
UNITS = {
    "gait.speed": "m/s", "gait.cycle_time": "s", "gait.step_length": "m", "gait.step_height": "m",
    "gait.body_height": "m", "gait.duty_factor": "1", "gait.n_cycles": "1", "gait.yaw_rate": "rad/s",
    "gait.turn_radius": "m",
    "constraints.mu": "1", "constraints.min_normal_force": "N", "constraints.height_margin": "m",
    "constraints.attitude": "rad", "constraints.body_height": "m",
    "cost.regularization": "1", "solver.nodes_per_phase": "1", "solver.max_iter": "1", "solver.tol": "1",
}


def key_label(key: str) -> str:
    """``"gait.speed [m/s]"``: a swept key with its unit from :data:`UNITS` (dimensionless: none shown)."""
    unit = UNITS.get(key)
    if unit is None and key.startswith("cost.weights."):
        unit = "1"
    return f"{key} [{unit}]" if unit and unit != "1" else key


#: A colour scale whose values span less than this fraction of their size shows the deviation in %.
RELATIVE_BELOW = 0.1
#: The least span [%] of such a relative colour scale: a 1 % range is coloured as 1 % of 10 %, not as 0 .. 100 %.
MIN_RELATIVE_SPAN = 100 * RELATIVE_BELOW


def colour_scale(Z):
    """``(C, label_suffix, (lo, hi))``: what a heatmap colours, honest about a narrow range.

    When the finite values of ``Z`` span less than :data:`RELATIVE_BELOW` of
    their largest magnitude, the colours show the percentage above the minimum
    (a 1 % range is coloured 0 .. 1 %, and says so); else the values themselves.
    """
    fin = Z[np.isfinite(Z)]
    if fin.size == 0:
        return Z, "", (np.nan, np.nan)
    lo, hi = float(fin.min()), float(fin.max())
    size = max(abs(lo), abs(hi))
    if size > 0 and lo != 0 and (hi - lo) < RELATIVE_BELOW * size:
        return 100.0 * (Z / lo - 1.0), f": % above the minimum {lo:.6g}", (lo, hi)
    return Z, "", (lo, hi)


def _fmt(v) -> str:
    return f"{v:.4g}" if isinstance(v, float) else (json.dumps(v) if isinstance(v, (list, dict)) else str(v))


def _axis(rows, key):
    """``(x of every row, tick positions or None, tick labels)``: numbers as they are, other values by rank."""
    vals = [r[key] for r in rows]
    if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
        return np.array(vals, float), None, None
    uniq = []
    for v in vals:
        if v not in uniq:
            uniq.append(v)
    return np.array([uniq.index(v) for v in vals], float), np.arange(len(uniq)), [_fmt(u) for u in uniq]


def _num(v):
    return float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) and v is not None else np.nan


def _ticks(ax, pos, labels, axis="x"):
    if pos is not None:
        (ax.set_xticks if axis == "x" else ax.set_yticks)(pos, labels)


def _line(ax, rows, key, column, label, keys, marginal):
    """One metric against ``key``: exact values (``marginal`` False) or the mean and min-max over the others."""
    x, pos, labels = _axis(rows, key)
    y = np.array([_num(r.get(column)) if r["status_kind"] == "solved" else np.nan for r in rows])
    xs = np.unique(x)
    if marginal:
        grp = [y[x == v] for v in xs]
        mean = np.array([np.nanmean(g) if np.any(np.isfinite(g)) else np.nan for g in grp])
        lo = np.array([np.nanmin(g) if np.any(np.isfinite(g)) else np.nan for g in grp])
        hi = np.array([np.nanmax(g) if np.any(np.isfinite(g)) else np.nan for g in grp])
        ax.fill_between(xs, lo, hi, alpha=0.2, label="min-max over the other keys")
        ax.plot(xs, mean, "o-", label="mean over the other keys")
    else:
        order = np.argsort(x, kind="stable")
        ax.plot(x[order], y[order], "o-", label="solved")
    bad = [i for i, r in enumerate(rows) if r["status_kind"] == "failed"]
    if bad:
        ax.plot(x[bad], np.zeros(len(bad)), "x", color=_COLORS["failed"], transform=ax.get_xaxis_transform(),
                clip_on=False, label="failed", ms=8)
    _ticks(ax, pos, labels)
    others = [k for k in keys if k != key]
    ax.set_xlabel(key_label(key) + (f" (zipped with {', '.join(others)})" if others and not marginal else ""))
    ax.set_ylabel(label)
    ax.grid(alpha=0.3)
    _from_zero(ax, y)
    if bad or marginal:
        ax.legend(fontsize=8)


def _from_zero(ax, y):
    """A y axis from zero for values that cannot be negative (a 1 % change then looks like 1 %), with the
    range of the values in the title."""
    fin = np.asarray(y, dtype=float)
    fin = fin[np.isfinite(fin)]
    if fin.size == 0 or fin.min() < 0:
        return
    lo, hi = float(fin.min()), float(fin.max())
    ax.set_ylim(0.0, 1.08 * hi if hi > 0 else 1.0)
    if hi > 0:
        ax.set_title(f"range {lo:.4g} .. {hi:.4g} ({100 * (hi - lo) / hi:.2g} % of the largest)", fontsize=9)


def _heatmap(fig, ax, rows, keys, column, label):
    (x, _, xl), (y, _, yl) = _axis(rows, keys[0]), _axis(rows, keys[1])
    xs, ys = np.unique(x), np.unique(y)
    Z = np.full((len(ys), len(xs)), np.nan)
    for r, a, b in zip(rows, x, y):
        Z[np.searchsorted(ys, b), np.searchsorted(xs, a)] = _num(r.get(column)) if r["status_kind"] == "solved" \
            else np.nan
    C, suffix, (lo, hi) = colour_scale(Z)
    im = ax.imshow(C, origin="lower", aspect="auto", cmap="viridis", interpolation="nearest")
    if suffix and np.any(np.isfinite(C)):  # relative: at least MIN_RELATIVE_SPAN %, so 1 % is no drama
        im.set_clim(0.0, max(MIN_RELATIVE_SPAN, float(np.nanmax(C))))
    ax.set_xticks(range(len(xs)), xl if xl else [_fmt(float(v)) for v in xs], rotation=45, ha="right")
    ax.set_yticks(range(len(ys)), yl if yl else [_fmt(float(v)) for v in ys])
    ax.set_xlabel(key_label(keys[0]))
    ax.set_ylabel(key_label(keys[1]))
    if np.isfinite(lo):
        ax.set_title(f"range {lo:.4g} .. {hi:.4g} ({100 * (hi - lo) / max(abs(lo), abs(hi), 1e-300):.2g} % of "
                     "the largest)", fontsize=9)
    if Z.size <= 144:
        for (i, j), v in np.ndenumerate(Z):
            ax.text(j, i, f"{v:.3g}" if np.isfinite(v) else "x", ha="center", va="center", fontsize=7,
                    color="w" if np.isfinite(v) else _COLORS["failed"])
    fig.colorbar(im, ax=ax, label=label + suffix)
    return xs, ys


def _metric(rows, keys, zipped, column, label, title):
    if len(keys) == 1 or zipped:
        fig = _figure(6.5, 4.0)
        _line(fig.add_subplot(), rows, keys[0], column, label, keys, False)
    elif len(keys) == 2:
        fig = _figure(7.0, 5.0)
        _heatmap(fig, fig.add_subplot(), rows, keys, column, label)
    else:
        fig = _figure(4.5 * len(keys), 4.0)
        for ax, k in zip(fig.subplots(1, len(keys), squeeze=False)[0], keys):
            _line(ax, rows, k, column, label, keys, True)
    fig.suptitle(title)
    return fig


def _side(joint: str) -> str:
    """``"left"``, ``"right"`` or ``""`` from a joint name's leg prefix (LF, FL, RL: left; RF, FR, RR: right)."""
    leg = joint.split("_")[0].upper()
    if len(leg) in (1, 2) and "L" in leg:
        return "left"
    if len(leg) in (1, 2) and "R" in leg:
        return "right"
    return ""


_MARKERS = ("o", "s", "^", "D", "v", "P", "X", "*")


def _joint_units(machine) -> dict:
    """``{joint name: "N m" or "N"}`` (empty without a machine)."""
    if machine is None:
        return {}
    return {j.name: ("N m" if j.revolute else "N") for leg in machine.legs for j in leg.joints}


def _gdf_unit(units: dict, names=None) -> str:
    """The unit of the driving forces of ``names`` (all joints by default): "N m", "N", or both, named."""
    found = {units.get(n) for n in (units if names is None else names)} - {None}
    if not found:
        return "N m or N"
    return found.pop() if len(found) == 1 else "N m (revolute), N (prismatic)"


def _position_names(cols, prefix="peak_gdf") -> list:
    """A name for each joint position 1..3 of the legs: the suffix the legs' joint names share after their
    leg prefix (``coxa`` for RF_coxa, LF_coxa, ...; ``hip_joint`` for FR_hip_joint, ...), else ``joint i``."""
    out = []
    for i in range(3):
        names = [c[len(prefix) + 1:] for n, c in enumerate(cols) if n % 3 == i]
        suffixes = {n.split("_", 1)[1] if "_" in n else None for n in names}
        s = suffixes.pop() if len(suffixes) == 1 else None
        out.append(s if s else f"joint {i + 1}")
    return out


def _joints(rows, keys, zipped, prefix="peak_gdf", what="peak |GDF|", heading="Peak generalised driving force",
            machine=None):
    """A per-joint figure (``<prefix>_<joint>`` columns; peak |GDF| by default): one panel per joint position
    (1, 2, 3) and swept key, a line per leg.

    Every leg has its own colour and marker; left legs are dashed with open markers, right legs solid
    with filled ones, so that the two sides stay visible where a symmetric machine makes them equal.
    Panels are named by the joints (``coxa joints``) and carry their unit.
    """
    cols = []
    for r in rows:
        cols += [c for c in r if c.startswith(prefix + "_") and c != prefix + "_max" and c not in cols]
    if not cols:
        return None
    units = _joint_units(machine)
    positions = _position_names(cols, prefix)
    panels = keys[:1] if zipped else keys
    fig = _figure(12.0, 1.0 + 3.2 * len(panels))
    axes = fig.subplots(len(panels), 3, squeeze=False, sharey="col")
    for row, k in zip(axes, panels):
        x, pos, labels = _axis(rows, k)
        xs = np.unique(x)
        for n, c in enumerate(cols):  # joints come leg by leg: three per leg
            name = c[len(prefix) + 1:]
            leg, i = n // 3, n % 3
            side = _side(name)
            y = np.array([_num(r.get(c)) if r["status_kind"] == "solved" else np.nan for r in rows])
            m = [np.nanmax(y[x == v]) if np.any(np.isfinite(y[x == v])) else np.nan for v in xs]
            left = side == "left"
            row[i].plot(xs, m, marker=_MARKERS[leg % len(_MARKERS)], ms=8 if left else 5,
                        mfc="none" if left else f"C{leg % 10}", ls="--" if left else "-", color=f"C{leg % 10}",
                        lw=1.0, label=name.split("_")[0] if i == 0 else None)
        for i, ax in enumerate(row):
            _ticks(ax, pos, labels)
            ax.set_xlabel(key_label(k))
            names = [c[len(prefix) + 1:] for n, c in enumerate(cols) if n % 3 == i]
            unit = _gdf_unit(units, names)
            panel = f"{positions[i]} joints" if not positions[i].startswith("joint ") else positions[i]
            ax.set_title(f"{panel} [{unit}]", fontsize=9)
            ax.set_ylabel(f"{what} [{unit}]" + ("" if len(keys) == 1 or zipped else "\nmax over the other keys"),
                          fontsize=8 if i else None)
            ax.grid(alpha=0.3)
            tops = [np.nanmax(ln.get_ydata()) for ln in ax.lines if np.any(np.isfinite(ln.get_ydata()))]
            ax.set_ylim(0.0, 1.08 * max(tops) if tops and max(tops) > 0 else 1.0)  # magnitudes: from zero
    fig.legend(*axes[0][0].get_legend_handles_labels(), loc="outside right upper", fontsize=8, frameon=False,
               title="leg (left: dashed, open)", title_fontsize=8)
    fig.suptitle(f"{heading} per joint (the plan at every instant)")
    return fig


def _feasibility(rows, keys, zipped):
    from matplotlib.colors import ListedColormap

    kinds = [r["status_kind"] for r in rows]
    if len(keys) == 2 and not zipped:
        fig = _figure(7.0, 5.0)
        ax = fig.add_subplot()
        (x, _, xl), (y, _, yl) = _axis(rows, keys[0]), _axis(rows, keys[1])
        xs, ys = np.unique(x), np.unique(y)
        Z = np.full((len(ys), len(xs)), np.nan)
        for k, a, b in zip(kinds, x, y):
            Z[np.searchsorted(ys, b), np.searchsorted(xs, a)] = _KINDS.index(k)
        ax.imshow(Z, origin="lower", aspect="auto", interpolation="nearest", vmin=-0.5, vmax=2.5,
                  cmap=ListedColormap([_COLORS[k] for k in _KINDS]))
        ax.set_xticks(range(len(xs)), xl if xl else [_fmt(float(v)) for v in xs], rotation=45, ha="right")
        ax.set_yticks(range(len(ys)), yl if yl else [_fmt(float(v)) for v in ys])
        ax.set_xlabel(key_label(keys[0]))
        ax.set_ylabel(key_label(keys[1]))
        ax.set_xticks(np.arange(len(xs) + 1) - 0.5, minor=True)
        ax.set_yticks(np.arange(len(ys) + 1) - 0.5, minor=True)
        ax.grid(which="minor", color="w", lw=1.5)
        ax.tick_params(which="minor", length=0)
        for k in _KINDS:
            ax.plot([], [], "s", color=_COLORS[k], label=k.replace("_", " "))
        ax.legend(fontsize=8, loc="center left", bbox_to_anchor=(1.01, 0.5))
    elif len(keys) == 1 or zipped:
        fig = _figure(6.5, 2.6)
        ax = fig.add_subplot()
        x, pos, labels = _axis(rows, keys[0])
        for k in _KINDS:
            sel = [i for i, kk in enumerate(kinds) if kk == k]
            if sel:
                ax.scatter(x[sel], np.zeros(len(sel)), s=60, color=_COLORS[k], label=k.replace("_", " "))
        ax.set_yticks([])
        _ticks(ax, pos, labels)
        ax.set_xlabel(key_label(keys[0]) + (f" (zipped with {', '.join(keys[1:])})" if len(keys) > 1 else ""))
        ax.legend(fontsize=8, ncol=3, loc="upper center", bbox_to_anchor=(0.5, 1.35))
    else:
        fig = _figure(4.5 * len(keys), 4.0)
        for ax, key in zip(fig.subplots(1, len(keys), squeeze=False)[0], keys):
            x, pos, labels = _axis(rows, key)
            xs = np.unique(x)
            width = 0.8 * (np.min(np.diff(xs)) if len(xs) > 1 else 1.0)
            bottom = np.zeros(len(xs))
            for k in _KINDS:
                n = np.array([sum(1 for a, kk in zip(x, kinds) if a == v and kk == k) for v in xs], float)
                ax.bar(xs, n, width, bottom=bottom, color=_COLORS[k], label=k.replace("_", " "))
                bottom += n
            _ticks(ax, pos, labels)
            ax.set_xlabel(key_label(key))
            ax.set_ylabel("points")
        ax.legend(fontsize=8)
    fig.suptitle(f"Feasibility: {kinds.count('solved')} solved, {kinds.count('failed')} failed, "
                 f"{kinds.count('not_done')} not done of {len(rows)}")
    return fig


#: The bounds of ``limits.png``: summary column, label.
USAGES = (("usage_friction", "friction |F_t| / (mu F_n)"), ("usage_joint_velocity", "joint velocity / limit"),
          ("usage_effort", "effort |GDF| / limit"), ("usage_tilt", "tilt / bound"))
#: A bound used to within this share of it is binding (the dense check's default tolerance).
BINDING = 0.99


def _limits(rows, keys, zipped):
    """How much of each bound the points use between their nodes (value / limit, the limit at 1): a line per
    bound against one key (or zipped keys), a heatmap per bound for two, for more the maximum over the other
    keys in one panel per key. A bound reached at some point (>= :data:`BINDING`) is marked binding."""
    present = [(c, lab) for c, lab in USAGES if any(isinstance(r.get(c), (int, float)) for r in rows)]
    if not present:
        return None
    solved = [r for r in rows if r["status_kind"] == "solved"]

    def values(c):
        return np.array([_num(r.get(c)) if r["status_kind"] == "solved" else np.nan for r in rows])

    def label(c, lab):
        top = np.nanmax(values(c)) if np.any(np.isfinite(values(c))) else np.nan
        where = {r.get(f"{c}_at") for r in solved if _num(r.get(c)) >= BINDING} - {None}
        return lab + (f" (binding: {', '.join(sorted(where)[:3])})" if top >= BINDING else "")

    if len(keys) == 2 and not zipped:
        fig = _figure(11.0, 4.2 * ((len(present) + 1) // 2))
        axes = fig.subplots((len(present) + 1) // 2, 2, squeeze=False).ravel()
        (x, _, xl), (y, _, yl) = _axis(rows, keys[0]), _axis(rows, keys[1])
        xs, ys = np.unique(x), np.unique(y)
        for ax, (c, lab) in zip(axes, present):
            Z = np.full((len(ys), len(xs)), np.nan)
            for v, a, b in zip(values(c), x, y):
                Z[np.searchsorted(ys, b), np.searchsorted(xs, a)] = v
            im = ax.imshow(Z, origin="lower", aspect="auto", cmap="magma_r", interpolation="nearest", vmin=0.0,
                           vmax=1.0)
            ax.set_xticks(range(len(xs)), xl if xl else [_fmt(float(v)) for v in xs], rotation=45, ha="right")
            ax.set_yticks(range(len(ys)), yl if yl else [_fmt(float(v)) for v in ys])
            ax.set_xlabel(key_label(keys[0]))
            ax.set_ylabel(key_label(keys[1]))
            ax.set_title(label(c, lab), fontsize=9)
            if Z.size <= 144:
                for (i, j), v in np.ndenumerate(Z):
                    ax.text(j, i, f"{v:.2f}" if np.isfinite(v) else "x", ha="center", va="center", fontsize=7,
                            color="w" if np.isfinite(v) and v > 0.5 else "k")
            fig.colorbar(im, ax=ax, label="share of the limit (1: at the limit)")
        for ax in axes[len(present):]:
            ax.set_visible(False)
    else:
        panels = keys[:1] if (len(keys) == 1 or zipped) else keys
        fig = _figure(max(6.5, 4.8 * len(panels)), 4.4)
        for ax, k in zip(fig.subplots(1, len(panels), squeeze=False)[0], panels):
            x, pos, labels = _axis(rows, k)
            xs = np.unique(x)
            for n, (c, lab) in enumerate(present):
                v = values(c)
                m = [np.nanmax(v[x == u]) if np.any(np.isfinite(v[x == u])) else np.nan for u in xs]
                binding = np.nanmax(v) >= BINDING if np.any(np.isfinite(v)) else False
                ax.plot(xs, m, "o-", color=f"C{n}", lw=2.2 if binding else 1.2, ms=6 if binding else 4,
                        label=label(c, lab))
            ax.axhline(1.0, color="C3", ls="--", lw=1.0, label="limit")
            top = max([1.0] + [float(np.nanmax(values(c))) for c, _ in present if np.any(np.isfinite(values(c)))])
            ax.set_ylim(0.0, 1.1 * top)
            _ticks(ax, pos, labels)
            others = [o for o in keys if o != k]
            ax.set_xlabel(key_label(k) + (f" (zipped with {', '.join(others)})" if zipped and others else ""))
            ax.set_ylabel("share of the limit" + ("" if len(panels) == 1 else "\nmax over the other keys"))
            ax.grid(alpha=0.3)
        fig.legend(*fig.axes[0].get_legend_handles_labels(), loc="outside lower center", fontsize=8, ncols=3,
                   frameon=False)
    fig.suptitle("Bounds used between the nodes (dense check)")
    return fig


def figures(rows, keys, zipped=False, machine=None) -> dict:
    """``{file name: Figure}`` of the sweep plots (see the module docstring) for summary ``rows``; ``machine``
    (the points' :class:`~gaitopt.machine.model.Machine`) gives the driving forces their units."""
    keys = list(keys)
    unit = _gdf_unit(_joint_units(machine))
    out = {"integral_J.png": _metric(rows, keys, zipped, "integral_J", "integral of J*",
                                     "Integral of J* (cost), the plan at every instant"),
           "peak_gdf.png": _metric(rows, keys, zipped, "peak_gdf_max", f"peak |GDF| over the joints [{unit}]",
                                   "Largest peak generalised driving force"),
           "positive_work.png": _metric(rows, keys, zipped, "positive_work", "positive mechanical work [J per cycle]",
                                        "Positive mechanical work per cycle (sum over the joints of "
                                        "\u222b max(Q dq, 0) dt)"),
           "cost_of_transport.png": _metric(rows, keys, zipped, "cost_of_transport", "cost of transport",
                                            "Cost of transport: positive work / (M |g| distance)"),
           "joule.png": _metric(rows, keys, zipped, "joule", "\u222b \u03a3 k Q\u00b2 dt",
                                "Joule figure: \u222b \u03a3 k Q\u00b2 dt over all legs, stance and swing")}
    for prefix, what, heading in (("peak_gdf", "peak |GDF|", "Peak generalised driving force"),
                                  ("rms_gdf", "RMS GDF", "RMS generalised driving force")):
        joints = _joints(rows, keys, zipped, prefix, what, heading, machine)
        if joints is not None:
            out[f"{prefix}_joints.png"] = joints
    limits = _limits(rows, keys, zipped)
    if limits is not None:
        out["limits.png"] = limits
    out["feasibility.png"] = _feasibility(rows, keys, zipped)
    return out


def _machine(directory: Path, rows):
    """The machine of the first solved point (from its summary.json), or None."""
    from ..machine.toml_io import machine_from_table

    for r in rows:
        if r.get("status_kind") != "solved":
            continue
        path = directory / r["point"] / "summary.json"
        try:
            block = json.loads(path.read_text(encoding="utf-8"))["result"]
            return machine_from_table(block["machine"], path, key_prefix="result.machine")
        except Exception:  # noqa: BLE001 - the units are a nicety; an unreadable point is reported elsewhere
            return None
    return None


def plot_sweep(directory, rows=None) -> list:
    """Write the PNG plots of a sweep directory (rows default: :func:`gaitopt.sweeps.folder.rebuild_summary`).

    Returns
    -------
    list of Path
        The files written.
    """
    d = Path(directory)
    manifest = json.loads((d / MANIFEST).read_text(encoding="utf-8"))
    rows = rebuild_summary(d) if rows is None else rows
    machine = _machine(d, rows)
    return [_save(fig, d / name) for name, fig in figures(rows, manifest["keys"], manifest["zip"], machine).items()]
