"""The pose upload: every frame, the kernels of kernels/poses.py cull each family against the view frustum,
pick levels of detail and write the visible instances' transforms into the GL buffers of their levels.

On CUDA with CUDA-OpenGL interop the kernels write straight into the mapped GL buffers: a first launch only
counts the instances per level, so that only the buffers that will be written are mapped (every map / unmap
synchronises with GL, and an overview leaves most levels empty). Otherwise (the CPU, or no interop) they write
host staging arrays (on CUDA device arrays copied to pinned host memory) uploaded with glBufferSubData. Static
families (flowers) are culled again only when the camera has moved.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from ..kernels import poses as kp
from ..runtime import sync_stream
from . import gl
from .instances import Batch, Family, Instances


def swarm_arrays(world, root: wp.array) -> kp.Butterflies:
    """The swarm state as the kernels take it (read every frame: the swarm owns its arrays)."""
    s = world.swarm.state
    b = kp.Butterflies()
    b.pos, b.yaw, b.pitch, b.flap, b.feather, b.root = s.pos, s.yaw, s.pitch, s.flap, s.feather, root
    b.vel, b.phase, b.stroke_from, b.stroke_to, b.stroke_freq = s.vel, s.phase, s.stroke_from, s.stroke_to, s.stroke_freq
    b.held, b.mode, b.pitch_rate = s.held, s.mode, s.pitch_rate
    return b


class PoseUpload:
    """Culling, levels of detail and instance transforms of :class:`Instances`, into their GL buffers.

    Args:
        instances: the batches and families.
        world: the :class:`warpfly.world.World` drawn (its swarm state is read every frame).
        focal_px: the camera's pixels per unit of size / distance.
        use_interop: on CUDA, try CUDA-OpenGL interop (else always the host path).
        shutter_s: exposure per frame [s] (the near levels' sub-frame poses span it: ``instances.copies`` and
            ``wing_copies``).
        gap_px: the wings' poses are as few as keep their tips' steps under this on screen [px] (0: all).
    """

    def __init__(self, instances: Instances, world, focal_px: float, use_interop: bool, shutter_s: float = 0.0,
                 gap_px: float = 0.0):
        self.instances, self.world = instances, world
        self.device = world.device
        self.on_cuda = wp.get_device(self.device).is_cuda
        self.use_interop = use_interop
        n = max(instances.n_counts, 1)
        self.counts = wp.zeros(n, dtype=int, device=self.device)
        self.counts_host = wp.zeros(n, dtype=int, device="cpu", pinned=self.on_cuda)
        self.view = kp.View()
        self.view.planes = wp.zeros(6, dtype=wp.vec4, device=self.device)
        self.view.counts = self.counts
        self.view.focal_px = focal_px
        self.view.shutter = shutter_s
        self.view.copies = self.view.copies_body = instances.copies
        self.view.copies_low, self.view.copies_high = instances.wing_copies
        self.view.gap_px = gap_px
        self.interop = False  # True once the GL buffers are registered with CUDA
        self.error = ""  # why interop is off, where it failed
        self._static_pose = None  # camera pose the static instances were last culled for

    def register(self) -> None:
        """Registers every GL buffer with CUDA (on CUDA with interop; the buffers must exist: after the first
        render); on failure the host path is used and :attr:`error` says why."""
        if not (self.on_cuda and self.use_interop):
            return
        try:
            for b in self.instances.batches:  # merged meshes keep their colours: their buffers are not discarded
                flags = wp.RegisteredGLBuffer.NONE if b.merged else wp.RegisteredGLBuffer.WRITE_DISCARD
                b.registered = wp.RegisteredGLBuffer(b.buffer_id, self.device, flags=flags)
            self.interop = True
        except Exception as err:  # noqa: BLE001 (no CUDA-GL interop with this driver/context: use the host path)
            self.interop = False
            self.error = f"{type(err).__name__}: {err}"

    def upload(self, pose: np.ndarray, planes: np.ndarray) -> None:
        """Culls and writes every family for the camera ``pose`` (4, 4) whose frustum ``planes`` (6, 4) are given,
        and sets each level's instance count; GL's context must be current."""
        static = self._static_pose is None or not np.array_equal(pose, self._static_pose)
        self.view.planes.assign(planes)
        self.view.eye = wp.vec3(*pose[:3, 3].astype(np.float32))
        todo = [f for f in self.instances.families if f.butterflies or static]
        batches = [b for f in todo for lv in f.levels if lv for b in lv if not b.splat]
        if self.interop:
            self._cull(todo, static, {}, count_only=True)
            counts = self._counts()
            batches = [b for b in batches if counts[b.counter] > 0]
            outs = {id(b): b.registered.map(dtype=float, shape=b.shape) for b in batches}
        else:
            for b in batches:
                self._staging(b)
            outs = {id(b): b.dev for b in batches}
        self._cull(todo, static, outs, count_only=False)
        if self.interop:
            for b in batches:
                b.registered.unmap()
        counts = self._counts()
        for f in self.instances.families:
            for k, lv in enumerate(f.levels):
                for b in lv or ():
                    b.set_count(min(int(counts[f.count_at + k]), b.capacity))  # a capped level's counter overshoots
        if not self.interop:
            for b in batches:
                if b.count:
                    n = b.rows(b.count)
                    if self.on_cuda:
                        wp.copy(b.host, b.dev, count=n * b.shape[1])
                    gl.upload(b.buffer_id, b.host.numpy()[:n])
            gl.unbind_array_buffer()
        if static:
            self._static_pose = pose

    def _counts(self) -> np.ndarray:
        wp.copy(self.counts_host, self.counts)
        sync_stream(self.device)
        return self.counts_host.numpy()

    def _staging(self, b: Batch) -> None:
        """Host staging (and on CUDA a device array for the kernel) for the host path. On CUDA they are made only
        if CUDA-OpenGL interop is unavailable: at 1e6 butterflies they would take gigabytes."""
        if b.host is not None:
            return
        host = np.zeros(b.shape, np.float32)
        if b.merged:  # the vertex buffer is uploaded whole: normals and colours as pyrender laid them out
            prim = b.mesh.primitives[0]
            host[:, 3:6] = prim.normals
            host[:, 6:10] = prim.color_0
        b.host = wp.array(host, dtype=float, device="cpu", pinned=self.on_cuda)
        b.dev = wp.array(b.host, device=self.device) if self.on_cuda else b.host

    def _cull(self, todo: list[Family], static: bool, outs: dict, count_only: bool) -> None:
        """The pose kernels for the families in ``todo``: culling, levels, and (unless ``count_only``) the instance
        data into ``outs`` (per batch: the mapped GL buffer or the staging array; a batch not in ``outs`` has no
        instance this frame, and its buffer stays unset)."""
        if static:
            self.counts.zero_()
        else:  # keep the static families' counts from the last culling
            for f in todo:
                self.counts[f.count_at:f.count_at + len(f.levels)].zero_()
        swarm = swarm_arrays(self.world, self.instances.root)
        swarm.perch = self.instances.perches
        for f in todo:
            far = far_level(f.levels[-1], outs)
            if f.butterflies:
                high, low = (parts(lv, outs) for lv in f.levels[:2])
                wp.launch(kp.butterfly_instances, f.n, inputs=[swarm, f.args, self.view, high, low, far,
                          int(count_only)], device=self.device)
            else:
                near = outs.get(id(f.levels[0][0]))
                wp.launch(kp.static_instances, f.n, inputs=[f.args, self.view, near, far, int(count_only)],
                          device=self.device)


def parts(level: list[Batch] | None, outs: dict) -> kp.Parts:
    """An instanced level's buffers in ``outs`` (body, left wing, right wing; a static mesh: body alone)."""
    p = kp.Parts()
    if level and not level[0].merged and not level[0].splat:
        bufs = [outs.get(id(b)) for b in level]
        p.body = bufs[0]
        if len(bufs) == 3:
            p.left, p.right = bufs[1], bufs[2]
    return p


def far_level(level: list | None, outs: dict) -> kp.Far:
    """A family's far level for the pose kernels: its way of drawing and, in ``outs``, its buffers."""
    if level and level[0].splat:
        return level[0].far  # its index list and template do not change
    far = kp.Far()
    if not level:
        far.mode = kp.FAR_NONE
    elif level[0].merged:
        far.mode = kp.FAR_MERGED
        far.vertices = outs.get(id(level[0]))
        far.mesh = level[0].template
    else:
        far.mode = kp.FAR_INSTANCED
        far.parts = parts(level, outs)
    return far
