"""warpfly.world.World starts its butterflies where the scene says (issue 28: mutants the behaviour tests let
through): uniformly over population.area_cm, by default 80 % of the world, centred."""

import numpy as np
import pytest

from warpfly.scene import parse_scene
from warpfly.world import World

SCENE = """
name = "t"
[world]
size_cm = [1000.0, 600.0, 300.0]
[population]
mix = {{ ageha = 150, monshiro = 150 }}
height_cm = [50.0, 120.0]
{area}
"""


@pytest.mark.parametrize("area, half", [("", (400.0, 240.0)), ("area_cm = [200.0, 100.0]", (100.0, 50.0))])
def test_butterflies_start_spread_over_the_start_area(area, half):
    w = World(parse_scene(SCENE.format(area=area), "t.toml"), device="cpu")
    p = w.swarm.state.pos.numpy()
    for axis, h in enumerate(half):
        assert np.abs(p[:, axis]).max() <= h
        assert p[:, axis].min() < -0.8 * h and p[:, axis].max() > 0.8 * h  # 300 uniform draws reach the edges
        assert abs(p[:, axis].mean()) < 0.15 * h
    assert p[:, 2].min() >= 50.0 and p[:, 2].max() <= 120.0
