"""Plots of a :class:`gaitopt.results.result.Result`.

Every function takes a Result and returns a :class:`matplotlib.figure.Figure`
built without pyplot (no global state, no window); the figures render with the
Agg canvas. :func:`save_all` writes them all as PNG, SVG or PDF files.

What the figures show:

- curves are drawn from :meth:`Result.dense` when the result has it (several
  rows per shooting interval and both sides of every stance switch), else from
  the node rows. Two rows with the same time are the two sides of a jump: the
  line is broken there, never drawn as a ramp (:func:`broken`). Drawn from
  node rows, force curves break between two nodes of different stance sets
  (the rows do not hold the value just before the switch);
- stance intervals are shaded; one legend per figure, outside the axes;
- the bounds of the problem as far as the summary records them: friction-cone
  usage 1, the minimum normal force, the joints' effort limits, the body-height
  interval and the tilt bound; the nominal program's J* (``summary["nominal"]``)
  on the cost plot;
- titles give the problem's name and its key numbers (gait, speed, cycle, integral of J*).
"""
from __future__ import annotations

import os
import uuid
from pathlib import Path

import numpy as np
from matplotlib import rc_context
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from .figures import DEFAULT_PER_INTERVAL

__all__ = ["force_profiles", "foot_reactions", "gait_diagram", "body_motion", "cost_profile", "torque_speed",
           "save_all", "broken", "switches", "tilt", "plot_rows", "bounds", "title", "integral_text", "PLOTS", "DPI",
           "FORMATS"]

#: Default resolution of raster files [dots per inch].
DPI = 150
#: File formats :func:`save_all` writes.
FORMATS = ("png", "svg", "pdf")
#: Sub-instants per shooting interval of the drawn curves when the result does not say
#: (:func:`gaitopt.results.figures.per_interval_of`: its dense check's).
PER_INTERVAL = DEFAULT_PER_INTERVAL
_STANCE = dict(color="0.5", alpha=0.15, linewidth=0)
_BOUND = dict(color="C3", ls="--", lw=1.0)


def _figure(width, height) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def broken(t, y, cut=None):
    """``(t, y)`` with a NaN inserted between two rows of equal time, so that a line breaks there.

    Parameters
    ----------
    t : (M,) s
        Non-decreasing times; a repeated time is a jump (left limit first).
    y : (M, ...) values
    cut : (M,) bool, optional
        Also break before row i where ``cut[i]`` (e.g. a stance switch between
        two node rows, whose left limit the rows do not hold).

    Returns
    -------
    t, y : (M + J,) and (M + J, ...)
        J = the number of breaks.
    """
    t, y = np.asarray(t, dtype=float), np.asarray(y, dtype=float)
    at = np.diff(t) == 0
    if cut is not None:
        at = at | np.asarray(cut, dtype=bool)[1:]
    jumps = np.flatnonzero(at) + 1
    if jumps.size == 0:
        return t, y
    return np.insert(t, jumps, t[jumps]), np.insert(y, jumps, np.nan, axis=0)


def switches(rows) -> np.ndarray:
    """(M,) bool: row i starts another stance set than row i - 1 (where forces may jump)."""
    st = np.asarray(rows.stance, dtype=bool)
    out = np.zeros(len(st), dtype=bool)
    out[1:] = np.any(st[1:] != st[:-1], axis=1)
    return out


def plot_rows(result):
    """The rows curves are drawn from: the plan at every instant (:func:`gaitopt.results.figures.dense_rows`,
    the same evaluation as the headline figures and the dense check) when the result carries its plan
    (``summary["plan"]``, written by the solver), else the node rows."""
    from .figures import dense_rows

    return dense_rows(result)[0]


def _tables(result) -> dict:
    tables = result.summary.get("problem", {}).get("tables", {}) if isinstance(result.summary, dict) else {}
    return tables if isinstance(tables, dict) else {}


def bounds(result) -> dict:
    """The bounds of the solved problem known to the summary.

    ``summary["bounds"]`` (written by ``gaitopt solve``) is preferred; else the
    problem's tables as given. Keys (each optional): ``min_normal_force`` [N],
    ``body_height`` ([lo, hi] m), ``attitude`` [rad], ``effort_limits`` (bool).
    """
    out = {}
    b = result.summary.get("bounds")
    if isinstance(b, dict):
        out.update({k: v for k, v in b.items() if v is not None})
    cons = _tables(result).get("constraints", {})
    if isinstance(cons, dict):
        for k in ("min_normal_force", "attitude", "effort_limits"):
            if k not in out and k in cons:
                out[k] = cons[k]
        if "body_height" not in out and isinstance(cons.get("body_height"), list):
            out["body_height"] = cons["body_height"]
        elif "body_height" not in out and "height_margin" in cons and result.n_nodes:
            h = float(result.base_position[0] @ result.up)
            out["body_height"] = [h - cons["height_margin"], h + cons["height_margin"]]
    out.setdefault("effort_limits", True)
    return out


def title(result, what: str) -> str:
    """``"<problem>: <what>"`` and a second line of key numbers (machine, gait, speed, cycle, integral of J*)."""
    s = result.summary if isinstance(result.summary, dict) else {}
    name = s.get("problem", {}).get("name") if isinstance(s.get("problem"), dict) else None
    gait = _tables(result).get("gait", {})
    bits = [f"{result.machine.name}, {result.machine.total_mass:.3g} kg"]
    if isinstance(gait, dict):
        if "pattern" in gait:
            bits.append(str(gait["pattern"]))
        if "speed" in gait:
            bits.append(f"{gait['speed']:g} m/s")
        elif "step_length" in gait:
            bits.append(f"step {gait['step_length']:g} m")
        if "cycle_time" in gait:
            bits.append(f"cycle {gait['cycle_time']:g} s")
    bits.append(integral_text(result, 4))
    return f"{name or result.machine.name}: {what}\n" + ", ".join(bits)


def integral_text(result, digits=4) -> str:
    """``"∫J* dt = 0.09761 (-11.0 % vs nominal)"``: the headline integral of J* (the plan at every instant,
    :meth:`Result.figures`) and its change against the nominal program's, integrated the same way
    (``summary["nominal"]["integral_J"]`` when ``summary["nominal"]["source"]`` is ``"dense"``)."""
    figs = result.figures()
    J = figs.integral_J
    text = f"\u222bJ* dt = {J:.{digits}g}"
    s = result.summary if isinstance(result.summary, dict) else {}
    nominal = s.get("nominal") if isinstance(s.get("nominal"), dict) else {}
    Jn = nominal.get("integral_J")
    if (isinstance(Jn, (int, float)) and Jn and nominal.get("source") == figs.source == "dense"
            and (s.get("solver") or {}).get("iterations", 0)):
        text += f" ({100 * (J / Jn - 1):+.1f} % vs nominal)"
    return text


def _shade_stance(ax, rows, j):
    for a, b in rows.stance_intervals(j):
        ax.axvspan(a, b, **_STANCE)


def _unit(joint) -> str:
    return "N m" if joint.revolute else "N"


def _joint_labels(machine) -> list:
    """A label per joint position (1..3): the name suffix the legs share (``coxa``), else ``joint i``."""
    labels = []
    for i in range(3):
        suffixes = {leg.joints[i].name[len(leg.name):].strip("_ ") if leg.joints[i].name.startswith(leg.name)
                    else None for leg in machine.legs}
        s = suffixes.pop() if len(suffixes) == 1 else None
        labels.append(f"joint {i + 1}" + (f" ({s})" if s else ""))
    return labels


def _legend(fig, handles):
    fig.legend(handles=handles, loc="outside lower center", ncols=min(len(handles), 4), fontsize=8, frameon=False)


def _time_axis(ax, result):
    if result.duration > 0:
        ax.set_xlim(result.time[0], result.time[-1])


def _limit_groups(leg) -> list:
    """``[(effort limit, [joint indices])]`` of a leg's finite effort limits, equal limits together."""
    groups = []
    for i, joint in enumerate(leg.joints):
        e = joint.effort
        if e is None or not np.isfinite(e) or e <= 0:
            continue
        for g in groups:
            if abs(g[0] - e) <= 1e-9 * e and _unit(leg.joints[g[1][0]]) == _unit(joint):
                g[1].append(i)
                break
        else:
            groups.append((float(e), [i]))
    return groups


def force_profiles(result) -> Figure:
    """GDF against time: one subplot per leg with its three joints, stance shaded, effort limits marked.

    The axes are scaled to the driving forces (the same scale for every leg, 1.2 times the largest
    |GDF|), so that profiles far below their limits stay readable. An effort limit inside that range is
    a dashed line (one grey line for joints sharing it, else in the joint's colour); a limit outside it is
    written in the panel with the leg's peak as a share of it. Where the three joints of a leg share one
    limit, the right-hand axis gives the GDF in % of it.

    Parameters
    ----------
    result : Result

    Returns
    -------
    Figure
        N axes (legs in the machine's order), 3 curves each (joint 1..3, the
        same colour in every panel), broken at jumps; one legend.
    """
    machine, rows = result.machine, plot_rows(result)
    show_limits = bool(bounds(result).get("effort_limits", True))
    cut = switches(rows)
    fig = _figure(10.0, 1.2 + 1.35 * machine.n_legs)
    axes = fig.subplots(machine.n_legs, 1, sharex=True, squeeze=False)[:, 0]
    peak = float(np.nanmax(np.abs(rows.gdf), initial=0.0))
    top = 1.2 * peak if peak > 0 else 1.0
    shared_line, any_line, off_scale = False, False, {}
    labels = _joint_labels(machine)
    for j, (ax, leg) in enumerate(zip(axes, machine.legs)):
        _shade_stance(ax, rows, j)
        for i, joint in enumerate(leg.joints):
            ax.plot(*broken(rows.time, rows.gdf[:, j, i], cut), color=f"C{i}", lw=1.2,
                    label=f"{joint.name} [{_unit(joint)}]")
        ax.set_ylim(-top, top)
        groups = _limit_groups(leg) if show_limits else []
        for lim, members in groups:
            if lim <= top:  # in view: a dashed line
                colour = "0.3" if len(members) > 1 else f"C{members[0]}"
                shared_line |= len(members) > 1
                any_line = True
                for sign in (1, -1):
                    ax.axhline(sign * lim, color=colour, ls="--", lw=0.9, alpha=0.8,
                               label="effort limit of " + ", ".join(leg.joints[i].name for i in members))
            else:  # beyond the scale: said once for the figure, with the largest share of it reached
                key = (round(lim, 9), _unit(leg.joints[members[0]]), tuple(members))
                share = float(np.nanmax(np.abs(rows.gdf[:, j, members]), initial=0.0)) / lim
                if key not in off_scale or share > off_scale[key][0]:
                    off_scale[key] = (share, leg.name)
        if len(groups) == 1 and len(groups[0][1]) == 3:  # one limit for the leg: the right axis in % of it
            lim = groups[0][0]
            right = ax.secondary_yaxis("right", functions=(lambda q, L=lim: 100.0 * q / L,
                                                           lambda u, L=lim: u * L / 100.0))
            right.set_ylabel("% of limit", fontsize=7)
            right.tick_params(labelsize=7)
        units = sorted({_unit(jt) for jt in leg.joints})
        ax.set_ylabel(f"{leg.name}\nGDF [{', '.join(units)}]", fontsize=8)
        ax.axhline(0.0, color="0.6", lw=0.5, zorder=0)
        ax.tick_params(labelsize=7)
        _time_axis(ax, result)
    axes[-1].set_xlabel("time [s]")
    handles = [Line2D([], [], color=f"C{i}", lw=1.2, label=lab) for i, lab in enumerate(_joint_labels(machine))]
    if any_line:
        handles.append(Line2D([], [], color="0.3" if shared_line else "0.5", ls="--", lw=0.9,
                              label="effort limit (grey: shared by the joints; else the joint's colour)"))
    handles.append(Patch(label="stance", **_STANCE))
    _legend(fig, handles)
    note = ""
    if off_scale:
        parts = []
        for (lim, unit, members), (share, where) in sorted(off_scale.items()):
            names = "every joint" if len(members) == 3 else ", ".join(labels[i] for i in members)
            parts.append(f"±{lim:.4g} {unit} ({names}; the peak is {100 * share:.0f} % of it, {where})")
        note = "\neffort limits beyond the scale: " + "; ".join(parts)
    fig.suptitle(title(result, "joint driving forces (GDF)") + note, fontsize=10)
    return fig


def foot_reactions(result) -> Figure:
    """Ground reactions per leg and friction-cone usage.

    Left column: normal force ``F . up`` and tangential magnitude [N], with the
    minimum normal force dashed. Right column: ``|F_t| / (mu F_n)`` with the
    cone limit 1.0, or, when the result has no ``mu``, the friction coefficient
    needed ``|F_t| / F_n``. Swing is blank; stance is shaded; curves break at jumps.

    Returns
    -------
    Figure
        2N axes, row j = leg j; one legend.
    """
    machine, rows = result.machine, plot_rows(result)
    swing = ~np.asarray(rows.stance, dtype=bool)
    fn = np.where(swing, np.nan, rows.normal_force)  # a swinging foot has no reaction: no line through it
    ft = np.where(swing, np.nan, rows.tangential_force)
    if rows.mu is not None:
        usage, ulabel = rows.friction_usage(), f"friction usage |F_t| / (mu F_n), mu = {rows.mu:g}"
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            usage = np.where(rows.stance, np.where(fn > 0, ft / np.where(fn > 0, fn, 1.0), np.inf), np.nan)
        ulabel = "needed mu = |F_t| / F_n"
    usage = np.where(np.isinf(usage), np.nan, usage)  # F_n <= 0: off the chart (gap in the line)
    fmin = bounds(result).get("min_normal_force")
    cut = switches(rows)
    fig = _figure(10.0, 1.2 + 1.35 * machine.n_legs)
    axes = fig.subplots(machine.n_legs, 2, sharex=True, squeeze=False)
    for j, leg in enumerate(machine.legs):
        left, right = axes[j]
        for ax in (left, right):
            _shade_stance(ax, rows, j)
            ax.tick_params(labelsize=7)
            _time_axis(ax, result)
        left.plot(*broken(rows.time, fn[:, j], cut), color="C0", lw=1.2, label="normal F_n")
        left.plot(*broken(rows.time, ft[:, j], cut), color="C1", lw=1.2, label="tangential |F_t|")
        if fmin is not None:
            left.axhline(float(fmin), label="min normal force", **_BOUND)
        low = float(np.nanmin(np.concatenate([fn[:, j], ft[:, j]]), initial=0.0))
        left.set_ylim(bottom=min(0.0, 1.05 * low))  # forces from zero: the bound and a pull in proportion
        left.set_ylabel(f"{leg.name}\nforce [N]", fontsize=8)
        right.plot(*broken(rows.time, usage[:, j], cut), color="C2", lw=1.2, label="friction usage")
        if rows.mu is not None:
            right.axhline(1.0, label="cone limit", **_BOUND)
            right.set_ylim(0.0, max(1.1, float(np.nanmax(usage[:, j], initial=0.0)) * 1.05))
        right.set_ylabel("friction usage", fontsize=8)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    handles = [Line2D([], [], color="C0", lw=1.2, label="normal force F_n"),
               Line2D([], [], color="C1", lw=1.2, label="tangential |F_t|"),
               Line2D([], [], color="C2", lw=1.2, label=ulabel)]
    if fmin is not None:
        handles.append(Line2D([], [], label=f"bound: F_n >= {float(fmin):g} N; usage <= 1", **_BOUND))
    handles.append(Patch(label="stance", **_STANCE))
    _legend(fig, handles)
    fig.suptitle(title(result, "foot reactions and friction cone"), fontsize=10)
    return fig


def gait_diagram(result) -> Figure:
    """Stance bars per leg against time (the first leg on top).

    Returns
    -------
    Figure
        One axes with one bar collection per leg.
    """
    machine = result.machine
    fig = _figure(8.0, 1.2 + 0.35 * machine.n_legs)
    ax = fig.add_subplot()
    n = machine.n_legs
    for j in range(n):
        spans = [(a, b - a) for a, b in result.stance_intervals(j)]
        ax.broken_barh(spans, (n - 1 - j - 0.35, 0.7), facecolors="C0")
    ax.set_yticks(range(n), labels=list(reversed(machine.leg_names)))
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_xlim(result.time[0], result.time[-1] if result.duration > 0 else result.time[0] + 1.0)
    ax.set_xlabel("time [s]")
    _legend(fig, [Patch(color="C0", label="stance"), Patch(facecolor="white", edgecolor="0.6", label="swing")])
    ax.set_title(title(result, "gait diagram"), fontsize=10)
    ax.grid(axis="x", lw=0.4, alpha=0.5)
    return fig


def tilt(rows) -> np.ndarray:
    """(M,) angle between the body's up axis and the world's up [rad]."""
    from ..conventions import rpy_to_matrix

    up = rows.up
    return np.array([np.arccos(np.clip(up @ rpy_to_matrix(r) @ up, -1.0, 1.0)) for r in rows.base_rpy])


def body_motion(result) -> Figure:
    """Body motion against time: position, attitude, height and tilt with their bounds, velocities.

    Returns
    -------
    Figure
        6 axes: position (x, y, z) [m], roll-pitch-yaw [rad], height along
        ``up`` [m] with the height interval, tilt [rad] with the attitude
        bound, velocity [m/s], angular velocity [rad/s]; one legend.
    """
    rows = plot_rows(result)
    b = bounds(result)
    fig = _figure(10.0, 7.0)
    axes = fig.subplots(3, 2, sharex=True).ravel()
    height = rows.base_position @ rows.up
    panels = ((rows.base_position, "position [m]", "xyz"), (rows.base_rpy, "attitude (URDF rpy) [rad]",
                                                               ("roll", "pitch", "yaw")),
              (height[:, None], "height along up [m]", ("height",)),
              (tilt(rows)[:, None], "tilt |angle(body up, up)| [rad]", ("tilt",)),
              (rows.base_velocity, "velocity [m/s]", ("v_x", "v_y", "v_z")),
              (rows.base_angular_velocity, "angular velocity [rad/s]", ("w_x", "w_y", "w_z")))
    for ax, (data, name, labels) in zip(axes, panels):
        for i in range(data.shape[1]):
            ax.plot(*broken(rows.time, data[:, i]), color=f"C{i}" if data.shape[1] > 1 else "k", lw=1.2,
                    label=labels[i])
        ax.set_title(name, fontsize=9)
        ax.tick_params(labelsize=7)
        ax.grid(lw=0.4, alpha=0.5)
        _time_axis(ax, result)
    if isinstance(b.get("body_height"), (list, tuple)) and len(b["body_height"]) == 2:
        for v in b["body_height"]:
            axes[2].axhline(float(v), label="height bound", **_BOUND)
    if b.get("attitude") is not None:
        axes[3].axhline(float(b["attitude"]), label="tilt bound", **_BOUND)
        axes[3].set_ylim(0.0, 1.1 * max(float(b["attitude"]), float(np.nanmax(tilt(rows), initial=0.0))))
    for ax in axes[4:]:
        ax.set_xlabel("time [s]")
    handles = [Line2D([], [], color=f"C{i}", lw=1.2, label=lab) for i, lab in
               enumerate(("x / roll", "y / pitch", "z / yaw"))]
    handles += [Line2D([], [], color="k", lw=1.2, label="height, tilt"), Line2D([], [], label="bound", **_BOUND)]
    _legend(fig, handles)
    fig.suptitle(title(result, "body motion (world frame)"), fontsize=10)
    return fig


def cost_profile(result) -> Figure:
    """The optimal criterion J* against time, with the nominal program's J* when the summary holds it.

    Returns
    -------
    Figure
        One axes: J* of the result (broken at jumps) and, dashed, the nominal program's J* at the same
        instants (``summary["nominal"]["dense"]``, broken at jumps), or as dots at its nodes when the summary
        holds only those (``summary["nominal"]["cost_density"]``).
    """
    rows = plot_rows(result)
    fig = _figure(9.0, 3.4)
    ax = fig.add_subplot()
    ax.plot(*broken(rows.time, rows.cost_density, switches(rows)), color="C0", lw=1.4, label="J*")
    handles = [Line2D([], [], color="C0", lw=1.4, label="J* (this result)")]
    block = result.summary.get("nominal") if isinstance(result.summary.get("nominal"), dict) else {}
    nominal, dense = block.get("cost_density"), block.get("dense")
    if (isinstance(dense, dict) and isinstance(dense.get("time"), list)
            and len(dense["time"]) == len(dense.get("cost_density") or ())):
        tn = np.array(dense["time"], dtype=float)
        Jn = np.array([np.nan if v is None else v for v in dense["cost_density"]], dtype=float)
        ax.plot(*broken(tn, Jn), color="0.35", ls="--", lw=1.0, label="J* nominal")
        handles.append(Line2D([], [], color="0.35", ls="--", lw=1.0, label="J* (nominal program)"))
    elif isinstance(nominal, list) and len(nominal) == result.n_nodes:
        Jn = np.array([np.nan if v is None else v for v in nominal], dtype=float)
        ax.plot(result.time, Jn, color="0.35", ls="none", marker=".", label="J* nominal")
        handles.append(Line2D([], [], color="0.35", ls="none", marker=".", label="J* (nominal program, at its nodes)"))
    ax.set_xlabel("time [s]")
    ax.set_ylabel("J*")
    ax.grid(lw=0.4, alpha=0.5)
    _time_axis(ax, result)
    _legend(fig, handles)
    ax.set_title(title(result, "optimal criterion J*"), fontsize=10)
    return fig


def _velocity_unit(joint) -> str:
    return "rad/s" if joint.revolute else "m/s"


def torque_speed(result) -> Figure:
    """Torque-speed operating points per joint: (dq, Q) over the plan, against its limits and a motor model.

    Parameters
    ----------
    result : Result

    Returns
    -------
    Figure
        N x 3 axes (row j: leg j, column i: joint i, body outwards), each with the joint's operating points
        ``(dq, Q)`` [rad/s or m/s, N m or N] over the plan at every instant (:func:`plot_rows`) as curves in
        time order, stance and swing in two colours (broken at jumps, and where the leg changes between
        them); the box of the velocity and effort limits ``|dq| <= velocity``, ``|Q| <= effort`` (dashed, its
        corners marked) and the linear motor model through ``(0, effort)`` and ``(velocity, 0)`` and its
        mirror in the third quadrant, the default motor model: a motor whose torque falls linearly from its
        stall torque to zero at its no-load speed (in the motoring quadrants, where ``Q dq > 0``); limits the
        machine does not give are not drawn. One legend.
    """
    machine, rows = result.machine, plot_rows(result)
    eff, vel = machine.limits("effort"), machine.limits("velocity")
    fig = _figure(10.0, 1.4 + 2.0 * machine.n_legs)
    axes = fig.subplots(machine.n_legs, 3, squeeze=False)
    colours = {True: "C0", False: "C1"}
    for j, leg in enumerate(machine.legs):
        st = rows.stance[:, j]
        cut = np.zeros(len(st), bool)
        cut[1:] = st[1:] != st[:-1]
        for i, joint in enumerate(leg.joints):
            ax = axes[j, i]
            dq, Q = rows.dq[:, j, i], rows.gdf[:, j, i]
            for stance in (True, False):
                sel = st == stance
                if not np.any(sel):
                    continue
                xy = np.where(sel[:, None], np.stack([dq, Q], axis=1), np.nan)
                t, xy = broken(rows.time, xy, cut)
                ax.plot(xy[:, 0], xy[:, 1], color=colours[stance], lw=0.9, marker=".", ms=2.5)
            E, V = eff[j, i], vel[j, i]
            xmax = float(np.nanmax(np.abs(dq), initial=0.0))
            ymax = float(np.nanmax(np.abs(Q), initial=0.0))
            if np.isfinite(E) and np.isfinite(V):
                ax.plot([-V, V, V, -V, -V], [-E, -E, E, E, -E], **_BOUND)
                ax.plot([-V, V, V, -V], [-E, -E, E, E], ls="none", marker="s", ms=3.5, color="C3")
                ax.plot([0, V], [E, 0], color="0.25", ls="-.", lw=1.0)
                ax.plot([0, -V], [-E, 0], color="0.25", ls="-.", lw=1.0)
            elif np.isfinite(E):
                for sign in (1, -1):
                    ax.axhline(sign * E, **_BOUND)
            elif np.isfinite(V):
                for sign in (1, -1):
                    ax.axvline(sign * V, **_BOUND)
            xl = max(xmax, V if np.isfinite(V) else 0.0) * 1.08 or 1.0
            yl = max(ymax, E if np.isfinite(E) else 0.0) * 1.08 or 1.0
            ax.set_xlim(-xl, xl)
            ax.set_ylim(-yl, yl)
            ax.axhline(0.0, color="0.6", lw=0.5, zorder=0)
            ax.axvline(0.0, color="0.6", lw=0.5, zorder=0)
            ax.set_title(joint.name, fontsize=8)
            ax.tick_params(labelsize=7)
            ax.grid(lw=0.4, alpha=0.5)
            if i == 0:
                ax.set_ylabel(f"Q [{_unit(joint)}]", fontsize=8)
            if j == machine.n_legs - 1:
                ax.set_xlabel(f"dq [{_velocity_unit(joint)}]", fontsize=8)
    handles = [Line2D([], [], color="C0", lw=0.9, marker=".", label="stance"),
               Line2D([], [], color="C1", lw=0.9, marker=".", label="swing"),
               Line2D([], [], marker="s", ms=3.5, label="velocity and effort limits (box corners)", **_BOUND),
               Line2D([], [], color="0.25", ls="-.", lw=1.0,
                      label="linear motor model through (0, effort) and (velocity, 0)")]
    _legend(fig, handles)
    fig.suptitle(title(result, "torque-speed operating points (dq, Q)"), fontsize=10)
    return fig


#: Names of the plotting functions written by :func:`save_all` (also the file stems).
PLOTS = ("force_profiles", "foot_reactions", "gait_diagram", "body_motion", "cost_profile", "torque_speed")


def save_all(result, directory, *, dpi: int = DPI, fmt: str = "png") -> list:
    """Write every plot as ``<directory>/<name>.<fmt>`` (each file atomically).

    Parameters
    ----------
    result : Result
    directory : str or Path
        Created if missing.
    dpi : int
        Resolution of PNG files (and of raster parts of SVG/PDF).
    fmt : {"png", "svg", "pdf"}

    Returns
    -------
    list of Path
        In the order of :data:`PLOTS`.

    Notes
    -----
    The files carry no date, so that the same result gives the same bytes.
    """
    if fmt not in FORMATS:
        raise ValueError(f"fmt must be one of {FORMATS}, got {fmt!r}")
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    meta = {"png": None, "svg": {"Date": None}, "pdf": {"CreationDate": None}}[fmt]
    paths = []
    for name in PLOTS:
        fig = globals()[name](result)  # looked up at call time
        path = directory / f"{name}.{fmt}"
        tmp = directory / f".{path.name}.{uuid.uuid4().hex[:8]}.part"
        try:
            with rc_context({"svg.hashsalt": "gaitopt"}):  # fixed SVG ids: the same result, the same bytes
                fig.savefig(tmp, dpi=dpi, format=fmt, metadata=meta)
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        paths.append(path)
    return paths
