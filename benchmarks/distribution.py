"""Throughput of the optimal distribution of driving forces, against the Pinocchio reference.

Run from the repository root::

    PYTHONPATH=src python benchmarks/distribution.py [--states 2000] [--ref-states 200] [--repeats 5]

For :func:`gaitopt.machines.hexapod` in a three-support state (tripod RF, RH,
LM) and in a six-support state it times, in one process:

- gaitopt's batched evaluation ``Distributor(machine, backend).distribute_batch(X,
  stance, method=..., check=False)`` for the paper's method (three legs only)
  and the KKT method, with CasADi's virtual machine (``backend="vm"``) and
  with generated, compiled C (``backend="c"``), on the same K random states
  (a (K, 24 + 9N) state matrix);
- the independent Pinocchio-plus-numpy reference
  ``tests/reference.PinMachine.kkt_distribution``, one state at a time, on the
  first ``--ref-states`` of those states.

Before timing, every variant is checked against the reference to 1e-9
(relative to the size of the forces); the run aborts otherwise. The variants
run interleaved, ``--repeats`` rounds, and each keeps its best round, so that
the ratios stay meaningful on a busy machine. The table gives microseconds and
states per second and the speed-up over the reference; the targets are a
speed-up of at least 10 and under 5 microseconds per state for the compiled
batched variants.

A profile of the compiled KKT variant follows: the instruction counts of the
symbolic functions and of their parts, and where the time of one batched call
goes (argument conversion, the compiled code itself, result conversion and
reshaping), measured by evaluating the same mapped compiled function through
``casadi.Function.buffer`` on preallocated numpy arrays.
"""
from __future__ import annotations

import argparse
import gc
import sys
import time
from pathlib import Path

import casadi as ca
import numpy as np

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "src"))
sys.path.insert(0, str(ROOT / "tests"))

import reference as ref  # noqa: E402
from gaitopt import machines  # noqa: E402
from gaitopt.api import Distributor, parse_weights  # noqa: E402
from gaitopt.conventions import BASIS_TOL, SINGULAR_TOL  # noqa: E402
from gaitopt.errors import NoSupportBasisError, SingularLegError  # noqa: E402
from gaitopt.distribution import (BASIS_CHOICES, basis_quality_function, kkt_function,  # noqa: E402
                                  paper_function)
from gaitopt.dynamics import dynamics_expressions, dynamics_function, state_symbols  # noqa: E402
from gaitopt.kinematics import kinematics_function  # noqa: E402
from gaitopt.state import stack_states  # noqa: E402

TOL = 1e-9
TARGET_SPEEDUP = 10.0
TARGET_US = 5.0
TRIPOD = ("RF", "RH", "LM")


def best_time(fn, repeats: int) -> float:
    """Best wall time [s] of ``repeats`` calls of ``fn`` with the garbage collector off."""
    best = float("inf")
    for _ in range(repeats):
        gc.disable()
        try:
            t = time.perf_counter()
            fn()
            best = min(best, time.perf_counter() - t)
        finally:
            gc.enable()
    return best


def deviation(a, b) -> float:
    """Largest ``|a - b|`` per state, relative to ``max(1, max |b|)`` of that state; a, b are (K, N, 3)."""
    a, b = np.asarray(a), np.asarray(b)
    scale = np.maximum(1.0, np.abs(b).reshape(len(b), -1).max(axis=1))
    return float((np.abs(a - b).reshape(len(b), -1).max(axis=1) / scale).max())


class Variant:
    """One timed configuration: a label, the number of states per call and the call itself."""

    def __init__(self, stance, method, backend, n_states, call):
        self.stance, self.method, self.backend, self.n_states, self.call = stance, method, backend, n_states, call
        self.best = float("inf")

    @property
    def us(self) -> float:
        return self.best / self.n_states * 1e6


def main(argv=None) -> int:
    """Run the benchmark and the profile; returns 1 if a variant disagrees with the reference."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--states", type=int, default=2000, help="K, states per batched call (default 2000)")
    ap.add_argument("--ref-states", type=int, default=200, help="states timed with the reference (default 200)")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved rounds, best kept (default 5)")
    ap.add_argument("--inner", type=int, default=3, help="calls of each variant per round (default 3)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-profile", action="store_true", help="skip the profile of the compiled variants")
    args = ap.parse_args(argv)
    K, KR = args.states, min(args.ref_states, args.states)

    machine = machines.hexapod()
    rng = np.random.default_rng(args.seed)
    states = [ref.random_state(machine, rng) for _ in range(K)]
    X = stack_states(states)
    weights = machine.default_weights()
    stances = {"tripod": np.isin(machine.leg_names, TRIPOD), "six": np.ones(machine.n_legs, dtype=bool)}
    pin = ref.PinMachine.from_machine(machine)

    t0 = time.perf_counter()
    dist = {b: Distributor(machine, b) for b in ("vm", "c")}
    for d in dist.values():  # build and compile everything once, outside the timings
        for name, mask in stances.items():
            for method in (("paper", "kkt") if name == "tripod" else ("kkt",)):
                d.distribute_batch(X, mask, method=method, check=False)
    print(f"hexapod: {machine.n_legs} legs, {machine.total_mass:.3g} kg; K = {K} random states "
          f"(reference on {KR}); functions built and compiled in {time.perf_counter() - t0:.1f} s")

    # -- agreement with the reference ------------------------------------------------
    reference = {name: [pin.kkt_distribution(s, mask, weights) for s in states[:KR]]
                 for name, mask in stances.items()}
    variants = []
    worst_all = 0.0
    for name, mask in stances.items():
        rg = np.array([r.gdf for r in reference[name]])
        rf = np.array([r.reactions for r in reference[name]])
        rc = np.array([r.cost for r in reference[name]])
        for method in (("paper", "kkt") if name == "tripod" else ("kkt",)):
            for backend in ("vm", "c"):
                out = dist[backend].distribute_batch(X, mask, method=method, check=False)
                dev = max(deviation(out.gdf[:KR], rg), deviation(out.reactions[:KR], rf),
                          float((np.abs(out.cost[:KR] - rc) / np.maximum(1.0, rc)).max()))
                worst_all = max(worst_all, dev)
                if not dev <= TOL:
                    print(f"ABORT: {name} {method} {backend} deviates from the reference by {dev:.3g} > {TOL:g}")
                    return 1
                variants.append(Variant(name, method, backend, K,
                                        lambda d=dist[backend], m=mask, me=method:
                                        d.distribute_batch(X, m, method=me, check=False)))
        variants.append(Variant(name, "reference", "pinocchio", KR,
                                lambda m=mask: [pin.kkt_distribution(s, m, weights) for s in states[:KR]]))
    print(f"all variants agree with the reference: largest relative deviation {worst_all:.2g} (limit {TOL:g})")

    # -- interleaved timing ------------------------------------------------------------
    for r in range(args.repeats):
        order = variants[r % len(variants):] + variants[:r % len(variants)]
        for v in order:
            v.best = min(v.best, best_time(v.call, args.inner))

    print()
    print(f"best of {args.repeats} interleaved rounds x {args.inner} calls; "
          "speed-up = reference time / variant time, per state")
    header = f"{'stance':<7} {'method':<10} {'backend':<10} {'states':>6} {'us/state':>10} {'states/s':>11} " \
             f"{'speed-up':>9}  target"
    print(header)
    print("-" * len(header))
    ok = True
    for v in variants:
        base = next(w for w in variants if w.stance == v.stance and w.method == "reference")
        speed = base.us / v.us
        target = ""
        if v.backend == "c":
            fast_enough, quick_enough = speed >= TARGET_SPEEDUP, v.us < TARGET_US
            ok &= fast_enough and quick_enough
            target = (f"speed-up >= {TARGET_SPEEDUP:g}x {'met' if fast_enough else 'MISSED'}, "
                      f"< {TARGET_US:g} us {'met' if quick_enough else 'MISSED'}")
        print(f"{v.stance:<7} {v.method:<10} {v.backend:<10} {v.n_states:>6} {v.us:>10.2f} "
              f"{1e6 / v.us:>11,.0f} {speed:>8.1f}x  {target}")
    print()
    for name in stances:
        vs = {(v.method, v.backend): v for v in variants if v.stance == name}
        parts = [f"{m} c/vm = {vs[(m, 'vm')].us / vs[(m, 'c')].us:.1f}x faster" for m in ("paper", "kkt")
                 if (m, "c") in vs]
        if ("paper", "c") in vs:
            parts.append(f"compiled kkt/paper = {vs[('paper', 'c')].us / vs[('kkt', 'c')].us:.2f}x faster")
        print(f"{name}: " + "; ".join(parts))
    print(f"compiled targets (>= {TARGET_SPEEDUP:g}x the reference, < {TARGET_US:g} us/state): "
          f"{'all met' if ok else 'NOT all met'}")

    if not args.no_profile:
        profile(machine, dist["c"], X, stances, args.repeats * args.inner)
    return 0


# --------------------------------------------------------------------------- profile

def _count(name, inputs, outputs) -> int:
    return ca.Function(name, inputs, outputs).n_instructions()


def profile(machine, dist: Distributor, X: np.ndarray, stances: dict, repeats: int) -> None:
    """Instruction counts of the symbolic functions, and the time split of one compiled batched KKT call."""
    K, N = X.shape[0], machine.n_legs
    print()
    print("PROFILE of the compiled variants")
    triple = tuple(int(j) for j in np.flatnonzero(stances["tripod"]))
    quality = np.asarray(basis_quality_function(machine, triple).map(K)(X.T))
    choice = np.argmax(quality, axis=0)
    used = {BASIS_CHOICES[c]: int(n) for c, n in zip(*np.unique(choice, return_counts=True))}
    basis = max(used, key=used.get)
    print("instructions (casadi.Function.n_instructions, SX virtual machine; the C code has one statement each):")
    rows = [("kinematics_function (all kinematic outputs)", kinematics_function(machine)),
            ("dynamics_function", dynamics_function(machine)),
            ("kkt_function", kkt_function(machine)),
            (f"basis_quality_function {triple}", basis_quality_function(machine, triple)),
            (f"paper_function {triple} basis {basis}", paper_function(machine, triple, basis))]
    for label, f in rows:
        print(f"  {label:<52} {f.n_instructions():>6}")
    x, fe, me = state_symbols(machine)
    ex = dynamics_expressions(machine, x, fe, me)
    geo = _count("geometry", [x], [ex["e"], ex["e_recip"], ex["foot"], ex["d_norm"]])
    inert = _count("inertial", [x, fe, me], [ex["E01"], ex["E11"], ex["H"]])
    both = _count("dyn", [x, fe, me], [ex["E01"], ex["E11"], ex["H"], ex["e"], ex["e_recip"], ex["foot"],
                                       ex["d_norm"]])
    total = kkt_function(machine).n_instructions()
    print("  kkt_function by part:")
    print(f"    leg bases e, reciprocal bases, feet, d_norm      {geo:>6}")
    print(f"    E01, E11, H (motion and inertial terms)          {inert:>6}")
    print(f"    shared by both                                   {geo + inert - both:>6}")
    print(f"    KKT algebra (Schur system, 6x6 solve, F, Q, J)   {total - both:>6}")
    A, b = ca.SX.sym("A", 6, 6), ca.SX.sym("b", 6)
    print(f"    of which a dense symbolic 6x6 ca.solve           {_count('solve', [A, b], [ca.solve(A, b)]):>6}")
    print(f"  paper: bases chosen over the K states: {len(used)} groups {used}")

    # -- time split of one batched call ------------------------------------------------
    S = np.tile(stances["six"], (K, 1))
    k = parse_weights(machine, None).T
    f = dist.kkt()
    g = f.map(K)
    XT, ST, KT = np.ascontiguousarray(X.T), np.ascontiguousarray(S.T, dtype=float), np.tile(k, (1, K))
    out = g(XT, ST, KT, 0, 0)
    # the same compiled code through Function.buffer: no conversion, results written into numpy arrays
    gb = f.map("kkt_batch", "serial", K, [2, 3, 4], [])  # k, f_ext, m_ext shared, not repeated
    buf, evaluate = gb.buffer()
    ins = [np.ascontiguousarray(X).reshape(-1), np.ascontiguousarray(S, dtype=float).reshape(-1),
           np.asfortranarray(k).reshape(-1, order="F"), np.zeros(3), np.zeros(3)]
    res = [np.empty(gb.nnz_out(i)) for i in range(gb.n_out())]
    for i, a in enumerate(ins):
        buf.set_arg(i, memoryview(a))
    for i, a in enumerate(res):
        buf.set_res(i, memoryview(a))
    evaluate()
    err = max(float(np.abs(res[i] - np.asarray(out[i]).reshape(-1, order="F")).max()) for i in range(len(res)))
    assert err == 0.0, err

    def fast_batch():
        evaluate()
        return (res[0].reshape(K, N, 3), res[1].reshape(K, N, 3), res[2], res[3].reshape(K, N),
                res[4].reshape(K, N, 3))

    fb = fast_batch()
    _verify_batch_check(dist, S, fb[3], fb[4])
    full = dist.distribute_batch(X, stances["six"], method="kkt", check=False)
    assert np.array_equal(fb[0], full.gdf) and np.array_equal(fb[1], full.reactions)
    parts = {
        "distribute_batch(check=False), whole call": lambda: dist.distribute_batch(X, stances["six"], method="kkt",
                                                                                   check=False),
        "mapped compiled call g(X.T, S.T, tile(k), 0, 0)": lambda: g(XT, ST, KT, 0, 0),
        "  numpy -> DM conversion of X.T alone": lambda: ca.DM(XT),
        "  DM -> numpy of the 5 results (np.asarray)": lambda: [np.asarray(o) for o in out],
        "compiled code alone (Function.buffer, no conversion)": evaluate,
        "buffer evaluation + (K, N, 3) views of the results": fast_batch,
        "python per-state stance loop of distribute_batch": lambda: [S[kk].sum() < 3 for kk in range(K)],
        "distribute_batch(check=True), whole call (default check)": lambda: dist.distribute_batch(
            X, stances["six"], method="kkt", check=True),
        "vectorised check over the batch (batch_check below)": lambda: batch_check(S, fb[3], fb[4]),
    }
    times = {label: float("inf") for label in parts}
    for _ in range(repeats):
        for label, fn in parts.items():
            times[label] = min(times[label], best_time(fn, 1))
    print(f"time per state of one six-stance call, K = {K}, best of {repeats}:")
    for label, t in times.items():
        print(f"  {label:<56} {t / K * 1e6:>7.2f} us")
    whole = times["distribute_batch(check=False), whole call"]
    core = times["compiled code alone (Function.buffer, no conversion)"]
    raw = times["mapped compiled call g(X.T, S.T, tile(k), 0, 0)"]
    to_np = times["  DM -> numpy of the 5 results (np.asarray)"]
    loop = times["python per-state stance loop of distribute_batch"]
    print(f"  -> of distribute_batch: compiled arithmetic {core / whole:.0%}, CasADi's numpy <-> DM conversion "
          f"{(raw - core + to_np) / whole:.0%}, the per-state python loop {loop / whole:.0%}, "
          f"other numpy work {(whole - raw - to_np - loop) / whole:.0%}")
    profile_paper(machine, dist, X, stances["tripod"], repeats)


def batch_check(S, d_norm, foot):
    """Vectorised form of ``Distributor._check`` over K states: indices of singular and collinear states.

    Parameters
    ----------
    S : (K, N) bool
    d_norm : (K, N)
    foot : (K, N, 3)

    Returns
    -------
    singular : (K, N) bool
        Stance legs with a singular basis (or a non-finite determinant).
    collinear : (K,) bool
        States whose stance feet are collinear.
    """
    singular = S & ~(np.abs(d_norm) >= SINGULAR_TOL)  # NaN counts as singular
    m = S[..., None]
    span = np.maximum((np.where(m, foot, -np.inf).max(axis=1) - np.where(m, foot, np.inf).min(axis=1)).max(axis=1),
                      1e-12)
    first = S.argmax(axis=1)
    rel = (foot - foot[np.arange(len(S)), first][:, None, :]) * m  # zero for swing legs
    x, y, z = rel[..., 0], rel[..., 1], rel[..., 2]
    a, b = np.triu_indices(S.shape[1], 1)
    cx = y[:, a] * z[:, b] - z[:, a] * y[:, b]
    cy = z[:, a] * x[:, b] - x[:, a] * z[:, b]
    cz = x[:, a] * y[:, b] - y[:, a] * x[:, b]
    best = np.sqrt((cx * cx + cy * cy + cz * cz).max(axis=1))
    return singular, best / span ** 2 < BASIS_TOL


def _verify_batch_check(dist: Distributor, S, d_norm, foot) -> None:
    """batch_check flags exactly what Distributor._check raises for, on the states and on degraded copies."""
    rng = np.random.default_rng(1)
    S, d_norm, foot = S[:200].copy(), d_norm[:200].copy(), foot[:200].copy()
    S[::3] = rng.random((len(S[::3]), S.shape[1])) < 0.7
    S[S.sum(axis=1) < 3, :3] = True
    d_norm[::7, 1] = 1e-9
    d_norm[::11, 2] = np.nan
    line = rng.normal(size=3)
    foot[::5] = foot[::5, :1] + rng.normal(size=(len(foot[::5]), foot.shape[1], 1)) * line
    singular, collinear = batch_check(S, d_norm, foot)
    for kk in range(len(S)):
        try:
            dist._check(S[kk], d_norm[kk], foot[kk].T)
            raised = None
        except SingularLegError:
            raised = "singular"
        except NoSupportBasisError:
            raised = "collinear"
        mine = "singular" if singular[kk].any() else "collinear" if collinear[kk] else None
        assert mine == raised, (kk, mine, raised)


def _buffered(f: ca.Function, inputs) -> tuple:
    """``f`` evaluated through ``Function.buffer`` on C-ordered copies of ``inputs``: (evaluate, results)."""
    buf, evaluate = f.buffer()
    keep = [np.ascontiguousarray(a, dtype=float).reshape(-1) for a in inputs]
    res = [np.empty(f.nnz_out(i)) for i in range(f.n_out())]
    for i, a in enumerate(keep):
        buf.set_arg(i, memoryview(a))
    for i, a in enumerate(res):
        buf.set_res(i, memoryview(a))
    return evaluate, res, keep, buf


def _group_loop(S):
    """The per-state grouping of ``Distributor.distribute_batch`` for the paper's method, alone."""
    groups: dict = {}
    for kk in range(S.shape[0]):
        groups.setdefault(tuple(np.flatnonzero(S[kk])), []).append(kk)
    return groups


def profile_paper(machine, dist: Distributor, X: np.ndarray, mask: np.ndarray, repeats: int) -> None:
    """Time split of the compiled paper variant: basis choice, grouping, one mapped call per basis."""
    K = X.shape[0]
    triple = tuple(int(j) for j in np.flatnonzero(mask))
    k = parse_weights(machine, None).T
    fq = dist.basis_quality(triple)
    gq = fq.map(K)
    choice = np.argmax(np.asarray(gq(X.T)), axis=0)
    groups = [(BASIS_CHOICES[c], np.flatnonzero(choice == c)) for c in np.unique(choice)]
    maps = [(dist.paper(triple, b).map(len(sel)), sel) for b, sel in groups]
    S = np.tile(mask, (K, 1))

    def grouped_calls():
        for g, sel in maps:
            g(X[sel].T, np.tile(k, (1, len(sel))), 0, 0)

    q_eval = _buffered(fq.map("q", "serial", K, [], []), [X])
    p_evals = [_buffered(dist.paper(triple, b).map("p", "serial", len(sel), [1, 2, 3], []),
                         [X[sel], k.T, np.zeros(3), np.zeros(3)]) for b, sel in groups]

    def compute_only():
        q_eval[0]()
        for e in p_evals:
            e[0]()

    parts = {
        "distribute_batch(method='paper', check=False)": lambda: dist.distribute_batch(X, mask, method="paper",
                                                                                     check=False),
        "basis quality, mapped call + argmax": lambda: np.argmax(np.asarray(gq(X.T)), axis=0),
        f"{len(groups)} grouped paper calls (X[sel].T, tile(k))": grouped_calls,
        "compiled code alone (quality + groups, Function.buffer)": compute_only,
        "basis quality compiled code alone": q_eval[0],
        "python per-state grouping loop (tuple(flatnonzero(S[k])))": lambda: _group_loop(S),
    }
    times = {label: float("inf") for label in parts}
    for _ in range(repeats):
        for label, fn in parts.items():
            times[label] = min(times[label], best_time(fn, 1))
    print(f"time per state of one tripod paper call, K = {K}, best of {repeats}:")
    for label, t in times.items():
        print(f"  {label:<56} {t / K * 1e6:>7.2f} us")


if __name__ == "__main__":
    sys.exit(main())
