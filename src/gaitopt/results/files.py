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
import socket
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
#: Written only for a plan whose body accelerations vary linearly on its intervals.
JERK_COLUMNS = (("base_jerk", "base_j{}", "xyz"), ("base_angular_jerk", "base_jalpha{}", "xyz"))
#: Written only for a plan with projected accelerations: its controls (the wanted accelerations) at the nodes.
CONTROL_COLUMNS = (("base_control", "base_u{}", "xyz"), ("base_angular_control", "base_ualpha{}", "xyz"))
#: Written only for a plan on terrain: the ground normal under each foot.
NORMAL_COLUMNS = (("ground_normal", "_n{}", "xyz"),)
JOINT_SUFFIXES = (("q", "_q"), ("dq", "_dq"), ("ddq", "_ddq"), ("gdf", "_gdf"))
FOOT_COLUMNS = (("reactions", "_F{}", "xyz"), ("foot_position", "_foot_{}", "xyz"))
PER_LEG_ARRAYS = ("q", "dq", "ddq", "gdf", "reactions", "foot_position")


def column_layout(machine: Machine, jerk: bool = False, normals: bool = False, control: bool = False) -> list:
    """``[(column, attribute, index)]`` of ``trajectory.csv``: column = ``getattr(result, attribute)[:, *index]``
    (with ``jerk`` the body's jerk columns follow its accelerations, with ``control`` its controls after those,
    with ``normals`` each leg's ground normal follows its foot position)."""
    legs = machine.legs
    out = [("time", "time", ()), ("phase", "phase", ())]
    out += [(f"stance_{leg.name}", "stance", (j,)) for j, leg in enumerate(legs)]
    base = BASE_COLUMNS + (JERK_COLUMNS if jerk else ()) + (CONTROL_COLUMNS if control else ())
    out += [(pat.format(c), attr, (i,)) for attr, pat, comps in base for i, c in enumerate(comps)]
    out += [(name + suffix, attr, (j, i)) for j, leg in enumerate(legs) for i, name in enumerate(leg.joint_names)
            for attr, suffix in JOINT_SUFFIXES]
    foot = FOOT_COLUMNS + (NORMAL_COLUMNS if normals else ())
    out += [(leg.name + pat.format(c), attr, (j, i)) for j, leg in enumerate(legs) for attr, pat, comps in foot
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


#: Result folders this process has moved into place, in order (an interrupt report names the last).
COMMITTED: list = []
#: How many result folders this process is writing now (see :func:`writing`).
_WRITING = [0]


class writing:
    """Context manager marking a result write in progress (an interrupt watchdog waits for its end)."""

    def __enter__(self):
        _WRITING[0] += 1
        return self

    def __exit__(self, *exc):
        _WRITING[0] -= 1
        return False


def writes_in_progress() -> int:
    """The number of result folders this process is writing now."""
    return _WRITING[0]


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


def _fsync_dir(path: Path):
    """Make a rename or unlink in ``path`` durable (no-op where directories cannot be opened)."""
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, "O_DIRECTORY", 0))
    except OSError:
        return
    try:
        os.fsync(fd)
    except OSError:
        pass
    finally:
        os.close(fd)


#: The owner record inside a result folder being written (``.<name>.<random>.partial``): pid and host.
OWNER_FILE = ".gaitopt-writer.json"
#: A partial folder without an owner record is taken as abandoned once it is this old [s] (a writer records
#: itself right after creating the folder; older gaitopt versions wrote no record).
UNOWNED_STALE_AFTER = 600.0


def make_partial(tmp: Path) -> Path:
    """Create the hidden folder ``tmp`` a result is written into and record its writer (pid and host) there,
    so that a later write of the same result can tell an abandoned one (:func:`clean_partials`)."""
    tmp = Path(tmp)
    tmp.mkdir()  # unlike mkdtemp, honours the umask
    write_text(tmp / OWNER_FILE, json.dumps({"pid": os.getpid(), "host": socket.gethostname()}) + "\n")
    return tmp


def _partials(target: Path) -> list:
    """The hidden ``.<name>.<12 hex>.partial`` folders of writes of ``target``."""
    import re

    pattern = re.compile(re.escape(f".{target.name}.") + r"[0-9a-f]{12}\.partial")
    try:
        names = os.listdir(target.parent)
    except OSError:
        return []
    return [target.parent / n for n in names if pattern.fullmatch(n)]


def clean_partials(target) -> list:
    """Remove the partial folders of ``target`` that an interrupted write left (a kill during a first write,
    which no journal covers); returns their paths.

    A partial folder is abandoned when its writer (the owner record of :func:`make_partial`) is not a live
    process of this host, or, without a record, when it has not changed for :data:`UNOWNED_STALE_AFTER`
    seconds. The folders of live writers, of this process and of other hosts are left alone.
    """
    import time

    target = Path(os.path.abspath(target))
    removed = []
    for p in _partials(target):
        if not p.is_dir() or p.is_symlink():
            continue
        try:
            owner = json.loads((p / OWNER_FILE).read_text(encoding="utf-8"))
        except (OSError, ValueError):
            owner = None
        if isinstance(owner, dict):
            pid, host = owner.get("pid"), owner.get("host")
            if host != socket.gethostname() or pid == os.getpid() or _alive(pid, host):
                continue
        else:
            try:
                if time.time() - p.stat().st_mtime < UNOWNED_STALE_AFTER:
                    continue
            except OSError:
                continue
        shutil.rmtree(p, ignore_errors=True)
        if not p.exists():
            removed.append(p)
    if removed:
        _fsync_dir(target.parent)
    return removed


def journal_path(target: Path) -> Path:
    """The journal of an in-progress replacement of the result folder ``target``."""
    return target.parent / f".{target.name}.replacing.json"


def move_into_place(tmp: Path, target: Path):
    """Rename the finished folder ``tmp`` to ``target``, replacing a previous folder crash-safely.

    A replacement is journalled: ``.<name>.replacing.json`` (written atomically and
    made durable first) names the previous folder's hidden ``.old`` name and the new
    ``.partial`` folder; then ``target -> .old``, ``.partial -> target``, the journal
    is removed and the old folder deleted. After a crash (even SIGKILL) at any
    instant, :func:`recover` finds the journal and either restores the previous
    folder or completes the replacement; without a journal, ``target`` was never
    moved.
    """
    target, tmp = Path(target), Path(tmp)
    parent = target.parent
    (tmp / OWNER_FILE).unlink(missing_ok=True)  # the writer's record stays out of the result
    if not target.exists():
        os.rename(tmp, target)
        COMMITTED.append(str(target))
        _fsync_dir(parent)
        return
    old = parent / f".{target.name}.{uuid.uuid4().hex[:12]}.old"
    journal = journal_path(target)
    staged = parent / f"{journal.name}.{uuid.uuid4().hex[:8]}.tmp"
    write_text(staged, json.dumps({"target": target.name, "old": old.name, "new": tmp.name, "pid": os.getpid(),
                                   "host": socket.gethostname()}) + "\n")
    os.rename(staged, journal)
    _fsync_dir(parent)
    try:
        os.rename(target, old)
        os.rename(tmp, target)
        COMMITTED.append(str(target))
    except BaseException:  # an error or an interrupt: put the previous folder back
        if not target.exists() and old.exists():
            os.rename(old, target)
        journal.unlink(missing_ok=True)
        _fsync_dir(parent)
        raise
    _fsync_dir(parent)
    journal.unlink()
    _fsync_dir(parent)
    shutil.rmtree(old, ignore_errors=True)


def recover(target) -> str | None:
    """Finish or undo a replacement of ``target`` that a crash interrupted (see :func:`move_into_place`).

    Returns
    -------
    str or None
        What was done (the previous folder restored, or the replacement completed), or None if
        there was nothing to recover.

    Raises
    ------
    GaitoptError
        If the journal cannot be read or the previous folder cannot be moved back (naming both).
    """
    target = Path(os.path.abspath(target))
    journal = journal_path(target)
    if not journal.exists():
        return None
    try:
        doc = json.loads(journal.read_text(encoding="utf-8"))
        old, new = target.parent / doc["old"], target.parent / doc["new"]
        if doc.get("target") != target.name or "/" in doc["old"] + doc["new"]:
            raise ValueError("names do not match")
    except (OSError, ValueError, KeyError, TypeError, UnicodeDecodeError) as e:
        raise GaitoptError(f"an interrupted replacement left this journal, which cannot be read ({e}); the "
                           f"previous result may be in a hidden .{target.name}.*.old folder", file=journal) from None
    if _alive(doc.get("pid"), doc.get("host")):
        return (f"{target}: process {doc['pid']} is replacing this folder (journal {journal.name}); the previous "
                f"result is {old.name} until it finishes")
    try:
        if target.exists():
            shutil.rmtree(old, ignore_errors=True)
            note = f"{target}: completed a replacement that was interrupted"
        elif old.is_dir():
            os.rename(old, target)
            shutil.rmtree(new, ignore_errors=True)
            note = f"{target}: restored the previous result after an interrupted replacement"
        else:
            shutil.rmtree(new, ignore_errors=True)
            note = None
        journal.unlink()
        _fsync_dir(target.parent)
    except OSError as e:
        raise GaitoptError(f"cannot recover an interrupted replacement ({e.strerror}); the previous result is "
                           f"{old}", file=target) from None
    return note


def _alive(pid, host) -> bool:
    """Whether ``pid`` is another live process of this host."""
    if not isinstance(pid, int) or isinstance(pid, bool) or pid == os.getpid() or host != socket.gethostname():
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except OSError:
        return True
    return True


def check_output_dir(directory, overwrite: bool = True) -> Path:
    """Check that a result folder can be written at ``directory`` (before any work is done).

    An interrupted replacement of it is recovered first (:func:`recover`), and the partial folders that
    interrupted writes of it left are removed (:func:`clean_partials`). The place
    must be a missing path or a gaitopt result folder (an empty folder too), and
    its nearest existing parent a directory where a folder can be created (tried
    with a hidden probe folder, removed at once).

    Returns
    -------
    Path
        The absolute result folder.

    Raises
    ------
    GaitoptError
        Naming the place: an existing file, a folder that is not a result (never
        replaced), an existing result when ``overwrite`` is False, a parent that is a
        file, or a place where nothing can be written.
    """
    if "\0" in os.fspath(directory):
        raise GaitoptError("a folder name cannot hold a NUL character", file=repr(os.fspath(directory)))
    target = Path(os.path.abspath(directory))
    recover(target)
    clean_partials(target)
    if target.exists() or target.is_symlink():
        if not target.is_dir():
            raise GaitoptError("exists and is not a directory", file=target)
        if not overwrite:
            raise GaitoptError("exists (pass overwrite=True to replace it)", file=target)
        try:
            names = set(os.listdir(target))
        except OSError as e:
            raise GaitoptError(f"cannot read the folder ({e.strerror})", file=target) from None
        if names and not names & {SUMMARY_FILE, TRAJECTORY_FILE}:
            raise GaitoptError("exists and is not a gaitopt result directory; refusing to replace it",
                               file=target)
    parent = target.parent
    while not parent.exists() and parent != parent.parent:
        if parent.is_symlink():
            break
        parent = parent.parent
    if not parent.is_dir():
        raise GaitoptError(f"cannot create the result folder: {parent} is not a directory", file=target)
    probe = parent / f".{target.name}.{uuid.uuid4().hex[:12]}.probe"
    try:
        probe.mkdir()
        probe.rmdir()
    except OSError as e:
        raise GaitoptError(f"cannot write in {parent} ({e.strerror})", file=target) from None
    return target


def first_non_finite(columns: dict):
    """``(column, node)`` of the first NaN or infinite value of ``{name: (K,) array}``, or None."""
    for name, col in columns.items():
        bad = ~np.isfinite(np.asarray(col, dtype=float))
        if np.any(bad):
            return name, int(np.argmax(bad))
    return None


def non_finite_key(value, key="summary", allowed=()):
    """The dotted key of the first NaN (or infinity, except at ``allowed`` keys; ``"prefix.*"`` allows a subtree)
    in a summary, or None."""
    if isinstance(value, (float, np.floating)) and not math.isfinite(value):
        ok = key in allowed or any(a.endswith(".*") and key.startswith(a[:-1]) for a in allowed)
        return None if (ok and not math.isnan(value)) else key
    if isinstance(value, dict):
        items = ((f"{key}.{k}", v) for k, v in value.items())
    elif isinstance(value, (list, tuple)):
        items = ((f"{key}[{i}]", v) for i, v in enumerate(value))
    elif isinstance(value, np.ndarray):
        items = ((f"{key}[{i}]", v) for i, v in enumerate(value.reshape(-1).tolist()))
    else:
        return None
    for k, v in items:
        found = non_finite_key(v, k, allowed)
        if found is not None:
            return found
    return None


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


def optional_columns(path: Path, machine: Machine) -> dict:
    """The optional column groups the header of ``trajectory.csv`` at ``path`` holds, as
    :func:`column_layout`'s keywords: ``jerk`` (the body's jerks), ``normals`` (the ground normals), ``control``
    (the controls of a plan with projected accelerations); all False
    if the file is unreadable (:func:`read_csv` reports that)."""
    try:
        with open(path, encoding="utf-8", newline="") as f:
            header = next(csv.reader(f), [])
    except (OSError, UnicodeDecodeError, csv.Error):
        return {"jerk": False, "normals": False, "control": False}
    return {"jerk": "base_jx" in header, "normals": f"{machine.legs[0].name}_nx" in header,
            "control": "base_ux" in header}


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
