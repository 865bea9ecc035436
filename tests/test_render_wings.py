"""Butterflies that keep their colours (issue 30): a far butterfly is drawn in its species' mean wing colour, the
mean of the pattern's light as the near level shows it (not darker, not grey), by GL and by the splat; wings lit
from behind let light through."""

import dataclasses
import math

import numpy as np
import pyrender
from test_render import dilate, erode, far_everything, place, pose, small_scene

from warpfly import render
from warpfly.render.look import unencode
from warpfly.world import World

SPECIES = ("ageha", "monshiro", "ruri_tateha", "ichimonji_seseri")
W, H = 640, 480
AT = [[-7.0, -6.0, 40.0], [7.0, -6.0, 40.0], [-7.0, 6.0, 40.0], [7.0, 6.0, 40.0]]


def four_scene(tmp_path, camera_z: float, sun_elevation: float = 50.0, dark: bool = False):
    """One butterfly of each species on a 2 x 2 grid at 40 cm, the camera ``camera_z`` [cm] up, nearly straight
    above or below them; no grass, flowers or shadows; ``dark``: a black sky and ground (only the sun lights)."""
    world = {"grass_tufts_per_m2": 0.0, "sun_elevation_deg": sun_elevation}
    if dark:
        world |= dict.fromkeys(("sky_color", "sky_horizon_color", "ground_color", "ground_dry_color"), [0.0] * 3)
    return small_scene(tmp_path, population={"mix": dict.fromkeys(SPECIES, 1)}, flowers={"explicit": []},
                       world=world, render={"shadows": False},
                       camera={"position_cm": [0.0, -4.0, camera_z], "look_at_cm": [0.0, 0.0, 40.0],
                               "fov_deg": 60.0})


def flat(world):
    """The butterflies on their grid, wings spread flat (their planes horizontal) until the next step."""
    place(world, AT, yaw_deg=90.0)
    pose(world)


def wings_seen(world, masks_from=None, **settings):
    """The frame's linear light (its colours un-encoded), with the butterflies' bodies hidden (where GL draws
    them); per species the pixels of its wings: those of a segmentation render of the level they are drawn at
    (``masks_from``: RenderSettings fields of another renderer to take them from); the light without them."""
    def draw(kw, seg: bool):
        r = render.SceneRenderer(world, render.RenderSettings.from_scene(world.loaded.scene, width=W, height=H,
                                                                         **kw))
        flat(world)
        r.upload_poses()
        out = {}
        for fam in (f for f in r.instances.families if f.butterflies):
            body, *wings = next(lv for lv in fam.levels if lv and lv[0].count)
            if not seg:
                if not body.splat and not body.merged:  # (a merged far level is body and wings in one mesh)
                    body.mesh.is_visible = False
                continue
            img, _ = r.draw(flags=pyrender.RenderFlags.SEG, seg_node_map={b.node: (255, 0, 0) for b in wings},
                            upload=False)
            out[world.species_names[world.swarm.species_id_np[int(fam.args.members.numpy()[0])]]] = img[:, :, 0] > 200
        if not seg:
            out = unencode(r.draw(color_only=True, upload=False)[0] / 255.0)
            place(world, [[0.0, 0.0, 500.0]] * len(AT))  # out of view: the background behind them
            out = (out, unencode(r.draw(color_only=True)[0] / 255.0))
        r.close()
        return out

    (light, background), masks = draw(settings, False), draw(settings if masks_from is None else masks_from, True)
    return light, masks, background


def test_far_butterflies_keep_their_species_colour(tmp_path, monkeypatch):
    """Each species' far butterfly (its wings one flat fan in one colour) shows the mean light its textured near
    wings show in the same place and pose, channel by channel within 12 %, seen from above and (lit through)
    from below with only the sun lighting them (the near wings' light summed over their pixels, edges and all,
    over their area); the splat draws it as GL does. The texels' mean value (the colour before) is darker:
    Ageha's yellow and black at a third of the light, Ruri-tateha's blue band lost to grey. The merged far level
    (one mesh for all) shows what the instanced one does, lit through from below too."""
    for camera_z in (72.0, 10.0):  # above, and below against the sky with the sun behind the wings
        world = World(four_scene(tmp_path, camera_z, dark=True))
        look = render.RenderSettings.from_scene(world.loaded.scene).look
        clear = {"look": dataclasses.replace(look, clouds=0.0)}  # (the sun's glow alone behind them)
        light, wings, bg = wings_seen(world, **clear)
        # a pixel's light is c wing + (1 - c) background, c its coverage: the sum of light - background over the
        # wings' pixels and their edges is their area times wing - background
        near = {k: (light - bg)[dilate(m)].sum(axis=0) / m.sum() + bg[m].mean(axis=0) for k, m in wings.items()}
        with monkeypatch.context() as m:
            far_everything(m)
            light, wings, _ = wings_seen(world, far="instanced", **clear)
            far = {k: light[erode(m)].mean(axis=0) for k, m in wings.items()}
            splat, _, _ = wings_seen(world, masks_from={"far": "instanced"} | clear, far="splat", **clear)
            merged, _, _ = wings_seen(world, masks_from={"far": "instanced"} | clear, far="merged", **clear)
        for name in SPECIES:
            np.testing.assert_allclose(far[name], near[name], rtol=0.12, err_msg=f"{name} {camera_z}")
            for how, img in (("splat", splat), ("merged", merged)):
                np.testing.assert_allclose(img[erode(wings[name])].mean(axis=0), far[name], rtol=0.05,
                                           err_msg=f"{name} {how} {camera_z}")
        assert near["ruri_tateha"][2] > 1.5 * near["ruri_tateha"][0]  # blue, not grey


def test_wings_lit_from_behind_let_light_through(tmp_path):
    """Seen from below with the sun above, a wing shows its underside's light plus the translucency's share t of
    the light on its top: what translucency adds there, over what the top shows seen from above (its light and
    t of the underside's), is t (sky + sun sin(elevation)) / (sky + sun sin(elevation) + t ground), channel by
    channel, whatever the pattern; with translucency off the underside is lit by the ground's bounce alone."""
    below = World(four_scene(tmp_path, camera_z=10.0, sun_elevation=60.0))
    look = render.RenderSettings.from_scene(below.loaded.scene).look
    t = look.wing_translucency
    assert t > 0.2
    on, wings, _ = wings_seen(below)
    off, _, _ = wings_seen(below, look=dataclasses.replace(look, wing_translucency=0.0))
    top, top_wings, _ = wings_seen(World(four_scene(tmp_path, camera_z=72.0, sun_elevation=60.0)))
    lit = look.sky_light_rgb + np.asarray(look.sun_color) * look.sun_intensity * math.sin(math.radians(60.0))
    expected = t * lit / (lit + t * look.ground_light_rgb)
    for name, mask in wings.items():
        inner, above = erode(mask), erode(top_wings[name])
        added = (on[inner] - off[inner]).mean(axis=0) / top[above].mean(axis=0)
        np.testing.assert_allclose(added, expected, rtol=0.12, err_msg=name)
        assert (on[inner].mean(axis=0) > 2.0 * off[inner].mean(axis=0)).all(), name


def test_bodies_are_not_lit_through(tmp_path):
    """Only wings are thin: seen from below with the sun above, a body (its own pixels, away from the wings)
    shows the same light with the wings' translucency on and off, while the wings beside it change."""
    world = World(four_scene(tmp_path, camera_z=10.0, sun_elevation=60.0))
    look = render.RenderSettings.from_scene(world.loaded.scene).look
    frames, masks = [], None
    for t in (look.wing_translucency, 0.0):
        r = render.SceneRenderer(world, render.RenderSettings.from_scene(
            world.loaded.scene, width=W, height=H, look=dataclasses.replace(look, wing_translucency=t)))
        flat(world)
        r.upload_poses()
        if masks is None:
            levels = [next(lv for lv in f.levels if lv and lv[0].count) for f in r.instances.families if f.butterflies]
            seg = {}
            for body, *wings in levels:
                seg |= {body.node: (255, 0, 0)} | {b.node: (0, 255, 0) for b in wings}
            img, _ = r.draw(flags=pyrender.RenderFlags.SEG, seg_node_map=seg, upload=False)
            masks = erode(erode(img[:, :, 0] > 200)), erode(img[:, :, 1] > 200)
        frames.append(r.draw(color_only=True, upload=False)[0].astype(int))
        r.close()
    body, wing = masks
    assert body.sum() > 50 and wing.sum() > 500, (body.sum(), wing.sum())
    on, off = frames
    assert np.abs(on[body] - off[body]).max() <= 2, np.abs(on[body] - off[body]).max()
    assert (on[wing] - off[wing]).mean() > 10
