"""The plots of a sweep folder (:func:`plot_sweep`, :func:`figures`).

Every figure is a point's headline (the plan at every instant, :mod:`gaitopt.results.figures`):

- ``integral_J.png`` (the trapezoid over the plan at every instant), ``peak_gdf.png`` (the largest peak GDF
  over the joints), ``positive_work.png`` (positive mechanical work per cycle), ``cost_of_transport.png``
  and ``joule.png`` (∫ Σ k Q² dt over all legs) against the swept parameter: a line for one key or zipped
  keys, a heatmap for two, for more one panel per key with the others marginalised (mean over the solved
  points and the min-max band);
- ``peak_gdf_joints.png`` and ``rms_gdf_joints.png``: every joint, the maximum over the other keys;
- ``feasibility.png``: solved, failed, not done.

Figures are :class:`matplotlib.figure.Figure` objects on the Agg canvas (no pyplot).
"""
from __future__ import annotations

import json
import os
import uuid
from pathlib import Path

import numpy as np

from .folder import MANIFEST, rebuild_summary

__all__ = ["plot_sweep", "figures", "PLOTS", "UNITS", "key_label", "colour_scale"]

PLOTS = ("integral_J.png", "peak_gdf.png", "positive_work.png", "cost_of_transport.png", "joule.png",
         "peak_gdf_joints.png", "rms_gdf_joints.png", "feasibility.png")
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
    if bad or marginal:
        ax.legend(fontsize=8)


def _heatmap(fig, ax, rows, keys, column, label):
    (x, xp, xl), (y, yp, yl) = _axis(rows, keys[0]), _axis(rows, keys[1])
    xs, ys = np.unique(x), np.unique(y)
    Z = np.full((len(ys), len(xs)), np.nan)
    for r, a, b in zip(rows, x, y):
        Z[np.searchsorted(ys, b), np.searchsorted(xs, a)] = _num(r.get(column)) if r["status_kind"] == "solved" \
            else np.nan
    C, suffix, (lo, hi) = colour_scale(Z)
    im = ax.imshow(C, origin="lower", aspect="auto", cmap="viridis", interpolation="nearest")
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


def _joints(rows, keys, zipped, prefix="peak_gdf", what="peak |GDF|", heading="Peak generalised driving force"):
    """A per-joint figure (``<prefix>_<joint>`` columns; peak |GDF| by default): one panel per joint position
    (1, 2, 3) and swept key, a line per leg.

    Every leg has its own colour and marker; left legs are dashed with open markers, right legs solid
    with filled ones, so that the two sides stay visible where a symmetric machine makes them equal.
    """
    cols = []
    for r in rows:
        cols += [c for c in r if c.startswith(prefix + "_") and c != prefix + "_max" and c not in cols]
    if not cols:
        return None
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
            ax.set_title(f"joint {i + 1}", fontsize=9)
            ax.grid(alpha=0.3)
        row[0].set_ylabel(f"{what} [N m or N]" + ("" if len(keys) == 1 or zipped else "\nmax over the other keys"))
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
        (x, xp, xl), (y, yp, yl) = _axis(rows, keys[0]), _axis(rows, keys[1])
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


def figures(rows, keys, zipped=False) -> dict:
    """``{file name: Figure}`` of the sweep plots (see the module docstring) for summary ``rows``."""
    keys = list(keys)
    out = {"integral_J.png": _metric(rows, keys, zipped, "integral_J", "integral of J*",
                                     "Integral of J* (cost), the plan at every instant"),
           "peak_gdf.png": _metric(rows, keys, zipped, "peak_gdf_max", "peak |GDF| over the joints [N m or N]",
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
        joints = _joints(rows, keys, zipped, prefix, what, heading)
        if joints is not None:
            out[f"{prefix}_joints.png"] = joints
    out["feasibility.png"] = _feasibility(rows, keys, zipped)
    return out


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
    return [_save(fig, d / name) for name, fig in figures(rows, manifest["keys"], manifest["zip"]).items()]
