"""A parameter sweep with a plot of your own: the integral of J* and the peak femur GDF against the speed.

    python examples/sweep_custom_plot.py [--speeds 0.06 0.1 0.14] [--out DIR]

Solves problems/hexapod_tripod.toml at each speed (one process; the NLP is built once and reused,
since only numbers change), then draws both figures of merit on twin axes from the sweep's rows.
"""
import argparse
from pathlib import Path

from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

import gaitopt

ROOT = Path(__file__).resolve().parents[1]

def main():
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--speeds", type=float, nargs="+", default=[0.06, 0.1, 0.14], help="body speeds [m/s]")
    parser.add_argument("--out", type=Path, default=Path("results/sweeps/example_speeds"), help="sweep folder")
    args = parser.parse_args()

    problem = gaitopt.load_problem(ROOT / "problems" / "hexapod_tripod.toml")
    res = gaitopt.sweep(problem, {"gait.speed": args.speeds}, out=args.out, workers=1, progress=False, plots=False)
    rows = sorted((r for r in res.rows if r["status_kind"] == "solved"), key=lambda r: r["gait.speed"])
    print(f"{res.n_solved} of {len(res.points)} points solved")

    v = [r["gait.speed"] for r in rows]
    fig = Figure(figsize=(6.5, 4.0), layout="constrained")
    FigureCanvasAgg(fig)
    ax = fig.add_subplot()
    ax.plot(v, [r["integral_J"] for r in rows], "o-", color="C0", label="integral of J*")
    ax.set_xlabel("gait.speed [m/s]")
    ax.set_ylabel("integral of J* over the cycle", color="C0")
    twin = ax.twinx()
    femurs = [max(value for key, value in r.items() if key.startswith("peak_gdf_") and key.endswith("_femur"))
              for r in rows]
    twin.plot(v, femurs, "s--", color="C1", label="peak femur |GDF|")
    twin.set_ylabel("peak femur |GDF| [N m]", color="C1")
    fig.legend(loc="outside lower center", ncols=2, frameon=False)
    fig.suptitle("hexapod_tripod: cost and femur load against speed")
    path = Path(args.out) / "speed_tradeoff.png"
    fig.savefig(path, dpi=120)
    for speed, J, femur in zip(v, (r["integral_J"] for r in rows), femurs):
        print(f"speed {speed:.3g} m/s: integral of J* {J:.6g}, peak femur GDF {femur:.4g} N m")
    print(f"plot: {path}")


if __name__ == "__main__":  # the sweep's worker processes import this file: run only as a script
    main()
