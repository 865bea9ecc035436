"""The splatted far level: after GL has drawn the rest of the frame, its colour and depth are read, the kernels
of kernels/splat.py rasterise the far instances into them, and the composed frame goes to the host.

On CUDA with interop the frame is read into two GL pixel-buffer objects (colour, depth) registered with CUDA, so
it never leaves the GPU before the final copy to the host; otherwise into host arrays (and on CUDA copied to
device arrays and back).
"""

from __future__ import annotations

import time
from dataclasses import dataclass

import numpy as np
import warp as wp

from ..kernels.poses import Butterflies
from ..kernels.splat import Raster, splat_butterflies, splat_static
from ..runtime import sync_stream
from .camera import linear_depth
from .gl import PyrenderGL, pixel_buffers
from .look import EXPOSURE, GLOW_POWER, GLOW_STRENGTH, Look, unencode
from .poses import swarm_arrays


@dataclass
class SplatFrame:
    """The arrays a splatted frame is composed in (made on the first read, reused by every frame)."""

    raster: Raster  # what stays the same from frame to frame; the arrays and camera are set per frame
    host_color: wp.array  # (H, W, 3) uint8 on the host (pinned on CUDA)
    host_depth: wp.array  # (H, W) float32 window depth on the host
    zbuf: wp.array  # (H, W) nearest splat depth, on the device
    color: wp.array  # the device's colour and depth: the host arrays on the CPU
    depth: wp.array
    pbo: list[int] | None = None  # CUDA interop: the two pixel buffers (colour, depth) ...
    pbo_gl: list[wp.RegisteredGLBuffer] | None = None  # ... registered with CUDA


class SplatLevel:
    """Draws the far level of ``families`` (``(Family, Splat)`` pairs) into the frames ``gl`` reads.

    Args:
        families: the families whose far level is splatted.
        gl: the renderer whose frame is read.
        world: the :class:`warpfly.world.World` (the butterflies' state is read every frame).
        root: each butterfly's left wing root [cm] (see :class:`warpfly.render.instances.Instances`).
        width, height: frame size [px].
        use_interop: on CUDA, read through pixel buffers mapped into CUDA when possible.
        look: the sun, sky and haze the triangles are shaded with (as GL shades them).
    """

    def __init__(self, families: list, gl: PyrenderGL, world, root: wp.array, width: int, height: int,
                 use_interop: bool, look: Look):
        self.families, self.gl, self.world, self.root = families, gl, world, root
        self.held: Butterflies | None = None  # the state the far butterflies are drawn from, if not the swarm's own
        self.look = look
        self.width, self.height = width, height
        self.device = world.device
        self.on_cuda = wp.get_device(self.device).is_cuda
        self.use_interop = use_interop
        self.splat_s = 0.0  # time in the splat kernels [s]
        self.readback_interop = False  # the frame read into GL pixel buffers mapped into CUDA
        self.error = ""  # why not, where that failed
        self._frame: SplatFrame | None = None

    def frame(self) -> SplatFrame:
        """The frame's arrays, made on the first call (GL's context current)."""
        if self._frame is not None:
            return self._frame
        h, w, dev = self.height, self.width, self.device
        r = Raster()
        r.width, r.height = w, h
        lk = self.look
        r.light = wp.vec3(*lk.sun_dir)
        r.sun = wp.vec3(*(np.asarray(lk.sun_color) * lk.sun_intensity))
        r.sky_light, r.ground_light = wp.vec3(*lk.sky_light_rgb), wp.vec3(*lk.ground_light_rgb)
        r.sky_zenith, r.sky_horizon = wp.vec3(*unencode(lk.sky_zenith)), wp.vec3(*unencode(lk.sky_horizon))
        r.glow = wp.vec2(GLOW_STRENGTH, GLOW_POWER)
        r.exposure = EXPOSURE
        r.translucency = lk.wing_translucency
        host_color = wp.zeros((h, w, 3), dtype=wp.uint8, device="cpu", pinned=self.on_cuda)
        host_depth = wp.zeros((h, w), dtype=float, device="cpu", pinned=self.on_cuda)
        fr = SplatFrame(r, host_color, host_depth, zbuf=wp.zeros((h, w), dtype=float, device=dev),
                        color=host_color, depth=host_depth)
        if self.on_cuda:
            fr.color = wp.zeros((h, w, 3), dtype=wp.uint8, device=dev)
            fr.depth = wp.zeros((h, w), dtype=float, device=dev)
        if self.on_cuda and self.use_interop:
            try:
                fr.pbo = pixel_buffers((w * h * 3, w * h * 4))
                fr.pbo_gl = [wp.RegisteredGLBuffer(b, dev, flags=wp.RegisteredGLBuffer.NONE) for b in fr.pbo]
                self.readback_interop = True
            except Exception as err:  # noqa: BLE001 (no interop for pixel buffers here: read through the host)
                fr.pbo = fr.pbo_gl = None
                self.error = f"splat read-back: {type(err).__name__}: {err}"
        self._frame = fr
        return fr

    def read(self, view_proj: np.ndarray, znear: float, zfar: float, color_only: bool, eye=(0.0, 0.0, 0.0),
             haze_end: float = 1.0e30):
        """pyrender's framebuffer read with the far level splatted into the frame: resolve and read colour and
        depth, run kernels/splat.py, copy the frame to the host. ``view_proj`` (4, 4) is the camera's world ->
        clip matrix. Returns (colour (H, W, 3) uint8, depth [cm] or None with ``color_only``); the depth is GL's
        (splatted instances do not write it)."""
        w, h = self.gl.dims
        fr = self.frame()
        self.gl.finish()  # the drawing is done here
        t0 = time.perf_counter()
        if fr.pbo:
            self.gl.read_frame(*fr.pbo)
            color = fr.pbo_gl[0].map(dtype=wp.uint8, shape=(h, w, 3))
            depth = fr.pbo_gl[1].map(dtype=float, shape=(h, w))
        else:
            self.gl.read_frame(fr.host_color.numpy(), fr.host_depth.numpy())
            if self.on_cuda:
                wp.copy(fr.color, fr.host_color)
                wp.copy(fr.depth, fr.host_depth)
            color, depth = fr.color, fr.depth
        sync_stream(self.device)
        t1 = time.perf_counter()
        fr.raster.eye = wp.vec3(*np.asarray(eye, np.float32))
        fr.raster.haze = wp.vec2(1.0 / self.look.haze_distance_cm, haze_end)
        self._splat(fr.raster, view_proj, color, depth, fr.zbuf)
        sync_stream(self.device)
        t2 = time.perf_counter()
        if self.on_cuda:
            wp.copy(fr.host_color, color)
            if not color_only:
                wp.copy(fr.host_depth, depth)
        if fr.pbo:
            for g in fr.pbo_gl:
                g.unmap()
        sync_stream(self.device)
        image = np.flip(fr.host_color.numpy(), axis=0).copy()  # the host buffer is reused by the next frame
        dep = None if color_only else linear_depth(fr.host_depth.numpy(), znear, zfar)
        self.gl.readback_s += (t1 - t0) + (time.perf_counter() - t2)
        self.splat_s += t2 - t1
        return image, dep

    def _splat(self, r: Raster, view_proj: np.ndarray, color, depth, zbuf) -> None:
        """kernels/splat.py for every splatted far level: pass 0 (nearest depths) for all, then pass 1 (colour)."""
        wp.copy(zbuf, depth)
        r.color, r.depth, r.zbuf = color, depth, zbuf
        r.view_proj = wp.mat44(*view_proj.ravel())
        swarm = self.held if self.held is not None else swarm_arrays(self.world, self.root)
        jobs = [(f, far) for f, far in self.families if far.count]
        for write in (0, 1):
            for f, far in jobs:
                if f.butterflies:
                    wp.launch(splat_butterflies, far.count, inputs=[swarm, far.far, r, write], device=self.device)
                else:
                    wp.launch(splat_static, far.count, inputs=[f.args, far.far, r, write], device=self.device)
