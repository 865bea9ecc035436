"""The one place that reaches into pyrender's internals and talks GL directly.

pyrender draws the scene; warpfly needs a few things it does not offer, and gets them here:

- framebuffers with the scene's sample count (pyrender hard-codes 4x) and, for the splat, a 32-bit float depth
  buffer (:meth:`PyrenderGL.create_framebuffers`: ``glRenderbufferStorage*`` replaced during the first render);
- its framebuffer read replaced (``Renderer._read_main_framebuffer``): colour only, or the splat's read, with
  the read-back timed (:meth:`PyrenderGL.render`);
- the multisample resolve (:meth:`PyrenderGL.blit`, from ``_main_fb_ms`` / ``_main_fb`` / ``_main_fb_dims``);
- instance counts and GL buffer ids of a primitive (``Primitive._poses`` / ``_positions`` / ``_buffers``);
- warpfly's shaders (``shaders/``) in place of pyrender's mesh, shadow-map and segmentation vertex shaders, with
  warpfly's uniforms (sun, sky, haze, wind, motion blur) in every program (:class:`ShaderCache`, installed as
  ``Renderer._program_cache``, wrapping ``ShaderProgramCache.get_program``);
- the sun's shadow map sized to the view: its camera (``Renderer._get_light_cam_matrices``, which would read the
  scene's bounds: they fail on an instanced mesh with no instance), its size (``pyrender.renderer.SHADOW_TEX_SZ``),
  a filtered depth-compare texture of ours (``DirectionalLight.shadow_texture``, ``Texture._texid``), and the
  meshes that cast shadows (``Renderer._shadow_mapping_pass`` with the others hidden; with none, the map just
  cleared by ``Renderer._configure_shadow_mapping_viewport``) (:class:`Shadow`).
- the scene's node sets (``Scene._mesh_nodes`` and the light sets) made insertion-ordered: pyrender draws the
  meshes in the iteration order of a set of nodes hashed by their memory addresses, so two runs (or two
  renderers) drew them in different orders, and where two fragments have the same depth the first drawn wins:
  frames differed in a few pixels from run to run (:func:`deterministic_draw_order`).

:func:`check_pyrender` says, naming the attribute, when the installed pyrender lacks one of these internals
(pyproject.toml pins the release they are written against).
"""

from __future__ import annotations

import os
import re
import shutil
import tempfile
import time
from dataclasses import dataclass, field
from pathlib import Path


def ensure_headless_gl() -> None:
    """Selects EGL (offscreen, no display needed) unless the user chose a platform; call before pyrender."""
    if "PYOPENGL_PLATFORM" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["PYOPENGL_PLATFORM"] = "egl"
    os.environ.setdefault("PYGLET_HEADLESS", "1")


ensure_headless_gl()

import collections.abc  # noqa: E402

import numpy as np  # noqa: E402
import pyrender  # noqa: E402
import pyrender.renderer  # noqa: E402
import pyrender.shader_program  # noqa: E402
from OpenGL import GL  # noqa: E402

PINNED = "pyrender-maintained==1.0.1"  # the release these patches are written against
SHADERS = Path(__file__).with_name("shaders")
PYRENDER_SHADERS = Path(pyrender.shader_program.__file__).with_name("shaders")
# pyrender's shader file -> warpfly's (those not named here are pyrender's own)
OVERRIDES = {"mesh.vert": "mesh.vert", "mesh.frag": "mesh.frag", "mesh_depth.vert": "mesh_depth.vert",
             "segmentation.vert": "mesh_depth.vert"}


class PyrenderMismatch(RuntimeError):
    """The installed pyrender lacks an internal that warpfly.render.gl patches or reads."""


def pyrender_internals() -> dict[str, bool]:
    """Every pyrender internal this module patches or reads -> whether the installed pyrender has it."""
    renderer = pyrender.Renderer(1, 1)  # sets plain attributes only: no GL context needed
    scene = pyrender.Scene()
    prim = pyrender.Primitive(positions=np.zeros((3, 3), np.float32), poses=np.eye(4)[None])
    offscreen_sets = _offscreen_attributes()
    return {
        "pyrender.renderer.glRenderbufferStorageMultisample": hasattr(pyrender.renderer,
                                                                      "glRenderbufferStorageMultisample"),
        "pyrender.renderer.glRenderbufferStorage": hasattr(pyrender.renderer, "glRenderbufferStorage"),
        "pyrender.Renderer._read_main_framebuffer": hasattr(pyrender.Renderer, "_read_main_framebuffer"),
        "pyrender.Renderer._main_fb": hasattr(renderer, "_main_fb"),
        "pyrender.Renderer._main_fb_ms": hasattr(renderer, "_main_fb_ms"),
        "pyrender.Renderer._main_fb_dims": hasattr(renderer, "_main_fb_dims"),
        "pyrender.OffscreenRenderer._renderer": "_renderer" in offscreen_sets,
        "pyrender.OffscreenRenderer._platform": "_platform" in offscreen_sets,
        "pyrender.Primitive._poses": hasattr(prim, "_poses"),
        "pyrender.Primitive._positions": hasattr(prim, "_positions"),
        "pyrender.Primitive._buffers": hasattr(prim, "_buffers"),
        **{f"pyrender.Scene.{name}": isinstance(getattr(scene, name, None), set) for name in SCENE_NODE_SETS},
        "pyrender.Renderer._program_cache": hasattr(renderer, "_program_cache"),
        "pyrender.shader_program.ShaderProgramCache.get_program": hasattr(pyrender.shader_program.ShaderProgramCache,
                                                                          "get_program"),
        "pyrender.shader_program.ShaderProgram._program_id": hasattr(
            pyrender.shader_program.ShaderProgram("a", "b"), "_program_id"),
        "pyrender.renderer.SHADOW_TEX_SZ": hasattr(pyrender.renderer, "SHADOW_TEX_SZ"),
        "pyrender.Renderer._get_light_cam_matrices": hasattr(pyrender.Renderer, "_get_light_cam_matrices"),
        "pyrender.Renderer._shadow_mapping_pass": hasattr(pyrender.Renderer, "_shadow_mapping_pass"),
        "pyrender.Renderer._configure_shadow_mapping_viewport": hasattr(pyrender.Renderer,
                                                                        "_configure_shadow_mapping_viewport"),
        "pyrender.DirectionalLight.shadow_texture": hasattr(pyrender.DirectionalLight, "shadow_texture"),
        "pyrender.Texture._texid": hasattr(pyrender.Texture(width=1, height=1), "_texid"),
        "pyrender shaders mesh_depth.frag, segmentation.frag": all(
            (PYRENDER_SHADERS / f).is_file() for f in ("mesh_depth.frag", "segmentation.frag")),
    }


def _offscreen_attributes() -> tuple[str, ...]:
    """The names OffscreenRenderer.__init__ uses, read from its code (making one would open a GL context)."""
    return pyrender.OffscreenRenderer.__init__.__code__.co_names


def check_pyrender() -> None:
    """Raises :class:`PyrenderMismatch` naming every internal the installed pyrender lacks."""
    missing = [name for name, ok in pyrender_internals().items() if not ok]
    if missing:
        from importlib.metadata import PackageNotFoundError, version

        try:
            installed = f"pyrender-maintained {version('pyrender-maintained')}"
        except PackageNotFoundError:
            installed = f"pyrender {getattr(pyrender, '__version__', '?')}"
        raise PyrenderMismatch(f"warpfly.render.gl patches pyrender internals that the installed {installed} lacks: "
                               f"{', '.join(missing)} (warpfly is written against {PINNED})")


# ---------------------------------------------------------------------- the scene's draw order
SCENE_NODE_SETS = ("_mesh_nodes", "_point_light_nodes", "_spot_light_nodes", "_directional_light_nodes")


class OrderedNodes(collections.abc.MutableSet):
    """A set that iterates in insertion order (what pyrender's node sets need for a reproducible draw order)."""

    def __init__(self, items=()):
        self._d = dict.fromkeys(items)

    def __contains__(self, x):
        return x in self._d

    def __iter__(self):
        return iter(self._d)

    def __len__(self):
        return len(self._d)

    def add(self, x):
        self._d[x] = None

    def discard(self, x):
        self._d.pop(x, None)


def deterministic_draw_order(scene: pyrender.Scene) -> None:
    """Meshes are drawn (and lights summed) in the order they were added: pyrender sorts the solid meshes by
    their node's distance from the camera, a tie for every instanced mesh (all at the origin), which leaves them
    in the order of its node sets; plain sets iterate by memory address, different in every run."""
    def key(node):  # nodes added before this call: ordered by what they are and where (no address in it)
        what = node.mesh.bounds if node.mesh is not None else np.zeros((2, 3))
        return (*np.ravel(what), *np.ravel(scene.get_pose(node)))

    for name in SCENE_NODE_SETS:
        setattr(scene, name, OrderedNodes(sorted(getattr(scene, name), key=key)))


# ---------------------------------------------------------------------- primitives' buffers and counts
def buffer_id(prim, merged: bool) -> int:
    """The GL buffer a primitive's instances live in: the vertex buffer (merged mesh) or the instance buffer."""
    return int(prim._buffers[0 if merged else 1])


def set_instances(prim, poses: np.ndarray) -> None:
    """pyrender draws ``len(poses)`` instances (glDrawElementsInstanced); the setter would recompute bounds."""
    prim._poses = poses


def set_vertices(prim, positions: np.ndarray) -> None:
    """pyrender draws ``len(positions)`` vertices of a non-instanced mesh (glDrawArrays)."""
    prim._positions = positions


def upload(buffer: int, rows: np.ndarray) -> None:
    """Host rows (float32) into the start of a GL array buffer (glBufferSubData)."""
    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, buffer)
    GL.glBufferSubData(GL.GL_ARRAY_BUFFER, 0, rows.nbytes, rows)


def unbind_array_buffer() -> None:
    GL.glBindBuffer(GL.GL_ARRAY_BUFFER, 0)


def pixel_buffers(sizes: tuple[int, ...]) -> list[int]:
    """GL pixel-pack buffers of ``sizes`` bytes (for glReadPixels into GPU memory)."""
    ids = [int(b) for b in np.atleast_1d(GL.glGenBuffers(len(sizes)))]
    try:
        for buf, size in zip(ids, sizes):
            GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, buf)
            GL.glBufferData(GL.GL_PIXEL_PACK_BUFFER, size, None, GL.GL_STREAM_READ)
    finally:
        GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, 0)
    return ids


# ---------------------------------------------------------------------- shaders and their uniforms
def expand_includes(name: str) -> str:
    """A shader of ``shaders/`` with its ``#include "FILE"`` lines replaced by FILE's text."""
    text = (SHADERS / name).read_text()
    return re.sub(r'^#include "([^"]+)"\s*$', lambda m: (SHADERS / m.group(1)).read_text(), text, flags=re.M)


def set_uniform(program_id: int, name: str, value) -> None:
    """One uniform of a bound program (a uniform the program does not use is skipped): an int, a float, or a
    sequence of 2 to 4 floats."""
    loc = GL.glGetUniformLocation(program_id, name)
    if loc < 0:
        return
    if isinstance(value, (bool, int, np.integer)):
        GL.glUniform1i(loc, int(value))
    elif isinstance(value, (float, np.floating)):
        GL.glUniform1f(loc, float(value))
    else:
        v = [float(x) for x in value]
        (GL.glUniform2f, GL.glUniform3f, GL.glUniform4f)[len(v) - 2](loc, *v)


class ShaderCache(pyrender.shader_program.ShaderProgramCache):
    """pyrender's shader cache with warpfly's shaders (:data:`OVERRIDES`, includes expanded into a folder of their
    own) and with :attr:`uniforms` set in every program it hands out, once per :meth:`set_uniforms`."""

    def __init__(self):
        super().__init__()  # pyrender's folder for the shaders warpfly keeps
        self.folder = tempfile.mkdtemp(prefix="warpfly-shaders-")
        for ours in set(OVERRIDES.values()):
            Path(self.folder, ours).write_text(expand_includes(ours))
        self.uniforms: dict = {}
        self._version = 0
        self._set: dict[int, int] = {}  # program id -> the version of the uniforms it has

    def set_uniforms(self, **values) -> None:
        self.uniforms.update(values)
        self._version += 1

    def _path(self, name):
        if name is None:
            return None
        if name in OVERRIDES:
            return os.path.join(self.folder, OVERRIDES[name])
        return os.path.join(self.shader_dir, name)

    def get_program(self, vertex_shader, fragment_shader, geometry_shader=None, defines=None):
        program = super().get_program(self._path(vertex_shader), self._path(fragment_shader),
                                      self._path(geometry_shader), defines=defines)
        if not program._in_context():
            program._add_to_context()
        if self._set.get(program._program_id) != self._version:
            GL.glUseProgram(program._program_id)  # (pyrender binds it next anyway)
            for name, value in self.uniforms.items():
                set_uniform(program._program_id, name, value)
            self._set[program._program_id] = self._version
        return program

    def clear(self):
        super().clear()
        self._set.clear()
        shutil.rmtree(self.folder, ignore_errors=True)


@dataclass
class Shadow:
    """The sun's shadow map for one frame: its camera (world -> light view ``view``, orthographic ``proj``), its
    size [texels], and the scene's meshes that do not cast shadows (hidden during the shadow pass)."""

    view: np.ndarray
    proj: np.ndarray
    size: int
    no_cast: list = field(default_factory=list)


def shadow_texture(light: pyrender.DirectionalLight, size: int) -> None:
    """Gives ``light`` a depth texture of ``size`` texels with linear filtering (the depth compare mode is set
    once it is in GL: :func:`compare_mode`); pyrender would make one of its own size, unfiltered."""
    tex = light.shadow_texture
    if tex is not None and tex.width == size:
        return
    from pyrender.constants import GLTF

    sampler = pyrender.Sampler(magFilter=GLTF.LINEAR, minFilter=GLTF.LINEAR, wrapS=GLTF.CLAMP_TO_EDGE,
                               wrapT=GLTF.CLAMP_TO_EDGE)
    light.shadow_texture = pyrender.Texture(width=size, height=size, source_channels="D", data_format=GL.GL_FLOAT,
                                            sampler=sampler)


def compare_mode(light: pyrender.DirectionalLight) -> None:
    """The shadow map read as a sampler2DShadow: each lookup compares and filters 2x2 texels in hardware."""
    GL.glBindTexture(GL.GL_TEXTURE_2D, light.shadow_texture._texid)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_COMPARE_MODE, GL.GL_COMPARE_REF_TO_TEXTURE)
    GL.glTexParameteri(GL.GL_TEXTURE_2D, GL.GL_TEXTURE_COMPARE_FUNC, GL.GL_LEQUAL)
    GL.glBindTexture(GL.GL_TEXTURE_2D, 0)


# ---------------------------------------------------------------------- the renderer
class PyrenderGL:
    """pyrender's offscreen renderer with warpfly's framebuffers and framebuffer reads.

    Args:
        width, height: frame size [px].
        samples: multisample anti-aliasing samples per pixel (0: off).
        float_depth: a 32-bit float depth buffer (the splat reads it every frame: a plain copy, where the
            default 24-bit one is converted).
    """

    def __init__(self, width: int, height: int, samples: int, float_depth: bool):
        check_pyrender()
        self.samples, self.float_depth = samples, float_depth
        self.offscreen = pyrender.OffscreenRenderer(width, height)
        self.shaders = ShaderCache()
        self.offscreen._renderer._program_cache = self.shaders
        self.name = ""  # GL_RENDERER, once the framebuffers exist
        self.readback_s = 0.0  # time spent reading frames back (colour-only and splat reads) [s]

    @property
    def dims(self) -> tuple[int, int]:
        """(width, height) of pyrender's framebuffers [px]."""
        inner = self.offscreen._renderer
        return inner._main_fb_dims[0], inner._main_fb_dims[1]

    def make_current(self) -> None:
        """pyrender leaves its context not current after each render: GL calls of ours need it back."""
        self.offscreen._platform.make_current()

    def create_framebuffers(self, scene: pyrender.Scene) -> None:
        """The first render: pyrender creates its framebuffers (and every mesh's GL buffers) in it, with 4x
        multisampling hard-coded; its renderbuffer storage calls are replaced meanwhile to ask for ours."""
        self.make_current()
        create_ms, create = pyrender.renderer.glRenderbufferStorageMultisample, pyrender.renderer.glRenderbufferStorage

        def depth_fmt(fmt):
            return GL.GL_DEPTH_COMPONENT32F if self.float_depth and fmt == GL.GL_DEPTH_COMPONENT24 else fmt

        pyrender.renderer.glRenderbufferStorageMultisample = lambda target, _samples, fmt, w, h: create_ms(
            target, self.samples, depth_fmt(fmt), w, h)
        pyrender.renderer.glRenderbufferStorage = lambda target, fmt, w, h: create(target, depth_fmt(fmt), w, h)
        try:
            self.offscreen.render(scene, flags=pyrender.RenderFlags.NONE)
        finally:
            pyrender.renderer.glRenderbufferStorageMultisample = create_ms
            pyrender.renderer.glRenderbufferStorage = create
        self.name = GL.glGetString(GL.GL_RENDERER).decode(errors="replace")
        GL.glEnable(GL.GL_SAMPLE_ALPHA_TO_COVERAGE)  # alpha-tested wing edges blend over the samples

    def render(self, scene: pyrender.Scene, flags: int, seg_node_map=None, read=None, shadow: Shadow | None = None):
        """pyrender's render with its framebuffer read replaced by ``read``: None (pyrender's own: colour and
        linear depth), ``"color"`` (colour only, depth None) or a callable returning (colour, depth); with
        ``shadow``, the sun's shadow map of :class:`Shadow` (scene's directional light)."""
        inner = self.offscreen._renderer
        if read is None:
            if "_read_main_framebuffer" in vars(inner):
                del inner._read_main_framebuffer
        elif read == "color":
            inner._read_main_framebuffer = lambda _scene, _flags: self.read_color()
        else:
            inner._read_main_framebuffer = lambda _scene, _flags: read()
        if shadow is None:
            return self.offscreen.render(scene, flags=flags, seg_node_map=seg_node_map)
        for node in scene.directional_light_nodes:
            shadow_texture(node.light, shadow.size)
        size = pyrender.renderer.SHADOW_TEX_SZ
        original = type(inner)._shadow_mapping_pass

        def shadow_pass(sc, light_node, fl):
            compare_mode(light_node.light)
            shown = [m for m in shadow.no_cast if m.is_visible]
            for m in shown:
                m.is_visible = False
            try:
                if any(n.mesh.is_visible for n in sc.mesh_nodes):
                    original(inner, sc, light_node, fl)
                else:  # nothing casts a shadow (pyrender's pass would fail): the cleared map
                    inner._configure_shadow_mapping_viewport(light_node.light, fl)
            finally:
                for m in shown:
                    m.is_visible = True

        pyrender.renderer.SHADOW_TEX_SZ = shadow.size
        inner._get_light_cam_matrices = lambda _scene, _node, _flags: (shadow.view, shadow.proj)
        inner._shadow_mapping_pass = shadow_pass
        try:
            return self.offscreen.render(scene, flags=flags | pyrender.RenderFlags.SHADOWS_DIRECTIONAL,
                                         seg_node_map=seg_node_map)
        finally:
            pyrender.renderer.SHADOW_TEX_SZ = size
            del inner._get_light_cam_matrices, inner._shadow_mapping_pass

    def blit(self, depth: bool) -> None:
        """Resolves pyrender's multisampled framebuffer (colour, and depth if asked) into its read framebuffer."""
        inner = self.offscreen._renderer
        width, height = self.dims
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb_ms)
        GL.glBindFramebuffer(GL.GL_DRAW_FRAMEBUFFER, inner._main_fb)
        GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_COLOR_BUFFER_BIT, GL.GL_LINEAR)
        if depth:
            GL.glBlitFramebuffer(0, 0, width, height, 0, 0, width, height, GL.GL_DEPTH_BUFFER_BIT, GL.GL_NEAREST)
        GL.glBindFramebuffer(GL.GL_READ_FRAMEBUFFER, inner._main_fb)

    def read_color(self):
        """The resolved colour buffer, top row first, without pyrender's depth read (read back and linearised
        in NumPy on every frame, which costs more than the drawing at 1080p). Returns (colour (H, W, 3), None)."""
        width, height = self.dims
        GL.glFinish()  # the drawing is done here: what follows is the read-back alone
        t0 = time.perf_counter()
        self.blit(depth=False)
        buf = GL.glReadPixels(0, 0, width, height, GL.GL_RGB, GL.GL_UNSIGNED_BYTE)
        self.readback_s += time.perf_counter() - t0
        return np.flip(np.frombuffer(buf, dtype=np.uint8).reshape((height, width, 3)), axis=0), None

    def read_frame(self, color, depth) -> None:
        """Resolves colour and depth and reads both, bottom row first: into host arrays (``color`` (H, W, 3)
        uint8, ``depth`` (H, W) float32 NumPy arrays) or into two pixel-pack buffers (GL buffer ids)."""
        width, height = self.dims
        self.blit(depth=True)
        GL.glPixelStorei(GL.GL_PACK_ALIGNMENT, 1)
        formats = ((color, GL.GL_RGB, GL.GL_UNSIGNED_BYTE), (depth, GL.GL_DEPTH_COMPONENT, GL.GL_FLOAT))
        if isinstance(color, np.ndarray):
            for out, fmt, typ in formats:
                GL.glReadPixels(0, 0, width, height, fmt, typ, out)
            return
        for buf, fmt, typ in formats:
            GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, buf)
            GL.glReadPixels(0, 0, width, height, fmt, typ, 0)  # into the bound pixel buffer, offset 0
        GL.glBindBuffer(GL.GL_PIXEL_PACK_BUFFER, 0)

    @staticmethod
    def finish() -> None:
        """Waits for GL's drawing (so that what follows is timed alone)."""
        GL.glFinish()

    def delete(self) -> None:
        self.offscreen.delete()
