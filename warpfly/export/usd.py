"""The USD writer of ``warpfly export`` (the layout: warpfly.export's docstring)."""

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

from .. import signals
from ..errors import ConfigError
from .. import outputs
from ..io import check_output_path, publish
from ..sinks import Sink
from . import look as xl
from ..render import look as lk
from ..render.look import Look
from .parts import InstancePoses, butterfly_meshes, decompose, static_parts

CLIP_BYTES = 64 << 20  # time samples per clip layer, at most about this many bytes
APERTURE_MM = 20.955  # the USD camera's vertical aperture (its default); the focal length gives the field of view


# ---------------------------------------------------------------------- USD
class _UsdWriter:
    """Authors the stage; per frame the time samples go to the root layer or to the current clip layer."""

    def __init__(self, root_path: Path, assets_dir: Path, rel_dir: str, loaded, world, k0: int, n_frames: int,
                 clip_frames: int, single: bool, f_stop: float = 0.0):
        from pxr import Usd, UsdGeom

        self.loaded, self.world, self.k0, self.n_frames, self.clip_frames = loaded, world, k0, n_frames, clip_frames
        self.assets_dir, self.rel_dir, self.f_stop = assets_dir, rel_dir, f_stop
        self.frames_dir = None if single else assets_dir  # the clip layers' folder (None: the root holds the samples)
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
        (assets_dir / xl.TEXTURES).mkdir()
        self.look = Look.from_world(loaded.scene.world)
        self.materials = {"vertex": xl.preview_surface(st, "/World/Looks/VertexColor"),
                          "plant": xl.preview_surface(st, "/World/Looks/Plant", roughness=0.6)}
        self.clips: list[str] = []
        self.clip_starts: list[int] = []
        self._layer = None
        self.poses = InstancePoses(world)
        self._static()
        self._swarm()
        self._camera()
        sky = self._image("sky.png", xl.sky_image(self.look))
        xl.lights(st, self.look, sky)

    # ------------------------------------------------------------------ what does not move
    def _image(self, name: str, image: np.ndarray) -> str:
        """Writes an image into the textures folder; returns its asset path (relative to the root layer)."""
        xl.write_png(self.assets_dir / xl.TEXTURES / name, image)
        return f"./{self.rel_dir}/{xl.TEXTURES}/{name}"

    def _mesh(self, path: str, tm, transform: np.ndarray | None = None, material=None, uv: np.ndarray | None = None):
        from pxr import Gf, Sdf, UsdGeom, UsdShade, Vt

        m = UsdGeom.Mesh.Define(self.stage, path)
        v = np.asarray(tm.vertices, np.float32)
        faces = np.asarray(tm.faces, np.int32)
        half = _one_side(v, faces)
        if half is not None:  # both windings of one sheet (assets.common.double_sided): one, marked double-sided
            v, faces = v[:half], faces[:len(faces) // 2]
            m.CreateDoubleSidedAttr(True)
            uv = None if uv is None else uv[:half]
        m.CreatePointsAttr(Vt.Vec3fArray.FromNumpy(v))
        m.CreateFaceVertexCountsAttr(Vt.IntArray.FromNumpy(np.full(len(faces), 3, np.int32)))
        m.CreateFaceVertexIndicesAttr(Vt.IntArray.FromNumpy(faces.ravel()))
        m.CreateSubdivisionSchemeAttr(UsdGeom.Tokens.none)
        if tm.metadata.get("smooth"):  # shaded with its vertex normals, as the renderer draws it (instances.soup)
            m.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.asarray(tm.vertex_normals, np.float32)[:len(v)]))
            m.SetNormalsInterpolation(UsdGeom.Tokens.vertex)
        else:
            normals = np.asarray(tm.face_normals, np.float32)[:len(faces)]
            m.CreateNormalsAttr(Vt.Vec3fArray.FromNumpy(np.repeat(normals, 3, axis=0)))
            m.SetNormalsInterpolation(UsdGeom.Tokens.faceVarying)  # flat shading, as pyrender draws them
        m.CreateExtentAttr(Vt.Vec3fArray.FromNumpy(np.stack([v.min(0), v.max(0)])))
        rgb = lk.linear(np.asarray(tm.visual.vertex_colors, np.float32)[:len(v), :3] / 255.0)  # USD colours are linear
        pv = UsdGeom.PrimvarsAPI(m).CreatePrimvar("displayColor", Sdf.ValueTypeNames.Color3fArray,
                                                  UsdGeom.Tokens.vertex)
        pv.Set(Vt.Vec3fArray.FromNumpy(rgb))
        if uv is not None:
            st = UsdGeom.PrimvarsAPI(m).CreatePrimvar("st", Sdf.ValueTypeNames.TexCoord2fArray, UsdGeom.Tokens.vertex)
            st.Set(Vt.Vec2fArray.FromNumpy(np.asarray(uv, np.float32)))
        UsdShade.MaterialBindingAPI.Apply(m.GetPrim()).Bind(material or self.materials["vertex"])
        if transform is not None:
            m.AddTransformOp().Set(Gf.Matrix4d(transform.T.tolist()))
        return m

    def _static(self) -> None:
        from pxr import UsdGeom, Vt

        ground, trees, solids, flowers, stems = static_parts(self.loaded, self.world)
        self._mesh("/World/Ground", ground)
        if trees is not None:
            self._mesh("/World/TreeLine", trees)
        if solids:
            UsdGeom.Scope.Define(self.stage, "/World/Obstacles")  # (typed: importers keep its children under /World)
        for k, m in enumerate(solids):
            self._mesh(f"/World/Obstacles/obstacle_{k}", m)
        if stems is not None:  # leaning stems, placed
            self._mesh("/World/Stems", stems, material=self.materials["plant"])
        if not flowers:
            return
        inst = UsdGeom.PointInstancer.Define(self.stage, "/World/Flowers")
        protos, index, placements = [], [], []
        for j, (poses, near) in enumerate(flowers):
            protos.append(self._mesh(f"/World/Flowers/Prototypes/part_{j}", near, material=self.materials["plant"])
                          .GetPath())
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
        textured = xl.wing_textures(self.world)
        self.instancers = []
        UsdGeom.Scope.Define(self.stage, "/World/Swarm")
        for name, k, row, n in self.poses.blocks:
            path = f"/World/Swarm/{_prim_name(name)}"
            inst = UsdGeom.PointInstancer.Define(self.stage, path)
            wing = textured[name]["left_wing"]  # (one texture for both sides: the right's is mirrored in y only)
            tex = self._image(f"wing_{_prim_name(name)}.png", wing.image)
            mat = xl.preview_surface(self.stage, f"/World/Looks/Wing_{_prim_name(name)}", texture=tex, roughness=0.6)
            parts = [self._mesh(f"{path}/Prototypes/body", meshes[name][0]).GetPath()]
            parts += [self._mesh(f"{path}/Prototypes/{part}", tm, material=mat, uv=textured[name][part].uv).GetPath()
                      for part, tm in zip(("left_wing", "right_wing"), meshes[name][1:])]
            inst.CreatePrototypesRel().SetTargets(parts)
            inst.CreateProtoIndicesAttr(Vt.IntArray.FromNumpy(np.repeat(np.arange(3, dtype=np.int32), n)))
            inst.CreatePositionsAttr()
            inst.CreateOrientationsAttr()
            inst.CreateExtentAttr()
            pad = 1.6 * self.world.swarm.species[k].wing_length_cm
            self.instancers.append((path, row, n, pad))

    def _camera(self) -> None:
        from pxr import Gf, UsdGeom

        from ..render import camera as rc

        cam = self.loaded.scene.camera
        r = self.loaded.scene.render
        c = UsdGeom.Camera.Define(self.stage, "/World/Camera")
        lens = rc.lens(cam, r.width, r.height, self.loaded.scene.world.size_cm)
        c.CreateProjectionAttr(UsdGeom.Tokens.perspective)
        c.CreateVerticalApertureAttr(APERTURE_MM)
        c.CreateHorizontalApertureAttr(APERTURE_MM * r.width / r.height)
        c.CreateFocalLengthAttr(APERTURE_MM / (2.0 * math.tan(math.radians(cam.fov_deg) / 2.0)))
        c.CreateClippingRangeAttr(Gf.Vec2f(lens.znear, lens.zfar))
        c.CreateFStopAttr(float(self.f_stop))  # 0: a pinhole, sharp everywhere (as pyrender draws)
        self.focus = c.CreateFocusDistanceAttr()
        self.cam_op = c.AddTransformOp()
        self.cam_animated = cam.mode != "fixed"
        self.focus_animated = cam.mode == "follow"  # (an orbit keeps its distance to the look-at point)
        # the renderer's camera: a flyby's default path time is the clip's, a follow camera lags on its springs
        self.camera = rc.make_camera(cam, self.world, r.seconds)
        if not self.cam_animated:
            self.cam_op.Set(Gf.Matrix4d(rc.camera_pose(cam, 0.0, self.world).T.tolist()))
        if not self.focus_animated:
            self.focus.Set(self._focus(rc.camera_pose(cam, 0.0, self.world)))

    def _focus(self, pose: np.ndarray) -> float:
        """The focus distance [cm] of a camera pose: to what the camera holds in focus (warpfly.export.look)."""
        cam = self.loaded.scene.camera
        target = xl.focus_target(cam, self.world)
        return float(cam.look_ahead_cm) if target is None else xl.focus_distance(pose, target)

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
        if self.focus_animated:
            out.append(("/World/Camera", "focusDistance", Sdf.ValueTypeNames.Float))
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
            if self.focus_animated:
                layer.SetTimeSample(Sdf.Path("/World/Camera.focusDistance"), k, self._focus(pose))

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


def _one_side(v: np.ndarray, faces: np.ndarray) -> int | None:
    """The number of vertices of one side if the mesh is a sheet with both windings (the second half of its vertices
    a copy of the first, its second half of faces the first reversed onto them), else None."""
    n, k = len(v) // 2, len(faces) // 2
    if len(v) % 2 or len(faces) % 2 or not n or not np.array_equal(v[:n], v[n:]):
        return None
    return n if np.array_equal(faces[k:], faces[:k, ::-1] + n) else None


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
        from pxr import Gf, Sdf, Usd, UsdGeom, UsdLux, UsdShade, Vt  # noqa: F401
    except ImportError:
        raise ConfigError("USD export needs usd-core: pip install \"warpfly[export]\"") from None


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
               clip_frames: int | None = None, progress=None, f_stop: float = 0.0,
               camera_state: dict | None = None) -> dict:
    """Writes frames ``start_frame`` .. ``start_frame + frames - 1`` of ``loaded`` (default: the scene's clip) to
    ``out`` (.usd, .usda or .usdc), streaming; returns a summary (frames, clips, butterflies).

    Args:
        world: a :class:`~warpfly.world.World` (or :class:`~warpfly.replay.ReplayWorld`) at a frame <= start_frame
            (default: a new world of ``loaded``).
        clip_frames: frames per clip layer (default: as many as fit in ``CLIP_BYTES``; all of them: one layer).
        f_stop: the camera's f-number (0: no depth of field), focused on what it looks at.
        camera_state: a follow camera's springs after frame ``start_frame - 1`` (as warpfly.render.job.bring_to).
    """
    from ..render.job import bring_to, camera_state_json
    from ..world import World, window_length

    out = check_output_path(out, outputs.suffixes("usd"), "--out")
    require_usd()
    n_frames = window_length(loaded.scene, frames, start_frame)
    if world is None:
        world = World(loaded, device=device, fps=loaded.scene.render.fps)
    with UsdSink(out, loaded=loaded, world=world, start_frame=start_frame, frames=n_frames, clip_frames=clip_frames,
                 f_stop=f_stop) as sink:
        bring_to(world, sink.camera, start_frame, camera_state)  # a follow camera sees the frames on the way
        for j in range(n_frames):
            if j:
                world.step_frame()
            sink.write(start_frame + j)
            if progress is not None:
                progress(1)
        cam_state = camera_state_json(sink.camera)
        sink.commit()
    return {"output": str(out), "frames": n_frames, "start_frame": start_frame, "clips": sink.clips,
            "frames_folder": sink.rel, "butterflies": world.n, "fps": world.fps, "simulated_seconds": world.time,
            "camera_state": cam_state}


class UsdSink(Sink):
    """A stage written through the sink protocol (warpfly.sinks): ``open`` makes the hidden folder beside the
    output holding the root layer and the frames folder (textures, clip layers) and authors what does not move;
    ``write(k)`` adds frame ``k``'s time samples (the world's current state); ``commit`` saves the layers, moves
    the frames folder and then the root layer into place and removes an older export's frames folder; ``abort``
    removes everything temporary. Made by warpfly.outputs.sink (the path checked there)."""

    kind = "usd"

    def __init__(self, path, *, loaded, world, frames: int, start_frame: int = 0, clip_frames: int | None = None,
                 f_stop: float = 0.0):
        self.path, self.loaded, self.world, self.f_stop = Path(path), loaded, world, f_stop
        self.k0, self.n_frames = start_frame, frames
        self.per_clip = clip_frames or max(1, CLIP_BYTES // frame_bytes(world.n))
        self.tmp: Path | None = None
        self.rel = f"{self.path.name}.frames.{secrets.token_hex(4)}"  # the textures, and the clip layers if more
        self._w: _UsdWriter | None = None
        self.clips = 0

    def open(self) -> UsdSink:
        if self.tmp is not None:
            return self
        out, rel = self.path, self.rel
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".partial", dir=out.parent))
        try:
            (self.tmp / rel).mkdir()
            (self.tmp / rel / FRAMES_MARKER).write_text(f"textures and clip layers of {out.name}, written by warpfly "
                                                        "export\n")
            self._w = _UsdWriter(self.tmp / out.name, self.tmp / rel, rel, self.loaded, self.world, self.k0,
                                 self.n_frames, self.per_clip, self.per_clip >= self.n_frames, self.f_stop)
        except BaseException:  # (a signal too)
            self.abort()
            raise
        return self

    @property
    def camera(self):
        """The renderer's camera the stage's camera follows (a follow camera's springs)."""
        return self.open()._w.camera

    def write(self, k: int) -> None:
        signals.check()  # a signal whose Terminated a finalizer swallowed (warpfly.signals.check)
        self.open()._w.frame(k)

    def commit(self, sidecar: str | None = None) -> Path:
        if sidecar is not None:
            raise ValueError(f"{self.path}: a stage has no sidecar")
        out, rel = self.path, self.rel
        try:
            self.open()._w.finish()
            self.clips = len(self._w.clips)
            self._w = None  # (the stage released before its files move)
            os.replace(self.tmp / rel, out.parent / rel)
            try:
                publish(self.tmp / out.name, out)
            except BaseException:  # the new frames folder goes too: the older export keeps its own
                shutil.rmtree(out.parent / rel, ignore_errors=True)
                raise
            for old in out.parent.glob(f"{glob.escape(out.name)}.frames.*"):  # an older export's, now unreferenced
                if old.name != rel and is_frames_folder(old, out):
                    shutil.rmtree(old, ignore_errors=True)
        finally:
            self.abort()
        return out

    def abort(self) -> None:
        self._w = None
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
