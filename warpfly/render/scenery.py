"""What every frame shows besides the instances: the sky, the light, the ground and the obstacles."""

from __future__ import annotations

import numpy as np
import pyrender
import trimesh

from .. import assets
from .camera import look_at

SUN_FROM = (300.0, -200.0, 800.0)  # the directional light shines from here [cm] towards the origin
SUN_COLOR, SUN_INTENSITY, AMBIENT = (1.0, 0.97, 0.9), 3.2, 0.45
OBSTACLE_RGB = {"sphere": (0.52, 0.50, 0.47), "cylinder": (0.40, 0.28, 0.18)}  # a boulder, a tree trunk


def new_scene(sky_color, ground_color, world_size_cm, obstacles, ground_seed: int) -> pyrender.Scene:
    """A pyrender scene with the sky colour, the ambient light, the ground (2.5 times the world's extent, with
    ``ground_seed``'s colour variation) and the obstacles (:class:`warpfly.scene.Obstacle`) in it."""
    scene = pyrender.Scene(bg_color=list(sky_color) + [1.0], ambient_light=[AMBIENT] * 3)
    ground, solids = static_meshes(ground_color, world_size_cm, obstacles, ground_seed)
    scene.add(pyrender.Mesh.from_trimesh(ground, smooth=False))
    for m in solids:
        scene.add(pyrender.Mesh.from_trimesh(m))
    return scene


def static_meshes(ground_color, world_size_cm, obstacles, ground_seed: int):
    """The ground mesh and one mesh per obstacle, in world coordinates [cm] (see :func:`new_scene`)."""
    sx, sy, _ = world_size_cm
    ground = assets.ground_mesh(2.5 * sx, 2.5 * sy, ground_color, seed=ground_seed)
    solids = []
    for ob in obstacles:
        if ob.shape == "sphere":
            m = trimesh.creation.icosphere(subdivisions=3, radius=ob.radius_cm)
            m.apply_translation(ob.center_cm)
        else:
            m = trimesh.creation.cylinder(radius=ob.radius_cm, height=ob.height_cm, sections=24)
            m.apply_translation(np.asarray(ob.center_cm) + [0.0, 0.0, ob.height_cm / 2])
        m.visual.vertex_colors = (np.array(OBSTACLE_RGB[ob.shape] + (1.0,)) * 255).astype(np.uint8)
        solids.append(m)
    return ground, solids


def add_sun(scene: pyrender.Scene) -> None:
    sun = pyrender.DirectionalLight(color=list(SUN_COLOR), intensity=SUN_INTENSITY)
    scene.add(sun, pose=look_at(SUN_FROM, [0.0, 0.0, 0.0]))
