"""``warpfly export --format glb``: one frame as glTF binary (trimesh)."""

from __future__ import annotations

import math

import numpy as np

from pathlib import Path

from ..io import GLB_SUFFIXES, check_output_path, publish, remove, temp_file, write_error
from ..sinks import Sink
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
    ground, trees, solids, flowers, stems = static_parts(loaded, world)
    sc.add_geometry(ground, geom_name="ground", node_name="ground", parent_node_name=root)
    if trees is not None:
        sc.add_geometry(trees, geom_name="tree_line", node_name="tree_line", parent_node_name=root)
    for k, m in enumerate(solids):
        sc.add_geometry(m, geom_name=f"obstacle_{k}", node_name=f"obstacle_{k}", parent_node_name=root)
    if stems is not None:  # leaning stems, placed
        sc.add_geometry(stems, geom_name="stems", node_name="stems", parent_node_name=root)
    for j, (poses, near) in enumerate(flowers):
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
    with GlbSink(out) as sink:
        sink.write(sc.export(file_type="glb"))
        sink.commit()
    return {"output": str(out), "frames": 1, "start_frame": frame, "butterflies": world.n}


class GlbSink(Sink):
    """A glTF binary written through the sink protocol (warpfly.sinks): ``write`` appends bytes to a hidden file
    beside the output, ``commit`` moves it into place, ``abort`` removes it."""

    kind = "glb"

    def __init__(self, path):
        self.path = Path(path)
        self.tmp: Path | None = None

    def open(self) -> GlbSink:
        if self.tmp is None:
            self.tmp = temp_file(self.path, self.path.suffix)
        return self

    def write(self, data: bytes) -> None:
        self.open()
        try:
            with open(self.tmp, "ab") as fh:
                fh.write(data)
        except OSError as err:
            raise write_error(self.path, err) from None

    def commit(self, sidecar: str | None = None) -> Path:
        if sidecar is not None:
            raise ValueError(f"{self.path}: a glTF binary has no sidecar")
        try:
            publish(self.open().tmp, self.path)
        finally:
            self.abort()
        return self.path

    def abort(self) -> None:
        remove(self.tmp)
