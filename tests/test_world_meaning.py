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


def test_a_window_from_the_clips_last_frame_has_one_frame_and_past_it_none_is_refused():
    """The meadow-like clip of 2 s at 24 fps has frames 0 to 47: from 47 one frame is left; from 48 none, refused
    naming --start-frame."""
    from warpfly.errors import ConfigError
    from warpfly.world import window_length

    scene = parse_scene(SCENE.format(area="") + "[render]\nseconds = 2.0\nfps = 24.0\n", "t.toml").scene
    assert window_length(scene) == 48 and window_length(scene, start_frame=47) == 1
    assert window_length(scene, frames=5, start_frame=47) == 5
    for start in (48, 60):
        with pytest.raises(ConfigError, match=rf"--start-frame = {start}: the clip has 48 frames \(0 to 47\)"):
            window_length(scene, start_frame=start)


def test_first_choices_are_staggered_over_the_first_second():
    """A visiting world's butterflies do not all make their first choice in the same frame: their first timers
    are spread uniformly over [0, 1) s."""
    w = World(parse_scene(SCENE.format(area="") + "[flowers]\ncount = 20\n", "t.toml"), device="cpu")
    t = w.behaviour.data.timer.numpy()
    assert t.min() >= 0.0 and t.max() < 1.0
    assert t.min() < 0.05 and t.max() > 0.95 and abs(t.std() - (1 / 12) ** 0.5) < 0.03
