"""warpfly/behaviour.py declares each field of the kernels' BehaviourParams once (issue 29): every field has exactly
one source (a [behaviour] setting, one end of a range setting, or the run), every [behaviour] setting exactly one
way to the kernels, and the packed struct holds the values written out here by hand."""

import numpy as np
import pytest

from warpfly.behaviour import ELSEWHERE, RANGES, RUN_FIELDS, SETTINGS, behaviour_params
from warpfly.kernels.types import BehaviourParams
from warpfly.scene_schema import Behaviour


def test_every_struct_field_has_exactly_one_source():
    sources = list(SETTINGS) + [f for pair in RANGES.values() for f in pair] + list(RUN_FIELDS)
    assert sorted(sources) == sorted(BehaviourParams.vars), (
        sorted(set(BehaviourParams.vars) - set(sources)), sorted({f for f in sources if sources.count(f) > 1}),
        sorted(set(sources) - set(BehaviourParams.vars)))


def test_every_behaviour_setting_reaches_the_kernels_exactly_one_way():
    ways = list(SETTINGS.values()) + list(RANGES) + list(ELSEWHERE)
    assert sorted(ways) == sorted(Behaviour.model_fields), (
        sorted(set(Behaviour.model_fields) - set(ways)), sorted({w for w in ways if ways.count(w) > 1}))


def test_the_packed_struct_holds_each_setting_where_its_name_says():
    """Distinct values in every [behaviour] setting, the struct read back field by field against this table
    (planted: two settings' sources swapped, or a range's ends in the wrong order, fail here)."""
    b = Behaviour.model_validate({
        "approach_slowdown_cm": 31.0, "separation_cm": 7.5, "neighbour_radius_cm": 22.0, "flower_search_cm": 640.0,
        "dance_probability": 0.125, "attraction": 0.375, "takeoff_seconds": 1.25, "takeoff_climb_cm": 9.0,
        "approach_timeout_s": 6.5, "approach_min_speed_cm_s": 11.0, "dance_radius_cm": 13.0, "dance_height_cm": 17.0,
        "dance_turns_per_s": 0.625, "dance_speed_cm_s": 55.0, "search_step_cm": 120.0, "obstacle_margin_cm": 4.5,
        "stem_clearance_cm": 2.5, "feed_seconds": [1.5, 4.25], "dance_seconds": [0.75, 3.5]})
    p = behaviour_params(b, frame_dt=1 / 30, seed=42, world_size_cm=(800.0, 600.0, 300.0), fly_band_cm=(20.0, 150.0))
    want = {"slowdown": 31.0, "separation": 7.5, "neighbour_radius": 22.0, "flower_search": 640.0,
            "dance_probability": 0.125, "attraction": 0.375, "takeoff_seconds": 1.25, "takeoff_climb": 9.0,
            "approach_timeout": 6.5, "approach_min_speed": 11.0, "dance_radius": 13.0, "dance_height": 17.0,
            "dance_rate": 0.625, "dance_speed": 55.0, "search_step": 120.0, "obstacle_margin": 4.5,
            "stem_clearance": 2.5, "feed_min": 1.5, "feed_max": 4.25, "dance_min": 0.75, "dance_max": 3.5,
            "frame_dt": 1 / 30, "seed": 42, "fly_low": 20.0, "fly_high": 150.0}
    for field, value in want.items():
        assert getattr(p, field) == pytest.approx(value, rel=1e-6), field
    np.testing.assert_allclose(np.array(p.half_extent), [400.0, 300.0, 300.0])
    assert set(want) | {"half_extent"} == set(BehaviourParams.vars)
