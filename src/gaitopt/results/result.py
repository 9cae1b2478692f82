"""The result of a gait optimisation: arrays per shooting node, a summary, and its files.

A :class:`Result` holds one row per shooting node ``k = 0 .. K-1``. The stance
mask of node k holds on ``[time[k], time[k+1])`` (the gait's half-open
convention); the last node is an instant.

Files
-----
:meth:`Result.save` writes a directory holding:

- ``trajectory.csv``: one row per node, a header of named columns, floats in
  ``repr`` form (exact round trip, ``nan``/``inf`` allowed); legs and joints in
  the machine's order, vectors in the world frame:
  ``time`` [s], ``phase`` (int), ``stance_<leg>`` (1 stance, 0 swing);
  ``base_x/y/z`` [m]; ``base_roll/pitch/yaw`` (URDF rpy) [rad];
  ``base_vx/vy/vz`` [m/s]; ``base_wx/wy/wz`` (omega) [rad/s];
  ``base_ax/ay/az`` [m/s^2]; ``base_alphax/alphay/alphaz`` (eps) [rad/s^2];
  for a plan whose accelerations vary linearly on its intervals, then
  ``base_jx/jy/jz`` [m/s^3] and ``base_jalphax/jalphay/jalphaz`` [rad/s^3] (their
  rates on the interval each node starts); for a plan on terrain, per leg
  ``<leg>_nx/ny/nz``, the ground normal under the foot;
  per joint ``<joint>_q``, ``<joint>_dq``, ``<joint>_ddq`` [rad or m, per s,
  per s^2] and ``<joint>_gdf`` [N m or N]; per leg ``<leg>_Fx/Fy/Fz`` (force
  of the ground on the foot) [N] and ``<leg>_foot_x/y/z`` [m]; ``J`` (J*).
- ``summary.json``: the summary plus a ``result`` block (``schema``,
  ``version``, ``n_nodes``, ``mu``, ``up`` and the machine as
  :func:`gaitopt.machine.toml_io.machine_to_table`). Non-finite floats of the
  summary become ``null``, tuples lists. Written last: a directory without it
  is an incomplete result.
- the PNG plots of :func:`gaitopt.results.plots.save_all` and ``animation.gif``
  (:func:`gaitopt.results.animation.stick_figure_gif`), unless ``plots=False``.
"""
from __future__ import annotations

import dataclasses
import json
import shutil
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..conventions import rpy_to_matrix
from ..errors import GaitoptError
from ..machine.model import Machine
from .files import (BASE_COLUMNS, optional_columns, PER_LEG_ARRAYS, SCHEMA, SCHEMA_VERSION, SUMMARY_FILE, TRAJECTORY_FILE,
                        check_output_dir, first_non_finite, jsonable, column_layout, move_into_place,
                        non_finite_key, read_csv, read_summary, recover, write_csv, write_text, writing)
from ..mechanics.state import State

__all__ = ["Result", "load_result", "SCHEMA", "SCHEMA_VERSION", "TRAJECTORY_FILE", "SUMMARY_FILE", "TIMING_FILE"]

#: Wall-clock timings [s] of the summary's ``solver`` block, written to :data:`TIMING_FILE` rather than
#: ``summary.json`` so that solving the same problem again reproduces ``summary.json`` byte for byte.
TIMING_FILE = "timing.json"
TIMING_KEYS = ("wall_time", "build_time", "total_wall_time", "total_build_time")


def _float_array(value, shape, name):
    try:
        a = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise GaitoptError(f"Result.{name} must be numbers of shape {shape}") from None
    if a.shape != shape:
        raise GaitoptError(f"Result.{name} must have shape {shape}, got {a.shape}")
    a.flags.writeable = False
    return a


def _int_array(value, shape, name, dtype):
    a = _float_array(value, shape, name)
    if not np.all(a == np.round(a)) or (dtype is bool and not np.all(a * a == a)):
        raise GaitoptError(f"Result.{name} must hold {'booleans' if dtype is bool else 'integers'}")
    a = a.astype(dtype)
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
    base_jerk, base_angular_jerk : (K, 3) m/s^3, rad/s^3, or None
        Rates of change of those accelerations on the interval each node starts, for a plan whose
        accelerations vary linearly on an interval (``solver.body_acceleration = "linear"``); None: constant.
        For a plan with projected accelerations, the rates of its controls.
    base_control, base_angular_control : (K, 3) m/s^2, rad/s^2, or None
        For a plan whose supports of fewer than three feet move under projected accelerations
        (``solver.underactuated = "projected"``): the wanted accelerations (the controls) at each node, which the
        plan projects onto what the support allows at every instant (``base_acceleration`` is the projection at
        the node); None otherwise.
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
    #: (K, 6) motion-condition residuals of a sampled plan (see :mod:`gaitopt.mechanics.general`): the first
    #: 1 (two-support, N m), 3 (one-support, N m) or 6 (flight, N then N m) entries of each row; None for
    #: node results and stored results.
    motion_conditions: np.ndarray | None = None
    base_jerk: np.ndarray | None = None
    base_angular_jerk: np.ndarray | None = None
    #: (K, N, 3) the unit ground normal under each foot (of its foothold in stance) for a plan on terrain;
    #: None: ``up`` everywhere (flat ground).
    ground_normal: np.ndarray | None = None
    base_control: np.ndarray | None = None
    base_angular_control: np.ndarray | None = None

    def __post_init__(self):
        if not isinstance(self.machine, Machine):
            raise GaitoptError(f"Result.machine must be a Machine, got {type(self.machine).__name__}")
        K, N = np.size(self.time), self.machine.n_legs
        if np.ndim(self.time) != 1 or K < 1:
            raise GaitoptError(f"Result.time must be a non-empty 1-D array, got shape {np.shape(self.time)}")
        put = lambda name, value: object.__setattr__(self, name, value)
        shapes = [("time", (K,)), ("cost_density", (K,))] + [(n, (K, 3)) for n, _, _ in BASE_COLUMNS]
        for name, shape in shapes + [(n, (K, N, 3)) for n in PER_LEG_ARRAYS]:
            put(name, _float_array(getattr(self, name), shape, name))
        if not np.all(np.isfinite(self.time)) or np.any(np.diff(self.time) < 0):
            raise GaitoptError("Result.time must be finite and non-decreasing")
        if (self.base_jerk is None) != (self.base_angular_jerk is None):
            raise GaitoptError("Result.base_jerk and Result.base_angular_jerk must be given together")
        if (self.base_control is None) != (self.base_angular_control is None):
            raise GaitoptError("Result.base_control and Result.base_angular_control must be given together")
        for name in ("base_jerk", "base_angular_jerk", "base_control", "base_angular_control"):
            if getattr(self, name) is not None:
                put(name, _float_array(getattr(self, name), (K, 3), name))
        if self.ground_normal is not None:
            gn = _float_array(self.ground_normal, (K, N, 3), "ground_normal")
            norms = np.linalg.norm(gn, axis=-1)
            if not np.all(np.abs(norms - 1.0) < 1e-6):
                raise GaitoptError("Result.ground_normal must hold unit vectors")
            put("ground_normal", gn)
        put("phase", _int_array(self.phase, (K,), "phase", int))
        put("stance", _int_array(self.stance, (K, N), "stance", bool))
        if self.mu is not None:
            mu = _float_array(self.mu, (), "mu")
            if not (np.isfinite(mu) and mu > 0):
                raise GaitoptError(f"Result.mu must be finite and > 0, got {self.mu!r}")
            put("mu", float(mu))
        up = _float_array(-self.machine.gravity_array if self.up is None else self.up, (3,), "up")
        n = np.linalg.norm(up)
        if not (np.isfinite(n) and n > 1e-12):
            raise GaitoptError("Result.up must be a non-zero vector (or the machine needs gravity)")
        put("up", _float_array(up / n, (3,), "up"))
        summary = {} if self.summary is None else self.summary
        if not isinstance(summary, dict):
            raise GaitoptError(f"Result.summary must be a dict, got {type(summary).__name__}")
        put("summary", dict(summary))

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
    def reactions_by_leg(self) -> dict:
        """``{leg_name: (K, 3) ground-on-foot force [N], world}``."""
        return {name: self.reactions[:, j] for j, name in enumerate(self.machine.leg_names)}

    @property
    def normal_force(self) -> np.ndarray:
        """(K, N) normal component ``F . n`` of the reactions [N]: ``n`` the ground normal under the foot
        (:attr:`ground_normal`), ``up`` on flat ground."""
        if self.ground_normal is not None:
            return np.einsum("kjc,kjc->kj", self.reactions, self.ground_normal)
        return self.reactions @ self.up

    @property
    def tangential_force(self) -> np.ndarray:
        """(K, N) magnitude of the reactions' component along the ground (perpendicular to its normal) [N]."""
        n = self.up if self.ground_normal is None else self.ground_normal
        ft = self.reactions - self.normal_force[..., None] * n
        return np.linalg.norm(ft, axis=-1)

    def friction_usage(self, mu: float | None = None) -> np.ndarray:
        """(K, N) friction-cone usage ``|F_t| / (mu F_n)`` of stance legs; NaN for swing legs.

        ``F_n = F . n`` and ``F_t = F - F_n n``, ``n`` the ground normal (``up`` on flat ground). A stance leg with ``F_n <= 0``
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
        d = np.diff(np.concatenate([[0], self.stance[:, j].astype(int), [0]]))
        t, last = self.time, self.n_nodes - 1
        return [(float(t[a]), float(t[min(b, last)])) for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))]

    def state(self, k: int) -> State:
        """The :class:`gaitopt.State` at node ``k`` (base rotation from :attr:`base_rpy`)."""
        k = range(self.n_nodes)[k]
        return State(self.base_position[k], rpy_to_matrix(self.base_rpy[k]), self.base_velocity[k],
                     self.base_angular_velocity[k], self.base_acceleration[k],
                     self.base_angular_acceleration[k], self.q[k], self.dq[k], self.ddq[k])

    # -- headline figures --------------------------------------------------------
    def figures(self, per_interval: int | None = None):
        """The headline figures of the plan at every instant (:func:`gaitopt.results.figures.figures`): from
        :meth:`dense` when the result carries its plan, else from its rows as they are."""
        from .figures import figures

        return figures(self, per_interval)

    def integral_J(self) -> float:
        """The headline integral of J* [the weights' unit x (N m)^2 x s]: the trapezoid over the plan at every
        instant (:meth:`figures`; over the rows as they are for a result without a plan record).

        The optimiser's own quadrature (its objective: the left-point rule on the nodes and interior points)
        is ``summary["solver"]["integral_J"]``, ``headline()["integral_J_quadrature"]``.
        """
        return self.figures().integral_J

    def peak_gdf(self) -> dict:
        """``{joint_name: max |gdf|}`` [N m or N] over the plan at every instant (:meth:`figures`)."""
        return dict(self.figures().peak_gdf)

    def worst_friction_usage(self) -> dict | None:
        """``{"value", "leg", "time"}`` of the largest friction usage over the plan at every instant
        (:meth:`figures`), or None (no mu / no stance)."""
        w = self.figures().worst_friction_usage
        return None if w is None else dict(w)

    def headline(self) -> dict:
        """The ``headline`` block of ``summary.json``: :meth:`figures` as a dict
        (:meth:`gaitopt.results.figures.Figures.to_dict`)."""
        return self.figures().to_dict()

    def with_headline(self) -> "Result":
        """A copy whose ``summary["headline"]`` holds :meth:`headline`."""
        return dataclasses.replace(self, summary={**self.summary, "headline": self.headline()})

    # -- tables --------------------------------------------------------------------
    def columns(self) -> dict:
        """``{column_name: (K,) array}`` of ``trajectory.csv``, in file order (see the module docstring)."""
        layout = column_layout(self.machine, jerk=self.base_jerk is not None, normals=self.ground_normal is not None,
                               control=self.base_control is not None)
        cols = {name: getattr(self, attr)[(slice(None),) + idx] for name, attr, idx in layout}
        if len(cols) != len(layout):
            raise GaitoptError("trajectory column names collide; rename the legs or joints "
                               "(a joint name plus _q/_dq/_ddq/_gdf equals another column)")
        return {k: v.astype(int) if v.dtype == bool else v for k, v in cols.items()}

    def to_pandas(self):
        """A ``pandas.DataFrame`` of :meth:`columns`; GaitoptError if pandas (not a dependency) is missing."""
        try:
            import pandas as pd
        except ImportError:
            raise GaitoptError("Result.to_pandas() needs pandas, which is not installed; "
                               "pip install 'gaitopt[pandas]', or use Result.columns()") from None
        return pd.DataFrame({k: np.array(v) for k, v in self.columns().items()})

    # -- the plan between the nodes --------------------------------------------------
    def sample(self, times) -> "Result":
        """The plan at any instants [s], consistent with its own dynamics (:func:`gaitopt.results.sampling.sample`)."""
        from .sampling import sample

        return sample(self, times)

    def dense(self, per_interval: int = 10) -> "Result":
        """The plan at ``per_interval`` instants of every interval and on both sides of every node (the left
        limit first) and so of every stance switch (:func:`gaitopt.results.sampling.dense`)."""
        from .sampling import dense

        return dense(self, per_interval)

    # -- files -----------------------------------------------------------------------
    def timing_document(self) -> dict:
        """The content of ``timing.json``: the wall-clock timings [s] of the summary's ``solver`` block."""
        solver = self.summary.get("solver")
        if not isinstance(solver, dict):
            return {}
        timing = {k: solver[k] for k in TIMING_KEYS if k in solver}
        return {"solver": jsonable(timing, "solver")} if timing else {}

    def summary_document(self) -> dict:
        """The content of ``summary.json``: the summary plus the ``result`` block (JSON types)."""
        from ..machine.toml_io import machine_to_table

        if "result" in self.summary:
            raise GaitoptError("summary key 'result' is reserved for the result block", key="result")
        doc = jsonable(self.summary, "summary")
        if isinstance(doc.get("solver"), dict):
            doc["solver"] = {k: v for k, v in doc["solver"].items() if k not in TIMING_KEYS}
        doc["result"] = {"schema": SCHEMA, "version": SCHEMA_VERSION, "n_nodes": self.n_nodes,
                         "mu": self.mu, "up": [float(v) for v in self.up],
                         "machine": jsonable(machine_to_table(self.machine), "machine")}
        return doc

    def save(self, directory, *, plots: bool = True, overwrite: bool = True, plot_options=None, extra=None) -> Path:
        """Write the result directory atomically (see the module docstring for its files).

        Everything is built in a hidden sibling ``.<name>.<random>.partial``
        (``summary.json`` last) and renamed into place; a previous result is moved
        aside, replaced, then deleted, under a journal that makes the replacement
        crash-safe (:func:`gaitopt.results.files.move_into_place`; a replacement a
        crash interrupted is recovered first). On any failure (KeyboardInterrupt too)
        the partial directory is removed and a previous result stays as it was. A
        result with a NaN or an infinity in any column (or a NaN in its summary) is
        refused: nothing is written.

        Parameters
        ----------
        directory : str or Path
        plots : bool
            Also write the plots, ``animation.gif`` and ``report.html``
            (:func:`gaitopt.results.report.write_outputs`).
        overwrite : bool
            Replace an existing result at ``directory``; if False, that is an error.
        plot_options : dict, optional
            Keyword arguments of :func:`gaitopt.results.report.write_outputs` (format, dpi, fps, width, view).
        extra : dict, optional
            ``{file name: text}`` of further files written in the folder, with the rest (atomically).

        Returns
        -------
        Path
            The result directory.

        Raises
        ------
        GaitoptError
            ``directory`` exists and is not a result directory (or ``overwrite``
            is False), its parent is not writable, the result is not finite (naming
            the column and the node), or the summary is not JSON-serialisable.
        """
        target = check_output_dir(directory, overwrite)
        columns = self.columns()
        bad = first_non_finite(columns)
        if bad is not None:
            name, k = bad
            raise GaitoptError(f"not written: the result is not finite ({columns[name][k]} in column '{name}' at "
                               f"node {k}, t={self.time[k]:.6g} s)", file=target)
        key = non_finite_key(self.summary, allowed=("summary.headline.worst_friction_usage.value",
                                                        "summary.dense_check.*"))  # a pulling foot: usage inf
        if key is not None:
            raise GaitoptError(f"not written: the result is not finite (NaN at {key})", file=target)
        document = json.dumps(self.summary_document(), indent=2, allow_nan=False) + "\n"
        target.parent.mkdir(parents=True, exist_ok=True)
        tmp = target.parent / f".{target.name}.{uuid.uuid4().hex[:12]}.partial"
        with writing():
            return self._write(tmp, target, columns, document, plots, plot_options, extra)

    def _write(self, tmp, target, columns, document, plots, plot_options=None, extra=None) -> Path:
        from .files import make_partial  # honours the umask; records its writer, so that an abandoned one is
        make_partial(tmp)                # cleaned by a later write (files.clean_partials)
        try:
            write_csv(tmp / TRAJECTORY_FILE, columns)
            if plots:
                from .report import write_outputs

                write_outputs(self, tmp, **(plot_options or {}))
            for name, text in (extra or {}).items():
                write_text(tmp / name, text)
            timing = self.timing_document()
            if timing:
                write_text(tmp / TIMING_FILE, json.dumps(timing, indent=2, allow_nan=False) + "\n")
            write_text(tmp / SUMMARY_FILE, document)
            move_into_place(tmp, target)
        except BaseException:
            shutil.rmtree(tmp, ignore_errors=True)
            raise
        return target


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
        Naming the file and the column or key: missing directory, missing
        ``summary.json`` (incomplete result), malformed JSON or CSV, missing
        columns, bad cells, wrong row count, invalid machine table.
    """
    from ..machine.toml_io import machine_from_table

    root = Path(directory)
    recover(root)
    if not root.is_dir():
        raise GaitoptError("no such result directory", file=root)
    spath = root / SUMMARY_FILE
    doc = read_summary(spath)
    block = doc.pop("result")
    timing = _read_timing(root / TIMING_FILE)
    if timing and isinstance(doc.get("solver"), dict):
        doc["solver"] = {**doc["solver"], **timing}
    machine = machine_from_table(block["machine"], spath, key_prefix="result.machine")
    n_nodes = block["n_nodes"]
    if isinstance(n_nodes, bool) or not isinstance(n_nodes, int) or n_nodes < 1:
        raise GaitoptError(f"must be an integer >= 1, got {n_nodes!r}", file=spath, key="result.n_nodes")
    cpath = root / TRAJECTORY_FILE
    layout = column_layout(machine, **optional_columns(cpath, machine))
    cols = read_csv(cpath, [c for c, _, _ in layout], n_nodes)
    K, N = n_nodes, machine.n_legs
    kw = {"time": np.empty(K), "phase": np.empty(K), "stance": np.empty((K, N)), "cost_density": np.empty(K)}
    kw.update({attr: np.empty((K, 3)) for attr, _, _ in BASE_COLUMNS})
    kw.update({attr: np.empty((K, 3)) for attr in {a for _, a, _ in layout} if "jerk" in attr or "control" in attr})
    if any(a == "ground_normal" for _, a, _ in layout):
        kw["ground_normal"] = np.empty((K, N, 3))
    kw.update({attr: np.empty((K, N, 3)) for attr in PER_LEG_ARRAYS})
    for name, attr, idx in layout:
        v = cols[name]
        if attr in ("phase", "stance") and not (np.all(v == np.round(v)) and (attr == "phase" or np.all(v * v == v))):
            raise GaitoptError("must hold integers" + (" 0 or 1" if attr == "stance" else ""), file=cpath, key=name)
        kw[attr][(slice(None),) + idx] = v
    try:
        return Result(machine=machine, mu=block.get("mu"), up=block["up"], summary=doc, **kw)
    except GaitoptError as e:
        raise GaitoptError(e.reason, file=root) from None


def _read_timing(path: Path) -> dict:
    """The ``solver`` timings of ``timing.json`` ({} when absent or unreadable: timings are informative only)."""
    try:
        doc = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return {}
    solver = doc.get("solver") if isinstance(doc, dict) else None
    return {k: v for k, v in solver.items() if k in TIMING_KEYS} if isinstance(solver, dict) else {}
