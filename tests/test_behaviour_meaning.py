"""The behaviour kernel's decisions against hand-computed scenes of 2-5 butterflies and 1-3 flowers (and one
crowd for a statistical test): states, partners and timers are set by hand, one frame of behaviour runs
(world.behaviour.update()), and each butterfly's next control point, speed limit, chosen flower and landing are
compared with what the rules of kernels/behaviour.py give, worked out here from the scene's numbers."""

import math

import numpy as np
import pytest

from warpfly.kernels.types import Behaviour
from warpfly.scene import parse_scene
from warpfly.world import World

BASE = """
name = "hand"
[world]
size_cm = [600.0, 600.0, 300.0]
[flowers]
count = 0
{flowers}
[population]
height_cm = [50.0, 200.0]
mix = {mix}
[behaviour]
attraction = 0.0
search_step_cm = 1.0
dance_probability = 0.0
separation_cm = 6.0
neighbour_radius_cm = 40.0
{extra}
"""


def world_of(mix: str, flowers: str = "", extra: str = "") -> World:
    return World(parse_scene(BASE.format(mix=mix, flowers=flowers, extra=extra), "hand.toml"))


def place(world, pos, state=None, **arrays):
    """Positions (at rest), behaviour states and other behaviour arrays by hand."""
    n = world.n
    sw, b = world.swarm, world.behaviour.data
    sw.state.pos.assign(np.asarray(pos, np.float32))
    sw.state.vel.assign(np.zeros((n, 3), np.float32))
    if state is not None:
        b.state.assign(np.asarray(state, np.int32))
    for name, values in arrays.items():
        getattr(b, name).assign(np.asarray(values, getattr(b, name).numpy().dtype))


def targets(world) -> np.ndarray:
    """Each butterfly's control point (x, y, z, radius) as the behaviours set it."""
    ctl = world.swarm.control
    return ctl.cp_points.numpy()[ctl.cp_start.numpy()]


def test_dance_spirals_around_the_partner():
    """A dancer's target is on the spiral around its partner's position: radius dance_radius_cm in the horizontal,
    dance_height_cm sin(0.7 a) in the vertical, at the angle a = 2 pi (turns/s x timer left + (i mod 7) / 7);
    a control-point radius of 3 cm and the dance's speed limit. A dancer whose partner is more than 3 neighbour
    radii away, or perched, searches again."""
    world = world_of("{ ageha = 5 }", extra="dance_radius_cm = 12.0\ndance_height_cm = 8.0\n"
                     "dance_turns_per_s = 1.2\ndance_speed_cm_s = 180.0")
    dance, search = int(Behaviour.DANCE), int(Behaviour.SEARCH)
    pos = [[0, 0, 100], [10, 0, 100], [200, 200, 100], [0, -15, 110], [-20, 5, 90]]
    timers = [0.5, 2.0, 2.0, 3.1, 1.0]
    place(world, pos, [search, dance, dance, dance, dance], partner=[-1, 0, 0, 0, 1], timer=timers)
    world.swarm.control.perch.assign(np.array([0, 1, 0, 0, 0], np.int32))  # 4's partner (1) is perched
    dt = world.behaviour.params.frame_dt
    world.behaviour.update()
    st = world.behaviour.data.state.numpy()
    assert list(st[[1, 3]]) == [dance, dance]
    assert st[2] == search and st[4] == search  # partner lost (283 cm > 120 cm) / partner perched
    t = targets(world)
    limits = world.swarm.control.speed_limit.numpy()
    for i in (1, 3):
        a = 2 * math.pi * (1.2 * (timers[i] - dt) + (i % 7) / 7)
        want = np.array(pos[0]) + [12.0 * math.cos(a), 12.0 * math.sin(a), 8.0 * math.sin(0.7 * a)]
        np.testing.assert_allclose(t[i, :3], want, atol=2e-3)
        assert t[i, 3] == pytest.approx(3.0) and limits[i] == pytest.approx(180.0)
        assert np.linalg.norm(t[i, :2] - pos[0][:2]) == pytest.approx(12.0, abs=2e-3)


@pytest.mark.parametrize("gap", [17.9, 18.1])
def test_separation_from_the_nearest_neighbour(gap):
    """Within 3 separation distances (18 cm) of its nearest flying neighbour a butterfly's target is 40 cm
    straight away from that neighbour and 15 cm up (the other, farther neighbour ignored), control-point radius
    3 cm; just beyond, no steering (searching beside itself, 1 cm at most)."""
    world = world_of("{ ageha = 3 }")
    pos = np.array([[0, 0, 100], [gap, 0, 100], [0, gap + 4.0, 100]], float)
    place(world, pos, [int(Behaviour.SEARCH)] * 3)
    world.behaviour.update()
    t = targets(world)
    if gap < 18:
        np.testing.assert_allclose(t[0], [-40.0, 0.0, 115.0, 3.0], atol=1e-3)
        np.testing.assert_allclose(t[1], [gap + 40.0, 0.0, 115.0, 3.0], atol=1e-3)
    else:
        for i in range(3):
            assert np.abs(t[i, :2] - pos[i, :2]).max() <= 1.0 + 1e-4 and t[i, 2] == pytest.approx(100.0)
            assert t[i, 3] == pytest.approx(5.0)


def test_colour_preference_weights():
    """Two flowers at the same distance, one white and one pink (0.75 from the preferred red: a liking of 0.25,
    worth 0.5 of a score whose noise is uniform in [0, 1)): a species without a preference splits evenly between
    them; one that prefers red takes the pink one with probability 1 - 0.5^3 = 0.875. The white one turned red
    (a liking of 1, worth 2): the red is always taken over the pink by the one, still half the time by the
    other. 100 butterflies of each, 5 frames of fresh choices per pair."""
    s = 0.75 / math.sqrt(2)
    pink = [0.9, 0.1 + s, 0.1 + s]
    flowers = (f'explicit = [ {{ kind = "daisy", position_cm = [-30.0, 0.0], height_cm = 30.0, color = [1.0, 1.0, 1.0],'
               f' capacity = 100 }}, {{ kind = "daisy", position_cm = [30.0, 0.0], height_cm = 30.0, color = {pink},'
               f' capacity = 100 }} ]')
    world = world_of("{ ageha = 100, monshiro = 100 }", flowers, "color_preference = { monshiro = [0.9, 0.1, 0.1] }")
    n = world.n
    sid = world.swarm.species_id_np
    over_white = {0: [], 1: []}  # per species: took the pink flower, the other one being white ...
    over_red = {0: [], 1: []}  # ... or red
    for j in range(10):
        if j == 5:
            world.behaviour.flowers.color.assign(np.array([[0.9, 0.1, 0.1], pink], np.float32))
        picks = over_white if j < 5 else over_red
        place(world, np.tile([0.0, 0.0, 60.0], (n, 1)), np.full(n, int(Behaviour.SEARCH)), flower=np.full(n, -1),
              last_flower=np.full(n, -1))
        world.behaviour.update()
        st, fl = world.behaviour.data.state.numpy(), world.behaviour.data.flower.numpy()
        assert np.all(st == int(Behaviour.APPROACH)) and set(fl) <= {0, 1}
        for k in (0, 1):
            picks[k].extend(fl[sid == k] == 1)
    assert abs(np.mean(over_white[0]) - 0.5) < 0.07 and abs(np.mean(over_white[1]) - 0.875) < 0.05
    assert abs(np.mean(over_red[0]) - 0.5) < 0.07 and np.mean(over_red[1]) == 0.0


def test_capacity_over_a_sequence_of_arrivals():
    """Flowers of capacity 1 and 3. Five butterflies arrive at the first in one frame: one lands, the four others
    search and, the first being full, all choose the second; arriving there, three land and the last finds no
    flower with room (it searches beside itself). When the first flower's visitor leaves, its occupancy is 0 and
    it may be chosen again, but not by the one that just left. Occupancy always equals the feeders per flower."""
    flowers = ('explicit = [ { kind = "daisy", position_cm = [-40.0, 0.0], height_cm = 30.0, capacity = 1 },'
               ' { kind = "daisy", position_cm = [40.0, 0.0], height_cm = 30.0, capacity = 3 } ]')
    world = world_of("{ monshiro = 5 }", flowers, "feed_seconds = [5.0, 6.0]")
    bh = world.behaviour
    head = bh.flowers.head.numpy()
    feeding, approach = int(Behaviour.FEEDING), int(Behaviour.APPROACH)

    def check():
        s = bh.snapshot()
        on = s["flower"][s["behaviour"] == feeding]
        np.testing.assert_array_equal(s["occupancy"][:2], np.bincount(on, minlength=2))
        assert np.all(s["occupancy"][:2] <= [1, 3])
        np.testing.assert_array_equal(world.swarm.control.perch.numpy(), s["behaviour"] == feeding)
        return s

    place(world, np.tile(head[0], (5, 1)), np.full(5, approach), flower=np.zeros(5), timer=np.full(5, 10.0))
    bh.update()
    s = check()
    first = np.flatnonzero(s["behaviour"] == feeding)
    assert len(first) == 1
    others = np.flatnonzero(s["behaviour"] != feeding)
    assert np.all(s["behaviour"][others] == approach) and np.all(s["flower"][others] == 1)

    pos = world.swarm.state.pos.numpy()
    pos[others] = head[1]
    world.swarm.state.pos.assign(pos)
    bh.update()
    s = check()
    assert s["occupancy"][1] == 3 and (s["behaviour"] == feeding).sum() == 4
    left = [i for i in others if s["behaviour"][i] != feeding]
    assert len(left) == 1 and s["behaviour"][left[0]] == int(Behaviour.SEARCH)

    timer = bh.data.timer.numpy()
    timer[first] = 0.0  # the first flower's visitor leaves this frame
    bh.data.timer.assign(timer)
    bh.update()
    s = check()
    assert s["occupancy"][0] == 0 and s["behaviour"][first[0]] == int(Behaviour.TAKEOFF)
    assert bh.data.last_flower.numpy()[first[0]] == 0
    assert s["behaviour"][left[0]] == approach and s["flower"][left[0]] == 0  # room again: chosen

    timer = bh.data.timer.numpy()
    timer[first] = 0.0  # its climb is over: it chooses again, neither the flower it left nor the full one
    bh.data.timer.assign(timer)
    bh.update()
    s = check()
    assert s["behaviour"][first[0]] == int(Behaviour.SEARCH) and s["flower"][first[0]] == -1


def test_obstacles_steer_out_and_up_within_the_margin():
    """Closer than obstacle_margin_cm (25 cm by default) to an obstacle's surface a flying butterfly's target is
    50 cm out from it (away from a sphere's centre; horizontally away from a cylinder's axis) and 20 cm up; just
    beyond the margin, no steering (searching beside itself, 1 cm at most)."""
    world = world_of("{ ageha = 3 }", extra=(
        'obstacles = [{ shape = "sphere", center_cm = [0.0, 0.0, 100.0], radius_cm = 20.0 }, '
        '{ shape = "cylinder", center_cm = [200.0, 0.0, 0.0], radius_cm = 10.0, height_cm = 150.0 }]'))
    pos = np.array([[30.0, 0.0, 100.0], [200.0, -25.0, 50.0], [0.0, 46.0, 100.0]])  # gaps 10, 15 and 26 cm
    place(world, pos, [int(Behaviour.SEARCH)] * 3)
    world.behaviour.update()
    t = targets(world)
    np.testing.assert_allclose(t[0, :3], [80.0, 0.0, 120.0], atol=1e-3)
    np.testing.assert_allclose(t[1, :3], [200.0, -75.0, 70.0], atol=1e-3)
    assert np.abs(t[2, :2] - pos[2, :2]).max() <= 1.0 + 1e-4 and t[2, 2] == pytest.approx(100.0)
