"""The ``simulate`` command: a result's plan replayed in MuJoCo (optional dependency ``gaitopt[sim]``)."""
from __future__ import annotations

from pathlib import Path

from .core import command, derived_folder


@command("simulate")
def _add_simulate(subparsers):
    p = subparsers.add_parser(
        "simulate", help="replay a result's plan in MuJoCo and measure how well it walks",
        description="Build the MuJoCo model of the result's machine (free-floating body, ground with the plan's "
                    "friction, point feet, joint motors), start it in the planned state and drive it for N "
                    "cycles with the planned driving forces plus a joint PD on the planned motion. Report the "
                    "distance walked against the planned one, body height and attitude errors, stance-foot "
                    "slip, the PD's share of the torque and whether it fell; write simulation.json and "
                    "tracking.png to RESULT_DIR.simulation/, a folder beside the result (or --out). Exit 0 when it "
                    "walked at least 90 % of the planned distance (and turned 90 % of a planned turn; on the spot "
                    "the turn only) without "
                    "falling, 1 otherwise. Needs mujoco: pip install 'gaitopt[sim]'.")
    p.add_argument("result", type=Path, metavar="RESULT_DIR")
    p.add_argument("--cycles", type=int, default=None, metavar="N",
                   help="periods of the plan to walk (default 2; a plan that starts or stops: once)")
    p.add_argument("--kp", type=float, default=None, metavar="KP",
                   help="joint stiffness [N m/rad] (prismatic joints: KP / L^2 [N/m]; default 0.5 M g L)")
    p.add_argument("--kd", type=float, default=None, metavar="KD",
                   help="joint damping [N m s/rad] (default 0.05 s * KP)")
    p.add_argument("--effort-limited", action="store_true", help="clamp the motors to the joints' effort limits")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="where to write the report (default RESULT_DIR.simulation/, beside the result: the "
                        "result folder itself is never written to)")
    p.set_defaults(run=_run_simulate)
    return p


def _run_simulate(args) -> int:
    import math

    from ..errors import GaitoptError, SolveError
    from ..results.result import load_result
    from ..simulate.model import require_mujoco

    if args.cycles is not None and args.cycles < 1:
        raise GaitoptError(f"--cycles must be an integer >= 1, got {args.cycles}")
    require_mujoco()
    from ..simulate.checks import inertia_errors, inverse_dynamics_errors
    from ..simulate.model import build_model
    from ..simulate.replay import replay, save_replay

    res = load_result(args.result)
    mu = res.summary.get("plan", {}).get("mu", res.mu)
    if mu is None:
        raise GaitoptError("the result has no friction coefficient mu", file=args.result, key="plan.mu")
    try:
        from ..gait.serialize import program_from_dict

        program = program_from_dict(res.summary["plan"]["program"]) if "plan" in res.summary else None
        ground = None if program is None else program.terrain
        sim = build_model(res.machine, float(mu), effort_limited=args.effort_limited, terrain=ground)
        periodic = program is None or program.periodic
        cycles = args.cycles if args.cycles is not None else (2 if periodic else 1)
        rep = replay(res, cycles, kp=args.kp, kd=args.kd, effort_limited=args.effort_limited, sim=sim)
    except GaitoptError as e:
        if e.file is not None or isinstance(e, SolveError):
            raise
        raise GaitoptError(str(e), file=args.result) from None
    model = {**{f"{k}_error": v for k, v in inertia_errors(sim).items()},
             "inverse_dynamics_error": float(inverse_dynamics_errors(sim, res).max())}
    out = save_replay(rep, args.out if args.out is not None else derived_folder(args.result, "simulation"),
                      extra={"result": str(args.result), "model": model})
    print(f"{args.result}: {rep.summary_line()} (report in {out})")
    if not rep.walked:
        r = rep.report
        why = f"fell at t={r['fell_at']:.4g} s" if r["fell"] else f"walked only {100 * r['distance_ratio']:.1f} %"
        if not r["fell"] and r.get("planned_heading", 0.0):
            why = (f"turned {100 * r['heading_ratio']:.1f} % of the planned "
                   f"{math.degrees(r['planned_heading']):.4g} deg and walked {100 * r['distance_ratio']:.1f} %")
        raise SolveError(f"{args.result}: the simulated machine {why} (planned distance {r['planned_distance']:.4g} m)")
    return 0
