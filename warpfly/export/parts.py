"""Every butterfly part's pose per frame and the meshes the export writes (as the renderer draws them)."""

from __future__ import annotations

from typing import NamedTuple

import numpy as np
import trimesh
import warp as wp

from ..kernels import export as kx


# ---------------------------------------------------------------------- every instance's pose, per frame
class InstancePoses:
    """Positions, quaternions (x, y, z, w) and optionally 4x4 matrices of every butterfly part, computed on the
    world's device by kernels/export.py; per species a block of 3 n_k rows (bodies, left wings, right wings). A
    perched butterfly stands on its flower's head as the renderer draws it (the perches of the world's scene:
    its flower seed and [render] plant_variation, warpfly.render.plants.perches).

    Attributes:
        blocks: per species (name, species index, first row, butterflies).
    """

    def __init__(self, world, matrices: bool = False):
        from ..render.instances import wing_roots
        from ..render.plants import perch_closed, perch_lift, perches

        self.world = world
        sw = world.swarm
        dev = world.device
        sid = sw.species_id_np
        n = len(sid)
        self.blocks, first, count = [], np.zeros(n, np.int32), np.zeros(n, np.int32)
        lift, closed = np.zeros(n, np.float32), np.zeros(n, np.float32)
        row = 0
        for k, name in enumerate(world.species_names):
            members = np.flatnonzero(sid == k)
            first[members] = row + np.arange(len(members))
            count[members] = len(members)
            if len(members):
                self.blocks.append((name, k, row, len(members)))
                lift[members] = perch_lift(sw.species[k], name)
                closed[members] = perch_closed(sw.species[k])
            row += 3 * len(members)
        self.rows = row
        self.first = wp.array(first, dtype=int, device=dev)
        self.count = wp.array(count, dtype=int, device=dev)
        self.lift = wp.array(lift, dtype=float, device=dev)
        self.closed = wp.array(closed, dtype=float, device=dev)
        self.root = wp.array(wing_roots(sw), dtype=wp.vec3, device=dev)
        sc = world.scene
        self.perches = perches(world.flowers, sc.flowers.seed, dev, sc.render.plant_variation)
        self.pos = wp.zeros(row, dtype=wp.vec3, device=dev)
        self.rot = wp.zeros(row, dtype=wp.quat, device=dev)
        self.matrices = wp.zeros(row, dtype=wp.mat44, device=dev) if matrices else None

    def compute(self):
        """This frame's (positions (rows, 3) float32 [cm], quaternions (rows, 4) float32, matrices or None)."""
        from ..render.poses import swarm_arrays

        b = swarm_arrays(self.world, self.root)
        b.perch = self.perches
        wp.launch(kx.instance_transforms, len(self.world.swarm.species_id_np),
                  inputs=[b, self.first, self.count, self.lift, self.closed, self.pos, self.rot, self.matrices],
                  device=self.world.device)
        m = self.matrices.numpy() if self.matrices is not None else None
        return self.pos.numpy(), self.rot.numpy(), m


def butterfly_meshes(world) -> dict[str, list]:
    """Per species name: the body, left wing and right wing meshes the renderer draws at high detail."""
    from ..assets import butterflies

    out = {}
    for k, name in enumerate(world.species_names):
        sp = world.swarm.species[k]
        res = butterflies.WING_RES["high"]
        out[name] = [butterflies.body_mesh(sp, name, "high"), butterflies.wing_mesh(sp, name, +1, res),
                     butterflies.wing_mesh(sp, name, -1, res)]
    return out


class Static(NamedTuple):
    """What does not move in an export, as the renderer draws it (:func:`static_parts`)."""

    ground: trimesh.Trimesh
    tree_line: trimesh.Trimesh | None  # (None with [render] terrain off)
    solids: list  # the obstacles' meshes
    flowers: list  # the instanced parts: (their (n, 4, 4) transforms, the near mesh)
    stems: trimesh.Trimesh | None  # leaning stems, placed (None where there are none)


def static_parts(loaded, world) -> Static:
    """The ground, the tree line and the obstacles (warpfly.render.scenery.static_meshes: with [render] terrain
    the hills out past the camera's far plane), and the flowers as drawn (warpfly.render.plants.flower_parts with
    the scene's [render] plant_variation): the instanced parts, per part (its (n, 4, 4) transforms, its near mesh),
    and the parts whose transforms shear (leaning stems: neither a USD PointInstancer nor a glTF node holds a
    shear) merged into one mesh, placed."""
    from ..render.camera import lens
    from ..render.plants import flower_parts
    from ..render.scenery import static_meshes

    sc = loaded.scene
    zfar = lens(sc.camera, sc.render.width, sc.render.height, sc.world.size_cm).zfar if sc.render.terrain else None
    ground, trees, solids = static_meshes(sc.world.ground_color, sc.world.size_cm, sc.behaviour.obstacles,
                                          sc.flowers.seed, canopies=sc.world.tree_canopies, zfar_cm=zfar)
    instanced, baked = [], []
    for poses, near, _far, _size in flower_parts(world.flowers, sc.flowers.seed, vary=sc.render.plant_variation):
        if sheared(poses):
            baked.append(placed(near, poses))
        else:
            instanced.append((poses, near))
    return Static(ground, trees, solids, instanced, trimesh.util.concatenate(baked) if baked else None)


def sheared(m: np.ndarray, tol: float = 1e-6) -> bool:
    """Whether any of the (n, 4, 4) transforms ``m`` is not a rotation and a scale per axis (its columns not
    orthogonal)."""
    a = m[:, :3, :3]
    g = np.einsum("nij,nik->njk", a, a)  # columns' dot products
    off = g - np.einsum("njj->nj", g)[:, :, None] * np.eye(3)
    return bool(np.any(np.abs(off) > tol * np.einsum("njj->n", g)[:, None, None]))


def placed(tm: trimesh.Trimesh, poses: np.ndarray) -> trimesh.Trimesh:
    """Copies of ``tm`` (its vertex colours kept) moved by each of the (n, 4, 4) ``poses``, as one mesh."""
    v = np.asarray(tm.vertices, float)
    moved = np.einsum("nij,vj->nvi", poses[:, :3, :3], v) + poses[:, None, :3, 3]
    faces = np.asarray(tm.faces)[None] + (len(v) * np.arange(len(poses)))[:, None, None]
    colors = np.tile(np.asarray(tm.visual.vertex_colors), (len(poses), 1))
    return trimesh.Trimesh(moved.reshape(-1, 3), faces.reshape(-1, 3), vertex_colors=colors, process=False)


def decompose(m: np.ndarray):
    """(n, 4, 4) transforms without shear -> translations (n, 3), unit quaternions (n, 4) as (x, y, z, w),
    scales (n, 3)."""
    t = m[:, :3, 3]
    s = np.linalg.norm(m[:, :3, :3], axis=1)
    r = m[:, :3, :3] / s[:, None, :]
    w = np.sqrt(np.maximum(0.0, 1.0 + r[:, 0, 0] + r[:, 1, 1] + r[:, 2, 2])) / 2
    x = np.sqrt(np.maximum(0.0, 1.0 + r[:, 0, 0] - r[:, 1, 1] - r[:, 2, 2])) / 2
    y = np.sqrt(np.maximum(0.0, 1.0 - r[:, 0, 0] + r[:, 1, 1] - r[:, 2, 2])) / 2
    z = np.sqrt(np.maximum(0.0, 1.0 - r[:, 0, 0] - r[:, 1, 1] + r[:, 2, 2])) / 2
    x = np.copysign(x, r[:, 2, 1] - r[:, 1, 2])
    y = np.copysign(y, r[:, 0, 2] - r[:, 2, 0])
    z = np.copysign(z, r[:, 1, 0] - r[:, 0, 1])
    return t, np.column_stack([x, y, z, w]), s


