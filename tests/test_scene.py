"""Scene files: shipped scenes load; every kind of bad input is refused with a message naming file, field, value."""

import subprocess
import sys

import pytest

from warpfly.errors import ConfigError
from warpfly.scene import load_scene, shipped_scenes

BASE = """
name = "t"
[world]
size_cm = [400.0, 400.0, 200.0]
[flowers]
count = 3
[population]
mix = { ageha = 2 }
"""


def load_text(tmp_path, text):
    p = tmp_path / "bad.toml"
    p.write_text(text)
    return load_scene(p)


def test_shipped_scenes_load():
    """Every shipped scene validates; the default is the meadow, with all four species and flowers."""
    assert "meadow" in shipped_scenes()
    for name in shipped_scenes():
        loaded = load_scene(name)
        assert loaded.species
    meadow = load_scene()
    assert set(meadow.species_names) == {"ageha", "monshiro", "ruri_tateha", "ichimonji_seseri"}
    assert sum(meadow.scene.population.mix.values()) >= 200 and len(meadow.flowers["height"]) >= 200


@pytest.mark.parametrize(
    "text, expected",
    [
        (BASE + "[camera]\nzoom = 2\n", r"bad\.toml: camera\.zoom = 2: unknown field"),
        (BASE.replace("count = 3", 'count = "many"'), r"bad\.toml: flowers\.count = 'many'"),
        (BASE.replace("count = 3", "count = -4"), r"bad\.toml: flowers\.count = -4: .*greater than or equal to 0"),
        (BASE + "[behaviour]\nobstacles = [{ shape = 'sphere', center_cm = [0.0, 0.0, 0.0], radius_cm = -5.0 }]\n",
         r"behaviour\.obstacles\.0\.radius_cm = -5\.0"),
        (BASE + "[[flowers.explicit]]\nkind = 'daisy'\nposition_cm = [900.0, 0.0]\n",
         r"flowers\.explicit\.0\.position_cm = \[900\.0, 0\.0\]: outside the world"),
        (BASE + "[[flowers.explicit]]\nkind = 'orchid'\nposition_cm = [0.0, 0.0]\n", r"flowers\.explicit\.0\.kind = 'orchid'"),
        (BASE.replace("ageha = 2", "moth = 2"), r"population\.mix\.moth: unknown species 'moth'"),
        (BASE + "[render]\nwidth = 641\n", r"render\.width/height = 641x720: must be even"),
        (BASE + "[render]\npreset = 'turbo'\n", r"render\.preset = 'turbo'"),
        (BASE + "[render]\ncrf = 60\n", r"render\.crf = 60"),
        (BASE + "[camera]\nmode = 'follow'\nfollow_index = 9\n", r"camera\.follow_index = 9: only 2 butterflies"),
        (BASE + "[behaviour]\nobstacles = [{ shape = 'cylinder', center_cm = [0.0, 0.0, 0.0], radius_cm = 5.0 }]\n",
         r"behaviour\.obstacles\.0\.height_cm: missing field"),
        (BASE.replace("size_cm = [400.0, 400.0, 200.0]", "size_cm = [400.0, -1.0, 200.0]"), r"world\.size_cm\.1 = -1\.0: Input should be greater than or equal to 10"),
        (BASE.replace("[population]", "[flowers.x]\n[population]"), r"\[flowers\.x\]: unknown table"),
        (BASE + "[species.mine]\nflight_type = 'fluttering'\n", r"species\.mine: mass_g: missing field"),
        (BASE + "coefficients = 'magic'\n", r"coefficients = 'magic'"),
        ("name = [\n", r"bad\.toml: not valid TOML"),
        (BASE.replace("[flowers]\ncount = 3", "[flowers]\ncount = 3\nheight_cm = [30.0, 250.0]"), r"do not fit under the world's height"),
    ],
)
def test_bad_scenes_are_refused_naming_the_field(tmp_path, text, expected):
    """Unknown keys, wrong types, out-of-range values, flowers outside the world, unknown species, ..."""
    with pytest.raises(ConfigError, match=expected):
        load_text(tmp_path, text)


def test_custom_species_fly_in_a_scene(tmp_path):
    """A scene can define its own species by the Table 2 fields and populate it."""
    from warpfly.species import PRESETS

    fields = PRESETS["monshiro"].model_dump(exclude_none=True)
    fields.pop("shape")
    lines = "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in fields.items())
    text = BASE.replace("ageha = 2", "big_white = 3") + "[species.big_white]\n" + lines + "\nmass_g = 0.03\n"
    loaded = load_text(tmp_path, text.replace("mass_g = 0.024\n", ""))
    assert loaded.species_names == ["big_white"] and loaded.species[0].mass_g == 0.03


def test_cli_reports_scene_errors_without_traceback_or_output(tmp_path):
    """`warpfly render bad.toml` prints one error line naming the field, exits 2, writes nothing."""
    p = tmp_path / "bad.toml"
    p.write_text(BASE + "[camera]\nzoom = 2\n")
    out = tmp_path / "clip.mp4"
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", str(p), "--out", str(out)],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2
    assert "camera.zoom = 2: unknown field" in r.stderr and "Traceback" not in r.stderr
    assert not out.exists() and sorted(x.name for x in tmp_path.iterdir()) == ["bad.toml"]
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", "--out", str(tmp_path / "nope" / "x.mp4")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "does not exist" in r.stderr and "Traceback" not in r.stderr


def test_scale_population_keeps_the_density():
    """More butterflies get more ground and flowers (same numbers per square metre); fewer keep the world."""
    from warpfly.scene import scale_population

    base = load_scene().scene
    n0 = sum(base.population.mix.values())
    big = load_scene(None, scale_population(base, 4 * n0)).scene
    assert sum(big.population.mix.values()) == 4 * n0
    assert big.world.size_cm[:2] == pytest.approx([2 * x for x in base.world.size_cm[:2]])
    assert big.world.size_cm[2] == base.world.size_cm[2]
    assert big.flowers.count == 4 * base.flowers.count
    density = lambda s: sum(s.population.mix.values()) / (s.world.size_cm[0] * s.world.size_cm[1])  # noqa: E731
    assert density(big) == pytest.approx(density(base))
    dense = load_scene(None, scale_population(base, 4 * n0, keep_density=False)).scene
    assert dense.world.size_cm == base.world.size_cm and dense.flowers.count == base.flowers.count
    small = load_scene(None, scale_population(base, n0 // 3)).scene
    assert small.world.size_cm == base.world.size_cm and sum(small.population.mix.values()) == n0 // 3


def test_every_default_of_the_scene_is_a_value_its_own_bounds_accept():
    """A scene that leaves a field out gets its default, which pydantic does not check: each default, written into
    a scene file, must load (a default of 0 for a field that needs >= 1 would be a value no user could write)."""
    import json

    from warpfly.scene_schema import Scene

    default = Scene()
    assert Scene.model_validate(json.loads(default.model_dump_json())) == default
    # a minimal scene file: every field of every table left out is its default
    assert default.flowers.capacity >= 1 and default.render.samples in (0, 2, 4, 8)
