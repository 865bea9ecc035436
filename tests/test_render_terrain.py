"""Issue 30: the land beyond the flown area rises in hills with a tree line; over the flown area it stays flat."""

import math

import numpy as np
import pytest

from warpfly.assets import terrain

SIZE = (800.0, 800.0, 300.0)


def documented_height(x, y, seed):
    """docs/rendering.md's profile, written out again: flat within 1.1 half-diagonals, then H (1 - e^(-d/L))^2 m(a)."""
    r0 = 1.1 * 0.5 * math.hypot(SIZE[0], SIZE[1])
    side = max(SIZE[:2])
    p = np.random.default_rng(seed + 41).uniform(0.0, 2.0 * math.pi, 3)
    r, a = np.hypot(x, y), np.arctan2(y, x)
    m = 1 + 0.35 * np.sin(3 * a + p[0]) + 0.2 * np.sin(5 * a + p[1]) + 0.1 * np.sin(11 * a + p[2])
    d = np.maximum(r - r0, 0.0)
    return np.where(r <= r0, 0.0, 0.3 * side * (1 - np.exp(-d / side)) ** 2 * m), r0


def test_the_ground_is_flat_where_butterflies_fly_and_rises_beyond():
    mesh = terrain.terrain_mesh(SIZE, 9000.0, seed=7)
    v = mesh.vertices
    want, r0 = documented_height(v[:, 0], v[:, 1], 7)
    np.testing.assert_allclose(v[:, 2], want, atol=1e-6)
    inside = (np.abs(v[:, 0]) <= SIZE[0] / 2) & (np.abs(v[:, 1]) <= SIZE[1] / 2)  # the world's box
    assert np.all(v[inside, 2] == 0.0) and np.all(mesh.vertex_normals[inside] == (0.0, 0.0, 1.0))
    # every triangle reaching over the flown area (points spread over it) is flat: no slope leaks into it
    w = np.array([(i, j, 8 - i - j) for i in range(9) for j in range(9 - i)]) / 8.0
    pts = np.einsum("sk,fkd->fsd", w, v[mesh.faces])
    over = ((np.abs(pts[:, :, 0]) <= SIZE[0] / 2) & (np.abs(pts[:, :, 1]) <= SIZE[1] / 2)).any(axis=1)
    assert over.sum() >= 32 and np.all(v[mesh.faces[over]][:, :, 2] == 0.0)
    r = np.hypot(v[:, 0], v[:, 1])
    rings = np.unique(np.round(r[r > r0 + 1], 3))
    means = [v[np.abs(r - q) < 1e-3, 2].mean() for q in rings]
    assert np.all(np.diff(means) > 0) and means[0] > 0 and means[-1] > 150.0  # rising with distance, metres high


def test_the_tree_line_stands_on_the_hills_beyond_the_flown_area():
    trees = terrain.tree_line_mesh(SIZE, seed=7)
    v = trees.vertices
    r0 = documented_height(np.zeros(1), np.zeros(1), 7)[1]
    assert np.hypot(v[:, 0], v[:, 1]).min() > r0 + 1000.0
    ground = documented_height(v[:, 0], v[:, 1], 7)[0]
    assert np.all(v[:, 2] > ground - 200.0) and (v[:, 2] - ground).max() > 100.0


@pytest.fixture(scope="module")
def frames():
    from warpfly import render
    from warpfly.scene import load_scene
    from warpfly.world import World

    over = {"camera": {"mode": "fixed", "position_cm": [0.0, -300.0, 40.0], "look_at_cm": [0.0, 300.0, 45.0],
                       "fov_deg": 50.0}, "render": {"width": 160, "height": 90, "shadows": False},
            "flowers": {"count": 0}, "population": {"mix": {"monshiro": 1}}, "world": {"grass_tufts_per_m2": 0.0}}
    loaded = load_scene("meadow", over)
    world = World(loaded)
    out = {}
    for on in (False, True):
        r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene, terrain=on))
        out[on] = r.draw(color_only=True)[0].astype(float)
        r.close()
    return out


def test_the_horizon_shows_hills_and_trees_and_the_meadow_is_unchanged(frames):
    diff = np.abs(frames[True] - frames[False]).sum(axis=2).mean(axis=1)  # per row
    # the flat ground's horizon: the camera 40 cm high looking 5 cm up over 600 cm; rows just above it
    horizon = int(round(45 - 90 / 2 / math.tan(math.radians(25)) * math.atan2(5, 600)))
    assert diff[horizon - 6:horizon + 1].max() > 20.0, diff[horizon - 8:horizon + 3]
    assert diff[-25:].max() < 1.0  # the flown area's ground, near the camera, exactly as before
