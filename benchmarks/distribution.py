"""Throughput of the optimal distribution of driving forces, against the Pinocchio reference.

Run from the repository root::

    PYTHONPATH=src python benchmarks/distribution.py [--states 2000] [--ref-states 200] [--repeats 5] [--write]

``--write`` puts the table in docs/benchmarks.md between ``<!-- distribution:throughput -->`` markers.

For :func:`gaitopt.machine.generators.hexapod` in a three-support state (tripod RF, RH,
LM) and in a six-support state it times, in one process:

- gaitopt's public batched evaluation ``gaitopt.mechanics.pointwise.distribute_batch(machine,
  X, stance, method=..., backend=..., check=...)`` for the paper's method
  (three legs only) and the KKT method, with CasADi's virtual machine
  (``backend="vm"``) and with generated, compiled C (``backend="c"``), each
  with the checks off (``check=False``) and on (``check=True``, the default),
  on the same K random states (a (K, 24 + 9N) state matrix);
- the independent Pinocchio-plus-numpy reference
  ``tests/reference.PinMachine.kkt_distribution``, one state at a time, on the
  first ``--ref-states`` of those states.

Before timing, every variant is checked against the reference to 1e-9
(relative to the size of the forces); the run aborts otherwise. The variants
run interleaved, ``--repeats`` rounds, and each keeps its best round, so that
the ratios stay meaningful on a busy machine. The table gives microseconds and
states per second and the speed-up over the reference; the targets are a
speed-up of at least 10 and under 5 microseconds per state for the compiled
batched variants (with and without the checks).

A profile of the compiled variants follows: the instruction counts of the
symbolic functions and of their parts, and where the time of one batched call
goes: the compiled code alone (one mapped function over all K states,
evaluated through ``casadi.Function.buffer`` on preallocated numpy arrays,
the floor for any caller), the vectorised checks, and the rest (stance and
weight parsing, chunking, grouping, allocation). For comparison it also times
the former path, the mapped function called with numpy arguments, which
CasADi converts to and from ``casadi.DM``.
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
from gaitopt.mechanics import pointwise as api
from gaitopt.machine import generators as machines  # noqa: E402
from gaitopt.mechanics.pointwise import Distributor, parse_weights  # noqa: E402
from gaitopt.mechanics.distribution import (BASIS_CHOICES, basis_quality_function, kkt_function,  # noqa: E402
                                  paper_function)
from gaitopt.mechanics.dynamics import dynamics_expressions, dynamics_function, state_symbols  # noqa: E402
from gaitopt.mechanics.kinematics import kinematics_function  # noqa: E402
from gaitopt.mechanics.state import stack_states  # noqa: E402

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

    def __init__(self, stance, method, backend, check, n_states, call):
        self.stance, self.method, self.backend, self.check = stance, method, backend, check
        self.n_states, self.call = n_states, call
        self.best = float("inf")

    @property
    def us(self) -> float:
        return self.best / self.n_states * 1e6


def _methods(name):
    """The distribution methods benchmarked on a stance: the paper's needs three legs."""
    return ("paper", "kkt") if name == "tripod" else ("kkt",)


def _agreeing_variants(machine, pin, X, states, stances, weights, K, KR):
    """The timed variants, after checking each against the reference (None if one deviates)."""
    reference = {name: [pin.kkt_distribution(s, mask, weights) for s in states[:KR]]
                 for name, mask in stances.items()}
    variants = []
    worst_all = 0.0
    for name, mask in stances.items():
        rg = np.array([r.gdf for r in reference[name]])
        rf = np.array([r.reactions for r in reference[name]])
        rc = np.array([r.cost for r in reference[name]])
        for method in _methods(name):
            for backend in ("vm", "c"):
                for check in (False, True):
                    out = api.distribute_batch(machine, X, mask, method=method, backend=backend, check=check)
                    dev = max(deviation(out.gdf[:KR], rg), deviation(out.reactions[:KR], rf),
                              float((np.abs(out.cost[:KR] - rc) / np.maximum(1.0, rc)).max()))
                    worst_all = max(worst_all, dev)
                    if not dev <= TOL:
                        print(f"ABORT: {name} {method} {backend} check={check} deviates from the reference by "
                              f"{dev:.3g} > {TOL:g}")
                        return None
                    variants.append(Variant(name, method, backend, check, K,
                                            lambda m=mask, me=method, b=backend, c=check:
                                            api.distribute_batch(machine, X, m, method=me, backend=b, check=c)))
        variants.append(Variant(name, "reference", "pinocchio", None, KR,
                                lambda m=mask: [pin.kkt_distribution(s, m, weights) for s in states[:KR]]))
    print(f"all variants agree with the reference: largest relative deviation {worst_all:.2g} (limit {TOL:g})")
    return variants


def _print_table(variants, stances, args) -> None:
    """The timings of the variants, their speed-ups and the compiled targets."""
    print()
    print(f"best of {args.repeats} interleaved rounds x {args.inner} calls of gaitopt.mechanics.pointwise.distribute_batch; "
          "speed-up = reference time / variant time, per state")
    header = f"{'stance':<7} {'method':<10} {'backend':<10} {'check':<6} {'states':>6} {'us/state':>10} " \
             f"{'states/s':>11} {'speed-up':>9}  target"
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
        check = "" if v.check is None else ("on" if v.check else "off")
        print(f"{v.stance:<7} {v.method:<10} {v.backend:<10} {check:<6} {v.n_states:>6} {v.us:>10.2f} "
              f"{1e6 / v.us:>11,.0f} {speed:>8.1f}x  {target}")
    print()
    for name in stances:
        vs = {(v.method, v.backend, v.check): v for v in variants if v.stance == name}
        parts = [f"{m} c/vm = {vs[(m, 'vm', False)].us / vs[(m, 'c', False)].us:.1f}x faster"
                 for m in ("paper", "kkt") if (m, "c", False) in vs]
        parts += [f"checks cost {m} c {vs[(m, 'c', True)].us - vs[(m, 'c', False)].us:+.2f} us/state"
                  for m in ("paper", "kkt") if (m, "c", True) in vs]
        if ("paper", "c", False) in vs:
            parts.append(f"compiled kkt/paper = {vs[('paper', 'c', False)].us / vs[('kkt', 'c', False)].us:.2f}x "
                         "faster")
        print(f"{name}: " + "; ".join(parts))
    print(f"compiled targets (>= {TARGET_SPEEDUP:g}x the reference, < {TARGET_US:g} us/state, checks on and off): "
          f"{'all met' if ok else 'NOT all met'}")


def _markdown(variants, args, K) -> list:
    """The table of :func:`_print_table` as markdown lines (the block ``distribution:throughput`` of
    docs/benchmarks.md)."""
    lines = [f"### The hexapod's distribution, K = {K} random states per batched call",
             "", f"Best of {args.repeats} interleaved rounds of {args.inner} calls of "
             "`gaitopt.mechanics.pointwise.distribute_batch`; speed-up = the Pinocchio reference's time per state "
             f"over the variant's (targets of the compiled variants: at least {TARGET_SPEEDUP:g}x and under "
             f"{TARGET_US:g} µs per state).", "",
             "| stance | method | backend | checks | µs per state | states per s | speed-up |", "|---|---|---|---|---|---|---|"]
    for v in variants:
        base = next(w for w in variants if w.stance == v.stance and w.method == "reference")
        check = "" if v.check is None else ("on" if v.check else "off")
        lines.append(f"| {v.stance} | {v.method} | {v.backend} | {check} | {v.us:.2f} | {1e6 / v.us:,.0f} | "
                     f"{base.us / v.us:.1f}x |")
    return lines


def main(argv=None) -> int:
    """Run the benchmark and the profile; returns 1 if a variant disagrees with the reference."""
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--states", type=int, default=2000, help="K, states per batched call (default 2000)")
    ap.add_argument("--ref-states", type=int, default=200, help="states timed with the reference (default 200)")
    ap.add_argument("--repeats", type=int, default=5, help="interleaved rounds, best kept (default 5)")
    ap.add_argument("--inner", type=int, default=3, help="calls of each variant per round (default 3)")
    ap.add_argument("--seed", type=int, default=0)
    ap.add_argument("--no-profile", action="store_true", help="skip the profile of the compiled variants")
    ap.add_argument("--write", action="store_true", help="write the table into docs/benchmarks.md")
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
    for backend in ("vm", "c"):  # build and compile everything once, outside the timings
        for name, mask in stances.items():
            for method in _methods(name):
                api.distribute_batch(machine, X, mask, method=method, backend=backend, check=False)
    print(f"hexapod: {machine.n_legs} legs, {machine.total_mass:.3g} kg; K = {K} random states "
          f"(reference on {KR}); functions built and compiled in {time.perf_counter() - t0:.1f} s")

    # -- agreement with the reference ------------------------------------------------
    variants = _agreeing_variants(machine, pin, X, states, stances, weights, K, KR)
    if variants is None:
        return 1

    # -- interleaved timing ------------------------------------------------------------
    for r in range(args.repeats):
        order = variants[r % len(variants):] + variants[:r % len(variants)]
        for v in order:
            v.best = min(v.best, best_time(v.call, args.inner))

    _print_table(variants, stances, args)
    if args.write:
        from solve import write_docs  # benchmarks/solve.py: the blocks of docs/benchmarks.md

        write_docs(_markdown(variants, args, K), "throughput", script="distribution")

    if not args.no_profile:
        profile(machine, api.distributor(machine, "c"), X, stances, args.repeats * args.inner)
    return 0


# --------------------------------------------------------------------------- profile

def _count(name, inputs, outputs) -> int:
    return ca.Function(name, inputs, outputs).n_instructions()


def _buffered(f: ca.Function, inputs) -> tuple:
    """``f`` evaluated through ``Function.buffer`` on C-ordered copies of ``inputs``: (evaluate, results, keep)."""
    buf, evaluate = f.buffer()
    keep = [np.ascontiguousarray(a, dtype=float).reshape(-1) for a in inputs]
    res = [np.empty(f.nnz_out(i)) for i in range(f.n_out())]
    for i, a in enumerate(keep):
        buf.set_arg(i, memoryview(a))
    for i, a in enumerate(res):
        buf.set_res(i, memoryview(a))
    return evaluate, res, keep, buf


def _print_times(title: str, parts: dict, repeats: int, K: int) -> dict:
    times = {label: float("inf") for label in parts}
    for _ in range(repeats):
        for label, fn in parts.items():
            times[label] = min(times[label], best_time(fn, 1))
    print(title)
    for label, t in times.items():
        print(f"  {label:<60} {t / K * 1e6:>7.2f} us")
    return times


def profile(machine, dist: Distributor, X: np.ndarray, stances: dict, repeats: int) -> None:
    """Instruction counts of the symbolic functions, and the time split of the compiled batched calls."""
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

    # -- KKT, six legs: time split of one batched call ----------------------------------------------
    six = stances["six"]
    k = parse_weights(machine, None)
    f = dist.kkt()
    core, res, _, _ = _buffered(f.map("kkt_all", "serial", K, [1, 2, 3, 4], []),
                                [X, six.astype(float), k, np.zeros(3), np.zeros(3)])
    full = api.distribute_batch(machine, X, six, method="kkt", backend="c", check=False)
    core()
    assert np.array_equal(res[0].reshape(K, N, 3), full.gdf) and np.array_equal(res[1].reshape(K, N, 3),
                                                                                full.reactions)
    S = np.tile(six, (K, 1))
    dn, foot = res[3].reshape(K, N), res[4].reshape(K, N, 3)
    g = f.map(K)
    XT, ST, KT = np.ascontiguousarray(X.T), np.ascontiguousarray(S.T, dtype=float), np.tile(k.T, (1, K))
    parts = {
        "distribute_batch(check=False), whole call": lambda: api.distribute_batch(
            machine, X, six, method="kkt", backend="c", check=False),
        "distribute_batch(check=True), whole call": lambda: api.distribute_batch(
            machine, X, six, method="kkt", backend="c", check=True),
        "compiled code alone (one map of K, Function.buffer)": core,
        "vectorised checks alone (Distributor._check_batch)": lambda: dist._check_batch(
            S, True, dn, foot, full.gdf, full.reactions),
        "former path: mapped call on numpy, via DM, + np.asarray": lambda: [np.asarray(o) for o in
                                                                           g(XT, ST, KT, 0, 0)],
    }
    times = _print_times(f"time per state of one six-stance kkt call, K = {K}, best of {repeats}:", parts,
                         repeats, K)
    whole, whole_c = times["distribute_batch(check=False), whole call"], times[
        "distribute_batch(check=True), whole call"]
    t_core = times["compiled code alone (one map of K, Function.buffer)"]
    print(f"  -> of distribute_batch(check=False): compiled arithmetic {t_core / whole:.0%}, the rest "
          f"{(whole - t_core) / K * 1e6:.2f} us/state; check=True adds {(whole_c - whole) / K * 1e6:.2f} us/state")
    profile_paper(machine, dist, X, stances["tripod"], repeats)


def profile_paper(machine, dist: Distributor, X: np.ndarray, mask: np.ndarray, repeats: int) -> None:
    """Time split of the compiled paper variant: basis choice, grouping, one mapped call per basis."""
    K = X.shape[0]
    triple = tuple(int(j) for j in np.flatnonzero(mask))
    k = parse_weights(machine, None)
    fq = dist.basis_quality(triple)
    q_eval, q_res, _, _ = _buffered(fq.map("q", "serial", K, [], []), [X])
    q_eval()
    choice = np.argmax(q_res[0].reshape(K, -1), axis=1)
    groups = [(BASIS_CHOICES[c], np.flatnonzero(choice == c)) for c in np.unique(choice)]
    p_evals = [_buffered(dist.paper(triple, b).map("p", "serial", len(sel), [1, 2, 3], []),
                         [X[sel], k, np.zeros(3), np.zeros(3)]) for b, sel in groups]

    def paper_only():
        for e in p_evals:
            e[0]()

    def compute_only():
        q_eval()
        paper_only()

    parts = {
        "distribute_batch(method='paper', check=False), whole call": lambda: api.distribute_batch(
            machine, X, mask, method="paper", backend="c", check=False),
        "distribute_batch(method='paper', check=True), whole call": lambda: api.distribute_batch(
            machine, X, mask, method="paper", backend="c", check=True),
        "compiled code alone (quality + groups, Function.buffer)": compute_only,
        "  basis quality compiled code alone": q_eval,
        f"  {len(groups)} grouped paper calls, compiled code alone": paper_only,
        "grouping: argmax, stable sort by basis, gather of X": lambda: X[np.argsort(
            np.argmax(q_res[0].reshape(K, -1), axis=1), kind="stable")],
    }
    times = _print_times(f"time per state of one tripod paper call, K = {K}, best of {repeats}:", parts,
                         repeats, K)
    whole = times["distribute_batch(method='paper', check=False), whole call"]
    t_core = times["compiled code alone (quality + groups, Function.buffer)"]
    print(f"  -> of distribute_batch(method='paper', check=False): compiled arithmetic {t_core / whole:.0%}, "
          f"the rest {(whole - t_core) / K * 1e6:.2f} us/state")


if __name__ == "__main__":
    sys.exit(main())
