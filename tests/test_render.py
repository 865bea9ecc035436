"""Offscreen rendering (pyrender + EGL): what the frames show, camera modes, video output, failure safety."""

import json
import math

import numpy as np
import pytest

from warpfly.errors import ConfigError, SimulationError
from warpfly.scene import load_scene
from warpfly.world import World

import pyrender  # noqa: E402  (EGL must be available: a missing GL library fails here, it is not skipped)

from warpfly import render  # noqa: E402

W, H = 160, 120


def small_scene(tmp_path, **over):
    """A tiny scene: 4 Ageha, 3 flowers, fixed camera looking along +y at the origin; no motion blur (each
    butterfly in one pose: masks and depths compare), shadows on (the default)."""
    text = f"""
name = "small"
[world]
size_cm = [400.0, 400.0, 200.0]
[flowers]
count = 0
explicit = [
  {{ kind = "daisy", position_cm = [-20.0, 40.0], height_cm = 30.0 }},
  {{ kind = "sunflower", position_cm = [0.0, 40.0], height_cm = 35.0 }},
  {{ kind = "tulip", position_cm = [20.0, 40.0], height_cm = 30.0 }},
]
[population]
mix = {{ ageha = 4 }}
[behaviour]
mode = "wander"
[camera]
mode = "fixed"
position_cm = [0.0, -60.0, 40.0]
look_at_cm = [0.0, 0.0, 40.0]
fov_deg = 60.0
[render]
width = {W}
height = {H}
fps = 30.0
seconds = 0.2
shutter_deg = 0.0
"""
    p = tmp_path / "small.toml"
    p.write_text(text)
    return load_scene(p, over or None)


def place(world, positions, yaw_deg=0.0):
    sw = world.swarm
    pos = np.asarray(positions, dtype=np.float32)
    sw.state.pos.assign(pos)
    sw.state.yaw.assign(np.full(len(pos), math.radians(yaw_deg), dtype=np.float32))


def pose(world, flap_deg=0.0, feather_deg=0.0, pitch_deg=0.0):
    """Every butterfly in one pose (its wings' flapping and feathering angles and its body pitch) until the next step."""
    s = world.swarm.state
    for a, deg in ((s.flap, flap_deg), (s.feather, feather_deg), (s.pitch, pitch_deg)):
        a.fill_(math.radians(deg))


def seg(renderer, nodes_colors):
    color, _ = renderer.draw(flags=pyrender.RenderFlags.SEG, seg_node_map=nodes_colors)
    return color


def butterfly_mask(renderer):
    img = seg(renderer, {n: (255, 0, 0) for n in renderer.butterfly_nodes()})
    return (img[:, :, 0] > 200) & (img[:, :, 1] < 50)


def renderer(world, **kw):
    """A SceneRenderer of the test size for the world's scene; ``kw``: RenderSettings fields to change."""
    return render.SceneRenderer(world, render.RenderSettings.from_scene(world.loaded.scene, width=W, height=H, **kw))


def neighbours(mask):
    """(4, H, W): each pixel's neighbour above, below, left and right (False outside the image)."""
    p = np.pad(mask, 1)
    return np.stack([p[:-2, 1:-1], p[2:, 1:-1], p[1:-1, :-2], p[1:-1, 2:]])


def dilate(mask, iterations=1):
    for _ in range(iterations):
        mask = mask | neighbours(mask).any(axis=0)
    return mask


def erode(mask):
    return mask & neighbours(mask).all(axis=0)


def label_count(mask):
    """Connected regions of a mask (4-connected): every pixel takes its region's smallest index."""
    labels = np.where(mask, np.arange(mask.size).reshape(mask.shape) + 1, 0)
    while True:
        p = np.pad(labels, 1)
        near = np.stack([labels, p[:-2, 1:-1], p[2:, 1:-1], p[1:-1, :-2], p[1:-1, 2:]])
        new = np.where(mask, np.where(near > 0, near, labels.size + 1).min(axis=0), 0)
        if np.array_equal(new, labels):
            return len(np.unique(labels[mask]))
        labels = new


def count_blobs(mask):
    """Separate butterflies in a mask (a body and its two wings can touch by a pixel only: close small gaps)."""
    return label_count(dilate(mask, iterations=2))


@pytest.mark.parametrize("far", ["instanced", "splat"])
def test_butterflies_and_flowers_are_visible(tmp_path, far):
    """The segmentation shows butterflies where they are and flower heads on their stems; the depth image puts
    them at their distance (also when the frame is read for the splat, from its float depth buffer)."""
    world = World(small_scene(tmp_path))
    place(world, [[-15, 0, 40], [15, 0, 40], [0, 0, 55], [0, 0, 25]])
    r = renderer(world, far=far)
    mask = butterfly_mask(r)
    assert count_blobs(mask) == 4
    flowers = seg(r, {n: (0, 255, 0) for n in r.flower_nodes})
    assert ((flowers[:, :, 1] > 200) & (flowers[:, :, 0] < 50)).sum() > 30
    color, depth = r.draw()
    assert color.shape == (H, W, 3)
    inner = erode(mask)  # away from silhouette edges (thin wings seen edge-on can still
    hit = depth[inner] > 0  # differ by a pixel between the segmentation and the shaded pass)
    assert hit.mean() > 0.95
    near = (depth[inner][hit] > 45) & (depth[inner][hit] < 75)  # the butterflies are ~60 cm away; a wing seen
    assert near.mean() > 0.98  # edge-on can put a pixel of the mask on what lies behind it (1 of 133 with the Ageha shapes)
    r.close()


def test_visible_count_agrees_with_the_camera_view(tmp_path):
    """Butterflies behind the camera or outside the field of view are not drawn; those inside are."""
    world = World(small_scene(tmp_path))
    place(world, [[-10, 0, 40], [10, 0, 40], [0, -120, 40], [300, 0, 40]])  # 2 in view, 1 behind, 1 far right
    r = renderer(world)
    assert count_blobs(butterfly_mask(r)) == 2
    assert r.drawn()["butterflies"]["culled"] == 2  # the frustum culling kernel skipped the other two
    r.close()


@pytest.mark.parametrize("far, use_interop", [("instanced", True), ("merged", True), ("merged", False)],
                         ids=["far-instanced", "far-merged", "far-merged-host-copy"])
def test_level_of_detail_by_distance(tmp_path, device, far, use_interop):
    """Near butterflies get the detailed mesh, distant ones the simpler levels, and all of them stay visible
    (the far level instanced, or merged into one mesh written by the kernel; on CUDA written through CUDA-GL
    interop or copied through the host); a fixed detail draws every butterfly at that level."""
    if device == "cpu" and not use_interop:
        pytest.skip("the CPU always copies through the host")
    world = World(small_scene(tmp_path), device=device)
    # camera at (0, -60, 40) looking along +y: 10 cm (left), 63 cm (right) and 230 cm away (in the middle), and one
    # behind the camera; seen from the side in one known pose (the species' beat and body pitch would put other
    # poses here: the near one's antennae reached the right half with pitch 0 and wings at their top)
    place(world, [[-5, -50, 40], [18, 0, 40], [2, 170, 40], [0, -100, 40]])
    pose(world, flap_deg=60.0)
    r = renderer(world, far=far, use_interop=use_interop)
    mask = butterfly_mask(r)
    assert r.drawn()["butterflies"] == {"high": 1, "low": 1, "far": 1, "culled": 1}
    left, middle, right = mask[:, :W // 2 - 10], mask[:, W // 2 - 10:W // 2 + 10], mask[:, W // 2 + 10:]
    assert count_blobs(mask) == 3  # three butterflies apart, none hidden behind another
    assert left.sum() > 500 and count_blobs(middle) == 1 and count_blobs(right) == 1  # near, far, middle
    r.close()
    world = World(small_scene(tmp_path, render={"detail": "low"}), device=device)
    place(world, [[-2, -50, 40], [12, 0, 40], [-60, 230, 40], [0, -100, 40]])
    r = renderer(world)
    r.draw()
    assert r.drawn()["butterflies"] == {"high": 0, "low": 3, "far": 0, "culled": 1}
    r.close()


def far_everything(monkeypatch):
    """Every butterfly and flower at the far level, however large on screen (to compare how it is drawn)."""
    monkeypatch.setitem(render.instances.BUTTERFLY_PX, "auto", (math.inf, math.inf))
    monkeypatch.setattr(render.instances, "FLOWER_PX", math.inf)


def frames(world, far, positions, **kw):
    """(with the butterflies at ``positions``, with all of them behind the camera), drawn with ``far``."""
    r = renderer(world, far=far, **kw)
    assert r.far == far
    out = []
    for pos in (positions, [[0.0, -200.0 - 5.0 * k, 40.0] for k in range(len(positions))]):
        place(world, pos, yaw_deg=30.0)
        out.append(r.draw(color_only=True)[0].astype(np.int32))
    assert r.drawn()["butterflies"]["far"] == 0  # (the second frame: all culled)
    r.close()
    return out


def shows(img, background):
    return np.abs(img - background).max(axis=2) > 25


@pytest.mark.parametrize("use_interop", [True, False], ids=["interop", "host-copy"])
def test_splatted_far_level_looks_like_gl(tmp_path, device, monkeypatch, use_interop):
    """The far level splatted by the Warp kernel covers the same pixels in nearly the same colours as GL drawing
    the same far meshes (back faces culled, pyrender's lighting), for butterflies and flowers; on CUDA through the
    pixel buffers mapped into CUDA or through the host."""
    if device == "cpu" and not use_interop:
        pytest.skip("the CPU always reads through the host")
    far_everything(monkeypatch)
    world = World(small_scene(tmp_path), device=device)
    world.swarm.state.flap.assign(np.radians([10, 30, -20, 0]).astype(np.float32))
    pos = [[-15, 0, 40], [15, 0, 40], [0, 0, 55], [0, 0, 25]]
    gl, gl_bg = frames(world, "instanced", pos)
    sp, sp_bg = frames(world, "splat", pos, use_interop=use_interop)
    a, b = shows(gl, gl_bg), shows(sp, sp_bg)
    assert count_blobs(a) == count_blobs(b) == 4
    assert (a & b).sum() / (a | b).sum() > 0.7  # the same pixels ...
    assert np.abs(gl - sp)[a & b].mean() < 20  # ... in nearly the same colours
    # without butterflies: the ground and the far flower level (stems and heads), the same but for a few pixels
    assert (np.abs(gl_bg - sp_bg).max(axis=2) > 40).mean() < 0.01


def test_splatted_far_level_is_hidden_behind_gl_geometry(tmp_path, monkeypatch):
    """A far butterfly behind a near obstacle is not drawn (depth test against GL's depth); one beside it is."""
    far_everything(monkeypatch)
    world = World(small_scene(tmp_path, flowers={"explicit": []}, behaviour={
        "obstacles": [{"shape": "sphere", "center_cm": [0.0, 0.0, 40.0], "radius_cm": 12.0}]}))
    hidden, bg = frames(world, "splat", [[0, 60, 40], [0, 61, 41], [0, 62, 39], [1, 60, 40]])
    assert not shows(hidden, bg).any()
    beside, bg = frames(world, "splat", [[45, 60, 40], [0, 61, 41], [0, 62, 39], [1, 60, 40]])
    assert count_blobs(shows(beside, bg)) == 1


def test_wings_move_between_frames(tmp_path):
    """The pose upload changes what is drawn: flapping wings cover different pixels a few frames later."""
    world = World(small_scene(tmp_path))
    place(world, [[0, 0, 40], [200, 200, 40], [200, 210, 40], [210, 200, 40]])
    r = renderer(world)
    masks = []
    for _ in range(4):
        place(world, [[0, 0, 40], [200, 200, 40], [200, 210, 40], [210, 200, 40]])  # hold the body still
        masks.append(butterfly_mask(r))
        world.step_frame()
    changed = [np.logical_xor(masks[0], m).sum() for m in masks[1:]]
    assert max(changed) > 0.2 * masks[0].sum() and masks[0].sum() > 20
    r.close()


def project(pose, fov_deg, point):
    """Pixel coordinates of a world point for a pyrender camera pose (camera looks along -z)."""
    p = np.linalg.inv(pose) @ np.append(point, 1.0)
    f = (H / 2) / math.tan(math.radians(fov_deg) / 2)
    return W / 2 + f * p[0] / -p[2], H / 2 - f * p[1] / -p[2], -p[2]


def test_camera_modes_point_where_they_should(tmp_path):
    """fixed looks at look_at; orbit circles look_at at its radius and height; follow keeps its butterfly centred."""
    loaded = small_scene(tmp_path)
    world = World(loaded)
    cam = loaded.scene.camera
    pose = render.camera_pose(cam, 0.0, world)
    np.testing.assert_allclose(pose[:3, 3], cam.position_cm)
    u, v, d = project(pose, cam.fov_deg, cam.look_at_cm)
    assert abs(u - W / 2) < 1e-6 and abs(v - H / 2) < 1e-6 and d > 0

    orbit = cam.model_copy(update={"mode": "orbit", "orbit_radius_cm": 100.0, "orbit_height_cm": 80.0, "orbit_period_s": 8.0})
    for t in (0.0, 2.0, 5.0):
        pose = render.camera_pose(orbit, t, world)
        eye = pose[:3, 3]
        assert math.hypot(eye[0] - orbit.look_at_cm[0], eye[1] - orbit.look_at_cm[1]) == pytest.approx(100.0)
        assert eye[2] == pytest.approx(80.0)
        u, v, _ = project(pose, orbit.fov_deg, orbit.look_at_cm)
        assert abs(u - W / 2) < 1e-6 and abs(v - H / 2) < 1e-6
    a0, a1 = render.camera_pose(orbit, 0.0, world)[:2, 3], render.camera_pose(orbit, 2.0, world)[:2, 3]
    assert np.degrees(np.arccos(np.dot(a0, a1) / np.linalg.norm(a0) / np.linalg.norm(a1))) == pytest.approx(90.0, abs=1e-6)

    follow = cam.model_copy(update={"mode": "follow", "follow_index": 2, "follow_distance_cm": 30.0})
    place(world, [[-50, 0, 40], [50, 0, 40], [120, 80, 60], [0, 0, 40]])
    r = renderer(world, camera=follow)
    mask = butterfly_mask(r)
    ys, xs = np.nonzero(mask)
    assert mask.sum() > 50 and abs(xs.mean() - W / 2) < W * 0.1 and abs(ys.mean() - H / 2) < H * 0.15
    r.close()


def test_mp4_decodes_with_frame_count_size_codec_and_pixel_format(tmp_path):
    """A rendered MP4 decodes back with the requested frames, size, H.264 and yuv420p; the sidecar describes it."""
    from warpfly.video import probe

    out = tmp_path / "clip.mp4"
    meta = render.render_job(small_scene(tmp_path), out, frames=7, quiet=True)
    info = probe(out)
    assert info["frames"] == 7 and info["size"] == (W, H)
    assert info["codec"].startswith("h264") and info["pix_fmt"].startswith("yuv420p")
    side = json.loads((tmp_path / "clip.json").read_text())
    assert side["frames"] == 7 and side["gl_renderer"] and side["versions"]["warp-lang"] == meta["versions"]["warp-lang"]
    assert side["seed"] == 0 and side["device"] == "cpu"
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []


def test_encoder_settings_change_the_file(tmp_path):
    """[render] crf and preset reach the encoder: a much lower quality gives a smaller file of the same frames."""
    from warpfly.video import probe

    sizes = []
    for crf in (18, 45):
        out = tmp_path / f"crf{crf}.mp4"
        render.render_job(small_scene(tmp_path, render={"crf": crf, "preset": "ultrafast"}), out, frames=5, quiet=True)
        assert probe(out)["frames"] == 5
        sizes.append(out.stat().st_size)
    assert sizes[1] < sizes[0]


def test_antialiasing_samples(tmp_path):
    """[render] samples: without multisampling the same butterflies are drawn with hard (two-valued) edges."""
    images = {}
    for samples in (0, 4):
        world = World(small_scene(tmp_path, render={"samples": samples}))
        place(world, [[-15, 0, 40], [15, 0, 40], [0, 0, 55], [0, 0, 25]])
        r = renderer(world)
        assert count_blobs(butterfly_mask(r)) == 4
        images[samples], _ = r.draw(color_only=True)
        r.close()
    assert not np.array_equal(images[0], images[4])
    # multisampling blends edge pixels: more distinct colours in the anti-aliased frame
    distinct = {k: len(np.unique(v.reshape(-1, 3), axis=0)) for k, v in images.items()}
    assert distinct[4] > distinct[0]


def test_png_sequence(tmp_path):
    """A folder as output gives one PNG per frame and a render.json."""
    out = tmp_path / "frames"
    render.render_job(small_scene(tmp_path), out, frames=3, quiet=True)
    assert sorted(p.name for p in out.iterdir()) == ["frame_000000.png", "frame_000001.png", "frame_000002.png", "render.json"]


def test_failed_render_leaves_no_output(tmp_path):
    """A bad output folder fails before any work; a blow-up mid-render leaves neither the file nor a temp file."""
    with pytest.raises(ConfigError, match="does not exist"):
        render.render_job(small_scene(tmp_path), tmp_path / "missing" / "x.mp4", frames=2, quiet=True)
    with pytest.raises(ConfigError, match="extension|folder"):
        render.render_job(small_scene(tmp_path), tmp_path / "x.avi", frames=2, quiet=True)

    loaded = small_scene(tmp_path)
    out = tmp_path / "boom.mp4"
    original = World.launch_frame  # (the render job steps in halves: launch, draw the frame before, finish)

    def exploding(self):
        self.swarm.state.vel.assign(np.full((self.n, 3), 1e6, dtype=np.float32))
        original(self)

    World.launch_frame = exploding
    try:
        with pytest.raises(SimulationError):
            render.render_job(loaded, out, frames=5, quiet=True)
    finally:
        World.launch_frame = original
    assert sorted(p.name for p in tmp_path.iterdir()) == ["small.toml"]


def test_render_command_line_overrides(tmp_path):
    """`warpfly render SCENE` options override the scene: size, frames, camera, population size, seed."""
    import subprocess
    import sys

    small_scene(tmp_path)  # writes small.toml
    out = tmp_path / "o.mp4"
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", str(tmp_path / "small.toml"), "--out", str(out),
                        "--frames", "2", "--width", "64", "--height", "48", "--camera", "fixed",
                        "--camera-position", "0", "-50", "40", "--look-at", "0", "0", "40", "--butterflies", "3",
                        "--seed", "9", "-q"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    meta = json.loads((tmp_path / "o.json").read_text())
    assert (meta["width"], meta["height"], meta["frames"], meta["butterflies"], meta["seed"]) == (64, 48, 2, 3, 9)
    cam = meta["scene"]["camera"]
    assert cam["mode"] == "fixed" and cam["position_cm"] == [0.0, -50.0, 40.0] and cam["look_at_cm"] == [0.0, 0.0, 40.0]
    assert r.stdout == ""  # quiet


@pytest.mark.parametrize("far", ["instanced", "splat"])
def test_full_near_levels_pass_butterflies_on_and_bound_the_buffers(tmp_path, device, far, monkeypatch):
    """A crowd close to the camera: with the high and low levels capped at 3 and 4 instances a species, the rest
    are drawn one level lower (none is lost: every one the uncapped renderer draws is drawn), the capped levels'
    buffers hold only their capacity (the host's share does not grow with the population), and nothing is
    written past them."""
    if far == "splat" and device == "cpu":
        pytest.skip("the splat is a CUDA path")
    rng = np.random.default_rng(4)
    pos = np.column_stack([rng.uniform(-8, 8, 24), rng.uniform(-52, -40, 24), rng.uniform(36, 44, 24)])
    pos[12:, 1] += 60.0  # half of them farther away (the low level)
    drawn = {}
    for caps in (None, (3, 4)):
        if caps:
            monkeypatch.setattr(render.instances.Instances, "near_capacity", caps)
        world = World(small_scene(tmp_path, population={"mix": {"ageha": 24}}), device=device)
        place(world, pos)
        r = renderer(world, far=far)
        r.draw()
        drawn[caps] = r.drawn()["butterflies"]
        if caps:
            sizes = {b.capacity for f in r.instances.families if f.butterflies for lv in f.levels[:2] if lv for b in lv}
            assert sizes == {3, 4}
        r.close()
    free, capped = drawn[None], drawn[(3, 4)]
    assert free["high"] > 3 and free["high"] + free["low"] > 7  # the caps are reached
    assert capped["high"] == 3 and capped["low"] == 4
    assert capped["far"] == free["far"] + (free["high"] + free["low"] - 7)
    assert capped["culled"] == free["culled"]


@pytest.mark.parametrize("far", ["instanced", "splat"])
def test_frames_drawn_behind_the_next_simulation_are_the_frames_drawn_after_it(tmp_path, device, far):
    """The render job draws each frame while the next one is simulated (RenderTimes.overlapped): its frames are
    the frames of stepping first and drawing after, bit for bit, with the far level splatted too and motion
    blur on (planted: the splat reading the live state instead of the copy taken at the pose upload; the
    shaders' frame and time read at the draw)."""
    loaded = small_scene(tmp_path, population={"mix": {"ageha": 30}}, render={"shutter_deg": 180.0})
    rng = np.random.default_rng(5)
    pos = np.column_stack([rng.uniform(-30, 30, 30), rng.uniform(-45, 300, 30), rng.uniform(30, 50, 30)])
    frames = {}
    for how in ("sequential", "overlapped"):
        world = World(loaded, device=device, fps=30.0)
        place(world, pos, yaw_deg=90.0)
        r = renderer(world, far=far)
        times, out = render.RenderTimes(), []
        sink = type("Collect", (), {"write": lambda self, image: out.append(image.copy())})()
        for k in range(4):
            if how == "sequential":
                times.frame(world, r, sink, step=k > 0)
            else:
                times.overlapped(world, r, sink, step_next=k < 3)
        r.close()
        frames[how] = out
        drawn = r.drawn()["butterflies"]
    assert drawn["far"] > 0 and drawn["high"] + drawn["low"] > 0  # both kinds of level are in the frames
    for a, b in zip(frames["sequential"], frames["overlapped"]):
        np.testing.assert_array_equal(a, b)
    assert not np.array_equal(frames["sequential"][0], frames["sequential"][3])  # the swarm moved
