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
