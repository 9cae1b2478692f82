"""The gait programs and grids of the shipped problems (and of a few variants: terrain kinds, boundaries, legs that
never lift or never stand, moved footholds, a Y-up world) against the numbers their code gave before the gait
layer's kinds became objects (terrain kinds, body-motion kinds, pattern records).

The reference numbers live in ``tests/data/program_reference.npz``; they were written by the code at the start
of branch ``gaitkinds`` (``python tests/test_program_reference.py --write`` writes them again from the code of
the day: do that only for a change of the numbers that is meant). Every array must agree to
:data:`TOL` (absolute; the positions are of the order of a metre, the times of seconds), booleans and the
program's record (``summary.json``'s ``"program"``) exactly.
"""
from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = Path(__file__).resolve().parent / "data" / "program_reference.npz"
#: The largest difference allowed between an array and its reference.
TOL = 1e-14

HEX = ("RF", "RM", "RH", "LF", "LM", "LH")
HEX_FEET = np.array([(0.25, -0.20, -0.12), (0.0, -0.26, -0.12), (-0.25, -0.20, -0.12),
                     (0.25, 0.20, -0.12), (0.0, 0.26, -0.12), (-0.25, 0.20, -0.12)])

SHIPPED = ("hexapod_fast_tripod", "hexapod_free", "hexapod_ripple", "hexapod_sequence", "hexapod_start_stop",
           "hexapod_step", "hexapod_tripod", "hexapod_turn_arc", "hexapod_turn_in_place", "hexapod_wave",
           "paper_example", "quadruped_bound", "quadruped_crawl", "quadruped_pronk", "quadruped_slope",
           "quadruped_trot", "quadruped_trot_calm")
_BUMPS = np.round(0.004 * np.sin(np.arange(21)[:, None] * 0.7) * np.cos(np.arange(17)[None, :] * 0.9), 6)
#: Problems with overrides: other terrain kinds and boundaries on the shipped machines.
VARIANTS = {
    "tripod_slope_climb": ("hexapod_tripod", ['terrain.type="slope"', "terrain.angle=0.05"]),
    "tripod_far_step": ("hexapod_tripod", ['terrain.type="step"', "terrain.edge=100.0", "terrain.rise=0.05"]),
    "turn_arc_level_heightmap": ("hexapod_turn_arc", ['terrain.type="heightmap"', "terrain.origin=[-2.0, -2.0]",
                                                      "terrain.spacing=[1.0, 1.0]",
                                                      "terrain.heights=" + json.dumps([[0.01] * 4] * 4)]),
    "start_stop_bumps": ("hexapod_start_stop", ['terrain.type="heightmap"', "terrain.origin=[-1.0, -0.8]",
                                                "terrain.spacing=[0.1, 0.1]",
                                                "terrain.heights=" + json.dumps(_BUMPS.tolist())]),
    "start_stop_free": ("hexapod_start_stop", ['gait.start="free"', 'gait.stop="free"']),
    "slope_climb_crawl": ("quadruped_slope", ["terrain.direction=[1.0, 0.0, 0.0]"]),
}


def _programs():
    """Programs built from the gait layer alone: ``{name: program}``."""
    from gaitopt.conventions import rot_x
    from gaitopt.gait import ContactSchedule, GaitParameters, GaitProgram, make_program
    from gaitopt.gait.terrain import terrain_from_table

    def params(**kw):
        base = {"cycle_time": 1.2, "step_height": 0.04, "nominal_feet": HEX_FEET, "speed": 0.1, "n_cycles": 2}
        base.update(kw)
        return GaitParameters(**base)

    out = {}
    air = ContactSchedule.from_sets([(("RH", "LF", "LM"), 0.4), (("RF", "RM", "LM"), 0.4),
                                     (("RF", "RM", "RH", "LF"), 0.2)], leg_names=HEX)  # LH never stands
    out["leg_in_the_air"] = make_program(HEX, air, params(cycle_time=1.0, speed=-0.1))
    down = ContactSchedule.from_sets([(("RF", "RM", "RH", "LF", "LM"), 0.5), (("RF", "RM", "RH", "LH"), 0.5)],
                                     leg_names=HEX)  # RF, RM, RH never lift
    out["legs_always_down"] = make_program(HEX, down, params(cycle_time=1.0, speed=0.0))
    out["leg_in_the_air_turning"] = make_program(HEX, air, params(cycle_time=1.0, speed=0.05, yaw_rate=0.3))
    Q = rot_x(-np.pi / 2)  # Z-up -> Y-up
    yup = make_program(HEX, "tripod", params(nominal_feet=HEX_FEET @ Q.T, up=(0, 1, 0)))
    out["y_up_slope"] = GaitProgram(yup.schedule, yup.params, yup.table,
                                    terrain_from_table({"type": "slope", "angle": 0.1}, up=yup.up,
                                                       forward=yup.forward))
    base = make_program(HEX, "ripple", params())
    out["moved_footholds"] = GaitProgram(base.schedule, base.params, base.table, None,
                                         (("RF", 1, (0.01, -0.005, 0.0)), ("LH", 1, (-0.004, 0.0, 0.002))))
    turn = make_program(HEX, "tripod", params(yaw_rate=-0.2))
    out["moved_footholds_turning"] = GaitProgram(turn.schedule, turn.params, turn.table, None,
                                                 (("RM", 1, (0.0, 0.01, 0.0)),))
    out["wave_ramped_down_only"] = make_program(HEX, "wave", params(n_cycles=3, start="free", stop="rest"))
    return out


def _instants(prog) -> np.ndarray:
    T, D = prog.cycle_time, prog.duration
    t = np.concatenate([np.linspace(-0.25 * D, 1.25 * D, 29), np.asarray(prog.schedule.boundaries, float),
                        [0.37 * T, D - 0.21 * T]])
    return np.sort(t)


def collect(prog, grid=None) -> dict:
    """Every number of ``prog`` (and ``grid``) the test compares, by name."""
    from gaitopt.gait.serialize import program_to_dict

    t = _instants(prog)
    out = {"t": t}
    for name, v in zip(("foot_pos", "foot_vel", "foot_acc", "stance"), prog.foot_motion(t)):
        out[name] = v
    for name, v in zip(("body_pos", "body_vel", "body_acc"), prog.body_motion(t)):
        out[name] = v
    for name, v in zip(("rel_pos", "rel_vel", "rel_acc"), prog.feet_in_body(t)[:3]):
        out[name] = v
    out["normals"] = prog.foot_normals(t)
    out["attitude"] = prog.body_attitude(t)
    out["heading"] = prog.body_heading(t)
    out["height_offset"] = prog.body_height_offset(t)
    for name, v in zip(("swing", "tau", "swing_duration", "leaves", "reaches"), prog.swing_state(t)):
        out[name] = v
    out["stride_vector"] = prog.stride_vector
    out["angular_velocity"] = prog.angular_velocity
    for c in (1, prog.n_cycles):
        R, s = prog.cycle_motion(c)
        out[f"cycle_rotation_{c}"], out[f"cycle_shift_{c}"] = R, s
    fh = prog.footholds
    out["footholds"] = np.array([f.position for f in fh]).reshape(-1, 3)
    out["foothold_times"] = np.array([(f.t_start, f.t_end) for f in fh]).reshape(-1, 2)
    out["foothold_legs"] = np.array([prog.leg_names.index(f.leg) for f in fh], int)
    out["excursion"] = np.array(prog.max_foot_excursion())
    out["flags"] = np.array([prog.periodic, prog.turning])
    out["record"] = np.array(json.dumps(program_to_dict(prog), sort_keys=True))
    if grid is not None:
        for name in ("times", "stance", "phase", "foot_pos", "foot_vel", "foot_acc", "body_pos", "body_vel",
                     "q_guess", "shift", "up", "extra_interval", "extra_offset", "extra_stance", "extra_foot_pos",
                     "extra_foot_vel", "extra_foot_acc", "extra_q_guess", "extra_weight", "body_acc",
                     "body_acc_nodes", "normals", "extra_normals", "height_offset", "extra_height_offset",
                     "rotation", "body_rpy", "body_omega"):
            out[f"grid.{name}"] = np.asarray(getattr(grid, name))
        out["grid.period_yaw"] = np.array(grid.period_yaw)
    return out


def cases() -> dict:
    """``{name: (program, grid or None)}`` of every case."""
    from gaitopt.optimize.problem import load_problem

    out = {}
    for name in SHIPPED:
        p = load_problem(ROOT / "problems" / f"{name}.toml", ["solver.nodes_per_phase=1"])
        out[name] = (p.program, p.grid)
    for name, (base, overrides) in VARIANTS.items():
        p = load_problem(ROOT / "problems" / f"{base}.toml", ["solver.nodes_per_phase=1"] + overrides)
        out[name] = (p.program, p.grid)
    for name, prog in _programs().items():
        out[name] = (prog, None)
    return out


def _pack(numbers: dict) -> dict:
    """The arrays of one case as three flat arrays (floats, integers, booleans) and an index (JSON: name ->
    kind, offset, shape), so that the file holds a few entries per case rather than one per array."""
    flat, index = {"f": [], "i": [], "b": []}, {}
    sizes = {"f": 0, "i": 0, "b": 0}
    for name, v in numbers.items():
        a = np.asarray(v)
        if a.dtype.kind == "U":
            index[name] = ["s", str(a), []]
            continue
        kind = {"f": "f", "i": "i", "u": "i", "b": "b"}[a.dtype.kind]
        index[name] = [kind, sizes[kind], list(a.shape)]
        flat[kind].append(a.reshape(-1))
        sizes[kind] += a.size
    dtypes = {"f": float, "i": np.int64, "b": bool}
    out = {k: (np.concatenate(v).astype(dtypes[k]) if v else np.zeros(0, dtypes[k])) for k, v in flat.items()}
    out["index"] = np.array(json.dumps(index))
    return out


def _unpack(entries: dict) -> dict:
    out = {}
    for name, (kind, offset, shape) in json.loads(str(entries["index"])).items():
        if kind == "s":
            out[name] = np.array(offset)
        else:
            out[name] = entries[kind][offset:offset + int(np.prod(shape, dtype=int))].reshape(shape)
    return out


def _stored() -> dict:
    with np.load(DATA, allow_pickle=False) as z:
        data = {k: z[k] for k in z.files}
    grouped = {}
    for key, v in data.items():
        case, name = key.split("/", 1)
        grouped.setdefault(case, {})[name] = v
    return {case: _unpack(entries) for case, entries in grouped.items()}


def write() -> None:
    arrays = {f"{case}/{k}": v for case, (prog, grid) in cases().items() for k, v in _pack(collect(prog, grid)).items()}
    DATA.parent.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(DATA, **arrays)


def differences(stored=None) -> dict:
    """``{case: (worst difference of a number, [names that differ beyond TOL or in kind])}``."""
    stored = _stored() if stored is None else stored
    out = {}
    for case, (prog, grid) in cases().items():
        now, ref = collect(prog, grid), stored[case]
        bad, worst = sorted(set(now) ^ set(ref)), 0.0
        for name in sorted(set(now) & set(ref)):
            a, b = np.asarray(now[name]), np.asarray(ref[name])
            if a.shape != b.shape or a.dtype.kind != b.dtype.kind:
                bad.append(name)
            elif a.dtype.kind in "fc":
                same_nan = np.isnan(a) == np.isnan(b)
                d = float(np.max(np.abs(np.nan_to_num(a - b)), initial=0.0))
                worst = max(worst, d)
                if d > TOL or not same_nan.all():
                    bad.append(name)
            elif not np.array_equal(a, b):
                bad.append(name)
        out[case] = (worst, bad)
    return out


@pytest.fixture(scope="module")
def diffs():
    return differences()


def test_every_case_is_stored(diffs):
    assert set(diffs) == set(_stored())


@pytest.mark.parametrize("case", list(SHIPPED) + list(VARIANTS) + ["leg_in_the_air", "legs_always_down",
                                                                   "leg_in_the_air_turning", "y_up_slope",
                                                                   "moved_footholds", "moved_footholds_turning",
                                                                   "wave_ramped_down_only"])
def test_numbers_are_the_reference(diffs, case):
    worst, bad = diffs[case]
    assert not bad, f"{case}: {bad} differ from the reference (worst number {worst:.3g})"
    assert worst <= TOL


if __name__ == "__main__":
    if "--write" in sys.argv:
        write()
        print(f"wrote {DATA} ({DATA.stat().st_size} bytes)")
    else:
        for case, (worst, bad) in differences().items():
            print(f"{case:28s} worst {worst:.3g} {'OK' if not bad else bad}")
