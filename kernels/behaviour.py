"""Swarm behaviours on top of the paper's controller: flower visits, group dancing, separation, attraction,
obstacle and bounds avoidance (the paper's future work, MODEL.md section 9).

Behaviours only choose each butterfly's current control point, its radius and a speed limit (and, on a
flower, perch it); the flight kernel's physics and the paper's controller do all the moving. One thread per
butterfly per frame; neighbours come from a column grid (kernels/grid.py) rebuilt each frame, flowers from a static one,
so a frame costs O(N), never O(N^2).
"""

import warp as wp

from warpfly.modes import Behaviour

from .flight import SwarmControl, SwarmState, WorldBounds
from .grid import ColumnGrid, query_columns, row_range

wp.set_module_options({"enable_backward": False})

NO_FLOWER = wp.constant(-1)


@wp.struct
class BehaviourData:
    """Per-butterfly behaviour state (structure of arrays)."""

    state: wp.array(dtype=int)  # warpfly.modes.Behaviour
    flower: wp.array(dtype=int)  # flower being approached / fed on, or -1
    last_flower: wp.array(dtype=int)  # the flower fed on last (a butterfly goes on to another)
    partner: wp.array(dtype=int)  # dance partner, or -1
    timer: wp.array(dtype=float)  # seconds left in the current state
    passed_seen: wp.array(dtype=int)  # cp_passed when the current target was set
    feeds: wp.array(dtype=int)  # landings so far
    pref_color: wp.array(dtype=wp.vec3)  # preferred flower colour (its species')
    pref_weight: wp.array(dtype=float)  # weight of that preference (0: none)
    cruise_speed: wp.array(dtype=float)  # speed far from targets [cm/s]
    closed_angle: wp.array(dtype=float)  # wings folded up while feeding [rad]


@wp.struct
class Flowers:
    head: wp.array(dtype=wp.vec3)  # landing point: centre of the flower head, on top [cm]
    radius: wp.array(dtype=float)  # head radius [cm]
    stem_top: wp.array(dtype=float)  # [cm]
    color: wp.array(dtype=wp.vec3)
    capacity: wp.array(dtype=int)
    occupancy: wp.array(dtype=int)  # butterflies feeding now (atomic)
    count: int


@wp.struct
class BehaviourParams:
    frame_dt: float  # [s]
    seed: int
    half_extent: wp.vec3  # world: |x| <= hx, |y| <= hy, 0 <= z <= hz [cm]
    fly_low: float  # lowest cruising height [cm]
    fly_high: float  # highest [cm]
    slowdown: float  # start slowing down this far from a flower [cm]
    separation: float  # [cm]
    neighbour_radius: float  # [cm]
    flower_search: float  # radius of the flower query [cm]
    dance_probability: float
    attraction: float
    feed_min: float  # [s]
    feed_max: float  # [s]


@wp.func
def flower_score(b: BehaviourData, fl: Flowers, i: int, f: int, p: wp.vec3, noise: float):
    """Lower is better: distance, minus the species' liking for the flower's colour, plus randomness."""
    d = wp.length(fl.head[f] - p)
    c = fl.color[f] - b.pref_color[i]
    like = 1.0 - wp.min(wp.length(c) / 1.0, 1.0)
    return d / 100.0 - b.pref_weight[i] * like * 2.0 + noise


@wp.func
def can_take(fl: Flowers, b: BehaviourData, i: int, f: int):
    return fl.occupancy[f] < fl.capacity[f] and f != b.last_flower[i]


# At most 64 registers on CUDA (112 uncapped): behaviours + grid at 1e6 0.93-0.96 -> 0.82 ms per frame on an H200
# (benchmarks/gpu_probe.py behave; fast math gained less: 0.92 uncapped, 0.80 with the cap).
@wp.kernel(cuda_max_registers=64)
def behave(
    # Model:
    prm: BehaviourParams,
    frame: wp.array(dtype=int),  # frame counter (a device array, so captured graphs see it advance)
    species_id: wp.array(dtype=int),
    grid: ColumnGrid,  # the butterflies, this frame
    flower_grid: ColumnGrid,
    fl: Flowers,
    bounds: WorldBounds,  # the swarm's obstacles (the flight kernel's hard contacts), steered around here
    # Data in/out:
    b: BehaviourData,
    state: SwarmState,
    ctl: SwarmControl,
):
    i = grid.ids[wp.tid()]  # in column order: neighbours share cache lines
    if state.status[i] != 0:
        return
    rng = wp.rand_init(prm.seed, frame[0] * 7919 + i * 104729)
    p = state.pos[i]
    st = b.state[i]
    sid = species_id[i]

    # ---- neighbours (column grid): nearest flying butterfly, same-species centroid, a partner candidate
    nearest = int(-1)
    nearest_d = float(1.0e9)
    centroid = wp.vec3(0.0)
    n_same = int(0)
    candidate = int(-1)
    cx0, cx1, cy0, cy1 = query_columns(grid, p, prm.neighbour_radius)
    for cy in range(cy0, cy1 + 1):
        k_begin, k_end = row_range(grid, cy, cx0, cx1)
        for k in range(k_begin, k_end):
            j = grid.ids[k]
            if j != i and ctl.perch[j] == 0:
                d = wp.length(state.pos[j] - p)
                if d < prm.neighbour_radius:
                    if d < nearest_d:
                        nearest_d = d
                        nearest = j
                    if species_id[j] == sid:
                        centroid += state.pos[j]
                        n_same += 1
                        if candidate < 0 and b.state[j] != int(Behaviour.FEEDING):
                            candidate = j

    target = p
    radius = float(5.0)
    limit = float(0.0)
    f = b.flower[i]
    timer = b.timer[i] - prm.frame_dt

    # ---- the state machine
    if st == int(Behaviour.FEEDING):
        if timer <= 0.0:  # take off
            wp.atomic_sub(fl.occupancy, f, 1)
            ctl.perch[i] = 0
            b.last_flower[i] = f
            b.flower[i] = NO_FLOWER
            st = int(Behaviour.TAKEOFF)
            timer = 1.2
        else:  # wings slowly opening and closing
            ctl.hold_angle[i] = b.closed_angle[i] - 0.9 * (0.5 - 0.5 * wp.cos(6.2831853 * 0.5 * timer))
            target = p
    if st == int(Behaviour.APPROACH):
        head = fl.head[f]
        dist = wp.length(head - p)
        arrived = state.cp_passed[i] > b.passed_seen[i] or dist < fl.radius[f] + 2.0
        if arrived:
            old = wp.atomic_add(fl.occupancy, f, 1)
            if old < fl.capacity[f]:  # land: stand on the head, wings folded
                st = int(Behaviour.FEEDING)
                ctl.perch[i] = 1
                ctl.hold_angle[i] = b.closed_angle[i]
                state.pos[i] = head
                state.vel[i] = wp.vec3(0.0)
                b.feeds[i] = b.feeds[i] + 1
                timer = prm.feed_min + (prm.feed_max - prm.feed_min) * wp.randf(rng)
                target = head
            else:  # somebody was quicker
                wp.atomic_sub(fl.occupancy, f, 1)
                st = int(Behaviour.SEARCH)
        elif timer <= 0.0 or fl.occupancy[f] >= fl.capacity[f]:  # too long, or full: choose again
            st = int(Behaviour.SEARCH)
        else:
            target = head
            radius = fl.radius[f] + 1.0
            limit = wp.max(40.0, b.cruise_speed[i] * wp.min(1.0, dist / wp.max(prm.slowdown, 1.0)))
    if st == int(Behaviour.TAKEOFF):
        if timer <= 0.0:
            if candidate >= 0 and wp.randf(rng) < prm.dance_probability:
                st = int(Behaviour.DANCE)
                b.partner[i] = candidate
                timer = 2.0 + 3.0 * wp.randf(rng)
            else:
                st = int(Behaviour.SEARCH)
        else:
            lf = b.last_flower[i]
            if lf >= 0:
                target = fl.head[lf] + wp.vec3(0.0, 0.0, 60.0)
    if st == int(Behaviour.DANCE):
        q = b.partner[i]
        if timer <= 0.0 or q < 0 or ctl.perch[q] != 0 or wp.length(state.pos[q] - p) > 3.0 * prm.neighbour_radius:
            st = int(Behaviour.SEARCH)
        else:  # spiral around the partner (courtship dance)
            a = 6.2831853 * (1.2 * timer + float(i % 7) / 7.0)
            target = state.pos[q] + wp.vec3(12.0 * wp.cos(a), 12.0 * wp.sin(a), 8.0 * wp.sin(0.7 * a))
            radius = 3.0
            limit = 180.0
    if st == int(Behaviour.SEARCH):
        best = int(-1)
        best_s = float(1.0e9)
        fx0, fx1, fy0, fy1 = query_columns(flower_grid, p, prm.flower_search)
        for fy in range(fy0, fy1 + 1):
            f_begin, f_end = row_range(flower_grid, fy, fx0, fx1)
            for kk in range(f_begin, f_end):
                k = flower_grid.ids[kk]
                if can_take(fl, b, i, k):
                    s = flower_score(b, fl, i, k, p, wp.randf(rng))
                    if s < best_s:
                        best_s = s
                        best = k
        if best < 0 and fl.count > 0:  # none near: try a few anywhere
            for _t in range(8):
                k = wp.randi(rng, 0, fl.count)
                if can_take(fl, b, i, k):
                    s = flower_score(b, fl, i, k, p, wp.randf(rng))
                    if s < best_s:
                        best_s = s
                        best = k
        if best >= 0:
            st = int(Behaviour.APPROACH)
            f = best
            b.flower[i] = f
            timer = 25.0
            target = fl.head[f]
            radius = fl.radius[f] + 1.0
            b.passed_seen[i] = state.cp_passed[i]
        else:
            target = p + wp.vec3(wp.randf(rng, -100.0, 100.0), wp.randf(rng, -100.0, 100.0), 0.0)

    flying = st != int(Behaviour.FEEDING)
    if flying:
        # loose attraction between butterflies of one species
        if n_same > 0 and st != int(Behaviour.APPROACH):
            target += (centroid / float(n_same) - p) * prm.attraction
        # separation: steer away from the nearest flying neighbour
        if nearest >= 0 and nearest_d < 3.0 * prm.separation and st != int(Behaviour.DANCE):
            away = (p - state.pos[nearest]) / wp.max(nearest_d, 1.0e-3)
            target = p + away * 40.0 + wp.vec3(0.0, 0.0, 15.0 * wp.sign(away[2] + 1.0e-3))
            radius = 3.0
        # obstacles: steer around spheres and cylinders ahead
        for o in range(bounds.n_obstacles):
            ob = bounds.obstacles[o]
            c = wp.vec3(ob[0], ob[1], ob[2])
            h = bounds.obstacle_height[o]
            dv = p - c
            near = float(0.0)
            if h < 0.0:
                near = wp.length(dv) - ob[3]
            elif dv[2] <= h + 10.0:
                dv = wp.vec3(dv[0], dv[1], 0.0)
                near = wp.length(dv) - ob[3]
            else:
                near = 1.0e9
            if near < 25.0:
                out = dv / wp.max(wp.length(dv), 1.0e-3)
                target = p + out * 50.0 + wp.vec3(0.0, 0.0, 20.0)
        # stems: do not fly through a stem below its flower (the flower being approached excepted)
        sx0, sx1, sy0, sy1 = query_columns(flower_grid, p, 12.0)
        for sy in range(sy0, sy1 + 1):
            s_begin, s_end = row_range(flower_grid, sy, sx0, sx1)
            for ks in range(s_begin, s_end):
                k2 = flower_grid.ids[ks]
                if k2 != f and p[2] < fl.stem_top[k2] + 3.0:
                    ds = p - fl.head[k2]
                    ds = wp.vec3(ds[0], ds[1], 0.0)
                    if wp.length(ds) < 8.0:
                        target = p + ds / wp.max(wp.length(ds), 1.0e-3) * 30.0 + wp.vec3(0.0, 0.0, 25.0)
        # bounds: stay in the world, off the ground
        he = prm.half_extent
        if st != int(Behaviour.APPROACH):
            tz = wp.clamp(target[2], prm.fly_low, prm.fly_high)
            target = wp.vec3(target[0], target[1], tz)
        target = wp.vec3(wp.clamp(target[0], -0.9 * he[0], 0.9 * he[0]), wp.clamp(target[1], -0.9 * he[1], 0.9 * he[1]),
                         wp.clamp(target[2], 2.0, he[2]))

    b.state[i] = st
    b.timer[i] = timer
    ctl.cp_points[ctl.cp_start[i]] = wp.vec4(target[0], target[1], target[2], radius)
    ctl.speed_limit[i] = limit


@wp.kernel
def tick(frame: wp.array(dtype=int)):
    """Advances the frame counter on the device (part of the frame's captured graph)."""
    frame[0] = frame[0] + 1
