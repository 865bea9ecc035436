"""Issue 30: the distant tree line's trees stand on trunks (no crowns floating on the horizon): in the mesh, every
crown has a trunk rising from below the ground into it, and a frame close to one shows its trunk under the crown."""

import math

import numpy as np
import pytest

from warpfly.assets import terrain

SIZE = (800.0, 800.0, 300.0)  # the meadow's
SEED = 7
TALL = [800.0, 800.0, 3000.0]  # the land is the meadow's (it takes the world's ground plan), the camera may go far


def parts(mesh):
    """The tree line's connected parts, as (vertices, mean colour, faces) each."""
    out = []
    for p in mesh.split(only_watertight=False):
        out.append((np.asarray(p.vertices), np.asarray(p.visual.vertex_colors)[:, :3].mean(axis=0) / 255, len(p.faces)))
    return out


def test_every_crown_stands_on_a_trunk_from_the_ground_into_it():
    ps = parts(terrain.tree_line_mesh(SIZE, SEED))
    crowns = [(v, c) for v, c, _ in ps if c[1] > c[0]]  # greens
    trunks = [(v, n) for v, c, n in ps if c[0] > c[1]]  # bark
    assert len(crowns) > 100 and len(trunks) == len(crowns)
    assert max(n for _, n in trunks) <= 8  # a few triangles each
    centres = np.array([v[:, :2].mean(axis=0) for v, _ in trunks])
    for v, _ in crowns:
        c = v[:, :2].mean(axis=0)
        reach = np.abs(v[:, :2] - c).max()
        k = int(np.argmin(np.linalg.norm(centres - c, axis=1)))
        assert np.linalg.norm(centres[k] - c) < 0.1 * reach  # under its crown's centre
        tv = trunks[k][0]
        ground = terrain.height(tv[:, 0], tv[:, 1], SIZE, SEED)
        bottom = tv[:, 2] <= tv[:, 2].min() + 1e-6
        assert np.all(tv[bottom, 2] < ground[bottom])  # from below the ground (on a slope too) ...
        assert tv[:, 2].max() > v[:, 2].min() + 0.05 * (v[:, 2].max() - v[:, 2].min())  # ... into the crown
        lowest = v[:, 2].min() - terrain.height(np.array([c[0]]), np.array([c[1]]), SIZE, SEED)[0]
        assert lowest > 0.1 * (v[:, 2].max() - v[:, 2].min())  # the crown clear of the ground: a trunk shows


@pytest.fixture(scope="module")
def close_up(request):
    """A frame 160x120 from 5 m in front of a round-crowned tree of the tree line, level with its trunk, with
    trunks and without (the world made tall for a camera that far out: the land takes only its ground plan), and the
    tree's size."""
    from warpfly import render
    from warpfly.scene import load_scene
    from warpfly.world import World

    x, y, z, size, _, _ = next(t for t in terrain.tree_line_trees(SIZE, SEED) if not t[4])
    towards = -np.array([x, y]) / math.hypot(x, y)
    eye = np.array([x, y]) + 500.0 * towards
    ez = float(terrain.height(eye[:1], eye[1:], SIZE, SEED)[0]) + 0.25 * size
    mid = np.array([x, y, z + 0.1 * size])  # halfway between the ground (z) and the crown's foot (0.62 - 0.42)
    over = {"camera": {"mode": "fixed", "position_cm": [eye[0], eye[1], ez], "look_at_cm": mid.tolist(),
                       "fov_deg": 50.0}, "render": {"width": 160, "height": 120, "shadows": False},
            "flowers": {"count": 0}, "population": {"mix": {"monshiro": 1}},
            "world": {"grass_tufts_per_m2": 0.0, "size_cm": TALL}}
    loaded = load_scene("meadow", over)
    world = World(loaded)
    out = {}
    mp = pytest.MonkeyPatch()
    for on in (False, True):
        mp.setattr(terrain, "TRUNKS", on)
        r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene))
        out[on] = r.draw(color_only=True)[0].astype(float)
        r.close()
    mp.undo()
    return out, size


def test_a_tree_of_the_line_shows_its_trunk_under_its_crown(close_up):
    frames, size = close_up
    # the look-at point is the frame's centre: the trunk's middle; the trunk 0.08 size wide at 5 m: several px
    f = 0.5 * 120 / math.tan(math.radians(25))
    half = max(1, int(0.5 * 0.08 * size * f / 500.0) - 1)
    on, off = frames[True][60 - 2:60 + 3, 80 - half:80 + half + 1], frames[False][60 - 2:60 + 3, 80 - half:80 + half + 1]
    assert half >= 1
    # with trunks: darker than what is behind it there without (hills or sky)
    assert on.mean() < off.mean() - 20.0, (on.mean(axis=(0, 1)), off.mean(axis=(0, 1)))
