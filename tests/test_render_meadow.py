"""The meadow around the butterflies (issue 30): a sky with its gradient and clouds, trees whose canopies the
default clip's flower-height camera sees."""

import dataclasses
import math

import numpy as np
from test_render import small_scene

from warpfly import render
from warpfly.assets.scenery import tree_mesh
from warpfly.render.camera import Flyby
from warpfly.scene import load_scene
from warpfly.world import World

W, H = 160, 120


def sky_frame(tmp_path, **look) -> np.ndarray:
    """The sky seen from the ground, 30-75 degrees up (no butterflies, flowers or obstacles in view)."""
    loaded = small_scene(tmp_path, flowers={"explicit": []}, world={"grass_tufts_per_m2": 0.0},
                         camera={"position_cm": [0.0, -60.0, 40.0], "look_at_cm": [0.0, 40.0, 200.0],
                                 "fov_deg": 45.0})
    world = World(loaded)
    world.swarm.state.pos.assign(np.tile([0.0, -300.0, 40.0], (world.n, 1)).astype(np.float32))  # behind the camera
    settings = render.RenderSettings.from_scene(loaded.scene, width=W, height=H)
    r = render.SceneRenderer(world, dataclasses.replace(settings, look=dataclasses.replace(settings.look, **look)))
    img = r.draw(color_only=True)[0].astype(int)
    r.close()
    return img


def test_the_sky_has_its_gradient_and_clouds(tmp_path):
    """The sky dome is drawn: without clouds, towards the zenith (the frame's top) the sky is bluer than low down,
    smooth across each row (the dome was not drawn at all on llvmpipe:
    its path left the sample mask unwritten, and the frame showed the clear colour, the horizon's, everywhere).
    With clouds a part of it, 10-60 %, is whiter than the clear sky there (brighter, less saturated)."""
    clear = sky_frame(tmp_path, clouds=0.0)
    top, bottom = clear[:10].reshape(-1, 3).mean(axis=0), clear[-10:].reshape(-1, 3).mean(axis=0)
    assert top[2] - top[0] > bottom[2] - bottom[0] + 8, (top, bottom)  # bluer up high
    assert clear.std(axis=1).max() < 3.0  # no clouds: each row one colour
    cloudy = sky_frame(tmp_path)
    whiter = (cloudy.sum(axis=2) > clear.sum(axis=2) + 30) & (
        np.ptp(cloudy, axis=2) < np.ptp(clear, axis=2) - 10)
    assert 0.1 < whiter.mean() < 0.6, whiter.mean()


def in_view(pose: np.ndarray, fov_deg: float, aspect: float, points: np.ndarray) -> np.ndarray:
    """Which world points [cm] a pinhole camera (camera-to-world ``pose``, looking along its -z, +y up) sees."""
    cam = (np.linalg.inv(pose) @ np.column_stack([points, np.ones(len(points))]).T).T[:, :3]
    depth = -cam[:, 2]
    t = math.tan(math.radians(fov_deg) / 2)
    with np.errstate(divide="ignore", invalid="ignore"):
        return (depth > 1.0) & (np.abs(cam[:, 1] / depth) < t) & (np.abs(cam[:, 0] / depth) < t * aspect)


def test_the_default_clip_sees_the_trees_canopy():
    """The default clip (its flyby at flower height, 42 degree lens, 16:9) has the meadow tree's foliage (the
    canopy's vertices, placed on the scene's trunk) in view for at least a third of its length; the crown above
    the trunk, as it was, was never in view."""
    scene = load_scene("meadow").scene
    trunk = next(ob for ob in scene.behaviour.obstacles if ob.shape == "cylinder")
    tree = tree_mesh(trunk.radius_cm, trunk.height_cm)
    leaves = tree.vertices[tree.visual.vertex_colors[:, 3] < 255] + np.array(trunk.center_cm)  # (they sway)
    assert len(leaves) > 500 and leaves[:, 2].min() < 0.6 * trunk.height_cm
    fly = Flyby(scene.camera, scene, scene.render.seconds)
    aspect = scene.render.width / scene.render.height
    times = np.arange(0.0, scene.render.seconds, 0.25)
    seen = [in_view(fly.pose(t), scene.camera.fov_deg, aspect, leaves).mean() for t in times]
    assert np.mean(np.array(seen) > 0.05) > 1 / 3, np.round(seen, 2)
