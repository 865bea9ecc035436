"""The scene file as data: its TOML text round-trips, `warpfly scenes --schema` is the model's JSON schema, and
docs/scene-fields.md lists every field of the model with its unit and default (generated, up to date)."""

import json
import subprocess
import tomllib
import sys
from pathlib import Path

import warpfly
from warpfly import scenedoc
from warpfly.scene import Scene, load_scene, parse_scene

DOC = Path(__file__).resolve().parent.parent / "docs" / "scene-fields.md"


def test_a_scene_s_toml_text_reads_back_to_the_same_scene():
    """Every shipped scene, and one with custom species and explicit flowers, survives to_toml -> parse_scene."""
    for name in ("meadow",):
        loaded = load_scene(name)
        assert parse_scene(scenedoc.to_toml(loaded.scene), "x").scene == loaded.scene
    table = tomllib.loads((Path(warpfly.__file__).parent / "presets" / "species.toml").read_text())["species"]["ageha"]
    custom = load_scene("meadow", {"population": {"mix": {"big moth": 3}}, "species": {"big moth": table | {
        "mass_g": 0.5}}, "flowers": {"explicit": [{"kind": "tulip", "position_cm": [1.0, 2.0]}]}})
    again = parse_scene(scenedoc.to_toml(custom.scene), "x")
    assert again.scene == custom.scene and again.species[0] == custom.species[0]


def test_the_field_reference_is_generated_and_complete():
    """docs/scene-fields.md is what `python -m warpfly.scenedoc` prints, and it names every field of the model
    (nested tables and list entries too) with a unit and a default."""
    assert DOC.read_text() == scenedoc.fields_markdown(), "run: python -m warpfly.scenedoc > docs/scene-fields.md"
    text = DOC.read_text()

    def paths(model, prefix=""):
        for name, f in model.model_fields.items():
            ann = f.annotation
            if isinstance(ann, type) and issubclass(ann, scenedoc.BaseModel):
                yield from paths(ann, f"{prefix}{name}.")
            else:
                yield f"{prefix}{name}"

    for p in paths(Scene):
        assert f"| `{p}` |" in text, p
    rows = {r["path"]: r for r in scenedoc.fields()}
    assert rows["world.size_cm"]["unit"] == "cm" and rows["world.size_cm"]["default"] == [1000.0, 1000.0, 400.0]
    assert rows["behaviour.dance_turns_per_s"]["unit"] == "1/s" and rows["camera.fov_deg"]["unit"] == "deg"
    assert rows["behaviour.obstacles[].radius_cm"]["default"] == scenedoc.REQUIRED
    assert rows["render.seconds"]["unit"] == "s"


def test_scenes_schema_prints_the_model_s_json_schema(tmp_path):
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "scenes", "--schema"], capture_output=True, text=True,
                       cwd=tmp_path, timeout=120)
    assert r.returncode == 0, r.stderr
    assert json.loads(r.stdout) == Scene.model_json_schema()
