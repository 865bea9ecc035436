"""What a :class:`~warpfly.render.SceneRenderer` is told: plain values, taken from a scene or given."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..scene import Camera, Obstacle, Scene, flower_area
from .look import Look


@dataclass(frozen=True)
class RenderSettings:
    """How a renderer draws a world. Build it with :meth:`from_scene` (and change fields with ``overrides``).

    Attributes:
        width, height: frame size [px].
        camera: the camera (its mode, lens and path).
        detail: butterfly meshes: "auto" (level of detail by size on screen), "high" or "low".
        far: how the far level is drawn: "auto" (splat on CUDA, else instanced), "instanced", "merged", "splat".
        samples: multisample anti-aliasing samples per pixel (0: off).
        shadows: the sun's shadows (a shadow map fitted to the view).
        look: sun, sky, haze, grass, wind (:class:`~warpfly.render.look.Look`).
        world_size_cm: the world box (x, y, z) [cm]: the camera sees 4 diagonals far, the ground reaches there.
        obstacles: drawn as rocks (spheres) and trees (cylinders: the trunk; a canopy above it).
        flower_seed: the flower field's seed (the grass's pattern and tufts, the flowers' spin).
        use_interop: on CUDA, write the GL buffers through CUDA-OpenGL interop when it works (False: always
            through the host).
        shadow_map_px: the shadow map's size [texels per side].
        shadow_distance_cm: shadows are drawn up to this far from the camera [cm].
        shadow_softness_cm: width of a shadow's soft edge [cm].
        shutter_s: exposure per frame [s] (0: no motion blur).
        blur_poses: sub-frame poses of a butterfly's body over the exposure (and of its wings where the next two
            are 0) ...
        blur_poses_low, blur_poses_high: ... and of its wings at the low and the high level (they sweep many
            pixels: with few poses the blur shows discrete copies of them), at least ``blur_poses``, at most 63;
        blur_gap_px: a butterfly's wings take only as many of those poses (blur_poses, twice that ... halving) as
            keep their tips' steps between poses under this on screen [px] (0: all of them).
        clip_seconds: the clip's length [s] (a flyby's default path time).
        tuft_area_cm: the area the grass tufts cover (the flower field's) [cm].
        ambient_occlusion: the ground darker around what stands on it (stems, tufts, rocks, trunks; baked once:
            :mod:`warpfly.render.occlusion`).
        plant_variation: each flower's stem leans and bows its own way, with 2-3 leaves (False: straight stems,
            two leaves each; :func:`warpfly.render.plants.stems`).
        terrain: hills rising beyond the flown area (flat over it) with a tree line on them
            (:mod:`warpfly.assets.terrain`; False: a flat ground plane to the horizon).
        grass_variation: denser grass near the camera thinning with distance, each tuft's hue and value its own
            (:func:`warpfly.render.plants.tuft_tiers`; False: the scene's tufts per m2, one colour).
    """

    width: int
    height: int
    camera: Camera
    detail: str
    far: str
    samples: int
    shadows: bool
    look: Look
    world_size_cm: tuple[float, float, float]
    obstacles: tuple[Obstacle, ...]
    flower_seed: int
    use_interop: bool = True
    shadow_map_px: int = 2048
    shadow_distance_cm: float = 1500.0
    shadow_softness_cm: float = 0.6
    shutter_s: float = 0.0
    blur_poses: int = 8
    blur_poses_low: int = 4
    blur_poses_high: int = 32
    blur_gap_px: float = 4.0
    clip_seconds: float = 10.0
    tuft_area_cm: tuple[float, float] = (0.0, 0.0)
    plant_variation: bool = True
    ambient_occlusion: bool = True
    terrain: bool = True
    grass_variation: bool = True

    @classmethod
    def from_scene(cls, scene: Scene, **overrides) -> RenderSettings:
        """The settings of a scene's [render], [camera], [world], obstacles and flower field; ``overrides``
        (field=value; a value None keeps the scene's) replace them."""
        r, w = scene.render, scene.world
        area = flower_area(scene)
        settings = cls(width=r.width, height=r.height, camera=scene.camera, detail=r.detail, far=r.far,
                       samples=r.samples, shadows=r.shadows, look=Look.from_world(w), world_size_cm=tuple(w.size_cm),
                       obstacles=tuple(scene.behaviour.obstacles), flower_seed=scene.flowers.seed,
                       shadow_map_px=r.shadow_map_px, shadow_distance_cm=r.shadow_distance_cm,
                       shadow_softness_cm=r.shadow_softness_cm, shutter_s=r.shutter_deg / 360.0 / r.fps,
                       blur_poses=r.blur_poses, clip_seconds=r.seconds, tuft_area_cm=(area[0], area[1]),
                       plant_variation=r.plant_variation, ambient_occlusion=r.ambient_occlusion,
                       terrain=r.terrain, grass_variation=r.grass_variation)
        return replace(settings, **{k: v for k, v in overrides.items() if v is not None})
