"""``warpfly export``: the animated scene as USD (usd-core) for Blender, Omniverse, Houdini or usdview, or one frame
as glTF binary (trimesh) for tools without USD.

USD layout: ``/World`` (the default prim; ``upAxis = Z``, ``metersPerUnit = 0.01``: warpfly's centimetres, time
codes = frame numbers at the scene's fps) holds the ground and obstacles (meshes), the flowers (a static
``PointInstancer``), one ``PointInstancer`` per species under ``/World/Swarm`` whose prototypes are the body and
the two wings the renderer draws (high detail, per-vertex colours as ``displayColor``, bound to a
``UsdPreviewSurface`` that reads them), and the scene's camera (``UsdGeomCamera``). Each frame's instance
positions and orientations come from the renderer's pose function (kernels/poses.py ``butterfly_matrices``,
through kernels/export.py), so wings flap as rendered; orientations are ``quath`` (half floats: every USD
reader takes them), positions exact.

Streaming: a USD layer keeps all its time samples in memory until saved, so a long or large clip is written
as value clips: every ``clip_frames`` frames (about ``CLIP_BYTES`` of samples) go to a layer of their own
(``NAME.frames.ID/clip_NNNN.usdc``), saved and released, and the root layer lists them (``clips`` metadata on
``/World``, with a manifest). Memory then holds one clip, whatever the clip length. A clip that fits in one
such layer is written as one self-contained file. The root appears under its name only when everything is
written (its frames folder is moved in first under a new name; an older export's folder is removed after).
"""

from __future__ import annotations

import glob
import math
import os
import re
import secrets
import shutil
import tempfile
from pathlib import Path

import numpy as np
import warp as wp

from .errors import ConfigError
from . import signals
from .io import EXPORT_SUFFIXES, GLB_SUFFIXES, USD_SUFFIXES, atomic_output, check_output_path, publish
from .kernels import export as kx
from .kernels import poses as kp

CLIP_BYTES = 64 << 20  # time samples per clip layer, at most about this many bytes
APERTURE_MM = 20.955  # the USD camera's vertical aperture (its default); the focal length gives the field of view


# ---------------------------------------------------------------------- every instance's pose, per frame
class InstancePoses:
    """Positions, quaternions (x, y, z, w) and optionally 4x4 matrices of every butterfly part, computed on the
    world's device by kernels/export.py; per species a block of 3 n_k rows (bodies, left wings, right wings).

    Attributes:
        blocks: per species (name, species index, first row, butterflies).
    """

    def __init__(self, world, matrices: bool = False):
        from .render.instances import wing_roots

        self.world = world
        sw = world.swarm
        dev = world.device
        sid = sw.species_id_np
        n = len(sid)
        self.blocks, first, count = [], np.zeros(n, np.int32), np.zeros(n, np.int32)
        row = 0
        for k, name in enumerate(world.species_names):
            members = np.flatnonzero(sid == k)
            first[members] = row + np.arange(len(members))
            count[members] = len(members)
            if len(members):
                self.blocks.append((name, k, row, len(members)))
            row += 3 * len(members)
        self.rows = row
        self.first = wp.array(first, dtype=int, device=dev)
        self.count = wp.array(count, dtype=int, device=dev)
        self.root = wp.array(wing_roots(sw), dtype=wp.vec3, device=dev)
        self.pos = wp.zeros(row, dtype=wp.vec3, device=dev)
        self.rot = wp.zeros(row, dtype=wp.quat, device=dev)
        self.matrices = wp.zeros(row, dtype=wp.mat44, device=dev) if matrices else None

    def compute(self):
        """This frame's (positions (rows, 3) float32 [cm], quaternions (rows, 4) float32, matrices or None)."""
        s = self.world.swarm.state
        b = kp.Butterflies()
        b.pos, b.yaw, b.pitch, b.flap, b.feather, b.root = s.pos, s.yaw, s.pitch, s.flap, s.feather, self.root
        wp.launch(kx.instance_transforms, len(self.world.swarm.species_id_np),
                  inputs=[b, self.first, self.count, self.pos, self.rot, self.matrices], device=self.world.device)
        m = self.matrices.numpy() if self.matrices is not None else None
        return self.pos.numpy(), self.rot.numpy(), m


def butterfly_meshes(world) -> dict[str, list]:
    """Per species name: the body, left wing and right wing meshes the renderer draws at high detail."""
    from .assets import butterflies

    out = {}
    for k, name in enumerate(world.species_names):
        sp = world.swarm.species[k]
        res = butterflies.WING_RES["high"]
        out[name] = [butterflies.body_mesh(sp, name, "high"), butterflies.wing_mesh(sp, name, +1, res),
                     butterflies.wing_mesh(sp, name, -1, res)]
    return out


def static_parts(loaded, world):
    """Ground and obstacle meshes, and the flowers' parts (warpfly.render.instances.flower_parts), as drawn."""
    from .render.instances import flower_parts
    from .render.scenery import static_meshes

    sc = loaded.scene
    ground, solids = static_meshes(sc.world.ground_color, sc.world.size_cm, sc.behaviour.obstacles, sc.flowers.seed,
                                   canopies=sc.world.tree_canopies)
    return ground, solids, flower_parts(world.flowers, sc.flowers.seed)


def decompose(m: np.ndarray):
    """(n, 4, 4) transforms without shear -> translations (n, 3), unit quaternions (n, 4) as (x, y, z, w),
    scales (n, 3)."""
    t = m[:, :3, 3]
    s = np.linalg.norm(m[:, :3, :3], axis=1)
    r = m[:, :3, :3] / s[:, None, :]
    w = np.sqrt(np.maximum(0.0, 1.0 + r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2])) / 2
    x = np.sqrt(np.maximum(0.0, 1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1.0 - r[:, 0, 0] + r[:, 1, 1] - r[:, 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1.0 - r[:, 0, 0] - r[:, 1, 1] + r[:, 2, 2])) / 2
    x = np.copysign(x, r[:, 2, 1] - r[:, 1, 2])
    y = np.copysign(y, r[:, 0, 2] - r[:, 2, 0])
    z = np.copysign(z, r[:, 1, 0] - r[:, 0, 1])
    return t, np.column_stack([x, y, z, w]), s


# ---------------------------------------------------------------------- USD
class _UsdWriter:
    """Authors the stage; per frame the time samples go to the root layer or to the current clip layer."""

    def __init__(self, root_path: Path, frames_dir: Path | None, rel_dir: str | None, loaded, world, k0: int,
                 n_frames: int, clip_frames: int):
        from pxr import Usd, UsdGeom

        self.loaded, self.world, self.k0, self.n_frames, self.clip_frames = loaded, world, k0, n_frames, clip_frames
        self.frames_dir, self.rel_dir = frames_dir, rel_dir
        self.stage = Usd.Stage.CreateNew(str(root_path))
        st = self.stage
        UsdGeom.SetStageUpAxis(st, UsdGeom.Tokens.z)
        UsdGeom.SetStageMetersPerUnit(st, 0.01)
        fps = world.fps
        st.SetTimeCodesPerSecond(fps)
        st.SetFramesPerSecond(fps)
        st.SetStartTimeCode(k0)
        st.SetEndTimeCode(k0 + n_frames - 1)
        self.world_prim = UsdGeom.Xform.Define(st, "/World").GetPrim()
        st.SetDefaultPrim(self.world_prim)
        st.GetRootLayer().documentation = f"warpfly export of scene {loaded.scene.name!r} ({loaded.where})"
        self.material = self._material()
        self.clips: list[str] = []
        self.clip_starts: list[int] = []
        self._layer = None
        self.poses = InstancePoses(world)
        self._static()
        self._swarm()
        self._camera()

    # ------------------------------------------------------------------ what does not move
    def _material(self):
        from pxr import Sdf, UsdShade

        st = self.stage
        mat = UsdShade.Material.Define(st, "/World/Looks/VertexColor")
        surf = UsdShade.Shader.Define(st, "/World/Looks/VertexColor/PreviewSurface")
        surf.CreateIdAttr("UsdPreviewSurface")
        reader = UsdShade.Shader.Define(st, "/World/Looks/VertexColor/DisplayColor")
        reader.CreateIdAttr("UsdPrimvarReader_float3")
        reader.CreateInput("varname", Sdf.ValueTypeNames.String).Set("displayColor")
        reader.CreateOutput("result", Sdf.ValueTypeNames.Float3)
        surf.CreateInput("diffuseColor", Sdf.ValueTypeNames.Color3f).ConnectToSource(reader.ConnectableAPI(), "result")
        surf.CreateInput("roughness", Sdf.ValueTypeNames.Float).Set(0.8)
        mat.CreateSurfaceOutput().ConnectToSource(surf.ConnectableAPI(), "surface")
        return mat

    def _mesh(self, path: str, tm, transform: np.ndarray | None = None):
        from pxr import Gf, Sdf, UsdGeom, UsdShade, Vt

        m = UsdGeom.Mesh.Define(self.stage, path)
        v = np.asarray(tm.vertices, np.float32)
        faces = np.asarray(tm.faces, np.int32)
        m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(v))
        m.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
        m.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.ravel()))
        m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        m.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.repeat(np.asarray(tm.face_normals, np.float32), 3, axis=0)))
        m.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)  # flat shading, as pyrender draws them
        m.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([v.min(0), v.max(0)])))
        rgb = np.asarray(tm.visual.vertex_colors, np.float32)[:, :3] / 255.0
        pv = UsdGeom.PrimvarsAPI(m).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                  UsdGeom.Tokens.vertex)
        pv.Set(Vt.Vec3fArray.FromNumpy(rgb))
        UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(self.material)
        if transform is not None:
            m.AddTransformOp().Set(Gf.Matrix4d(transform.T.tolist()))
        return m

    def _static(self) -> None:
        from pxr import UsdGeom, Vt

        ground, solids, flowers = static_parts(self.loaded, self.world)
        self._mesh("/World/Ground", ground)
        for k, m in enumerate(solids):
            self._mesh(f"/World/Obstacles/obstacle_{k}", m)
        if not flowers:
            return
        inst = UsdGeom.PointInstancer.Define(self.stage, "/World/Flowers")
        protos, index, placements = [], [], []
        for j, (poses, near, _far, _size) in enumerate(flowers):
            protos.append(self._mesh(f"/World/Flowers/Prototypes/part_{j}", near).GetPath())
            index.append(np.full(len(poses), j, np.int32))
            placements.append(poses)
        t, q, s = decompose(np.concatenate(placements))
        inst.CreatePrototypesRel().SetTargets(protos)
        inst.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(np.concatenate(index)))
        inst.CreatePositionsAttr(Vt.Vec3fArray.FromNumpy(t.astype(np.float32)))
        inst.CreateOrientationsAttr(Vt.QuathArray.FromNumpy(q.astype(np.float16)))
        inst.CreateScalesAttr(Vt.Vec3fArray.FromNumpy(s.astype(np.float32)))

    def _swarm(self) -> None:
        from pxr import UsdGeom, Vt

        meshes = butterfly_meshes(self.world)
        self.instancers = []
        UsdGeom.Scope.Define(self.stage, "/World/Swarm")
        for name, k, row, n in self.poses.blocks:
            path = f"/World/Swarm/{_prim_name(name)}"
            inst = UsdGeom.PointInstancer.Define(self.stage, path)
            parts = [self._mesh(f"{path}/Prototypes/{part}", tm).GetPath()
                     for part, tm in zip(("body", "left_wing", "right_wing"), meshes[name])]
            inst.CreatePrototypesRel().SetTargets(parts)
            inst.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(np.repeat(np.arange(3, dtype=np.int32), n)))
            inst.CreatePositionsAttr()
            inst.CreateOrientationsAttr()
            inst.CreateExtentAttr()
            pad = 1.6 * self.world.swarm.species[k].wing_length_cm
            self.instancers.append((path, row, n, pad))

    def _camera(self) -> None:
        from pxr import Gf, UsdGeom

        from .render import camera as rc

        cam = self.loaded.scene.camera
        r = self.loaded.scene.render
        c = UsdGeom.Camera.Define(self.stage, "/World/Camera")
        lens = rc.lens(cam, r.width, r.height, self.loaded.scene.world.size_cm)
        c.CreateProjectionAttr(UsdGeom.Tokens.perspective)
        c.CreateVerticalApertureAttr(APERTURE_MM)
        c.CreateHorizontalApertureAttr(APERTURE_MM * r.width / r.height)
        c.CreateFocalLengthAttr(APERTURE_MM / (2.0 * math.tan(math.radians(cam.fov_deg) / 2.0)))
        c.CreateClippingRangeAttr(Gf.Vec2f(lens.znear, lens.zfar))
        self.cam_op = c.AddTransformOp()
        self.cam_animated = cam.mode != "fixed"
        # the renderer's camera: a flyby's default path time is the clip's, a follow camera lags on its springs
        self.camera = rc.make_camera(cam, self.world, r.seconds)
        if not self.cam_animated:
            self.cam_op.Set(Gf.Matrix4d(rc.camera_pose(cam, 0.0, self.world).T.tolist()))

    # ------------------------------------------------------------------ what moves
    def _target(self, k: int):
        """The layer frame ``k``'s samples go to (opening the next clip layer when the current one is full)."""
        from pxr import Sdf

        if self.frames_dir is None:
            return self.stage.GetRootLayer()
        j = (k - self.k0) // self.clip_frames
        if self._layer is None or j >= len(self.clips):
            self._close_clip()
            name = f"clip_{j:04d}.usdc"
            self._layer = Sdf.Layer.CreateNew(str(self.frames_dir / name))
            _declare(self._layer, self._varying())
            self.clips.append(f"./{self.rel_dir}/{name}")
            self.clip_starts.append(k)
        return self._layer

    def _varying(self) -> list[tuple[str, str, object]]:
        from pxr import Sdf

        out = []
        for path, *_ in self.instancers:
            out += [(path, "positions", Sdf.ValueTypeNames.Point3fArray),
                    (path, "orientations", Sdf.ValueTypeNames.QuathArray),
                    (path, "extent", Sdf.ValueTypeNames.Float3Array)]
        if self.cam_animated:
            out.append(("/World/Camera", self.cam_op.GetOpName(), Sdf.ValueTypeNames.Matrix4d))
        return out

    def frame(self, k: int) -> None:
        """Time samples of frame ``k`` (the world's current state) at time code k."""
        from pxr import Gf, Sdf, Vt

        layer = self._target(k)
        pos, rot, _ = self.poses.compute()
        for path, row, n, pad in self.instancers:
            p = pos[row:row + 3 * n]
            layer.SetTimeSample(Sdf.Path(f"{path}.positions"), k, Vt.Vec3fArray.FromNumpy(p))
            layer.SetTimeSample(Sdf.Path(f"{path}.orientations"), k,
                                Vt.QuathArray.FromNumpy(rot[row:row + 3 * n].astype(np.float16)))
            ext = np.stack([p.min(0) - pad, p.max(0) + pad]).astype(np.float32)
            layer.SetTimeSample(Sdf.Path(f"{path}.extent"), k, Vt.Vec3fArray.FromNumpy(ext))
        if self.cam_animated:
            pose = self.camera.pose(self.world)
            layer.SetTimeSample(Sdf.Path(f"/World/Camera.{self.cam_op.GetOpName()}"), k, Gf.Matrix4d(pose.T.tolist()))

    def _close_clip(self) -> None:
        if self._layer is not None:
            self._layer.Save()
            self._layer = None  # released: its samples leave memory

    def finish(self) -> None:
        from pxr import Sdf, Usd

        self._close_clip()
        if self.frames_dir is not None:
            manifest = Sdf.Layer.CreateNew(str(self.frames_dir / "manifest.usda"))
            _declare(manifest, self._varying())
            manifest.Save()
            clips = Usd.ClipsAPI(self.world_prim)
            clips.SetClipAssetPaths([Sdf.AssetPath(a) for a in self.clips])
            clips.SetClipPrimPath("/World")
            clips.SetClipActive([(float(t), float(j)) for j, t in enumerate(self.clip_starts)])
            k1 = self.k0 + self.n_frames - 1
            clips.SetClipTimes([(float(self.k0), float(self.k0))] + ([(float(k1), float(k1))] if k1 > self.k0 else []))
            clips.SetClipManifestAssetPath(Sdf.AssetPath(f"./{self.rel_dir}/manifest.usda"))
        self.stage.Save()


def _declare(layer, varying) -> None:
    """Attribute specs (no values) for the time-varying attributes, in a clip layer or the manifest."""
    from pxr import Sdf

    for path, name, type_name in varying:
        prim = Sdf.CreatePrimInLayer(layer, Sdf.Path(path))
        prim.specifier = Sdf.SpecifierOver
        if not prim.properties.get(name):
            Sdf.AttributeSpec(prim, name, type_name)


def _prim_name(name: str) -> str:
    """A valid USD prim name for a species name."""
    s = "".join(c if c.isalnum() or c == "_" else "_" for c in name)
    return s if s and not s[0].isdigit() else f"_{s}"


def require_usd() -> None:
    """A clear error when usd-core (the ``export`` extra) is not installed. Imports every USD module the export
    uses, before any output exists: USD loads its libraries' Python modules lazily at a module's first import, and
    a SIGTERM arriving inside that loader comes out as USD's own warning with a traceback."""
    try:
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdShade, Vt  # noqa: F401
    except ImportError:
        raise ConfigError("USD export needs usd-core: pip install \"warpfly[export]\"") from None


def check_usd_path(path, what: str = "--out") -> Path:
    return check_output_path(path, EXPORT_SUFFIXES, what)


FRAMES_MARKER = ".warpfly-frames"  # in every clip-layer folder an export makes: only those are ever removed


def is_frames_folder(folder: Path, out: Path) -> bool:
    """A clip-layer folder of an earlier export to ``out``: named ``OUT.frames.XXXXXXXX`` (8 hex digits), a real
    folder (not a link) holding warpfly's marker file. A user's ``OUT.frames.mine/`` is never one."""
    return (re.fullmatch(re.escape(f"{out.name}.frames.") + r"[0-9a-f]{8}", folder.name) is not None
            and folder.is_dir() and not folder.is_symlink() and (folder / FRAMES_MARKER).is_file())


def frame_bytes(n: int) -> int:
    """Bytes of time samples per frame for n butterflies (3 parts x (position + half quaternion))."""
    return 3 * n * (12 + 8) + 256


def export_usd(loaded, out, *, device: str = "cpu", frames: int | None = None, start_frame: int = 0, world=None,
               clip_frames: int | None = None, progress=None) -> dict:
    """Writes frames ``start_frame`` .. ``start_frame + frames - 1`` of ``loaded`` (default: the scene's clip) to
    ``out`` (.usd, .usda or .usdc), streaming; returns a summary (frames, clips, butterflies).

    Args:
        world: a :class:`~warpfly.world.World` (or :class:`~warpfly.replay.ReplayWorld`) at a frame <= start_frame
            (default: a new world of ``loaded``).
        clip_frames: frames per clip layer (default: as many as fit in ``CLIP_BYTES``; all of them: one file).
    """
    from .render.job import bring_to
    from .world import World, window_length

    out = check_output_path(out, USD_SUFFIXES, "--out")
    require_usd()
    n_frames = window_length(loaded.scene, frames, start_frame)
    if world is None:
        world = World(loaded, device=device, fps=loaded.scene.render.fps)
    per_clip = clip_frames or max(1, CLIP_BYTES // frame_bytes(world.n))
    single = per_clip >= n_frames
    tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
    rel = None if single else f"{out.name}.frames.{secrets.token_hex(4)}"
    try:
        if rel is not None:
            (tmp / rel).mkdir()
            (tmp / rel / FRAMES_MARKER).write_text(f"clip layers of {out.name}, written by warpfly export\n")
        w = _UsdWriter(tmp / out.name, None if single else tmp / rel, rel, loaded, world, start_frame, n_frames,
                       per_clip)
        bring_to(world, w.camera, start_frame)  # a follow camera sees every frame on the way, as a render's does
        for j in range(n_frames):
            if j:
                world.step_frame()
            signals.check()  # a signal whose Terminated a finalizer swallowed (warpfly.signals.check)
            w.frame(start_frame + j)
            if progress is not None:
                progress(1)
        w.finish()
        clips = len(w.clips)
        del w
        if rel is not None:
            os.replace(tmp / rel, out.parent / rel)
        try:
            publish(tmp / out.name, out)
        except BaseException:  # the new frames folder goes too: the older export keeps its own
            if rel is not None:
                shutil.rmtree(out.parent / rel, ignore_errors=True)
            raise
        for old in out.parent.glob(f"{glob.escape(out.name)}.frames.*"):  # an older export's frames, now unreferenced
            if old.name != rel and is_frames_folder(old, out):
                shutil.rmtree(old, ignore_errors=True)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return {"output": str(out), "frames": n_frames, "start_frame": start_frame, "clips": clips,
            "frames_folder": rel, "butterflies": world.n, "fps": world.fps}


# ---------------------------------------------------------------------- glTF binary, one frame
def export_glb(loaded, out, *, device: str = "cpu", frame: int = 0, world=None) -> dict:
    """Writes frame ``frame`` of ``loaded`` as a glTF binary (.glb): the same meshes, one node per butterfly part
    and flower part (shared meshes), metres and +Y up as glTF wants (a root node scales and turns the scene)."""
    import trimesh

    from .world import World

    out = check_output_path(out, GLB_SUFFIXES, "--out")
    if world is None:
        world = World(loaded, device=device, fps=loaded.scene.render.fps)
    world.advance_to(frame)
    sc = trimesh.Scene()
    root = "warpfly"  # under the base frame ("world"): it turns cm, Z up into m, Y up
    to_gltf = trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]) @ np.diag([0.01, 0.01, 0.01, 1.0])
    sc.graph.update(frame_from=sc.graph.base_frame, frame_to=root, matrix=to_gltf)
    ground, solids, flowers = static_parts(loaded, world)
    sc.add_geometry(ground, geom_name="ground", node_name="ground", parent_node_name=root)
    for k, m in enumerate(solids):
        sc.add_geometry(m, geom_name=f"obstacle_{k}", node_name=f"obstacle_{k}", parent_node_name=root)
    for j, (poses, near, _far, _size) in enumerate(flowers):
        sc.geometry[f"flower_part_{j}"] = near
        for i, m in enumerate(poses):
            sc.graph.update(frame_from=root, frame_to=f"flower_part_{j}_{i}", matrix=m, geometry=f"flower_part_{j}")
    poses = InstancePoses(world, matrices=True)
    _, _, mats = poses.compute()
    meshes = butterfly_meshes(world)
    for name, _k, row, n in poses.blocks:
        for p, (part, tm) in enumerate(zip(("body", "left_wing", "right_wing"), meshes[name])):
            geom = f"{name}_{part}"
            sc.geometry[geom] = tm
            for i in range(n):
                sc.graph.update(frame_from=root, frame_to=f"{name}_{i}_{part}",
                                matrix=np.asarray(mats[row + p * n + i], np.float64), geometry=geom)
    data = sc.export(file_type="glb")
    with atomic_output(out) as tmp:
        tmp.write_bytes(data)
    return {"output": str(out), "frames": 1, "start_frame": frame, "butterflies": world.n}
