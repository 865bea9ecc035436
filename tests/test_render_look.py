"""The look of a frame (issue 17): shadows, motion blur, the cameras' motion, instancing, the contact sheet and
the poster frame."""

import json
import math

import numpy as np
import pytest
from test_render import H, W, butterfly_mask, dilate, place, renderer, small_scene

import pyrender
from warpfly import render
from warpfly.errors import ConfigError
from warpfly.render import camera as cam_mod
from warpfly.world import World


def trunk_scene(tmp_path, **render_over):
    """A tree trunk (no canopy) on open ground seen from above-behind, the sun from +x 40 degrees up: its shadow
    falls along -x."""
    over = {"behaviour": {"obstacles": [{"shape": "cylinder", "center_cm": [0.0, 40.0, 0.0], "radius_cm": 5.0,
                                         "height_cm": 60.0}]},
            "flowers": {"explicit": []},
            "world": {"sun_elevation_deg": 40.0, "sun_azimuth_deg": 0.0, "grass_tufts_per_m2": 0.0,
                      "tree_canopies": False},
            "camera": {"mode": "fixed", "position_cm": [-10.0, -40.0, 90.0], "look_at_cm": [-20.0, 40.0, 0.0],
                       "fov_deg": 40.0},
            "render": render_over}
    return small_scene(tmp_path, **over)


def test_shadows_darken_the_ground_under_an_object(tmp_path):
    """With shadows on, the ground in the trunk's shadow (along -x from it) and under a hovering butterfly is
    darker than with shadows off, while open ground on the sunny side is lit the same. (Every butterfly is at a
    near level: the far level has no instance, and that does not break the shadow pass.)"""
    frames = {}
    for on in (False, True):
        world = World(trunk_scene(tmp_path, shadows=on))
        place(world, [[-30, 10, 8], [0, -200, 40], [0, -210, 40], [0, -220, 40]])  # one over the ground, 3 behind
        world.swarm.state.flap.zero_()  # (its wings spread flat)
        world.swarm.state.feather.zero_()
        r = renderer(world)
        frames[on] = r.draw(color_only=True)[0].astype(float).mean(axis=2)
        pose, lens = r._pose, r.lens
        assert r.drawn()["butterflies"]["far"] == 0
        r.close()
    view_proj = lens.get_projection_matrix(W, H) @ np.linalg.inv(pose)

    def pixels(points):
        q = (view_proj @ np.column_stack([points, np.ones(len(points))]).T).T
        xy = q[:, :2] / q[:, 3:4]
        return np.round((xy[:, 0] + 1) * W / 2 - 0.5).astype(int), np.round((1 - xy[:, 1]) * H / 2 - 0.5).astype(int)

    along = 1.0 / math.tan(math.radians(40.0))  # shadow length per cm of height
    shade = np.array([[-5.0 - along * h, 40.0, 0.0] for h in (15.0, 25.0, 35.0, 45.0)])
    lit = np.array([[25.0, 40.0 + dy, 0.0] for dy in (-5.0, 0.0, 5.0)])
    for pts, darker in ((shade, True), (lit, False)):
        x, y = pixels(pts)
        off, on = frames[False][y, x], frames[True][y, x]
        if darker:
            assert (on < 0.8 * off).all(), (pts, off, on)
        else:
            assert np.allclose(on, off, atol=3), (pts, off, on)
    x, y = pixels(np.array([[-30.0 - 8.0 * along, 10.0, 0.0]]))  # the butterfly's shadow: around that point
    window = (slice(y[0] - 4, y[0] + 5), slice(x[0] - 4, x[0] + 5))
    assert (frames[True][window] < 0.85 * frames[False][window]).sum() >= 3


def test_shadows_with_every_level_empty(tmp_path):
    """No butterfly in view: every butterfly level has no instance, and the shadow pass still draws (it crashed in
    pyrender's scene bounds before)."""
    world = World(small_scene(tmp_path))
    place(world, [[0, -200, 40], [0, -210, 40], [0, -220, 40], [0, -230, 40]])  # all behind the camera
    r = renderer(world)
    color, _ = r.draw(color_only=True)
    assert r.drawn()["butterflies"]["culled"] == 4 and color.std() > 1
    r.close()


def image_shift(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """(dx, dy) [px] by which image b is image a moved, by phase correlation (peak refined by a parabola)."""
    win = np.outer(np.hanning(a.shape[0]), np.hanning(a.shape[1]))
    fa, fb = np.fft.fft2((a - a.mean()) * win), np.fft.fft2((b - b.mean()) * win)
    cross = fb * np.conj(fa)
    corr = np.real(np.fft.ifft2(cross / (np.abs(cross) + 1e-9)))
    iy, ix = np.unravel_index(np.argmax(corr), corr.shape)
    out = []
    for i, n, axis in ((ix, corr.shape[1], 1), (iy, corr.shape[0], 0)):
        c = np.take(corr, [(i - 1) % n, i, (i + 1) % n], axis=axis)
        c = c[:, 0] if axis == 0 else c[0]
        c = c.reshape(-1)[:3] if c.ndim else c
        line = corr[iy, [(ix - 1) % n, ix, (ix + 1) % n]] if axis == 1 else corr[[(iy - 1) % n, iy, (iy + 1) % n], ix]
        den = line[0] - 2 * line[1] + line[2]
        sub = 0.5 * (line[0] - line[2]) / den if abs(den) > 1e-12 else 0.0
        out.append(((i + sub + n / 2) % n) - n / 2)
    return np.array(out)


def test_image_shift_measures_a_known_shift():
    rng = np.random.default_rng(0)
    a = rng.random((60, 80))
    a = a + np.roll(a, 1, 0) + np.roll(a, 1, 1)
    np.testing.assert_allclose(image_shift(a, np.roll(a, (2, -3), axis=(0, 1))), [-3, 2], atol=0.3)


def scripted_flight(world, t: float):
    """Butterfly 0 on a circle (radius 120 cm, 150 cm/s, 60 cm up) with a flier's wobble: its heading and its
    velocity's direction swinging +-25 degrees at 9 Hz and its body bobbing +-3 cm at 12 Hz."""
    w = 150.0 / 120.0
    a = w * t
    swing = math.radians(25) * math.sin(2 * math.pi * 9 * t)
    pos = np.array([120 * math.cos(a), 120 * math.sin(a), 60 + 3 * math.sin(2 * math.pi * 12 * t)])
    vel = np.array([-150 * math.sin(a + swing), 150 * math.cos(a + swing),
                    3 * 2 * math.pi * 12 * math.cos(2 * math.pi * 12 * t)])
    yaw = a + math.pi / 2 + swing
    s = world.swarm.state
    p, v, y = s.pos.numpy(), s.vel.numpy(), s.yaw.numpy()  # (views of the CPU arrays)
    p[0], v[0], y[0] = pos, vel, yaw
    p[1:] = [[400, 400, 50]] * 3  # the others out of the way


def follow_shifts(tmp_path, **camera):
    """Frame-to-frame image shifts of the follow camera on the scripted flight (30 fps, 1.2 s)."""
    over = {"camera": {"mode": "follow", "follow_index": 0, **camera}, "behaviour": {"mode": "wander"},
            "world": {"size_cm": [600.0, 600.0, 200.0], "grass_tufts_per_m2": 20.0},
            "flowers": {"explicit": [], "count": 60, "area_cm": [500.0, 500.0]}}
    world = World(small_scene(tmp_path, **over))
    r = renderer(world)
    frames = []
    for k in range(36):
        if k:
            world.step_frame()
        scripted_flight(world, world.time)
        frames.append(r.draw(color_only=True)[0].astype(float).mean(axis=2))
    r.close()
    return np.array([image_shift(a, b) for a, b in zip(frames, frames[1:])])


def test_follow_camera_moves_smoothly(tmp_path):
    """On a flight that wobbles, the follow camera's view pans steadily: after the springs' first few frames the
    frame-to-frame image shift (by phase correlation) stays small and always in the same direction; a camera
    that follows the butterfly rigidly (springs of 1 ms) jumps and reverses."""
    smooth = follow_shifts(tmp_path)[6:]
    assert np.abs(smooth).max() < 8.0, smooth
    signs = np.sign(smooth[:, 0][np.abs(smooth[:, 0]) > 0.5])
    assert len(signs) > 20 and (signs == signs[0]).all(), smooth[:, 0]
    rigid = follow_shifts(tmp_path, follow_lag_s=0.001, look_lag_s=0.001)[6:]
    assert np.abs(rigid).max() > 10.0 or len(set(np.sign(rigid[:, 0][np.abs(rigid[:, 0]) > 0.5]))) > 1


def test_follow_camera_state_is_checkpointable(tmp_path):
    """The follow camera's state after frame K, saved and loaded into a new camera, gives the same next pose as
    going on; replaying the butterfly's recorded track gives the same state."""
    loaded = small_scene(tmp_path, camera={"mode": "follow", "follow_index": 0})
    cam = loaded.scene.camera
    track = []
    for k in range(12):
        t = k / 30
        a = 1.25 * t
        track.append((t, np.array([120 * math.cos(a), 120 * math.sin(a), 60.0]),
                      np.array([-150 * math.sin(a), 150 * math.cos(a), 0.0]), a + math.pi / 2))
    one = cam_mod.FollowCamera(cam)
    poses = one.replay(*zip(*track[:8]))
    saved = json.loads(json.dumps({k: (v.tolist() if hasattr(v, "tolist") else v) for k, v in one.state_dict().items()}))
    two = cam_mod.FollowCamera(cam)
    two.load_state_dict(saved)
    np.testing.assert_allclose(two.replay(*zip(*track[8:])), one.replay(*zip(*track[8:])), atol=1e-9)
    three = cam_mod.FollowCamera(cam)
    three.replay(*zip(*track))
    np.testing.assert_allclose(three.state_dict()["eye"], one.state_dict()["eye"], atol=1e-9)
    assert poses.shape == (8, 4, 4)


def test_follow_camera_keeps_its_butterfly_framed(tmp_path):
    """A butterfly that darts sideways faster than the look-at spring follows stays within the framing box."""
    loaded = small_scene(tmp_path, camera={"mode": "follow", "follow_index": 0, "frame_box": 0.3})
    cam = loaded.scene.camera
    fc = cam_mod.FollowCamera(cam)
    limit = math.atan(0.3 * math.tan(math.radians(cam.fov_deg) / 2))
    for k in range(20):
        p = np.array([0.0, 0.0 + 12.0 * k, 60.0])  # 360 cm/s sideways
        pose = fc.step(k / 30, p, np.array([150.0, 0.0, 0.0]), 0.0)
        d = np.linalg.inv(pose) @ np.append(p, 1.0)
        assert math.atan2(math.hypot(d[0], d[1]), -d[2]) <= limit + 1e-6
        assert abs(pose[2, 0]) < 1e-9  # the camera's x axis stays horizontal: a level horizon


def test_flyby_follows_its_spline(tmp_path):
    """The flyby passes through its points, at constant speed between the eased ends, looking along the path."""
    path = [[-100.0, -100.0, 50.0], [0.0, -50.0, 60.0], [100.0, -100.0, 50.0]]
    loaded = small_scene(tmp_path, camera={"mode": "flyby", "path_cm": path, "path_seconds": 4.0, "look_ahead_cm": 50.0})
    fly = cam_mod.Flyby(loaded.scene.camera, loaded.scene, 10.0)
    eyes = np.array([fly.pose(t)[:3, 3] for t in np.linspace(0, 4, 401)])
    np.testing.assert_allclose(eyes[0], path[0], atol=1e-6)
    np.testing.assert_allclose(eyes[-1], path[-1], atol=1e-6)
    assert min(np.linalg.norm(eyes - path[1], axis=1)) < 1.0
    steps = np.linalg.norm(np.diff(eyes, axis=0), axis=1)
    middle = steps[60:340]
    assert middle.max() / middle.min() < 1.01 and steps[0] < 0.1 * middle.mean()
    ahead = fly.pose(2.0)
    forward = -ahead[:3, 2]
    tangent = fly.at(fly.travelled(2.0) + 1.0) - fly.at(fly.travelled(2.0))
    assert forward[:2] @ tangent[:2] > 0.9 * np.linalg.norm(forward[:2]) * np.linalg.norm(tangent[:2])


def pin(world, pos):
    """Butterflies held at ``pos`` without velocity (their wings go on beating)."""
    place(world, pos)
    world.swarm.state.vel.zero_()


def swept_and_single(world, at, shutter: float, n: int = 24):
    """The wings' masks over the next ``shutter`` [s] (at n instants, the simulation stepped between them and the
    body held at ``at``): their union, and the last one."""
    per = round(12000 * shutter / n)  # substeps between the instants
    r = renderer(world)
    swept = np.zeros((H, W), bool)
    for _ in range(n):
        world.swarm.advance(per)
        pin(world, at)
        swept |= butterfly_mask(r)
    single = butterfly_mask(r)
    r.close()
    return swept, single


def test_motion_blur_covers_the_swept_area(tmp_path):
    """At 30 fps with a 180 degree shutter the blurred wings cover the area the wings really swept during the
    exposure (their masks at 24 instants of it, the simulation stepped in between, the body held still): the
    frame differs from the background over it (closed by a pixel: the blur dithers its poses over neighbouring
    pixels); the pose at the end of the exposure alone covers much less."""
    loaded = small_scene(tmp_path, population={"mix": {"ageha": 1}}, flowers={"explicit": []},
                         world={"grass_tufts_per_m2": 0.0}, render={"shadows": False},
                         camera={"position_cm": [0.0, -22.0, 55.0], "look_at_cm": [0.0, 0.0, 40.0], "fov_deg": 30.0})
    at = [[0.0, 0.0, 40.0]]
    world = World(loaded)
    shutter = 0.5 / 30
    for _ in range(10):  # an exposure in which the wings sweep a good part of their stroke
        world.step_frame()
        pin(world, at)
        swept, single = swept_and_single(world, at, shutter)
        if swept.sum() > 1.6 * single.sum():
            break
    assert swept.sum() > 1.6 * single.sum(), (swept.sum(), single.sum())
    seen = {}
    for blur in (shutter, 0.0):
        r = renderer(world, shutter_s=blur, blur_poses=8)
        img = r.draw(color_only=True)[0].astype(int)
        assert r.drawn()["butterflies"]["high"] == 1
        place(world, [[0.0, -300.0, 40.0]])
        bg = r.draw(color_only=True)[0].astype(int)
        pin(world, at)
        r.close()
        seen[blur] = dilate(np.abs(img - bg).max(axis=2) > 4)
    cover = {k: (v & swept).sum() / swept.sum() for k, v in seen.items()}
    assert cover[shutter] > 0.9, cover
    assert cover[0.0] < 0.7, cover


def draw_calls(world_n_butterflies, tmp_path, monkeypatch):
    calls = []
    original = pyrender.Renderer._bind_and_draw_primitive

    def counting(self, primitive, pose, program, flags):
        calls.append(flags)
        return original(self, primitive, pose, program, flags)

    world = World(small_scene(tmp_path, population={"mix": {"ageha": world_n_butterflies // 2,
                                                              "monshiro": world_n_butterflies // 2}},
                              render={"shutter_deg": 180.0}))
    rng = np.random.default_rng(1)
    place(world, np.column_stack([rng.uniform(-30, 30, world.n), rng.uniform(0, 200, world.n),
                                  rng.uniform(20, 60, world.n)]))
    r = renderer(world)
    r.draw(color_only=True)
    monkeypatch.setattr(pyrender.Renderer, "_bind_and_draw_primitive", counting)
    r.draw(color_only=True)
    monkeypatch.setattr(pyrender.Renderer, "_bind_and_draw_primitive", original)
    drawn = r.drawn()["butterflies"]
    r.close()
    return len(calls), drawn


def test_butterflies_stay_instanced(tmp_path, monkeypatch):
    """The new meshes keep the instancing: ten times the butterflies (near and far, with motion blur and shadows)
    take no more draw calls, and there are fewer draw calls than butterflies."""
    few, drawn_few = draw_calls(8, tmp_path, monkeypatch)
    many, drawn_many = draw_calls(80, tmp_path, monkeypatch)
    assert drawn_many["high"] + drawn_many["low"] > 5 * (drawn_few["high"] + drawn_few["low"]) > 0
    assert many <= few
    assert many < 80


def test_poster_and_preview(tmp_path):
    """An MP4 gets its poster frame PNG beside the sidecar (the frame with the most butterflies near); the preview
    writes a contact sheet of evenly spaced frames, first and last among them."""
    from PIL import Image

    loaded = small_scene(tmp_path)
    out = tmp_path / "clip.mp4"
    meta = render.render_job(loaded, out, frames=4, quiet=True)
    poster = Image.open(tmp_path / "clip.png")
    assert poster.size == (W, H) and meta["poster"] == str(tmp_path / "clip.png") and 0 <= meta["poster_frame"] < 4
    sheet = tmp_path / "clip-preview.png"
    res = render.render_preview(loaded, sheet, frames=9, tiles=6)
    assert res["frames"] == [0, 2, 3, 5, 6, 8] or (res["frames"][0], res["frames"][-1], len(res["frames"])) == (0, 8, 6)
    img = Image.open(sheet)
    assert img.size == (3 * 54, 2 * 40)  # 3 columns x 2 rows of tiles a third of 160 x 120 (even sizes)
    assert np.asarray(img).std() > 5
    assert sorted(p.name for p in tmp_path.iterdir() if p.name.startswith(".")) == []


def test_a_window_s_poster_is_its_best_frame_by_the_clip_s_number(tmp_path):
    """A window of the clip (frames 3-8) whose camera flies in on the swarm: the best frame (most butterflies at
    the near levels) comes late, the sidecar names it by the clip's frame number, and the poster PNG is that
    frame's pixels as the same window written as a PNG sequence has them."""
    from PIL import Image

    loaded = small_scene(tmp_path, population={"mix": {"ageha": 4}, "area_cm": [20.0, 20.0],
                                               "height_cm": [35.0, 45.0]},
                         camera={"mode": "flyby", "path_cm": [[0.0, -300.0, 40.0], [0.0, -20.0, 40.0]],
                                 "path_seconds": 0.3, "look_ahead_cm": 100.0})
    meta = render.render_job(loaded, tmp_path / "clip.mp4", frames=6, start_frame=3, quiet=True)
    render.render_job(loaded, tmp_path / "seq", frames=6, start_frame=3, quiet=True)
    k = meta["poster_frame"]
    assert 3 < k < 9 and meta["poster_score"] > 0, (k, meta["poster_score"])
    frames = sorted((tmp_path / "seq").glob("frame_*.png"))
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "clip.png")), np.asarray(Image.open(frames[k - 3])))


def test_a_small_frame_s_preview_tiles_are_the_smallest_frame(tmp_path):
    """A third of a 32 x 24 frame is below the 16 x 16 px a frame may be: the tiles are 16 x 16 (even, as every
    frame), so 4 tiles make a 2 x 2 sheet of 32 x 32 px."""
    from PIL import Image

    loaded = small_scene(tmp_path, render={"width": 32, "height": 24})
    render.render_preview(loaded, tmp_path / "p.png", frames=4, tiles=4)
    assert Image.open(tmp_path / "p.png").size == (32, 32)


def test_render_preview_command(tmp_path):
    """`warpfly render SCENE --preview` writes OUT-preview.png and no video."""
    import subprocess
    import sys

    small_scene(tmp_path)
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", str(tmp_path / "small.toml"), "--out",
                        str(tmp_path / "v.mp4"), "--frames", "6", "--preview", "-q"], capture_output=True, text=True,
                       timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert (tmp_path / "v-preview.png").is_file() and not (tmp_path / "v.mp4").exists()


@pytest.mark.parametrize("table, field, value, message", [
    ("render", "shutter_deg", 400.0, "shutter_deg"),
    ("render", "blur_poses", 3, "blur_poses"),
    ("render", "shadow_map_px", 1000, "shadow_map_px"),
    ("world", "sun_elevation_deg", -5.0, "sun_elevation_deg"),
    ("world", "haze_distance_cm", 0.0, "haze_distance_cm"),
    ("camera", "path_cm", [[0.0, 0.0, 50.0]], "path_cm"),
    ("camera", "follow_lag_s", 0.0, "follow_lag_s"),
])
def test_look_fields_are_validated(tmp_path, table, field, value, message):
    with pytest.raises(ConfigError, match=message):
        small_scene(tmp_path, **{table: {field: value}})


@pytest.mark.parametrize("use_interop", [True, False], ids=["interop", "host-copy"])
def test_look_on_every_device(tmp_path, device, use_interop):
    """Shadows and motion blur through every pose-upload path (on CUDA: CUDA-GL interop or the host copy) with the
    far level splatted: the near butterflies' sub-frame poses are uploaded (the blurred frame differs from the
    unblurred one around the butterflies and their shadows, not elsewhere) and the frame shows them."""
    if device == "cpu" and not use_interop:
        pytest.skip("the CPU always copies through the host")
    pos = [[-12, 0, 40], [12, 0, 40], [0, 150, 55], [0, 0, 25]]  # three near, one far
    images = {}
    for shutter in (0.0, 1 / 60):
        world = World(small_scene(tmp_path), device=device)
        for _ in range(2):
            world.step_frame()
        place(world, pos)
        r = renderer(world, far="splat", use_interop=use_interop, shutter_s=shutter)
        images[shutter] = r.draw(color_only=True)[0].astype(int)
        mask = butterfly_mask(r)
        drawn = r.drawn()["butterflies"]
        assert drawn["high"] + drawn["low"] == 3 and drawn["far"] == 1, drawn
        assert r.paths()["pose_upload"] == ("cuda-gl-interop" if device != "cpu" and use_interop else "host-copy")
        if shutter == 0.0:  # where the unblurred butterflies and their shadows are: the frame without them differs
            place(world, [[0.0, -200.0 - 5.0 * k, 40.0] for k in range(len(pos))])
            empty = r.draw(color_only=True)[0].astype(int)
            assert r.drawn()["butterflies"]["culled"] == len(pos)
            shown = (np.abs(images[0.0] - empty).max(axis=2) > 20) | mask
        r.close()
    changed = np.abs(images[0.0] - images[1 / 60]).max(axis=2) > 20
    near = dilate(shown | mask, 8)  # (the blurred butterflies' mask too: a sub-frame pose reaches further)
    assert changed.sum() > 20 and (changed & near).sum() > 0.95 * changed.sum(), (changed.sum(), (changed & near).sum())


def test_docs_beat_table_is_current():
    """docs/rendering.md's table of the wing beat at 24, 30 and 60 fps is benchmarks/beat_table.py's output."""
    import importlib.util
    from pathlib import Path

    root = Path(__file__).resolve().parents[1]
    spec = importlib.util.spec_from_file_location("beat_table", root / "benchmarks" / "beat_table.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    assert mod.table() in (root / "docs" / "rendering.md").read_text()


def test_blur_dither_follows_the_clip_frame(tmp_path):
    """The blur's per-pixel choice of poses (mesh.frag's ordered dither) changes with the clip's frame, not with the
    frames a renderer has drawn: a window of the clip rendered on its own (render --start-frame, --chunks) draws
    the frames of one render of the whole clip. A renderer made at frame 3 draws frame 3's dither, then frame 4's."""
    world = World(small_scene(tmp_path), device="cpu")
    world.advance_to(3)
    r = renderer(world, shutter_s=1 / 60)
    seen = []
    for _ in range(2):
        r.draw(color_only=True)
        seen.append(r.gl.shaders.uniforms["u_frame"])
        world.step_frame()
    r.close()
    assert seen == [3, 4]
