"""A tiny scene for the export, trajectory, checkpoint and replay tests: 7 butterflies of two species visiting 6
flowers (behaviours on), a boulder, an orbiting camera that sees them all, 160 x 120 at 30 fps."""

from warpfly.scene import load_scene

W, H = 160, 120

SCENE = f"""
name = "small"
[world]
size_cm = [300.0, 300.0, 200.0]
[flowers]
count = 6
area_cm = [120.0, 120.0]
[population]
mix = {{ ageha = 4, monshiro = 3 }}
area_cm = [100.0, 100.0]
height_cm = [40.0, 90.0]
[behaviour]
obstacles = [{{ shape = "sphere", center_cm = [80.0, 80.0, 0.0], radius_cm = 15.0 }}]
[camera]
mode = "orbit"
look_at_cm = [0.0, 0.0, 50.0]
orbit_radius_cm = 320.0
orbit_height_cm = 160.0
[render]
width = {W}
height = {H}
fps = 30.0
seconds = 0.3
samples = 0
"""


def small_scene_file(tmp_path, text: str = SCENE):
    p = tmp_path / "small.toml"
    p.write_text(text)
    return p


def small_scene(tmp_path, overrides=None):
    return load_scene(small_scene_file(tmp_path), overrides)
