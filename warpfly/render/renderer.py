"""SceneRenderer: a world drawn offscreen, composed of the package's parts (see ``__init__``'s docstring)."""

from __future__ import annotations

import math

import numpy as np
import pyrender
import warp as wp

from ..kernels import poses as kp
from . import camera, occlusion
from .gl import PyrenderGL, deterministic_draw_order
from .instances import Instances, resolve_far
from .poses import PoseUpload
from .scenery import Scenery
from .settings import RenderSettings
from .splat import SplatLevel

HELD = ("pos", "yaw", "pitch", "flap", "feather")  # the state a splatted far butterfly is drawn from (butterfly_pose)


class SceneRenderer:
    """Draws a :class:`warpfly.world.World` offscreen. ``draw()`` returns an (H, W, 3) uint8 frame.

    Every frame the pose kernels cull the butterflies and flowers against the view frustum and sort the visible
    ones into levels of detail by projected size, writing their instance transforms into the GL buffers of each
    level (:mod:`.poses`; the near levels' butterflies as sub-frame poses over the shutter, for the motion
    blur); each level's mesh is drawn with that many instances, after the sun's shadow map fitted to the view
    (:mod:`.scenery`), and a splatted far level is rasterised into GL's frame (:mod:`.splat`).

    Of the world it reads ``swarm.state`` (pos, vel, yaw, pitch, flap, feather, phase, stroke_from, stroke_to,
    stroke_freq, held, mode), ``swarm.species``, ``swarm.species_id_np``, ``species_names``, ``flowers``,
    ``scene`` (a flyby's default path), ``n``, ``time`` and ``device``.

    Args:
        world: the world to draw.
        settings: what and how to draw (:meth:`RenderSettings.from_scene`).
    """

    def __init__(self, world, settings: RenderSettings):
        self.world, self.settings = world, settings
        s = settings
        self.far = resolve_far(s.far, wp.get_device(world.device).is_cuda)
        self.scene = pyrender.Scene(bg_color=[*s.look.sky_horizon, 1.0], ambient_light=[0.0, 0.0, 0.0])
        deterministic_draw_order(self.scene)  # before any node: every node set ordered as added
        self.lens = camera.lens(s.camera, s.width, s.height, s.world_size_cm)
        self.scenery = Scenery(self.scene, s.look, self.lens.zfar, s.obstacles, s.flower_seed,
                               terrain=s.world_size_cm if s.terrain else None)
        # motion blur: sub-frame poses from the beat's state (a replayed trajectory has none: one pose)
        self.copies = s.blur_poses if s.shutter_s > 0 and getattr(world, "sub_frame_poses", True) else 1
        wings = [max(n, self.copies) if self.copies > 1 else 1 for n in (s.blur_poses_low, s.blur_poses_high)]
        self.wing_copies = tuple(wings)  # the most sub-frame poses a wing is drawn at, low and high level
        ax, ay = s.tuft_area_cm
        tufts = (round(s.look.grass_tufts_per_m2 * ax * ay / 1.0e4), ax, ay)
        self.instances = Instances(self.scene, world, self.far, s.detail, s.flower_seed, self.copies, tufts,
                                   wing_copies=tuple(wings), plants_vary=s.plant_variation,
                                   grass_vary=s.grass_variation)
        self.camera = camera.make_camera(s.camera, world, s.clip_seconds)
        self.cam_node = self.scene.add(self.lens, pose=np.eye(4))
        self.gl = PyrenderGL(s.width, s.height, s.samples, float_depth=self.far == "splat")
        self.haze_end_cm = 0.98 * self.scenery.sky_radius  # the haze is complete before the sky dome
        self.gl.shaders.set_uniforms(**s.look.uniforms(self.haze_end_cm), u_copies=self.copies,
                                     u_samples=s.samples, u_time=0.0, u_frame=0,
                                     u_shadow=(0.001, 0.0, 0.0, 1.0), u_ao=(0.0, 0.0, 0.0, 0.0))
        if s.ambient_occlusion:
            prints = occlusion.footprints(self.instances.stem_feet, self.instances.tufts, s.obstacles)
            if len(prints):
                image, where = occlusion.bake(prints)
                self.gl.shaders.set_uniforms(**self.scenery.occlude(occlusion.ground_texture(image), where))
        self.poses = PoseUpload(self.instances, world, camera.focal_px(s.camera, s.height), s.use_interop,
                                shutter_s=s.shutter_s if self.copies > 1 else 0.0, gap_px=s.blur_gap_px)
        self.splat = SplatLevel(self.instances.splat_families, self.gl, world, self.instances.root, s.width,
                                s.height, s.use_interop, s.look)
        self._gl_ready = False
        self._view_proj = None  # this frame's world -> clip matrix (for the splat)
        self._pose = np.eye(4)
        self._clock = (0.0, 0)  # the posed state's time [s] and frame (the shaders' u_time, the blur's dither)
        self.frames = 0  # frames drawn
        self._held = None  # the far level's copy of the posed state (see hold_state)
        self.no_cast = [*self.scenery.no_cast, *(b.mesh for b in self.instances.far_batches),
                        *(b.mesh for b in self.instances.tuft_batches)]

    def upload_poses(self) -> None:
        """Camera, culling, levels of detail and instance transforms for the current state, into the existing
        GL buffers (no mesh is re-created)."""
        if not self._gl_ready:
            self.gl.create_framebuffers(self.scene)  # (and every mesh's GL buffers: its image is discarded)
            self._gl_ready = True
            self.poses.register()
        self.gl.make_current()
        pose = self.camera.pose(self.world)
        self._pose = pose
        self.scene.set_pose(self.cam_node, pose)
        self.scenery.follow(self.scene, pose[:3, 3])
        planes, self._view_proj = camera.frustum(self.lens, self.settings.width, self.settings.height, pose)
        self.poses.upload(pose, planes)
        # the blur's dither follows the clip's frame (not this renderer's count): a window of the clip rendered
        # on its own (render --start-frame, --chunks) draws the frames one render of the whole clip draws
        frame = getattr(self.world, "frame", None)
        self._clock = (float(self.world.time), int(frame if frame is not None else self.frames))
        if self._held is not None:
            s, h = self.world.swarm.state, self._held
            for name in HELD:
                wp.copy(getattr(h, name), getattr(s, name))

    def hold_state(self) -> None:
        """From now on :meth:`upload_poses` also copies the state the splatted far level is drawn from (its
        positions and angles, :data:`HELD`, on the device), so that the world may go on to the next frame (on
        another stream) while this one is drawn: everything a frame draws is then taken at its pose upload."""
        if self._held is not None or not self.splat.families:
            return
        s = self.world.swarm.state
        h = kp.Butterflies()
        for name in HELD:
            setattr(h, name, wp.empty_like(getattr(s, name)))
        h.root = self.instances.root
        self._held = self.splat.held = h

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
                return self.splat.read(self._view_proj, self.lens.znear, self.lens.zfar, color_only,
                                       eye=self._pose[:3, 3], haze_end=self.haze_end_cm)
        elif color_only:
            read = "color"
        else:
            read = None
        shadow = None
        uniforms = {"u_time": self._clock[0], "u_frame": self._clock[1]}
        if self.settings.shadows and not f & special:
            shadow, more = self.shadow()
            uniforms |= more
        self.gl.shaders.set_uniforms(**uniforms)
        self.frames += 1
        return self.gl.render(self.scene, f, seg_node_map, read, shadow=shadow)

    def shadow(self):
        """This frame's shadow map (fitted to what the camera sees up to the shadow distance) and its uniforms."""
        s = self.settings
        top = max(self.scenery.top_cm, s.world_size_cm[2])
        sh, uniforms = self.scenery.shadow(self._pose, math.radians(s.camera.fov_deg), s.width / s.height,
                                           self.lens.znear, min(s.shadow_distance_cm, self.lens.zfar),
                                           s.shadow_map_px, top, s.shadow_softness_cm)
        sh.no_cast = self.no_cast
        return sh, uniforms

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
