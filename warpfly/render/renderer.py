"""SceneRenderer: a world drawn offscreen, composed of the package's parts (see ``__init__``'s docstring)."""

from __future__ import annotations

import pyrender
import warp as wp

from . import camera, scenery
from .gl import PyrenderGL
from .instances import Instances, resolve_far
from .poses import PoseUpload
from .settings import RenderSettings
from .splat import SplatLevel


class SceneRenderer:
    """Draws a :class:`warpfly.world.World` offscreen. ``draw()`` returns an (H, W, 3) uint8 frame.

    Every frame the pose kernels cull the butterflies and flowers against the view frustum and sort the visible
    ones into levels of detail by projected size, writing their instance transforms into the GL buffers of each
    level (:mod:`.poses`); each level's mesh is drawn with that many instances, and a splatted far level is
    rasterised into GL's frame (:mod:`.splat`).

    Of the world it reads ``swarm.state`` (pos, yaw, pitch, flap, feather), ``swarm.species``,
    ``swarm.species_id_np``, ``species_names``, ``flowers``, ``n``, ``time`` and ``device``.

    Args:
        world: the world to draw.
        settings: what and how to draw (:meth:`RenderSettings.from_scene`).
    """

    def __init__(self, world, settings: RenderSettings):
        self.world, self.settings = world, settings
        s = settings
        self.far = resolve_far(s.far, wp.get_device(world.device).is_cuda)
        self.scene = scenery.new_scene(s.sky_color, s.ground_color, s.world_size_cm, s.obstacles, s.flower_seed)
        self.instances = Instances(self.scene, world, self.far, s.detail, s.flower_seed)
        self.lens = camera.lens(s.camera, s.width, s.height, s.world_size_cm)
        self.cam_node = self.scene.add(self.lens, pose=camera.camera_pose(s.camera, 0.0, world))
        scenery.add_sun(self.scene)
        self.gl = PyrenderGL(s.width, s.height, s.samples, float_depth=self.far == "splat")
        self.poses = PoseUpload(self.instances, world, camera.focal_px(s.camera, s.height), s.use_interop)
        self.splat = SplatLevel(self.instances.splat_families, self.gl, world, self.instances.root, s.width,
                                s.height, s.use_interop)
        self._gl_ready = False
        self._view_proj = None  # this frame's world -> clip matrix (for the splat)

    def upload_poses(self) -> None:
        """Camera, culling, levels of detail and instance transforms for the current state, into the existing
        GL buffers (no mesh is re-created)."""
        if not self._gl_ready:
            self.gl.create_framebuffers(self.scene)  # (and every mesh's GL buffers: its image is discarded)
            self._gl_ready = True
            self.poses.register()
        self.gl.make_current()
        pose = camera.camera_pose(self.settings.camera, self.world.time, self.world)
        self.scene.set_pose(self.cam_node, pose)
        planes, self._view_proj = camera.frustum(self.lens, self.settings.width, self.settings.height, pose)
        self.poses.upload(pose, planes)

    def draw(self, flags: int | None = None, seg_node_map=None, *, upload: bool = True, color_only: bool = False):
        """Renders the current state: (colour (H, W, 3) uint8, depth (H, W) [cm] or None with ``color_only``);
        ``upload=False`` when :meth:`upload_poses` already ran for this frame."""
        if upload or not self._gl_ready:
            self.upload_poses()
        self.gl.make_current()
        f = pyrender.RenderFlags.NONE if flags is None else flags
        special = pyrender.RenderFlags.SEG | pyrender.RenderFlags.DEPTH_ONLY | pyrender.RenderFlags.RGBA
        if self.splat.families and not f & special:  # segmentation shows GL's meshes only (no splatted level)
            def read():
                return self.splat.read(self._view_proj, self.lens.znear, self.lens.zfar, color_only)
        elif color_only:
            read = "color"
        else:
            read = None
        if self.settings.shadows:
            f |= pyrender.RenderFlags.SHADOWS_DIRECTIONAL
        return self.gl.render(self.scene, f, seg_node_map, read)

    def drawn(self) -> dict:
        """Instances drawn in the last frame: butterflies per level (and culled), flower parts near / far."""
        return self.instances.drawn(self.world.n)

    def butterfly_nodes(self) -> list[pyrender.Node]:
        return [b.node for b in self.instances.butterfly_batches]

    @property
    def flower_nodes(self) -> list[pyrender.Node]:
        return self.instances.flower_nodes

    def paths(self) -> dict[str, str]:
        """How the frames are made (known after the first draw): GL's renderer, the pose upload and the splatted
        frame's read-back ("cuda-gl-interop" or through the host), and why interop is not used where it failed."""
        return {
            "gl_renderer": self.gl.name,
            "pose_upload": "cuda-gl-interop" if self.poses.interop else "host-copy",
            "pose_upload_note": "; ".join(e for e in (self.poses.error, self.splat.error) if e),
            "frame_readback": "cuda-gl-interop" if self.splat.readback_interop else "host",
        }

    @property
    def readback_s(self) -> float:
        """Total time spent reading frames back (colour-only draws and the splat's reads) [s]."""
        return self.gl.readback_s

    @property
    def splat_s(self) -> float:
        """Total time in the splat kernels [s]."""
        return self.splat.splat_s

    def close(self) -> None:
        self.gl.delete()
