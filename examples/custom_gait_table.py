"""A custom gait table: a hexapod gait given by each leg's lift-off phase, compared with the tripod.

    python examples/custom_gait_table.py [--out DIR]

The legs lift off in pairs (RF+LH, RM+LF, RH+LM), each staying up a third of the cycle: a
"tetrapod" written out by hand as offsets: four legs stand at every instant. The machine of
problems/hexapod_tripod.toml; the problem is built from the file's tables with the gait table
replaced (0.08 m/s, a 1.2 s cycle, 3 nodes per phase with the constraints
imposed at 3 instants between them too), solved, and saved.
"""
import argparse
import tomllib
from pathlib import Path

import gaitopt
from gaitopt.optimize.problem import problem_from_dict

ROOT = Path(__file__).resolve().parents[1]
FILE = ROOT / "problems" / "hexapod_tripod.toml"

parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
parser.add_argument("--out", type=Path, default=Path("results/example_custom_gait"), help="result folder")
args = parser.parse_args()

raw = tomllib.loads(FILE.read_text())
gait = {k: v for k, v in raw["gait"].items() if k != "pattern"}
gait["duty_factor"] = 2 / 3
gait["offsets"] = {"RF": 0.0, "LH": 0.0, "RM": 1 / 3, "LF": 1 / 3, "RH": 2 / 3, "LM": 2 / 3}
gait["speed"], gait["cycle_time"] = 0.08, 1.2  # m/s, s: swings of 0.4 s keep the femurs within 6 rad/s
raw = {**raw, "name": "hexapod_custom_tetrapod", "gait": gait, "solver": {**raw["solver"], "nodes_per_phase": 3, "sub_instants": 3}}
problem = problem_from_dict(raw, FILE, raw["name"])  # FILE: named in errors, anchors the machine's path
print(problem.describe())
for phase in problem.program.schedule.phases:
    legs = [name for name, down in zip(problem.machine.leg_names, phase.stance) if down]
    print(f"  phase {phase.t_start:.3f} .. {phase.t_end:.3f} s: stance {', '.join(legs)}")

sol = gaitopt.solve(problem)
print(f"{sol.status}: integral of J* {sol.result.integral_J():.6g} (nominal program {sol.nominal_integral:.6g})")
if sol.success:
    print(f"result written to {sol.save(args.out, plots=False)} (gaitopt plot DIR draws its plots)")
else:
    print(sol.report())
