"""The sun's shadow map against the camera it serves, computed here by a pinhole camera's formula: the view's
frustum corners, and the orthographic box along the sun that must hold everything the camera sees."""

import math

import numpy as np
from test_render import H, W, small_scene

from warpfly import render
from warpfly.render.scenery import frustum_corners
from warpfly.world import World


def look_pose(eye, target) -> np.ndarray:
    """Camera-to-world, looking along -z at ``target`` with +z up (as pyrender's cameras)."""
    eye, target = np.asarray(eye, float), np.asarray(target, float)
    back = eye - target
    back /= np.linalg.norm(back)
    right = np.cross([0.0, 0.0, 1.0], back)
    right /= np.linalg.norm(right)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = right, np.cross(back, right), back, eye
    return m


def test_the_frustum_corners_are_the_image_corners_at_both_distances():
    """Each corner, seen by the camera (x / (-z tan(fov/2) aspect), y / (-z tan(fov/2))), is an image corner:
    all four sign pairs at the near and at the far distance."""
    pose = look_pose([30.0, -200.0, 80.0], [0.0, 0.0, 20.0])
    fov, aspect = math.radians(50.0), 16 / 9
    c = frustum_corners(pose, fov, aspect, 5.0, 900.0)
    local = (np.linalg.inv(pose) @ np.column_stack([c, np.ones(8)]).T).T
    depth = -local[:, 2]
    t = math.tan(fov / 2)
    img = np.column_stack([local[:, 0] / (depth * t * aspect), local[:, 1] / (depth * t)])
    np.testing.assert_allclose(np.abs(img), 1.0, atol=1e-9)
    for d in (5.0, 900.0):
        at = np.isclose(depth, d)
        assert at.sum() == 4 and {tuple(np.sign(p)) for p in img[at]} == {(-1, -1), (-1, 1), (1, -1), (1, 1)}


def test_the_shadow_box_holds_what_the_camera_sees_on_whole_texels(tmp_path):
    """The map's orthographic box (the light's view and projection) holds every corner of the camera's view on the
    ground and at the top of the air (clip coordinates within [-1, 1]), and its centre sits on the texel grid
    (whole texels across the light's view, so that shadows do not crawl as the camera moves)."""
    world = World(small_scene(tmp_path))
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(world.loaded.scene, width=W, height=H))
    s = r.settings
    pose = look_pose([40.0, -150.0, 60.0], [0.0, 30.0, 10.0])
    fov, distance, top = math.radians(s.camera.fov_deg), 400.0, 200.0
    sh, _ = r.scenery.shadow(pose, fov, W / H, r.lens.znear, distance, 512, top, 0.6)
    r.close()
    c = frustum_corners(pose, fov, W / H, r.lens.znear, distance)
    pts = np.vstack([np.column_stack([c[:, :2], np.full(8, z)]) for z in (0.0, top)])
    clip = (sh.proj @ sh.view @ np.column_stack([pts, np.ones(len(pts))]).T).T
    assert np.abs(clip[:, :3] / clip[:, 3:]).max() <= 1.0 + 1e-9
    width = 2.0 / sh.proj[0, 0]
    texel = width / 512
    for k in (0, 1):
        centre = -sh.proj[k, 3] * width / 2.0
        assert abs(centre / texel - round(centre / texel)) < 1e-6, (k, centre / texel)


def test_a_moving_camera_keeps_the_shadow_texels_where_they_were_on_the_ground(tmp_path):
    """Points on the ground keep their place within their shadow-map texel (to 1e-4 of a texel) while the camera
    slides by fractions of a texel and more: the shadows' edges do not crawl from frame to frame. (They did: the
    light's frame was centred on the view, so the snapping to texels snapped nothing in the world.)"""
    world = World(small_scene(tmp_path))
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(world.loaded.scene, width=W, height=H))
    fov = math.radians(r.settings.camera.fov_deg)
    ground = np.array([[3.0, 20.0, 0.0, 1.0], [-40.0, 70.0, 0.0, 1.0], [55.0, 5.0, 0.0, 1.0]])
    seen = []
    for dx in (0.0, 0.07, 0.31, 1.7, 5.3):
        pose = look_pose([40.0 + dx, -150.0 + 0.5 * dx, 60.0], [dx, 30.0 + 0.5 * dx, 10.0])
        sh, _ = r.scenery.shadow(pose, fov, W / H, r.lens.znear, 400.0, 512, 200.0, 0.6)
        clip = (sh.proj @ sh.view @ ground.T).T
        seen.append((clip[:, :2] / clip[:, 3:] * 0.5 + 0.5) * 512 % 1.0)
    r.close()
    for s in seen[1:]:
        d = np.abs(s - seen[0])
        np.testing.assert_allclose(np.minimum(d, 1.0 - d), 0.0, atol=1e-4)


def test_the_shadow_map_s_size_changes_in_steps_as_the_camera_turns(tmp_path):
    """Its width is a whole power of 2^(1/4) [cm], so a camera that turns a little (0.1 degree a frame here)
    keeps its texel size from frame to frame, at most one step apart, instead of rescaling every texel."""
    world = World(small_scene(tmp_path))
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(world.loaded.scene, width=W, height=H))
    fov = math.radians(r.settings.camera.fov_deg)
    widths = []
    for k in range(8):
        a = math.radians(0.1 * k)
        pose = look_pose([40.0, -150.0, 60.0], [40.0 + 180.0 * math.sin(a), -150.0 + 180.0 * math.cos(a), 10.0])
        sh, _ = r.scenery.shadow(pose, fov, W / H, r.lens.znear, 400.0, 512, 200.0, 0.6)
        widths.append(2.0 / sh.proj[0, 0])
    r.close()
    steps = 4.0 * np.log2(widths)
    np.testing.assert_allclose(steps, np.round(steps), atol=1e-9)
    assert len(set(np.round(steps))) <= 2, widths
