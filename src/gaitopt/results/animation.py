"""A stick-figure GIF of a :class:`gaitopt.results.result.Result`, and the small forward kinematics it needs.

The kinematics follow the URDF convention of :mod:`gaitopt.conventions`: along
each leg ``T_child = T_parent @ T(origin_xyz, origin_rpy) @ motion(q)`` where a
revolute joint rotates about its axis (child frame) by q and a prismatic joint
translates along it by q; the foot is ``Leg.foot`` in the third link's frame.

The picture is a 3/4 perspective view in a display frame whose vertical is the
result's ``up`` and whose first axis is the horizontal direction of travel; the
ground (the plane through the world origin perpendicular to ``up``) is drawn as
a grid, stance feet as filled dots, swing feet as open circles, and a red arrow on the ground ahead of the
body points the way it travels (its displacement over a gait cycle about each frame).
"""
from __future__ import annotations

import os
from pathlib import Path

import numpy as np
from matplotlib.animation import PillowWriter
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure
import mpl_toolkits.mplot3d  # noqa: F401  (registers the 3-D projection)

from ..conventions import axis_angle, rpy_to_matrix

__all__ = ["link_frames", "skeleton", "stick_figure_gif"]

#: Points per leg in :func:`skeleton`: per joint its origin before and after the joint motion, then the foot.
POINTS_PER_LEG = 7


def _transform(R=None, p=None) -> np.ndarray:
    T = np.eye(4)
    if R is not None:
        T[:3, :3] = R
    if p is not None:
        T[:3, 3] = p
    return T


def _base(base_position, base_rotation) -> np.ndarray:
    R = np.asarray(base_rotation, dtype=float)
    return _transform(rpy_to_matrix(R) if R.shape == (3,) else R, np.asarray(base_position, dtype=float))


def link_frames(machine, base_position, base_rotation, q) -> np.ndarray:
    """World poses of every link frame.

    Parameters
    ----------
    machine : Machine
    base_position : (3,) m
    base_rotation : (3, 3) world-from-body matrix, or (3,) URDF roll-pitch-yaw [rad]
    q : (N, 3) rad or m

    Returns
    -------
    ndarray, shape (N, 3, 4, 4)
        Homogeneous transforms world-from-link, legs in the machine's order,
        links from the body outwards.
    """
    T0 = _base(base_position, base_rotation)
    q = np.asarray(q, dtype=float).reshape(machine.n_legs, 3)
    out = np.empty((machine.n_legs, 3, 4, 4))
    for j, leg in enumerate(machine.legs):
        T = T0
        for i, joint in enumerate(leg.joints):
            T = T @ _transform(joint.origin_rotation, joint.origin_xyz)
            if joint.revolute:
                T = T @ _transform(R=axis_angle(joint.axis_array, q[j, i]))
            else:
                T = T @ _transform(p=q[j, i] * joint.axis_array)
            out[j, i] = T
    return out


def skeleton(machine, base_position, base_rotation, q) -> np.ndarray:
    """Points of the stick figure of every leg, world frame [m].

    Returns
    -------
    ndarray, shape (N, 7, 3)
        Per leg: for each joint the child frame origin before and after the
        joint's motion (equal for revolute joints; a prismatic joint shows its
        stroke), then the foot point. Point 0 is the hip.
    """
    T0 = _base(base_position, base_rotation)
    frames = link_frames(machine, base_position, base_rotation, q)
    pts = np.empty((machine.n_legs, POINTS_PER_LEG, 3))
    for j, leg in enumerate(machine.legs):
        parent = T0
        for i, joint in enumerate(leg.joints):
            pts[j, 2 * i] = parent[:3, :3] @ np.asarray(joint.origin_xyz) + parent[:3, 3]
            pts[j, 2 * i + 1] = frames[j, i, :3, 3]
            parent = frames[j, i]
        pts[j, 6] = parent[:3, :3] @ leg.foot_array + parent[:3, 3]
    return pts


def _display_frame(result) -> np.ndarray:
    """Rows: horizontal travel direction, its left, up (world coordinates)."""
    up = result.up
    d = result.base_position[-1] - result.base_position[0]
    d = d - (d @ up) * up
    if np.linalg.norm(d) < 1e-9:
        d = np.eye(3)[int(np.argmin(np.abs(up)))]
        d = d - (d @ up) * up
    x = d / np.linalg.norm(d)
    return np.array([x, np.cross(up, x), up])


def _sample(result, n_frames):
    """Times and linearly interpolated base position, rpy and q at ``n_frames`` equal steps."""
    t = result.time
    if n_frames == 1 or result.duration <= 0:
        return t[:1], result.base_position[:1], result.base_rpy[:1], result.q[:1], result.stance[:1]
    ts = np.linspace(t[0], t[-1], n_frames)
    interp = lambda a: np.stack([np.interp(ts, t, col) for col in a.reshape(len(t), -1).T], axis=1)
    rpy = np.unwrap(result.base_rpy, axis=0)
    k = np.clip(np.searchsorted(t, ts, side="right") - 1, 0, len(t) - 1)
    return (ts, interp(result.base_position), interp(rpy),
            interp(result.q).reshape(n_frames, result.n_legs, 3), result.stance[k])


def _travel(result, ts, D) -> np.ndarray:
    """(F, 2) unit direction of travel in the display frame's ground plane at the frame times ``ts``: the
    body's displacement over one gait cycle centred on the instant (clipped to the horizon), so that the
    sway within a step does not turn the arrow; zeros where the body does not travel (a turn on the spot)."""
    t, p = result.time, result.base_position @ D.T
    gait = result.summary.get("problem", {}).get("tables", {}).get("gait", {}) \
        if isinstance(result.summary.get("problem"), dict) else {}
    cycle = gait.get("cycle_time") if isinstance(gait, dict) else None
    half = 0.5 * (float(cycle) if isinstance(cycle, (int, float)) and cycle > 0 else max(result.duration, 1e-9))
    out = np.zeros((len(ts), 2))
    for f, tf in enumerate(ts):
        a, b = max(t[0], tf - half), min(t[-1], tf + half)
        if b <= a:
            continue
        d = np.array([np.interp(b, t, p[:, i]) - np.interp(a, t, p[:, i]) for i in range(2)])
        if np.linalg.norm(d) > 1e-3 * (b - a):  # at least 1 mm/s: travelling
            out[f] = d / np.linalg.norm(d)
    return out


def _turning(result) -> bool:
    """Whether the body's heading changes by more than 0.05 rad over the horizon."""
    yaw = np.unwrap(result.base_rpy[:, 2])
    return bool(np.ptp(yaw) > 0.05) if len(yaw) else False


def _nice_step(span) -> float:
    raw = max(span, 1e-6) / 8
    mag = 10 ** np.floor(np.log10(raw))
    return float(mag * min((1, 2, 5, 10), key=lambda m: abs(m * mag - raw)))


#: Colour of the arrow of the direction of travel (none of the legs' C0..C9).
ARROW = "#e6007e"
#: Camera of each view: (elevation, azimuth) [deg] in the display frame (x = travel, z = up).
VIEWS = {"3d": (25.0, -60.0), "side": (0.0, -90.0), "top": (90.0, -90.0)}


def stick_figure_gif(result, path, *, fps: float = 20, max_frames: int = 240, width: int = 800,
                     height: int | None = None, dpi: int = 100, view: str = "3d", elev: float | None = None,
                     azim: float | None = None, size=None) -> Path:
    """Write a GIF of the machine walking as a stick figure.

    Frames are equally spaced in time (``duration * fps + 1`` of them, at most
    ``max_frames``; so a very long program plays faster than real time), with
    the body pose and joint positions interpolated linearly between nodes. The
    camera follows the body; the ground grid shows the travel. A legend names
    the colour of each leg and the markers of stance (filled) and swing (open) feet.

    Parameters
    ----------
    result : Result
    path : str or Path
        The ``.gif`` file; written through a temporary sibling, then renamed.
    fps : float
        Frames per second of the GIF.
    max_frames : int
        Cap on the number of frames (keeps the file small).
    width, height : int
        Size of the picture [pixels]; ``height`` defaults to 0.6 ``width``.
    dpi : int
        Dots per inch (scales the lines and the text relative to the picture).
    view : {"3d", "side", "top"}
        A 3-D perspective from the front left, or orthographic-like views from
        the side (travel to the right) or from above.
    elev, azim : float, optional
        Camera elevation and azimuth [deg], overriding ``view``.
    size : (float, float), optional
        Figure size [inch], overriding ``width`` and ``height``.

    Returns
    -------
    Path
    """
    if view not in VIEWS:
        raise ValueError(f"view must be one of {', '.join(VIEWS)}, got {view!r}")
    if size is None:
        size = (width / dpi, (height if height is not None else round(0.6 * width)) / dpi)
    elev = VIEWS[view][0] if elev is None else elev
    azim = VIEWS[view][1] if azim is None else azim
    path = Path(path)
    machine = result.machine
    n_frames = 1 if result.duration <= 0 else int(np.clip(round(result.duration * fps) + 1, 2, max_frames))
    ts, pos, rpy, q, stance = _sample(result, n_frames)
    D = _display_frame(result)
    pts = np.stack([skeleton(machine, pos[f], rpy[f], q[f]) for f in range(n_frames)]) @ D.T
    base = pos @ D.T
    order = _outline_order(machine, D)

    reach = float(np.max(np.abs(pts - base[:, None, None, :]))) * 1.15
    half = np.array([reach, reach])
    zlim = (min(float(pts[..., 2].min()), 0.0), max(float(pts[..., 2].max()), 0.2 * reach) * 1.05)

    fig, ax = _scene(size, view, elev, azim, half, zlim)
    ground = _Ground(ax, half)
    body, = ax.plot([], [], [], color="k", lw=2.0)
    legs = [ax.plot([], [], [], color=f"C{j % 10}", lw=2.0)[0] for j in range(result.n_legs)]
    arrow = _Arrow(ax, reach, head_up=abs(elev) < 30.0)
    travel = _travel(result, ts, D)
    feet_st, = ax.plot([], [], [], ls="", marker="o", ms=6, color="k")
    feet_sw, = ax.plot([], [], [], ls="", marker="o", ms=6, mfc="none", color="0.4")
    title = fig.suptitle("", fontsize=10)
    _legend(fig, machine)
    name = result.summary.get("problem", {}).get("name") if isinstance(result.summary.get("problem"), dict) else None
    label = f"{name} ({machine.name})" if name else machine.name

    def draw(f):
        P = pts[f]
        hips = P[order, 0]
        body.set_data_3d(hips[:, 0], hips[:, 1], hips[:, 2])
        for j, line in enumerate(legs):
            line.set_data_3d(P[j, :, 0], P[j, :, 1], P[j, :, 2])
        for line, mask in ((feet_st, stance[f]), (feet_sw, ~stance[f])):
            F = P[mask, -1]
            line.set_data_3d(F[:, 0], F[:, 1], F[:, 2])
        c = base[f, :2]
        ax.set_xlim(c[0] - half[0], c[0] + half[0])
        ax.set_ylim(c[1] - half[1], c[1] + half[1])
        ground.draw(c)
        u = travel[f]  # the arrow on the ground ahead of the body, along the direction of travel
        arrow.draw(c, u)
        title.set_text(f"{label}   t = {ts[f]:.2f} s" + ("" if np.any(u) else "   (turning on the spot)"
                                                         if _turning(result) else ""))

    _write_gif(fig, path, draw, n_frames, fps, dpi)
    return path


def _scene(size, view: str, elev: float, azim: float, half, zlim):
    """A figure (no pyplot) and its 3-D axes, without axes drawn, seen from ``elev``, ``azim`` (orthographic in
    the side and top views), ``half`` the half-widths of the view about the body and ``zlim`` its height."""
    fig = Figure(figsize=size, facecolor="white")
    FigureCanvasAgg(fig)
    fig.subplots_adjust(0, 0, 0.8, 0.92)
    ax = fig.add_subplot(projection="3d")
    ax.set_axis_off()
    ax.view_init(elev=elev, azim=azim)
    if view != "3d" and elev in (0.0, 90.0):
        ax.set_proj_type("ortho")
    ax.set_box_aspect((half[0], half[1], (zlim[1] - zlim[0]) / 2), zoom=1.3)
    ax.set_zlim(*zlim)
    return fig, ax


def _outline_order(machine, D) -> list:
    """The body outline: the indices of the hips ordered by angle about their centre in the body's horizontal
    plane (display frame ``D``), the first repeated at the end."""
    hips_body = skeleton(machine, np.zeros(3), np.eye(3), np.zeros((machine.n_legs, 3)))[:, 0] @ D.T
    c = hips_body.mean(axis=0)
    order = list(np.argsort(np.arctan2(hips_body[:, 1] - c[1], hips_body[:, 0] - c[0])))
    order.append(order[0])
    return order


class _Ground:
    """The ground grid: lines at multiples of ``step`` inside the current view (half-widths ``half`` about the
    body), redrawn every frame."""

    def __init__(self, ax, half):
        self.half = half
        self.step = _nice_step(2 * max(half))
        self.lines = [[ax.plot([], [], [], color="0.85", lw=0.6)[0] for _ in range(int(2 * h / self.step) + 2)]
                      for h in half]

    def draw(self, c) -> None:
        """The grid of the view centred on ``c`` (display frame, ground plane)."""
        half, step = self.half, self.step
        for d, lines in enumerate(self.lines):  # d = 0: lines of constant x
            e = 1 - d
            at = np.arange(np.ceil((c[d] - half[d]) / step), np.floor((c[d] + half[d]) / step) + 1) * step
            for n, line in enumerate(lines):
                if n >= len(at):
                    line.set_data_3d([], [], [])
                    continue
                xy = np.empty((2, 2))
                xy[:, d], xy[:, e] = at[n], (c[e] - half[e], c[e] + half[e])
                line.set_data_3d(xy[:, 0], xy[:, 1], [0.0, 0.0])


class _Arrow:
    """The arrow of the direction of travel on the ground ahead of the body: a shaft and the two strokes of its
    head, which stands up when seen from the side (``head_up``) and lies on the ground otherwise."""

    def __init__(self, ax, reach: float, head_up: bool):
        self.reach, self.head_up = reach, head_up
        self.lines = [ax.plot([], [], [], color=ARROW, lw=2.5, solid_capstyle="round")[0] for _ in range(3)]

    def draw(self, c, u) -> None:
        """The arrow ahead of ``c`` along the unit direction ``u`` (display frame, ground plane); none if ``u``
        is zero."""
        reach, head_up = self.reach, self.head_up
        if np.any(u):
            u3 = np.array([u[0], u[1], 0.0])
            side = np.array([0.0, 0.0, 1.0]) if head_up else np.array([-u[1], u[0], 0.0])
            ground = np.array([c[0], c[1], 0.1 * reach if head_up else 0.0])  # standing: just above the ground
            tail, tip = ground + 0.45 * reach * u3, ground + 0.9 * reach * u3
            wings = [tip - 0.12 * reach * (u3 + sgn * 0.6 * side) for sgn in (1, -1)]
            for line, (a, b) in zip(self.lines, ((tail, tip), (wings[0], tip), (wings[1], tip))):
                line.set_data_3d([a[0], b[0]], [a[1], b[1]], [a[2], b[2]])
        else:
            for line in self.lines:
                line.set_data_3d([], [], [])


def _legend(fig, machine) -> None:
    """The legend: the colour of each leg, the markers of stance and swing feet, the body and the arrow."""
    from matplotlib.lines import Line2D

    handles = [Line2D([], [], color=f"C{j % 10}", lw=2.0, label=name) for j, name in enumerate(machine.leg_names)]
    handles += [Line2D([], [], ls="", marker="o", ms=6, color="k", label="stance foot"),
                Line2D([], [], ls="", marker="o", ms=6, mfc="none", color="0.4", label="swing foot"),
                Line2D([], [], color="k", lw=2.0, label="body"),
                Line2D([], [], color=ARROW, lw=2.5, marker=">", ms=7, label="direction of travel")]
    fig.legend(handles=handles, loc="center right", fontsize=8, frameon=False)


def _write_gif(fig, path: Path, draw, n_frames: int, fps: float, dpi: int) -> None:
    """Write ``n_frames`` frames of ``fig`` (``draw(f)`` sets frame ``f``) as the GIF ``path``, through a
    temporary sibling renamed at the end."""
    tmp = path.with_name(f".{path.stem}.partial{path.suffix or '.gif'}")
    try:
        writer = PillowWriter(fps=fps)
        with writer.saving(fig, str(tmp), dpi):
            for f in range(n_frames):
                draw(f)
                writer.grab_frame()
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
