"""The plan replayed in MuJoCo: the model against the machine and the plan, and the replay of the main job."""
from __future__ import annotations

import json
import sys
import types
from pathlib import Path

import numpy as np
import pytest

try:
    import mujoco
except ImportError:
    mujoco = None
if mujoco is None or not hasattr(mujoco, "MjSpec"):
    pytest.skip("mujoco (gaitopt[sim]) is not installed", allow_module_level=True)

from gaitopt import cli
from gaitopt.errors import GaitoptError
from gaitopt.simulate import checks
from gaitopt.simulate.model import SOLIMP, SOLREF, build_model, require_mujoco
from gaitopt.simulate.replay import PLOT_FILE, REPORT_FILE, replay
from gaitopt.simulate.table import PlanTable, quintic

ROOT = Path(__file__).resolve().parents[1]
#: the tripod's solve is test_solve.py's (conftest's shared ``solved``): one worker does both
pytestmark = pytest.mark.xdist_group("solve-hexapod_tripod")


@pytest.fixture(scope="module")
def tripod(tmp_path_factory, solved):
    """The main job solved at two nodes per phase, saved and read back: (result, directory)."""
    from gaitopt.results.result import load_result

    sol = solved(ROOT / "problems" / "hexapod_tripod.toml", "solver.nodes_per_phase=2")
    directory = sol.result.save(tmp_path_factory.mktemp("sim") / "tripod", plots=False)
    return load_result(directory), directory


@pytest.fixture(scope="module")
def sim(tripod):
    res, _ = tripod
    return build_model(res.machine, res.summary["plan"]["mu"])


@pytest.fixture(scope="module")
def table(tripod, sim):
    return PlanTable.from_result(tripod[0], sim.model.opt.timestep)


def test_missing_mujoco_is_a_clear_error(monkeypatch):
    monkeypatch.setitem(sys.modules, "mujoco", types.ModuleType("mujoco"))  # a broken install: no MjSpec
    with pytest.raises(GaitoptError, match=r"needs mujoco: pip install 'gaitopt\[sim\]'"):
        require_mujoco()


def test_masses_and_inertias_are_the_machines(tripod, sim):
    machine = tripod[0].machine
    err = checks.inertia_errors(sim)
    assert max(err.values()) < 1e-12, err
    assert sim.model.body_mass.sum() == pytest.approx(machine.total_mass, rel=1e-14)
    # an inertia changed by one part in a million is seen
    I = np.array(sim.model.body_inertia[sim.body])
    sim.model.body_inertia[sim.body] = I * (1 + 1e-6)
    try:
        assert checks.inertia_errors(sim)["inertia"] > 1e-8
    finally:
        sim.model.body_inertia[sim.body] = I


def test_feet_equal_gaitopts_at_random_postures(tripod, sim):
    machine = tripod[0].machine
    rng = np.random.default_rng(3)
    lo, hi = machine.limits("lower"), machine.limits("upper")
    errs = [checks.foot_errors(sim, rng.normal(size=3), rng.uniform(-1, 1, 3), rng.uniform(lo, hi))
            for _ in range(5)]
    assert max(errs) < 1e-12


def test_free_joint_conventions_by_finite_differences(tripod, sim):
    res = tripod[0]
    for k in range(1, res.n_nodes - 1):
        err = checks.free_joint_errors(sim, res, k)
        assert err["velocity"] < 1e-7 and err["acceleration"] < 1e-7, (k, err)
    # the same check fails for a world-frame angular velocity (the body is tilted)
    def world_qvel(self, rpy, v, omega, dq):
        out = np.zeros(self.model.nv)
        out[0:3], out[3:6] = v, omega
        out[self.dof_adr.reshape(-1)] = np.asarray(dq).reshape(-1)
        return out

    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(type(sim), "qvel", world_qvel)
        assert max(checks.free_joint_errors(sim, res, k)["velocity"] for k in range(1, res.n_nodes - 1)) > 1e-3


def test_plan_satisfies_mujocos_inverse_dynamics(tripod, sim):
    res = tripod[0]
    assert checks.inverse_dynamics_errors(sim, res).max() < 1e-9
    dense = res.dense(4)
    assert checks.inverse_dynamics_errors(sim, dense).max() < 1e-9
    # without the reactions' J^T F the residual is of order one
    no_f = type(dense).__new__(type(dense))
    no_f.__dict__.update(dense.__dict__)
    object.__setattr__(no_f, "reactions", 0 * dense.reactions)
    assert checks.inverse_dynamics_errors(sim, no_f).max() > 0.1


def test_model_settings(tripod, sim):
    res = tripod[0]
    m, machine = sim.model, res.machine
    assert m.opt.timestep == 5e-4 and m.opt.impratio == 10
    assert m.opt.integrator == mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    assert m.opt.cone == mujoco.mjtCone.mjCONE_ELLIPTIC and m.opt.solver == mujoco.mjtSolver.mjSOL_NEWTON
    np.testing.assert_allclose(m.opt.gravity, machine.gravity_array)
    assert m.nu == 3 * machine.n_legs and m.nv == 6 + 3 * machine.n_legs
    jid = m.dof_jntid[sim.dof_adr]
    np.testing.assert_array_equal(m.jnt_range[jid][..., 0], machine.limits("lower"))
    np.testing.assert_array_equal(m.jnt_range[jid][..., 1], machine.limits("upper"))
    assert np.all(m.jnt_limited[jid])
    np.testing.assert_array_equal(m.actuator_trnid[sim.actuator][..., 0], jid)
    colliding = np.flatnonzero((m.geom_contype | m.geom_conaffinity) > 0)
    assert len(colliding) == machine.n_legs + 1  # the feet and the ground only
    for g in colliding:
        assert m.geom_friction[g][0] == res.summary["plan"]["mu"] and m.geom_condim[g] == 3
        np.testing.assert_allclose(m.geom_solref[g], SOLREF)
        np.testing.assert_allclose(m.geom_solimp[g][:3], SOLIMP)


def test_effort_limited_motors(tripod):
    machine = tripod[0].machine
    s = build_model(machine, 0.6, effort_limited=True)
    np.testing.assert_array_equal(s.model.actuator_forcerange[s.actuator][..., 1], machine.limits("effort"))
    assert np.all(s.model.actuator_forcelimited[s.actuator])
    assert not np.any(build_model(machine, 0.6).model.actuator_forcelimited)


def test_ground_is_normal_to_a_y_up_gravity(tripod):
    machine = tripod[0].machine.with_gravity((0.0, -9.81, 0.0))
    s = build_model(machine, 0.5)
    d = mujoco.MjData(s.model)
    mujoco.mj_forward(s.model, d)
    g = mujoco.mj_name2id(s.model, mujoco.mjtObj.mjOBJ_GEOM, "ground")
    np.testing.assert_allclose(d.geom_xmat[g].reshape(3, 3)[:, 2], [0, 1, 0], atol=1e-15)
    np.testing.assert_allclose(s.model.opt.gravity, [0, -9.81, 0])


def test_quintic_reproduces_a_quintic():
    c = np.array([0.3, -1.0, 2.0, 0.5, -4.0, 1.5])
    f = lambda t: sum(ci * t ** i for i, ci in enumerate(c))
    df = lambda t: sum(i * ci * t ** (i - 1) for i, ci in enumerate(c) if i)
    ddf = lambda t: sum(i * (i - 1) * ci * t ** (i - 2) for i, ci in enumerate(c) if i > 1)
    t0, h = 0.2, 0.7
    u = np.linspace(0, 1, 7)
    pos, vel = quintic(u, h, f(t0), df(t0), ddf(t0), f(t0 + h), df(t0 + h), ddf(t0 + h))
    np.testing.assert_allclose(pos, f(t0 + u * h), rtol=1e-13, atol=1e-13)
    np.testing.assert_allclose(vel, df(t0 + u * h), rtol=1e-12, atol=1e-12)


def test_table_follows_the_plan(tripod, table):
    res = tripod[0]
    j = np.arange(0, table.n_steps, 37)
    plan = res.sample(j * table.dt)
    np.testing.assert_array_equal(table.stance[j], plan.stance)
    assert np.abs(table.q[j] - plan.q).max() < 1e-6
    assert np.abs(table.gdf[j] - plan.gdf).max() < 1e-2 * np.abs(plan.gdf).max()
    np.testing.assert_allclose(table.shift, [0.1, 0.0, 0.0])


def test_replay_walks_with_pd_and_falls_without(tripod, sim, table):
    res = tripod[0]
    pd = replay(res, 2, sim=sim, table=table)
    r = pd.report
    print("\nwith PD:", pd.summary_line())
    assert r["success"] and not r["fell"]
    assert r["distance_ratio"] >= 0.9
    assert r["max_slip"]["value"] < 2e-3
    assert r["max_height_error"] < 5e-3 and r["max_attitude_error"] < 0.05
    assert 0 < r["pd_share"] < 0.2  # the planned forces carry the machine
    ff = replay(res, 2, kp=0.0, sim=sim, table=table)
    print("feed-forward only:", ff.summary_line())
    f = ff.report
    assert f["pd_share"] == 0.0
    assert f["fell"] or f["max_height_error"] > 3 * r["max_height_error"]
    assert f["max_attitude_error"] > r["max_attitude_error"]
    assert not f["success"]


def test_replay_reports_each_period(tripod, sim, table):
    """The replay's figures period by period: the PD share of each (the whole run's share, a weighted mean of
    theirs, lies between them), the largest distance of the body origin from the plan's in each (the whole
    series' tracking errors, split at the periods), and their growth per period (the geometric mean of the ratios);
    a replay that falls reports the periods it reached."""
    res = tripod[0]
    rep = replay(res, 3, sim=sim, table=table)
    r = rep.report
    shares, errors = r["pd_share_per_cycle"], r["body_error_per_cycle"]
    assert len(shares) == len(errors) == 3
    assert min(shares) - 1e-12 <= r["pd_share"] <= max(shares) + 1e-12 and all(0 < v < 0.2 for v in shares)
    dist = np.hypot(rep.height_error, rep.track_error)
    period = np.minimum((np.round(rep.time / table.period * table.n_steps).astype(int)) // table.n_steps, 2)
    np.testing.assert_allclose(errors, [dist[period == c].max() for c in range(3)], rtol=1e-12)
    assert r["error_growth_per_cycle"] == pytest.approx(np.sqrt(errors[2] / errors[0]), rel=1e-12)
    assert "first period" in rep.summary_line() and "per period" in rep.summary_line()
    fell = replay(res, 3, kp=0.0, sim=sim, table=table).report
    assert fell["fell"] and 1 <= len(fell["pd_share_per_cycle"]) <= 3
    assert len(fell["body_error_per_cycle"]) == int(fell["fell_at"] // table.period) + 1


def test_cli_simulate(tripod, capsys, tmp_path):
    _, directory = tripod
    code = cli.main(["simulate", str(directory), "--cycles", "1", "--out", str(tmp_path / "ok")])
    out, err = capsys.readouterr()
    assert code == 0 and err == "" and len(out.strip().splitlines()) == 1 and "walked" in out
    doc = json.loads((tmp_path / "ok" / REPORT_FILE).read_text())
    assert doc["success"] and doc["model"]["inverse_dynamics_error"] < 1e-9
    assert (tmp_path / "ok" / PLOT_FILE).stat().st_size > 1000
    code = cli.main(["simulate", str(directory), "--cycles", "1", "--kp", "0", "--out", str(tmp_path / "ff")])
    out, err = capsys.readouterr()
    assert code == 1 and len(err.strip().splitlines()) == 1 and err.startswith("gaitopt: error:")
    assert json.loads((tmp_path / "ff" / REPORT_FILE).read_text())["fell"]


def test_cli_simulate_needs_a_plan_record(capsys, tmp_path):
    old = ROOT / "results" / "hexapod_tripod"
    summary = json.loads((old / "summary.json").read_text())
    if "plan" in summary:
        pytest.skip("the committed result carries a plan record")
    code = cli.main(["simulate", str(old), "--out", str(tmp_path)])
    out, err = capsys.readouterr()
    assert code == 2 and len(err.strip().splitlines()) == 1 and "plan record" in err


@pytest.mark.slow
def test_y_up_prismatic_machine_walks(tmp_path, solved):
    """The paper's Cartesian machine (prismatic joints, gravity along -Y) replayed over one cycle."""
    res = solved(ROOT / "problems" / "paper_example.toml", "solver.nodes_per_phase=2").result
    assert not np.all(res.machine.revolute_mask)
    s = build_model(res.machine, res.summary["plan"]["mu"])
    assert checks.inverse_dynamics_errors(s, res).max() < 1e-9
    rep = replay(res, 1, rate=250.0, sim=s)
    r = rep.report
    assert r["success"] and r["max_slip"]["value"] < 2e-3 and r["max_height_error"] < 5e-3
    np.testing.assert_allclose(s.up, [0, 1, 0])
