"""The ground model (gaitopt.gait.terrain): heights and normals against finite differences and closed forms,
the TOML table's errors, and the round trip of its record."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from gaitopt.errors import GaitError, ProblemFileError
from gaitopt.gait.program import GaitProgram
from gaitopt.gait.serialize import program_from_dict, program_to_dict
from gaitopt.gait.terrain import terrain_from_table
from gaitopt.optimize.problem import load_problem

RNG = np.random.default_rng(3)


def fd_normal(terrain, p, e1, e2, up, eps=1e-6):
    """The unit normal of the surface h(p) up from central differences of h along two horizontal axes."""
    dh1 = (terrain.height(p + eps * e1) - terrain.height(p - eps * e1)) / (2 * eps)
    dh2 = (terrain.height(p + eps * e2) - terrain.height(p - eps * e2)) / (2 * eps)
    n = up - dh1 * e1 - dh2 * e2
    return n / np.linalg.norm(n)


def test_slope_height_and_normal():
    t = terrain_from_table({"type": "slope", "angle": np.radians(15), "direction": [0, 1, 0]})
    p = np.array([0.3, 0.4, 0.0])
    assert t.height(p) == pytest.approx(0.4 * np.tan(np.radians(15)), rel=1e-15)
    n = t.normal(p)
    assert np.allclose(n, fd_normal(t, p, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), np.array([0, 0, 1.0])),
                       atol=1e-9)
    assert np.degrees(np.arccos(n[2])) == pytest.approx(15.0, rel=1e-12)
    # the normal is perpendicular to the surface's tangents, one along the rise
    tangent = np.array([0.0, 1.0, np.tan(np.radians(15))])
    assert abs(n @ tangent) < 1e-15


def test_slope_with_y_up():
    up = np.array([0.0, 1.0, 0.0])
    t = terrain_from_table({"type": "slope", "angle": 0.2, "direction": [1, 0, 0]}, up=up)
    p = np.array([0.5, 7.0, -0.2])  # the component along up is ignored
    assert t.height(p) == pytest.approx(0.5 * np.tan(0.2))
    assert np.allclose(t.normal(p), fd_normal(t, p, np.array([1.0, 0, 0]), np.array([0, 0, 1.0]), up), atol=1e-9)


def test_step():
    t = terrain_from_table({"type": "step", "edge": 0.3, "rise": 0.05}, forward=(1, 0, 0))
    h = t.height(np.array([[0.29, 0, 0], [0.31, 1, 0], [-5, 0, 0]]))
    assert np.array_equal(h, [0.0, 0.05, 0.0])
    assert np.allclose(t.normal(np.array([0.31, 0, 0])), [0, 0, 1])
    t.check_foothold([0.2, 0, 0.0], "RF", 0.5)
    with pytest.raises(GaitError) as e:
        t.check_foothold([0.305, 0, 0.05], "RF", 0.5)
    assert e.value.key == "terrain.edge" and "RF" in str(e.value) and "0.5 s" in str(e.value)


def test_heightmap_bilinear_and_normal():
    H = RNG.uniform(-0.02, 0.03, (5, 4))
    t = terrain_from_table({"type": "heightmap", "origin": [-0.2, -0.1], "spacing": [0.1, 0.05],
                            "heights": H.tolist()})
    for i in range(5):  # the grid points themselves
        for j in range(4):
            assert t.height(np.array([-0.2 + 0.1 * i, -0.1 + 0.05 * j, 0.0])) == pytest.approx(H[i, j], abs=1e-15)
    p = np.array([0.03, -0.02, 0.0])  # inside a cell: bilinear by hand
    u, v = (p[0] + 0.2) / 0.1, (p[1] + 0.1) / 0.05
    i, j = int(u), int(v)
    a, b = u - i, v - j
    ref = H[i, j] * (1 - a) * (1 - b) + H[i + 1, j] * a * (1 - b) + H[i, j + 1] * (1 - a) * b + H[i + 1, j + 1] * a * b
    assert t.height(p) == pytest.approx(ref, abs=1e-15)
    ez = np.array([0, 0, 1.0])
    assert np.allclose(t.normal(p), fd_normal(t, p, np.array([1.0, 0, 0]), np.array([0, 1.0, 0]), ez), atol=1e-7)
    # outside: the nearest edge value, flat
    assert t.height(np.array([5.0, -0.1, 0])) == pytest.approx(H[-1, 0])


def test_round_trip():
    for table in ({"type": "flat"}, {"type": "step", "edge": 0.3, "rise": -0.04, "direction": [0, 1, 0]},
                  {"type": "slope", "angle": 0.26, "direction": [1, 1, 0]},
                  {"type": "heightmap", "origin": [0, 0], "spacing": [0.1, 0.1], "heights": [[0, 0.01], [0.02, 0]]}):
        t = terrain_from_table(table)
        assert terrain_from_table(t.to_dict()) == t


@pytest.mark.parametrize("table,key", [
    ({"type": "lava"}, "terrain.type"),
    ({"type": "step", "rise": 0.05}, "terrain.edge"),
    ({"type": "step", "edge": 0.3, "rise": "high"}, "terrain.rise"),
    ({"type": "step", "edge": 0.3, "rise": 0.05, "direction": [0, 0, 1]}, "terrain.direction"),
    ({"type": "slope", "angle": 1.6}, "terrain.angle"),
    ({"type": "slope", "angle": 0.2, "height": 1}, "terrain.height"),
    ({"type": "heightmap", "origin": [0, 0], "spacing": [0.1, 0.0], "heights": [[0, 0], [0, 0]]}, "terrain.spacing"),
    ({"type": "heightmap", "origin": [0, 0], "spacing": [0.1, 0.1], "heights": [[0, 0], [0]]}, "terrain.heights"),
    ({"type": "heightmap", "origin": [0, 0], "spacing": [0.1, 0.1], "heights": [[0, float("nan")], [0, 0]]},
     "terrain.heights"),
])
def test_bad_tables_name_the_key(table, key):
    with pytest.raises(GaitError) as e:
        terrain_from_table(table)
    assert e.value.key == key


def test_heightmap_needs_z_up():
    with pytest.raises(GaitError) as e:
        terrain_from_table({"type": "heightmap", "origin": [0, 0], "spacing": [0.1, 0.1],
                            "heights": [[0, 0], [0, 0]]}, up=(0, 1, 0))
    assert e.value.key == "terrain.type"


# ----------------------------------------------------------------------------- programs on terrain

ROOT = Path(__file__).resolve().parents[1]
CRAWL = ROOT / "problems" / "quadruped_crawl.toml"
SLOPE = ROOT / "problems" / "quadruped_slope.toml"


@pytest.fixture(scope="module")
def crawl():
    return load_problem(CRAWL).program


def on(program, table):
    return GaitProgram(program.schedule, program.params, program.table,
                       terrain_from_table(table, up=program.up, forward=program.forward))


@pytest.mark.parametrize("direction", [[0, 1, 0], [1, 0, 0], [1, 1, 0]])
def test_program_feet_on_a_slope(crawl, direction):
    """Stance feet on the plane (closed form), the flat program's horizontal motion kept, swings above the
    ground, the feet's and the body's rates by finite differences."""
    angle = np.radians(12)
    prog = on(crawl, {"type": "slope", "angle": angle, "direction": direction})
    d = np.asarray(direction, float) / np.linalg.norm(direction)
    t = np.linspace(0.0, prog.duration, 401)
    pos, vel, acc, st = prog.foot_motion(t)
    fpos = crawl.foot_motion(t)[0]
    assert np.allclose(pos[..., :2], fpos[..., :2], atol=1e-15)  # only lifted along up
    height = np.tan(angle) * (pos @ d)
    assert np.abs((pos[..., 2] - height)[st]).max() < 1e-14
    assert (pos[..., 2] - height)[~st].min() > -1e-12  # swings clear the plane
    dt = 1e-6
    for tt in (0.37, 1.21):
        p0, p1 = prog.foot_motion(np.array([tt - dt]))[0], prog.foot_motion(np.array([tt + dt]))[0]
        v0, v1 = prog.foot_motion(np.array([tt - dt]))[1], prog.foot_motion(np.array([tt + dt]))[1]
        assert np.allclose((p1 - p0) / (2 * dt), prog.foot_motion(np.array([tt]))[1], atol=1e-8)
        assert np.allclose((v1 - v0) / (2 * dt), prog.foot_motion(np.array([tt]))[2], atol=1e-5)
        b0, b1 = prog.body_motion(np.array([tt - dt]))[0], prog.body_motion(np.array([tt + dt]))[0]
        assert np.allclose((b1 - b0) / (2 * dt), prog.body_motion(np.array([tt]))[1], atol=1e-8)
    # the normals under the stance feet are the plane's
    n = np.array([0, 0, 1.0]) - np.tan(angle) * d
    assert np.allclose(prog.foot_normals(t)[st], n / np.linalg.norm(n), atol=1e-15)
    # the rise per cycle is the slope's along the stride; the body keeps its height above the ground
    assert prog.cycle_motion(1)[1][2] == pytest.approx(np.tan(angle) * crawl.stride * d[0], abs=1e-15)
    homes = crawl.nominal_feet_body + crawl.body_height * crawl.up
    lift = np.tan(angle) * np.mean((homes + t[:, None, None] * crawl.speed * crawl.forward) @ d, axis=1)
    assert np.allclose(prog.body_height_offset(t), lift, atol=1e-15)


def test_program_on_flat_terrain_is_the_flat_program(crawl):
    prog = on(crawl, {"type": "flat"})
    t = np.linspace(0, crawl.duration, 50)
    for a, b in zip(prog.foot_motion(t), crawl.foot_motion(t)):
        assert np.array_equal(a, b)
    for a, b in zip(prog.body_motion(t), crawl.body_motion(t)):
        assert np.array_equal(a, b)


def test_program_record_keeps_the_terrain(crawl):
    prog = on(crawl, {"type": "slope", "angle": 0.2, "direction": [0, 1, 0]})
    back = program_from_dict(program_to_dict(prog))
    assert back.terrain == prog.terrain
    t = np.linspace(0, crawl.duration, 30)
    assert np.allclose(back.foot_motion(t)[0], prog.foot_motion(t)[0], atol=1e-15)
    assert "terrain" not in program_to_dict(crawl)  # a flat program's record is unchanged


def test_a_terrain_that_does_not_repeat_is_refused(crawl):
    with pytest.raises(GaitError) as e:
        on(crawl, {"type": "step", "edge": 0.02, "rise": 0.05})  # the step lies under the first stride
    assert e.value.key == "terrain" and "does not repeat" in str(e.value)


def test_a_foothold_on_the_edge_is_refused(crawl):
    """A step along the walk (edge parallel to the direction of travel) repeats with the cycle; with the edge
    under a left foot's footholds they are refused, naming the leg and the instant."""
    F = next(f for f in crawl.footholds if f.position[1] > 0)
    on(crawl, {"type": "step", "edge": float(F.position[1]) + 0.05, "rise": 0.02, "direction": [0, 1, 0]})
    with pytest.raises(GaitError) as e:
        on(crawl, {"type": "step", "edge": float(F.position[1]) + 0.005, "rise": 0.02, "direction": [0, 1, 0]})
    assert e.value.key == "terrain.edge" and "leg" in str(e.value) and "mm from the step's edge" in str(e.value)


def test_problem_file_terrain_errors(tmp_path):
    text = SLOPE.read_text()
    bad = tmp_path / "bad.toml"
    bad.write_text(text.replace('type = "slope"', 'type = "mountain"'))
    with pytest.raises(ProblemFileError) as e:
        load_problem(bad)
    assert e.value.key == "terrain.type" and "bad.toml" in str(e.value)
    with pytest.raises(ProblemFileError) as e:
        load_problem(SLOPE, ["terrain.angle=2.0"])
    assert e.value.key == "terrain.angle"
    with pytest.raises(ProblemFileError) as e:
        load_problem(SLOPE, ["terrain.height=2.0"])
    assert e.value.key == "terrain.height"


def test_simulator_ground_is_the_terrain():
    """Ray casts down on the MuJoCo model of the slope problem hit the plane h = tan(angle) y, offset by the
    foot radius."""
    mujoco = pytest.importorskip("mujoco")
    from gaitopt.simulate.model import FOOT_RADIUS, build_model

    prob = load_problem(SLOPE)
    sim = build_model(prob.machine, 0.6, terrain=prob.program.terrain)
    d = mujoco.MjData(sim.model)
    d.qpos[2] = 5.0
    mujoco.mj_forward(sim.model, d)
    angle = prob.raw["terrain"]["angle"]
    for x, y in ((0.1, 0.2), (-0.4, -0.3), (1.0, 0.05)):
        geom = np.zeros(1, np.int32)
        dist = mujoco.mj_ray(sim.model, d, np.array([x, y, 2.0]), np.array([0, 0, -1.0]), None, 1, -1, geom)
        z = 2.0 - dist
        assert z == pytest.approx(np.tan(angle) * y - FOOT_RADIUS / np.cos(angle), abs=1e-9)
