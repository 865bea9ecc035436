"""A trajectory tells every behaviour state and flight mode apart (issue 28: an enum value moved onto another's
survived every test that only compared runs with themselves)."""

from warpfly.trajectory_fields import enums


def test_every_state_and_mode_has_a_value_of_its_own():
    """The state machine of docs/model.md (search -> approach -> feeding -> take-off -> dance) and the flight modes
    (the paper's four, glide, manual, perched): one distinct value each, from 0 up (what the int8 arrays hold)."""
    e = enums()
    assert list(e["behaviour"]) == ["SEARCH", "APPROACH", "FEEDING", "TAKEOFF", "DANCE"]
    assert set(e["mode"]) == {"CLIMB", "CRUISE", "DESCEND", "DIVE", "GLIDE", "MANUAL", "PERCHED"}
    for name in ("behaviour", "mode", "flower_kind"):
        assert sorted(e[name].values()) == list(range(len(e[name]))), name


def test_an_npz_keeps_an_empty_table_of_its_attributes():
    """A .npz holds arrays only: an attribute that is an empty table is kept as a marker entry and read back
    empty (by hand, not only a round trip)."""
    import numpy as np

    from warpfly.trajectory_fields import flatten, unflatten

    flat = flatten({"seed": 3, "overrides": {}, "scene": {"world": {}, "fps": 24.0}})
    assert sorted(flat) == ["attrs.overrides.__empty__", "attrs.scene.fps", "attrs.scene.world.__empty__", "attrs.seed"]
    assert flat["attrs.overrides.__empty__"].dtype == np.bool_ and int(flat["attrs.seed"]) == 3
    assert unflatten(flat) == {"seed": 3, "overrides": {}, "scene": {"world": {}, "fps": 24.0}}


def test_a_damaged_value_is_named_by_its_frame_and_butterfly():
    """A bad value found in a block of frames read from frame ``start`` is named by its frame in the whole
    trajectory (start + its row) and its butterfly (its column), by hand."""
    import numpy as np

    from warpfly.trajectory_reader import Trajectory

    block = np.zeros((5, 3, 3))  # frames 100-104, 3 butterflies, xyz
    i = np.ravel_multi_index((2, 1, 0), block.shape)
    assert Trajectory._where("pos_cm", block, 100, i) == "frame 102, butterfly 1"
    assert Trajectory._where("time_s", np.zeros(5), 100, 4) == "frame 104"
