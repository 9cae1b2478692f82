"""The ground model (gaitopt.gait.terrain): heights and normals against finite differences and closed forms,
the TOML table's errors, and the round trip of its record."""
from __future__ import annotations

import numpy as np
import pytest

from gaitopt.errors import GaitError
from gaitopt.gait.terrain import Terrain, terrain_from_table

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
