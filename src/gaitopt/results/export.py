"""The plan at a controller's rate, written for tracking controllers and simulator replay.

:func:`controller_table` evaluates a result at equally spaced instants with
:meth:`Result.sample` (the body from the interval's integration, the joints
from the feet by inverse kinematics, the GDF from the distribution at each
instant; at a stance switch an instant belongs to the new stance set), and
:func:`write_export` writes the table as CSV, NPZ or JSON, atomically.

The columns are those of ``trajectory.csv`` (see :mod:`gaitopt.results.result`):
``time`` [s], ``phase``, ``stance_<leg>`` (1 stance, 0 swing), the body
(``base_x`` .. ``base_alphaz``), per joint ``<joint>_q/_dq/_ddq/_gdf``, per leg
``<leg>_Fx/Fy/Fz`` and ``<leg>_foot_x/y/z``, and ``J``; SI units, world frame.
"""
from __future__ import annotations

import csv
import io
import json
import math
import os
import uuid
from pathlib import Path

import numpy as np

from ..errors import GaitoptError

__all__ = ["controller_times", "controller_table", "write_export", "FORMATS", "MAX_ROWS"]

FORMATS = ("csv", "npz", "json")
#: Largest table :func:`controller_times` makes (a typo in the rate should not fill the disk).
MAX_ROWS = 2_000_000


def controller_times(result, rate: float) -> np.ndarray:
    """Instants ``t0, t0 + 1/rate, ...`` up to the end of the plan (included when it falls on the grid) [s].

    Raises
    ------
    GaitoptError
        A rate that is not a finite number > 0, or more than :data:`MAX_ROWS` rows.
    """
    if isinstance(rate, bool) or not isinstance(rate, (int, float, np.integer, np.floating)) \
            or not math.isfinite(rate) or rate <= 0:
        raise GaitoptError(f"the rate must be a finite number of Hz > 0, got {rate!r}", key="--rate")
    t0, t1 = float(result.time[0]), float(result.time[-1])
    n = int(math.floor((t1 - t0) * rate * (1 + 1e-12) + 1e-9)) + 1
    if n > MAX_ROWS:
        raise GaitoptError(f"{rate:g} Hz over {t1 - t0:.4g} s gives {n} rows, more than {MAX_ROWS}", key="--rate")
    return t0 + np.arange(n) / float(rate)


def controller_table(result, rate: float) -> dict:
    """``{column: (T,) array}`` of the plan at ``rate`` [Hz] and on both sides of every node, left limit first
    (see the module docstring).

    Raises
    ------
    GaitoptError
        A bad rate, or a result that cannot be evaluated between its nodes (no plan record).
    """
    from .sampling import sample_with_nodes

    return sample_with_nodes(result, controller_times(result, rate)).columns()


def _meta(result, rate) -> dict:
    m = result.machine
    return {"schema": "gaitopt.export", "version": 2, "rate_hz": float(rate),
            "problem": (result.summary.get("problem") or {}).get("name"), "machine": m.name,
            "legs": list(m.leg_names), "joints": [j.name for leg in m.legs for j in leg.joints],
            "up": [float(v) for v in result.up],
            "stance_convention": "at a stance switch an instant belongs to the new stance set",
            "node_rows": "every node as two rows at its time, the left limit (the end of the interval before it) "
                         "first, then the right side (the start of the interval after it)"}


def _encode(columns: dict, meta: dict, fmt: str) -> bytes:
    if fmt == "csv":
        buf = io.StringIO()
        w = csv.writer(buf, lineterminator="\n")
        w.writerow(list(columns))
        cells = [[repr(v) for v in np.asarray(a).tolist()] for a in columns.values()]
        w.writerows(zip(*cells))
        return buf.getvalue().encode("utf-8")
    if fmt == "json":
        doc = {**meta, "n_rows": len(columns["time"]),
               "columns": {k: np.asarray(v).tolist() for k, v in columns.items()}}
        return (json.dumps(doc, allow_nan=False) + "\n").encode("utf-8")
    buf = io.BytesIO()
    np.savez_compressed(buf, **{k: np.asarray(v) for k, v in columns.items()},
                        __meta__=np.array(json.dumps(meta)))
    return buf.getvalue()


def write_export(result, path, rate: float, fmt: str | None = None) -> Path:
    """Write the plan at ``rate`` [Hz] to ``path``, atomically.

    Parameters
    ----------
    result : Result
    path : str or Path
    rate : float
        Samples per second [Hz].
    fmt : {"csv", "npz", "json"}, optional
        Default: from the suffix of ``path`` (else csv). CSV: a header row of
        column names, floats in ``repr`` form. NPZ: one array per column and
        ``__meta__`` (a JSON string: rate, machine, legs, joints, up, the stance and
        node-row conventions). JSON: the same metadata and ``columns`` (name -> list).
        Every node is two rows at one time, the left limit first (module docstring).

    Returns
    -------
    Path

    Raises
    ------
    GaitoptError
        Bad rate or format, a result without a plan record, a non-finite value (JSON), an unwritable path.
    """
    path = Path(path)
    fmt = fmt or (path.suffix.lstrip(".").lower() if path.suffix.lstrip(".").lower() in FORMATS else "csv")
    if fmt not in FORMATS:
        raise GaitoptError(f"unknown format {fmt!r} (one of {', '.join(FORMATS)})", key="--format")
    columns = controller_table(result, rate)
    try:
        data = _encode(columns, _meta(result, rate), fmt)
    except ValueError as e:
        raise GaitoptError(f"cannot write the plan as {fmt}: {e}", file=path) from None
    tmp = path.parent / f".{path.name}.{uuid.uuid4().hex[:8]}.part"
    try:
        with open(tmp, "wb") as f:
            f.write(data)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except OSError as e:
        raise GaitoptError(f"cannot write the file ({e.strerror})", file=path) from None
    finally:
        tmp.unlink(missing_ok=True)
    return path
