"""Offscreen rendering with pyrender: instanced meshes whose instance buffers are rewritten every frame.

One instanced mesh per (species, part) and per (flower kind, colour); never one node per butterfly. Each frame
the Warp kernel :func:`warpfly.kernels.poses.butterfly_poses` turns the swarm state into column-major 4x4
matrices for every butterfly at once, and those are copied into the existing GL instance buffers
(``glBufferSubData``), not by re-creating meshes.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass, field

import numpy as np


def ensure_headless_gl() -> None:
    """Selects EGL (offscreen, no display needed) unless the user chose a platform; call before pyrender."""
    if "PYOPENGL_PLATFORM" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["PYOPENGL_PLATFORM"] = "egl"
    os.environ.setdefault("PYGLET_HEADLESS", "1")


ensure_headless_gl()

import pyrender  # noqa: E402
import trimesh  # noqa: E402
import warp as wp  # noqa: E402
from OpenGL import GL  # noqa: E402

from . import assets  # noqa: E402
from .kernels.poses import butterfly_poses  # noqa: E402
from .scene import Camera  # noqa: E402
from .world import World  # noqa: E402


def _read_color_only(self, scene, flags):
    """pyrender's framebuffer read without the depth image (read back and linearised in NumPy on every frame,
    which costs more than the drawing at 1080p); bound to a pyrender Renderer by SceneRenderer.draw."""
    width, height = self._main_fb_dims[0], self._main_fb_dims[1]
    GL.glFinish()  # the drawing is done here: what follows is the read-back alone (timed for the benchmarks)
    t0 = time.perf_counter()
    GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb_ms)
    GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._main_fb)
    GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
    GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb)
    buf = GL.glReadPixels(0, 0, width, height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
    self.warpfly_readback_s = getattr(self, "warpfly_readback_s", 0.0) + time.perf_counter() - t0
    return np.flip(np.frombuffer(buf, dtype=np.uint8).reshape((height, width, 3)), axis=0), None


def look_at(eye, target, up=(0.0, 0.0, 1.0)) -> np.ndarray:
    """Camera-to-world pose for pyrender (the camera looks along its -z, +y up)."""
    eye, target, up = (np.asarray(v, dtype=np.float64) for v in (eye, target, up))
    z = eye - target
    z /= np.linalg.norm(z)
    x = np.cross(up, z)
    if np.linalg.norm(x) < 1e-9:
        x = np.cross([0.0, 1.0, 0.0], z)
    x /= np.linalg.norm(x)
    y = np.cross(z, x)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, eye
    return m


def camera_pose(cam: Camera, t: float, world: World) -> np.ndarray:
    """The camera's pose at time t [s] for its mode: fixed, orbit (around look_at) or follow (a butterfly)."""
    if cam.mode == "fixed":
        return look_at(cam.position_cm, cam.look_at_cm)
    if cam.mode == "orbit":
        a = 2 * math.pi * t / cam.orbit_period_s - math.pi / 2
        c = np.asarray(cam.look_at_cm, dtype=np.float64)
        eye = c + np.array([cam.orbit_radius_cm * math.cos(a), cam.orbit_radius_cm * math.sin(a), 0.0])
        eye[2] = cam.orbit_height_cm
        return look_at(eye, c)
    i = cam.follow_index
    s = world.swarm.state
    p = s.pos[i : i + 1].numpy()[0].astype(np.float64)  # one butterfly, not the whole swarm, per frame
    yaw = float(s.yaw[i : i + 1].numpy()[0])
    back = np.array([-math.cos(yaw), -math.sin(yaw), 0.5])
    eye = p + cam.follow_distance_cm * back / np.linalg.norm(back)
    eye[2] = max(eye[2], 5.0)
    return look_at(eye, p)


@dataclass
class _Group:
    """The butterflies of one species: their indices and the three instanced meshes (body, left, right)."""

    count: int
    meshes: list = field(default_factory=list)  # body, left wing, right wing (pyrender.Mesh)
    members: object = None  # wp.array of butterfly indices
    host: list = field(default_factory=list)  # host pose arrays (count, 16)
    dev: list = field(default_factory=list)  # device pose arrays (the host ones on the CPU)
    gl: list = field(default_factory=list)  # wp.RegisteredGLBuffer per mesh (CUDA-OpenGL interop)


class SceneRenderer:
    """Draws a :class:`World` offscreen. ``draw()`` returns an (H, W, 3) uint8 frame.

    Args:
        world: the world to draw.
        width, height: frame size [px].
        camera: camera settings (default: the scene's).
    """

    def __init__(self, world: World, width: int, height: int, camera: Camera | None = None, shadows: bool = False,
                 use_interop: bool = True):
        self.world = world
        self.use_interop = use_interop
        self.interop_error = ""
        detail = world.loaded.scene.render.detail
        self.detail = ("low" if world.n > 20000 else "high") if detail == "auto" else detail
        self.width, self.height = width, height
        sc = world.loaded.scene
        self.camera = camera or sc.camera
        self.shadows = shadows
        self.scene = pyrender.Scene(bg_color=list(sc.world.sky_color) + [1.0], ambient_light=[0.45, 0.45, 0.45])
        self._build_static(world)
        self._build_butterflies(world)
        sx, sy, sz = sc.world.size_cm
        far = 4.0 * math.sqrt(sx * sx + sy * sy + sz * sz)
        self.cam = pyrender.PerspectiveCamera(yfov=math.radians(self.camera.fov_deg), znear=1.0, zfar=far,
                                              aspectRatio=width / height)
        self.cam_node = self.scene.add(self.cam, pose=camera_pose(self.camera, 0.0, world))
        sun = pyrender.DirectionalLight(color=[1.0, 0.97, 0.9], intensity=3.2)
        self.scene.add(sun, pose=look_at([300.0, -200.0, 800.0], [0.0, 0.0, 0.0]))
        self.renderer = pyrender.OffscreenRenderer(width, height)
        self.gl_renderer = ""
        self._uploaded = False

    # ------------------------------------------------------------------ building
    def _build_static(self, world: World) -> None:
        sc = world.loaded.scene
        sx, sy, _ = sc.world.size_cm
        ground = assets.ground_mesh(2.5 * sx, 2.5 * sy, sc.world.ground_color, seed=sc.flowers.seed)
        self.ground_node = self.scene.add(pyrender.Mesh.from_trimesh(ground, smooth=False))
        self.obstacle_nodes = []
        for ob in sc.behaviour.obstacles:
            if ob.shape == "sphere":
                m = trimesh.creation.icosphere(subdivisions=3, radius=ob.radius_cm)
                m.apply_translation(ob.center_cm)
                rgb = (0.52, 0.50, 0.47)
            else:
                m = trimesh.creation.cylinder(radius=ob.radius_cm, height=ob.height_cm, sections=24)
                m.apply_translation(np.asarray(ob.center_cm) + [0.0, 0.0, ob.height_cm / 2])
                rgb = (0.40, 0.28, 0.18)
            m.visual.vertex_colors = (np.array(rgb + (1.0,)) * 255).astype(np.uint8)
            self.obstacle_nodes.append(self.scene.add(pyrender.Mesh.from_trimesh(m)))
        fl = world.loaded.flowers
        self.flower_nodes = []
        n = len(fl["height"])
        if n == 0:
            return
        rng = np.random.default_rng(sc.flowers.seed + 1)
        spin = rng.uniform(0, 2 * math.pi, n)
        stems = np.tile(np.eye(4), (n, 1, 1))
        stems[:, 0, 3], stems[:, 1, 3] = fl["xy"][:, 0], fl["xy"][:, 1]
        stems[:, 2, 2] = fl["height"]
        self.flower_nodes.append(self.scene.add(pyrender.Mesh.from_trimesh(assets.stem_mesh(), poses=stems)))
        leaves = []
        for k, a in enumerate((spin, spin + math.pi)):
            rot = np.stack([trimesh.transformations.rotation_matrix(x, [0, 0, 1]) for x in a])
            rot[:, 0, 3], rot[:, 1, 3] = fl["xy"][:, 0], fl["xy"][:, 1]
            rot[:, 2, 3] = fl["height"] * (0.25 + 0.2 * k)
            leaves.append(rot)
        self.flower_nodes.append(self.scene.add(pyrender.Mesh.from_trimesh(assets.leaf_mesh(), poses=np.concatenate(leaves))))
        # heads: one instanced mesh per (kind, colour)
        keys = np.column_stack([fl["kind"], np.round(fl["color"], 3)])
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        for u, key in enumerate(uniq):
            sel = np.flatnonzero(inverse.ravel() == u)
            kind = assets.FLOWER_KINDS[int(key[0])]
            head = assets.flower_mesh(kind, tuple(key[1:4]))
            poses = np.stack([trimesh.transformations.rotation_matrix(spin[i], [0, 0, 1]) for i in sel])
            poses[:, 0, 3], poses[:, 1, 3], poses[:, 2, 3] = fl["xy"][sel, 0], fl["xy"][sel, 1], fl["height"][sel]
            self.flower_nodes.append(self.scene.add(pyrender.Mesh.from_trimesh(head, poses=poses)))

    def _build_butterflies(self, world: World) -> None:
        sw = world.swarm
        dev = sw.device
        sid = sw.species_id_np
        roots = np.array([[0.05 * sw.species[k].wing_length_cm, 0.06 * sw.species[k].wing_length_cm,
                           0.05 * sw.species[k].wing_length_cm] for k in sid], dtype=np.float32)
        self.root = wp.array(roots, dtype=wp.vec3, device=dev)
        self.on_cuda = wp.get_device(dev).is_cuda
        names = world.loaded.species_names
        self.groups: list[_Group] = []
        self.interop = False  # becomes True once the GL buffers are registered with CUDA
        for k, sp in enumerate(sw.species):
            members = np.flatnonzero(sid == k).astype(np.int32)
            g = _Group(len(members))
            self.groups.append(g)
            if not g.count:
                continue
            g.members = wp.array(members, dtype=int, device=dev)
            # host staging (CPU: the kernel writes here; CUDA: used for the first frame and as the fallback)
            g.host = [wp.zeros((g.count, 16), dtype=float, device="cpu") for _ in range(3)]
            g.dev = g.host if not self.on_cuda else [wp.zeros((g.count, 16), dtype=float, device=dev) for _ in range(3)]
            self._pose_group(g, g.dev)
            self._to_host(g)
            res = assets.WING_RES[self.detail]
            parts = [assets.body_mesh(sp, names[k], self.detail), assets.wing_mesh(sp, names[k], +1, res),
                     assets.wing_mesh(sp, names[k], -1, res)]
            for part, host in zip(parts, g.host):
                poses = host.numpy().reshape(g.count, 4, 4).transpose(0, 2, 1)
                mesh = pyrender.Mesh.from_trimesh(part, poses=poses, smooth=False)
                self.scene.add(mesh)
                g.meshes.append(mesh)

    def _pose_group(self, g: _Group, outs) -> None:
        s = self.world.swarm.state
        wp.launch(butterfly_poses, g.count, inputs=[s.pos, s.yaw, s.pitch, s.flap, s.feather, g.members, self.root],
                  outputs=list(outs), device=self.world.swarm.device)

    def _to_host(self, g: _Group) -> None:
        """The group's poses to its host arrays (nothing to do on the CPU, where they are the same memory)."""
        if self.on_cuda:
            for h, d in zip(g.host, g.dev):
                wp.copy(h, d)
            wp.synchronize_device(self.world.swarm.device)

    def _register_interop(self) -> None:
        """Registers every instance buffer with CUDA, so the pose kernel writes into GL memory directly."""
        try:
            for g in self.groups:
                if g.count:
                    g.gl = [wp.RegisteredGLBuffer(int(m.primitives[0]._buffers[1]), self.world.swarm.device,
                                                  flags=wp.RegisteredGLBuffer.WRITE_DISCARD) for m in g.meshes]
            self.interop = True
        except Exception as err:  # noqa: BLE001 (no CUDA-GL interop with this driver/context: use the host path)
            self.interop = False
            self.interop_error = f"{type(err).__name__}: {err}"

    def upload_poses(self) -> None:
        """Butterfly instance transforms into the existing GL buffers (no mesh is re-created): on CUDA written
        by the kernel into the mapped GL buffers; on the CPU computed into host arrays and copied."""
        if not self._uploaded:
            return  # the meshes were created with the current poses; their GL buffers appear at the first render
        for g in self.groups:
            if not g.count:
                continue
            if self.interop:
                arrays = [b.map(dtype=float, shape=(g.count, 16)) for b in g.gl]
                self._pose_group(g, arrays)
                for b in g.gl:
                    b.unmap()
                continue
            self._pose_group(g, g.dev)
            self._to_host(g)
            for mesh, host in zip(g.meshes, g.host):
                GL.glBindBuffer(GL.GL_ARRAY_BUFFER, mesh.primitives[0]._buffers[1])  # pyrender's instance buffer
                GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, g.count * 64, host.numpy())
        GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)

    def draw(self, flags: int | None = None, seg_node_map=None, *, upload: bool = True, color_only: bool = False):
        """Renders the current state: (colour (H, W, 3) uint8, depth (H, W) [cm] or None with ``color_only``);
        ``upload=False`` when :meth:`upload_poses` already ran for this frame."""
        self.renderer._platform.make_current()
        if upload:
            self.upload_poses()
        inner = self.renderer._renderer
        if color_only and inner is not None:
            inner._read_main_framebuffer = _read_color_only.__get__(inner)
        elif inner is not None and "_read_main_framebuffer" in vars(inner):
            del inner._read_main_framebuffer
        self.scene.set_pose(self.cam_node, camera_pose(self.camera, self.world.time, self.world))
        f = pyrender.RenderFlags.NONE if flags is None else flags
        if self.shadows:
            f |= pyrender.RenderFlags.SHADOWS_DIRECTIONAL
        out = self.renderer.render(self.scene, flags=f, seg_node_map=seg_node_map)
        if not self._uploaded:
            self._uploaded = True
            self.gl_renderer = GL.glGetString(GL.GL_RENDERER).decode(errors="replace")
            if self.on_cuda and self.use_interop:
                self._register_interop()
        return out

    def butterfly_nodes(self):
        return [self.scene.get_nodes(obj=m).pop() for g in self.groups for m in g.meshes]

    @property
    def readback_s(self) -> float:
        """Total time spent reading frames back (colour-only draws) [s]."""
        inner = self.renderer._renderer
        return getattr(inner, "warpfly_readback_s", 0.0) if inner is not None else 0.0

    def close(self) -> None:
        self.renderer.delete()


# ---------------------------------------------------------------------- the render job
@dataclass
class RenderTimes:
    """Wall time per stage, summed over the frames [s]."""

    simulation: float = 0.0
    poses: float = 0.0
    draw: float = 0.0  # drawing, up to the finished frame
    readback: float = 0.0  # colour buffer to the host
    encode: float = 0.0
    frames: int = 0

    def per_frame_ms(self) -> dict[str, float]:
        n = max(self.frames, 1)
        return {k: 1000.0 * getattr(self, k) / n for k in ("simulation", "poses", "draw", "readback", "encode")}


def render_job(loaded, out, *, device: str = "cpu", frames: int | None = None, quiet: bool = False,
               camera: Camera | None = None) -> dict:
    """Renders a validated scene to ``out`` (.mp4 or a PNG folder) with a JSON sidecar; returns the sidecar.

    Nothing appears under ``out`` unless the whole render succeeds.
    """
    import json
    import platform
    from importlib.metadata import version

    from tqdm import tqdm

    from .io import atomic_output
    from .video import FrameSink, check_output

    from pathlib import Path

    out = Path(out)
    kind = check_output(out)
    sc = loaded.scene
    r = sc.render
    n_frames = frames if frames is not None else max(1, round(r.seconds * r.fps))
    world = World(loaded, device=device, fps=r.fps)
    renderer = SceneRenderer(world, r.width, r.height, camera=camera, shadows=r.shadows)
    renderer.draw(upload=False, color_only=True)  # first draw: GL buffers, interop registration
    sink = FrameSink(out, r.width, r.height, r.fps)
    times = RenderTimes()
    bar = tqdm(total=n_frames, unit="frame", disable=quiet or not sys.stderr.isatty(), desc="warpfly render")
    try:
        for k in range(n_frames):
            if k > 0:
                t0 = time.perf_counter()
                world.step_frame()
                times.simulation += time.perf_counter() - t0
            t0 = time.perf_counter()
            renderer.renderer._platform.make_current()
            renderer.upload_poses()
            times.poses += time.perf_counter() - t0
            t0 = time.perf_counter()
            rb0 = renderer.readback_s
            color, _ = renderer.draw(upload=False, color_only=True)
            rb = renderer.readback_s - rb0
            times.draw += time.perf_counter() - t0 - rb
            times.readback += rb
            t0 = time.perf_counter()
            sink.write(color)
            times.encode += time.perf_counter() - t0
            times.frames += 1
            bar.update(1)
        bar.close()
        meta = {
            "scene": sc.model_dump(),
            "scene_file": loaded.where,
            "output": str(out),
            "format": kind,
            "frames": n_frames,
            "width": r.width,
            "height": r.height,
            "fps": r.fps,
            "butterflies": world.n,
            "flowers": int(len(loaded.flowers["height"])),
            "seed": sc.population.seed,
            "device": world.device,
            "gl_renderer": renderer.gl_renderer,
            "pose_upload": "cuda-gl-interop" if renderer.interop else "host-copy",
            "pose_upload_note": renderer.interop_error,
            "detail": renderer.detail,
            "simulated_seconds": world.time,
            "substeps_per_frame": world.substeps_per_frame,
            "versions": {p: version(p) for p in ("warpfly", "warp-lang", "pyrender-maintained", "trimesh", "PyOpenGL",
                                                  "imageio-ffmpeg", "numpy")},
            "python": platform.python_version(),
            "ms_per_frame": times.per_frame_ms(),
        }
        sink.commit()
        side = out.with_suffix(".json") if kind == "mp4" else out / "render.json"
        with atomic_output(side) as tmp:
            tmp.write_text(json.dumps(meta, indent=2))
        return meta
    except BaseException:
        bar.close()
        sink.abort()
        raise
    finally:
        renderer.close()
