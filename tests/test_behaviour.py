"""Swarm behaviours: flower visits (land, feed, take off, move on), capacity, separation, ground, obstacles."""

import itertools

import numpy as np
import pytest

from warpfly.kernels.types import Behaviour, Mode
from warpfly.scene import load_scene
from warpfly.world import World

SCENE = """
name = "garden"
[world]
size_cm = [300.0, 300.0, 200.0]
[flowers]
count = 6
seed = 3
area_cm = [200.0, 200.0]
height_cm = [25.0, 45.0]
explicit = [ { kind = "sunflower", position_cm = [0.0, 0.0], height_cm = 40.0, capacity = 2 } ]
[population]
seed = 5
area_cm = [150.0, 150.0]
height_cm = [50.0, 100.0]
mix = { ageha = 2, monshiro = 2, ichimonji_seseri = 2 }
[behaviour]
mode = "visit"
feed_seconds = [1.0, 2.0]
separation_cm = 6.0
obstacles = [
  { shape = "sphere", center_cm = [60.0, -60.0, 30.0], radius_cm = 20.0 },
  { shape = "cylinder", center_cm = [-60.0, 60.0, 0.0], radius_cm = 10.0, height_cm = 150.0 },
]
[render]
fps = 30.0
"""


def run(tmp_path, seconds=20.0, scene=SCENE):
    p = tmp_path / "garden.toml"
    p.write_text(scene)
    world = World(load_scene(p))
    frames = int(seconds * world.fps)
    rec = {k: [] for k in ("pos", "behaviour", "flower", "feeds", "mode")}
    for _ in range(frames):
        world.step_frame()
        s = world.swarm.snapshot()
        b = world.behaviour.snapshot()
        rec["pos"].append(s["pos"])
        rec["mode"].append(s["mode"])
        for k in ("behaviour", "flower", "feeds"):
            rec[k].append(b[k])
    return world, {k: np.stack(v) for k, v in rec.items()}


@pytest.fixture(scope="module")
def garden(tmp_path_factory):
    return run(tmp_path_factory.mktemp("garden"))


def test_butterflies_land_feed_take_off_and_visit_other_flowers(garden):
    """Within 20 s: landings, feeding (perched), take-offs, and visits to more than one flower."""
    world, rec = garden
    st = rec["behaviour"]
    feeding = st == int(Behaviour.FEEDING)
    assert feeding.any(axis=0).sum() >= 4  # most butterflies fed at least once
    takeoffs = (st[:-1] == int(Behaviour.FEEDING)) & (st[1:] == int(Behaviour.TAKEOFF))
    assert takeoffs.sum() >= 4
    # feeding butterflies stand still on their flower, in the PERCHED flight mode
    assert np.all(rec["mode"][feeding] == int(Mode.PERCHED))
    fed_on = [set(rec["flower"][feeding[:, i], i].tolist()) for i in range(world.n)]
    assert max(len(s) for s in fed_on) >= 2
    heads = world.behaviour.flowers.head.numpy()
    for t, i in zip(*np.nonzero(feeding)):
        assert np.linalg.norm(rec["pos"][t, i] - heads[rec["flower"][t, i]]) < 1e-3


def test_capacity_is_respected(garden):
    """Never more butterflies feeding on a flower than its capacity."""
    world, rec = garden
    cap = world.behaviour.flowers.capacity.numpy()
    feeding = rec["behaviour"] == int(Behaviour.FEEDING)
    most = np.zeros(len(cap), int)
    for t in range(len(feeding)):
        counts = np.bincount(rec["flower"][t][feeding[t]], minlength=len(cap))
        assert np.all(counts <= cap)
        most = np.maximum(most, counts)
    assert (most[cap > 1] == cap[cap > 1]).all()  # the case is reached: the sunflower held two at once


def test_never_below_ground_or_inside_an_obstacle(garden):
    """No butterfly is ever below the ground or inside a sphere or cylinder obstacle."""
    _, rec = garden
    p = rec["pos"].reshape(-1, 3)
    assert p[:, 2].min() >= 0.0
    assert np.all(np.linalg.norm(p - [60.0, -60.0, 30.0], axis=1) >= 20.0 - 1e-3)
    inside_cyl = (np.hypot(p[:, 0] + 60.0, p[:, 1] - 60.0) < 10.0 - 1e-3) & (p[:, 2] <= 150.0)
    assert not inside_cyl.any()


def test_separation_holds_but_for_a_moment(tmp_path):
    """Six butterflies start within 20 cm across and 6 cm in height of each other (some pairs closer than 6 cm at
    the start) and head for the one flower. With separation_cm = 6 pairs of flying butterflies spend less time
    closer than 6 cm than with 0.5 (no separation at that range) for each of population seeds 5-8, under 70 % of it
    over all four (measured: 64 against 136 pair-frames at 30 fps), and no episode lasts over 0.25 s. (The worst
    episode alone does not tell them apart: 2-7 frames with separation, 3-6 without; with the dynamic pitch it was
    1-3 against 8-19.)"""
    def close_frames(seed, separation):
        scene = (SCENE.replace("count = 6", "count = 1").replace("capacity = 2", "capacity = 6")
                 .replace("area_cm = [150.0, 150.0]", "area_cm = [20.0, 20.0]")
                 .replace("height_cm = [50.0, 100.0]", "height_cm = [60.0, 66.0]")
                 .replace("[population]\nseed = 5", f"[population]\nseed = {seed}")
                 .replace("separation_cm = 6.0", f"separation_cm = {separation}"))
        folder = tmp_path / f"{seed}-{separation}"
        folder.mkdir()
        world, rec = run(folder, seconds=8.0, scene=scene)
        flying = rec["behaviour"] != int(Behaviour.FEEDING)
        total, worst = 0, 0
        for i, j in itertools.combinations(range(world.n), 2):
            close = (np.linalg.norm(rec["pos"][:, i] - rec["pos"][:, j], axis=1) < 6.0) & flying[:, i] & flying[:, j]
            total += int(close.sum())
            worst = max(worst, max((len(list(g)) for k, g in itertools.groupby(close) if k), default=0))
        return total, worst, world.fps

    apart, together = [], []
    for seed in (5, 6, 7, 8):
        total, worst, fps = close_frames(seed, 6.0)
        assert worst <= 0.25 * fps, (seed, worst)
        apart.append(total)
        together.append(close_frames(seed, 0.5)[0])
    assert all(a < b for a, b in zip(apart, together)), (apart, together)
    assert sum(apart) < 0.7 * sum(together), (apart, together)


def test_same_seed_same_trajectory(tmp_path):
    """The same scene and seed give the same trajectory on the CPU, behaviours included."""
    _, a = run(tmp_path, seconds=3.0)
    _, b = run(tmp_path, seconds=3.0)
    np.testing.assert_array_equal(a["pos"], b["pos"])
    np.testing.assert_array_equal(a["behaviour"], b["behaviour"])
    other = SCENE.replace("seed = 5", "seed = 6")
    _, c = run(tmp_path, seconds=3.0, scene=other)
    assert not np.array_equal(a["pos"], c["pos"])


def test_wander_mode_keeps_the_ground_and_obstacles(tmp_path):
    """The ground and obstacles are hard contacts in the 'wander' mode too (looped random waypoints)."""
    scene = SCENE.replace('mode = "visit"', 'mode = "wander"\nwaypoints = 4').replace("height_cm = [50.0, 100.0]", "height_cm = [2.0, 10.0]")
    p = tmp_path / "wander.toml"
    p.write_text(scene)
    world = World(load_scene(p))
    zmin = np.inf
    for _ in range(150):
        world.step_frame()
        pos = world.swarm.state.pos.numpy()
        zmin = min(zmin, pos[:, 2].min())
        assert np.all(np.linalg.norm(pos - [60.0, -60.0, 30.0], axis=1) >= 20.0 - 1e-3)
    assert 0.0 <= zmin < 1.0  # they touched the ground and stayed on it, not below
    assert world.swarm.state.cp_passed.numpy().sum() > 0  # they do fly their waypoints


def test_colour_preference_biases_flower_choice(tmp_path):
    """A species that prefers red flowers picks red ones more often than white ones, the others not."""
    flowers = ",\n".join(
        f'{{ kind = "daisy", position_cm = [{x:.1f}, {y:.1f}], height_cm = 30.0, color = {c} }}'
        for k, (x, y) in enumerate([(-80 + 40 * (k % 5), -80 + 40 * (k // 5)) for k in range(20)])
        for c in (["[0.9, 0.1, 0.1]"] if k % 2 else ["[1.0, 1.0, 1.0]"])
    )
    scene = SCENE.replace("count = 6", "count = 0").replace(
        'explicit = [ { kind = "sunflower", position_cm = [0.0, 0.0], height_cm = 40.0, capacity = 2 } ]',
        f"explicit = [\n{flowers}\n]").replace(
        "mix = { ageha = 2, monshiro = 2, ichimonji_seseri = 2 }", "mix = { ageha = 6, monshiro = 6 }").replace(
        'mode = "visit"', 'mode = "visit"\ncolor_preference = { ageha = [0.9, 0.1, 0.1] }')
    world, rec = run(tmp_path, seconds=25.0, scene=scene)
    colours = world.behaviour.flowers.color.numpy()
    red = colours[:, 1] < 0.5
    st, fl = rec["behaviour"], rec["flower"]
    landed = (st[1:] == int(Behaviour.FEEDING)) & (st[:-1] != int(Behaviour.FEEDING))
    sid = world.swarm.species_id_np
    picks = {k: red[fl[1:][landed & (sid == k)[None, :]]] for k in (0, 1)}  # 0 ageha, 1 monshiro
    assert len(picks[0]) >= 6 and len(picks[1]) >= 6
    assert picks[0].mean() > 0.7  # ageha mostly on red
    assert picks[0].mean() > picks[1].mean() + 0.2


@pytest.mark.parametrize("species", ["ageha", "monshiro", "ruri_tateha", "ichimonji_seseri"])
def test_every_species_stays_airborne_visiting_flowers(tmp_path, species):
    """Visiting the default meadow's flowers, no species falls to the ground: after the first 2 s, under 2 % of
    the butterfly-frames of 12 butterflies over 10 s are within 1 cm of it. (Ichimonji-seseri's first shape under
    the paper's body met its objective yet sank 1.5 m through Fig. 15's turns: in the meadow 13 of 20 lay on the
    ground by 12 s, in CLIMB, unable to rise while turning for a flower; its objective now bounds that height.)"""
    from warpfly.scene import load_scene as load

    world = World(load(None, {"population": {"mix": {species: 12}}}))
    low = []
    for k in range(int(10 * world.fps)):
        world.step_frame()
        if k >= 2 * world.fps:
            low.append(world.swarm.state.pos.numpy()[:, 2] < 1.0)
    share = float(np.mean(low))
    assert share < 0.02, share
