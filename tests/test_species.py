"""Species presets (Table 2) and validation of user species."""

import numpy as np
import pytest

from warpfly.errors import ConfigError
from warpfly.species import PRESETS, get_species, parse_species


def test_presets_are_table2_verbatim():
    """The four presets carry the paper's Table 2 values unchanged."""
    a, m, r, i = (PRESETS[k] for k in ("ageha", "monshiro", "ruri_tateha", "ichimonji_seseri"))
    assert [s.mass_g for s in (a, m, r, i)] == [0.319, 0.024, 0.187, 0.031]
    assert [s.wing_area_cm2 for s in (a, m, r, i)] == [13.75, 8.25, 6.5, 1.5]
    assert [s.wing_length_cm for s in (a, m, r, i)] == [5.5, 2.8, 3.0, 2.0]
    assert [s.k_p for s in (a, m, r, i)] == [0.58, 0.54, 1.07, 0.69]
    assert [(s.pitch_up_deg, s.pitch_down_deg) for s in (a, m, r, i)] == [(30, -20), (30, -20), (10, -10), (40, -20)]
    assert [s.k_offset for s in (a, m, r, i)] == [1.0, 0.5, 1.0, 0.7]
    assert [s.turn_rate_deg_s for s in (a, m, r, i)] == [166, 83, 166, 249]
    assert [s.phi_max_deg for s in (a, m, r, i)] == [30, 30, 10, 10]
    assert [(s.flap_max_up_deg, s.flap_max_down_deg) for s in (a, m, r, i)] == [(90, -75), (90, -80), (90, -45), (80, -45)]
    assert [(s.flap_min_up_deg, s.flap_min_down_deg) for s in (a, m, r, i)] == [(5, -5), (50, -40), (45, -10), (60, -20)]
    assert [(s.feather_up_deg, s.feather_down_deg) for s in (a, m, r, i)] == [(20, -5), (30, -20), (30, -30), (20, -20)]
    assert [(s.freq_max_hz, s.freq_min_hz) for s in (a, m, r, i)] == [(15, 7), (22, 15), (25, 20), (35, 31)]
    assert (r.glide_speed_upper_cm_s, r.glide_speed_lower_cm_s) == (350, 200)
    assert [s.cp_radius_cm for s in (a, m, r, i)] == [1.0, 1.0, 5.0, 5.0]
    assert [s.psi_up_deg for s in (a, m, r, i)] == [60, 60, 45, 45]
    assert [s.psi_down_deg for s in (a, m, r, i)] == [-80, -25, 0, -22.5]
    assert m.psi_drop_deg == -60 and a.psi_drop_deg is None and r.psi_drop_deg is None
    assert [s.flight_type for s in (a, m, r, i)] == ["fluttering", "fluttering", "gliding", "darting"]


def _ageha_fields():
    return PRESETS["ageha"].model_dump(exclude_none=True)


@pytest.mark.parametrize(
    "change, field, value_text",
    [
        ({"mass_g": -0.3}, "mass_g", "-0.3"),
        ({"freq_min_hz": 20.0}, "freq_min_hz", "20.0"),
        ({"flap_max_down_deg": 95.0}, "flap_max_down_deg", "95.0"),
        ({"k_offset": 1.5}, "k_offset", "1.5"),
        ({"wing_area_cm2": "big"}, "wing_area_cm2", "'big'"),
        ({"psi_drop_deg": -10.0}, "psi_drop_deg", "-10.0"),
        ({"flight_type": "hovering"}, "flight_type", "'hovering'"),
    ],
)
def test_impossible_values_are_rejected_naming_field(change, field, value_text):
    """A wrong value is rejected with an error that names the species, the field and the value."""
    data = _ageha_fields() | change
    with pytest.raises(ConfigError) as e:
        parse_species("mine", data)
    msg = str(e.value)
    assert "species.mine" in msg and field in msg and value_text in msg


def test_unknown_and_missing_fields_are_rejected():
    """Unknown fields and missing fields are errors naming the field."""
    with pytest.raises(ConfigError, match=r"species\.mine: wingspan = 3: unknown field"):
        parse_species("mine", _ageha_fields() | {"wingspan": 3})
    data = _ageha_fields()
    del data["k_p"]
    with pytest.raises(ConfigError, match=r"species\.mine: k_p: missing field"):
        parse_species("mine", data)


def test_gliding_fields_follow_the_flight_type():
    """Only gliding species have glide speeds, and a gliding species must have both."""
    with pytest.raises(ConfigError, match="only gliding species glide"):
        parse_species("x", _ageha_fields() | {"glide_speed_upper_cm_s": 300.0, "glide_speed_lower_cm_s": 100.0})
    with pytest.raises(ConfigError, match="glide_speed"):
        parse_species("x", _ageha_fields() | {"flight_type": "gliding"})


def test_user_species_by_the_same_fields_and_lookup():
    """A user species defined by Table 2 fields is found by name before the presets; unknown names fail."""
    mine = parse_species("mine", _ageha_fields() | {"mass_g": 0.5})
    assert get_species("mine", {"mine": mine}).mass_g == 0.5
    with pytest.raises(ConfigError, match="unknown species 'nope'"):
        get_species("nope")


def test_every_kernel_species_field_has_one_declared_source():
    """warpfly.sim.model.SPECIES_PARAMS declares each field of kernels.types.SpeciesParams once, from Species fields
    that exist; every Species field reaches the kernels or is named in NOT_PACKED (a field added to either side
    without its line fails here); and the packed values are the Table 2 numbers in the kernels' units, written out
    here by hand for Ichimonji-seseri (planted: psi_drop packed in degrees fails the last check)."""
    import math

    from warpfly.kernels.types import SpeciesParams
    from warpfly.sim.model import NOT_PACKED, SPECIES_PARAMS, pack_species
    from warpfly.species import Shape, Species

    assert sorted(SPECIES_PARAMS) == sorted(SpeciesParams.vars), (
        sorted(set(SpeciesParams.vars) - set(SPECIES_PARAMS)), sorted(set(SPECIES_PARAMS) - set(SpeciesParams.vars)))
    used = set()
    for field, (sources, _convert) in SPECIES_PARAMS.items():
        for src in sources:
            head, _, tail = src.partition(".")
            if head == "shape":
                assert tail in Shape.model_fields, (field, src)
                used.add(src)
            else:
                assert head in Species.model_fields or isinstance(getattr(Species, head, None), property), (field, src)
                used.add(head)
    unused = [k for k in Species.model_fields if k not in used and k not in NOT_PACKED]
    assert not unused, unused
    shape_unused = [k for k in Shape.model_fields if f"shape.{k}" not in used]
    assert not shape_unused, shape_unused  # every beat-shape field reaches the kernels
    sp = PRESETS["ichimonji_seseri"]
    p = pack_species(sp)
    f32 = lambda x: float(np.float32(x))  # noqa: E731 (the struct holds float32)
    w = 2 * math.pi * sp.shape.pitch_frequency_hz
    by_hand = {"mass": 0.031, "wing_area": 1.5, "wing_length": 2.0, "pitch_up": 40 * math.pi / 180,
               "pitch_down": -20 * math.pi / 180, "turn_rate": 249 * math.pi / 180, "phi_max": 10 * math.pi / 180,
               "flap_max_up": 80 * math.pi / 180, "flap_max_down": -45 * math.pi / 180, "freq_max": 35.0,
               "freq_min": 31.0, "psi_up": 45 * math.pi / 180, "psi_down": -22.5 * math.pi / 180,
               "psi_drop": -90 * math.pi / 180, "can_glide": 0, "glide_upper": 0.0, "can_dive": 0,
               "offset_rate": sp.shape.offset_rate_deg_s * math.pi / 180, "pitch_dynamic": 0,
               "pitch_stiffness": w * w, "pitch_damping_rate": 2 * sp.shape.pitch_damping * w,
               "pitch_inv_inertia": 1 / (0.031 * sp.shape.pitch_gyration_cm ** 2)}
    for k, v in by_hand.items():
        assert getattr(p, k) == pytest.approx(f32(v), rel=1e-6), (k, getattr(p, k), v)
