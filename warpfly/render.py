"""Offscreen rendering with pyrender: instanced meshes whose instance buffers are rewritten every frame.

One instanced mesh per (species, part, level of detail) and per (flower kind, colour, level); never one node per
butterfly. Each frame the Warp kernels of :mod:`warpfly.kernels.poses` cull against the view frustum, pick a
level of detail by projected size and write column-major 4x4 matrices for every visible butterfly at once into
the existing GL instance buffers (CUDA-OpenGL interop on CUDA, ``glBufferSubData`` on the CPU), never by
re-creating meshes.
"""

from __future__ import annotations

import math
import os
import sys
import time
from dataclasses import dataclass
from types import SimpleNamespace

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
from .kernels.poses import FAR_INSTANCED, FAR_MERGED, FAR_SPLAT, View, butterfly_instances, static_instances  # noqa: E402
from .kernels.splat import Raster, splat_butterflies, splat_static  # noqa: E402
from .scene import Camera  # noqa: E402
from .world import World  # noqa: E402


def _blit(self, depth: bool) -> None:
    """Resolves pyrender's multisampled framebuffer (colour, and depth if asked) into its read framebuffer."""
    width, height = self._main_fb_dims[0], self._main_fb_dims[1]
    GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb_ms)
    GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, self._main_fb)
    GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
    if depth:
        GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_DEPTH_BUFFER_BIT, GL.GL_NEAREST)
    GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, self._main_fb)


def linear_depth(window: np.ndarray, znear: float, zfar: float) -> np.ndarray:
    """GL window depth (bottom row first) -> distance along the view axis [cm], 0 where nothing was drawn
    (as pyrender returns it)."""
    d = np.flip(window, axis=0).astype(np.float32)
    empty = d == 1.0
    z = 2.0 * d - 1.0
    out = (2.0 * znear * zfar) / (zfar + znear - z * (zfar - znear))
    out[empty] = 0.0
    return out


def _read_color_only(self, scene, flags):
    """pyrender's framebuffer read without the depth image (read back and linearised in NumPy on every frame,
    which costs more than the drawing at 1080p); bound to a pyrender Renderer by SceneRenderer.draw."""
    width, height = self._main_fb_dims[0], self._main_fb_dims[1]
    GL.glFinish()  # the drawing is done here: what follows is the read-back alone (timed for the benchmarks)
    t0 = time.perf_counter()
    _blit(self, depth=False)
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


def _rot_z(angles: np.ndarray) -> np.ndarray:
    """(n, 4, 4) rotations about z by ``angles`` [rad]."""
    c, s = np.cos(angles), np.sin(angles)
    m = np.tile(np.eye(4), (len(angles), 1, 1))
    m[:, 0, 0], m[:, 0, 1], m[:, 1, 0], m[:, 1, 1] = c, -s, s, c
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


# Level of detail: projected size [px] at which a butterfly's wing length moves to the high / low mesh (below
# px_low: the far mesh, one quad per wing), and at which a flower's head diameter keeps its full mesh.
BUTTERFLY_PX = {"auto": (40.0, 6.0), "high": (0.0, 0.0), "low": (math.inf, 0.0)}
FLOWER_PX = 6.0
LEVEL_NAMES = ("high", "low", "far")
FAR_MODES = {"instanced": FAR_INSTANCED, "merged": FAR_MERGED, "splat": FAR_SPLAT}
SUN_FROM = (300.0, -200.0, 800.0)  # the directional light shines from here towards the origin
SUN_COLOR, SUN_INTENSITY, AMBIENT = (1.0, 0.97, 0.9), 3.2, 0.45
# Splatted triangles are shaded flat as pyrender's shader lights trimesh's vertex-coloured materials (metallic
# 0.2, roughness 0.8): ambient + intensity * (1 - metallic) * (1 - 0.04) / pi * max(n . l, 0), specular left out
SPLAT_DIFFUSE = SUN_INTENSITY * (1.0 - 0.2) * (1.0 - 0.04) / math.pi


def _soup(tm: trimesh.Trimesh, part=None):
    """A mesh as triangle soup, as pyrender lays out an unsmoothed mesh: position, face normal, colour (RGBA in
    [0, 1]) per vertex, and the part (0 body, 1 left wing, 2 right wing; 0 for one-part meshes) per vertex."""
    t_pos = tm.vertices[tm.faces].reshape(-1, 3).astype(np.float32)
    t_nrm = np.repeat(tm.face_normals, 3, axis=0).astype(np.float32)
    t_col = (np.asarray(tm.visual.vertex_colors)[tm.faces].reshape(-1, 4) / 255.0).astype(np.float32)
    t_part = np.repeat(np.zeros(len(tm.faces), np.int32) if part is None else np.asarray(part, np.int32), 3)
    return t_pos, t_nrm, t_col, t_part


@dataclass
class _Batch:
    """One mesh drawn with a varying number of instances. Instanced (near levels): pyrender draws
    ``len(primitive.poses)`` instances, so ``full[:count]`` (a view of the capacity-sized array the GL buffer was
    made from) sets the count. Merged (far level): one non-instanced mesh of ``capacity`` copies of a template
    of ``nv`` vertices whose positions and normals the kernel writes; ``positions[:count * nv]`` sets the count."""

    mesh: object  # pyrender.Mesh
    capacity: int
    nv: int = 0  # merged: template vertices per instance (0: instanced)
    host: object = None  # wp.array (rows, width) on the CPU: staging for the host path
    dev: object = None  # wp.array the kernel writes on the host path (the host one on the CPU)
    gl: object = None  # wp.RegisteredGLBuffer (CUDA-OpenGL interop)
    full: object = None  # the primitive's capacity-sized pose (instanced) or position (merged) array
    count: int = 0
    node: object = None
    template: tuple = ()  # merged: (t_pos, t_nrm, t_part) device arrays
    counter: int = 0  # its level's entry of SceneRenderer.counts (set by SceneRenderer._family)

    splat = False

    @property
    def merged(self) -> bool:
        return self.nv > 0

    @property
    def buffer_id(self) -> int:
        return int(self.mesh.primitives[0]._buffers[0 if self.merged else 1])  # vertex / instance buffer

    @property
    def shape(self) -> tuple[int, int]:
        return (self.capacity * self.nv, 10) if self.merged else (self.capacity, 16)

    def rows(self, count: int) -> int:
        return count * self.nv if self.merged else count

    def set_count(self, count: int) -> None:
        self.count = count
        self.mesh.is_visible = count > 0  # pyrender skips it: no per-primitive Python and GL state work for nothing
        prim = self.mesh.primitives[0]
        if self.merged:
            prim._positions = self.full[:count * self.nv]  # glDrawArrays(len(positions))
        else:
            prim._poses = self.full[:count]  # glDrawElementsInstanced(..., len(poses))


@dataclass
class _Splat:
    """A far level drawn by kernels/splat.py: the far instances' indices (written by the pose kernels) and the
    far template (triangle soup: positions, normals, colours, part per vertex) the splat kernel rasterises."""

    ids: object  # wp.array(int) of capacity
    template: tuple  # (t_pos, t_nrm, t_col, t_part) device arrays
    count: int = 0
    counter: int = 0  # its level's entry of SceneRenderer.counts
    splat = True
    merged = False

    def set_count(self, count: int) -> None:
        self.count = count


@dataclass
class _Family:
    """Instances that share one placement and choose a level per frame: the butterflies of one species
    (levels high / low / far x parts body / left wing / right wing) or one static mesh (levels near / far)."""

    levels: list  # per level: list of _Batch (parts), or None where the level is not drawn
    count_at: int  # first entry of this family's counters
    members: object = None  # butterflies: wp.array of indices
    poses: object = None  # static: wp.array(mat44) of the fixed transforms
    radius: float = 0.0  # bounding sphere [cm] (static: before the instance's scale)
    size: float = 0.0  # projected size that picks the level [cm]

    @property
    def n(self) -> int:
        return (self.members if self.members is not None else self.poses).shape[0]


class SceneRenderer:
    """Draws a :class:`World` offscreen. ``draw()`` returns an (H, W, 3) uint8 frame.

    Every frame the Warp kernels in :mod:`warpfly.kernels.poses` cull the butterflies and flowers against the
    view frustum and sort the visible ones into levels of detail by projected size, writing their instance
    transforms into the GL buffers of each level (CUDA: straight into GL memory; CPU: host arrays and
    ``glBufferSubData``); each level's mesh is drawn with that many instances.

    Args:
        world: the world to draw.
        width, height: frame size [px].
        camera: camera settings (default: the scene's).
    """

    def __init__(self, world: World, width: int, height: int, camera: Camera | None = None, shadows: bool = False,
                 use_interop: bool = True, far: str | None = None):
        self.world = world
        self.use_interop = use_interop
        self.interop_error = ""
        self.detail = world.loaded.scene.render.detail
        self.samples = world.loaded.scene.render.samples
        self.width, self.height = width, height
        sc = world.loaded.scene
        self.camera = camera or sc.camera
        self.shadows = shadows
        self.device = world.swarm.device
        self.on_cuda = wp.get_device(self.device).is_cuda
        # how the far level is drawn: "splat" (rasterised by a Warp kernel into GL's frame; default on CUDA, where
        # GL's few graphics units spend most of a large frame on sub-pixel triangles), "merged" (one GL mesh whose
        # vertices the kernel writes) or "instanced" like the near levels (default on the CPU)
        far = far or world.loaded.scene.render.far
        if far == "auto":
            far = "splat" if self.on_cuda else "instanced"
        if far not in FAR_MODES:
            raise ValueError(f"far: expected one of {', '.join(FAR_MODES)} or 'auto', got {far!r}")
        self.far = far
        self.far_mode = FAR_MODES[far]
        self.scene = pyrender.Scene(bg_color=list(sc.world.sky_color) + [1.0], ambient_light=[AMBIENT] * 3)
        self.families: list[_Family] = []
        self.batches: list[_Batch] = []
        self._n_counts = 0
        self.flower_nodes = []
        self._build_static(world)
        self._build_butterflies(world)
        # the families whose far level kernels/splat.py draws (none with detail high / low)
        self.splat_families = [(f, f.levels[-1][0]) for f in self.families if f.levels[-1] and f.levels[-1][0].splat]
        self.counts = wp.zeros(max(self._n_counts, 1), dtype=int, device=self.device)
        self.counts_host = wp.zeros(max(self._n_counts, 1), dtype=int, device="cpu", pinned=self.on_cuda)
        self.view = View()
        self.view.planes = wp.zeros(6, dtype=wp.vec4, device=self.device)
        self.view.counts = self.counts
        sx, sy, sz = sc.world.size_cm
        far = 4.0 * math.sqrt(sx * sx + sy * sy + sz * sz)
        self.cam = pyrender.PerspectiveCamera(yfov=math.radians(self.camera.fov_deg), znear=1.0, zfar=far,
                                              aspectRatio=width / height)
        self.view.focal_px = 0.5 * height / math.tan(0.5 * math.radians(self.camera.fov_deg))
        self.cam_node = self.scene.add(self.cam, pose=camera_pose(self.camera, 0.0, world))
        sun = pyrender.DirectionalLight(color=list(SUN_COLOR), intensity=SUN_INTENSITY)
        self.scene.add(sun, pose=look_at(SUN_FROM, [0.0, 0.0, 0.0]))
        self.renderer = pyrender.OffscreenRenderer(width, height)
        self.gl_renderer = ""
        self.interop = False  # becomes True once the GL buffers are registered with CUDA
        self._gl_ready = False
        self._static_view = None  # camera pose the static instances were last culled for
        self.splat_s = 0.0  # time in the splat kernels (far level) [s]
        self.readback_interop = False  # the splatted frame read into GL pixel buffers mapped into CUDA
        self._frame = None  # splat: (colour, depth, zbuf, host colour) arrays, made on the first read

    # ------------------------------------------------------------------ building
    def _batch(self, tm: trimesh.Trimesh, capacity: int) -> _Batch:
        full = np.zeros((capacity, 4, 4), dtype=np.float32)
        mesh = pyrender.Mesh.from_trimesh(tm, poses=full, smooth=False)
        return self._add_batch(_Batch(mesh, capacity, full=mesh.primitives[0].poses))

    def _merged(self, tm: trimesh.Trimesh, capacity: int, part=None) -> _Batch:
        """``capacity`` copies of ``tm`` as one non-instanced mesh (triangle soup, as pyrender lays out an unsmoothed
        mesh: position, normal, colour per vertex); ``part`` per face picks the matrix (butterflies: 0 body, 1 left
        wing, 2 right wing)."""
        t_pos, t_nrm, t_col, t_part = _soup(tm, part)
        nv = len(t_pos)
        material = pyrender.Mesh.from_trimesh(tm, smooth=False).primitives[0].material  # as the other levels
        positions = np.zeros((capacity * nv, 3), np.float32)  # nothing drawn until the kernel writes them
        prim = pyrender.Primitive(positions=positions, normals=np.tile(t_nrm, (capacity, 1)),
                                  color_0=np.tile(t_col, (capacity, 1)), material=material)
        mesh = pyrender.Mesh([prim])
        b = _Batch(mesh, capacity, nv=nv, full=prim.positions)
        b.template = tuple(wp.array(x, dtype=t, device=self.device) for x, t in ((t_pos, wp.vec3), (t_nrm, wp.vec3),
                                                                                    (t_part, int)))
        return self._add_batch(b)

    def _far_level(self, tm: trimesh.Trimesh, capacity: int, part=None):
        """The far level of a family as this renderer draws it (see ``far``)."""
        if self.far == "instanced":
            return self._batch(tm, capacity)
        if self.far == "merged":
            return self._merged(tm, capacity, part)
        t_pos, t_nrm, t_col, t_part = _soup(tm, part)
        arrays = [wp.array(x, dtype=t, device=self.device) for x, t in ((t_pos, wp.vec3), (t_nrm, wp.vec3),
                                                                        (t_col[:, :3], wp.vec3), (t_part, int))]
        return _Splat(wp.zeros(capacity, dtype=int, device=self.device), tuple(arrays))

    def _add_batch(self, b: _Batch) -> _Batch:
        if not self.on_cuda:
            self._staging(b)
        b.node = self.scene.add(b.mesh)
        self.batches.append(b)
        return b

    def _staging(self, b: _Batch) -> None:
        """Host staging (and on CUDA a device array for the kernel) for the host-copy upload path. On CUDA they are
        made only if CUDA-OpenGL interop is unavailable: at 1e6 butterflies they would take gigabytes."""
        if b.host is not None:
            return
        host = np.zeros(b.shape, np.float32)
        if b.merged:  # the vertex buffer is uploaded whole: normals and colours as pyrender laid them out
            prim = b.mesh.primitives[0]
            host[:, 3:6] = prim.normals
            host[:, 6:10] = prim.color_0
        b.host = wp.array(host, dtype=float, device="cpu", pinned=self.on_cuda)
        b.dev = wp.array(b.host, device=self.device) if self.on_cuda else b.host

    def _family(self, levels, **kw) -> _Family:
        fam = _Family(levels, self._n_counts, **kw)
        for k, lv in enumerate(levels):
            for b in lv or ():
                b.counter = fam.count_at + k
        self._n_counts += len(levels)
        self.families.append(fam)
        return fam

    def _static(self, poses: np.ndarray, near: trimesh.Trimesh, far: trimesh.Trimesh | None, size: float) -> None:
        """A flower part (fixed (n, 4, 4) transforms) with its near mesh and optional far mesh."""
        n = len(poses)
        radius = float(np.linalg.norm(near.vertices, axis=1).max())
        nb = self._batch(near, n)
        fb = None if far is None else self._far_level(far, n)
        self.flower_nodes += [b.node for b in (nb, fb) if b is not None and not b.splat]
        self._family([[nb], [fb] if fb else None], poses=wp.array(poses.astype(np.float32), dtype=wp.mat44,
                     device=self.device), radius=radius, size=size)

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
        n = len(fl["height"])
        if n == 0:
            return
        rng = np.random.default_rng(sc.flowers.seed + 1)
        spin = rng.uniform(0, 2 * math.pi, n)
        stems = np.tile(np.eye(4), (n, 1, 1))
        stems[:, 0, 3], stems[:, 1, 3] = fl["xy"][:, 0], fl["xy"][:, 1]
        stems[:, 2, 2] = fl["height"]
        self._static(stems, assets.stem_mesh(), assets.stem_mesh(3), size=8.0)
        leaves = []
        for k, a in enumerate((spin, spin + math.pi)):
            rot = _rot_z(a)
            rot[:, 0, 3], rot[:, 1, 3] = fl["xy"][:, 0], fl["xy"][:, 1]
            rot[:, 2, 3] = fl["height"] * (0.25 + 0.2 * k)
            leaves.append(rot)
        self._static(np.concatenate(leaves), assets.leaf_mesh(), None, size=8.0)  # leaves: near level only
        # heads: one instanced mesh per (kind, colour) and level
        keys = np.column_stack([fl["kind"], np.round(fl["color"], 3)])
        uniq, inverse = np.unique(keys, axis=0, return_inverse=True)
        for u, key in enumerate(uniq):
            sel = np.flatnonzero(inverse.ravel() == u)
            kind = assets.FLOWER_KINDS[int(key[0])]
            poses = _rot_z(spin[sel])
            poses[:, 0, 3], poses[:, 1, 3], poses[:, 2, 3] = fl["xy"][sel, 0], fl["xy"][sel, 1], fl["height"][sel]
            color = tuple(key[1:4])
            self._static(poses, assets.flower_mesh(kind, color), assets.flower_far_mesh(kind, color),
                         size=2.0 * assets.FLOWER_GEOMETRY[kind].head_radius)

    def _build_butterflies(self, world: World) -> None:
        sw = world.swarm
        sid = sw.species_id_np
        roots = np.array([[0.05 * sw.species[k].wing_length_cm, 0.06 * sw.species[k].wing_length_cm,
                           0.05 * sw.species[k].wing_length_cm] for k in sid], dtype=np.float32)
        self.root = wp.array(roots, dtype=wp.vec3, device=self.device)
        names = world.loaded.species_names
        used = {"auto": (True, True, True), "high": (True, False, False), "low": (False, True, False)}[self.detail]
        self.butterfly_batches = []
        for k, sp in enumerate(sw.species):
            members = np.flatnonzero(sid == k).astype(np.int32)
            if not len(members):
                continue
            levels = []
            for lvl, on in zip(assets.LEVELS, used):
                if not on:
                    levels.append(None)
                    continue
                res = assets.WING_RES[lvl]
                parts = [assets.body_mesh(sp, names[k], lvl), assets.wing_mesh(sp, names[k], +1, res),
                         assets.wing_mesh(sp, names[k], -1, res)]
                if lvl == "far" and self.far != "instanced":  # one template: body and wings, faces tagged by part
                    tag = np.concatenate([np.full(len(tm.faces), j) for j, tm in enumerate(parts)])
                    levels.append([self._far_level(trimesh.util.concatenate(parts), len(members), part=tag)])
                else:
                    levels.append([self._batch(tm, len(members)) for tm in parts])
                self.butterfly_batches += [b for b in levels[-1] if not b.splat]
            self._family(levels, members=wp.array(members, dtype=int, device=self.device),
                         radius=1.6 * sp.wing_length_cm, size=sp.wing_length_cm)

    # ------------------------------------------------------------------ per frame
    def _ensure_gl(self) -> None:
        """The first render creates pyrender's GL buffers (its image is discarded); then they can be
        registered with CUDA and written every frame."""
        if self._gl_ready:
            return
        self.renderer._platform.make_current()
        # pyrender creates its framebuffers in this first render with 4x multisampling hard-coded: ask for ours;
        # and for the splat, whose kernels read the depth buffer every frame, a float depth buffer (reading a
        # 24-bit one as floats took 6.6 ms per 1080p frame on an H100, a conversion off the fast path)
        create_ms, create = pyrender.renderer.glRenderbufferStorageMultisample, pyrender.renderer.glRenderbufferStorage
        depth_fmt = lambda fmt: GL.GL_DEPTH_COMPONENT32F if self.far == "splat" and fmt == GL.GL_DEPTH_COMPONENT24 else fmt  # noqa: E731
        pyrender.renderer.glRenderbufferStorageMultisample = lambda target, _samples, fmt, w, h: create_ms(
            target, self.samples, depth_fmt(fmt), w, h)
        pyrender.renderer.glRenderbufferStorage = lambda target, fmt, w, h: create(target, depth_fmt(fmt), w, h)
        try:
            self.renderer.render(self.scene, flags=pyrender.RenderFlags.NONE)
        finally:
            pyrender.renderer.glRenderbufferStorageMultisample = create_ms
            pyrender.renderer.glRenderbufferStorage = create
        self._gl_ready = True
        self.gl_renderer = GL.glGetString(GL.GL_RENDERER).decode(errors="replace")
        if self.on_cuda and self.use_interop:
            try:
                for b in self.batches:  # merged meshes keep their colours: their buffers are not discarded
                    flags = wp.RegisteredGLBuffer.NONE if b.merged else wp.RegisteredGLBuffer.WRITE_DISCARD
                    b.gl = wp.RegisteredGLBuffer(b.buffer_id, self.device, flags=flags)
                self.interop = True
            except Exception as err:  # noqa: BLE001 (no CUDA-GL interop with this driver/context: use the host path)
                self.interop = False
                self.interop_error = f"{type(err).__name__}: {err}"

    def _view(self, pose: np.ndarray) -> None:
        """The view frustum's six planes (inward normals, world frame) and the eye, from the camera pose."""
        m = self.cam.get_projection_matrix(self.width, self.height) @ np.linalg.inv(pose)
        planes = np.array([m[3] + m[0], m[3] - m[0], m[3] + m[1], m[3] - m[1], m[3] + m[2], m[3] - m[2]])
        planes /= np.linalg.norm(planes[:, :3], axis=1, keepdims=True)
        self.view.planes.assign(planes.astype(np.float32))
        self._view_proj = m.astype(np.float32)
        self.view.eye = wp.vec3(*pose[:3, 3].astype(np.float32))

    def upload_poses(self) -> None:
        """Camera, culling, levels of detail and instance transforms for the current state, into the existing
        GL buffers (no mesh is re-created): on CUDA written by the kernels into the mapped GL buffers; on the CPU
        computed into host arrays and copied. Static instances are re-culled only when the camera moved."""
        self._ensure_gl()
        self.renderer._platform.make_current()
        pose = camera_pose(self.camera, self.world.time, self.world)
        self.scene.set_pose(self.cam_node, pose)
        static = self._static_view is None or not np.array_equal(pose, self._static_view)
        self._view(pose)
        todo = [f for f in self.families if f.members is not None or static]
        batches = [b for f in todo for lv in f.levels if lv for b in lv if not b.splat]
        if self.interop:
            # count first, then map only the GL buffers that will be written (every map / unmap synchronises with
            # GL, and an overview leaves most levels empty)
            self._cull(todo, static, {}, count_only=True)
            wp.copy(self.counts_host, self.counts)
            wp.synchronize_device(self.device)
            counts = self.counts_host.numpy()
            batches = [b for b in batches if counts[b.counter] > 0]
            outs = {id(b): b.gl.map(dtype=float, shape=b.shape) for b in batches}
        else:
            for b in batches:
                self._staging(b)
            outs = {id(b): b.dev for b in batches}
        self._cull(todo, static, outs, count_only=False)
        if self.interop:
            for b in batches:
                b.gl.unmap()
        wp.copy(self.counts_host, self.counts)
        wp.synchronize_device(self.device)
        counts = self.counts_host.numpy()
        for f in self.families:
            for k, lv in enumerate(f.levels):
                for b in lv or ():
                    b.set_count(int(counts[f.count_at + k]))
        if not self.interop:
            for b in batches:
                if b.count:
                    n = b.rows(b.count)
                    if self.on_cuda:
                        wp.copy(b.host, b.dev, count=n * b.shape[1])
                    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, b.buffer_id)
                    GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, n * b.shape[1] * 4, b.host.numpy()[:n])
            GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)
        if static:
            self._static_view = pose

    def _cull(self, todo, static: bool, outs: dict, count_only: bool) -> None:
        """The pose kernels for the families in ``todo``: culling, levels, and (unless ``count_only``) the instance
        data into ``outs`` (per batch: the mapped GL buffer or the staging array; a batch not in ``outs`` gets a
        placeholder: it has no instance this frame)."""
        if static:
            self.counts.zero_()
        else:  # keep the static families' counts from the last culling
            for f in todo:
                self.counts[f.count_at:f.count_at + len(f.levels)].zero_()
        s = self.world.swarm.state
        px_high, px_low = BUTTERFLY_PX[self.detail]
        out = lambda b, width: outs.get(id(b), self._dummy(width))  # noqa: E731
        for f in todo:
            if f.members is not None:
                far = f.levels[2][0] if f.levels[2] else None
                merged = far if far is not None and far.merged else None
                inst = [lv if lv and not lv[0].merged and not lv[0].splat else None for lv in f.levels]
                arrays = [out(b, 16) if lv else self._dummy(16) for lv in inst for b in (lv or [None] * 3)]
                tmpl = merged.template if merged else self._dummy_template()
                wp.launch(butterfly_instances, f.n, inputs=[s.pos, s.yaw, s.pitch, s.flap, s.feather, f.members,
                          self.root, f.size, f.radius, self.view, px_high, px_low, f.count_at, *tmpl[:3]],
                          outputs=arrays + [out(merged, 10) if merged else self._dummy(10), self._far_ids(far),
                                            self.far_mode, int(count_only)], device=self.device)
            else:
                far = f.levels[1][0] if f.levels[1] else None
                tmpl = far.template if far and far.merged else self._dummy_template()
                wp.launch(static_instances, f.n, inputs=[f.poses, f.radius, f.size, self.view, math.inf, FLOWER_PX,
                          f.count_at], outputs=[out(f.levels[0][0], 16), tmpl[0], tmpl[1],
                          out(far, 10) if far is not None and not far.splat else self._dummy(10),
                          self._far_ids(far), int(far is not None), self.far_mode, int(count_only)],
                          device=self.device)

    def _dummy(self, width: int):
        """A one-row output for a level that is not drawn (its kernel branch never runs)."""
        key = f"_dummy_{width}"
        if getattr(self, key, None) is None:
            setattr(self, key, wp.zeros((1, width), dtype=float, device=self.device))
        return getattr(self, key)

    def _far_ids(self, far):
        """The far level's index list (splat), else a one-entry placeholder."""
        if far is not None and far.splat:
            return far.ids
        if getattr(self, "_no_ids", None) is None:
            self._no_ids = wp.zeros(1, dtype=int, device=self.device)
        return self._no_ids

    def _dummy_template(self):
        if getattr(self, "_no_template", None) is None:
            self._no_template = (wp.zeros(1, dtype=wp.vec3, device=self.device),
                                 wp.zeros(1, dtype=wp.vec3, device=self.device), wp.zeros(1, dtype=int, device=self.device))
        return self._no_template

    def drawn(self) -> dict:
        """Instances drawn in the last frame: butterflies per level, flower parts near / far."""
        out = {"butterflies": dict.fromkeys(LEVEL_NAMES, 0), "flower_parts": {"near": 0, "far": 0}}
        for f in self.families:
            for k, lv in enumerate(f.levels):
                if not lv:
                    continue
                if f.members is not None:
                    out["butterflies"][LEVEL_NAMES[k]] += lv[0].count
                else:
                    out["flower_parts"][("near", "far")[k]] += lv[0].count
        out["butterflies"]["culled"] = self.world.n - sum(out["butterflies"].values())
        return out

    def draw(self, flags: int | None = None, seg_node_map=None, *, upload: bool = True, color_only: bool = False):
        """Renders the current state: (colour (H, W, 3) uint8, depth (H, W) [cm] or None with ``color_only``);
        ``upload=False`` when :meth:`upload_poses` already ran for this frame."""
        if upload or not self._gl_ready:
            self.upload_poses()
        self.renderer._platform.make_current()
        inner = self.renderer._renderer
        f = pyrender.RenderFlags.NONE if flags is None else flags
        special = pyrender.RenderFlags.SEG | pyrender.RenderFlags.DEPTH_ONLY | pyrender.RenderFlags.RGBA
        if self.splat_families and not f & special:  # segmentation shows GL's meshes only (no splatted level)
            inner._read_main_framebuffer = lambda scene, fl: self._read_splat(inner, color_only)
        elif color_only:
            inner._read_main_framebuffer = _read_color_only.__get__(inner)
        elif "_read_main_framebuffer" in vars(inner):
            del inner._read_main_framebuffer
        if self.shadows:
            f |= pyrender.RenderFlags.SHADOWS_DIRECTIONAL
        return self.renderer.render(self.scene, flags=f, seg_node_map=seg_node_map)

    # ------------------------------------------------------------------ the splatted far level
    def _splat_frame(self) -> SimpleNamespace:
        """The arrays a splatted frame is composed in, made on the first read: on CUDA with interop two GL
        pixel-buffer objects (colour, depth) registered with CUDA, so the frame never leaves the GPU before the
        final copy to the host; otherwise host arrays (and on CUDA device copies)."""
        if self._frame is not None:
            return self._frame
        h, w, dev = self.height, self.width, self.device
        fr = SimpleNamespace(pbo=None, pbo_gl=None)
        fr.host_color = wp.zeros((h, w, 3), dtype=wp.uint8, device="cpu", pinned=self.on_cuda)
        fr.host_depth = wp.zeros((h, w), dtype=float, device="cpu", pinned=self.on_cuda)
        fr.zbuf = wp.zeros((h, w), dtype=float, device=dev)
        fr.raster = r = Raster()  # what stays the same from frame to frame; the arrays and camera are set per frame
        r.width, r.height = w, h
        sun = np.asarray(SUN_FROM, dtype=np.float32)
        r.light = wp.vec3(*(sun / np.linalg.norm(sun)))
        r.light_color = wp.vec3(*SUN_COLOR)
        r.ambient, r.diffuse = AMBIENT, SPLAT_DIFFUSE
        if self.on_cuda:
            fr.color = wp.zeros((h, w, 3), dtype=wp.uint8, device=dev)
            fr.depth = wp.zeros((h, w), dtype=float, device=dev)
        else:
            fr.color, fr.depth = fr.host_color, fr.host_depth
        if self.on_cuda and self.use_interop:
            try:
                ids = [int(b) for b in np.atleast_1d(GL.glGenBuffers(2))]
                for buf, size in zip(ids, (w * h * 3, w * h * 4)):
                    GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, buf)
                    GL.glBufferData(GL.GL_PIXEL_PACK_BUFFER, size, None, GL.GL_STREAM_READ)
                GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, 0)
                fr.pbo = ids
                fr.pbo_gl = [wp.RegisteredGLBuffer(b, dev, flags=wp.RegisteredGLBuffer.NONE) for b in ids]
                self.readback_interop = True
            except Exception as err:  # noqa: BLE001 (no interop for pixel buffers here: read through the host)
                GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, 0)
                fr.pbo = fr.pbo_gl = None
                self.interop_error = (self.interop_error + "; " if self.interop_error else "") + \
                    f"splat read-back: {type(err).__name__}: {err}"
        self._frame = fr
        return fr

    def _read_splat(self, inner, color_only: bool):
        """pyrender's framebuffer read, with the far level splatted into the frame (bound to the pyrender
        Renderer by :meth:`draw`): resolve colour and depth, read both, run kernels/splat.py, copy the frame to
        the host. Returns (colour (H, W, 3) uint8, depth [cm] or None with ``color_only``); the depth is GL's
        (splatted instances do not write it)."""
        w, h = inner._main_fb_dims[0], inner._main_fb_dims[1]
        fr = self._splat_frame()
        GL.glFinish()  # the drawing is done here
        t0 = time.perf_counter()
        _blit(inner, depth=True)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        if fr.pbo:
            for buf, fmt, typ in zip(fr.pbo, (GL.GL_RGB, GL.GL_DEPTH_COMPONENT), (GL.GL_UNSIGNED_BYTE, GL.GL_FLOAT)):
                GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, buf)
                GL.glReadPixels(0, 0, w, h, fmt, typ, 0)  # into the bound pixel buffer, offset 0
            GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, 0)
            color = fr.pbo_gl[0].map(dtype=wp.uint8, shape=(h, w, 3))
            depth = fr.pbo_gl[1].map(dtype=float, shape=(h, w))
        else:
            GL.glReadPixels(0, 0, w, h, GL.GL_RGB, GL.GL_UNSIGNED_BYTE, fr.host_color.numpy())
            GL.glReadPixels(0, 0, w, h, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT, fr.host_depth.numpy())
            if self.on_cuda:
                wp.copy(fr.color, fr.host_color)
                wp.copy(fr.depth, fr.host_depth)
            color, depth = fr.color, fr.depth
        wp.synchronize_device(self.device)
        t1 = time.perf_counter()
        self._splat(fr.raster, color, depth, fr.zbuf)
        wp.synchronize_device(self.device)
        t2 = time.perf_counter()
        if self.on_cuda:
            wp.copy(fr.host_color, color)
            if not color_only:
                wp.copy(fr.host_depth, depth)
        if fr.pbo:
            for g in fr.pbo_gl:
                g.unmap()
        wp.synchronize_device(self.device)
        image = np.flip(fr.host_color.numpy(), axis=0).copy()  # the host buffer is reused by the next frame
        dep = None if color_only else linear_depth(fr.host_depth.numpy(), self.cam.znear, self.cam.zfar)
        inner.warpfly_readback_s = getattr(inner, "warpfly_readback_s", 0.0) + (t1 - t0) + (time.perf_counter() - t2)
        self.splat_s += t2 - t1
        return image, dep

    def _splat(self, r: Raster, color, depth, zbuf) -> None:
        """kernels/splat.py for every splatted far level: pass 0 (nearest depths) for all, then pass 1 (colour)."""
        wp.copy(zbuf, depth)
        r.color, r.depth, r.zbuf = color, depth, zbuf
        r.view_proj = wp.mat44(*self._view_proj.ravel())
        s = self.world.swarm.state
        jobs = [(f, far) for f, far in self.splat_families if far.count]
        for write in (0, 1):
            for f, far in jobs:
                if f.members is not None:
                    wp.launch(splat_butterflies, far.count, inputs=[far.ids, s.pos, s.yaw, s.pitch, s.flap,
                              s.feather, self.root, *far.template, r, write], device=self.device)
                else:
                    wp.launch(splat_static, far.count, inputs=[far.ids, f.poses, *far.template, r, write],
                              device=self.device)

    def butterfly_nodes(self):
        return [b.node for b in self.butterfly_batches]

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
    splat: float = 0.0  # the far level rasterised by kernels/splat.py into the frame (far = "splat")
    readback: float = 0.0  # colour (and for the splat, depth) buffer read, and the frame to the host
    encode: float = 0.0  # waiting for the encoder (it runs on its own thread, overlapping the next frames)
    frames: int = 0

    def per_frame_ms(self) -> dict[str, float]:
        n = max(self.frames, 1)
        return {k: 1000.0 * getattr(self, k) / n for k in ("simulation", "poses", "draw", "splat", "readback",
                                                            "encode")}

    def frame(self, world: World, renderer: SceneRenderer, sink, step: bool = True) -> None:
        """One video frame, each stage timed: simulate (unless ``step`` is False: the first frame shows the
        initial state), pose upload, draw, read-back, hand to the encoder. The device is synchronised after the
        simulation and the upload, so GPU work is counted in the stage that launched it."""
        dev = world.device
        t0 = time.perf_counter()
        if step:
            world.step_frame()
            wp.synchronize_device(dev)
        t1 = time.perf_counter()
        renderer.upload_poses()
        wp.synchronize_device(dev)
        t2 = time.perf_counter()
        rb0, sp0 = renderer.readback_s, renderer.splat_s
        color, _ = renderer.draw(upload=False, color_only=True)
        t3 = time.perf_counter()
        sink.write(color)
        t4 = time.perf_counter()
        rb, sp = renderer.readback_s - rb0, renderer.splat_s - sp0
        self.simulation += t1 - t0
        self.poses += t2 - t1
        self.draw += t3 - t2 - rb - sp
        self.splat += sp
        self.readback += rb
        self.encode += t4 - t3
        self.frames += 1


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
    sink = FrameSink(out, r.width, r.height, r.fps, crf=r.crf, preset=r.preset)
    times = RenderTimes()
    bar = tqdm(total=n_frames, unit="frame", disable=quiet or not sys.stderr.isatty(), desc="warpfly render")
    try:
        for k in range(n_frames):
            times.frame(world, renderer, sink, step=k > 0)
            bar.update(1)
        bar.close()
        t0 = time.perf_counter()
        sink.commit()  # the encoder's last frames
        times.encode += time.perf_counter() - t0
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
            "fast_math": world.swarm.fast_math,
            "gl_renderer": renderer.gl_renderer,
            "pose_upload": "cuda-gl-interop" if renderer.interop else "host-copy",
            "pose_upload_note": renderer.interop_error,
            "far_level": renderer.far,
            "frame_readback": "cuda-gl-interop" if renderer.readback_interop else "host",
            "detail": renderer.detail,
            "samples": renderer.samples,
            "drawn_last_frame": renderer.drawn(),
            "simulated_seconds": world.time,
            "substeps_per_frame": world.substeps_per_frame,
            "versions": {p: version(p) for p in ("warpfly", "warp-lang", "pyrender-maintained", "trimesh", "PyOpenGL",
                                                  "imageio-ffmpeg", "numpy")},
            "python": platform.python_version(),
            "ms_per_frame": times.per_frame_ms(),
        }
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
