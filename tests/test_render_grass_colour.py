"""Issue 30: a grass tuft's own colour factor (render/plants.py tuft_tiers) reaches the frame."""

import numpy as np

from warpfly import render
from warpfly.scene import load_scene
from warpfly.world import World


def test_a_tufts_colour_factor_reaches_the_frame():
    """The factor in a tuft's bottom row scales its colour channel by channel (shaders/mesh.vert), so its light by
    the factor to the 2.2 (colours are lit as their linear values); no multisampling: no edges mixed with the
    ground, no haze."""
    from warpfly.render.look import unencode

    over = {"camera": {"mode": "fixed", "position_cm": [0.0, -60.0, 30.0], "look_at_cm": [0.0, 0.0, 5.0],
                       "fov_deg": 50.0}, "render": {"width": 160, "height": 120, "shadows": False,
                       "samples": 0}, "flowers": {"count": 0}, "population": {"mix": {"monshiro": 1}},
            "world": {"grass_tufts_per_m2": 400.0, "haze_distance_cm": 1.0e9}, "behaviour": {"obstacles": []}}
    loaded = load_scene("meadow", over)
    world = World(loaded)
    world.swarm.state.pos.assign(np.array([[0.0, 0.0, 500.0]], np.float32))  # out of view
    frames = []
    for factor in ((1.0, 1.0, 1.0), (1.3, 1.0, 0.7)):
        r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene, grass_variation=False,
                                                                          tuft_area_cm=(60.0, 60.0)))
        fam = next(f for f in r.instances.families if not f.butterflies)
        poses = fam.args.poses.numpy()
        poses[:, 3, :3] = np.array(factor) - 1.0
        fam.args.poses.assign(poses)
        frames.append(unencode(r.draw(color_only=True)[0] / 255.0))
        r.close()
    plain, tinted = frames
    tuft = np.abs(tinted - plain).sum(axis=2) > 0.02
    assert tuft.sum() > 200
    ratio = np.median(tinted[tuft] / np.maximum(plain[tuft], 1e-4), axis=0)
    np.testing.assert_allclose(ratio, np.array([1.3, 1.0, 0.7]) ** 2.2, rtol=0.05)
