"""A design study of the hexapod's tripod: payload and speed, and the femur-to-tibia ratio at a fixed reach.

    python examples/design_study.py [--out results/design_study] [--nodes 3] [--workers 2]
                                    [--payloads 0 1 2 3] [--speeds 0.05 0.1 0.15] [--ratios 0.4 0.55 0.667 0.75 0.85]
    python examples/design_study.py --smallest --out DIR      # 2 payloads x 1 speed and 2 ratios (the test's)

Two sweeps of problems/hexapod_tripod.toml (gaitopt.sweep, resumable: run it again to finish an interrupted
study), at ``solver.nodes_per_phase = --nodes``:

1. ``machine.payload.mass`` (a point payload at the body's centre of mass) x ``gait.speed``;
2. the femur-to-tibia length ratio r at a fixed reach: ``machine.scale.femur`` and ``machine.scale.tibia``
   zipped so that femur + tibia = 0.10 + 0.15 = 0.25 m, femur = 0.25 r / (1 + r), at the file's 0.1 m/s and
   the nominal feet of the shipped machine (``gait.nominal_feet``: every design stands on the same footholds at
   the same body height; the segments keep their linear densities, so the leg's mass follows the ratio).

Each point reports (the plan at every instant, gaitopt.results.figures): the integral of J* over the cycle,
the peak |Q| and the RMS Q of the knee joints (the third, tibia joint of every leg; the largest of the six), and
the cost of transport (positive work / (M g distance)). It writes into --out (atomically):
``payload_speed.png``, ``femur_tibia_ratio.png``, ``summary.csv`` (one row per point) and the sweep folders
``sweeps/payload_speed/`` and ``sweeps/femur_tibia_ratio/`` (every point's result folder).
"""
from __future__ import annotations

import argparse
import csv
import io
import math
import os
import tempfile
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import gaitopt

ROOT = Path(__file__).resolve().parents[1]
PROBLEM = ROOT / "problems" / "hexapod_tripod.toml"
#: The columns of summary.csv, with their units.
COLUMNS = (("study", ""), ("point", ""), ("payload", "kg"), ("speed", "m/s"), ("femur_tibia_ratio", "1"),
           ("femur", "m"), ("tibia", "m"), ("total_mass", "kg"), ("status", ""), ("integral_J", "s"),
           ("peak_knee", "N m"), ("peak_knee_joint", ""), ("rms_knee", "N m"), ("rms_knee_joint", ""),
           ("cost_of_transport", "1"), ("positive_work", "J per cycle"), ("iterations", ""))
SMALLEST = {"payloads": [0.0, 3.0], "speeds": [0.1], "ratios": [0.5, 1.0], "nodes": 2}


def segment_lengths(machine) -> tuple:
    """(femur, tibia) [m] of the machine's first leg: the tibia joint's offset and the foot's, in their links."""
    leg = machine.legs[0]
    return float(np.linalg.norm(leg.joints[2].origin_xyz)), float(np.linalg.norm(leg.foot))


def ratio_scales(ratio: float, femur: float, tibia: float) -> tuple:
    """The femur and tibia scales giving ``femur' / tibia' = ratio`` with ``femur' + tibia' = femur + tibia``."""
    reach = femur + tibia
    return round(reach * ratio / (1 + ratio) / femur, 12), round(reach / (1 + ratio) / tibia, 12)


def knee(row: dict, knees: list, figure: str) -> tuple:
    """The largest ``figure`` (``peak_gdf`` or ``rms_gdf``) of the knee joints in a sweep row, and its joint."""
    vals = {j: row.get(f"{figure}_{j}") for j in knees}
    vals = {j: v for j, v in vals.items() if isinstance(v, (int, float)) and math.isfinite(v)}
    if not vals:
        return math.nan, ""
    j = max(vals, key=vals.get)
    return vals[j], j


def _rows(study, result, knees, femur, tibia, fixed) -> list:
    out = []
    for r in result.rows:
        solved = r["status_kind"] == "solved"
        sf, st = r.get("machine.scale.femur", 1.0), r.get("machine.scale.tibia", 1.0)
        mass = gaitopt.load_result(result.directory / r["point"]).machine.total_mass if solved else math.nan
        pk, pj = knee(r, knees, "peak_gdf")
        rk, rj = knee(r, knees, "rms_gdf")
        out.append({"study": study, "point": r["point"], "payload": r.get("machine.payload.mass", fixed["payload"]),
                    "speed": r.get("gait.speed", fixed["speed"]), "femur_tibia_ratio": sf * femur / (st * tibia),
                    "femur": sf * femur, "tibia": st * tibia, "total_mass": mass,
                    "status": r["status"] if solved else f"failed: {r['status']}",
                    "integral_J": r.get("integral_J") if solved else math.nan, "peak_knee": pk,
                    "peak_knee_joint": pj, "rms_knee": rk, "rms_knee_joint": rj,
                    "cost_of_transport": r.get("cost_of_transport") if solved else math.nan,
                    "positive_work": r.get("positive_work") if solved else math.nan,
                    "iterations": r.get("iterations")})
    return out


def _write_atomic(path: Path, data: bytes) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(dir=path.parent, prefix=f".{path.name}.", suffix=".tmp")
    try:
        with os.fdopen(fd, "wb") as f:
            f.write(data)
        os.replace(tmp, path)
    except BaseException:
        Path(tmp).unlink(missing_ok=True)
        raise


def write_summary(rows: list, path: Path) -> None:
    """``summary.csv``: one row per point, the header with units (``peak_knee [N m]``); floats to 6 digits."""
    buf = io.StringIO()
    w = csv.writer(buf, lineterminator="\n")
    w.writerow([f"{c} [{u}]" if u else c for c, u in COLUMNS])
    for r in rows:
        w.writerow(["" if isinstance(r[c], float) and math.isnan(r[c]) else
                    (f"{r[c]:.6g}" if isinstance(r[c], float) else r[c]) for c, _ in COLUMNS])
    _write_atomic(path, buf.getvalue().encode())


PANELS = (("integral_J", "integral of J* over the cycle [s]"), ("peak_knee", "peak knee |Q| [N m]"),
          ("rms_knee", "RMS knee Q [N m]"), ("cost_of_transport", "cost of transport [1]"))


def _figure(title):
    fig = Figure(figsize=(9.0, 6.4), layout="constrained")
    FigureCanvasAgg(fig)
    fig.suptitle(title)
    return fig, fig.subplots(2, 2, sharex=True).ravel()


def _save(fig, path: Path) -> None:
    buf = io.BytesIO()
    fig.savefig(buf, format="png", dpi=110)
    _write_atomic(path, buf.getvalue())


def plot_payload(rows: list, path: Path, nodes: int) -> None:
    """The payload study: each figure against the payload, one line per speed."""
    fig, axes = _figure(f"hexapod tripod: payload at the body's centre of mass x speed ({nodes} nodes per phase)")
    speeds = sorted({r["speed"] for r in rows})
    for ax, (col, label) in zip(axes, PANELS):
        for i, v in enumerate(speeds):
            pts = sorted((r["payload"], r[col]) for r in rows if r["speed"] == v)
            ax.plot(*zip(*pts), "o-", color=f"C{i}", label=f"{v:g} m/s")
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    for ax in axes[2:]:
        ax.set_xlabel("payload [kg] (machine 5.1 kg)")
    axes[0].legend(title="speed", frameon=False)
    _save(fig, path)


def plot_ratio(rows: list, path: Path, nodes: int, nominal: float) -> None:
    """The ratio study: each figure against femur / tibia at a fixed reach, the shipped ratio marked."""
    reach = rows[0]["femur"] + rows[0]["tibia"]
    fig, axes = _figure(f"hexapod tripod: femur / tibia at a fixed reach of {reach:.3g} m, "
                        f"{rows[0]['speed']:g} m/s ({nodes} nodes per phase)")
    pts = sorted(rows, key=lambda r: r["femur_tibia_ratio"])
    for ax, (col, label) in zip(axes, PANELS):
        ax.plot([r["femur_tibia_ratio"] for r in pts], [r[col] for r in pts], "o-", color="C3")
        ax.axvline(nominal, color="0.5", ls=":", lw=1)
        ax.set_ylabel(label)
        ax.set_ylim(bottom=0)
        ax.grid(alpha=0.3)
    axes[1].annotate("shipped (0.10 / 0.15 m)", (nominal, 0), xytext=(4, 4), textcoords="offset points",
                     fontsize=8, color="0.4")
    for ax in axes[2:]:
        ax.set_xlabel("femur / tibia length ratio")
    _save(fig, path)


def run(out: Path, nodes: int, payloads, speeds, ratios, workers: int, progress=True) -> list:
    """Both sweeps, the summary and the figures; returns the summary rows."""
    problem = gaitopt.load_problem(PROBLEM, [f"solver.nodes_per_phase={nodes}"])
    machine = problem.machine
    knees = [leg.joints[2].name for leg in machine.legs]
    femur, tibia = segment_lengths(machine)
    fixed = {"payload": 0.0, "speed": problem.program.speed}
    pay = gaitopt.sweep(problem, {"machine.payload.mass": list(payloads), "gait.speed": list(speeds)},
                        out=out / "sweeps" / "payload_speed", workers=workers, progress=progress, plots=False)
    rows = _rows("payload_speed", pay, knees, femur, tibia, fixed)
    feet = np.asarray(problem.program.params.nominal_feet, float).tolist()  # the shipped design's footholds
    scales = [ratio_scales(r, femur, tibia) for r in ratios]
    fixed_feet = problem.with_overrides({"gait.nominal_feet": feet})
    ratio = gaitopt.sweep(fixed_feet, {"machine.scale.femur": [s[0] for s in scales],
                                       "machine.scale.tibia": [s[1] for s in scales]}, zip=True,
                          out=out / "sweeps" / "femur_tibia_ratio", workers=workers, progress=progress, plots=False)
    ratio_rows = _rows("femur_tibia_ratio", ratio, knees, femur, tibia, fixed)
    write_summary(rows + ratio_rows, out / "summary.csv")
    plot_payload(rows, out / "payload_speed.png", nodes)
    plot_ratio(ratio_rows, out / "femur_tibia_ratio.png", nodes, femur / tibia)
    return rows + ratio_rows


def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=ROOT / "results" / "design_study", help="study folder")
    parser.add_argument("--nodes", type=int, default=3, help="solver.nodes_per_phase (default 3)")
    parser.add_argument("--workers", type=int, default=2, help="sweep processes (default 2)")
    parser.add_argument("--payloads", type=float, nargs="+", default=[0.0, 1.0, 2.0, 3.0], help="payloads [kg]")
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.05, 0.1, 0.15], help="speeds [m/s]")
    parser.add_argument("--ratios", type=float, nargs="+", default=[0.4, 0.55, 2 / 3, 0.75, 0.85],
                        help="femur / tibia length ratios at the shipped reach (0.25 m)")
    parser.add_argument("--smallest", action="store_true",
                        help="the smallest study: payloads 0 and 3 kg at 0.1 m/s, ratios 0.5 and 1, 2 nodes per phase")
    args = parser.parse_args()
    if args.smallest:
        args.payloads, args.speeds, args.ratios, args.nodes = (SMALLEST[k] for k in ("payloads", "speeds", "ratios",
                                                                                      "nodes"))
    rows = run(args.out, args.nodes, args.payloads, args.speeds, args.ratios, args.workers)
    bad = [r for r in rows if str(r["status"]).startswith("failed")]
    print(f"{len(rows) - len(bad)} of {len(rows)} points solved")
    for r in rows:
        print(f"{r['study']:>17} payload {r['payload']:.3g} kg, speed {r['speed']:.3g} m/s, femur/tibia "
              f"{r['femur_tibia_ratio']:.3f}: integral of J* {r['integral_J']:.5g}, peak knee {r['peak_knee']:.4g} "
              f"N m, RMS knee {r['rms_knee']:.4g} N m, cost of transport {r['cost_of_transport']:.4g}")
    print(f"figures and summary: {args.out}")
    return 1 if bad else 0


if __name__ == "__main__":  # the sweep's worker processes import this file: run only as a script
    raise SystemExit(main())
