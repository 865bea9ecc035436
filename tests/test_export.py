"""`warpfly export`: USD read back with pxr (instance counts, time samples, stage metadata, camera, clips) whose
transforms are the renderer's poses for each frame; glTF binary of one frame; atomic and streamed output."""

import math
import subprocess
import sys

import numpy as np
import pytest
import trimesh
import warp as wp

pytest.importorskip("pxr", reason="USD export is the [export] extra")
from pxr import Usd, UsdGeom  # noqa: E402
from small_world import small_scene, small_scene_file  # noqa: E402

from warpfly import export as ex  # noqa: E402
from warpfly.errors import ConfigError  # noqa: E402
from warpfly.kernels import poses as kp  # noqa: E402
from warpfly.render import plants  # noqa: E402
from warpfly.render.instances import UNBOUNDED, wing_roots  # noqa: E402
from warpfly.render.poses import swarm_arrays  # noqa: E402
from warpfly.world import World  # noqa: E402


def render_kernel_poses(world) -> dict[str, np.ndarray]:
    """The render pose kernel's (kernels/poses.py butterfly_instances) matrices, per species (3 n, 4, 4): bodies,
    left wings, right wings, members in order (a view that culls nothing and draws everything at high detail),
    perched butterflies on the perches the renderer hands it (warpfly.render.instances)."""
    root = wp.array(wing_roots(world.swarm), dtype=wp.vec3)
    swarm = swarm_arrays(world, root)
    swarm.perch = plants.perches(world.flowers, world.scene.flowers.seed, "cpu", world.scene.render.plant_variation)
    view = kp.View()
    view.planes = wp.array(np.tile([0.0, 0.0, 0.0, 1.0], (6, 1)).astype(np.float32), dtype=wp.vec4)
    view.eye, view.focal_px = wp.vec3(0.0, 0.0, 1.0e4), 1.0e9
    view.copies, view.shutter = 1, 0.0  # one pose per butterfly (no motion blur)
    out = {}
    sid = world.swarm.species_id_np
    for k, name in enumerate(world.species_names):
        members = np.flatnonzero(sid == k).astype(np.int32)
        view.counts = wp.zeros(3, dtype=int)
        fam = kp.Family()
        fam.members = wp.array(members, dtype=int)
        fam.radius, fam.size, fam.px_high, fam.px_low, fam.count_at = 1.0, 1.0, 0.0, 0.0, 0
        fam.cap_high = fam.cap_low = UNBOUNDED  # no level full (a zero cap demotes everyone, to nothing drawn)
        high = kp.Parts()
        high.body, high.left, high.right = (wp.zeros((len(members), 16), dtype=float) for _ in range(3))
        far = kp.Far()
        far.mode = kp.FAR_NONE
        sp = world.swarm.species[k]
        fam.perch_lift, fam.perch_closed = plants.perch_lift(sp, name), math.radians(sp.flap_max_up_deg)
        wp.launch(kp.butterfly_instances, len(members), inputs=[swarm, fam, view, high, kp.Parts(), far, 0])
        assert list(view.counts.numpy()) == [len(members), 0, 0]  # all at high detail, none passed on
        rows = np.concatenate([p.numpy() for p in (high.body, high.left, high.right)])
        out[name] = rows.reshape(-1, 4, 4).transpose(0, 2, 1)  # column-major rows -> matrices
    return out


@pytest.mark.parametrize("clip_frames", [None, 3])
def test_usd_export_reads_back_with_the_renderer_s_poses(tmp_path, clip_frames):
    """One PointInstancer per species (3 instances per butterfly: body and two wings as prototypes), a time sample
    per frame, Z up, centimetres, the scene's fps, the camera; frame k's instance transforms are the render pose
    kernel's for frame k (positions exactly, rotations to half-float precision). As one file and as value clips."""
    loaded = small_scene(tmp_path)
    out = tmp_path / "swarm.usda"
    meta = ex.export_usd(loaded, out, frames=8, clip_frames=clip_frames)
    assert meta["clips"] == (0 if clip_frames is None else 3)
    stage = Usd.Stage.Open(str(out))
    assert UsdGeom.GetStageUpAxis(stage) == "Z" and UsdGeom.GetStageMetersPerUnit(stage) == 0.01
    assert stage.GetTimeCodesPerSecond() == 30 and (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (0, 7)
    assert stage.GetDefaultPrim().GetPath() == "/World"
    world = World(loaded)
    for k in (0, 4, 7):
        world.advance_to(k)
        expected = render_kernel_poses(world)
        for name, n in (("ageha", 4), ("monshiro", 3)):
            pi = UsdGeom.PointInstancer(stage.GetPrimAtPath(f"/World/Swarm/{name}"))
            assert len(pi.GetPrototypesRel().GetTargets()) == 3
            assert list(pi.GetProtoIndicesAttr().Get()) == [0] * n + [1] * n + [2] * n
            assert pi.GetPositionsAttr().GetTimeSamples() == [float(t) for t in range(8)]
            got = np.array(pi.ComputeInstanceTransformsAtTime(k, 0)).transpose(0, 2, 1)
            np.testing.assert_array_equal(np.asarray(pi.GetPositionsAttr().Get(k)), expected[name][:, :3, 3])
            np.testing.assert_allclose(got[:, :3, :3], expected[name][:, :3, :3], atol=2e-3)
    flowers = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Flowers"))
    assert len(flowers.GetProtoIndicesAttr().Get()) >= 6 * 3  # two or three leaves and a head per flower
    assert stage.GetPrimAtPath("/World/Stems").IsA(UsdGeom.Mesh)  # (leaning: placed, tests/test_export_perch.py)
    assert stage.GetPrimAtPath("/World/Ground").IsA(UsdGeom.Mesh)
    assert stage.GetPrimAtPath("/World/Obstacles/obstacle_0").IsA(UsdGeom.Mesh)
    cam = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera")).GetCamera(0)
    assert cam.GetFieldOfView(cam.FOVVertical) == pytest.approx(loaded.scene.camera.fov_deg, rel=1e-5)
    eye = np.array(cam.frustum.GetPosition())
    assert np.hypot(*eye[:2]) == pytest.approx(320.0) and eye[2] == pytest.approx(160.0)  # the orbit at t = 0
    body = stage.GetPrimAtPath("/World/Swarm/ageha/Prototypes/body")
    assert UsdGeom.PrimvarsAPI(body).GetPrimvar("displayColor").Get() is not None


def test_an_interrupted_export_leaves_nothing_and_keeps_the_older_file(tmp_path, monkeypatch):
    """An export that fails midway (here: at frame 4, with value clips) leaves the older export as it was and no
    temporary file or frames folder; a finished export removes the older one's frames folder."""
    loaded = small_scene(tmp_path)
    out = tmp_path / "swarm.usd"
    first = ex.export_usd(loaded, out, frames=4, clip_frames=2)
    before = out.read_bytes()
    step = World.step_frame

    def failing(self):
        if self.frame == 3:
            raise KeyboardInterrupt
        step(self)

    monkeypatch.setattr(World, "step_frame", failing)
    with pytest.raises(KeyboardInterrupt):
        ex.export_usd(loaded, out, frames=6, clip_frames=2)
    monkeypatch.setattr(World, "step_frame", step)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["small.toml", "swarm.usd", first["frames_folder"]])
    second = ex.export_usd(loaded, out, frames=6, clip_frames=2)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["small.toml", "swarm.usd", second["frames_folder"]])
    assert len(UsdGeom.PointInstancer(Usd.Stage.Open(str(out)).GetPrimAtPath("/World/Swarm/ageha"))
               .GetPositionsAttr().GetTimeSamples()) == 6


def test_an_export_removes_only_frames_folders_it_made(tmp_path):
    """A folder named like an export's frames (``swarm.usd.frames.mine``, or ``.frames.`` and 8 hex digits but
    without warpfly's marker, or a link to one) is the user's: a later export leaves it and what it holds; the
    earlier export's own frames folder (it has the marker) goes once the new one is in place."""
    loaded = small_scene(tmp_path)
    out = tmp_path / "swarm.usd"
    first = ex.export_usd(loaded, out, frames=4, clip_frames=2)
    assert (tmp_path / first["frames_folder"] / ex.FRAMES_MARKER).is_file()
    mine = {"swarm.usd.frames.mine", "swarm.usd.frames.deadbeef"}
    for name in mine:
        (tmp_path / name).mkdir()
        (tmp_path / name / "notes.txt").write_text("mine")
    (tmp_path / "swarm.usd.frames.0badc0de").symlink_to(tmp_path / first["frames_folder"])
    kept = ex.export_usd(loaded, out, frames=4, clip_frames=2)
    names = {p.name for p in tmp_path.iterdir()}
    assert mine <= names and all((tmp_path / n / "notes.txt").read_text() == "mine" for n in mine)
    assert "swarm.usd.frames.0badc0de" in names and kept["frames_folder"] in names
    assert first["frames_folder"] not in names


def test_clip_layers_bound_the_memory_per_layer(tmp_path):
    """The frames per clip layer follow from CLIP_BYTES and the population, not from the clip length."""
    assert ex.CLIP_BYTES // ex.frame_bytes(100_000) < 20
    assert ex.CLIP_BYTES // ex.frame_bytes(100) > 1000


def test_glb_is_one_frame_of_the_same_meshes(tmp_path):
    """`--format glb`: one node per butterfly part (sharing one mesh per species and part) placed as the render pose
    kernel places them, in metres with +Y up, plus the flowers and the ground."""
    loaded = small_scene(tmp_path)
    out = tmp_path / "frame.glb"
    ex.export_glb(loaded, out, frame=3)
    sc = trimesh.load(out)
    world = World(loaded)
    world.advance_to(3)
    expected = render_kernel_poses(world)["ageha"]
    nodes = [n for n in sc.graph.nodes_geometry if "ageha" in sc.graph[n][1]]
    assert len(nodes) == 3 * 4
    to_gltf = trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]) @ np.diag([0.01, 0.01, 0.01, 1.0])
    got = sorted(np.round(sc.graph[n][0][:3, 3], 5).tolist() for n in nodes)
    want = sorted(np.round((to_gltf @ expected[:, :, 3:])[:, :3, 0], 5).tolist())
    np.testing.assert_allclose(got, want, atol=1e-5)
    assert any("ground" in sc.graph[n][1] for n in sc.graph.nodes_geometry)


def test_cli_export_and_bad_paths(tmp_path):
    """`warpfly export SCENE --out x.usdc` writes; a wrong extension or a missing folder is a one-line error."""
    scene = small_scene_file(tmp_path)

    def warpfly(*args):
        return subprocess.run([sys.executable, "-m", "warpfly.cli", "export", str(scene), *args], capture_output=True,
                              text=True, timeout=300, cwd=tmp_path)

    r = warpfly("--out", "s.usdc", "--frames", "3")
    assert r.returncode == 0, r.stderr
    assert len(UsdGeom.PointInstancer(Usd.Stage.Open(str(tmp_path / "s.usdc")).GetPrimAtPath(
        "/World/Swarm/monshiro")).GetPositionsAttr().GetTimeSamples()) == 3
    from click.testing import CliRunner

    from warpfly.cli import main

    for args, text in ((["--out", "s.fbx"], "extension"), (["--out", str(tmp_path / "nope" / "s.usd")], "does not exist"),
                       (["--out", "s.usd", "--format", "glb"], "--format glb")):
        r = CliRunner().invoke(main, ["export", str(scene), *args])
        assert r.exit_code == 2 and text in r.output and "Traceback" not in r.output, (args, r.output)
    with pytest.raises(ConfigError, match="extension"):
        ex.export_usd(small_scene(tmp_path), tmp_path / "x.glb")


def test_usd_validators_find_nothing(tmp_path):
    """usd-core's own validators (every registered one) report no error on either layout."""
    validation = pytest.importorskip("pxr.UsdValidation")  # usd-core >= 25.2
    loaded = small_scene(tmp_path)
    ctx = validation.ValidationContext(validation.ValidationRegistry().GetOrLoadAllValidators())
    for name, clip_frames in (("one.usda", None), ("clips.usd", 2)):
        ex.export_usd(loaded, tmp_path / name, frames=4, clip_frames=clip_frames)
        errors = ctx.Validate(Usd.Stage.Open(str(tmp_path / name)))
        assert not errors, [(e.GetName(), e.GetMessage()) for e in errors]


def test_a_failed_publish_leaves_no_frames_folder(tmp_path, monkeypatch):
    """The layer cannot be moved into place (a full disk, a signal at that moment): the new clips' frames folder,
    already moved beside it, is removed too; the older export and its frames folder stay."""
    from warpfly.errors import OutputError

    loaded = small_scene(tmp_path)
    out = tmp_path / "swarm.usd"
    first = ex.export_usd(loaded, out, frames=4, clip_frames=2)
    before = out.read_bytes()

    def fail(*_a):
        raise OutputError("disk full")

    monkeypatch.setattr(ex.usd, "publish", fail)  # (the writer module's name for it)
    with pytest.raises(OutputError):
        ex.export_usd(loaded, out, frames=4, clip_frames=2)
    assert out.read_bytes() == before
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["small.toml", "swarm.usd", first["frames_folder"]])


def test_every_usd_module_is_loaded_before_the_export_writes(tmp_path):
    """require_usd() imports every pxr module the export goes on to use, so none loads lazily once the hidden
    output exists: USD's loader turns a SIGTERM raised inside it into its own warning with a traceback (seen in
    test_safety's SIGTERM test when UsdShade first loaded Sdr mid-export). Planted: require_usd importing only
    pxr.Usd loads pxr.UsdShade, pxr.Sdr and others during the export."""
    small_scene_file(tmp_path)
    code = ("import sys\n"
            "from warpfly import export as ex\n"
            "from warpfly.scene import load_scene\n"
            "ex.require_usd()\n"
            "before = {m for m in sys.modules if m.startswith('pxr')}\n"
            "ex.export_usd(load_scene('small.toml'), 'a.usda', frames=2)\n"
            "print(sorted({m for m in sys.modules if m.startswith('pxr')} - before))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip().splitlines()[-1] == "[]", r.stdout
