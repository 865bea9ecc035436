"""warpfly/limits.py's bounds are what reaches the kernels: seeds are 32-bit ints, no scene number above 1e12
(issue 28: mutants the scene and fuzz tests let through)."""

import numpy as np
import pytest

from warpfly.errors import ConfigError
from warpfly.scene import parse_scene

BASE = """
name = "t"
[world]
size_cm = [400.0, 400.0, 200.0]
haze_distance_cm = {haze}
[population]
mix = {{ ageha = 2 }}
seed = {seed}
"""


def test_the_largest_seed_is_the_largest_32_bit_int():
    top = int(np.iinfo(np.int32).max)  # 2**31 - 1, what the kernels' seeds hold
    assert parse_scene(BASE.format(seed=top, haze=6000.0), "t.toml").scene.population.seed == top
    for bad in (top + 1, 2**32 - 1):
        with pytest.raises(ConfigError, match=r"population\.seed"):
            parse_scene(BASE.format(seed=bad, haze=6000.0), "t.toml")


def test_the_largest_scene_number_is_1e12():
    assert parse_scene(BASE.format(seed=0, haze=1.0e12), "t.toml").scene.world.haze_distance_cm == 1.0e12
    with pytest.raises(ConfigError, match=r"world\.haze_distance_cm = 1050000000000\.0: out of range"):
        parse_scene(BASE.format(seed=0, haze=1.05e12), "t.toml")
