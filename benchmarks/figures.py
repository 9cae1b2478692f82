"""The README's table of the main job's figures, at its nodes against the plan at every instant (a script, not
a test): ``python benchmarks/figures.py [--write] [RESULT_DIR]``.

Reads the committed main job (``results/hexapod_tripod/`` by default) and evaluates its headline figures twice with
:func:`gaitopt.results.figures.figures`: from the nodes alone (the result's rows without its plan record) and from
the plan at every instant (the dense evaluation the headline is). ``--write`` puts the table into README.md between
``<!-- figures:tripod -->`` markers.
"""
from __future__ import annotations

import argparse
import dataclasses
import math
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULT = ROOT / "results" / "hexapod_tripod"


def _joint(name: str) -> str:
    leg, part = name.split("_", 1)
    return f"{leg} {part}"


def _change(a: float, b: float) -> str:
    return f"{100 * (b / a - 1):+.1f} %" if a else ""


def table(result) -> list:
    """Markdown lines: figure | at the nodes | the plan at every instant."""
    from gaitopt.results.figures import figures

    summary = {k: v for k, v in result.summary.items() if k != "plan"}  # no plan record: the rows as they are
    nodes = figures(dataclasses.replace(result, summary=summary))
    dense = result.figures()
    nominal = (result.summary.get("nominal") or {}).get("integral_J")
    top = max(dense.peak_gdf, key=dense.peak_gdf.get)
    rise = max(dense.peak_gdf, key=lambda j: dense.peak_gdf[j] / max(nodes.peak_gdf[j], 1e-12))
    fr_n, fr_d = nodes.worst_friction_usage, dense.worst_friction_usage
    usage = {j: u for j, u in dense.motor_usage.items() if u is not None and math.isfinite(u)}
    worst_usage = max(usage, key=usage.get) if usage else None
    quad = f"optimiser's quadrature {dense.integral_J_quadrature:.6f}" if dense.integral_J_quadrature else ""
    nom = f"nominal program {nominal:.6f}, {_change(nominal, dense.integral_J)}" if nominal else ""
    lines = ["| figure | at the nodes | the plan at every instant |", "|---|---|---|",
             f"| ∫J\\* | {nodes.integral_J:.6f} (trapezoid) | {dense.integral_J:.6f} ({'; '.join(x for x in (quad, nom) if x)}) |",
             f"| peak \\|Q\\| | {nodes.peak_gdf[top]:.4f} N m ({_joint(top)}); {_joint(rise)} {nodes.peak_gdf[rise]:.4f} "
             f"| {dense.peak_gdf[top]:.4f} N m ({_joint(top)}); {_joint(rise)} {dense.peak_gdf[rise]:.4f} "
             f"({_change(nodes.peak_gdf[rise], dense.peak_gdf[rise])}) |"]
    if fr_n and fr_d:
        lines.append(f"| worst friction usage | {fr_n['value']:.3f} ({fr_n['leg']}, t = {fr_n['time']:.3g} s) | "
                     f"{fr_d['value']:.3f} ({fr_d['leg']}, t = {fr_d['time']:.3g} s) |")
    lines += [f"| positive work | {nodes.positive_work:.3f} J per cycle | {dense.positive_work:.3f} J per cycle "
              f"(mean {dense.mean_positive_power_total:.3g} W, peak {dense.peak_positive_power:.3g} W) |",
              f"| Joule figure | {nodes.joule:.5f} | {dense.joule:.5f} (∫J\\* {dense.integral_J:.5f}: the swing legs add "
              f"{_change(dense.integral_J, dense.joule)}) |"]
    if nodes.cost_of_transport and dense.cost_of_transport:
        lines.append(f"| cost of transport | {nodes.cost_of_transport:.3f} | {dense.cost_of_transport:.3f} "
                     f"({dense.distance / dense.cycles:.3g} m per cycle, {result.machine.total_mass:.3g} kg) |")
    if worst_usage:
        lines.append(f"| motor usage | {nodes.motor_usage[worst_usage]:.3f} ({_joint(worst_usage)}) | "
                     f"{usage[worst_usage]:.3f} ({_joint(worst_usage)}) |")
    return lines


def write_readme(lines, section="tripod") -> None:
    """``lines`` into README.md between ``<!-- figures:SECTION -->`` and its closing marker, atomically."""
    import os

    doc = ROOT / "README.md"
    text = doc.read_text()
    begin, end = f"<!-- figures:{section} -->", f"<!-- /figures:{section} -->"
    if begin not in text or end not in text:
        raise SystemExit(f"README.md has no {begin} ... {end} block")
    a, b = text.index(begin), text.index(end) + len(end)
    tmp = doc.with_suffix(".md.part")
    tmp.write_text(text[:a] + "\n".join([begin, *lines, end]) + text[b:])
    os.replace(tmp, doc)


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("result", nargs="?", type=Path, default=RESULT)
    ap.add_argument("--write", action="store_true", help="write the table into README.md")
    args = ap.parse_args(argv)
    from gaitopt.results.result import load_result

    lines = table(load_result(args.result))
    print("\n".join(lines))
    if args.write:
        write_readme(lines)
    return 0


if __name__ == "__main__":
    sys.exit(main())
