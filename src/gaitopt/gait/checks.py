"""Argument checks shared by the gait modules (:mod:`~gaitopt.gait.phases`, :mod:`~gaitopt.gait.schedule`,
:mod:`~gaitopt.gait.program`), and the leg-list text of their messages.

Every failed check raises :class:`gaitopt.errors.GaitError` naming the parameter key.
"""
from __future__ import annotations

import math

import numpy as np

from ..errors import GaitError


def check_real(value, key, what) -> float:
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise GaitError(f"{what} must be a number, got {value!r}", key=key) from None
    if not math.isfinite(v):
        raise GaitError(f"{what} must be finite, got {value!r}", key=key)
    return v


def check_unit(value, key, what) -> np.ndarray:
    try:
        v = np.asarray(value, dtype=float).reshape(-1)
    except (TypeError, ValueError):
        raise GaitError(f"{what} must be 3 numbers, got {value!r}", key=key) from None
    if v.shape != (3,) or not np.all(np.isfinite(v)):
        raise GaitError(f"{what} must be 3 finite numbers, got {value!r}", key=key)
    n = float(np.linalg.norm(v))
    if n < 1e-12:
        raise GaitError(f"{what} must not be the zero vector", key=key)
    return v / n


def check_names(leg_names, key="gait.legs") -> tuple:
    names = tuple(leg_names)
    if not names or not all(isinstance(n, str) and n for n in names):
        raise GaitError(f"leg names must be non-empty strings, got {leg_names!r}", key=key)
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise GaitError(f"leg names repeat: {', '.join(dup)}", key=key)
    return names


def check_feet(value, n_legs, key="gait.nominal_feet") -> np.ndarray:
    try:
        a = np.asarray(value, dtype=float)
    except (TypeError, ValueError):
        raise GaitError(f"nominal feet must be an (N, 3) array of numbers, got {value!r}", key=key) from None
    if a.ndim != 2 or a.shape[1] != 3 or (n_legs is not None and a.shape[0] != n_legs):
        want = f"({n_legs}, 3)" if n_legs is not None else "(N, 3)"
        raise GaitError(f"nominal feet must have shape {want} (one row per leg), got {a.shape}", key=key)
    if not np.all(np.isfinite(a)):
        raise GaitError("nominal feet have non-finite entries", key=key)
    return a


def legs_text(names) -> str:
    return ", ".join(names) if len(names) else "none"


def check_n_cycles(value, key="gait.n_cycles"):
    if isinstance(value, bool):
        raise GaitError(f"n_cycles must be an integer >= 1, got {value!r}", key=key)
    try:
        ok = float(value) == int(value)
    except (TypeError, ValueError, OverflowError):
        ok = False
    if not ok or int(value) < 1:
        raise GaitError(f"n_cycles must be an integer >= 1, got {value!r}", key=key)
    return int(value)


def check_offsets(offsets, schedule, start) -> tuple:
    """``foothold_offsets`` as ``((leg, run, (x, y, z)), ...)`` of known legs and stance runs."""
    out = []
    for item in offsets:
        try:
            leg, run, vec = item
            vec = tuple(float(v) for v in vec)
        except (TypeError, ValueError):
            raise GaitError(f"a foothold offset must be (leg, run, (x, y, z)), got {item!r}",
                            key="foothold_offsets") from None
        if leg not in schedule.leg_names:
            raise GaitError(f"foothold offset of unknown leg {leg!r}", key="foothold_offsets")
        runs = schedule.leg_runs(schedule.leg_names.index(leg))
        if len(vec) != 3 or not np.all(np.isfinite(vec)):
            raise GaitError(f"the foothold offset of leg '{leg}' must be 3 finite numbers, got {vec}",
                            key="foothold_offsets")
        if not (isinstance(run, (int, np.integer)) and 0 <= run < len(runs) and runs[run][2] and len(runs) > 1):
            raise GaitError(f"leg '{leg}' has no stance run {run!r} that lifts off (its runs: {len(runs)})",
                            key="foothold_offsets")
        out.append((str(leg), int(run), vec))
    if out and start != "periodic":
        raise GaitError("foothold offsets need a periodic program", key="foothold_offsets")
    return tuple(out)
