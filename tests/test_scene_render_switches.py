"""[render] plant_variation and ambient_occlusion: a scene file's switches reach the renderer as it is built from
the scene (RenderSettings.from_scene, as warpfly render does), on by default."""

import numpy as np
import pytest

from warpfly.errors import ConfigError
from warpfly.scene import load_scene

SCENE = """
name = "switches"
[world]
size_cm = [400.0, 400.0, 200.0]
[flowers]
count = 0
explicit = [{kind = "daisy", position_cm = [-20.0, 40.0], height_cm = 30.0},
            {kind = "tulip", position_cm = [20.0, 40.0], height_cm = 30.0},
            {kind = "daisy", position_cm = [0.0, 60.0], height_cm = 30.0}]
[population]
mix = { ageha = 2 }
[camera]
mode = "fixed"
position_cm = [0.0, -60.0, 40.0]
look_at_cm = [0.0, 0.0, 40.0]
[render]
width = 64
height = 48
"""


def drawn(tmp_path, extra: str):
    """The renderer's stems' largest lean [1] and its ground's occlusion uniform for the scene with ``extra``."""
    from warpfly import render
    from warpfly.world import World

    p = tmp_path / "s.toml"
    p.write_text(SCENE + extra)
    loaded = load_scene(p)
    r = render.SceneRenderer(World(loaded), render.RenderSettings.from_scene(loaded.scene))
    try:
        poses = np.concatenate([f.args.poses.numpy() for f in r.instances.families if not f.butterflies])
        lean = float((np.abs(poses[:, :2, 2]).max(axis=1) / np.abs(poses[:, 2, 2])).max())
        return r.settings, lean, tuple(r.gl.shaders.uniforms["u_ao"])
    finally:
        r.close()


def test_each_switch_off_reaches_the_renderer_and_both_are_on_by_default(tmp_path):
    """Default: both on (stems lean, the ground's occlusion texture placed); plant_variation = false: straight
    stems, occlusion still on; ambient_occlusion = false: no occlusion, stems still lean."""
    s, lean, ao = drawn(tmp_path, "")
    assert s.plant_variation and s.ambient_occlusion and lean > 0.01 and ao != (0.0, 0.0, 0.0, 0.0)
    s, lean, ao = drawn(tmp_path, "plant_variation = false\n")
    assert not s.plant_variation and s.ambient_occlusion and lean == 0.0 and ao != (0.0, 0.0, 0.0, 0.0)
    s, lean, ao = drawn(tmp_path, "ambient_occlusion = false\n")
    assert s.plant_variation and not s.ambient_occlusion and lean > 0.01 and ao == (0.0, 0.0, 0.0, 0.0)


@pytest.mark.parametrize("field", ["plant_variation", "ambient_occlusion"])
def test_a_switch_that_is_not_a_boolean_is_refused_by_name(tmp_path, field):
    p = tmp_path / "bad.toml"
    p.write_text(SCENE + f'{field} = "maybe"\n')
    with pytest.raises(ConfigError, match=f"render.{field}.*maybe"):
        load_scene(p)


@pytest.mark.parametrize("field", ["terrain", "grass_variation"])
def test_the_terrain_and_grass_switches_reach_the_settings(tmp_path, field):
    """[render] terrain and grass_variation: true by default, false in the file is false in the settings."""
    from warpfly import render

    p = tmp_path / "s.toml"
    p.write_text(SCENE)
    assert getattr(render.RenderSettings.from_scene(load_scene(p).scene), field) is True
    p.write_text(SCENE + f"{field} = false\n")
    assert getattr(render.RenderSettings.from_scene(load_scene(p).scene), field) is False


def test_render_settings_made_without_a_scene_default_to_a_scene_s_look_switches():
    """A RenderSettings made field by field (the API, no scene) has each look switch a scene without a [render]
    table has (terrain, plant and grass variation, ambient occlusion) and draws no motion blur (shutter 0)."""
    import dataclasses

    from warpfly.render import RenderSettings
    from warpfly.scene_schema import Render

    required = {f.name: None for f in dataclasses.fields(RenderSettings)
                if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING}
    made = RenderSettings(**required)
    for name in ("terrain", "plant_variation", "grass_variation", "ambient_occlusion"):
        assert getattr(made, name) == Render.model_fields[name].default, name
    assert made.shutter_s == 0.0
