"""Issue 30: petals smooth up close: each petal's outline follows its ellipse (not a 12-point icosphere's hexagon),
in the mesh and in a frame of a daisy seen from above."""

import math

import numpy as np
import pytest
from scipy.spatial import ConvexHull

from warpfly.assets import flowers


def parts(mesh):
    return mesh.split(only_watertight=False)


@pytest.mark.parametrize("kind", flowers.FLOWER_KINDS)
def test_every_petal_s_outline_fills_its_ellipse(kind):
    """Seen across its thinnest axis (the petal's own principal axes, from its vertices), a petal's outline (the
    convex hull of its vertices) covers at least 0.93 of the ellipse of its extent along the other two."""
    head = flowers.flower_mesh(kind, flowers.DEFAULT_COLORS[kind])
    petals = parts(head)
    assert len(petals) == flowers.FLOWER_GEOMETRY[kind].petals + 1  # and the centre
    for p in petals:
        v = np.asarray(p.vertices) - p.vertices.mean(axis=0)
        _, _, axes = np.linalg.svd(v, full_matrices=False)
        q = v @ axes[:2].T  # onto the plane across the thinnest axis
        a, b = 0.5 * (q.max(axis=0) - q.min(axis=0))
        assert ConvexHull(q).volume > 0.93 * math.pi * a * b


@pytest.fixture(scope="module")
def daisy_from_above():
    """A daisy (straight stem, 30 cm, no wind) seen from 22 cm above its head at 240x240, no shadows: the frame
    and, per pixel, whether its ray meets the head's plane inside a petal's ellipse or the centre's disc (from the
    petals' shape: semi-axes 0.5 and 0.16 head radii at 0.55 from the centre, every 360 / 14 degrees from the
    head's spin)."""
    from warpfly import render
    from warpfly.render import plants
    from warpfly.render.camera import look_at
    from warpfly.scene import load_scene
    from warpfly.world import World

    n, fov, eye = 240, 20.0, np.array([0.0, -0.5, 52.0])
    over = {"population": {"mix": {"monshiro": 1}, "area_cm": [20.0, 20.0], "height_cm": [150.0, 160.0]},
            "flowers": {"count": 0, "explicit": [{"kind": "daisy", "position_cm": [0.0, 0.0], "height_cm": 30.0}]},
            "behaviour": {"mode": "wander", "obstacles": []}, "world": {"grass_tufts_per_m2": 0.0, "wind_sway_cm": 0.0},
            "camera": {"mode": "fixed", "position_cm": eye.tolist(), "look_at_cm": [0.0, 0.0, 30.0], "fov_deg": fov},
            "render": {"width": n, "height": n, "shadows": False, "plant_variation": False, "samples": 0}}
    loaded = load_scene("meadow", over)
    world = World(loaded)
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene))
    image = r.draw(color_only=True)[0].astype(float)
    r.close()
    head = next(p for p, near, _, _ in plants.flower_parts(world.flowers, loaded.scene.flowers.seed, False)
                if near.metadata.get("smooth"))[0]
    spin = math.atan2(head[1, 0], head[0, 0])
    f = 0.5 * n / math.tan(math.radians(fov / 2))
    u, v = np.meshgrid(np.arange(n) + 0.5, np.arange(n) + 0.5)
    d = np.stack([(u - n / 2) / f, -(v - n / 2) / f, -np.ones_like(u)], axis=-1) @ look_at(eye, [0, 0, 30.0])[:3, :3].T
    t = (head[2, 3] - eye[2]) / d[..., 2]
    x, y = eye[0] + t * d[..., 0], eye[1] + t * d[..., 1]
    rad = flowers.FLOWER_GEOMETRY["daisy"].head_radius
    inside = np.hypot(x, y) < 0.35 * rad
    for k in range(14):
        a = spin + 2 * math.pi * k / 14
        px, py = x * math.cos(a) + y * math.sin(a) - 0.55 * rad, -x * math.sin(a) + y * math.cos(a)
        inside |= (px / (0.5 * rad)) ** 2 + (py / (0.16 * rad)) ** 2 < 1.0
    return image, inside


def test_a_daisy_from_above_shows_its_petals_ellipses(daisy_from_above):
    image, inside = daisy_from_above
    drawn = image[..., 0] > 0.9 * image[..., 1]  # white (or shaded grey) petals, the yellow centre; the ground green
    assert inside.sum() > 2000
    iou = (drawn & inside).sum() / (drawn | inside).sum()
    assert iou > 0.82, iou  # (12-point icospheres: 0.76)
