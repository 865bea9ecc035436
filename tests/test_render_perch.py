"""Perched butterflies stand on their flower (issue 30): for every flower kind and species, the wings and the body
the pose kernel draws lie outside the head as its mesh is drawn (on its leaning stem), and the body rests on it."""

import math

import numpy as np
import warp as wp
from scipy.spatial import ConvexHull
from test_render import small_scene

from warpfly.assets import butterflies, flowers
from warpfly.kernels import poses as kp
from warpfly.kernels.types import Mode
from warpfly.render import plants
from warpfly.render.instances import UNBOUNDED
from warpfly.species import get_species
from warpfly.world import World

SPECIES = ("ageha", "monshiro", "ruri_tateha", "ichimonji_seseri")
OPENINGS = (0.0, 0.45, 0.9)  # the wings' opening from folded while feeding [rad] (kernels/behaviour.py: up to 0.9)
SIM_HEAD_LIFT = 0.5  # the simulation stands a perched butterfly this far above its stem's top (warpfly.behaviour)


def field(tmp_path) -> tuple[dict, int]:
    """A flower of every kind (the flowers' layout of a scene, its seed)."""
    explicit = [{"kind": k, "position_cm": [-60.0 + 40.0 * j, 40.0], "height_cm": 30.0 + 5.0 * j}
                for j, k in enumerate(flowers.FLOWER_KINDS)]
    loaded = small_scene(tmp_path, flowers={"explicit": explicit})
    return loaded.flowers, loaded.scene.flowers.seed


def head_hulls(fl: dict, seed: int) -> list[ConvexHull]:
    """Per flower, the convex hull of its head mesh placed as the renderer draws it (its instance transform, on its
    leaning, bowed stem)."""
    hulls = [None] * len(fl["height"])
    parts = plants.flower_parts(fl, seed, vary=True)
    leaves = next(k for k, (_p, _n, far, _s) in enumerate(parts) if far is None)  # (stems, leaves, then heads)
    for poses, near, _far, _size in parts[leaves + 1:]:
        for m in poses:
            j = int(np.argmin(np.linalg.norm(fl["xy"] - m[:2, 3], axis=1)))
            hulls[j] = ConvexHull((m[:3, :3] @ near.vertices.T).T + m[:3, 3])
    assert all(h is not None for h in hulls)
    return hulls


def outside(hull: ConvexHull, points: np.ndarray) -> np.ndarray:
    """Each point's distance outside the hull's nearest face plane (> 0: outside the convex hull) [cm]."""
    return (points @ hull.equations[:, :3].T + hull.equations[:, 3]).max(axis=1)


def samples(tm) -> np.ndarray:
    """A mesh's vertices, edge midpoints and triangle centroids."""
    v = tm.vertices[tm.faces]
    return np.vstack([tm.vertices, (v[:, 0] + v[:, 1]) / 2, (v[:, 1] + v[:, 2]) / 2, (v[:, 2] + v[:, 0]) / 2,
                      v.mean(axis=1)])


def drawn_poses(fl: dict, seed: int, name: str, mode: int, *, perched_on: bool = True):
    """The pose kernel's body, left and right wing matrices (3, m, 4, 4) of one species' butterflies standing where
    the simulation stands them on every flower, with each opening; ``perched_on`` False: without the perches."""
    sp = get_species(name)
    n = len(fl["height"])
    heads = np.column_stack([fl["xy"], fl["height"] + SIM_HEAD_LIFT]).astype(np.float32)
    pos = np.repeat(heads, len(OPENINGS), axis=0)
    m = len(pos)
    closed = math.radians(sp.flap_max_up_deg)
    flap = np.tile(closed - np.array(OPENINGS), n).astype(np.float32)
    b = kp.Butterflies()
    b.pos, b.vel = wp.array(pos, dtype=wp.vec3), wp.zeros(m, dtype=wp.vec3)
    b.yaw = wp.array(np.linspace(0.0, 5.0, m).astype(np.float32), dtype=float)
    b.flap = b.stroke_from = b.stroke_to = wp.array(flap, dtype=float)
    b.pitch, b.feather, b.phase, b.stroke_freq, b.pitch_rate = (wp.zeros(m, dtype=float) for _ in range(5))
    b.held, b.mode = wp.ones(m, dtype=int), wp.full(m, mode, dtype=int)
    b.root = wp.array(np.tile(sp.wing_length_cm * np.array([0.05, 0.06, 0.05]), (m, 1)).astype(np.float32), dtype=wp.vec3)
    if perched_on:
        b.perch = plants.perches(fl, seed, "cpu")
    fam = kp.Family()
    fam.members = wp.array(np.arange(m, dtype=np.int32), dtype=int)
    fam.radius, fam.size, fam.px_high, fam.px_low, fam.count_at = 1.0, 1.0, 0.0, 0.0, 0
    fam.cap_high = fam.cap_low = UNBOUNDED
    fam.perch_lift, fam.perch_closed = plants.perch_lift(sp, name), closed
    view = kp.View()
    view.planes = wp.array(np.tile([0.0, 0.0, 0.0, 1.0], (6, 1)).astype(np.float32), dtype=wp.vec4)
    view.eye, view.focal_px, view.copies, view.shutter = wp.vec3(0.0, 0.0, 1.0e4), 1.0e9, 1, 0.0
    view.counts = wp.zeros(3, dtype=int)
    high = kp.Parts()
    high.body, high.left, high.right = (wp.zeros((m, 16), dtype=float) for _ in range(3))
    far = kp.Far()
    far.mode = kp.FAR_NONE
    wp.launch(kp.butterfly_instances, m, inputs=[b, fam, view, high, kp.Parts(), far, 0])
    assert list(view.counts.numpy()) == [m, 0, 0]
    return np.stack([p.numpy().reshape(-1, 4, 4).transpose(0, 2, 1) for p in (high.body, high.left, high.right)])


def placed(m: np.ndarray, pts: np.ndarray) -> np.ndarray:
    return pts @ m[:3, :3].T + m[:3, 3]


def clearances(fl: dict, seed: int, name: str, **kw):
    """Per butterfly (flower-major, then opening): its wings' least distance outside its flower's head hull, its
    body's, and [cm]."""
    hulls = head_hulls(fl, seed)
    parts = dict(butterflies.butterfly_parts(get_species(name), name, "high"))
    body = parts["body"].vertices
    wings = [samples(parts[s].mesh) for s in ("left", "right")]
    poses = drawn_poses(fl, seed, name, int(Mode.PERCHED), **kw)
    out = []
    for k in range(poses.shape[1]):
        hull = hulls[k // len(OPENINGS)]
        wing = min(outside(hull, placed(poses[1 + s, k], wings[s])).min() for s in (0, 1))
        out.append((wing, outside(hull, placed(poses[0, k], body)).min()))
    return np.array(out)


def test_perched_butterflies_stand_on_their_flower(tmp_path):
    """Every species on every flower kind, its wings folded and opened as far as feeding opens them: every point
    of its wings (vertices, edge midpoints, centroids) and every vertex of its body lies outside the convex hull of
    the flower's head as drawn, and the body rests on the head (its lowest point within 0.4 cm of the hull).
    Planted: without the perches (the simulation's pose: 0.5 cm above the stem's top) the tulip's cup and the
    sunflower's disc hold the bodies and the wings' roots."""
    fl, seed = field(tmp_path)
    for name in SPECIES:
        c = clearances(fl, seed, name)
        assert (c[:, 0] > 0.0).all(), (name, np.round(c[:, 0], 3))
        assert (c[:, 1] > 0.0).all() and (c[:, 1] < 0.4).all(), (name, np.round(c[:, 1], 3))
    old = clearances(fl, seed, "ruri_tateha", perched_on=False)
    tulip = flowers.FLOWER_KINDS.index("tulip")
    assert (old[tulip * len(OPENINGS):(tulip + 1) * len(OPENINGS)] < 0.0).all()


def test_flying_butterflies_are_drawn_where_they_are(tmp_path):
    """A butterfly that is not perched, at a flower's head point, is drawn at its state's pose: the perches move
    perched butterflies only."""
    fl, seed = field(tmp_path)
    with_perches = drawn_poses(fl, seed, "monshiro", int(Mode.CRUISE))
    without = drawn_poses(fl, seed, "monshiro", int(Mode.CRUISE), perched_on=False)
    np.testing.assert_array_equal(with_perches, without)
    heads = np.column_stack([fl["xy"], fl["height"] + SIM_HEAD_LIFT])
    np.testing.assert_allclose(with_perches[0, ::len(OPENINGS), :3, 3], heads, atol=1e-5)


def test_the_renderer_stands_a_perched_butterfly_on_its_flower(tmp_path):
    """Through SceneRenderer's pose upload: an Ageha perched where the simulation stands it on the tulip is drawn
    with its body on the tulip's perch (the head's top, its lift above), not 0.5 cm over the stem's top. Planted:
    the pose upload not handing the kernels the perches -> drawn at the simulation's point, fails."""
    from warpfly import render

    loaded = small_scene(tmp_path, flowers={"explicit": [{"kind": "tulip", "position_cm": [0.0, 40.0],
                                                          "height_cm": 30.0}]})
    world = World(loaded)
    fl, seed = loaded.flowers, loaded.scene.flowers.seed
    s = world.swarm.state
    pos = np.tile([0.0, -300.0, 40.0], (world.n, 1)).astype(np.float32)  # the others behind the camera
    pos[0] = (0.0, 40.0, 30.0 + SIM_HEAD_LIFT)
    s.pos.assign(pos)
    mode = s.mode.numpy()
    mode[0] = int(Mode.PERCHED)
    s.mode.assign(mode)
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(loaded.scene))
    r.upload_poses()
    body = [b for b in r.instances.butterfly_batches if b.count and b.copies >= 1][0]
    m = body.host.numpy()[0].reshape(4, 4).T  # (column-major rows)
    r.close()
    sp = world.swarm.species[0]
    want = plants.perch_frames(fl, seed)[0] @ np.array([0.0, 0.0, plants.perch_lift(sp, "ageha"), 1.0])
    np.testing.assert_allclose(m[:3, 3], want[:3], atol=1e-4)
    assert m[2, 3] > 30.0 + flowers.head_top("tulip")
