"""``warpfly export --format glb``: one frame as glTF binary (trimesh)."""

from __future__ import annotations

import math

import numpy as np

from ..io import GLB_SUFFIXES, atomic_output, check_output_path
from .look import WING_OPACITY_THRESHOLD, wing_textures
from .parts import InstancePoses, butterfly_meshes, static_parts


def textured(wing):
    """A wing (warpfly.assets.butterflies.TexturedMesh) as a trimesh whose glTF material is its texture, its alpha
    a cut-out (alphaMode MASK at WING_OPACITY_THRESHOLD), double-sided."""
    import trimesh
    from PIL import Image

    mat = trimesh.visual.material.PBRMaterial(baseColorTexture=Image.fromarray(wing.image, "RGBA"), alphaMode="MASK",
                                              alphaCutoff=WING_OPACITY_THRESHOLD, doubleSided=True,
                                              metallicFactor=0.0, roughnessFactor=0.6)
    m = wing.mesh.copy()
    m.visual = trimesh.visual.TextureVisuals(uv=wing.uv, material=mat)
    return m


def export_glb(loaded, out, *, device: str = "cpu", frame: int = 0, world=None) -> dict:
    """Writes frame ``frame`` of ``loaded`` as a glTF binary (.glb): the same meshes, one node per butterfly part
    and flower part (shared meshes), the wings textured (:func:`textured`), metres and +Y up as glTF wants (a root
    node scales and turns the scene)."""
    import trimesh

    from ..world import World

    out = check_output_path(out, GLB_SUFFIXES, "--out")
    if world is None:
        world = World(loaded, device=device, fps=loaded.scene.render.fps)
    world.advance_to(frame)
    sc = trimesh.Scene()
    root = "warpfly"  # under the base frame ("world"): it turns cm, Z up into m, Y up
    to_gltf = trimesh.transformations.rotation_matrix(-math.pi / 2, [1, 0, 0]) @ np.diag([0.01, 0.01, 0.01, 1.0])
    sc.graph.update(frame_from=sc.graph.base_frame, frame_to=root, matrix=to_gltf)
    ground, solids, flowers = static_parts(loaded, world)
    sc.add_geometry(ground, geom_name="ground", node_name="ground", parent_node_name=root)
    for k, m in enumerate(solids):
        sc.add_geometry(m, geom_name=f"obstacle_{k}", node_name=f"obstacle_{k}", parent_node_name=root)
    for j, (poses, near, _far, _size) in enumerate(flowers):
        sc.geometry[f"flower_part_{j}"] = near
        for i, m in enumerate(poses):
            sc.graph.update(frame_from=root, frame_to=f"flower_part_{j}_{i}", matrix=m, geometry=f"flower_part_{j}")
    poses = InstancePoses(world, matrices=True)
    _, _, mats = poses.compute()
    meshes = butterfly_meshes(world)
    wings = wing_textures(world)
    for name, _k, row, n in poses.blocks:
        for p, (part, tm) in enumerate(zip(("body", "left_wing", "right_wing"), meshes[name])):
            geom = f"{name}_{part}"
            sc.geometry[geom] = tm if part == "body" else textured(wings[name][part])
            for i in range(n):
                sc.graph.update(frame_from=root, frame_to=f"{name}_{i}_{part}",
                                matrix=np.asarray(mats[row + p * n + i], np.float64), geometry=geom)
    data = sc.export(file_type="glb")
    with atomic_output(out) as tmp:
        tmp.write_bytes(data)
    return {"output": str(out), "frames": 1, "start_frame": frame, "butterflies": world.n}
