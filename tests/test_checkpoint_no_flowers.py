"""A scene without flowers checkpoints and resumes (its behaviours keep one placeholder flower row on the device,
which the checkpoint's scene check once counted as a flower the scene lacks: `render --chunks` failed on it)."""

import numpy as np
from small_world import small_scene
from test_checkpoint import state_digest

from warpfly.world import World


def test_a_world_without_flowers_resumes_bit_identical(tmp_path):
    loaded = small_scene(tmp_path, {"flowers": {"count": 0, "explicit": []}})
    assert len(loaded.flowers["height"]) == 0 and loaded.scene.behaviour.mode == "visit"
    a, b = World(loaded), World(loaded)
    a.advance_to(4)
    b.advance_to(2)
    b.save_checkpoint(tmp_path / "ck.npz")
    c, _ = World.from_checkpoint(tmp_path / "ck.npz")
    c.advance_to(4)
    x, y = state_digest(a), state_digest(c)
    for key in x:
        np.testing.assert_array_equal(x[key], y[key], err_msg=key)
