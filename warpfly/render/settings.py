"""What a :class:`~warpfly.render.SceneRenderer` is told: plain values, taken from a scene or given."""

from __future__ import annotations

from dataclasses import dataclass, replace

from ..scene import Camera, Obstacle, Scene


@dataclass(frozen=True)
class RenderSettings:
    """How a renderer draws a world. Build it with :meth:`from_scene` (and change fields with ``overrides``).

    Attributes:
        width, height: frame size [px].
        camera: the camera (its mode, lens and path).
        detail: butterfly meshes: "auto" (level of detail by size on screen), "high" or "low".
        far: how the far level is drawn: "auto" (splat on CUDA, else instanced), "instanced", "merged", "splat".
        samples: multisample anti-aliasing samples per pixel (0: off).
        shadows: directional shadows (pyrender's shadow pass).
        sky_color, ground_color: RGB in [0, 1].
        world_size_cm: the world box (x, y, z) [cm]: the ground covers 2.5 times its x, y; the camera sees
            4 diagonals far.
        obstacles: drawn as grey spheres (boulders) and brown cylinders (trunks).
        flower_seed: the flower field's seed (the ground's colour variation, the flowers' spin).
        use_interop: on CUDA, write the GL buffers through CUDA-OpenGL interop when it works (False: always
            through the host).
    """

    width: int
    height: int
    camera: Camera
    detail: str
    far: str
    samples: int
    shadows: bool
    sky_color: tuple[float, float, float]
    ground_color: tuple[float, float, float]
    world_size_cm: tuple[float, float, float]
    obstacles: tuple[Obstacle, ...]
    flower_seed: int
    use_interop: bool = True

    @classmethod
    def from_scene(cls, scene: Scene, **overrides) -> RenderSettings:
        """The settings of a scene's [render], [camera], [world], obstacles and flower seed; ``overrides``
        (field=value; a value None keeps the scene's) replace them."""
        r, w = scene.render, scene.world
        settings = cls(width=r.width, height=r.height, camera=scene.camera, detail=r.detail, far=r.far,
                       samples=r.samples, shadows=r.shadows, sky_color=tuple(w.sky_color),
                       ground_color=tuple(w.ground_color), world_size_cm=tuple(w.size_cm),
                       obstacles=tuple(scene.behaviour.obstacles), flower_seed=scene.flowers.seed)
        return replace(settings, **{k: v for k, v in overrides.items() if v is not None})
