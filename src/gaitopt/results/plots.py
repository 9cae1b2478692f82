"""Plots of a :class:`gaitopt.results.result.Result`.

Every function takes a Result and returns a :class:`matplotlib.figure.Figure`
built without pyplot (no global state, no window); the figures render with the
Agg canvas. :func:`save_all` writes them all as PNG files.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

__all__ = ["force_profiles", "foot_reactions", "gait_diagram", "body_motion", "cost_profile", "save_all",
           "PLOTS", "DPI"]

#: Resolution of the PNG files [dots per inch].
DPI = 100
_STANCE = dict(color="0.5", alpha=0.15, linewidth=0)


def _figure(width, height) -> Figure:
    fig = Figure(figsize=(width, height), layout="constrained")
    FigureCanvasAgg(fig)
    return fig


def _shade_stance(ax, result, j):
    for k, (a, b) in enumerate(result.stance_intervals(j)):
        ax.axvspan(a, b, label="stance" if k == 0 else None, **_STANCE)


def _unit(joint) -> str:
    return "N m" if joint.revolute else "N"


def force_profiles(result) -> Figure:
    """GDF against time: one subplot per leg with its three joints, stance shaded.

    Parameters
    ----------
    result : Result

    Returns
    -------
    Figure
        N axes (legs in the machine's order), 3 lines each, labelled
        ``"<joint> [N m]"`` (revolute) or ``"<joint> [N]"`` (prismatic).
    """
    machine = result.machine
    fig = _figure(9.0, 1.0 + 1.35 * machine.n_legs)
    axes = fig.subplots(machine.n_legs, 1, sharex=True, squeeze=False)[:, 0]
    for j, (ax, leg) in enumerate(zip(axes, machine.legs)):
        _shade_stance(ax, result, j)
        for i, joint in enumerate(leg.joints):
            ax.plot(result.time, result.gdf[:, j, i], label=f"{joint.name} [{_unit(joint)}]", lw=1.2)
        units = sorted({_unit(jt) for jt in leg.joints})
        ax.set_ylabel(f"{leg.name}\nGDF [{', '.join(units)}]", fontsize=8)
        ax.axhline(0.0, color="0.6", lw=0.5, zorder=0)
        ax.legend(fontsize=7, loc="center left", bbox_to_anchor=(1.01, 0.5), frameon=False)
        ax.tick_params(labelsize=7)
    axes[-1].set_xlabel("time [s]")
    fig.suptitle(f"{machine.name}: joint driving forces")
    return fig


def foot_reactions(result) -> Figure:
    """Ground reactions per leg and friction-cone usage.

    Left column: normal force ``F . up`` and tangential magnitude [N]. Right
    column: ``|F_t| / (mu F_n)`` with the cone limit 1.0 (two lines), or, when
    the result has no ``mu``, the friction coefficient needed ``|F_t| / F_n``
    (one line). Swing intervals are blank (NaN); stance is shaded.

    Returns
    -------
    Figure
        2N axes, row j = leg j.
    """
    machine = result.machine
    fn, ft = result.normal_force, result.tangential_force
    if result.mu is not None:
        usage, ulabel = result.friction_usage(), f"|F_t| / (mu F_n), mu = {result.mu:g}"
    else:
        with np.errstate(divide="ignore", invalid="ignore"):
            usage = np.where(result.stance, np.where(fn > 0, ft / np.where(fn > 0, fn, 1.0), np.inf), np.nan)
        ulabel = "needed mu = |F_t| / F_n"
    usage = np.where(np.isinf(usage), np.nan, usage)  # F_n <= 0: off the chart (gap in the line)
    fig = _figure(9.0, 1.0 + 1.35 * machine.n_legs)
    axes = fig.subplots(machine.n_legs, 2, sharex=True, squeeze=False)
    for j, leg in enumerate(machine.legs):
        left, right = axes[j]
        for ax in (left, right):
            _shade_stance(ax, result, j)
            ax.tick_params(labelsize=7)
        left.plot(result.time, fn[:, j], label="normal F_n", lw=1.2)
        left.plot(result.time, ft[:, j], label="tangential |F_t|", lw=1.2)
        left.set_ylabel(f"{leg.name}\nforce [N]", fontsize=8)
        right.plot(result.time, usage[:, j], color="C2", lw=1.2, label=ulabel)
        if result.mu is not None:
            right.axhline(1.0, color="C3", ls="--", lw=1.0, label="cone limit")
            right.set_ylim(0.0, max(1.1, float(np.nanmax(usage[:, j], initial=0.0)) * 1.05))
        right.set_ylabel("friction usage", fontsize=8)
        if j == 0:
            left.legend(fontsize=7, loc="upper right", framealpha=0.6)
            right.legend(fontsize=7, loc="upper right", framealpha=0.6)
    for ax in axes[-1]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{machine.name}: foot reactions and friction cone")
    return fig


def gait_diagram(result) -> Figure:
    """Stance bars per leg against time (the first leg on top).

    Returns
    -------
    Figure
        One axes with one bar collection per leg.
    """
    machine = result.machine
    fig = _figure(8.0, 0.8 + 0.35 * machine.n_legs)
    ax = fig.add_subplot()
    n = machine.n_legs
    for j in range(n):
        spans = [(a, b - a) for a, b in result.stance_intervals(j)]
        ax.broken_barh(spans, (n - 1 - j - 0.35, 0.7), facecolors="C0")
    ax.set_yticks(range(n), labels=list(reversed(machine.leg_names)))
    ax.set_ylim(-0.6, n - 0.4)
    ax.set_xlim(result.time[0], result.time[-1] if result.duration > 0 else result.time[0] + 1.0)
    ax.set_xlabel("time [s]")
    ax.set_title(f"{machine.name}: gait diagram (bars = stance)")
    ax.grid(axis="x", lw=0.4, alpha=0.5)
    return fig


def body_motion(result) -> Figure:
    """Body position, roll-pitch-yaw, velocity and angular velocity against time.

    Returns
    -------
    Figure
        4 axes, 3 lines each (world-frame components x, y, z; roll, pitch, yaw).
    """
    fig = _figure(9.0, 5.5)
    axes = fig.subplots(2, 2, sharex=True).ravel()
    panels = ((result.base_position, ("x", "y", "z"), "position [m]"),
              (result.base_rpy, ("roll", "pitch", "yaw"), "attitude (URDF rpy) [rad]"),
              (result.base_velocity, ("v_x", "v_y", "v_z"), "velocity [m/s]"),
              (result.base_angular_velocity, ("w_x", "w_y", "w_z"), "angular velocity [rad/s]"))
    for ax, (data, labels, title) in zip(axes, panels):
        for i, lab in enumerate(labels):
            ax.plot(result.time, data[:, i], label=lab, lw=1.2)
        ax.set_title(title, fontsize=9)
        ax.legend(fontsize=7, loc="best", framealpha=0.6)
        ax.tick_params(labelsize=7)
        ax.grid(lw=0.4, alpha=0.5)
    for ax in axes[2:]:
        ax.set_xlabel("time [s]")
    fig.suptitle(f"{result.machine.name}: body motion (world frame)")
    return fig


def cost_profile(result) -> Figure:
    """The optimal criterion J* against time, with its integral in the title.

    Returns
    -------
    Figure
        One axes with one line.
    """
    fig = _figure(8.0, 3.0)
    ax = fig.add_subplot()
    ax.plot(result.time, result.cost_density, color="C0", lw=1.4)
    ax.set_xlabel("time [s]")
    ax.set_ylabel("J*")
    ax.grid(lw=0.4, alpha=0.5)
    ax.set_title(f"{result.machine.name}: optimal criterion, integral of J* dt = {result.integral_J():.6g}")
    return fig


#: Names of the plotting functions written by :func:`save_all` (also the PNG file stems).
PLOTS = ("force_profiles", "foot_reactions", "gait_diagram", "body_motion", "cost_profile")


def save_all(result, directory, *, dpi: int = DPI) -> list:
    """Write every plot as ``<directory>/<name>.png``.

    Parameters
    ----------
    result : Result
    directory : str or Path
        Created if missing.
    dpi : int

    Returns
    -------
    list of Path
        In the order of :data:`PLOTS`.
    """
    directory = Path(directory)
    directory.mkdir(parents=True, exist_ok=True)
    paths = []
    for name in PLOTS:
        fig = globals()[name](result)  # looked up at call time
        path = directory / f"{name}.png"
        fig.savefig(path, dpi=dpi)
        paths.append(path)
    return paths
