"""What every frame shows besides the instances: the sky dome, the sun, the ground to the horizon, the rocks and
trees of the obstacles, and the sun's shadow map fitted to the view."""

from __future__ import annotations

import math

import numpy as np
import pyrender
import trimesh

from ..assets import terrain as land
from ..assets.common import shaded
from ..assets.scenery import cloud_texture, grass_texture, ground_colors, ground_mesh, rock_mesh, tree_mesh
from .camera import look_at
from .gl import Shadow
from .instances import lit_mesh
from .look import KIND_GROUND, KIND_SKY, Look, material
from .occlusion import SOLID

SKY_RADIUS = 0.9  # the sky dome's radius in units of the far plane (the ground reaches it: no edge)
CONTACT = True  # rocks and trunks darker where they meet the ground (contact shading; False: as before issue 30)


class Scenery:
    """The sky, the sun, the ground and the obstacles of a pyrender scene.

    The sky dome and the ground follow the camera (:meth:`follow`): the dome is centred on it, the ground is a
    plane under it out to the dome, textured by world position (so it does not move with it). Obstacles are
    rocks (spheres) and trees (cylinders: the trunk is the obstacle, a canopy above it). The sky and the ground
    cast no shadows (:attr:`no_cast`).

    Args:
        scene: the pyrender scene.
        look: the sun, sky and grass.
        zfar: the camera's far plane [cm].
        obstacles: the scene's (:class:`warpfly.scene.Obstacle`).
        seed: the grass texture's and the obstacles' seed.
        terrain: the world's size [cm] to draw hills and a tree line around (:mod:`warpfly.assets.terrain`: flat
            over the flown area), or None: a flat ground plane under the camera to the horizon.
    """

    def __init__(self, scene: pyrender.Scene, look: Look, zfar: float, obstacles, seed: int, terrain=None):
        self.look, self.zfar = look, zfar
        self.sky_radius = radius = SKY_RADIUS * zfar
        dome = trimesh.creation.icosphere(subdivisions=3, radius=radius)
        # its upper part only, down to 3 degrees below the horizon: the ground hides the rest (from cameras up to
        # 0.05 of the far plane high), and a fragment of the dome costs its shader even where the ground covers it
        faces = dome.faces[dome.vertices[dome.faces][:, :, 2].max(axis=1) > -0.05 * radius]
        positions = dome.vertices[faces[:, ::-1]].reshape(-1, 3).astype(np.float32)  # wound to face inwards
        sky = pyrender.Primitive(positions=positions, texcoord_0=np.zeros((len(positions), 2), np.float32),
                                 material=material(KIND_SKY, cloud_texture(seed) if look.clouds > 0 else None))
        self.sky = scene.add(pyrender.Mesh([sky]))
        texture = grass_texture(seed)
        self.terrain = terrain is not None
        extra = []
        if self.terrain:  # static, in world coordinates (its heights belong to places, not to the view)
            hills, trees = land.land(terrain, zfar, seed)
            n = len(hills.vertices)
            ground = pyrender.Primitive(positions=hills.vertices.astype(np.float32),
                                        normals=np.asarray(hills.vertex_normals, np.float32),
                                        indices=hills.faces.astype(np.uint32),
                                        texcoord_0=np.zeros((n, 2), np.float32), color_0=np.ones((n, 4), np.float32),
                                        material=material(KIND_GROUND, texture))
            extra = [scene.add(lit_mesh(trees))]
        else:
            half = zfar  # beyond the dome in every direction
            quad = np.array([[-half, -half, 0], [half, -half, 0], [half, half, 0], [-half, -half, 0], [half, half, 0],
                             [-half, half, 0]], np.float32)
            ground = pyrender.Primitive(positions=quad, normals=np.tile([0.0, 0.0, 1.0], (6, 1)).astype(np.float32),
                                        texcoord_0=np.zeros((6, 2), np.float32),
                                        color_0=np.ones((6, 4), np.float32),
                                        material=material(KIND_GROUND, texture))
        self.far_land = extra  # the tree line (casts no shadow: beyond the shadow's reach)
        self.ground = scene.add(pyrender.Mesh([ground]))
        self.sun = scene.add(pyrender.DirectionalLight(color=list(look.sun_color), intensity=look.sun_intensity),
                             pose=look_at(1000.0 * np.asarray(look.sun_dir), [0.0, 0.0, 0.0]))
        self.obstacles = [scene.add(lit_mesh(m)) for m in obstacle_meshes(obstacles, seed, look.tree_canopies)]
        self.top_cm = max([ob.center_cm[2] + (ob.radius_cm if ob.shape == "sphere" else 1.6 * ob.height_cm)
                           for ob in obstacles] + [0.0])  # the highest that casts a shadow

    def occlude(self, texture, where) -> dict:
        """Gives the ground its ambient occlusion (:mod:`.occlusion`: the texture and its placement (x0, y0, 1 /
        width, 1 / height)); returns the shaders' uniform. Before the first draw (textures are uploaded then)."""
        self.ground.mesh.primitives[0].material.occlusionTexture = texture
        return {"u_ao": tuple(float(v) for v in where)}

    @property
    def no_cast(self) -> list:
        """Meshes that cast no shadow."""
        return [self.sky.mesh, self.ground.mesh, *(node.mesh for node in self.far_land)]

    def follow(self, scene: pyrender.Scene, eye) -> None:
        """The sky dome around the camera at ``eye`` [cm], the ground under it."""
        scene.set_pose(self.sky, _translation(eye))
        if not self.terrain:
            scene.set_pose(self.ground, _translation([eye[0], eye[1], 0.0]))

    def shadow(self, view_pose: np.ndarray, yfov: float, aspect: float, znear: float, distance_cm: float,
               size: int, top_cm: float, softness_cm: float) -> tuple[Shadow, dict]:
        """The sun's shadow map for a camera at ``view_pose`` (camera-to-world) seeing ``distance_cm`` far: an
        orthographic box along the sun around what that camera sees of the ground and the air up to ``top_cm``
        (everything that can cast a shadow into the view lies inside it, towards the sun), in a light frame fixed in
        the world, its size in steps and its origin snapped to whole texels so that shadows do not crawl as the
        camera moves. Returns the :class:`Shadow` (its ``no_cast`` empty) and the shaders' shadow uniforms."""
        corners = frustum_corners(view_pose, yfov, aspect, znear, distance_cm)
        pts = np.vstack([np.column_stack([corners[:, :2], np.full(8, z)]) for z in (0.0, top_cm)])
        sun = np.asarray(self.look.sun_dir)
        # the light's frame is fixed in the world (not centred on the view), and the box's width is rounded up to
        # a step of 2^(1/4): a camera that moves keeps the texel grid where it was on the ground
        light_pose = look_at(sun * 1.0e4, np.zeros(3))
        view = np.linalg.inv(light_pose)
        q = (view[:3, :3] @ pts.T).T + view[:3, 3]
        lo, hi = q.min(axis=0), q.max(axis=0)
        width = 2.0 ** (math.ceil(4.0 * math.log2(float(max(hi[0] - lo[0], hi[1] - lo[1], 1.0)) * 1.02)) / 4.0)
        texel = width / size
        cx = math.floor(0.5 * (lo[0] + hi[0]) / texel) * texel
        cy = math.floor(0.5 * (lo[1] + hi[1]) / texel) * texel
        near, far = -hi[2] - 10.0, -lo[2] + 10.0  # the camera looks along -z: depth = -z
        proj = np.eye(4)
        proj[0, 0] = proj[1, 1] = 2.0 / width
        proj[0, 3], proj[1, 3] = -2.0 * cx / width, -2.0 * cy / width
        proj[2, 2] = -2.0 / (far - near)
        proj[2, 3] = -(far + near) / (far - near)
        depth_range = far - near
        uniforms = {"u_shadow": (max(softness_cm, 0.75 * texel) / width, 1.5 * texel, 0.6 * texel / depth_range, 0.0)}
        return Shadow(view=view, proj=proj, size=size), uniforms


def obstacle_meshes(obstacles, seed: int, canopies: bool = True) -> list[trimesh.Trimesh]:
    """The obstacles as drawn, in world coordinates [cm]: rocks (spheres) and trees (cylinders: the trunk is the
    obstacle, with a canopy above it unless ``canopies`` is off); ``seed`` shapes them. With CONTACT, each vertex
    shows 1 - s exp(-z / (f r)) of its light, z its height over the ground, s, f = occlusion.SOLID, r the rock's
    radius or the trunk's foot's (1.45 of its radius)."""
    out = []
    for k, ob in enumerate(obstacles):
        if ob.shape == "sphere":
            m = rock_mesh(ob.radius_cm, seed=seed + k)
        else:
            m = tree_mesh(ob.radius_cm, ob.height_cm, seed=seed + k, canopy=canopies)
        m.apply_translation(ob.center_cm)
        if CONTACT:  # darker where it meets the ground (as the ground is around it: occlusion.SOLID)
            size = ob.radius_cm * (1.0 if ob.shape == "sphere" else 1.45)
            z = np.maximum(m.vertices[:, 2], 0.0)
            m.visual.vertex_colors = shaded(np.asarray(m.visual.vertex_colors),
                                            1.0 - SOLID[0] * np.exp(-z / (SOLID[1] * size)))
        out.append(m)
    return out


def static_meshes(ground_color, world_size_cm, obstacles, ground_seed: int, canopies: bool = True,
                  zfar_cm: float | None = None):
    """For exporters (warpfly.export), in world coordinates [cm]: the ground, the tree line and the obstacles as
    the renderer draws them (:func:`obstacle_meshes`). With ``zfar_cm`` (the camera's far plane: ``[render]
    terrain`` on) the ground and the tree line are the renderer's (:func:`warpfly.assets.terrain.land`), the
    ground coloured ``ground_color`` with ``ground_seed``'s variation (the renderer textures it instead); without,
    the ground is a plane of 2.5 times the world's extent and there is no tree line (None)."""
    if zfar_cm is None:
        sx, sy, _ = world_size_cm
        ground, trees = ground_mesh(2.5 * sx, 2.5 * sy, ground_color, seed=ground_seed), None
    else:
        ground, trees = land.land(world_size_cm, zfar_cm, ground_seed)
        ground.visual.vertex_colors = ground_colors(len(ground.vertices), ground_color, ground_seed)
    return ground, trees, obstacle_meshes(obstacles, ground_seed, canopies)


def _translation(t) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = t
    return m


def frustum_corners(pose: np.ndarray, yfov: float, aspect: float, near: float, far: float) -> np.ndarray:
    """The 8 corners (world frame) of a perspective camera's view between distances ``near`` and ``far`` (pyrender:
    the camera looks along its -z, +y up; ``pose`` camera-to-world)."""
    t = math.tan(0.5 * yfov)
    out = []
    for d in (near, far):
        for sx in (-1, 1):
            for sy in (-1, 1):
                out.append([sx * d * t * aspect, sy * d * t, -d, 1.0])
    return (pose @ np.array(out).T).T[:, :3]
