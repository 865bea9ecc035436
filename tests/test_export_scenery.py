"""Issue 30: the exports' ground and tree line are the renderer's: a USD stage read back with pxr and a GLB loaded with
trimesh carry the hills (heights from warpfly/assets/terrain.py's profile at the exported points, flat over the
flown area) and the tree line on them; with [render] terrain off, a flat ground and no tree line."""

import math

import numpy as np
import pytest
import trimesh

pytest.importorskip("pxr", reason="USD export is the [export] extra")
from pxr import Usd, UsdGeom  # noqa: E402
from small_world import small_scene  # noqa: E402

from warpfly import export as ex  # noqa: E402
from warpfly.assets import terrain  # noqa: E402


def usd_points(stage, path) -> np.ndarray:
    prim = stage.GetPrimAtPath(path)
    assert prim.IsValid(), path
    return np.asarray(UsdGeom.Mesh(prim).GetPointsAttr().Get(), float)


def glb_points(sc: trimesh.Scene, geometry: str) -> np.ndarray:
    """A GLB geometry's vertices placed by its node, back in warpfly's cm and Z up."""
    node = next(n for n in sc.graph.nodes_geometry if sc.graph[n][1] == geometry)
    m = sc.graph[node][0]
    v = np.asarray(sc.geometry[geometry].vertices, float) @ m[:3, :3].T + m[:3, 3]
    return np.column_stack([v[:, 0], -v[:, 2], v[:, 1]]) * 100.0  # glTF's metres, Y up -> cm, Z up


def check_hills(v: np.ndarray, loaded, atol: float):
    """The ground's vertices lie on the terrain's profile, flat over the world's box, rising to hills beyond, and
    reach past the camera's far plane (4 world diagonals)."""
    size, seed = loaded.scene.world.size_cm, loaded.scene.flowers.seed
    np.testing.assert_allclose(v[:, 2], terrain.height(v[:, 0], v[:, 1], size, seed), atol=atol)
    inside = (np.abs(v[:, 0]) <= size[0] / 2) & (np.abs(v[:, 1]) <= size[1] / 2)
    assert inside.sum() >= 1 and np.all(np.abs(v[inside, 2]) <= atol)
    assert v[:, 2].max() > 0.2 * max(size[:2])  # hills, metres high
    assert np.hypot(v[:, 0], v[:, 1]).max() > 4.0 * math.sqrt(sum(s * s for s in size))


def check_tree_line(v: np.ndarray, loaded, atol: float):
    """The tree line's vertices are the renderer's (terrain.tree_line_mesh of the scene's world and seed), beyond
    the flat disc."""
    size, seed = loaded.scene.world.size_cm, loaded.scene.flowers.seed
    want = np.asarray(terrain.tree_line_mesh(size, seed).vertices, float)
    assert len(v) == len(want) > 100
    np.testing.assert_allclose(np.sort(v, axis=0), np.sort(want, axis=0), atol=atol)
    assert np.hypot(v[:, 0], v[:, 1]).min() > terrain.profile(size, seed)[0]


def test_usd_ground_is_the_renderer_s_hills_with_the_tree_line(tmp_path):
    loaded = small_scene(tmp_path)
    out = tmp_path / "s.usda"
    ex.export_usd(loaded, out, frames=1)
    stage = Usd.Stage.Open(str(out))
    ground = usd_points(stage, "/World/Ground")
    check_hills(ground, loaded, atol=0.05)
    check_tree_line(usd_points(stage, "/World/TreeLine"), loaded, atol=0.05)
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Ground"))
    assert mesh.GetNormalsInterpolation() == UsdGeom.Tokens.vertex  # shaded smooth, as the renderer's
    normals = np.asarray(mesh.GetNormalsAttr().Get())
    assert len(normals) == len(ground) and np.all(normals[np.abs(ground[:, 2]) < 1e-9][:, 2] > 0.999)


def test_glb_ground_is_the_renderer_s_hills_with_the_tree_line(tmp_path):
    loaded = small_scene(tmp_path)
    out = tmp_path / "f.glb"
    ex.export_glb(loaded, out, frame=0)
    sc = trimesh.load(out)
    check_hills(glb_points(sc, "ground"), loaded, atol=0.05)
    check_tree_line(glb_points(sc, "tree_line"), loaded, atol=0.05)


def test_terrain_off_exports_a_flat_ground_without_tree_line(tmp_path):
    loaded = small_scene(tmp_path, {"render": {"terrain": False}})
    out = tmp_path / "flat.usda"
    ex.export_usd(loaded, out, frames=1)
    stage = Usd.Stage.Open(str(out))
    assert np.all(usd_points(stage, "/World/Ground")[:, 2] == 0.0)
    assert not stage.GetPrimAtPath("/World/TreeLine").IsValid()
