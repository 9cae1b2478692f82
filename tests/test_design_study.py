"""The shipped design study (examples/design_study.py) at its smallest setting, its figures recomputed here.

Every number of its summary.csv is recomputed from the point's result folder, from the plan at every instant
(``Result.dense``) with plain numpy trapezoids: the integral of J*, the knee joints' peak |Q| and RMS Q, the cost
of transport; the machines of the points from their segment lengths and masses by hand.
"""
from __future__ import annotations

import csv
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

import gaitopt

ROOT = Path(__file__).resolve().parent.parent
SCRIPT = ROOT / "examples" / "design_study.py"


def _env():
    env = {**os.environ, "MPLBACKEND": "Agg", "GAITOPT_COMPILE": os.environ.get("GAITOPT_COMPILE", "off")}
    env["PYTHONPATH"] = str(ROOT / "src") + os.pathsep + env.get("PYTHONPATH", "")
    return env


def _recompute(res) -> dict:
    """The study's figures of one result, from its plan at every instant (10 instants per interval and both
    sides of every node, the dense check's), by numpy's trapezoid rule (a jump has zero width, no area)."""
    d = res.dense(10)
    t = d.time
    T = t[-1] - t[0]
    knee = d.gdf[:, :, 2]  # the third (tibia) joint of every leg
    rms = np.sqrt(np.trapezoid(knee ** 2, t, axis=0) / T)
    power = np.maximum(d.gdf * d.dq, 0.0)
    work = np.trapezoid(power.reshape(len(t), -1), t, axis=0).sum()
    g = np.asarray(res.machine.gravity, float)
    up = -g / np.linalg.norm(g)
    move = d.base_position[-1] - d.base_position[0]
    distance = np.linalg.norm(move - (move @ up) * up)
    return {"integral_J": np.trapezoid(d.cost_density, t), "peak_knee": np.abs(knee).max(), "rms_knee": rms.max(),
            "positive_work": work, "cost_of_transport": work / (res.machine.total_mass * np.linalg.norm(g) * distance)}


@pytest.mark.slow
def test_design_study_smallest(tmp_path):
    out = subprocess.run([sys.executable, str(SCRIPT), "--smallest", "--out", str(tmp_path / "study")], cwd=tmp_path,
                         env=_env(), capture_output=True, text=True, timeout=1800)
    assert out.returncode == 0, out.stderr[-3000:]
    assert "4 of 4 points solved" in out.stdout
    study = tmp_path / "study"
    for name in ("payload_speed.png", "femur_tibia_ratio.png"):
        assert (study / name).stat().st_size > 20_000, name
    with open(study / "summary.csv", newline="") as f:
        rows = list(csv.DictReader(f))
    assert [r["study"] for r in rows] == ["payload_speed"] * 2 + ["femur_tibia_ratio"] * 2
    assert [float(r["payload [kg]"]) for r in rows] == [0.0, 3.0, 0.0, 0.0]
    base = gaitopt.load_machine(ROOT / "problems" / "machines" / "hexapod.toml")
    for r in rows:
        res = gaitopt.load_result(study / "sweeps" / r["study"] / r["point"])
        got = _recompute(res)
        for col, unit in (("integral_J", "s"), ("peak_knee", "N m"), ("rms_knee", "N m"),
                          ("positive_work", "J per cycle"), ("cost_of_transport", "1")):
            assert float(r[f"{col} [{unit}]"]) == pytest.approx(got[col], rel=1e-5), (r["point"], col)
        leg = res.machine.legs[0]
        femur, tibia = np.linalg.norm(leg.joints[2].origin_xyz), np.linalg.norm(leg.foot)
        # the machine of the point: the payload on the body, the segments at the asked ratio and reach, the links'
        # masses scaled with their lengths (the hexapod's femur 1.5 kg/m, tibia 0.8 kg/m)
        payload = float(r["payload [kg]"])
        ratio = float(r["femur_tibia_ratio [1]"])
        assert femur + tibia == pytest.approx(0.25, abs=1e-12)
        assert femur / tibia == pytest.approx(ratio, rel=1e-5)
        mass = base.total_mass + payload + 6 * (1.5 * (femur - 0.10) + 0.8 * (tibia - 0.15))
        assert res.machine.total_mass == pytest.approx(mass, abs=1e-12)
        assert float(r["total_mass [kg]"]) == pytest.approx(mass, rel=1e-5)
        assert res.machine.body.mass == pytest.approx(3.0 + payload, abs=1e-12)
    ratios = sorted(float(r["femur_tibia_ratio [1]"]) for r in rows if r["study"] == "femur_tibia_ratio")
    assert ratios == pytest.approx([0.5, 1.0], rel=1e-5)
    light, heavy = (next(r for r in rows if r["study"] == "payload_speed" and float(r["payload [kg]"]) == p)
                    for p in (0.0, 3.0))
    for col in ("integral_J [s]", "peak_knee [N m]", "rms_knee [N m]", "positive_work [J per cycle]"):
        assert float(heavy[col]) > float(light[col]), col  # 3 kg more on the body load the knees and the criterion
