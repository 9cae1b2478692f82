"""The files of a result directory: the column layout of ``trajectory.csv``, JSON conversion of the
summary, CSV and JSON reading and writing, and the atomic move of a finished directory into place.

The format itself is described in :mod:`gaitopt.results.result`; these helpers know nothing of
:class:`~gaitopt.results.result.Result` beyond the names of its array attributes.
"""
from __future__ import annotations

import csv
import json
import math
import os
import shutil
import uuid
from pathlib import Path

import numpy as np

from ..errors import GaitoptError
from ..machine.model import Machine

SCHEMA = "gaitopt.result"
SCHEMA_VERSION = 1
TRAJECTORY_FILE = "trajectory.csv"
SUMMARY_FILE = "summary.json"
GIF_FILE = "animation.gif"

BASE_COLUMNS = (("base_position", "base_{}", ("x", "y", "z")), ("base_rpy", "base_{}", ("roll", "pitch", "yaw")),
         ("base_velocity", "base_v{}", "xyz"), ("base_angular_velocity", "base_w{}", "xyz"),
         ("base_acceleration", "base_a{}", "xyz"), ("base_angular_acceleration", "base_alpha{}", "xyz"))
JOINT_SUFFIXES = (("q", "_q"), ("dq", "_dq"), ("ddq", "_ddq"), ("gdf", "_gdf"))
FOOT_COLUMNS = (("reactions", "_F{}", "xyz"), ("foot_position", "_foot_{}", "xyz"))
PER_LEG_ARRAYS = ("q", "dq", "ddq", "gdf", "reactions", "foot_position")


def column_layout(machine: Machine) -> list:
    """``[(column, attribute, index)]`` of ``trajectory.csv``: column = ``getattr(result, attribute)[:, *index]``."""
    legs = machine.legs
    out = [("time", "time", ()), ("phase", "phase", ())]
    out += [(f"stance_{leg.name}", "stance", (j,)) for j, leg in enumerate(legs)]
    out += [(pat.format(c), attr, (i,)) for attr, pat, comps in BASE_COLUMNS for i, c in enumerate(comps)]
    out += [(name + suffix, attr, (j, i)) for j, leg in enumerate(legs) for i, name in enumerate(leg.joint_names)
            for attr, suffix in JOINT_SUFFIXES]
    out += [(leg.name + pat.format(c), attr, (j, i)) for j, leg in enumerate(legs) for attr, pat, comps in FOOT_COLUMNS
            for i, c in enumerate(comps)]
    return out + [("J", "cost_density", ())]


def jsonable(value, key):
    """JSON types of ``value``: numpy scalars and arrays, tuples; non-finite floats -> None."""
    if value is None or isinstance(value, (str, bool, np.bool_)):
        return bool(value) if isinstance(value, np.bool_) else value
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise GaitoptError(f"keys must be strings, got {k!r}", key=key)
            out[k] = jsonable(v, f"{key}.{k}")
        return out
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [jsonable(v, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise GaitoptError(f"is not JSON-serialisable ({type(value).__name__})", key=key)


def write_text(path: Path, text: str):
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def write_csv(path: Path, columns: dict):
    names = list(columns)
    cells = [[repr(v) for v in np.asarray(a).tolist()] for a in columns.values()]
    with open(path, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(names)
        w.writerows(zip(*cells))
        f.flush()
        os.fsync(f.fileno())


def move_into_place(tmp: Path, target: Path):
    if not target.exists():
        os.rename(tmp, target)
        return
    old = target.parent / f".{target.name}.{uuid.uuid4().hex[:12]}.old"
    os.rename(target, old)
    try:
        os.rename(tmp, target)
    except BaseException:
        os.rename(old, target)
        raise
    shutil.rmtree(old, ignore_errors=True)


def read_summary(path: Path) -> dict:
    if not path.is_file():
        raise GaitoptError("missing: an incomplete result (summary.json is written last)", file=path)
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError) as e:
        raise GaitoptError(f"cannot read the file ({e})", file=path) from None
    except json.JSONDecodeError as e:
        raise GaitoptError(f"malformed JSON: {e}", file=path) from None
    if not isinstance(doc, dict):
        raise GaitoptError("must hold a JSON object", file=path)
    block = doc.get("result")
    for k in ("schema", "version", "machine", "n_nodes", "up"):
        if not isinstance(block, dict) or k not in block:
            raise GaitoptError("missing", file=path, key="result" if not isinstance(block, dict) else f"result.{k}")
    if block["schema"] != SCHEMA:
        raise GaitoptError(f"unknown schema {block['schema']!r} (expected {SCHEMA!r})", file=path,
                           key="result.schema")
    if not isinstance(block["version"], int) or block["version"] > SCHEMA_VERSION:
        raise GaitoptError(f"unsupported version {block['version']!r} (this gaitopt reads <= {SCHEMA_VERSION})",
                           file=path, key="result.version")
    return doc


def read_csv(path: Path, needed: list, n_nodes: int) -> dict:
    if not path.is_file():
        raise GaitoptError("missing", file=path)
    try:
        with open(path, encoding="utf-8", newline="") as f:
            rows = list(csv.reader(f))
    except (OSError, UnicodeDecodeError, csv.Error) as e:
        raise GaitoptError(f"cannot read the CSV ({e})", file=path) from None
    if not rows:
        raise GaitoptError("empty file (no header)", file=path)
    header = rows[0]
    dup = sorted({h for h in header if header.count(h) > 1})
    if dup:
        raise GaitoptError(f"duplicate column(s) {', '.join(dup)}", file=path, key=dup[0])
    missing = [c for c in needed if c not in header]
    if missing:
        raise GaitoptError(f"missing column(s) {', '.join(missing)}", file=path, key=missing[0])
    data = rows[1:]
    if len(data) != n_nodes:
        raise GaitoptError(f"has {len(data)} data rows, summary.json says n_nodes = {n_nodes}", file=path)
    for i, row in enumerate(data):
        if len(row) != len(header):
            raise GaitoptError(f"line {i + 2} has {len(row)} fields, the header {len(header)}", file=path)
    out = {}
    for c in needed:
        cells = [row[header.index(c)] for row in data]
        try:
            out[c] = np.array(cells, dtype=float)
        except ValueError:
            i, bad = next((i, x) for i, x in enumerate(cells) if not _is_float(x))
            raise GaitoptError(f"line {i + 2}: not a number: {bad!r}", file=path, key=c) from None
    return out


def _is_float(text) -> bool:
    try:
        float(text)
    except ValueError:
        return False
    return True
