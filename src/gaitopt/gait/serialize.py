"""Gait programs as plain data: :func:`program_to_dict` and :func:`program_from_dict`.

A result folder stores the program it was planned on (in ``summary.json``), so that the plan can be
evaluated at any instant later (the feet between the shooting nodes) without the problem file. The
record holds the contact schedule (leg names, phase boundaries [s], stance masks), the resolved gait
parameters (``yaw_rate`` only for a turning program) and the phase table if there was one; rebuilding
it gives a program whose foot motion equals the original's to round-off.
"""
from __future__ import annotations

from ..errors import GaitError
from .phases import PhaseTable
from .program import GaitParameters, GaitProgram
from .schedule import ContactSchedule
from .sequence import Sequence
from .terrain import terrain_from_table

__all__ = ["program_to_dict", "program_from_dict", "PROGRAM_SCHEMA"]

#: Version of the record; :func:`program_from_dict` reads this one.
PROGRAM_SCHEMA = 1

_PARAMS = ("cycle_time", "step_height", "nominal_feet", "speed", "step_length", "n_cycles", "body_height",
           "duty_factor", "forward", "up")


def program_to_dict(program: GaitProgram) -> dict:
    """JSON-ready record of ``program`` (lists, floats, bools, strings)."""
    sch, p, table = program.schedule, program.params, program.table
    params = {}
    for k in _PARAMS:
        v = getattr(p, k)
        params[k] = [list(r) for r in v] if k == "nominal_feet" else (list(v) if isinstance(v, tuple) else v)
    if p.yaw_rate != 0.0:  # a turning program (a straight one's record stays as it was)
        params["yaw_rate"] = p.yaw_rate
    if p.start != "periodic":  # a program that starts or stops
        params["start"], params["stop"] = p.start, p.stop
    out = {"schema": PROGRAM_SCHEMA, "leg_names": list(sch.leg_names), "boundaries": list(sch.boundaries),
           "masks": [list(m) for m in sch.masks], "params": params}
    if not program.terrain.plain:  # a program on terrain (a flat one's record stays as it was)
        out["terrain"] = program.terrain.to_dict()
    if program.sequence is not None:  # a gait sequence's speed profile
        out["sequence"] = program.sequence.to_dict()
    if program.foothold_offsets:  # footholds moved by an optimiser (gaitopt.optimize.freedom)
        out["foothold_offsets"] = [[leg, run, list(v)] for leg, run, v in program.foothold_offsets]
    if table is not None:
        out["table"] = {"leg_names": list(table.leg_names), "duty_factor": table.duty_factor,
                        "offsets": list(table.offsets), "name": table.name}
    return out


def program_from_dict(record: dict) -> GaitProgram:
    """The :class:`GaitProgram` of a record written by :func:`program_to_dict`.

    Raises
    ------
    GaitError
        A record of another version, or one whose fields do not make a valid program (key ``program``).
    """
    if not isinstance(record, dict) or record.get("schema") != PROGRAM_SCHEMA:
        raise GaitError(f"not a gait program record of version {PROGRAM_SCHEMA}", key="program")
    try:
        sch = ContactSchedule(tuple(record["leg_names"]), tuple(record["boundaries"]),
                              tuple(tuple(m) for m in record["masks"]))
        params = GaitParameters(**{k: record["params"][k] for k in _PARAMS},
                                yaw_rate=record["params"].get("yaw_rate"),
                                start=record["params"].get("start", "periodic"),
                                stop=record["params"].get("stop", "periodic"))
        t = record.get("table")
        table = None if t is None else PhaseTable(tuple(t["leg_names"]), t["duty_factor"], tuple(t["offsets"]),
                                                  t["name"])
        terrain = None if record.get("terrain") is None else terrain_from_table(record["terrain"])
        offsets = tuple((leg, run, tuple(v)) for leg, run, v in record.get("foothold_offsets", ()))
        seq = None if record.get("sequence") is None else Sequence.from_dict(record["sequence"])
    except (KeyError, TypeError, ValueError) as e:
        raise GaitError(f"incomplete gait program record ({e})", key="program") from None
    return GaitProgram(sch, params, table, terrain, offsets, seq)
