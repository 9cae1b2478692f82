"""The folder of a parameter sweep: its files, ``summary.csv`` and the progress display.

Files of a sweep folder (each written atomically: a temporary file, then ``os.replace``):

- ``sweep.json``: the manifest, written first: problem file, digest of the problem, grid, zip flag,
  swept keys and the points (index, folder name, parameters, structure id). A rerun must match it.
- ``point_0007/``: an ordinary result folder (:func:`gaitopt.results.result.load_result`), complete once its
  ``summary.json`` exists; that summary holds a ``sweep`` block (parameters, status, build time,
  reuse, warm-start source), repeated in ``point.json``. A point that failed holds ``failed.json``
  instead (status, reason: the solver's report, parameters).
- ``summary.csv``: one row per point, rebuilt from the folders by :func:`rebuild_summary`.
- the PNG plots of :func:`gaitopt.sweeps.plots.plot_sweep`;
- ``.sweep.lock`` while a run owns the folder.
"""
from __future__ import annotations

import json
import math
import os
import shutil
import socket
import sys
import uuid
from pathlib import Path

import numpy as np

from ..errors import SweepError

__all__ = ["rebuild_summary", "point_state", "point_name", "Tracker", "DirLock", "MANIFEST", "SUMMARY_CSV",
           "POINT_JSON", "FAILED_JSON", "FIGURE_COLUMNS", "JOINT_COLUMNS", "USAGE_COLUMNS"]

MANIFEST, SUMMARY_CSV, POINT_JSON, FAILED_JSON, LOCK = "sweep.json", "summary.csv", "point.json", "failed.json", \
    ".sweep.lock"


# --------------------------------------------------------------------------- files

def point_name(index: int, n_points: int) -> str:
    """``point_0007``: the folder of point ``index`` (at least four digits)."""
    return f"point_{index:0{max(4, len(str(n_points - 1)))}d}"


def point_state(directory) -> str | None:
    """``"solved"`` (``summary.json`` present), ``"failed"`` (``failed.json``) or None (not done)."""
    d = Path(directory)
    if (d / "summary.json").is_file():
        return "solved"
    if (d / FAILED_JSON).is_file():
        return "failed"
    return None


def plain(v):
    """Python scalars and lists of numpy values."""
    if isinstance(v, np.generic):
        return v.item()
    return v.tolist() if isinstance(v, np.ndarray) else v


def jsonable(v):
    """JSON types of ``v``: numpy values converted, non-finite floats None, other objects their str."""
    if isinstance(v, dict):
        return {str(k): jsonable(x) for k, x in v.items()}
    if isinstance(v, (list, tuple)):
        return [jsonable(x) for x in v]
    v = plain(v)
    if isinstance(v, float) and not math.isfinite(v):
        return None
    return v if v is None or isinstance(v, (str, int, float, bool)) else str(v)


def write_atomic(path: Path, text: str) -> None:
    """Write through a temporary file in the same directory, fsync, then ``os.replace``."""
    tmp = path.parent / f".{path.name}.{uuid.uuid4().hex[:8]}.part"
    try:
        with open(tmp, "w", encoding="utf-8", newline="") as f:
            f.write(text)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def write_json(path: Path, doc) -> None:
    write_atomic(path, json.dumps(jsonable(doc), indent=2) + "\n")


def write_failed(pdir: Path, doc: dict) -> None:
    """Record a failed point: ``<pdir>/failed.json``."""
    pdir.mkdir(parents=True, exist_ok=True)
    write_json(pdir / FAILED_JSON, doc)


def check_manifest(d: Path, manifest: dict) -> None:
    """Write ``sweep.json``, or check that the one there describes the same sweep (else SweepError)."""
    path = d / MANIFEST
    manifest = jsonable(manifest)
    if path.is_file():
        try:
            old = json.loads(path.read_text(encoding="utf-8"))
        except (OSError, ValueError) as e:
            raise SweepError(f"unreadable manifest ({e}); remove it or choose another --out", file=path) from None
        for what, key in (("the problem", "digest"), ("the grid", "points"), ("--zip", "zip")):
            if old.get(key) != manifest[key]:
                raise SweepError(f"holds another sweep ({what} differs); choose another --out or remove it", file=d)
        return
    if any(p.name.startswith("point_") for p in d.iterdir()):
        raise SweepError("holds point folders but no sweep.json; choose another --out", file=d)
    write_json(path, manifest)


def recover(d: Path) -> None:
    """Undo what a killed run left: partial result folders, half-replaced results, temporary files."""
    for p in d.iterdir():
        name = p.name
        if name.startswith(".point_") and name.endswith(".partial"):
            shutil.rmtree(p, ignore_errors=True)
        elif name.startswith(".point_") and name.endswith(".old"):  # killed between the renames of a replace
            target = d / name[1:].rsplit(".", 2)[0]
            if point_state(p) == "solved" and point_state(target) != "solved":
                if target.exists():
                    shutil.rmtree(target)
                os.rename(p, target)
            else:
                shutil.rmtree(p, ignore_errors=True)
        elif name.startswith(".stop-") or (name.startswith(".") and name.endswith(".part")):
            p.unlink(missing_ok=True)
    for p in d.glob("point_*/.*.part"):
        p.unlink(missing_ok=True)


class DirLock:
    """``.sweep.lock`` (pid and host) held while a run owns the folder; a dead owner's lock is taken over."""

    def __init__(self, d: Path):
        self.path, self.host = d / LOCK, socket.gethostname()

    def __enter__(self):
        for _ in range(2):
            try:
                fd = os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
            except FileExistsError:
                try:
                    owner = json.loads(self.path.read_text())
                except (OSError, ValueError):
                    owner = {}
                if owner.get("host") == self.host and not _alive(owner.get("pid")):
                    self.path.unlink(missing_ok=True)
                    continue
                raise SweepError(f"in use by another sweep (pid {owner.get('pid')} on {owner.get('host')}); "
                                 f"if none runs, remove {LOCK}", file=self.path.parent) from None
            with os.fdopen(fd, "w") as f:
                json.dump({"pid": os.getpid(), "host": self.host}, f)
            return self
        raise SweepError(f"cannot take {LOCK}", file=self.path.parent)

    def __exit__(self, *exc):
        self.path.unlink(missing_ok=True)


def _alive(pid) -> bool:
    if not isinstance(pid, int) or pid <= 0:
        return False
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    return True


# --------------------------------------------------------------------------- summary

#: The plan-wide figures of ``summary.csv``, from a point's ``headline`` (:mod:`gaitopt.results.figures`).
FIGURE_COLUMNS = ("integral_J", "integral_J_quadrature", "peak_gdf_max", "worst_friction_usage", "worst_friction_leg",
                  "min_normal_force", "min_normal_force_leg", "positive_work", "mean_positive_power",
                  "peak_positive_power", "joule", "distance", "cost_of_transport", "rms_gdf_max", "peak_dq_max",
                  "motor_usage_max")
#: The per-joint figures of ``summary.csv``: ``<figure>_<joint>`` for every joint, by name.
JOINT_COLUMNS = ("peak_gdf", "rms_gdf", "peak_dq", "peak_power")


def _headline(doc, pdir) -> dict:
    """The point's headline figures: its ``summary.json``'s, or, written by a gaitopt before the figures of the
    plan at every instant (no ``source`` in it), computed from its folder now (the same definitions for every
    row of one summary); {} when that cannot be done."""
    head = doc.get("headline") if isinstance(doc.get("headline"), dict) else {}
    if head.get("source") is not None:
        return head
    try:
        from ..results.result import load_result

        return load_result(pdir).figures().to_dict()
    except Exception:  # an unreadable old point: its figures stay empty
        return {}


def _largest(d) -> float | None:
    vals = [v for v in (d or {}).values() if isinstance(v, (int, float)) and math.isfinite(v)]
    return max(vals) if vals else None


def rebuild_summary(directory) -> list:
    """Rebuild ``summary.csv`` from ``sweep.json`` and the point folders (atomically); returns its rows.

    Columns: ``index``, ``point``, the swept keys, ``status``, ``success``, ``iterations``,
    ``wall_time`` [s], ``build_time`` [s, 0 when the solver was reused], then the point's headline figures
    (the plan at every instant, :mod:`gaitopt.results.figures`): ``integral_J`` (the trapezoid over the plan
    at every instant), ``integral_J_quadrature`` (the optimiser's quadrature), ``peak_gdf_max`` [N m or N],
    ``worst_friction_usage``, ``worst_friction_leg``, ``min_normal_force`` [N], ``min_normal_force_leg``,
    ``positive_work`` [J per cycle], ``mean_positive_power`` [W], ``peak_positive_power`` [W], ``joule``,
    ``distance`` [m], ``cost_of_transport``, ``rms_gdf_max``, ``peak_dq_max`` [rad/s or m/s],
    ``motor_usage_max``, and per joint (by name) ``peak_gdf_<joint>``, ``rms_gdf_<joint>`` [N m or N],
    ``peak_dq_<joint>`` [rad/s or m/s], ``peak_power_<joint>`` [W]; then from the dense check
    (:data:`USAGE_COLUMNS`) the usage of each bound, value / limit (``usage_friction`` |F_t| / (mu F_n),
    ``usage_joint_velocity`` |dq| / limit, ``usage_effort`` |Q| / limit, ``usage_tilt`` tilt / bound), each with
    the leg or joint where it peaks (``..._at``). A point written by an older gaitopt (no
    ``headline.source``) has its figures computed from its folder. Points not done yet have status
    ``not done`` and empty figures. Each row dict also has ``status_kind`` (``solved``, ``failed``,
    ``not_done``), which is not written.
    """
    d = Path(directory)
    try:
        manifest = json.loads((d / MANIFEST).read_text(encoding="utf-8"))
    except (OSError, ValueError) as e:
        raise SweepError(f"not a sweep directory: cannot read {MANIFEST} ({e})", file=d) from None
    keys, rows, joints = manifest["keys"], [], []
    for pt in manifest["points"]:
        pdir = d / pt["name"]
        row = {"index": pt["index"], "point": pt["name"], **{k: pt["params"][k] for k in keys}}
        state = point_state(pdir)
        if state is not None:
            path = pdir / ("summary.json" if state == "solved" else FAILED_JSON)
            try:
                doc = json.loads(path.read_text(encoding="utf-8"))
            except (OSError, ValueError) as e:
                raise SweepError(f"unreadable ({e}); delete the point's folder to solve it again", file=path) from None
        if state == "solved":
            solver, info = doc.get("solver", {}), doc.get("sweep", {})
            head = _headline(doc, pdir)
            peaks = head.get("peak_gdf") or {}
            joints = joints or list(peaks)
            worst = head.get("worst_friction_usage") or {}
            fmin = head.get("min_normal_force") or {}
            if "wall_time" not in solver:  # kept in timing.json, out of summary.json
                try:
                    solver = {**solver, **json.loads((pdir / "timing.json").read_text(encoding="utf-8"))["solver"]}
                except (OSError, ValueError, KeyError, TypeError):
                    pass
            row.update(status=solver.get("status"), success=True, iterations=solver.get("iterations"),
                       wall_time=solver.get("wall_time"), build_time=info.get("build_time"),
                       integral_J=head.get("integral_J"),
                       integral_J_quadrature=head.get("integral_J_quadrature", solver.get("integral_J")),
                       peak_gdf_max=_largest(peaks), worst_friction_usage=worst.get("value"),
                       worst_friction_leg=worst.get("leg"), min_normal_force=fmin.get("value"),
                       min_normal_force_leg=fmin.get("leg"),
                       **{k: head.get(h) for k, h in (("positive_work", "positive_work"),
                                                      ("mean_positive_power", "mean_positive_power_total"),
                                                      ("peak_positive_power", "peak_positive_power"),
                                                      ("joule", "joule"), ("distance", "distance"),
                                                      ("cost_of_transport", "cost_of_transport"))},
                       rms_gdf_max=_largest(head.get("rms_gdf")), peak_dq_max=_largest(head.get("peak_dq")),
                       motor_usage_max=_largest(head.get("motor_usage")),
                       **{k: v for k, v in _usages(doc).items() if k != "min_normal_force"})
            for fig in JOINT_COLUMNS:
                row.update({f"{fig}_{j}": v for j, v in (head.get(fig) or {}).items()})
        elif state == "failed":
            row.update(status=doc.get("status"), success=False, iterations=doc.get("iterations"),
                       wall_time=doc.get("wall_time"), build_time=doc.get("build_time"))
        else:
            row.update(status="not done", success=False)
        row["status_kind"] = state or "not_done"
        rows.append(row)
    cols = ["index", "point", *keys, "status", "success", "iterations", "wall_time", "build_time",
            *FIGURE_COLUMNS, *[f"{fig}_{j}" for fig in JOINT_COLUMNS for j in joints],
            *[c for name in USAGE_COLUMNS for c in (name, f"{name}_at")]]
    lines = [",".join(_cell(c) for c in cols)] + [",".join(_cell(r.get(c)) for c in cols) for r in rows]
    write_atomic(d / SUMMARY_CSV, "\n".join(lines) + "\n")
    return rows


#: The usage columns of ``summary.csv`` and the dense-check item each is read from (value / bound).
USAGE_COLUMNS = {"usage_friction": "friction", "usage_joint_velocity": "joint velocity", "usage_effort": "effort",
                 "usage_tilt": "body tilt"}


def _usages(doc: dict) -> dict:
    """The usage of every bound in a point's dense check (value / bound, where), and its least normal force."""
    dense = doc.get("dense_check") if isinstance(doc.get("dense_check"), dict) else {}
    items = {i.get("name"): i for i in dense.get("items", []) if isinstance(i, dict)}
    out = {}
    for column, name in USAGE_COLUMNS.items():
        item = items.get(name, {})
        v, b = item.get("value"), item.get("bound")
        ok = isinstance(v, (int, float)) and isinstance(b, (int, float)) and b > 0 and math.isfinite(v)
        out[column] = abs(v) / b if ok else None
        out[f"{column}_at"] = item.get("where") if ok else None
    fn = items.get("normal force", {}).get("value")
    out["min_normal_force"] = fn if isinstance(fn, (int, float)) else None
    return out


def _cell(v) -> str:
    if v is None:
        return ""
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, float):
        text = repr(v)
    elif isinstance(v, (int, str)):
        text = str(v)
    else:
        text = json.dumps(v)
    return '"' + text.replace('"', '""') + '"' if any(c in text for c in ',"\n') else text


# --------------------------------------------------------------------------- progress

class Tracker:
    """Progress over the points of a sweep, read from the point folders as they appear.

    Parameters
    ----------
    progress : bool or callable
        True: a rich progress bar on stderr (done, failed, running, ETA); a callable is called
        with ``{"total", "done", "failed", "running"}`` on every change.
    states : list
        :func:`point_state` of every point at the start.
    directory : Path
    """

    def __init__(self, progress, states, directory):
        self.states, self.dir, self.total = list(states), Path(directory), len(states)
        self.names = [point_name(i, self.total) for i in range(self.total)]
        self.fn = progress if callable(progress) else None
        self.last, self.bar, self.task = None, None, None
        start = sum(s is not None for s in self.states)
        if progress is True:
            from rich.console import Console
            from rich.progress import (BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn,
                                       TimeRemainingColumn)

            self.bar = Progress(TextColumn("sweep"), BarColumn(), MofNCompleteColumn(),
                                TextColumn("{task.fields[failed]} failed, {task.fields[running]} running"),
                                TimeElapsedColumn(), TextColumn("ETA"), TimeRemainingColumn(),
                                console=Console(file=sys.stderr), transient=False)
            self.bar.start()
            self.task = self.bar.add_task("sweep", total=self.total, completed=start, failed=self._failed(), running=0)
        self._emit(0)

    def _failed(self):
        return sum(s == "failed" for s in self.states)

    def running(self, chunks, finished=()) -> None:
        """Poll the folders of the in-flight and just ``finished`` chunks (lists of point indices); update."""
        if self.bar is None and self.fn is None:
            return
        busy = 0
        for chunk in [*chunks, *finished]:
            for i in chunk:
                if self.states[i] is None:
                    self.states[i] = point_state(self.dir / self.names[i])
        for chunk in chunks:
            busy += any(self.states[i] is None for i in chunk)
        self._emit(busy)

    def _emit(self, busy):
        state = {"total": self.total, "done": sum(s is not None for s in self.states), "failed": self._failed(),
                 "running": busy}
        if state == self.last:
            return
        self.last = state
        if self.bar is not None:
            self.bar.update(self.task, completed=state["done"], failed=state["failed"], running=busy)
        if self.fn is not None:
            self.fn(dict(state))

    def close(self) -> None:
        """Read the final state of every point and stop the display."""
        if self.bar is not None:
            self.states = [s if s is not None else point_state(self.dir / n) for s, n in zip(self.states, self.names)]
            self.fn = None
            self._emit(0)
            self.bar.stop()
            self.bar = None
