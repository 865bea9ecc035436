"""What an export MEANS: a USD stage read back with pxr and a GLB loaded with trimesh, compared with poses computed
independently of the export's code path: the butterflies' parts from the swarm's state arrays by the flight
model's frames (NumPy, float64), the flowers from the world's flower layout, the camera from the live
renderer's own camera (warpfly.render.SceneRenderer, brought to the window as `render --start-frame` brings it)
and, for the orbit, from its formula. Every window starts after frame 0."""

import math
from pathlib import Path

import numpy as np
import pytest
import trimesh

pytest.importorskip("pxr", reason="USD export is the [export] extra")
from pxr import Usd, UsdGeom  # noqa: E402
from small_world import small_scene  # noqa: E402

from warpfly import export as ex  # noqa: E402
from warpfly.kernels.types import Mode  # noqa: E402
from warpfly.render import RenderSettings, SceneRenderer, plants  # noqa: E402
from warpfly.render.job import bring_to  # noqa: E402
from warpfly.world import World  # noqa: E402

START, FRAMES = 3, 4


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def rot_y(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, 0, s, 0], [0, 1, 0, 0], [-s, 0, c, 0], [0, 0, 0, 1.0]])


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0, 0], [s, c, 0, 0], [0, 0, 1, 0], [0, 0, 0, 1.0]])


def translate(t):
    m = np.eye(4)
    m[:3, 3] = t
    return m


def expected_parts(world) -> dict[str, np.ndarray]:
    """Per species (3 n, 4, 4): bodies, left wings, right wings of its members in index order, from the state:
    body T(p) R_z(yaw) R_y(-pitch); wing of side s at its root (y mirrored for the right): R_x(s phi) R_y(-beta).
    The root is 0.05, 0.06, 0.05 wing lengths in the body frame (the meshes are built about it). A perched
    butterfly (its flower's head point within 0.5 cm): body P T(0, 0, lift) R_z(yaw) on its flower's perch P
    (render/plants.py), wings upright at a quarter of the roots' spread, R_x(s (pi/2 - max(folded - phi, 0)))."""
    s = world.swarm.state
    pos, yaw, pitch = s.pos.numpy().astype(float), s.yaw.numpy().astype(float), s.pitch.numpy().astype(float)
    flap, feather = s.flap.numpy().astype(float), s.feather.numpy().astype(float)
    mode = s.mode.numpy()
    sid = world.swarm.species_id_np
    fl, sc = world.flowers, world.scene
    perch = plants.perch_frames(fl, sc.flowers.seed, sc.render.plant_variation)
    heads = np.column_stack([fl["xy"], fl["height"]])
    out = {}
    for k, name in enumerate(world.species_names):
        sp = world.swarm.species[k]
        root = sp.wing_length_cm * np.array([0.05, 0.06, 0.05])
        bodies, lefts, rights = [], [], []
        for i in np.flatnonzero(sid == k):
            d = np.linalg.norm(heads[:, :2] - pos[i, :2], axis=1)
            f = int(np.argmin(d))
            if mode[i] == int(Mode.PERCHED) and d[f] < 0.5 and abs(heads[f, 2] - pos[i, 2]) < 3.0:
                body = perch[f] @ translate([0, 0, plants.perch_lift(sp, name)]) @ rot_z(yaw[i])
                phi = math.pi / 2 - max(math.radians(sp.flap_max_up_deg) - flap[i], 0.0)
                bodies.append(body)
                lefts.append(body @ translate(root * [1, 0.25, 1]) @ rot_x(phi))
                rights.append(body @ translate(root * [1, -0.25, 1]) @ rot_x(-phi))
                continue
            body = translate(pos[i]) @ rot_z(yaw[i]) @ rot_y(-pitch[i])
            bodies.append(body)
            lefts.append(body @ translate(root) @ rot_x(flap[i]) @ rot_y(-feather[i]))
            rights.append(body @ translate(root * [1, -1, 1]) @ rot_x(-flap[i]) @ rot_y(-feather[i]))
        if bodies:
            out[name] = np.array(bodies + lefts + rights)
    return out


def flower_heads(world) -> np.ndarray:
    """Each flower's head position (x, y, height) [cm], sorted."""
    fl = world.flowers
    return np.array(sorted(np.column_stack([fl["xy"], fl["height"]]).round(3).tolist()))


CAMERAS = {
    "orbit": {},
    "fixed": {"mode": "fixed", "position_cm": [250.0, -200.0, 120.0]},
    # the default loop, travelled in the clip's 0.3 s (not the 10 s of a clip of unknown length)
    "flyby": {"mode": "flyby", "look_ahead_cm": 40.0},
    # springs that lag: the pose is not where they rest
    "follow": {"mode": "follow", "follow_index": 5},
}


@pytest.mark.parametrize("mode", list(CAMERAS))
def test_usd_window_is_the_renderer_s_frames(tmp_path, mode):
    """Frames START .. START + FRAMES - 1 exported (as value clips of 3 frames: a clip boundary inside the window):
    at every time code each species' PointInstancer places bodies and wings where the state puts them (positions
    to float32, orientations to half floats, unit scales), the flowers where the world's layout has them, and
    the camera has the live renderer's pose of that frame, its field of view (both ways), clipping range and focus
    distance (planted: a follow camera's focus not animated, left at its rest pose's: 44.7 cm for 58.8).
    Caught: positions sampled at k + 1; the left and right wings swapped; the flowers' scales dropped or their
    quaternions (w, x, y, z); the focal length from the horizontal aperture; the stage starting at 0; and the
    real bugs it found: a flyby's default path over 10 s instead of the clip's, a follow camera at rest."""
    loaded = small_scene(tmp_path, {"camera": CAMERAS[mode]})
    out = tmp_path / "swarm.usd"
    meta = ex.export_usd(loaded, out, frames=FRAMES, start_frame=START, clip_frames=3)
    assert meta["clips"] == 2 and meta["start_frame"] == START
    stage = Usd.Stage.Open(str(out))
    assert (stage.GetStartTimeCode(), stage.GetEndTimeCode()) == (START, START + FRAMES - 1)
    sc = loaded.scene

    world = World(loaded, fps=sc.render.fps)
    renderer = SceneRenderer(world, RenderSettings.from_scene(sc))
    try:
        bring_to(world, renderer.camera, START)
        usd_cam = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera"))
        for k in range(START, START + FRAMES):
            if k > START:
                world.step_frame()
            assert world.frame == k
            want_cam = renderer.camera.pose(world)
            for name, want in expected_parts(world).items():
                pi = UsdGeom.PointInstancer(stage.GetPrimAtPath(f"/World/Swarm/{name}"))
                n = len(want) // 3
                assert list(pi.GetProtoIndicesAttr().Get(k)) == [0] * n + [1] * n + [2] * n
                protos = [str(p) for p in pi.GetPrototypesRel().GetTargets()]
                assert [p.rsplit("/", 1)[1] for p in protos] == ["body", "left_wing", "right_wing"]
                np.testing.assert_allclose(np.asarray(pi.GetPositionsAttr().Get(k)), want[:, :3, 3], atol=2e-4)
                got = np.array(pi.ComputeInstanceTransformsAtTime(k, k)).transpose(0, 2, 1)
                np.testing.assert_allclose(got[:, :3, :3], want[:, :3, :3], atol=3e-3)
                np.testing.assert_allclose(got[:, :3, 3], want[:, :3, 3], atol=2e-4)
                lo, hi = np.asarray(pi.GetExtentAttr().Get(k))
                assert (lo <= want[:, :3, 3].min(0)).all() and (hi >= want[:, :3, 3].max(0)).all()
            c = usd_cam.GetCamera(k)
            got_cam = np.array(c.transform).T
            np.testing.assert_allclose(got_cam, want_cam, atol=1e-4)
            if mode == "orbit":  # its formula: a quarter turn behind the start, at the orbit's height
                a = 2 * math.pi * (k / sc.render.fps) / sc.camera.orbit_period_s - math.pi / 2
                eye = [320.0 * math.cos(a), 320.0 * math.sin(a), 160.0]
                np.testing.assert_allclose(got_cam[:3, 3], eye, atol=1e-3)
                to_target = np.array([0, 0, 50.0]) - eye
                np.testing.assert_allclose(-got_cam[:3, 2], to_target / np.linalg.norm(to_target), atol=1e-6)
            fov = math.radians(sc.camera.fov_deg)
            assert c.GetFieldOfView(c.FOVVertical) == pytest.approx(sc.camera.fov_deg, rel=1e-5)
            hfov = 2 * math.degrees(math.atan(math.tan(fov / 2) * sc.render.width / sc.render.height))
            assert c.GetFieldOfView(c.FOVHorizontal) == pytest.approx(hfov, rel=1e-5)
            diag = math.sqrt(sum(v * v for v in sc.world.size_cm))
            rng = c.clippingRange
            assert (rng.min, rng.max) == pytest.approx((renderer.lens.znear, 4 * diag))
            # in focus: what the camera looks at, along its view axis (a follow camera: its butterfly, frame by frame)
            subject = (world.swarm.state.pos.numpy()[sc.camera.follow_index] if mode == "follow"
                       else np.asarray(sc.camera.look_at_cm))
            focus = sc.camera.look_ahead_cm if mode == "flyby" else (subject - want_cam[:3, 3]) @ -want_cam[:3, 2]
            assert usd_cam.GetFocusDistanceAttr().Get(k) == pytest.approx(focus, rel=1e-5)
    finally:
        renderer.close()

    flowers = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Flowers"))
    m = np.array(flowers.ComputeInstanceTransformsAtTime(START, START)).transpose(0, 2, 1)
    fl = world.flowers
    n_fl = len(fl["height"])
    st = plants.stems(fl, sc.flowers.seed, vary=True)  # (the stems: tests/test_export_perch.py)
    heads = m[-n_fl:]  # leaves, then the heads
    np.testing.assert_allclose(np.array(sorted(heads[:, :3, 3].round(3).tolist())), flower_heads(world), atol=2e-3)
    np.testing.assert_allclose(np.linalg.norm(heads[:, :3, :3], axis=1), 1.0, atol=2e-3)
    order = [int(np.argmin(np.linalg.norm(fl["xy"] - h[:2, 3], axis=1))) for h in heads]
    np.testing.assert_allclose(heads[:, :3, 2], st.tip_axis()[order], atol=2e-3)  # along their stems' tips


def test_glb_frame_is_the_state_s_pose(tmp_path):
    """A GLB of frame 5: every butterfly part's world transform (through the root's cm -> m, Z-up -> Y-up) is the
    state's pose of frame 5, and each flower head stands at its flower. Caught: every part at its body's matrix."""
    loaded = small_scene(tmp_path)
    out = tmp_path / "frame.glb"
    ex.export_glb(loaded, out, frame=5)
    sc = trimesh.load(out)
    world = World(loaded, fps=loaded.scene.render.fps)
    world.advance_to(5)
    to_gltf = np.array([[0.01, 0, 0, 0], [0, 0, 0.01, 0], [0, -0.01, 0, 0], [0, 0, 0, 1.0]])  # (x, y, z) -> (x, z, -y)
    for name, want in expected_parts(world).items():
        n = len(want) // 3
        for p, part in enumerate(("body", "left_wing", "right_wing")):
            for i in range(n):
                got, geom = sc.graph[f"{name}_{i}_{part}"]
                assert geom == f"{name}_{part}"
                np.testing.assert_allclose(got, to_gltf @ want[p * n + i], atol=2e-6)
    heads = []
    for node in sc.graph.nodes_geometry:
        m, geom = sc.graph[node]
        if geom.startswith("flower_part_") and int(geom.rsplit("_", 1)[1]) >= 1:  # (leaves, then heads)
            heads.append(np.linalg.inv(to_gltf) @ m)
    got = np.array(sorted(np.array([h[:3, 3] for h in heads]).round(3).tolist()))
    np.testing.assert_allclose(got, flower_heads(world), atol=2e-3)


def _read_png(path) -> np.ndarray:
    """A PNG's pixels (row 0 at the top): 8-bit through PIL; 16-bit colour decoded from its chunks here (PIL reads
    it as 8-bit)."""
    import struct
    import zlib

    data = path.read_bytes()
    w, h, depth, ctype = struct.unpack(">IIBB", data[16:26])
    if depth == 8:
        from PIL import Image

        return np.asarray(Image.open(path))
    assert (depth, ctype) == (16, 2)
    i, idat = 8, b""
    while i < len(data):
        n, kind = struct.unpack(">I4s", data[i:i + 8])
        if kind == b"IDAT":
            idat += data[i + 8:i + 8 + n]
        i += 12 + n
    rows = np.frombuffer(zlib.decompress(idat), np.uint8).reshape(h, 1 + 6 * w)
    assert not rows[:, 0].any()  # (filter type 0 on every row: what the writer uses)
    return rows[:, 1:].copy().view(">u2").reshape(h, w, 3).astype(np.uint16)


def test_usd_carries_the_look_textured_wings_sky_sun_and_optics(tmp_path):
    """The stage carries what the renderer draws with: each species' wings bound to a UsdPreviewSurface whose
    UsdUVTexture is the wing texture the renderer uses (the same pixels), its alpha the opacity cut out at 0.5,
    read through ``st`` = the wings' texture coordinates, one sheet marked double-sided; colours linear (the
    renderer's gamma 2.2 undone); the sky a dome light over a lat-long image whose brightest texel is the sun's
    direction and whose zenith is the renderer's zenith colour plus the sun's glow, computed here from the shader's
    formula; the sun a distant light shining along -sun_dir; the camera's f-stop as asked and its focus on the
    look-at point (the orbit: its distance from the eye)."""
    from pxr import UsdLux, UsdShade

    from warpfly.assets import butterflies
    from warpfly.render import look as lk

    loaded = small_scene(tmp_path)
    out = tmp_path / "look.usda"
    ex.export_usd(loaded, out, frames=2, f_stop=2.8)
    stage = Usd.Stage.Open(str(out))
    world = World(loaded)
    for k, name in enumerate(world.species_names):
        sp = world.swarm.species[k]
        for part, side in (("left_wing", 1), ("right_wing", -1)):
            prim = stage.GetPrimAtPath(f"/World/Swarm/{name}/Prototypes/{part}")
            want = butterflies.wings(sp, name, side, "high")
            mesh = UsdGeom.Mesh(prim)
            half = len(want.mesh.vertices) // 2
            assert mesh.GetDoubleSidedAttr().Get() is True and len(mesh.GetPointsAttr().Get()) == half
            st = np.asarray(UsdGeom.PrimvarsAPI(prim).GetPrimvar("st").Get())
            np.testing.assert_allclose(st, want.uv[:half], atol=1e-6)
            mat = UsdShade.MaterialBindingAPI(prim).ComputeBoundMaterial()[0]
            surf = mat.ComputeSurfaceSource()[0]
            tex_src = surf.GetInput("diffuseColor").GetConnectedSources()[0][0]
            tex = UsdShade.Shader(tex_src.source.GetPrim())
            assert tex.GetIdAttr().Get() == "UsdUVTexture"
            assert surf.GetInput("opacity").GetConnectedSources()[0][0].sourceName == "a"
            assert surf.GetInput("opacityThreshold").Get() == pytest.approx(0.5)
            png = Path(tex.GetInput("file").Get().resolvedPath)
            np.testing.assert_array_equal(_read_png(png), want.image)
        body = stage.GetPrimAtPath(f"/World/Swarm/{name}/Prototypes/body")
        rgb = np.asarray(butterflies.body_mesh(sp, name, "high").visual.vertex_colors[:, :3], float) / 255
        np.testing.assert_allclose(np.asarray(UsdGeom.PrimvarsAPI(body).GetPrimvar("displayColor").Get()),
                                   rgb ** 2.2, atol=1e-5)
    w = loaded.scene.world
    e, a = math.radians(w.sun_elevation_deg), math.radians(w.sun_azimuth_deg)
    sun_dir = np.array([math.cos(e) * math.cos(a), math.cos(e) * math.sin(a), math.sin(e)])
    dome = UsdLux.DomeLight(stage.GetPrimAtPath("/World/Sky"))
    assert dome.GetTextureFormatAttr().Get() == "latlong"
    sky = _read_png(Path(dome.GetTextureFileAttr().Get().resolvedPath)).astype(float) / 65535
    sky *= dome.GetIntensityAttr().Get()
    h, wd, _ = sky.shape
    i, j = np.unravel_index(np.argmax(sky.sum(axis=2)), (h, wd))
    el, az = (0.5 - (i + 0.5) / h) * math.pi, (0.5 - (j + 0.5) / wd) * 2 * math.pi  # Blender's lat-long
    seen = np.array([math.cos(el) * math.cos(az), math.cos(el) * math.sin(az), math.sin(el)])
    assert math.degrees(math.acos(min(1.0, seen @ sun_dir))) < 1.0
    unenc = -np.log(1 - np.minimum(np.asarray(w.sky_color) ** 2.2, 0.995)) / lk.EXPOSURE
    cs = math.sin(e)  # the zenith's cosine to the sun
    glow = np.asarray(w.sun_color) * w.sun_intensity * (0.30 * cs ** 28 + 0.075 * cs ** 4)
    np.testing.assert_allclose(sky[0].mean(axis=0), unenc + glow, rtol=0.02, atol=2e-4)
    sun = UsdLux.DistantLight(stage.GetPrimAtPath("/World/Sun"))
    m = np.array(UsdGeom.Xformable(sun).ComputeLocalToWorldTransform(0)).T
    np.testing.assert_allclose(-m[:3, 2] / np.linalg.norm(m[:3, 2]), -sun_dir, atol=1e-6)  # it shines along its -z
    assert sun.GetIntensityAttr().Get() == pytest.approx(w.sun_intensity)
    cam = UsdGeom.Camera(stage.GetPrimAtPath("/World/Camera"))
    assert cam.GetFStopAttr().Get() == pytest.approx(2.8)
    eye = np.array(cam.GetCamera(0).frustum.GetPosition())
    focus = np.linalg.norm(eye - loaded.scene.camera.look_at_cm)
    assert cam.GetFocusDistanceAttr().Get() == pytest.approx(focus, rel=1e-5)


def test_glb_wings_are_textured_with_cut_out_alpha(tmp_path):
    """The GLB's wings carry the renderer's wing texture (the same pixels) as their base colour, alpha as a mask at
    0.5, double-sided, with the wings' texture coordinates."""
    from warpfly.assets import butterflies

    loaded = small_scene(tmp_path)
    ex.export_glb(loaded, tmp_path / "f.glb", frame=1)
    sc = trimesh.load(tmp_path / "f.glb")
    world = World(loaded)
    for k, name in enumerate(world.species_names):
        want = butterflies.wings(world.swarm.species[k], name, -1, "high")
        g = sc.geometry[f"{name}_right_wing"]
        mat = g.visual.material
        assert mat.alphaMode == "MASK" and mat.alphaCutoff == pytest.approx(0.5) and mat.doubleSided
        np.testing.assert_array_equal(np.asarray(mat.baseColorTexture.convert("RGBA")), want.image)
        np.testing.assert_allclose(g.visual.uv, want.uv, atol=1e-6)
