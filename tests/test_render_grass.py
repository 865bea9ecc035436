"""Issue 30: denser grass near the camera, thinning with distance, each tuft's colour its own (plants.tuft_tiers)."""

import math

import numpy as np
import pytest

from warpfly import render
from warpfly.scene import load_scene
from warpfly.world import World

BASE = 20.0  # the scene's tufts per m2
EYE = np.array([0.0, -340.0])
HALF_CONE = math.radians(25.0)


@pytest.fixture(scope="module")
def renderer():
    over = {"camera": {"mode": "fixed", "position_cm": [0.0, -340.0, 25.0], "look_at_cm": [0.0, 300.0, 0.0],
                       "fov_deg": 60.0}, "render": {"width": 640, "height": 360, "shadows": False},
            "flowers": {"count": 0}, "population": {"mix": {"monshiro": 1}},
            "world": {"grass_tufts_per_m2": BASE}}
    loaded = load_scene("meadow", over)
    r = render.SceneRenderer(World(loaded), render.RenderSettings.from_scene(loaded.scene))
    r.upload_poses()
    yield r
    r.close()


def tints(r):
    return np.vstack([1.0 + f.args.poses.numpy()[:, 3, :3] for f in r.instances.families
                      if not f.butterflies and f.levels[0][0] in r.instances.tuft_batches])


def test_each_tuft_has_its_own_colour_within_the_documented_bounds(renderer):
    t = tints(renderer)
    r, g, b = t.T
    # docs/rendering.md: v (1 + 0.6 q, 1 + 0.15 q, 1 - 0.35 q), v in [0.8, 1.2], q in [0, 1]: solve r / b for q
    q = (r / b - 1.0) / (0.6 + 0.35 * r / b)
    v = r / (1.0 + 0.6 * q)
    assert q.min() > -1e-5 and q.max() < 1 + 1e-5 and v.min() > 0.8 - 1e-5 and v.max() < 1.2 + 1e-5
    np.testing.assert_allclose(g, v * (1.0 + 0.15 * q), atol=1e-5)
    assert v.std() > 0.09 and (q < 0.1).mean() > 0.2 and (q > 0.5).mean() > 0.2  # spread over the bounds
    # from the seed: the same tufts again
    again = tuft_colours_of_seed(renderer.settings.flower_seed, renderer.settings.tuft_area_cm)
    np.testing.assert_allclose(again, t, atol=1e-6)
    assert not np.allclose(tuft_colours_of_seed(renderer.settings.flower_seed + 1, renderer.settings.tuft_area_cm), t)


def tuft_colours_of_seed(seed, area):
    from warpfly.render.plants import tuft_tiers

    ax, ay = area
    tiers = tuft_tiers(round(BASE * ax * ay / 1e4), ax, ay, seed, True)
    return np.vstack([(1.0 + p[:, 3, :3]).astype(np.float32) for p, _ in tiers])


def test_tufts_per_area_fall_with_distance(renderer):
    drawn = np.vstack([b.host.numpy()[:b.count, 12:14] for b in renderer.instances.tuft_batches])
    d = drawn - EYE
    dist, off = np.hypot(*d.T), np.abs(np.arctan2(d[:, 0], d[:, 1]))
    density = []
    for lo, hi in ((40.0, 200.0), (260.0, 400.0), (450.0, 690.0)):
        n = ((dist >= lo) & (dist < hi) & (off < HALF_CONE)).sum()
        density.append(n / (HALF_CONE * (hi * hi - lo * lo) / 1e4))  # per m2 of the cone's ring
    assert density[0] > 2.5 * BASE, density  # near the camera: more than the scene's tufts
    assert density[1] < 0.9 * density[0] and density[2] < 0.9 * density[1], density
    assert density[2] > 0.8 * BASE, density  # not below the scene's tufts while they are drawn



def test_the_grass_grows_over_the_flower_field(tmp_path):
    """In a world longer than it is wide, without flowers.area_cm, the tufts' area is the procedural flower
    field's: every flower inside it, the flowers reaching to within 5 % of its edges along both axes."""
    p = tmp_path / "long.toml"
    p.write_text('name = "long"\n[world]\nsize_cm = [600.0, 240.0, 200.0]\n[flowers]\ncount = 400\n'
                 '[population]\nmix = { ageha = 2 }\n')
    loaded = load_scene(p)
    ax, ay = render.RenderSettings.from_scene(loaded.scene).tuft_area_cm
    xy = np.asarray(loaded.flowers["xy"])
    half = np.array([ax, ay]) / 2.0
    assert (np.abs(xy) <= half).all()
    assert (np.abs(xy).max(axis=0) > 0.95 * half).all(), (np.abs(xy).max(axis=0), half)
