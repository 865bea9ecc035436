"""Ambient occlusion (issue 30): the ground around a flower's stem sees less of the sky, by as much as the
footprint model of warpfly/render/occlusion.py says, and it is drawn so."""

import math

import numpy as np
from test_render import small_scene

from warpfly import render
from warpfly.render import look as lk
from warpfly.render import occlusion
from warpfly.world import World

W, H = 320, 240
FOOT = np.array([0.0, 40.0])  # the flower's stem stands here (straight: no plant variation)


def frame(tmp_path, on: bool):
    """A daisy on open ground (no tufts, no obstacles, no shadows: only the ambient occlusion differs) seen from
    above and in front, the sun from +y 40 degrees up; the frame and its world -> clip matrix."""
    loaded = small_scene(tmp_path, flowers={"explicit": [{"kind": "daisy", "position_cm": list(FOOT), "height_cm": 30.0}]},
                         world={"grass_tufts_per_m2": 0.0, "sun_elevation_deg": 40.0, "sun_azimuth_deg": 90.0},
                         behaviour={"obstacles": []},
                         camera={"position_cm": [0.0, 12.0, 40.0], "look_at_cm": [0.0, 40.0, 0.0], "fov_deg": 40.0})
    world = World(loaded)
    world.swarm.state.pos.assign(np.tile([0.0, -300.0, 40.0], (world.n, 1)).astype(np.float32))  # behind the camera
    settings = render.RenderSettings.from_scene(loaded.scene, width=W, height=H, shadows=False, plant_variation=False,
                                                ambient_occlusion=on)
    r = render.SceneRenderer(world, settings)
    img = r.draw(color_only=True)[0]
    view_proj = r.lens.get_projection_matrix(W, H) @ np.linalg.inv(r._pose)
    r.close()
    return img, view_proj, settings.look


def pixel(view_proj, p) -> tuple[int, int]:
    q = view_proj @ np.array([*p, 1.0])
    x, y = q[:2] / q[3]
    return int(round((x + 1) * W / 2 - 0.5)), int(round((1 - y) * H / 2 - 0.5))


def test_the_ground_around_a_stem_is_occluded(tmp_path):
    """Beside the stem (1-4 cm from its axis, either side) the ground's linear light with the occlusion on is the
    share the model predicts of it off: the light around it (sky and ground light on a surface facing up) times
    what the stem lets through, the sun's times half of that and a half (within 0.06); 12 cm away (past its reach) it is lit the
    same. Planted: the ground shader not reading the texture -> every ratio 1, the test fails."""
    off, view_proj, look = frame(tmp_path, False)
    on, _, _ = frame(tmp_path, True)
    sun = np.asarray(look.sun_color) * look.sun_intensity * max(look.sun_dir[2], 0.0)
    around = look.sky_light_rgb
    strength, falloff = occlusion.STEM
    for side in (-1.0, 1.0):
        for d in (1.0, 2.0, 4.0, 12.0):
            x, y = pixel(view_proj, (FOOT[0] + side * d, FOOT[1], 0.0))
            ratio = lk.unencode(on[y, x] / 255.0) / lk.unencode(off[y, x] / 255.0)
            let = 1.0 - strength * math.exp(-(d - 0.35) / falloff) if d < 0.35 + occlusion.REACH * falloff else 1.0
            want = (around * let + sun * (0.5 + 0.5 * let)) / (around + sun)
            np.testing.assert_allclose(ratio, want, atol=0.06, err_msg=f"{d} cm, side {side}")
            if d < 4.0:
                assert (ratio < 0.97).all(), (d, ratio)


def test_the_ground_around_a_rock_and_a_trunk_darkens_as_their_footprint_says(tmp_path):
    """A half-buried rock (a sphere of radius 25 cm, its centre 15 cm up: a 20 cm rim on the ground) and a trunk
    (a cylinder of radius 10 cm: its foot flares to 14.5 cm): along the ground away from each, the baked texture is
    the light 1 - 0.6 exp(-(d - R) / (0.3 R)) lets through (0.4 inside the rim R), written out again here from the
    model the module's docstring states, texel by texel."""
    from warpfly.scene_schema import Obstacle

    obstacles = [Obstacle(shape="sphere", center_cm=[0.0, 0.0, 15.0], radius_cm=25.0),
                 Obstacle(shape="cylinder", center_cm=[200.0, 0.0, 0.0], radius_cm=10.0, height_cm=300.0)]
    image, (x0, y0, sx, sy) = occlusion.bake(occlusion.footprints(np.zeros((0, 2)), np.zeros((0, 3)), obstacles))
    h, w = image.shape
    texel = 1.0 / (sx * w)
    assert math.isclose(texel, 1.0 / (sy * h))
    for (cx, cy), rim in (((0.0, 0.0), 20.0), ((200.0, 0.0), 14.5)):
        row = int((cy - y0) / texel)
        x = x0 + (np.arange(w) + 0.5) * texel
        d = np.hypot(x - cx, y0 + (row + 0.5) * texel - cy)
        near = (d < rim + 3.8 * 0.3 * rim) & (np.abs(x - cx) < 150.0)  # (the footprint ends at 4 falloffs)
        assert near.sum() > 20
        light = 1.0 - 0.6 * np.exp(-np.maximum(d - rim, 0.0) / (0.3 * rim))
        np.testing.assert_allclose(image[row, near] / 255.0, light[near], atol=1.0 / 255.0)
