"""The one place that reaches into pyrender's internals and talks GL directly.

pyrender draws the scene; warpfly needs a few things it does not offer, and gets them here:

- framebuffers with the scene's sample count (pyrender hard-codes 4x) and, for the splat, a 32-bit float depth
  buffer (:meth:`PyrenderGL.create_framebuffers`: ``glRenderbufferStorage*`` replaced during the first render);
- its framebuffer read replaced (``Renderer._read_main_framebuffer``): colour only, or the splat's read, with
  the read-back timed (:meth:`PyrenderGL.render`);
- the multisample resolve (:meth:`PyrenderGL.blit`, from ``_main_fb_ms`` / ``_main_fb`` / ``_main_fb_dims``);
- instance counts and GL buffer ids of a primitive (``Primitive._poses`` / ``_positions`` / ``_buffers``).

:func:`check_pyrender` says, naming the attribute, when the installed pyrender lacks one of these internals
(pyproject.toml pins the release they are written against).
"""

from __future__ import annotations

import os
import time


def ensure_headless_gl() -> None:
    """Selects EGL (offscreen, no display needed) unless the user chose a platform; call before pyrender."""
    if "PYOPENGL_PLATFORM" not in os.environ and not os.environ.get("DISPLAY"):
        os.environ["PYOPENGL_PLATFORM"] = "egl"
    os.environ.setdefault("PYGLET_HEADLESS", "1")


ensure_headless_gl()

import numpy as np  # noqa: E402
import pyrender  # noqa: E402
from OpenGL import GL  # noqa: E402

PINNED = "pyrender-maintained==1.0.1"  # the release these patches are written against


class PyrenderMismatch(RuntimeError):
    """The installed pyrender lacks an internal that warpfly.render.gl patches or reads."""


def pyrender_internals() -> dict[str, bool]:
    """Every pyrender internal this module patches or reads -> whether the installed pyrender has it."""
    renderer = pyrender.Renderer(1, 1)  # sets plain attributes only: no GL context needed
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

    def render(self, scene: pyrender.Scene, flags: int, seg_node_map=None, read=None):
        """pyrender's render with its framebuffer read replaced by ``read``: None (pyrender's own: colour and
        linear depth), ``"color"`` (colour only, depth None) or a callable returning (colour, depth)."""
        inner = self.offscreen._renderer
        if read is None:
            if "_read_main_framebuffer" in vars(inner):
                del inner._read_main_framebuffer
        elif read == "color":
            inner._read_main_framebuffer = lambda _scene, _flags: self.read_color()
        else:
            inner._read_main_framebuffer = lambda _scene, _flags: read()
        return self.offscreen.render(scene, flags=flags, seg_node_map=seg_node_map)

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
