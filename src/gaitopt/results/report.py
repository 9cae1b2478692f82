"""The outputs of a result folder besides its data: plots, animation and ``report.html``.

:func:`write_outputs` writes them all (it is what :meth:`Result.save` and
``gaitopt plot`` call); :func:`report_html` builds the report: one
self-contained HTML file (no network, no external files needed) with the
summary table, the constraints the solution reaches or violates, every plot
and the animation embedded as base64 data, and relative links to the data
files. Nothing in it depends on the clock, so the same result gives the same bytes.
"""
from __future__ import annotations

import base64
import html
import io
import math
import os
import uuid
from pathlib import Path

import numpy as np

from . import plots as plotting

__all__ = ["write_outputs", "report_html", "bounds_reached", "figure_rows", "joint_table", "REPORT_FILE"]

REPORT_FILE = "report.html"
GIF_FILE = "animation.gif"


def write_outputs(result, directory, *, fmt: str = "png", dpi: int = plotting.DPI, fps: int = 20,
                  width: int = 800, view: str = "3d", animation: bool = True, report: bool = True) -> list:
    """Write the plots, ``animation.gif`` and ``report.html`` of ``result`` into ``directory``.

    Parameters
    ----------
    result : Result
    directory : str or Path
    fmt : {"png", "svg", "pdf"}
        Format of the plot files.
    dpi : int
        Resolution of the plot files and of the animation [dots per inch].
    fps, width : int
        Frame rate [1/s] and width [pixels] of the animation.
    view : {"3d", "side", "top"}
        Camera of the animation.
    animation, report : bool
        Write ``animation.gif`` / ``report.html``.

    Returns
    -------
    list of Path
        Plot files in the order of :data:`gaitopt.results.plots.PLOTS`, then the GIF and the report.
    """
    from .animation import stick_figure_gif

    directory = Path(directory)
    paths = plotting.save_all(result, directory, dpi=dpi, fmt=fmt)
    gif = None
    if animation:
        gif = stick_figure_gif(result, directory / GIF_FILE, fps=fps, width=width, view=view)
        paths.append(gif)
    elif (directory / GIF_FILE).is_file():
        gif = directory / GIF_FILE
    if report:  # PNG plot files are embedded as they are: each figure is drawn once
        images = dict(zip(plotting.PLOTS, (p.read_bytes() for p in paths))) if fmt == "png" else None
        text = report_html(result, gif=gif, images=images)
        path = directory / REPORT_FILE
        tmp = directory / f".{REPORT_FILE}.{uuid.uuid4().hex[:8]}.part"
        try:
            tmp.write_text(text, encoding="utf-8")
            os.replace(tmp, path)
        finally:
            tmp.unlink(missing_ok=True)
        paths.append(path)
    return paths


def _friction_text(w: dict, f: dict | None) -> str:
    """The headline's friction row: the usage, or for a pulling foot (usage infinite) its normal force."""
    if math.isfinite(w["value"]):
        return f"{w['value']:.3f} (leg {w['leg']}, t = {w['time']:.3g} s)"
    fn = w.get("normal_force", f["value"] if f and f["leg"] == w["leg"] else None)
    pull = f"{fn:.3g}" if fn is not None and fn < 0 else "< 0"
    return f"leg {w['leg']} pulls, F_n = {pull} N (t = {w['time']:.3g} s): outside every friction cone"


def _joint_limits(result, add, what: str, limit: str, series: str, units: tuple) -> None:
    """``add`` the ``|result.<series>|`` of every joint with a finite ``joint.<limit>`` against it; ``units``:
    (revolute, prismatic)."""
    for j, leg in enumerate(result.machine.legs):
        for i, joint in enumerate(leg.joints):
            bound = getattr(joint, limit)
            if bound is not None and np.isfinite(bound):
                add(what, joint.name, np.abs(getattr(result, series)[:, j, i]), bound,
                    units[0] if joint.revolute else units[1])


def bounds_reached(result, rel: float = 0.01, rows=None, allow: float = 1e-6) -> list:
    """The constraints the result reaches (within ``rel`` of the bound) or violates.

    Parameters
    ----------
    result : Result
    rel : float
        Relative distance to a bound that counts as reaching it.
    rows : Result, optional
        The rows to judge (default: those of ``result``); ``report.html`` passes the plan at every instant
        (:func:`gaitopt.results.plots.plot_rows`).
    allow : float
        Relative excess past a bound (of ``|bound|``, or 1 for a bound 0) that is not a violation: 1e-6 at
        the NLP's points; ``report.html`` passes the dense check's tolerance for the plan between them.

    Returns
    -------
    list of dict
        ``what``, ``leg`` (or joint, or ""), ``time`` [s], ``value``, ``bound``
        and ``unit``, the worst instant of each constraint and leg; ``status``
        is ``"violated"`` (past the bound by more than ``allow``), ``"within tolerance"`` (past it, by less)
        or ``"active"``.
    """
    out = []
    b = plotting.bounds(result)
    result = result if rows is None else rows

    def add(what, who, values, bound, unit, upper=True):
        v = np.asarray(values, dtype=float)
        if not np.any(np.isfinite(v)):
            return
        k = int(np.nanargmax(v) if upper else np.nanargmin(v))
        x = float(v[k])
        slack = (bound - x) if upper else (x - bound)
        if slack <= rel * max(abs(bound), 1e-12):
            out.append({"what": what, "who": who, "time": float(result.time[k]), "value": x, "bound": float(bound),
                        "unit": unit, "status": "violated" if slack < -allow * (abs(bound) or 1.0) else
                        "within tolerance" if slack < -1e-6 * max(abs(bound), 1.0) else "active"})

    names = result.machine.leg_names
    if result.mu is not None:
        u = result.friction_usage()
        for j, leg in enumerate(names):
            add("friction-cone usage", leg, u[:, j], 1.0, "")
    if b.get("min_normal_force") is not None:
        fn = np.where(result.stance, result.normal_force, np.nan)
        for j, leg in enumerate(names):
            add("normal force", leg, fn[:, j], float(b["min_normal_force"]), "N", upper=False)
    if b.get("effort_limits", True):
        _joint_limits(result, add, "effort", "effort", "gdf", ("N m", "N"))
    if isinstance(b.get("body_height"), (list, tuple)) and len(b["body_height"]) == 2:
        h = result.base_position @ result.up
        add("body height (max)", "", h, float(b["body_height"][1]), "m")
        add("body height (min)", "", h, float(b["body_height"][0]), "m", upper=False)
    if b.get("velocity_limits", True):
        _joint_limits(result, add, "joint velocity", "velocity", "dq", ("rad/s", "m/s"))
    if b.get("attitude") is not None:
        add("body tilt", "", plotting.tilt(result), float(b["attitude"]), "rad")
    return out


def _b64(data: bytes) -> str:
    return base64.b64encode(data).decode("ascii")


def _figure_png(fig, dpi=110) -> bytes:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=dpi, metadata={"Software": None})
    return buf.getvalue()


def _fmt(v) -> str:
    if v is None:
        return "-"
    if isinstance(v, bool):
        return "yes" if v else "no"
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


def _table(rows, header=None, cls="") -> str:
    e = html.escape
    out = [f'<table class="{cls}">']
    if header:
        out.append("<tr>" + "".join(f"<th>{e(str(h))}</th>" for h in header) + "</tr>")
    for r in rows:
        out.append("<tr>" + "".join(f"<td>{e(_fmt(c))}</td>" for c in r) + "</tr>")
    out.append("</table>")
    return "\n".join(out)


_CSS = """
body { font-family: system-ui, -apple-system, 'Segoe UI', Roboto, sans-serif; margin: 2em auto; max-width: 1150px;
       color: #222; padding: 0 1em; }
h1 { font-size: 1.6em; margin-bottom: 0.1em; } h2 { font-size: 1.25em; border-bottom: 1px solid #ccc; }
.sub { color: #555; margin-top: 0; }
table { border-collapse: collapse; margin: 0.5em 0 1em 0; font-size: 0.9em; }
td, th { border: 1px solid #ddd; padding: 3px 8px; text-align: left; }
th { background: #f3f3f3; }
table.kv td:first-child { font-weight: 600; background: #fafafa; }
.violated { color: #b00; font-weight: 600; } .ok { color: #070; }
figure { margin: 1em 0; } figure img { max-width: 100%; border: 1px solid #eee; }
figcaption { color: #555; font-size: 0.9em; }
nav a { margin-right: 1em; }
"""


def _where(figs) -> str:
    if figs.source == "dense":
        return (f"{figs.instants} instants: {figs.per_interval} per shooting interval, both sides of every node "
                "and stance switch")
    return f"{figs.instants} rows"


def _scope(figs) -> str:
    if figs.source == "dense":
        return f"Every figure is of the plan at every instant ({_where(figs)}), not of its nodes alone."
    why = "it carries no plan to evaluate between them" if figs.source == "rows" else figs.source[len("rows ("):-1]
    return f"The figures are of the result's {figs.instants} rows ({why})."


def _value(v, digits=4, unit=""):
    return "-" if v is None else f"{v:.{digits}g}" + (f" {unit}" if unit else "")


def figure_rows(result, figs=None) -> list:
    """``[(label, text), ...]``: the plan's headline figures as the solve table and ``report.html`` show them
    (the integral of J* with its change against the nominal program, the optimiser's quadrature labelled as
    such, friction, normal force, work, power, Joule figure, distance, cost of transport)."""
    figs = result.figures() if figs is None else figs
    s = result.summary if isinstance(result.summary, dict) else {}
    nominal = s.get("nominal") if isinstance(s.get("nominal"), dict) else {}
    solver = s.get("solver") if isinstance(s.get("solver"), dict) else {}
    J, Jn = figs.integral_J, nominal.get("integral_J")
    notes = ["the plan at every instant"] if figs.source == "dense" else []
    if isinstance(Jn, (int, float)) and Jn and nominal.get("source") == "dense" == figs.source:
        notes.append(f"nominal program {Jn:.6g}, {100 * (J / Jn - 1):+.2f} %")
    rows = [("integral of J*", f"{J:.6g}" + (f" ({'; '.join(notes)})" if notes else ""))]
    Jq, Jqn = figs.integral_J_quadrature, solver.get("nominal_integral_J")
    if Jq is not None:
        text = f"{Jq:.6g}"
        if isinstance(Jqn, (int, float)) and Jqn:
            text += f" (nominal program {Jqn:.6g}, {100 * (Jq / Jqn - 1):+.2f} %)"
        rows.append(("optimiser's quadrature of J*", text))
    w, f = figs.worst_friction_usage, figs.min_normal_force
    if w:
        rows.append(("worst friction-cone usage", _friction_text(w, f)))
    if f:
        rows.append(("min normal force", f"{f['value']:.4g} N (leg {f['leg']}, t = {f['time']:.3g} s)"))
    rows += [("positive mechanical work", f"{figs.positive_work:.4g} J per cycle (sum over the joints of "
                                          "∫ max(Q dq, 0) dt)"),
             ("mean positive power", f"{figs.mean_positive_power_total:.4g} W (peak {figs.peak_positive_power:.4g} W)"),
             ("Joule figure ∫ Σ k Q² dt", f"{figs.joule:.6g} (all legs, stance and swing; k the plan's weights)"),
             ("distance along the ground", f"{figs.distance:.4g} m"),
             ("cost of transport", "-" if figs.cost_of_transport is None else
              f"{figs.cost_of_transport:.4g} (positive work / (M |g| distance))")]
    return rows


def joint_table(result, figs=None) -> list:
    """A header and one row per joint (by name, legs in order): peak |Q| and its instant, RMS Q, peak |dq|,
    peak and mean positive power, positive work per cycle, motor usage; the units in the header (N m and
    rad/s for revolute joints, N and m/s for prismatic ones), the cells numbers as text."""
    figs = result.figures() if figs is None else figs
    kinds = {j.revolute for leg in result.machine.legs for j in leg.joints}
    force = "N m" if kinds == {True} else "N" if kinds == {False} else "N m or N"
    rate = "rad/s" if kinds == {True} else "m/s" if kinds == {False} else "rad/s or m/s"
    out = [["joint", f"peak |Q| [{force}]", "at t [s]", f"RMS Q [{force}]", f"peak |dq| [{rate}]",
            "peak Q dq [W]", "mean max(Q dq, 0) [W]", "positive work [J/cycle]", "motor usage"]]
    for n in result.machine.joint_names:
        out.append([n, _value(figs.peak_gdf[n]), f"{figs.peak_gdf_time[n]:.3g}", _value(figs.rms_gdf[n]),
                    _value(figs.peak_dq[n]), _value(figs.peak_power[n]), _value(figs.mean_positive_power[n]),
                    _value(figs.positive_work_by_joint[n]), _value(figs.motor_usage[n], 3)])
    return out


def report_html(result, *, gif=None, images=None) -> str:
    """The HTML text of ``report.html`` (self-contained; see the module docstring).

    Parameters
    ----------
    result : Result
    gif : str or Path, optional
        An animation to embed.
    images : dict of str to bytes, optional
        PNG images of the plots by name (:data:`gaitopt.results.plots.PLOTS`), e.g. the plot files just
        written; a plot not in it is drawn here (at 110 dpi).

    Returns
    -------
    str
    """
    e = html.escape
    s = result.summary if isinstance(result.summary, dict) else {}
    problem = s.get("problem", {}) if isinstance(s.get("problem"), dict) else {}
    tables = problem.get("tables", {}) if isinstance(problem.get("tables"), dict) else {}
    gait = tables.get("gait", {}) if isinstance(tables.get("gait"), dict) else {}
    solver = s.get("solver", {}) if isinstance(s.get("solver"), dict) else {}
    name = problem.get("name") or result.machine.name
    m = result.machine

    rows = [("problem", name), ("description", tables.get("description")), ("problem file", problem.get("file")),
            ("machine", f"{m.name}: {m.n_legs} legs ({', '.join(m.leg_names)}), {m.total_mass:.4g} kg"),
            ("gait", gait.get("pattern", "custom table" if ("phases" in gait or "offsets" in gait) else None)),
            ("speed", f"{gait['speed']:g} m/s" if "speed" in gait else None),
            ("step length", f"{gait['step_length']:g} m" if "step_length" in gait else None),
            ("cycle time", f"{gait['cycle_time']:g} s" if "cycle_time" in gait else None),
            ("duration", f"{result.duration:.4g} s, {result.n_nodes} nodes"),
            ("formulation", s.get("formulation")),
            ("solver status", solver.get("status")), ("iterations", solver.get("iterations"))]
    figs = result.figures()
    rows += figure_rows(result, figs)
    rows = [r for r in rows if r[1] is not None]
    joint_rows = joint_table(result, figs)

    tol = (s.get("dense_check") or {}).get("tol") if isinstance(s.get("dense_check"), dict) else None
    tol = float(tol) if isinstance(tol, (int, float)) and not isinstance(tol, bool) else 0.01
    reached = bounds_reached(result, rows=plotting.plot_rows(result), allow=max(tol, 1e-6))
    listed = [v for v in (s.get("violations") or []) if isinstance(v, dict)]
    parts = [f"<!DOCTYPE html>\n<html lang=\"en\">\n<head>\n<meta charset=\"utf-8\">\n"
             f"<title>{e(name)}: gaitopt result</title>\n<style>{_CSS}</style>\n</head>\n<body>",
             f"<h1>{e(name)}</h1>",
             f"<p class=\"sub\">{e(str(tables.get('description') or ''))}</p>",
             "<nav><a href=\"#summary\">summary</a><a href=\"#constraints\">constraints</a>"
             "<a href=\"#plots\">plots</a><a href=\"#animation\">animation</a><a href=\"#files\">files</a></nav>",
             "<h2 id=\"summary\">Summary</h2>", _table(rows, cls="kv"),
             f"<p>{e(_scope(figs))}</p>",
             "<h3>Actuators: driving forces, rates and power per joint</h3>",
             _table(joint_rows[1:], joint_rows[0]),
             "<h2 id=\"constraints\">Constraints at or beyond their bounds</h2>"]
    if listed:
        keys = [k for k in ("what", "node", "time", "amount", "unit") if any(k in v for v in listed)]
        parts += ["<p class=\"violated\">The solver reported these violations:</p>",
                  _table([[v.get(k) for k in keys] for v in listed], keys)]
    if reached:
        parts.append(_table([[r["what"], r["who"], f"{r['time']:.4g}", f"{r['value']:.4g}", f"{r['bound']:.4g}",
                              r["unit"], r["status"]] for r in reached],
                            ["constraint", "leg / joint", "t [s]", "worst value", "bound", "unit", "status"]))
        parts.append("<p>Active: within 1 % of the bound at the worst instant of the plan; within tolerance: past "
                     f"it by less than the dense check's tolerance {tol:g} (relative); violated: beyond that.</p>")
    else:
        parts.append("<p class=\"ok\">No constraint is within 1 % of its bound at any instant of the plan.</p>")

    dense = s.get("dense_check") if isinstance(s.get("dense_check"), dict) else None
    if dense and isinstance(dense.get("items"), list):
        verdict = "holds" if dense.get("holds") else "FAILS"
        parts.append(f"<h3>Between the nodes</h3><p class=\"{'ok' if dense.get('holds') else 'violated'}\">"
                     f"The plan evaluated at {e(_fmt(dense.get('instants')))} instants "
                     f"({e(_fmt(dense.get('samples_per_interval')))} per interval and both sides of every node and stance "
                     f"switch) {verdict} within the relative tolerance {e(_fmt(dense.get('tol')))}.</p>")
        items = [it for it in dense["items"] if isinstance(it, dict)]
        parts.append(_table([[it.get("name"), it.get("where"), it.get("time"), it.get("value"), it.get("bound"),
                              it.get("unit"), "margin" if (it.get("excess") or 0) <= 0 else "excess",
                              abs(it.get("excess") or 0.0), "holds" if it.get("holds") else "VIOLATED"]
                             for it in items],
                            ["constraint", "where", "t [s]", "worst value", "bound", "unit", "", "by", "status"]))
    parts.append("<h2 id=\"plots\">Plots</h2>")
    captions = {"force_profiles": "Joint driving forces (GDF) per leg, effort limits dashed, stance shaded.",
                "foot_reactions": "Normal and tangential foot forces and friction-cone usage, bounds dashed.",
                "gait_diagram": "Stance (bars) and swing of every leg.",
                "body_motion": "Body position, attitude, height and tilt with their bounds, velocities.",
                "cost_profile": "The optimal criterion J* along the motion, and the nominal program's.",
                "torque_speed": "Operating points (dq, Q) of every joint over the plan, stance and swing apart, "
                                "in the box of its velocity and effort limits, with the linear motor model "
                                "through (0, effort) and (velocity, 0)."}
    images = images or {}
    for pname in plotting.PLOTS:
        png = images[pname] if pname in images else _figure_png(getattr(plotting, pname)(result))
        parts.append(f"<figure id=\"{pname}\"><img alt=\"{pname}\" src=\"data:image/png;base64,"
                     f"{_b64(png)}\"><figcaption>{e(captions.get(pname, pname))}</figcaption></figure>")
    parts.append("<h2 id=\"animation\">Animation</h2>")
    if gif is not None and Path(gif).is_file():
        parts.append(f"<figure><img alt=\"animation\" src=\"data:image/gif;base64,{_b64(Path(gif).read_bytes())}\">"
                     "<figcaption>Stick figure: leg colours and stance (filled) / swing (open) feet in the legend."
                     "</figcaption></figure>")
    else:
        parts.append("<p>No animation was written.</p>")
    parts += ["<h2 id=\"files\">Files</h2>",
              "<ul><li><a href=\"trajectory.csv\">trajectory.csv</a>: one row per node</li>"
              "<li><a href=\"summary.json\">summary.json</a>: the problem as solved, the solver's status</li></ul>",
              "</body>\n</html>\n"]
    return "\n".join(parts)
