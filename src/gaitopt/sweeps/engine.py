"""Parameter sweeps: one problem solved over a grid of dotted-key values, in parallel, resumably.

A sweep varies the keys ``--set`` takes (``gait.speed``, ``constraints.mu``,
...) over a Cartesian grid, zipped ranges or explicit points, and solves every
point with IPOPT on any :class:`concurrent.futures.Executor`: by default a
local process pool; a Dask ``distributed.Client`` spreads it over a cluster.

Reuse. Points whose NLP has the same structure (:meth:`Problem.structure_key`:
the values of the keys marked structural in :data:`gaitopt.optimize.keys.KEYS`,
which include the IPOPT options) share one :class:`~gaitopt.optimize.solver.Solver`.
Each worker process caches ``{structure: [Solver, ...]}`` and the points go out in
chunks grouped by structure, so 50 speeds build the NLP once per worker. A
structure's solvers are all built from the same point (the first of its
group), so results do not depend on which worker ran what. A cached solver
solves a point only if :meth:`~gaitopt.optimize.solver.Solver.compatible` says
so (equal assembled NLPs and IPOPT options); otherwise the point gets a solver
of its own, so a key wrongly marked non-structural costs a build, not a wrong
answer.

Warm start. A chunk is ordered along the grid; each point starts from the
final iterate of the nearest solved point (normalised parameter space) of
its structure: in the chunk, or the seed passed along from finished chunks.

The files of the sweep folder are described in :mod:`gaitopt.sweeps.folder`.
A rerun skips complete and failed points (``retry_failed`` reruns the failed
ones); an interrupt, a killed worker or a killed process loses at most the
points in flight, and never duplicates one. Scripts using the default pool
must guard their entry point with ``if __name__ == "__main__":`` (worker
processes are spawned).
"""
from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import json
import math
import os
import socket
import threading
import time
import traceback
import uuid
from collections import OrderedDict, deque
from pathlib import Path

import numpy as np

from ..errors import GaitoptError, SweepError
from ..optimize.keys import STRUCTURAL, is_structural
from ..optimize.problem import Problem, apply_overrides, load_problem, problem_from_dict
from .folder import (FAILED_JSON, MANIFEST, POINT_JSON, SUMMARY_CSV, DirLock, Tracker, check_manifest, jsonable,
                     point_name, point_state, rebuild_summary, recover, write_failed, write_json)
from .plots import plot_sweep
from .spec import make_points, parse_spec, parse_vary

__all__ = ["sweep", "SweepResult", "rebuild_summary", "parse_vary", "parse_spec", "make_points", "point_state",
           "clear_cache", "STATS", "MANIFEST", "SUMMARY_CSV", "STRUCTURAL", "sweep_structure"]

SCHEMA, SCHEMA_VERSION = "gaitopt.sweep", 1
# The points are grouped by the values of the structural keys (STRUCTURAL and is_structural, re-exported from
# gaitopt.optimize.keys; is_structural reads KEYS when a sweep runs).

#: Thread counts set to 1 for the workers of the default pool (unless set): a threaded BLAS in IPOPT's linear
#: solver spins on the cores the other workers need, and is slower even alone.
BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
#: Structures whose solvers are kept per worker process (least recently used dropped first), and solvers kept
#: per structure.
CACHE_SIZE = 8
#: Counters of this process's workers: ``builds`` (Solver constructions), ``reuses``.
STATS = {"builds": 0, "reuses": 0}
_CACHE: OrderedDict = OrderedDict()
_CACHE_LOCK = threading.RLock()


def validate(problem: Problem, keys, points) -> None:
    """Apply every key, and each of its values, to ``problem``; an invalid key or value is a SweepError.

    A value whose consequence fails (a foot out of reach, say) is left to fail as a point.
    """
    values = {k: _unique(points, k) for k in keys}
    for k in keys:
        try:
            apply_overrides(problem.raw, {k: values[k][0]}, problem.file)
        except GaitoptError as e:
            raise SweepError(f"cannot vary it: {e.reason}", key=k) from None
        for v in _spread(values[k]):
            try:
                problem.with_overrides({k: v})
            except GaitoptError as e:
                ekey = getattr(e, "key", None)
                if ekey is not None and not getattr(e, "consequence", False) and (
                        ekey == k or k.startswith(ekey + ".") or ekey.startswith(k + ".")):
                    raise SweepError(f"value {v!r}: {e.reason}", key=k) from None


def _spread(values, n=16) -> list:
    """At most ``n`` of ``values``, evenly spread, first and last included: every value has passed the key
    table already, so a whole problem is built for a sample only."""
    if len(values) <= n:
        return list(values)
    idx = sorted({round(i * (len(values) - 1) / (n - 1)) for i in range(n)})
    return [values[i] for i in idx]


# --------------------------------------------------------------------------- worker side

def sweep_structure(problem: Problem) -> tuple:
    """What one built solver fixes: :meth:`Problem.structure_key` (the machine, the values of the structural
    keys, IPOPT's options among them, and the refinement points)."""
    return problem.structure_key()


def clear_cache() -> None:
    """Drop this process's cached solvers and zero :data:`STATS`."""
    with _CACHE_LOCK:
        _CACHE.clear()
        STATS.update(builds=0, reuses=0)


def _variant(task, params) -> Problem:
    raw = apply_overrides(task["raw"], params, task["file"])
    return problem_from_dict(raw, Path(task["file"]) if task["file"] else None, task["name"])


def _solver_for(task, variant, out):
    """A Solver for ``variant``: a cached one of its structure that is :meth:`~Solver.compatible` with it, else a
    new one, built from the group's build point if that shares the structure and is compatible, else from
    ``variant`` itself.

    Returns
    -------
    ((Solver, threading.Lock), float)
        The cache entry and the seconds spent building (0 for a reused solver).
    """
    from ..optimize.solver import Solver

    skey = sweep_structure(variant)
    key = (task["digest"], task["file"], json.dumps(task["build"], sort_keys=True), skey)
    with _CACHE_LOCK:
        entries = _CACHE.get(key, [])
        for entry in entries:  # never reused unless the NLPs and IPOPT options agree
            if entry[0].compatible(variant):
                _CACHE.move_to_end(key)
                STATS["reuses"] += 1
                return entry, 0.0
        builder = variant
        if not entries:  # the structure's first solver is the build point's
            try:
                built = _variant(task, task["build"])
                builder = built if sweep_structure(built) == skey else variant
            except GaitoptError:
                pass
        t0 = time.perf_counter()
        new = [(Solver(builder, reuse=True), threading.Lock())]
        if builder is not variant and not new[0][0].compatible(variant):
            new.append((Solver(variant, reuse=True), threading.Lock()))  # the build point has another NLP
        STATS["builds"] += len(new)
        out["builds"] += len(new)
        _CACHE[key] = (entries + new)[-CACHE_SIZE:]
        _CACHE.move_to_end(key)
        while len(_CACHE) > CACHE_SIZE:
            _CACHE.popitem(last=False)
        return new[-1], time.perf_counter() - t0


def _nearest(seeds, coords):
    if not seeds:
        return None, None
    d = [float(np.sum((np.asarray(c) - coords) ** 2)) for c, _, _ in seeds]
    c, x, i = seeds[int(np.argmin(d))]
    return x, i


def _run_chunk(task: dict) -> dict:
    """Solve the points of one chunk in order (worker side); each point's folder is written as it ends."""
    d = Path(task["dir"])
    out = {"records": [], "builds": 0, "worker": f"{socket.gethostname()}:{os.getpid()}"}
    seeds = [tuple(s) for s in task.get("seeds", ())]
    for index, params, coords in task["points"]:
        if (d / f".stop-{task['run_id']}").exists() or (task.get("parent") and os.getppid() != task["parent"]):
            break
        pdir = d / point_name(index, task["n_points"])
        state = point_state(pdir)
        if state == "solved" or (state == "failed" and not task["retry_failed"]):
            out["records"].append({"index": index, "outcome": "skipped"})
            continue
        out["records"].append(_run_point(task, index, params, np.asarray(coords, float), pdir, seeds, out))
    return out


def _solve_from(solver, variant, seed):
    """``variant`` solved on ``solver``: cold without a seed; from a neighbour's ``(x, lam_g, lam_x)`` with IPOPT's
    warm start (its multipliers too: about half the iterations of a cold solve on the tripod's speeds), again
    from its point alone if that warm start does not converge. A Gauss-Newton solve that gives up or stalls goes
    on with the exact Hessian, as :func:`gaitopt.optimize.solver.solve` does."""
    from ..optimize.solver import SUCCESS, exact_if_gave_up

    x = None
    if seed is not None:
        x, lam_g, lam_x = seed
        if lam_g is not None:
            sol = solver.warm_solver().solve(variant, x0=x, lam=(lam_g, lam_x))
            if sol.status in SUCCESS:
                return sol
    return exact_if_gave_up(solver, solver.solve(variant, x0=x, stall=True))


def _run_point(task, index, params, coords, pdir, seeds, out) -> dict:
    info = {"index": index, "name": pdir.name, "params": params, "run_id": task["run_id"], "worker": out["worker"]}
    try:
        variant = _variant(task, params)
    except GaitoptError as e:
        write_failed(pdir, {**info, "status": "invalid problem", "success": False, "reason": str(e)})
        return {"index": index, "outcome": "failed"}
    build_time = 0.0
    try:
        (solver, lock), build_time = _solver_for(task, variant, out)
        seed, source = _nearest(seeds, coords) if task["warm_start"] else (None, None)
        with lock:
            sol = _solve_from(solver, variant, seed)
        # warm starts stay on this structure's NLP (a refined solve has more variables)
        x_seed = (sol.x, sol.lam_g, sol.lam_x)
        if not sol.success:  # converged but not holding between the nodes: refined with solvers of its own
            from ..optimize.solver import refine

            sol = refine(sol)
    except Exception as e:  # a build or evaluation error of this point: recorded, the sweep goes on
        write_failed(pdir, {**info, "status": "error", "success": False, "build_time": build_time,
                             "reason": f"{type(e).__name__}: {e}", "traceback": traceback.format_exc()})
        return {"index": index, "outcome": "failed"}
    info.update(status=sol.status, success=sol.success, iterations=sol.iterations, wall_time=sol.wall_time,
                build_time=build_time, reused_solver=build_time == 0.0, warm_start_from=source)
    if not sol.success:
        write_failed(pdir, {**info, "reason": sol.report(), "violations": sol.violations})
        return {"index": index, "outcome": "failed"}
    for name in (FAILED_JSON, POINT_JSON):  # a retried point: the folder must read as a result folder
        (pdir / name).unlink(missing_ok=True)
    result = dataclasses.replace(sol.result, summary={**sol.result.summary, "sweep": info})
    dataclasses.replace(sol, result=result).save(pdir, plots=task["point_plots"])
    write_json(pdir / POINT_JSON, info)
    seeds.append((tuple(coords), x_seed, index))
    return {"index": index, "outcome": "solved", "x": x_seed if task["warm_start"] else None}


# --------------------------------------------------------------------------- the sweep

@dataclasses.dataclass
class SweepResult:
    """The outcome of :func:`sweep`.

    Attributes
    ----------
    directory : Path
    keys : tuple of str
        The swept keys.
    points : list of dict
        ``{key: value}`` of every point, by index.
    rows : list of dict
        The rows of ``summary.csv``.
    stats : dict
        This run: ``solved``, ``failed``, ``skipped``, ``not_done``, ``builds`` (NLP constructions),
        ``wall_time`` [s], ``workers``.
    plots : list of Path
    """

    directory: Path
    keys: tuple
    points: list
    rows: list
    stats: dict
    plots: list

    n_solved = property(lambda self: sum(r["status_kind"] == "solved" for r in self.rows))
    n_failed = property(lambda self: sum(r["status_kind"] == "failed" for r in self.rows))

    @property
    def complete(self) -> bool:
        """Every point is solved or failed."""
        return all(r["status_kind"] != "not_done" for r in self.rows)

    def load(self, index: int):
        """The :class:`~gaitopt.results.result.Result` of a solved point."""
        from ..results.result import load_result

        return load_result(self.directory / point_name(index, len(self.points)))


def default_directory(problem: Problem, keys) -> Path:
    """``results/sweeps/<problem name>_<key>_<key>``."""
    name = "_".join([problem.name, *keys])
    return Path("results") / "sweeps" / "".join(c if c.isalnum() or c in "._-" else "-" for c in name)


def sweep(problem, grid, executor=None, out=None, warm_start: bool = False, progress=True, *, zip: bool = False,
          workers: int | None = None, retry_failed: bool = False, point_plots: bool = False, plots: bool = True,
          chunk_size: int | None = None, overrides=()) -> SweepResult:
    """Solve ``problem`` at every point of ``grid``, resumably (see the module docstring).

    Parameters
    ----------
    problem : Problem or path
        A problem, or a problem file (read with ``overrides``).
    grid : dict or list of dict
        ``{key: values}`` (values a sequence or a ``--vary`` spec string) swept as a Cartesian product
        (zipped with ``zip=True``), or an explicit list of ``{key: value}`` points.
    executor : concurrent.futures.Executor or distributed.Client, optional
        Default: a process pool of ``workers`` processes (default ``os.cpu_count()``), shut down at the end.
    out : path, optional
        The sweep directory (default :func:`default_directory`).
    warm_start : bool
        Start each point from the nearest solved point of the same structure.
    progress : bool or callable
        A rich progress bar on stderr, or ``progress(state)`` called with a dict ``total``, ``done``,
        ``failed``, ``running`` on every change (it may raise KeyboardInterrupt to stop the sweep).
    retry_failed : bool
        Solve again points that hold ``failed.json``.
    point_plots : bool
        Write the plots and animation of every point's result folder (about 2 s each).
    plots : bool
        Write the sweep's PNG plots.
    chunk_size : int, optional
        Points per dispatched task (default: shrinking chunks, see :func:`_chunks`).

    Returns
    -------
    SweepResult

    Raises
    ------
    SweepError
        Invalid grid or key, a directory holding another sweep or in use, or a worker that died
        (the points it held are not done; rerun to resume).
    KeyboardInterrupt
        After recording the summary; the points in flight are not done.
    """
    t_start = time.perf_counter()
    if not isinstance(problem, Problem):
        problem = load_problem(problem, overrides)
    keys, points = make_points(grid, zip)
    validate(problem, keys, points)
    d = Path(os.path.abspath(out if out is not None else default_directory(problem, keys)))
    d.mkdir(parents=True, exist_ok=True)
    stats = {"solved": 0, "failed": 0, "skipped": 0, "not_done": 0, "builds": 0}
    with DirLock(d):
        recover(d)
        groups = _groups(problem, keys, points)
        digest = _digest(problem)
        file = os.path.abspath(problem.file) if problem.file else None  # workers may run elsewhere
        check_manifest(d, {"schema": SCHEMA, "version": SCHEMA_VERSION, "problem": file,
                            "name": problem.name, "digest": digest,
                            "grid": grid if not isinstance(grid, dict) else {k: [p[k] for p in points] if zip
                                                                             else _unique(points, k) for k in keys},
                            "zip": bool(zip), "keys": list(keys),
                            "points": [{"index": i, "name": point_name(i, len(points)), "params": p,
                                        "structure": groups[i][0]} for i, p in enumerate(points)]})
        states = [point_state(d / point_name(i, len(points))) for i in range(len(points))]
        todo = [i for i, s in enumerate(states) if s is None or (s == "failed" and retry_failed)]
        stats["skipped"] = len(points) - len(todo)
        own, blas = executor is None, {}
        if own and todo:
            import multiprocessing as mp
            executor = cf.ProcessPoolExecutor(max(1, workers or os.cpu_count() or 1),
                                              mp_context=mp.get_context("spawn"), initializer=_init_worker)
            blas = {k: os.environ.get(k) for k in BLAS_THREADS}
            os.environ.update({k: "1" for k, v in blas.items() if v is None})  # inherited by the spawned workers
        elif executor is not None and not isinstance(executor, cf.Executor) and hasattr(executor, "get_executor"):
            executor = executor.get_executor(pure=False)
        width = _width(executor, workers) if todo else 0
        stats["workers"] = width
        base = {"raw": problem.raw, "file": file, "name": problem.name,
                "digest": digest, "dir": str(d), "run_id": uuid.uuid4().hex[:12], "n_points": len(points),
                "warm_start": bool(warm_start), "retry_failed": bool(retry_failed),
                "point_plots": bool(point_plots), "parent": os.getpid() if own else None}
        coords = _coords(keys, points)
        tracker, error = None, None
        try:
            tracker = Tracker(progress, states, d)
            if todo:
                error = _dispatch(executor, own, width, base, _chunks(todo, groups, coords, width, chunk_size),
                                  points, coords, groups, tracker, stats)
        finally:
            if tracker is not None:
                tracker.close()
            if own and executor is not None:  # the idle workers exit on their own; no need to wait for it
                executor.shutdown(wait=False, cancel_futures=True)
            for k in (k for k, v in blas.items() if v is None):
                os.environ.pop(k, None)
            rows = rebuild_summary(d)
        stats["not_done"] = sum(r["status_kind"] == "not_done" for r in rows)
        stats["wall_time"] = time.perf_counter() - t_start
        if error is not None:
            raise SweepError(f"{error}: {len(points) - stats['not_done']} of {len(points)} points done, "
                             f"{stats['not_done']} not done; rerun the same sweep to resume", file=d)
        figures = []
        if plots:
            figures = plot_sweep(d, rows)
    return SweepResult(d, keys, points, rows, stats, figures)


def _dispatch(executor, own, width, base, chunks, points, coords, groups, tracker, stats):
    """Submit the chunks, at most ``width`` at a time; returns an error description or None."""
    from concurrent.futures.process import BrokenProcessPool

    pending, inflight, solved, error = deque(chunks), {}, {}, None
    try:
        while pending or inflight:
            while pending and len(inflight) < width and error is None:
                chunk = pending.popleft()
                g = groups[chunk[0]][0]
                seeds = [(coords[i], solved[i], i) for i in solved if groups[i][0] == g]
                x, src = _nearest(seeds, np.asarray(coords[chunk[0]]))
                task = {**base, "build": points[groups[chunk[0]][1]],
                        "points": [(i, points[i], coords[i]) for i in chunk],
                        "seeds": [(coords[src], x, src)] if x is not None else []}
                inflight[executor.submit(_run_chunk, task)] = chunk
            done = list(cf.wait(list(inflight), timeout=0.3, return_when=cf.FIRST_COMPLETED)[0])
            finished = [inflight.pop(f) for f in done]
            tracker.running(inflight.values(), finished)
            for f in done:
                try:
                    res = f.result()
                except BrokenProcessPool:
                    error = error or "a worker process died (broken process pool)"
                    continue
                except Exception as e:  # a task lost on a cluster (KilledWorker, ...) or an I/O error
                    error = error or f"a sweep task failed ({type(e).__name__}: {' '.join(str(e).split())})"
                    continue
                stats["builds"] += res["builds"]
                for r in res["records"]:
                    stats[r["outcome"]] = stats.get(r["outcome"], 0) + 1
                    if r.get("x") is not None:
                        solved[r["index"]] = r["x"]
            if error is not None and not inflight:
                break
        tracker.running(())
    except BaseException:
        tracker.close()
        (Path(base["dir"]) / f".stop-{base['run_id']}").touch()  # workers stop before their next point
        for f in inflight:
            f.cancel()
        if own:
            _terminate(executor)
        raise
    return error


def _init_worker() -> None:
    """A worker of the sweep's own pool: one BLAS thread, and Ctrl-C left to the sweep, which ends it."""
    import signal

    for k in BLAS_THREADS:
        os.environ.setdefault(k, "1")
    signal.signal(signal.SIGINT, signal.SIG_IGN)


def _terminate(executor) -> None:
    """End the worker processes of a pool this sweep created (their in-flight points are lost)."""
    procs = list((getattr(executor, "_processes", None) or {}).values())
    executor.shutdown(wait=False, cancel_futures=True)
    for p in procs:
        if p.is_alive():
            p.terminate()
    for p in procs:
        p.join(10)


def _width(executor, workers) -> int:
    """How many points the executor runs at once."""
    if getattr(executor, "_max_workers", None):
        return int(executor._max_workers)
    client = getattr(executor, "_client", None) or (executor if hasattr(executor, "nthreads") else None)
    if client is not None:
        try:
            return max(1, sum(client.nthreads().values()))
        except Exception:  # a client that cannot tell
            pass
    return max(1, workers or os.cpu_count() or 1)


def _unique(points, k) -> list:
    """The values of key ``k`` in order of first appearance."""
    out = []
    for p in points:
        if p[k] not in out:
            out.append(p[k])
    return out


def _coords(keys, points) -> list:
    """Each point in normalised parameter space: numbers scaled to [0, 1], other values by their rank."""
    cols = []
    for k in keys:
        vals = [p[k] for p in points]
        if all(isinstance(v, (int, float)) and not isinstance(v, bool) for v in vals):
            lo, hi = min(vals), max(vals)
            cols.append([(v - lo) / (hi - lo) if hi > lo else 0.0 for v in vals])
        else:
            u = _unique(points, k)
            cols.append([u.index(v) / max(1, len(u) - 1) for v in vals])
    return [tuple(float(c[i]) for c in cols) for i in range(len(points))]


def _groups(problem, keys, points) -> list:
    """``[(structure id, build point index)]`` per point; points are probed by their structural values only."""
    skeys = [k for k in keys if is_structural(k)]
    probes, out, ids = {}, [None] * len(points), {}
    for i, p in enumerate(points):
        probes.setdefault(json.dumps([p[k] for k in skeys], sort_keys=True, default=str), []).append(i)
    for members in probes.values():
        sid, build = f"invalid-{members[0]}", members[0]
        for i in members:  # the first point that loads names the structure and builds its solvers
            try:
                sid, build = hashlib.sha1(repr(sweep_structure(problem.with_overrides(points[i]))).encode()
                                          ).hexdigest()[:12], i
                break
            except GaitoptError:
                continue
        ids.setdefault(sid, build)
        for i in members:
            out[i] = (sid, ids[sid])
    return out


def _chunks(todo, groups, coords, width, chunk_size) -> list:
    """The points to do, grouped by structure, ordered along the grid, split in contiguous chunks.

    Unless ``chunk_size`` is given, chunks shrink as the points left do (a ``2 * width``-th of them):
    long warm-start chains first, a short tail for the balance of the workers.
    """
    by = OrderedDict()
    for i in todo:
        by.setdefault(groups[i][0], []).append(i)
    out = []
    for members in by.values():
        members.sort(key=lambda i: (coords[i], i))
        while members:
            n = chunk_size or max(1, math.ceil(len(members) / (2 * width)))
            out.append(members[:n])
            members = members[n:]
    return out


def _digest(problem: Problem) -> str:
    doc = json.dumps(jsonable(problem.raw), sort_keys=True) + repr(problem.machine)
    return hashlib.sha256(doc.encode()).hexdigest()[:16]


