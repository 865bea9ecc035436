"""Issue 30: contact shading on what stands on the ground, not only on the ground (render/occlusion.py): a stem's
foot, a rock's and a trunk's base are darker where they meet the ground, in the meshes (so in the exports too) and
in a frame."""

import math

import numpy as np
import pytest
from test_render import small_scene

from warpfly import render
from warpfly.assets import flowers
from warpfly.render import look as lk
from warpfly.render import scenery
from warpfly.scene import Obstacle
from warpfly.world import World


def light(colors) -> np.ndarray:
    """The linear light a vertex colour shows (the shaders take colours to the 2.2), per channel."""
    return (np.asarray(colors, float)[:, :3] / 255.0) ** 2.2


@pytest.mark.parametrize("sections,bow,rings", [(6, 0.0, 1), (6, 2.4, 6), (3, 0.0, 1)])
def test_a_stem_s_foot_shows_its_share_of_the_light(sections, bow, rings):
    m = flowers.stem_mesh(sections, bow, rings)
    v, c = m.vertices, light(m.visual.vertex_colors)
    full = (np.asarray(flowers.STEM) ** 2.2)  # the stem's colour as light
    foot = v[:, 2] == 0.0
    assert foot.sum() >= sections
    share = c.sum(axis=1) / full.sum()  # (colours of 8 bits: a few % off each channel)
    np.testing.assert_allclose(share[foot], flowers.FOOT_LIGHT, rtol=0.04)
    np.testing.assert_allclose(share[~foot], 1.0, rtol=0.04)  # (from FOOT_T up)
    assert np.any((v[:, 2] > 0) & (v[:, 2] <= flowers.FOOT_T + 1e-9))  # the ring it rises to


def test_rocks_and_trunks_are_darker_at_the_ground(monkeypatch):
    obs = [Obstacle(shape="sphere", center_cm=[0.0, 0.0, 0.0], radius_cm=30.0),
           Obstacle(shape="cylinder", center_cm=[100.0, 0.0, 0.0], radius_cm=10.0, height_cm=200.0)]
    on = scenery.obstacle_meshes(obs, seed=3)
    monkeypatch.setattr(scenery, "CONTACT", False)
    off = scenery.obstacle_meshes(obs, seed=3)
    for m_on, m_off, r in zip(on, off, (30.0, 14.5)):
        z = np.maximum(m_on.vertices[:, 2], 0.0)
        want = 1.0 - 0.6 * np.exp(-z / (0.3 * r))  # strength 0.6 at the foot, falling off over 0.3 of its radius
        lit = light(m_off.visual.vertex_colors)
        seen = lit.sum(axis=1) > 0.02  # (colours of a few 1/255: rounding)
        ratio = light(m_on.visual.vertex_colors)[seen].sum(axis=1) / lit[seen].sum(axis=1)
        np.testing.assert_allclose(ratio, want[seen], atol=0.05)
        assert ratio[z[seen] < 0.05 * r].max() < 0.5 and ratio[z[seen] > 0.9 * r].min() > 0.96  # 3 falloffs up


def stem_frame(tmp_path, foot_light: float, monkeypatch):
    """A daisy's stem seen level from 30 cm (no shadows, tufts or obstacles), 320x240: the frame and its world ->
    clip matrix."""
    monkeypatch.setattr(flowers, "FOOT_LIGHT", foot_light)
    loaded = small_scene(tmp_path, flowers={"explicit": [{"kind": "daisy", "position_cm": [0.0, 40.0], "height_cm": 30.0}]},
                         world={"grass_tufts_per_m2": 0.0, "wind_sway_cm": 0.0}, behaviour={"obstacles": []},
                         camera={"position_cm": [0.0, 10.0, 3.0], "look_at_cm": [0.0, 40.0, 3.0], "fov_deg": 30.0})
    world = World(loaded)
    world.swarm.state.pos.assign(np.tile([0.0, -300.0, 40.0], (world.n, 1)).astype(np.float32))  # behind the camera
    settings = render.RenderSettings.from_scene(loaded.scene, width=320, height=240, shadows=False, plant_variation=False)
    r = render.SceneRenderer(world, settings)
    img = r.draw(color_only=True)[0]
    view_proj = r.lens.get_projection_matrix(320, 240) @ np.linalg.inv(r._pose)
    r.close()
    return img, view_proj


def test_a_stem_is_drawn_darker_at_its_foot(tmp_path, monkeypatch):
    on, vp = stem_frame(tmp_path, flowers.FOOT_LIGHT, monkeypatch)
    off, _ = stem_frame(tmp_path, 1.0, monkeypatch)

    def at(z):
        q = vp @ np.array([0.0, 39.65, z, 1.0])  # the stem's front
        x, y = q[:2] / q[3]
        return int(round((x + 1) * 160 - 0.5)), int(round((1 - y) * 120 - 0.5))

    for z, lo, hi in ((0.15, 0.3, 0.75), (8.0, 0.97, 1.03)):
        x, y = at(z)
        ratio = lk.unencode(on[y, x] / 255.0).sum() / lk.unencode(off[y, x] / 255.0).sum()
        assert lo < ratio < hi, (z, ratio)
    assert math.isfinite(ratio)
