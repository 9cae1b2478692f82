"""The result of a gait optimisation: arrays per shooting node, a summary, and its files.

A :class:`Result` holds one row per shooting node ``k = 0 .. K-1``. The stance
mask of node k holds on ``[time[k], time[k+1])`` (the gait's half-open
convention); the last node is an instant.

Files
-----
:meth:`Result.save` writes a directory with

``trajectory.csv``
    One row per node, comma separated, a header of named columns, floats
    written with ``repr`` (exact round trip; ``nan``/``inf`` as such):

    ================================  ==========================================
    ``time``                          node time [s]
    ``phase``                         phase index (int)
    ``stance_<leg>``                  1 if the leg stands, else 0
    ``base_x``, ``base_y``, ``base_z``  body frame origin, world [m]
    ``base_roll/pitch/yaw``           URDF roll-pitch-yaw of the body [rad]
    ``base_vx/vy/vz``                 body origin velocity, world [m/s]
    ``base_wx/wy/wz``                 body angular velocity omega, world [rad/s]
    ``base_ax/ay/az``                 body origin acceleration, world [m/s^2]
    ``base_alphax/alphay/alphaz``     body angular acceleration eps, world [rad/s^2]
    ``<joint>_q``, ``_dq``, ``_ddq``  joint position [rad or m] and derivatives
    ``<joint>_gdf``                   driving force [N m or N]
    ``<leg>_Fx``, ``_Fy``, ``_Fz``    ground-on-foot force, world [N]
    ``<leg>_foot_x/y/z``              foot contact point, world [m]
    ``J``                             optimal criterion J* at the node
    ================================  ==========================================

    Joints and legs follow the machine's order.
``summary.json``
    The summary dict plus a ``result`` block: ``schema``, ``version``, the
    machine (:func:`gaitopt.io.toml_machine.machine_to_table`), ``mu``, ``up``,
    ``n_nodes``. Non-finite floats of the summary are written as ``null``.
    Written last: a directory without it is an incomplete result.
PNG plots and ``animation.gif``
    See :mod:`gaitopt.plots` and :mod:`gaitopt.animation` (``plots=False`` skips them).
"""
from __future__ import annotations

import csv
import dataclasses
import json
import math
import os
import shutil
import tempfile
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from .conventions import rpy_to_matrix
from .errors import GaitoptError
from .model import Machine
from .state import State

__all__ = ["Result", "load_result", "SCHEMA", "SCHEMA_VERSION", "TRAJECTORY_FILE", "SUMMARY_FILE"]

SCHEMA = "gaitopt.result"
SCHEMA_VERSION = 1
TRAJECTORY_FILE = "trajectory.csv"
SUMMARY_FILE = "summary.json"
GIF_FILE = "animation.gif"

_BASE = (("base_position", "base_{}", ("x", "y", "z")), ("base_rpy", "base_{}", ("roll", "pitch", "yaw")),
         ("base_velocity", "base_v{}", "xyz"), ("base_angular_velocity", "base_w{}", "xyz"),
         ("base_acceleration", "base_a{}", "xyz"), ("base_angular_acceleration", "base_alpha{}", "xyz"))
_JOINT = (("q", "_q"), ("dq", "_dq"), ("ddq", "_ddq"), ("gdf", "_gdf"))
_FOOT = (("reactions", "_F{}", "xyz"), ("foot_position", "_foot_{}", "xyz"))


def _float_array(value, shape, name):
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise GaitoptError(f"Result.{name} must be numbers of shape {shape}") from None
    if a.shape != shape:
        raise GaitoptError(f"Result.{name} must have shape {shape}, got {a.shape}")
    a.flags.writeable = False
    return a


@dataclass(frozen=True, eq=False)
class Result:
    """Optimal motion and driving-force distribution over a gait program.

    Parameters
    ----------
    machine : Machine
    time : (K,) s
        Node times, non-decreasing.
    phase : (K,) int
        Index of the gait phase holding each node.
    stance : (K, N) bool
        Stance mask of each node (holds on ``[time[k], time[k+1])``).
    base_position : (K, 3) m
    base_rpy : (K, 3) rad
        URDF roll-pitch-yaw of the body, ``R = Rz(yaw) Ry(pitch) Rx(roll)``.
    base_velocity, base_angular_velocity : (K, 3) m/s, rad/s
        World frame.
    base_acceleration, base_angular_acceleration : (K, 3) m/s^2, rad/s^2
        World frame.
    q, dq, ddq : (K, N, 3) rad or m (and per s, per s^2)
        Joints of each leg from the body outwards.
    gdf : (K, N, 3) N m or N
        Generalised driving forces.
    reactions : (K, N, 3) N
        Force of the ground on each foot, world frame (zero for swing legs).
    foot_position : (K, N, 3) m
        Foot contact points, world frame.
    cost_density : (K,)
        The optimal criterion J* at each node.
    mu : float or None
        Friction coefficient of the ground, if known.
    up : (3,) or None
        Unit vector against gravity; ``None`` takes ``-gravity / |gravity|``.
    summary : dict
        JSON-serialisable: the problem as solved, solver status, statistics,
        headline figures (see :meth:`with_headline`).

    Arrays are copied and made read-only.
    """

    machine: Machine
    time: np.ndarray
    phase: np.ndarray
    stance: np.ndarray
    base_position: np.ndarray
    base_rpy: np.ndarray
    base_velocity: np.ndarray
    base_angular_velocity: np.ndarray
    base_acceleration: np.ndarray
    base_angular_acceleration: np.ndarray
    q: np.ndarray
    dq: np.ndarray
    ddq: np.ndarray
    gdf: np.ndarray
    reactions: np.ndarray
    foot_position: np.ndarray
    cost_density: np.ndarray
    mu: float | None = None
    up: np.ndarray | None = None
    summary: dict = field(default_factory=dict)

    def __post_init__(self):
        if not isinstance(self.machine, Machine):
            raise GaitoptError(f"Result.machine must be a Machine, got {type(self.machine).__name__}")
        if np.ndim(self.time) != 1 or np.size(self.time) < 1:
            raise GaitoptError(f"Result.time must be a non-empty 1-D array, got shape {np.shape(self.time)}")
        K, N = np.size(self.time), self.machine.n_legs
        setf = lambda name, shape: object.__setattr__(self, name, _float_array(getattr(self, name), shape, name))
        setf("time", (K,))
        if not np.all(np.isfinite(self.time)) or np.any(np.diff(self.time) < 0):
            raise GaitoptError("Result.time must be finite and non-decreasing")
        ph = np.asarray(self.phase)
        if ph.shape != (K,) or (ph.size and not np.all(np.asarray(ph, dtype=float) == np.round(ph))):
            raise GaitoptError(f"Result.phase must be {K} integers, got shape {ph.shape}")
        ph = ph.astype(int)
        ph.flags.writeable = False
        object.__setattr__(self, "phase", ph)
        st = np.asarray(self.stance)
        if st.shape != (K, N) or not np.all((st == 0) | (st == 1)):
            raise GaitoptError(f"Result.stance must be booleans of shape {(K, N)}, got shape {st.shape}")
        st = st.astype(bool)
        st.flags.writeable = False
        object.__setattr__(self, "stance", st)
        for name, _, _ in _BASE:
            setf(name, (K, 3))
        for name in ("q", "dq", "ddq", "gdf", "reactions", "foot_position"):
            setf(name, (K, N, 3))
        setf("cost_density", (K,))
        if self.mu is not None:
            try:
                mu = float(self.mu)
            except (TypeError, ValueError):
                raise GaitoptError(f"Result.mu must be a number or None, got {self.mu!r}") from None
            if not (math.isfinite(mu) and mu > 0):
                raise GaitoptError(f"Result.mu must be finite and > 0, got {self.mu!r}")
            object.__setattr__(self, "mu", mu)
        up = -self.machine.gravity_array if self.up is None else self.up
        up = _float_array(up, (3,), "up").copy()
        n = np.linalg.norm(up)
        if not (np.isfinite(n) and n > 1e-12):
            raise GaitoptError("Result.up must be a non-zero vector (or the machine needs gravity)")
        up /= n
        up.flags.writeable = False
        object.__setattr__(self, "up", up)
        if self.summary is None:
            object.__setattr__(self, "summary", {})
        if not isinstance(self.summary, dict):
            raise GaitoptError(f"Result.summary must be a dict, got {type(self.summary).__name__}")
        object.__setattr__(self, "summary", dict(self.summary))

    # -- sizes and views ---------------------------------------------------------
    @property
    def n_nodes(self) -> int:
        """K, the number of shooting nodes."""
        return self.time.shape[0]

    @property
    def n_legs(self) -> int:
        return self.machine.n_legs

    @property
    def duration(self) -> float:
        """``time[-1] - time[0]`` [s]."""
        return float(self.time[-1] - self.time[0])

    @property
    def gdf_by_joint(self) -> dict:
        """``{joint_name: (K,) GDF [N m or N]}`` in the machine's joint order."""
        return {name: self.gdf[:, j, i] for j, leg in enumerate(self.machine.legs)
                for i, name in enumerate(leg.joint_names)}

    @property
    def q_by_joint(self) -> dict:
        """``{joint_name: (K,) position [rad or m]}``."""
        return {name: self.q[:, j, i] for j, leg in enumerate(self.machine.legs)
                for i, name in enumerate(leg.joint_names)}

    @property
    def reactions_by_leg(self) -> dict:
        """``{leg_name: (K, 3) ground-on-foot force [N], world}``."""
        return {name: self.reactions[:, j] for j, name in enumerate(self.machine.leg_names)}

    @property
    def normal_force(self) -> np.ndarray:
        """(K, N) normal component ``F . up`` of the reactions [N]."""
        return self.reactions @ self.up

    @property
    def tangential_force(self) -> np.ndarray:
        """(K, N) magnitude of the reactions' component perpendicular to ``up`` [N]."""
        ft = self.reactions - self.normal_force[..., None] * self.up
        return np.linalg.norm(ft, axis=-1)

    def friction_usage(self, mu: float | None = None) -> np.ndarray:
        """(K, N) friction-cone usage ``|F_t| / (mu F_n)`` of stance legs; NaN for swing legs.

        ``F_n = F . up`` and ``F_t = F - F_n up``. A stance leg with ``F_n <= 0``
        (the ground would pull) has usage ``inf``. Values above 1 leave the cone.

        Parameters
        ----------
        mu : float, optional
            Friction coefficient; defaults to :attr:`mu`.

        Raises
        ------
        GaitoptError
            If no friction coefficient is known.
        """
        mu = self.mu if mu is None else float(mu)
        if mu is None or not mu > 0:
            raise GaitoptError("friction_usage needs a friction coefficient mu > 0 (the result has none)")
        fn, ft = self.normal_force, self.tangential_force
        with np.errstate(divide="ignore", invalid="ignore"):
            usage = np.where(fn > 0, ft / (mu * np.where(fn > 0, fn, 1.0)), np.inf)
        return np.where(self.stance, usage, np.nan)

    def stance_intervals(self, leg) -> list:
        """Stance intervals ``[(t_start, t_end), ...]`` [s] of one leg (name or index).

        A run of stance nodes ``k0 .. k1`` covers ``[time[k0], time[k1 + 1]]``
        (``time[k1]`` when ``k1`` is the last node).
        """
        j = leg if isinstance(leg, (int, np.integer)) else self.machine.leg_index(leg)
        s, t, K = self.stance[:, j], self.time, self.n_nodes
        out, k = [], 0
        while k < K:
            if not s[k]:
                k += 1
                continue
            k0 = k
            while k < K and s[k]:
                k += 1
            out.append((float(t[k0]), float(t[min(k, K - 1)])))
        return out

    def state(self, k: int) -> State:
        """The :class:`gaitopt.State` at node ``k`` (base rotation from :attr:`base_rpy`)."""
        k = range(self.n_nodes)[k]
        return State(self.base_position[k], rpy_to_matrix(self.base_rpy[k]), self.base_velocity[k],
                     self.base_angular_velocity[k], self.base_acceleration[k],
                     self.base_angular_acceleration[k], self.q[k], self.dq[k], self.ddq[k])

    # -- headline figures --------------------------------------------------------
    def integral_J(self) -> float:
        """Trapezoidal integral of :attr:`cost_density` over :attr:`time`."""
        c, t = self.cost_density, self.time
        return float(np.sum(0.5 * (c[1:] + c[:-1]) * np.diff(t))) if self.n_nodes > 1 else 0.0

    def peak_gdf(self) -> dict:
        """``{joint_name: max_k |gdf|}`` [N m or N] (NaN nodes ignored)."""
        return {n: float(np.nanmax(np.abs(v))) if np.any(np.isfinite(v)) else math.nan
                for n, v in self.gdf_by_joint.items()}

    def worst_friction_usage(self) -> dict | None:
        """``{"value", "leg", "time"}`` of the largest friction usage, or None (no mu / no stance)."""
        if self.mu is None:
            return None
        u = self.friction_usage()
        u = np.where(np.isnan(u), -np.inf, u)
        k, j = np.unravel_index(int(np.argmax(u)), u.shape)
        if u[k, j] == -np.inf:
            return None
        return {"value": float(u[k, j]), "leg": self.machine.leg_names[j], "time": float(self.time[k])}

    def headline(self) -> dict:
        """Headline figures: ``integral_J``, ``peak_gdf``, ``worst_friction_usage``."""
        return {"integral_J": self.integral_J(), "peak_gdf": self.peak_gdf(),
                "worst_friction_usage": self.worst_friction_usage()}

    def with_headline(self) -> "Result":
        """A copy whose ``summary["headline"]`` holds :meth:`headline`."""
        return dataclasses.replace(self, summary={**self.summary, "headline": self.headline()})

    # -- tables --------------------------------------------------------------------
    def columns(self) -> dict:
        """``{column_name: (K,) array}`` of ``trajectory.csv``, in file order (see the module docstring)."""
        cols = {"time": self.time, "phase": self.phase}
        legs = self.machine.legs
        for j, leg in enumerate(legs):
            cols[f"stance_{leg.name}"] = self.stance[:, j].astype(int)
        for attr, pattern, comps in _BASE:
            for i, c in enumerate(comps):
                cols[pattern.format(c)] = getattr(self, attr)[:, i]
        for j, leg in enumerate(legs):
            for i, name in enumerate(leg.joint_names):
                for attr, suffix in _JOINT:
                    cols[name + suffix] = getattr(self, attr)[:, j, i]
        for j, leg in enumerate(legs):
            for attr, pattern, comps in _FOOT:
                for i, c in enumerate(comps):
                    cols[leg.name + pattern.format(c)] = getattr(self, attr)[:, j, i]
        cols["J"] = self.cost_density
        if len(cols) != len(_column_names(self.machine)):
            raise GaitoptError("trajectory column names collide; rename the legs or joints "
                               "(a joint name plus _q/_dq/_ddq/_gdf equals another column)")
        return cols

    def to_pandas(self):
        """A ``pandas.DataFrame`` with the columns of ``trajectory.csv``.

        Raises
        ------
        GaitoptError
            If pandas is not installed (it is not a dependency of gaitopt).
        """
        try:
            import pandas as pd
        except ImportError:
            raise GaitoptError("Result.to_pandas() needs pandas, which is not installed; "
                               "install pandas or use Result.columns()") from None
        return pd.DataFrame({k: np.array(v) for k, v in self.columns().items()})

    # -- files -----------------------------------------------------------------------
    def summary_document(self) -> dict:
        """The content of ``summary.json``: the summary plus the ``result`` block (JSON types)."""
        from .io.toml_machine import machine_to_table

        if "result" in self.summary:
            raise GaitoptError("summary key 'result' is reserved for the result block", key="result")
        doc = _jsonable(self.summary, "summary")
        doc["result"] = {"schema": SCHEMA, "version": SCHEMA_VERSION, "n_nodes": self.n_nodes,
                         "mu": self.mu, "up": [float(v) for v in self.up],
                         "machine": _jsonable(machine_to_table(self.machine), "machine")}
        return doc

    def save(self, directory, *, plots: bool = True, overwrite: bool = True) -> Path:
        """Write the result directory atomically (see the module docstring for its files).

        Everything is built in a hidden sibling directory ``.<name>.<random>.partial``
        and renamed into place; ``summary.json`` is written last. A previous result
        at ``directory`` is moved aside, replaced, then deleted. On any failure
        (including KeyboardInterrupt) the partial directory is removed and a
        previous result stays as it was.

        Parameters
        ----------
        directory : str or Path
        plots : bool
            Also write the PNG plots and ``animation.gif``.
        overwrite : bool
            Replace an existing result at ``directory``; if False, that is an error.

        Returns
        -------
        Path
            The result directory.

        Raises
        ------
        GaitoptError
            ``directory`` exists and is not a result directory (or ``overwrite``
            is False), or the summary is not JSON-serialisable.
        """
        target = Path(os.path.abspath(directory))
        if target.exists():
            if not target.is_dir():
                raise GaitoptError("exists and is not a directory", file=target)
            if not overwrite:
                raise GaitoptError("exists (pass overwrite=True to replace it)", file=target)
            names = {p.name for p in target.iterdir()}
            if names and not names & {SUMMARY_FILE, TRAJECTORY_FILE}:
                raise GaitoptError("exists and is not a gaitopt result directory; refusing to replace it",
                                   file=target)
        document = json.dumps(self.summary_document(), indent=2, allow_nan=False) + "\n"
        columns = self.columns()
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = Path(tempfile.mkdtemp(prefix=f".{target.name}.", suffix=".partial", dir=target.parent))
        try:
            _write_csv(tmp / TRAJECTORY_FILE, columns)
            if plots:
                from . import animation, plots as plotting

                plotting.save_all(self, tmp)
                animation.stick_figure_gif(self, tmp / GIF_FILE)
            _write_text(tmp / SUMMARY_FILE, document)
            _move_into_place(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return target


# ------------------------------------------------------------------------------ helpers

def _jsonable(value, key):
    """JSON types of ``value``: numpy scalars and arrays, tuples; non-finite floats -> None."""
    if value is None or isinstance(value, (str, bool)):
        return value
    if isinstance(value, np.bool_):
        return bool(value)
    if isinstance(value, (int, np.integer)):
        return int(value)
    if isinstance(value, (float, np.floating)):
        return float(value) if math.isfinite(value) else None
    if isinstance(value, dict):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise GaitoptError(f"keys must be strings, got {k!r}", key=key)
            out[k] = _jsonable(v, f"{key}.{k}")
        return out
    if isinstance(value, np.ndarray):
        value = value.tolist()
    if isinstance(value, (list, tuple)):
        return [_jsonable(v, f"{key}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, os.PathLike):
        return os.fspath(value)
    raise GaitoptError(f"is not JSON-serialisable ({type(value).__name__})", key=key)


def _write_text(path: Path, text: str):
    with open(path, "w", encoding="utf-8", newline="") as f:
        f.write(text)
        f.flush()
        os.fsync(f.fileno())


def _write_csv(path: Path, columns: dict):
    names = list(columns)
    cells = [[repr(v) for v in np.asarray(a).tolist()] for a in columns.values()]
    with open(path, "w", encoding="utf-8", newline="") as f:
        w = csv.writer(f, lineterminator="\n")
        w.writerow(names)
        w.writerows(zip(*cells))
        f.flush()
        os.fsync(f.fileno())


def _move_into_place(tmp: Path, target: Path):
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


def _read_summary(path: Path) -> dict:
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
    if not isinstance(block, dict):
        raise GaitoptError("missing the 'result' block", file=path, key="result")
    for k in ("schema", "version", "machine", "n_nodes", "up"):
        if k not in block:
            raise GaitoptError("missing", file=path, key=f"result.{k}")
    if block["schema"] != SCHEMA:
        raise GaitoptError(f"unknown schema {block['schema']!r} (expected {SCHEMA!r})", file=path,
                           key="result.schema")
    if not isinstance(block["version"], int) or block["version"] > SCHEMA_VERSION:
        raise GaitoptError(f"unsupported version {block['version']!r} (this gaitopt reads <= {SCHEMA_VERSION})",
                           file=path, key="result.version")
    return doc


def _read_csv(path: Path, needed: list, n_nodes: int) -> dict:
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
        col = header.index(c)
        vals = np.empty(n_nodes)
        for i, row in enumerate(data):
            try:
                vals[i] = float(row[col])
            except ValueError:
                raise GaitoptError(f"line {i + 2}: not a number: {row[col]!r}", file=path, key=c) from None
        out[c] = vals
    return out


def load_result(directory) -> Result:
    """Read a result directory written by :meth:`Result.save`.

    Parameters
    ----------
    directory : str or Path

    Returns
    -------
    Result
        With the machine rebuilt from ``summary.json`` and the summary without its
        ``result`` block.

    Raises
    ------
    GaitoptError
        Naming the file and, where it applies, the column or key: a missing
        directory, a missing ``summary.json`` (an incomplete result), malformed
        JSON or CSV, missing columns, non-numeric cells, a row count that does
        not match, an invalid machine table.
    """
    from .io.toml_machine import machine_from_table

    root = Path(directory)
    if not root.is_dir():
        raise GaitoptError("no such result directory", file=root)
    spath = root / SUMMARY_FILE
    doc = _read_summary(spath)
    block = doc.pop("result")
    machine = machine_from_table(block["machine"], spath, key_prefix="result.machine")
    n_nodes = block["n_nodes"]
    if isinstance(n_nodes, bool) or not isinstance(n_nodes, int) or n_nodes < 1:
        raise GaitoptError(f"must be an integer >= 1, got {n_nodes!r}", file=spath, key="result.n_nodes")
    names = _column_names(machine)
    cpath = root / TRAJECTORY_FILE
    cols = _read_csv(cpath, names, n_nodes)
    for c in ["phase"] + [n for n in names if n.startswith("stance_")]:
        v = cols[c]
        if not np.all(v == np.round(v)) or (c != "phase" and not np.all((v == 0) | (v == 1))):
            raise GaitoptError("must hold integers" + ("" if c == "phase" else " 0 or 1"), file=cpath, key=c)
    K, N = n_nodes, machine.n_legs
    legs = machine.legs
    kw = {"time": cols["time"], "phase": cols["phase"].astype(int),
          "stance": np.stack([cols[f"stance_{leg.name}"] for leg in legs], axis=1).astype(bool),
          "cost_density": cols["J"]}
    for attr, pattern, comps in _BASE:
        kw[attr] = np.stack([cols[pattern.format(c)] for c in comps], axis=1)
    for attr, suffix in _JOINT:
        kw[attr] = np.array([[cols[n + suffix] for n in leg.joint_names] for leg in legs]).transpose(2, 0, 1)
    for attr, pattern, comps in _FOOT:
        kw[attr] = np.array([[cols[leg.name + pattern.format(c)] for c in comps] for leg in legs]
                            ).transpose(2, 0, 1)
    assert kw["q"].shape == (K, N, 3)
    try:
        return Result(machine=machine, mu=block.get("mu"), up=block["up"], summary=doc, **kw)
    except GaitoptError as e:
        raise GaitoptError(e.reason, file=root) from None


def _column_names(machine: Machine) -> list:
    """Column names of ``trajectory.csv`` for ``machine`` (without building a Result)."""
    names = ["time", "phase"] + [f"stance_{leg.name}" for leg in machine.legs]
    names += [pattern.format(c) for _, pattern, comps in _BASE for c in comps]
    names += [n + s for leg in machine.legs for n in leg.joint_names for _, s in _JOINT]
    names += [leg.name + p.format(c) for leg in machine.legs for _, p, comps in _FOOT for c in comps]
    return names + ["J"]
