"""What an export shows of issue 30's meadow, as pyrender draws it: a perched butterfly on its flower's head (the
stage's body and wing transforms at a time code are the rows the renderer's pose kernels write for that frame),
and stems that lean and bow (the stage's and the GLB's stem vertices on the axes warpfly.render.plants.stems
gives; with [render] plant_variation = false, straight instanced stems)."""

import numpy as np
import pytest
import trimesh

pytest.importorskip("pxr", reason="USD export is the [export] extra")
from pxr import Usd, UsdGeom  # noqa: E402
from small_world import small_scene  # noqa: E402

from warpfly import export as ex  # noqa: E402
from warpfly.kernels.types import Mode  # noqa: E402
from warpfly.render import RenderSettings, SceneRenderer, plants  # noqa: E402
from warpfly.world import World  # noqa: E402

START, FRAMES = 3, 2  # in the small scene a Monshiro is perched from frame 3
TO_GLTF = np.array([[0.01, 0, 0, 0], [0, 0, 0.01, 0], [0, -0.01, 0, 0], [0, 0, 0, 1.0]])  # (x, y, z) -> (x, z, -y)


def renderer_rows(world, scene) -> list[np.ndarray]:
    """Per part (body, left wing, right wing): every instance row (4, 4) the renderer's pose upload writes for the
    world's current frame (every butterfly at the high level, at its state: no motion blur)."""
    r = SceneRenderer(world, RenderSettings.from_scene(scene, detail="high", shutter_s=0.0))
    try:
        r.upload_poses()
        rows = [[], [], []]
        for fam in r.instances.families:
            for level in fam.levels if fam.butterflies else ():
                if not level or level[0].merged or level[0].splat or not level[0].count:
                    continue
                for p, b in enumerate(level):
                    m = b.host.numpy()[:b.rows(b.count)].reshape(-1, 4, 4).transpose(0, 2, 1)  # (column-major)
                    rows[p] += list(m)
        return [np.array(r) for r in rows]
    finally:
        r.close()


def test_a_perched_butterfly_is_exported_where_the_renderer_draws_it(tmp_path):
    """At every time code of the window the perched butterfly's body and wings in the stage are rows the renderer
    writes for that frame, on its flower's perch (its body over the head's top, far from the simulation's point:
    the pose the export had before). Planted: the export kernel ignoring the perches -> fails."""
    loaded = small_scene(tmp_path)
    out = tmp_path / "perch.usd"
    ex.export_usd(loaded, out, frames=FRAMES, start_frame=START)
    stage = Usd.Stage.Open(str(out))
    world = World(loaded, fps=loaded.scene.render.fps)
    world.advance_to(START)
    seen = 0
    for k in range(START, START + FRAMES):
        if k > START:
            world.step_frame()
        mode = world.swarm.state.mode.numpy()
        want = renderer_rows(world, loaded.scene)
        sid = world.swarm.species_id_np
        for kk, name in enumerate(world.species_names):
            members = np.flatnonzero(sid == kk)
            pi = UsdGeom.PointInstancer(stage.GetPrimAtPath(f"/World/Swarm/{name}"))
            got = np.array(pi.ComputeInstanceTransformsAtTime(k, k)).transpose(0, 2, 1)
            n = len(members)
            for j, i in enumerate(members):
                for p in range(3):
                    g = got[p * n + j]
                    d = np.abs(want[p] - g).max(axis=(1, 2))
                    assert d.min() < 3e-3, (k, name, i, p, d.min())
                if mode[i] == int(Mode.PERCHED):
                    seen += 1
                    sim = world.swarm.state.pos.numpy()[i]
                    assert np.linalg.norm(got[j][:3, 3] - sim) > 0.5  # on the head's top, not in the cup
    assert seen >= FRAMES


def stem_axes_hold(v: np.ndarray, st: plants.Stems) -> None:
    """Every vertex ``v`` (m, 3) [cm] lies on one stem of ``st``: within its radius (0.35 cm) of its axis at the
    vertex's height (foot + lean h t + its bow 4 t (1 - t) towards the lean), and every stem has vertices at its
    foot and its head."""
    h = st.height
    t = v[:, 2][None, :] / h[:, None]  # (stems, vertices)
    bow = (st.bow[:, None] * 4.0 * t * (1.0 - t))[..., None] * st.direction[:, None, :]
    axis = st.foot[:, None, :] + st.lean[:, None, :] * (h[:, None] * t)[..., None] + bow
    d = np.linalg.norm(v[None, :, :2] - axis, axis=2)
    on = (d <= 0.35 + 1e-3) & (t > -1e-5) & (t < 1 + 1e-5)
    assert on.any(axis=0).all(), v[~on.any(axis=0)][:3]
    assert (on & (np.abs(t) < 1e-5)).any(axis=1).all() and (on & (np.abs(t - 1) < 1e-5)).any(axis=1).all()


def test_exported_stems_lean_and_bow_as_drawn(tmp_path):
    """The default ([render] plant_variation on): the stage's /World/Stems and the GLB's stems lie on the axes of
    render/plants.py's stems (leaning: at least one head 1 cm off its foot), the flower instancer holding no stem;
    the heads' axes along the stems' tips. Off: no /World/Stems, instanced straight stems on the flowers' points.
    Planted: parts.py's flower_parts call without vary -> fails (straight stems, off their leaning axes)."""
    loaded = small_scene(tmp_path)
    fl, seed = loaded.flowers, loaded.scene.flowers.seed
    st = plants.stems(fl, seed, vary=True)
    assert np.linalg.norm(st.lean * st.height[:, None], axis=1).max() > 1.0
    out = tmp_path / "stems.usd"
    ex.export_usd(loaded, out, frames=1)
    stage = Usd.Stage.Open(str(out))
    mesh = UsdGeom.Mesh(stage.GetPrimAtPath("/World/Stems"))
    stem_axes_hold(np.asarray(mesh.GetPointsAttr().Get(), float), st)
    flowers = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Flowers"))
    m = np.array(flowers.ComputeInstanceTransformsAtTime(0, 0)).transpose(0, 2, 1)
    assert len(m) == len(fl["height"]) * (1 + 0) + len(plants.leaf_poses(st, np.zeros(len(st.height)),
                                                                          np.random.default_rng(seed + 3)))
    heads = m[-len(fl["height"]):]  # (leaves, then the heads)
    order = [int(np.argmin(np.linalg.norm(fl["xy"] - h[:2, 3], axis=1))) for h in heads]
    np.testing.assert_allclose(heads[:, :3, 3], np.column_stack([fl["xy"], fl["height"]])[order], atol=2e-3)
    np.testing.assert_allclose(heads[:, :3, 2], st.tip_axis()[order], atol=2e-3)

    glb = tmp_path / "stems.glb"
    ex.export_glb(loaded, glb, frame=0)
    scene = trimesh.load(glb)
    to_cm, geom = scene.graph["stems"]
    v = trimesh.transform_points(scene.geometry[geom].vertices, np.linalg.inv(TO_GLTF) @ to_cm)
    stem_axes_hold(v, st)

    straight = small_scene(tmp_path, {"render": {"plant_variation": False}})
    out = tmp_path / "straight.usd"
    ex.export_usd(straight, out, frames=1)
    stage = Usd.Stage.Open(str(out))
    assert not stage.GetPrimAtPath("/World/Stems")
    flowers = UsdGeom.PointInstancer(stage.GetPrimAtPath("/World/Flowers"))
    m = np.array(flowers.ComputeInstanceTransformsAtTime(0, 0)).transpose(0, 2, 1)
    stems = m[np.asarray(flowers.GetProtoIndicesAttr().Get()) == 0]
    np.testing.assert_allclose(sorted(stems[:, 2, 2]), sorted(fl["height"]), rtol=1e-5)
    feet = np.column_stack([fl["xy"], np.zeros(len(fl["height"]))])
    np.testing.assert_allclose(sorted(stems[:, :3, 3].round(3).tolist()), sorted(feet.round(3).tolist()), atol=2e-3)
