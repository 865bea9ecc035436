"""`warpfly render --engine cycles` with a real Blender (bpy): a tiny scene (six butterflies a hand's width from a fixed
camera) exported, imported and rendered by Cycles at 64 x 36 and 1 sample. Its butterflies land in the pixels
pyrender rasterises them into for the same camera and frame (the camera's lens, pose and the frame's time
code carried through USD and Blender's importer), and its wings let light through (lit from behind only, they
are not dark). The CLI writes a real MP4 with its sidecar and poster; without bpy it says how to install it
before any work. Skipped only when bpy is not installed (installed, warpfly must import it)."""

import importlib.util
import json
import subprocess
import sys

import numpy as np
import pytest

pytest.importorskip("pxr", reason="the Blender path writes a USD stage: the [export] extra")
if importlib.util.find_spec("bpy") is None:
    pytest.skip("bpy (Blender as a Python module) is not installed", allow_module_level=True)
from warpfly.blender import import_bpy  # noqa: E402

bpy = import_bpy()  # (installed: warpfly must take it; a failure here is warpfly's, not a reason to skip)

from warpfly.export import InstancePoses, butterfly_meshes, export_usd  # noqa: E402
from warpfly.scene import load_scene  # noqa: E402
from warpfly.world import World  # noqa: E402

W, H, FRAME = 64, 36, 3
SCENE = f"""
name = "tiny"
[world]
size_cm = [300.0, 300.0, 150.0]
sun_elevation_deg = 40.0
[flowers]
count = 0
[population]
mix = {{ ageha = 4, monshiro = 4 }}
area_cm = [24.0, 24.0]
height_cm = [58.0, 72.0]
[camera]
mode = "fixed"
position_cm = [0.0, -50.0, 68.0]
look_at_cm = [0.0, 0.0, 65.0]
fov_deg = 50.0
[render]
width = {W}
height = {H}
fps = 30.0
seconds = 0.2
samples = 0
shutter_deg = 0.0
"""


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    d = tmp_path_factory.mktemp("blender")
    (d / "tiny.toml").write_text(SCENE)
    return d, load_scene(d / "tiny.toml")


@pytest.fixture(scope="module")
def cycles_scene(tiny):
    """Blender's scene of the tiny scene's stage (frames 0 to FRAME), at 1 sample through pixel centres."""
    from warpfly.blender.stage import build

    d, loaded = tiny
    export_usd(loaded, d / "stage.usdc", frames=FRAME + 1)
    scene = build(bpy, d / "stage.usdc", loaded, engine="cycles", samples=1, width=W, height=H, frames=(0, FRAME),
                  denoise=False)
    scene.cycles.filter_width = 0.01  # one ray through each pixel's centre, as a rasteriser samples it
    scene.cycles.seed = 0
    scene.frame_set(FRAME - 1)
    render_png(scene, d / "before.png")  # a frame first: with persistent data, FRAME re-syncs only what moved
    scene.frame_set(FRAME)
    return d, loaded, scene


def render_png(scene, path, rgba: bool = False) -> np.ndarray:
    from PIL import Image

    scene.render.image_settings.color_mode = "RGBA" if rgba else "RGB"
    scene.render.filepath = str(path)
    bpy.ops.render.render(write_still=True)
    return np.asarray(Image.open(path))


def butterflies_only(scene) -> None:
    """Everything but the swarm's instancers hidden; the sky black."""
    for o in scene.collection.objects:  # (the prototypes the instancers draw sit in a hidden collection of their own)
        if o.type in ("MESH", "POINTCLOUD") and not (o.parent is not None and o.parent.name == "Swarm"):
            o.hide_render = True
    bg = scene.world.node_tree.nodes["Background"]
    for link in list(bg.inputs["Strength"].links):
        scene.world.node_tree.links.remove(link)
    bg.inputs["Strength"].default_value = 0.0


def grown(mask: np.ndarray) -> np.ndarray:
    """The mask and its pixels' four neighbours."""
    out = mask.copy()
    out[1:] |= mask[:-1]
    out[:-1] |= mask[1:]
    out[:, 1:] |= mask[:, :-1]
    out[:, :-1] |= mask[:, 1:]
    return out


def pyrender_mask(loaded) -> np.ndarray:
    """The pixels pyrender covers with the butterflies' meshes (as the export draws them) at FRAME, from the
    scene's camera (warpfly.render.camera's lens and pose)."""
    import pyrender
    import trimesh

    from warpfly.render import camera as rc
    from warpfly.render import gl  # noqa: F401  (the headless GL platform, before pyrender draws)

    world = World(loaded)
    world.advance_to(FRAME)
    poses = InstancePoses(world, matrices=True)
    _, _, mats = poses.compute()
    meshes = butterfly_meshes(world)
    cam = loaded.scene.camera
    sc = pyrender.Scene(bg_color=[0, 0, 0, 0], ambient_light=[1, 1, 1])
    sc.add(rc.lens(cam, W, H, loaded.scene.world.size_cm), pose=rc.camera_pose(cam, 0.0, world))
    for name, _k, row, n in poses.blocks:
        for p, tm in enumerate(meshes[name]):
            m = trimesh.Trimesh(tm.vertices, tm.faces, process=False)
            sc.add(pyrender.Mesh.from_trimesh(m, poses=np.asarray(mats[row + p * n:row + (p + 1) * n], np.float64),
                                              smooth=False))
    r = pyrender.OffscreenRenderer(W, H)
    try:
        _, depth = r.render(sc, flags=pyrender.RenderFlags.FLAT)
    finally:
        r.delete()
    return depth > 0


def test_cycles_puts_the_butterflies_in_pyrender_s_pixels_and_light_passes_through_the_wings(cycles_scene):
    """Projection: the butterflies Cycles draws (film alpha, everything else hidden) lie where pyrender's
    rasteriser puts the same meshes for the same camera and frame: over 85 % of either's pixels within a pixel of
    the other's at 64 x 36 (measured: 96 %; planted, the field of view spread over the frame's width: 20-31 %;
    the swarm's time samples a time code late, so frame 3 shows frame 2: 42-47 %). Translucency: with the sun
    exactly behind the butterflies (nothing the camera sees is lit from its side), their pixels are not dark
    (planted: wings without their Translucent BSDF, a mean of 0.08 of 255)."""
    d, loaded, scene = cycles_scene
    want = pyrender_mask(loaded)
    assert want.sum() >= 40  # (six butterflies of a few pixels each: the check means something)
    butterflies_only(scene)
    scene.render.film_transparent = True
    got = render_png(scene, d / "mask.png", rgba=True)[:, :, 3] > 127
    near = [(got & grown(want)).sum() / got.sum(), (want & grown(got)).sum() / want.sum()]
    assert min(near) > 0.85, (near, got.sum(), want.sum())
    scene.render.film_transparent = False
    cam = scene.objects["Camera"]
    forward = -np.asarray(cam.matrix_world.to_3x3().col[2])  # the camera looks along its -z
    import mathutils

    sun = next(o for o in scene.objects if o.type == "LIGHT")
    sun.rotation_mode = "QUATERNION"
    sun.rotation_quaternion = mathutils.Vector(forward).to_track_quat("Z", "Y")  # towards the sun: ahead of the camera
    lit = render_png(scene, d / "backlit.png").astype(float)[:, :, :3].max(axis=2)
    assert lit[got].mean() > 12.0, lit[got].mean()  # through the wings (opaque: under 1)


def test_motion_blur_and_depth_of_field_spread_the_butterflies(tiny):
    """The scene's shutter (360 deg here) turns on Cycles' motion blur, which reads the swarm's time samples between
    frames: the flapping wings smear, so many more of the butterflies' pixels are partly covered than with the
    shutter closed (measured: 3.3 times at 160 x 90; planted: a shutter of a thousandth of a frame, the same
    count). An f-stop of 0.5 focused 3 m away (the camera looking at a point on the same line, farther off) blurs
    the butterflies half a metre from the lens likewise (measured: 4.5 times; planted: the f-number given to
    Blender as it is, whose aperture then comes out a hundredth of the size in this centimetre scene: the same
    count)."""
    from warpfly.blender.stage import build

    d, _ = tiny
    partial = []
    far = SCENE.replace("look_at_cm = [0.0, 0.0, 65.0]", "look_at_cm = [0.0, 250.0, 50.0]")  # (the same view)
    for text, shutter, f_stop in ((SCENE, 0.0, 0.0), (SCENE, 360.0, 0.0), (far, 0.0, 0.5)):
        (d / "blur.toml").write_text(text.replace("shutter_deg = 0.0", f"shutter_deg = {shutter}")
                                     .replace(f"width = {W}", "width = 160").replace(f"height = {H}", "height = 90"))
        loaded = load_scene(d / "blur.toml")
        export_usd(loaded, d / "blur.usdc", frames=FRAME + 1)
        scene = build(bpy, d / "blur.usdc", loaded, engine="cycles", samples=8, width=160, height=90,
                      frames=(0, FRAME), denoise=False, f_stop=f_stop)
        assert scene.render.use_motion_blur == (shutter > 0) and scene.camera.data.dof.use_dof == (f_stop > 0)
        scene.frame_set(FRAME)
        butterflies_only(scene)
        scene.render.film_transparent = True
        alpha = render_png(scene, d / "blur.png", rgba=True)[:, :, 3]
        partial.append(int(((alpha > 5) & (alpha < 150)).sum()))
    assert partial[1] > 2 * partial[0] and partial[2] > 2 * partial[0], partial


def test_haze_fades_the_far_ground_towards_the_horizon_and_leaves_the_sky(tiny):
    """pyrender's distance haze (here 3 m, so the ground a few metres off is mostly hazed) by the compositor: the
    same render with and without it differs nowhere in the sky (the top rows) and moves the ground below the
    horizon towards the sky's horizon colour (planted: the compositor's result left unused, no change)."""
    from warpfly.blender.stage import build

    d, _ = tiny
    (d / "haze.toml").write_text(SCENE.replace("sun_elevation_deg = 40.0", "sun_elevation_deg = 40.0\nhaze_distance_cm = 300.0"))
    loaded = load_scene(d / "haze.toml")
    export_usd(loaded, d / "haze.usdc", frames=1)
    scene = build(bpy, d / "haze.usdc", loaded, engine="cycles", samples=1, width=W, height=H, frames=(0, 0),
                  denoise=False)
    scene.cycles.seed = 0
    hazed = render_png(scene, d / "hazed.png").astype(float)
    scene.render.use_compositing = False
    plain = render_png(scene, d / "plain.png").astype(float)
    assert np.abs(hazed[:3] - plain[:3]).max() == 0  # the sky
    horizon = hazed[:H // 3].reshape(-1, 3).mean(axis=0)  # (the sky's lower part, as seen)
    ground = slice(H // 2 + 2, H // 2 + 6)  # just below the horizon: the ground 2 to 7 m off
    before = np.linalg.norm(plain[ground] - horizon, axis=2).mean()
    after = np.linalg.norm(hazed[ground] - horizon, axis=2).mean()
    assert after < 0.7 * before, (before, after)


def test_cli_renders_an_mp4_with_cycles_through_the_sinks(tiny):
    """`warpfly render --engine cycles` writes an MP4 of the frames asked for, its sidecar (the engine, per-frame
    times, one per frame) and a poster frame of the video's size; nothing else is left beside them."""
    from warpfly.video import mp4_frames

    d, _ = tiny
    out = d / "clip.mp4"
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", str(d / "tiny.toml"), "--engine", "cycles",
                        "--samples", "1", "--frames", "3", "--out", str(out), "-q"], capture_output=True, text=True,
                       timeout=300, cwd=d)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stderr == "" and r.stdout == "", (r.stdout, r.stderr)  # (-q: Blender's own prints kept off too)
    assert mp4_frames(out) == 3
    meta = json.loads(out.with_suffix(".json").read_text())
    assert meta["engine"] == "cycles" and meta["frames"] == 3 and len(meta["frame_seconds"]) == 3
    assert all(s > 0 for s in meta["frame_seconds"]) and meta["samples"] == 1
    from PIL import Image

    assert Image.open(out.with_suffix(".png")).size == (W, H)
    assert not [p.name for p in d.iterdir() if p.name.startswith(".")]


def test_sigterm_mid_render_leaves_nothing(tiny, tmp_path):
    """SIGTERM while Cycles renders the frames: exit 143 with warpfly's one line (no traceback, none of Blender's
    exit reports: planted, the exit left to Blender, its engine's finaliser's traceback and a leak count came
    through), no output, and the temporary stage folder removed."""
    import os
    import signal
    import time

    d, _ = tiny
    out = tmp_path / "out"
    out.mkdir()
    tmp = tmp_path / "tmp"
    tmp.mkdir()
    cmd = [sys.executable, "-m", "warpfly.cli", "render", str(d / "tiny.toml"), "--engine", "cycles", "--samples", "1",
           "--frames", "200", "-q", "--out", str(out / "clip.mp4")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "TMPDIR": str(tmp)})
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp.glob("warpfly-blender-*/frame.png")):  # a frame rendered
        time.sleep(0.05)
    assert list(tmp.glob("warpfly-blender-*/frame.png")), "no frame rendered"
    proc.send_signal(signal.SIGTERM)
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # a hang fails the test without leaving the process behind
        proc.kill()
        raise
    assert proc.returncode == 128 + signal.SIGTERM, err
    assert err.strip() == "warpfly: interrupted (SIGTERM); no output was written", err
    assert list(out.iterdir()) == [] and list(tmp.iterdir()) == [], (list(out.iterdir()), list(tmp.iterdir()))


def test_without_bpy_the_engine_is_one_line_naming_the_install(tiny):
    """bpy not importable: `--engine cycles` is one line naming `pip install "warpfly[blender]"` (and the bpy wheel),
    exit 2, before any work: no output, no traceback, neither Warp nor USD imported (planted: the CLI leaving the
    check to the render job, which finds bpy missing after Warp and the scene's world are up)."""
    d, _ = tiny
    code = ("import sys\nsys.modules['bpy'] = None\nfrom warpfly.cli import main\ntry:\n"
            f"    main(['render', {str(d / 'tiny.toml')!r}, '--engine', 'cycles', '--out', 'none.mp4'])\n"
            "except SystemExit as e:\n"
            "    print('EXIT', e.code, sorted(m for m in ('warp', 'pxr', 'pyrender') if m in sys.modules))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120, cwd=d)
    assert r.stdout.strip() == "EXIT 2 []", (r.stdout, r.stderr)
    assert 'pip install "warpfly[blender]"' in r.stderr and "bpy==5.0.1" in r.stderr and "Traceback" not in r.stderr
    assert len(r.stderr.strip().splitlines()) == 1, r.stderr
    assert not (d / "none.mp4").exists()


def test_device_cuda_finds_cycles_gpu_or_says_it_has_none():
    """`--device cuda`'s check: Cycles' first GPU back-end with a device (OptiX, else CUDA) and its devices enabled,
    or one line saying there is none (this CPU-only machine: the line; planted: the check passing with no device,
    Cycles then silently rendering on the CPU)."""
    from warpfly.blender.stage import check_gpu, gpu_devices
    from warpfly.errors import ConfigError

    kind, names = gpu_devices(bpy)
    if kind is None:
        with pytest.raises(ConfigError, match="no CUDA or OptiX GPU"):
            check_gpu(bpy, "cycles")
    else:
        assert check_gpu(bpy, "cycles") == (kind, names) and names
        prefs = bpy.context.preferences.addons["cycles"].preferences
        assert prefs.compute_device_type == kind and any(d.use for d in prefs.devices if d.type == kind)
    assert check_gpu(bpy, "eevee") == (None, [])  # (EEVEE draws on Blender's GL context whatever the device)


def test_bpy_is_pinned_at_run_time():
    """The installed bpy is the one the path is made for (5.0.1); another version is one line naming the pin
    (planted: any version accepted)."""
    from warpfly.blender import check_version
    from warpfly.errors import ConfigError

    assert bpy.app.version_string.split()[0] == "5.0.1"
    check_version(bpy.app.version_string)
    with pytest.raises(ConfigError, match=r"bpy 4\.2\.0 is installed.*pip install --no-deps bpy==5\.0\.1"):
        check_version("4.2.0")


def test_blender_s_poster_is_the_frame_its_rule_names_and_frame_times_fit_the_run(tiny, tmp_path):
    """The same 4 frames (from frame 1) as a PNG sequence and as an MP4: the MP4's poster is, by the PNGs'
    pixels, the frame whose pixels changed most from the frame before (warpfly.blender.job.POSTER_RULE; the first
    frame has none before it), with that share as its score and the clip's frame number; the poster's pixels
    are that frame's. Each frame's time is a part of the whole call's."""
    import time

    from PIL import Image

    from warpfly.blender.job import render_blender

    _, loaded = tiny
    render_blender(loaded, tmp_path / "seq", samples=1, frames=4, start_frame=1, quiet=True, denoise=False)
    t0 = time.monotonic()
    meta = render_blender(loaded, tmp_path / "clip.mp4", samples=1, frames=4, start_frame=1, quiet=True,
                          denoise=False)
    wall = time.monotonic() - t0
    frames = [np.asarray(Image.open(p).convert("RGB")) for p in sorted((tmp_path / "seq").glob("frame_*.png"))]
    assert len(frames) == 4
    changed = [0.0] + [float(np.mean(np.any(b != a, axis=2))) for a, b in zip(frames, frames[1:])]
    best = int(np.argmax(changed))
    assert changed[best] > 0.0
    assert meta["poster_frame"] == 1 + best and meta["poster_score"] == pytest.approx(changed[best])
    np.testing.assert_array_equal(np.asarray(Image.open(tmp_path / "clip.png").convert("RGB")), frames[best])
    assert len(meta["frame_seconds"]) == 4 and 0.0 < sum(meta["frame_seconds"]) <= wall
