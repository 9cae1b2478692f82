"""Peer benchmark against Crocoddyl (a script, not a test): ``python benchmarks/crocoddyl_peer.py``.

The same task is solved by gaitopt (IPOPT on its multiple-shooting NLP) and by Crocoddyl (BoxFDDP and
FDDP on contact forward dynamics), and both solutions are judged by one evaluator.

Set-up: Crocoddyl 3.2.1 needs ``pin==4.0.0`` and ``libpinocchio==4.0.0`` (with the pin 4.1.0 that pip
picks by itself a friction-cone residual fails with a MemoryError), so it lives in its own venv::

    python -m venv .venv-croc
    .venv-croc/bin/pip install crocoddyl pin==4.0.0 libpinocchio==4.0.0
    .venv-croc/bin/pip install -e .          # gaitopt itself, without the test extras
    .venv-croc/bin/python benchmarks/crocoddyl_peer.py [--quadruped] [--fine-npp 50]

Without Crocoddyl the script says so and exits 0.

What it does, per problem (problems/hexapod_tripod.toml; with ``--quadruped`` also quadruped_crawl.toml):

1. gaitopt at the file's default grid and at ``--fine-npp`` nodes per phase (tripod: 50, i.e. 10 ms;
   crawl: ``--quadruped-fine-npp`` 8, i.e. 64 nodes),
   with the dense-check refinements it does by default (build, solve, iterations summed over them).
   Times are CPU seconds of the process (the machine is shared; wall times printed too).
2. Crocoddyl on a uniform 10 ms grid: the machine's own URDF (:func:`gaitopt.machine.urdf_writer.machine_to_urdf`,
   free-flyer root, total mass checked against ``machine.total_mass``), gaitopt's contact schedule, footholds
   and swing-foot references (the gait program), ``DifferentialActionModelContactFwdDynamics`` with a
   ``ContactModel3D`` per stance foot, control cost ``sum k u^2`` with gaitopt's weights k, swing-foot
   tracking, friction cones (16 facets inside the circular cone) with the minimum normal force (quadratic
   barrier), body-height, tilt and joint limits as barriers, a weak regularisation towards the nominal
   program, BoxFDDP with the effort limits (and FDDP without them), one thread,
   and a terminal target: the start state shifted by the stride (periodicity). Its start state is the
   nominal program's at t = 0, while gaitopt chooses its own periodic start; one more BoxFDDP run starts
   from gaitopt's optimised start (default grid) to separate that difference from the solvers'.
3. One evaluator for both: each solution's joint torques on a 1 ms midpoint grid (gaitopt: its plan
   evaluated between the nodes by ``Result.sample``; Crocoddyl: its piecewise-constant controls) and
   ``integral sum_stance k Q^2 dt`` by the same midpoint rule; the friction usage ``|F_t| / (mu F_n)``
   and the normal force of the stance feet on the same grid (gaitopt's reactions; Crocoddyl's contact
   forces at its nodes, held over each interval).
"""
from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

# One thread per library: on a shared machine OpenMP threads spin-wait, which multiplied Crocoddyl's
# CPU time per iteration by 40 here. Both solvers then run on one core.
for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "src"))

DT = 0.01  # Crocoddyl's grid [s]
EVAL_DT = 1e-3  # the evaluator's grid [s]


def require_crocoddyl():
    try:
        import crocoddyl
        import pinocchio  # noqa: F401
    except ImportError as e:
        print(f"crocoddyl is not importable here ({e}); nothing to compare. Set up its venv as this "
              "script's docstring says (crocoddyl, pin==4.0.0, libpinocchio==4.0.0) and run it with that python.")
        sys.exit(0)
    import pinocchio as pin
    if pin.__version__ != "4.0.0":
        print(f"warning: pinocchio {pin.__version__}; crocoddyl 3.2.1 needs pin==4.0.0 for friction cones")
    return crocoddyl, pin


# --------------------------------------------------------------------------- gaitopt
class _TimedNlp:
    """casadi's nlpsol with the CPU time of its calls added to CPU["solve"]."""

    def __init__(self, f):
        self.f = f

    def __call__(self, **kw):
        t = time.process_time()
        try:
            return self.f(**kw)
        finally:
            CPU["solve"] += time.process_time() - t

    def stats(self):
        return self.f.stats()


CPU = {"build": 0.0, "solve": 0.0}


def solve_gaitopt(path, overrides):
    """gaitopt's solve with its dense-check refinements; CPU seconds of the builds and of IPOPT alone."""
    import gaitopt.optimize.solver as gs
    from gaitopt.optimize.problem import load_problem

    class TimedSolver(gs.Solver):
        def __init__(self, *a, **k):
            t = time.process_time()
            super().__init__(*a, **k)
            self.nlpsol = _TimedNlp(self.nlpsol)
            CPU["build"] += time.process_time() - t

    problem = load_problem(path, overrides)
    CPU.update(build=0.0, solve=0.0)
    plain, gs.Solver = gs.Solver, TimedSolver  # refine() builds its own solvers
    try:
        sol = gs.refine(TimedSolver(problem).solve())
    finally:
        gs.Solver = plain
    s = sol.result.summary["solver"]
    return {"problem": problem, "sol": sol, "build": CPU["build"], "solve": CPU["solve"],
            "build_wall": s["total_build_time"], "solve_wall": s["total_wall_time"],
            "iters": s["total_iterations"], "nodes": problem.grid.n_intervals,
            "status": sol.status + ("; holds between the nodes" if sol.success else "; fails the dense check"), "refinements": s["refinements"]}


def gaitopt_on_grid(sol, times):
    """Torques (T, N, 3), reactions (T, N, 3) of gaitopt's plan at ``times``."""
    res = sol.result.sample(times)
    return np.asarray(res.gdf), np.asarray(res.reactions)


# --------------------------------------------------------------------------- Crocoddyl
class CrocTask:
    """The gaitopt problem as a Crocoddyl shooting problem on a uniform grid of step DT."""

    def __init__(self, problem, crocoddyl, pin, dt=DT, start=None):
        from gaitopt.gait.ik import LegIK
        from gaitopt.machine.urdf_writer import machine_to_urdf

        self.croc, self.pin, self.problem, self.dt = crocoddyl, pin, problem, dt
        m, prog, st = problem.machine, problem.program, problem.settings
        self.machine, self.program = m, prog
        t0, c0 = time.perf_counter(), time.process_time()
        model = pin.buildModelFromXML(machine_to_urdf(m), pin.JointModelFreeFlyer())
        model.gravity.linear = np.asarray(m.gravity_array, float)
        self.mass = float(pin.computeTotalMass(model))
        if abs(self.mass - m.total_mass) > 1e-9 * m.total_mass:
            raise SystemExit(f"Pinocchio's mass {self.mass} kg differs from gaitopt's {m.total_mass} kg")
        if model.nq != model.nv + 1:
            raise SystemExit("a leg joint with more than one configuration coordinate (continuous joint)")
        self.model, self.data = model, model.createData()
        self.jid = [[int(model.getJointId(n)) for n in leg.joint_names] for leg in m.legs]
        self.iv = np.array([[model.idx_vs[i] for i in row] for row in self.jid])  # velocity index
        self.iq = np.array([[model.idx_qs[i] for i in row] for row in self.jid])
        self.fid = [model.getFrameId(f"{leg.name}_foot") for leg in m.legs]
        self.up = np.asarray(prog.up, float)
        k = np.asarray(st.weights, float)  # (N, 3) k per joint, machine order
        self.k_u = np.zeros(model.nv - 6)
        self.k_u[self.iv.reshape(-1) - 6] = k.reshape(-1)
        eff = m.limits("effort")
        e = np.full(model.nv - 6, 1e6)
        e[self.iv.reshape(-1) - 6] = np.where(np.isfinite(eff) & (eff > 0), eff, 1e6).reshape(-1)
        self.effort = e
        self.ik = LegIK(m)
        self.N = int(round(prog.duration / dt))
        self.times = dt * np.arange(self.N + 1)
        self.stance = prog.stance_at(self.times[:-1] + dt / 2)  # (N, legs): the set of each interval
        self.feet, _, _, _ = prog.foot_motion(self.times)
        self.x_nom = [self.nominal_state(t, i) for i, t in enumerate(self.times)]
        self.x0 = self.x_nom[0] if start is None else self.state_of(start)
        self.build_problem()
        self.build_wall, self.build_time = time.perf_counter() - t0, time.process_time() - c0

    def nominal_state(self, t, i=None):
        """The nominal program at t: body on its path (level), feet on the program, joint rates to match."""
        pin, model, data = self.pin, self.model, self.data
        bp, bv, _ = self.program.body_motion(np.array(t))
        fp, fv, _, _ = self.program.foot_motion(np.array([t]))
        seed = self.problem.nominal_q if i is None or i == 0 else self._last_q
        qj, err = self.ik.solve(bp, np.zeros(3), fp[0], seed)
        if err.max() > 1e-6:
            raise SystemExit(f"the nominal program is out of the legs' reach at t={t:.4g} s")
        self._last_q = qj
        q = pin.neutral(model)
        q[:3] = bp
        q[self.iq.reshape(-1)] = qj.reshape(-1)
        v = np.zeros(model.nv)
        v[:3] = bv  # identity attitude: local = world
        pin.computeJointJacobians(model, data, q)
        pin.framesForwardKinematics(model, data, q)
        for j, f in enumerate(self.fid):
            J = pin.getFrameJacobian(model, data, f, pin.LOCAL_WORLD_ALIGNED)[:3]
            cols = self.iv[j]
            v[cols] = np.linalg.solve(J[:, cols], fv[0, j] - J[:, :6] @ v[:6])
        return np.concatenate([q, v])

    def state_of(self, result):
        """Crocoddyl's state of node 0 of a gaitopt result (its optimised periodic start)."""
        from gaitopt.conventions import rpy_to_matrix

        pin, model = self.pin, self.model
        R = rpy_to_matrix(result.base_rpy[0])
        q, v = pin.neutral(model), np.zeros(model.nv)
        q[:3] = result.base_position[0]
        q[3:7] = pin.Quaternion(R).coeffs()  # x, y, z, w
        q[self.iq.reshape(-1)] = np.asarray(result.q[0]).reshape(-1)
        v[:3], v[3:6] = R.T @ result.base_velocity[0], R.T @ result.base_angular_velocity[0]  # local axes
        v[self.iv.reshape(-1)] = np.asarray(result.dq[0]).reshape(-1)
        return np.concatenate([q, v])

    def _contacts(self, i, mask):
        """A 3-D contact at every stance foot, held at its foothold (the program's foot at node i)."""
        croc, pin = self.croc, self.pin
        nu = self.actuation.nu
        cm = croc.ContactModelMultiple(self.state, nu)
        for j, on in enumerate(mask):
            if on:
                c = croc.ContactModel3D(self.state, self.fid[j], self.feet[i, j], pin.LOCAL_WORLD_ALIGNED, nu,
                                        np.array([0.0, 50.0]))
                cm.addContact(self.machine.leg_names[j], c)
        return cm

    def _dam(self, i, mask, terminal=False):
        croc, st = self.croc, self.problem.settings
        nu, nv = self.actuation.nu, self.model.nv
        contacts = self._contacts(i, mask)
        costs = croc.CostModelSum(self.state, nu)
        xn = self.x_nom[i]
        if terminal:
            w = np.r_[[1e2] * 6, [1e0] * (nv - 6), [1e1] * 6, [1e-1] * (nv - 6)]
            goal = self.x0.copy()
            goal[:3] += self.problem.grid.shift
            r = croc.ResidualModelState(self.state, goal, nu)
            costs.addCost("periodic", croc.CostModelResidual(self.state, croc.ActivationModelWeightedQuad(w), r), 1e3)
        else:
            costs.addCost("effort", croc.CostModelResidual(
                self.state, croc.ActivationModelWeightedQuad(2.0 * self.k_u), croc.ResidualModelControl(self.state, nu)), 1.0)
        for j, on in enumerate([] if terminal else mask):  # a terminal node has no control, hence no forces
            name = self.machine.leg_names[j]
            if on:
                # 16 facets inside the circular cone (4 outside it let |F_t| reach 1.41 mu F_n at the corners)
                cone = croc.FrictionCone(np.eye(3), st.mu, 16, True, st.min_normal_force)
                r = croc.ResidualModelContactFrictionCone(self.state, self.fid[j], cone, nu)
                a = croc.ActivationModelQuadraticBarrier(croc.ActivationBounds(cone.lb, cone.ub))
                costs.addCost(f"{name}_cone", croc.CostModelResidual(self.state, a, r), 1e2)
            else:
                r = croc.ResidualModelFrameTranslation(self.state, self.fid[j], self.feet[i, j], nu)
                costs.addCost(f"{name}_track", croc.CostModelResidual(self.state, r), 1e6)
        # regularisation towards the nominal program, and the bounds of gaitopt's problem as barriers
        w = np.r_[[0.0] * 3, [1.0] * 3, [1e-3] * (nv - 6), [1e-2] * 6, [1e-4] * (nv - 6)]
        costs.addCost("reg", croc.CostModelResidual(  # in proportion to k: the same share on every machine
            self.state, croc.ActivationModelWeightedQuad(w), croc.ResidualModelState(self.state, xn, nu)),
            3.6 * float(np.mean(self.k_u)))
        big = 1e6
        lo, hi = st.height_bounds
        bp, _, _ = self.program.body_motion(np.array(self.times[i]))
        h0 = float(bp @ self.up)
        dlo = np.full(2 * nv, -big)
        dhi = np.full(2 * nv, big)
        dlo[2], dhi[2] = lo - h0, hi - h0  # up = +z for the shipped problems
        dlo[3:5], dhi[3:5] = -st.attitude_bound, st.attitude_bound
        qlo, qhi = self.model.lowerPositionLimit[7:], self.model.upperPositionLimit[7:]
        qn = xn[7:self.model.nq]
        dlo[6:nv] = np.where(np.abs(qlo) < 1e6, qlo - qn, -big)
        dhi[6:nv] = np.where(np.abs(qhi) < 1e6, qhi - qn, big)
        a = croc.ActivationModelQuadraticBarrier(croc.ActivationBounds(dlo, dhi))
        costs.addCost("bounds", croc.CostModelResidual(self.state, a, croc.ResidualModelState(self.state, xn, nu)), 1e4)
        dam = croc.DifferentialActionModelContactFwdDynamics(self.state, self.actuation, contacts, costs, 0.0, True)
        dam.u_lb, dam.u_ub = -self.effort, self.effort
        return dam

    def build_problem(self):
        croc = self.croc
        self.state = croc.StateMultibody(self.model)
        self.actuation = croc.ActuationModelFloatingBase(self.state)
        running = [croc.IntegratedActionModelEuler(self._dam(i, self.stance[i]), self.dt) for i in range(self.N)]
        terminal = croc.IntegratedActionModelEuler(self._dam(self.N, self.stance[0], terminal=True), 0.0)
        self.shooting = croc.ShootingProblem(self.x0, running, terminal)
        self.shooting.nthreads = 1  # one core, like IPOPT here (the machine is shared)

    def solve(self, kind="BoxFDDP", max_iter=1000):
        croc = self.croc
        solver = getattr(croc, f"Solver{kind}")(self.shooting)
        xs = [self.x0] + list(self.x_nom[1:])
        us = self.shooting.quasiStatic(xs[:-1])
        solver.th_stop = 1e-9
        t0, c0 = time.perf_counter(), time.process_time()
        solver.solve(xs, us, max_iter, False)
        self.solve_wall, self.solve_time = time.perf_counter() - t0, time.process_time() - c0
        self.solver, self.iters = solver, int(solver.iter)
        self.shooting.calc(solver.xs, solver.us)
        return solver

    def torques_forces(self):
        """Per interval: joint torques (N, legs, 3) in the machine's order and world contact forces (N, legs, 3)."""
        us = np.array(self.solver.us)
        tau = us[:, self.iv - 6]
        F = np.zeros((self.N, self.machine.n_legs, 3))
        for i, d in enumerate(self.shooting.runningDatas):
            dd = d.differential
            for j, on in enumerate(self.stance[i]):
                if on:
                    c = dd.multibody.contacts.contacts[self.machine.leg_names[j]]
                    F[i, j] = c.f.linear  # of type LOCAL_WORLD_ALIGNED: world axes
            lam = np.asarray(dd.pinocchio.lambda_c).reshape(-1, 3)  # the contacts in name order
            order = sorted((n, j) for j, n in enumerate(self.machine.leg_names) if self.stance[i][j])
            assert np.allclose(lam, F[i, [j for _, j in order]]), "contact forces read wrongly"
        return tau, F

    def foot_errors(self):
        """Largest distance [m] of a foot from the program over the nodes (stance and swing)."""
        pin, model, data = self.pin, self.model, self.data
        worst = 0.0
        for i, x in enumerate(self.solver.xs):
            pin.framesForwardKinematics(model, data, x[:model.nq])
            for j, f in enumerate(self.fid):
                worst = max(worst, float(np.linalg.norm(data.oMf[f].translation - self.feet[i, j])))
        return worst


# --------------------------------------------------------------------------- the one evaluator
def judge(program, weights, mu, tau, F, times):
    """(criterion, max friction usage, min normal force) of torques and reactions sampled at ``times``.

    ``times`` are the midpoints of a uniform grid of step EVAL_DT; stance from the program."""
    stance = program.stance_at(times)
    k = np.asarray(weights, float)
    J = np.sum(np.where(stance[..., None], k * tau ** 2, 0.0), axis=(1, 2))
    crit = float(np.sum(J) * EVAL_DT)
    up = np.asarray(program.up, float)
    fn = F @ up
    ft = np.linalg.norm(F - fn[..., None] * up, axis=-1)
    with np.errstate(divide="ignore", invalid="ignore"):
        usage = np.where(fn > 0, ft / (mu * np.where(fn > 0, fn, 1.0)), np.inf)
    return crit, float(np.max(usage[stance])), float(np.min(fn[stance]))


def run_problem(path, fine_npp, crocoddyl, pin, args):
    from gaitopt.optimize.problem import load_problem

    print(f"\n== {path.name} ==", flush=True)
    rows = []
    base = load_problem(path)
    T = base.program.duration
    times = (np.arange(int(round(T / EVAL_DT))) + 0.5) * EVAL_DT
    weights, mu = np.asarray(base.settings.weights, float), base.settings.mu
    runs = [("gaitopt IPOPT", [])]
    if fine_npp:
        runs.append(("gaitopt IPOPT", [f"solver.nodes_per_phase={fine_npp}"]))
    for label, ov in runs:
        g = solve_gaitopt(path, ov)
        print(f"{label} {' '.join(ov) or '(default grid)'}: {g['nodes']} nodes, {g['status']}, {g['iters']} "
              f"iterations, refinements {g['refinements']}; CPU build {g['build']:.1f} s, solve {g['solve']:.1f} s "
              f"(wall {g['build_wall']:.1f} s, {g['solve_wall']:.1f} s); its own integral {g['sol'].integral:.6f}",
              flush=True)
        if not g["sol"].success:
            print("  " + "\n  ".join(line.strip() for line in g["sol"].report().splitlines()
                                     if "VIOLATED" in line or "violated by" in line), flush=True)
        tau, F = gaitopt_on_grid(g["sol"], times)
        if not ov:
            start = g["sol"].result
        rows.append((label, g["nodes"], g["build"], g["solve"], g["iters"]) + judge(
            base.program, weights, mu, tau, F, times) + (g["status"],))
    variants = [(k, None) for k in args.croc_solvers.split(",")] + [("BoxFDDP", start)]
    for kind, x0 in variants:
        task = CrocTask(base, crocoddyl, pin, start=x0)
        print(f"Crocoddyl: Pinocchio model {task.mass:.9g} kg = gaitopt's machine.total_mass {base.machine.total_mass:.9g} "
              f"kg; {task.N} nodes of {DT * 1e3:.0f} ms; built in {task.build_time:.2f} s CPU", flush=True)
        solver = task.solve(kind, args.max_iter)
        tau_n, F_n = task.torques_forces()
        idx = np.minimum((times / DT).astype(int), task.N - 1)  # the interval holding each instant
        status = (f"stop {solver.stop:.2g}, dynamics gap {solver.ffeas:.2g}, max |u| "
                  f"{np.abs(tau_n).max():.3g}, feet off the program by up to {1e3 * task.foot_errors():.2f} mm")
        print(f"Crocoddyl {kind}{'' if x0 is None else ' from gaitopt' + chr(39) + 's optimised start'}: {task.iters} iterations, CPU {task.solve_time:.1f} s (wall {task.solve_wall:.1f} s), "
              f"cost {solver.cost:.6g}; {status}", flush=True)
        label = f"Crocoddyl {kind}" + ("" if x0 is None else ", gaitopt's start")
        rows.append((label, task.N, task.build_time, task.solve_time, task.iters)
                    + judge(base.program, weights, mu, tau_n[idx], F_n[idx], times) + (status,))
    return rows


HEADER = ("| task | solver | grid nodes | build s | solve s | total s | iterations | ms/iter/node | criterion "
          "| max cone usage | min F_n N | status |")


def print_table(name, rows):
    """Print the table of one task; its rows as markdown lines."""
    print(f"\n{name}: CPU seconds; criterion = integral of sum_stance k Q^2 dt on a {EVAL_DT * 1e3:.0f} ms "
          "midpoint grid; cone usage |F_t| / (mu F_n) and F_n of the stance feet on that grid")
    lines = []
    print(HEADER + "\n|" + "---|" * 12)
    for label, n, b, s, it, crit, usage, fmin, status in rows:
        lines.append(f"| {name} | {label} | {n} | {b:.1f} | {s:.1f} | {b + s:.1f} | {it} | "
                     f"{1e3 * s / max(it, 1) / n:.2f} | {crit:.4f} | {usage:.2f} | {fmin:.2f} | {status} |")
        print(lines[-1], flush=True)
    return lines


def write_docs(tables, versions):
    """The tables into docs/benchmarks.md, block ``crocoddyl:peer`` (benchmarks/solve.py's writer)."""
    sys.path.insert(0, str(ROOT / "benchmarks"))
    from solve import write_docs as write

    lines = [f"### gaitopt against Crocoddyl ({versions}; CPU seconds, one run, load average "
             f"{os.getloadavg()[0]:.1f} at the end)", "", HEADER, "|" + "---|" * 12]
    for _, rows in tables:
        lines += rows
    write(lines, "peer", script="crocoddyl")


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--fine-npp", type=int, default=50, help="nodes per phase of gaitopt's finer grid (0: none)")
    ap.add_argument("--quadruped", action="store_true", help="also problems/quadruped_crawl.toml")
    ap.add_argument("--quadruped-fine-npp", type=int, default=8)
    ap.add_argument("--max-iter", type=int, default=1000, help="Crocoddyl's iteration limit")
    ap.add_argument("--croc-solvers", default="BoxFDDP,FDDP", help="comma-separated: BoxFDDP, FDDP")
    ap.add_argument("--no-tripod", action="store_true")
    ap.add_argument("--write", action="store_true", help="write the tables into docs/benchmarks.md")
    args = ap.parse_args(argv)
    crocoddyl, pin = require_crocoddyl()
    print(f"crocoddyl {crocoddyl.__version__}, pinocchio {pin.__version__}")
    tables = []
    if not args.no_tripod:
        tables.append(("hexapod_tripod", run_problem(ROOT / "problems" / "hexapod_tripod.toml", args.fine_npp,
                                                     crocoddyl, pin, args)))
        tables[-1] = (tables[-1][0], print_table("tripod", tables[-1][1]))
    if args.quadruped:
        tables.append(("quadruped_crawl", run_problem(ROOT / "problems" / "quadruped_crawl.toml",
                                                      args.quadruped_fine_npp, crocoddyl, pin, args)))
        tables[-1] = (tables[-1][0], print_table("A1 crawl", tables[-1][1]))
    if args.write:
        write_docs(tables, f"crocoddyl {crocoddyl.__version__}, pinocchio {pin.__version__}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
