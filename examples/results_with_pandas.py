"""Reading a result with pandas: per-leg load in stance, peak driving forces, the plan at 100 Hz.

    python examples/results_with_pandas.py [RESULT_DIR] [--out FILE.csv]

Needs pandas (pip install 'gaitopt[pandas]'). RESULT_DIR defaults to the committed main job,
results/hexapod_tripod.
"""
import argparse
from pathlib import Path

import numpy as np

import gaitopt

ROOT = Path(__file__).resolve().parents[1]

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("result", type=Path, nargs="?", default=ROOT / "results" / "hexapod_tripod")
parser.add_argument("--out", type=Path, default=Path("plan_100hz.csv"), help="CSV of the plan at 100 Hz")
args = parser.parse_args()

res = gaitopt.load_result(args.result)
nodes = res.to_pandas()  # one row per shooting node, the columns of trajectory.csv
print(f"{len(nodes)} nodes, {len(nodes.columns)} columns, {res.duration:g} s")

# the plan at a controller's rate (Result.sample), as a DataFrame
plan = res.sample(np.arange(0.0, res.duration + 1e-9, 0.01)).to_pandas()
rows = []
for leg in res.machine.leg_names:
    up = res.up
    fn = plan[[f"{leg}_F{c}" for c in "xyz"]].to_numpy() @ up  # normal force [N]
    stance = plan[f"stance_{leg}"] == 1
    rows.append({"leg": leg, "stance share": stance.mean(), "mean F_n in stance [N]": fn[stance].mean(),
                 "max F_n [N]": fn.max()})
import pandas as pd  # noqa: E402  (after the result: a missing pandas is reported by to_pandas first)

table = pd.DataFrame(rows).set_index("leg")
print(table.round(3).to_string())
weight = res.machine.total_mass * float(np.linalg.norm(res.machine.gravity))
total = sum(plan[[f"{leg}_F{c}" for c in "xyz"]].to_numpy() @ res.up for leg in res.machine.leg_names)
print(f"sum of normal forces: mean {total.mean():.3f} N, weight {weight:.3f} N")

gdf = plan[[c for c in plan.columns if c.endswith("_gdf")]].abs().max().sort_values(ascending=False)
print("largest peak |GDF| [N m or N]:")
print(gdf.head(6).round(4).to_string())
plan.to_csv(args.out, index=False)
print(f"plan at 100 Hz: {args.out} ({len(plan)} rows)")
