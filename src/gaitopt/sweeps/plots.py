"""The plots of a sweep folder (:func:`plot_sweep`, :func:`figures`).

- ``integral_J.png`` and ``peak_gdf.png`` (the largest peak GDF over the joints) against the swept
  parameter: a line for one key or zipped keys, a heatmap for two, for more one panel per key with the
  others marginalised (mean over the solved points and the min-max band);
- ``peak_gdf_joints.png``: every joint, the maximum over the other keys;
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

__all__ = ["plot_sweep", "figures", "PLOTS"]

PLOTS = ("integral_J.png", "peak_gdf.png", "peak_gdf_joints.png", "feasibility.png")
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
    ax.set_xlabel(key + (f" (zipped with {', '.join(others)})" if others and not marginal else ""))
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
    im = ax.imshow(Z, origin="lower", aspect="auto", cmap="viridis", interpolation="nearest")
    ax.set_xticks(range(len(xs)), xl if xl else [_fmt(float(v)) for v in xs], rotation=45, ha="right")
    ax.set_yticks(range(len(ys)), yl if yl else [_fmt(float(v)) for v in ys])
    ax.set_xlabel(keys[0])
    ax.set_ylabel(keys[1])
    if Z.size <= 144:
        for (i, j), v in np.ndenumerate(Z):
            ax.text(j, i, f"{v:.3g}" if np.isfinite(v) else "x", ha="center", va="center", fontsize=7,
                    color="w" if np.isfinite(v) else _COLORS["failed"])
    fig.colorbar(im, ax=ax, label=label)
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


def _joints(rows, keys, zipped):
    cols = []
    for r in rows:
        cols += [c for c in r if c.startswith("peak_gdf_") and c != "peak_gdf_max" and c not in cols]
    if not cols:
        return None
    panels = keys[:1] if zipped else keys
    fig = _figure(max(7.0, 4.5 * len(panels)) + 2.0, 4.5)
    for ax, k in zip(fig.subplots(1, len(panels), squeeze=False)[0], panels):
        x, pos, labels = _axis(rows, k)
        xs = np.unique(x)
        for n, c in enumerate(cols):  # joints come leg by leg: a colour per leg, a line style per joint
            y = np.array([_num(r.get(c)) if r["status_kind"] == "solved" else np.nan for r in rows])
            m = [np.nanmax(y[x == v]) if np.any(np.isfinite(y[x == v])) else np.nan for v in xs]
            ax.plot(xs, m, marker=".", ls=("-", "--", ":")[n % 3], color=f"C{(n // 3) % 10}", lw=1,
                    label=c[len("peak_gdf_"):])
        _ticks(ax, pos, labels)
        ax.set_xlabel(k)
        ax.set_ylabel("peak |GDF| [N m or N]" + ("" if len(keys) == 1 or zipped else ", max over the other keys"))
        ax.grid(alpha=0.3)
    ax.legend(fontsize=6, ncol=1 + len(cols) // 12, loc="center left", bbox_to_anchor=(1.01, 0.5))
    fig.suptitle("Peak generalised driving force per joint")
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
        ax.set_xlabel(keys[0])
        ax.set_ylabel(keys[1])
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
        ax.set_xlabel(keys[0] + (f" (zipped with {', '.join(keys[1:])})" if len(keys) > 1 else ""))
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
            ax.set_xlabel(key)
            ax.set_ylabel("points")
        ax.legend(fontsize=8)
    fig.suptitle(f"Feasibility: {kinds.count('solved')} solved, {kinds.count('failed')} failed, "
                 f"{kinds.count('not_done')} not done of {len(rows)}")
    return fig


def figures(rows, keys, zipped=False) -> dict:
    """``{file name: Figure}`` of the sweep plots (see the module docstring) for summary ``rows``."""
    keys = list(keys)
    out = {"integral_J.png": _metric(rows, keys, zipped, "integral_J", "integral of J*", "Integral of J* (cost)"),
           "peak_gdf.png": _metric(rows, keys, zipped, "peak_gdf_max", "peak |GDF| over the joints [N m or N]",
                                   "Largest peak generalised driving force")}
    joints = _joints(rows, keys, zipped)
    if joints is not None:
        out["peak_gdf_joints.png"] = joints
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
