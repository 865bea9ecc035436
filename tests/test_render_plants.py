"""The meadow's plants (issue 30): stems of their flowers' heights that lean and bow each its own way, the head on
the stem's tip, leaves on the stems; measured on the meshes as drawn (the instance transforms applied)."""

import math

import numpy as np
import pytest

from warpfly.render import RenderSettings, plants
from warpfly.scene import load_scene


@pytest.fixture(scope="module")
def meadow():
    loaded = load_scene("meadow")
    return loaded.flowers, loaded.scene.flowers.seed, loaded.scene.flowers.height_cm


def drawn(fl: dict, seed: int, vary: bool):
    """Per flower, from the meshes as placed: its stem's ring centres (rings, 3) bottom to top, its head's
    transform, and its leaves' origins; matched to the flowers by the heads' positions."""
    parts = plants.flower_parts(fl, seed, vary)
    leaves_at = next(k for k, (_p, _n, far, _s) in enumerate(parts) if far is None)
    heads = np.concatenate([p for p, *_ in parts[leaves_at + 1:]])
    tops, rings = [], []
    for poses, near, _far, _size in parts[:leaves_at]:
        v = near.vertices
        levels = np.unique(np.round(v[:, 2], 6))
        centres = np.array([v[np.isclose(v[:, 2], z)].mean(axis=0) for z in levels])  # (the caps' centres too)
        for m in poses:
            c = centres @ m[:3, :3].T + m[:3, 3]
            rings.append(c)
            tops.append(c[-1])
    tops = np.array(tops)
    order = [int(np.argmin(np.linalg.norm(tops - h[:3, 3], axis=1))) for h in heads]
    return [rings[k] for k in order], heads, parts[leaves_at][0]


def test_stems_lean_and_bow_within_their_bounds_and_carry_their_heads(meadow):
    """Every head sits on its stem's tip, its axis along the stem's there (within 3 degrees: the top segment's
    chord); each stem rises its flower's height (within the scene's height_cm, spread over it), its head off its
    foot by at most LEAN_MAX per cm of height, bowed off the straight line at most BOW_MAX of its height; and they
    vary: most lean more than a quarter of LEAN_MAX, in every direction, and some bow. Planted: plants.stems
    ignoring ``vary`` (straight stems) fails the variation; the stem under the head without the lean fails the
    tip."""
    fl, seed, (lo, hi) = meadow
    rings, heads, _ = drawn(fl, seed, vary=True)
    tips = np.array([r[-1] for r in rings])
    np.testing.assert_allclose(tips, heads[:, :3, 3], atol=1e-3)
    chord = np.array([r[-1] - r[-2] for r in rings])
    chord /= np.linalg.norm(chord, axis=1, keepdims=True)
    angle = np.degrees(np.arccos(np.clip((chord * heads[:, :3, 2]).sum(axis=1), -1, 1)))
    assert angle.max() < 3.0, angle.max()
    foot = np.array([r[0] for r in rings])
    height = tips[:, 2] - foot[:, 2]
    assert (foot[:, 2] == 0).all() and (height >= lo - 1e-4).all() and (height <= hi + 1e-4).all()
    assert height.std() > 0.2 * (hi - lo)
    off = tips[:, :2] - foot[:, :2]
    lean = np.linalg.norm(off, axis=1) / height
    assert lean.max() <= plants.LEAN_MAX + 1e-6
    bow = np.array([np.linalg.norm(r - (r[0] + np.outer(r[:, 2] / (r[-1, 2] - r[0, 2]), r[-1] - r[0])), axis=1).max()
                    for r in rings])  # off the straight line from foot to tip
    assert bow.max() <= plants.BOW_MAX * height.max() + 1e-4 and (bow <= plants.BOW_MAX * height + 1e-4).all()
    assert np.mean(lean > plants.LEAN_MAX / 4) > 0.6, np.mean(lean > plants.LEAN_MAX / 4)
    quadrant = (off[:, 0] > 0).astype(int) * 2 + (off[:, 1] > 0)
    assert np.bincount(quadrant, minlength=4).min() > len(off) / 8
    assert np.mean(bow > 0.5) > 0.3


def test_straight_stems_without_the_variation(meadow):
    """Switched off (RenderSettings.plant_variation False), the stems stand straight under their heads, as before;
    it is on by default."""
    fl, seed, _ = meadow
    rings, heads, _ = drawn(fl, seed, vary=False)
    for r in rings:
        np.testing.assert_allclose(r[:, :2], np.tile(r[-1, :2], (len(r), 1)), atol=1e-6)
    np.testing.assert_allclose(heads[:, :3, 2], np.tile([0.0, 0.0, 1.0], (len(heads), 1)), atol=1e-9)
    assert RenderSettings.from_scene(load_scene("meadow").scene).plant_variation


def test_leaves_grow_on_their_stems(meadow):
    """Each stem has 2 or 3 leaves (both counts occur), each leaf's base on the stem's axis (within 1 mm of its
    polyline) between LEAF_AT of its height, each on the other side of the one below."""
    fl, seed, _ = meadow
    rings, _, poses = drawn(fl, seed, vary=True)
    leaves = poses[:, :3, 3]
    owner, share = [], []
    for p in leaves:
        best = (math.inf, -1, 0.0)
        for k, r in enumerate(rings):
            a, b = r[:-1], r[1:]
            u = np.clip(((p - a) * (b - a)).sum(axis=1) / ((b - a) ** 2).sum(axis=1), 0, 1)
            d = np.linalg.norm(a + (b - a) * u[:, None] - p, axis=1)
            if d.min() < best[0]:
                best = (d.min(), k, p[2] / r[-1, 2])
        assert best[0] < 0.1, best
        owner.append(best[1])
        share.append(best[2])
    counts = np.bincount(owner, minlength=len(rings))
    assert set(counts) == {2, 3}
    assert plants.LEAF_AT[0] - 1e-6 <= min(share) and max(share) <= plants.LEAF_AT[1] + 1e-6
    # up a stem each leaf points (its mesh's +x, seen from above) to the other side of the one below: turned by
    # half a turn, give or take the +-0.5 rad each is jittered by
    owner = np.array(owner)
    for k in range(len(rings)):
        mine = np.flatnonzero(owner == k)
        out = poses[mine[np.argsort(leaves[mine, 2])], :2, 0]
        out /= np.linalg.norm(out, axis=1, keepdims=True)
        assert ((out[:-1] * out[1:]).sum(axis=1) < math.cos(math.pi - 1.0) + 1e-6).all(), (k, out)


def test_no_stem_passes_through_another_flower_s_head(meadow):
    """No leaning, bowed stem of the meadow comes within its neighbours' head radius (and the stem's own 0.35 cm)
    of another flower's head centre."""
    fl, seed, _ = meadow
    rings, heads, _ = drawn(fl, seed, vary=True)
    centre = heads[:, :3, 3]
    radius = np.array([fl["head_radius"][int(np.argmin(np.linalg.norm(fl["xy"] - c[:2], axis=1)))] for c in centre])
    for k, r in enumerate(rings):
        pts = np.vstack([r[:-1] + (r[1:] - r[:-1]) * s for s in np.linspace(0, 1, 8)])
        d = np.linalg.norm(pts[:, None, :] - centre[None, :, :], axis=2).min(axis=0)
        d[k] = np.inf
        assert (d > radius + 0.35).all(), (k, d.min())


def test_the_renderer_draws_the_stems_it_is_told(tmp_path):
    """SceneRenderer's flower families: with the default settings the stems' instance transforms lean (a shear)
    and the heads tilt with them; with plant_variation off neither. Planted: Instances not passing the switch on
    (always straight) -> fails."""
    from test_render import small_scene

    from warpfly import render
    from warpfly.world import World

    explicit = [{"kind": "daisy", "position_cm": [-40.0 + 20.0 * k, 40.0], "height_cm": 30.0} for k in range(5)]
    loaded = small_scene(tmp_path, flowers={"explicit": explicit})
    leans = {}
    for vary in (True, False):
        world = World(loaded)
        r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene, plant_variation=vary))
        poses = np.concatenate([f.args.poses.numpy() for f in r.instances.families if not f.butterflies])
        r.close()
        leans[vary] = np.abs(poses[:, :2, 2]).max(axis=1) / np.abs(poses[:, 2, 2])
    assert np.sum(leans[True] > 0.01) >= 5 and (leans[False] == 0).all()


def test_a_flower_head_is_drawn_near_while_its_diameter_spans_the_near_level_s_pixels(tmp_path):
    """A sunflower seen level from D away: its head (by the head's own mesh) is drawn at the near level while its
    diameter (2 head radii) projects to at least FLOWER_PX pixels, 1.5 times that here, and at the far level at
    two thirds of it."""
    from test_render import H, W, small_scene

    from warpfly.assets import flowers
    from warpfly.render import SceneRenderer, camera
    from warpfly.render.instances import FLOWER_PX
    from warpfly.world import World

    radius = flowers.FLOWER_GEOMETRY["sunflower"].head_radius
    for ratio, near in ((1.5, 1), (0.67, 0)):
        loaded = small_scene(tmp_path, flowers={"explicit": [{"kind": "sunflower", "position_cm": [0.0, 0.0],
                                                              "height_cm": 35.0}]},
                             world={"grass_tufts_per_m2": 0.0})
        d = 2.0 * radius * camera.focal_px(loaded.scene.camera, H) / (ratio * FLOWER_PX)
        loaded = small_scene(tmp_path, flowers={"explicit": [{"kind": "sunflower", "position_cm": [0.0, 0.0],
                                                              "height_cm": 35.0}]},
                             world={"grass_tufts_per_m2": 0.0},
                             camera={"position_cm": [0.0, -d, 35.0], "look_at_cm": [0.0, 0.0, 35.0]})
        world = World(loaded)
        r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=W, height=H, plant_variation=False))
        r.upload_poses()
        head = flowers.flower_mesh("sunflower", tuple(loaded.flowers["color"][0]))
        heads = [f for f in r.instances.families if not f.butterflies
                 and f.levels[0][0].mesh.primitives[0].positions.shape[0] == 3 * len(head.faces)]
        assert len(heads) == 1
        assert heads[0].levels[0][0].count == near, (ratio, d)
        r.close()
