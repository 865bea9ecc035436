"""Swarm behaviours on top of the paper's controller: flower visits, group dancing, separation, attraction,
obstacle and bounds avoidance (the paper's future work, MODEL.md section 9).

Behaviours only choose each butterfly's current control point, its radius and a speed limit (and, on a
flower, perch it); the flight kernel's physics and the paper's controller do all the moving. One thread per
butterfly per frame, in one launch of :func:`behave`, whose stages are the ``@wp.func``s below: the neighbour
scan, one function per state of the state machine (feeding -> take-off -> dance or search -> approach ->
feeding), then the steering that every flying butterfly gets (flock, obstacles, stems, bounds). Neighbours come
from a column grid (kernels/grid.py) rebuilt each frame, flowers from a static one, so a frame costs O(N).

Random draws advance one generator per butterfly and frame; every stage that draws returns it.
"""

import warp as wp

from .grid import ColumnGrid, query_columns, row_range
from .types import (MODULE_OPTIONS, NO_FLOWER, Behaviour, BehaviourData, BehaviourParams, Flowers, SwarmControl,
                    SwarmState, WorldBounds)

wp.set_module_options(MODULE_OPTIONS)

TWO_PI = wp.constant(6.2831853)
FREE_TARGET_RADIUS = wp.constant(5.0)  # control-point radius of a target in free flight [cm]
STEER_TARGET_RADIUS = wp.constant(3.0)  # ... of a steering target (dance, separation) [cm]
FLOWER_TARGET_MARGIN = wp.constant(1.0)  # a flower's control point: its head radius plus this [cm]
FLOWER_ARRIVE_MARGIN = wp.constant(2.0)  # a flower is reached within its head radius plus this [cm]
FEED_WING_SWING = wp.constant(0.9)  # feeding: the wings open this far from folded and close again [rad]
FEED_WING_HZ = wp.constant(0.5)  # ... this often [1/s]
DANCE_PHASES = wp.constant(7)  # dancers spread over this many phases of the spiral
DANCE_VERTICAL_RATE = wp.constant(0.7)  # the spiral's vertical oscillation, per turn [-]
PARTNER_LOST = wp.constant(3.0)  # a partner farther than this many neighbour radii ends the dance [-]
SCORE_DISTANCE = wp.constant(100.0)  # flower score: one unit per this distance [cm]
SCORE_COLOUR = wp.constant(2.0)  # ... and up to this many units for the preferred colour [-]
RANDOM_FLOWER_TRIES = wp.constant(8)  # no flower near: this many random ones tried
SEPARATION_RANGE = wp.constant(3.0)  # separation acts within this many separation distances [-]
SEPARATION_STEER = wp.constant(40.0)  # ... steering this far away from the neighbour [cm]
SEPARATION_LIFT = wp.constant(15.0)  # ... and this far up or down [cm]
OBSTACLE_TOP_MARGIN = wp.constant(10.0)  # a cylinder is avoided up to this far above its top [cm]
OBSTACLE_STEER = wp.constant(50.0)  # steering out from an obstacle [cm]
OBSTACLE_LIFT = wp.constant(20.0)  # ... and up [cm]
STEM_QUERY = wp.constant(1.5)  # stems are looked for within this many stem clearances [-]
STEM_TOP_MARGIN = wp.constant(3.0)  # a stem is avoided below its flower's top plus this [cm]
STEM_STEER = wp.constant(30.0)  # steering out from a stem [cm]
STEM_LIFT = wp.constant(25.0)  # ... and up [cm]
BOUNDS_FRACTION = wp.constant(0.9)  # targets stay within this fraction of the world's half extent [-]
MIN_TARGET_HEIGHT = wp.constant(2.0)  # [cm]


@wp.func
def flower_score(b: BehaviourData, fl: Flowers, i: int, f: int, p: wp.vec3, noise: float):
    """Lower is better: distance, minus the species' liking for the flower's colour, plus randomness."""
    d = wp.length(fl.head[f] - p)
    c = fl.color[f] - b.pref_color[i]
    like = 1.0 - wp.min(wp.length(c), 1.0)
    return d / SCORE_DISTANCE - b.pref_weight[i] * like * SCORE_COLOUR + noise


@wp.func
def can_take(fl: Flowers, b: BehaviourData, i: int, f: int):
    return fl.occupancy[f] < fl.capacity[f] and f != b.last_flower[i]


@wp.func
def scan_neighbours(grid: ColumnGrid, species_id: wp.array(dtype=int), state: SwarmState, ctl: SwarmControl,
                    b: BehaviourData, i: int, p: wp.vec3, radius: float):
    """The flying butterflies within ``radius`` [cm]: the nearest (index, distance), the sum and count of the same
    species' positions, and a partner candidate (the first of them not feeding; -1: none)."""
    sid = species_id[i]
    nearest = int(-1)
    nearest_d = float(1.0e9)
    centroid = wp.vec3(0.0)
    n_same = int(0)
    candidate = int(-1)
    cx0, cx1, cy0, cy1 = query_columns(grid, p, radius)
    for cy in range(cy0, cy1 + 1):
        k_begin, k_end = row_range(grid, cy, cx0, cx1)
        for k in range(k_begin, k_end):
            j = grid.ids[k]
            if j != i and ctl.perch[j] == 0:
                d = wp.length(state.pos[j] - p)
                if d < radius:
                    if d < nearest_d:
                        nearest_d = d
                        nearest = j
                    if species_id[j] == sid:
                        centroid += state.pos[j]
                        n_same += 1
                        if candidate < 0 and b.state[j] != int(Behaviour.FEEDING):
                            candidate = j
    return nearest, nearest_d, centroid, n_same, candidate


@wp.func
def feeding(prm: BehaviourParams, b: BehaviourData, fl: Flowers, ctl: SwarmControl, i: int, f: int, timer: float):
    """On a flower: the wings slowly open and close; when the time is up, take off. Returns (state, timer)."""
    if timer <= 0.0:
        wp.atomic_sub(fl.occupancy, f, 1)
        ctl.perch[i] = 0
        b.last_flower[i] = f
        b.flower[i] = NO_FLOWER
        return int(Behaviour.TAKEOFF), prm.takeoff_seconds
    ctl.hold_angle[i] = b.closed_angle[i] - FEED_WING_SWING * (0.5 - 0.5 * wp.cos(TWO_PI * FEED_WING_HZ * timer))
    return int(Behaviour.FEEDING), timer


@wp.func
def approach(prm: BehaviourParams, b: BehaviourData, fl: Flowers, state: SwarmState, ctl: SwarmControl, i: int,
             f: int, p: wp.vec3, timer: float, rng: wp.uint32):
    """Flying to flower ``f``, slower near it; on arrival land if there is room (perched, wings folded), else
    search again, as after a timeout or when the flower filled up. Returns (state, timer, target, control-point
    radius, speed limit, rng)."""
    head = fl.head[f]
    dist = wp.length(head - p)
    st = int(Behaviour.APPROACH)
    target = p
    radius = FREE_TARGET_RADIUS
    limit = float(0.0)
    arrived = state.cp_passed[i] > b.passed_seen[i] or dist < fl.radius[f] + FLOWER_ARRIVE_MARGIN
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
        radius = fl.radius[f] + FLOWER_TARGET_MARGIN
        limit = wp.max(prm.approach_min_speed, b.cruise_speed[i] * wp.min(1.0, dist / wp.max(prm.slowdown, 1.0)))
    return st, timer, target, radius, limit, rng


@wp.func
def takeoff(prm: BehaviourParams, b: BehaviourData, fl: Flowers, i: int, candidate: int, target: wp.vec3,
            timer: float, rng: wp.uint32):
    """Climbing away from the last flower; then, with a partner candidate near, maybe a dance, else search.
    Returns (state, timer, target, rng)."""
    st = int(Behaviour.TAKEOFF)
    t = target
    if timer <= 0.0:
        if candidate >= 0 and wp.randf(rng) < prm.dance_probability:
            st = int(Behaviour.DANCE)
            b.partner[i] = candidate
            timer = prm.dance_min + (prm.dance_max - prm.dance_min) * wp.randf(rng)
        else:
            st = int(Behaviour.SEARCH)
    else:
        lf = b.last_flower[i]
        if lf >= 0:
            t = fl.head[lf] + wp.vec3(0.0, 0.0, prm.takeoff_climb)
    return st, timer, t, rng


@wp.func
def dance(prm: BehaviourParams, b: BehaviourData, state: SwarmState, ctl: SwarmControl, i: int, p: wp.vec3,
          timer: float, target: wp.vec3, radius: float, limit: float):
    """Spiralling around the partner (courtship dance) until the time is up or the partner lands or is lost.
    Returns (state, target, control-point radius, speed limit)."""
    q = b.partner[i]
    if timer <= 0.0 or q < 0 or ctl.perch[q] != 0 or wp.length(state.pos[q] - p) > PARTNER_LOST * prm.neighbour_radius:
        return int(Behaviour.SEARCH), target, radius, limit
    a = TWO_PI * (prm.dance_rate * timer + float(i % DANCE_PHASES) / float(DANCE_PHASES))
    t = state.pos[q] + wp.vec3(prm.dance_radius * wp.cos(a), prm.dance_radius * wp.sin(a),
                               prm.dance_height * wp.sin(DANCE_VERTICAL_RATE * a))
    return int(Behaviour.DANCE), t, STEER_TARGET_RADIUS, prm.dance_speed


@wp.func
def search(prm: BehaviourParams, flower_grid: ColumnGrid, b: BehaviourData, fl: Flowers, state: SwarmState, i: int,
           p: wp.vec3, f: int, timer: float, radius: float, rng: wp.uint32):
    """Choosing a flower: the best-scored free one near (within flower_search), else the best of a few random ones;
    with none, a random target nearby. Returns (state, flower, timer, target, control-point radius, rng)."""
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
    if best < 0 and fl.count > 0:
        for _t in range(RANDOM_FLOWER_TRIES):
            k = wp.randi(rng, 0, fl.count)
            if can_take(fl, b, i, k):
                s = flower_score(b, fl, i, k, p, wp.randf(rng))
                if s < best_s:
                    best_s = s
                    best = k
    if best >= 0:
        b.flower[i] = best
        b.passed_seen[i] = state.cp_passed[i]
        return int(Behaviour.APPROACH), best, prm.approach_timeout, fl.head[best], fl.radius[best] + FLOWER_TARGET_MARGIN, rng
    step = prm.search_step
    t = p + wp.vec3(wp.randf(rng, -step, step), wp.randf(rng, -step, step), 0.0)
    return int(Behaviour.SEARCH), f, timer, t, radius, rng


@wp.func
def steer_flock(prm: BehaviourParams, state: SwarmState, st: int, p: wp.vec3, target: wp.vec3, radius: float,
                nearest: int, nearest_d: float, centroid: wp.vec3, n_same: int):
    """Loose attraction to the same species' centroid (not while approaching a flower), separation from the
    nearest flying neighbour (not while dancing). Returns (target, control-point radius)."""
    t = target
    r = radius
    if n_same > 0 and st != int(Behaviour.APPROACH):
        t += (centroid / float(n_same) - p) * prm.attraction
    if nearest >= 0 and nearest_d < SEPARATION_RANGE * prm.separation and st != int(Behaviour.DANCE):
        away = (p - state.pos[nearest]) / wp.max(nearest_d, 1.0e-3)
        t = p + away * SEPARATION_STEER + wp.vec3(0.0, 0.0, SEPARATION_LIFT * wp.sign(away[2] + 1.0e-3))
        r = STEER_TARGET_RADIUS
    return t, r


@wp.func
def obstacle_gap(bounds: WorldBounds, o: int, q: wp.vec3):
    """How far q is from obstacle o's surface [cm] (a cylinder: up to OBSTACLE_TOP_MARGIN above its top, else
    1e9), and the direction out of it (horizontal for a cylinder, not normalised)."""
    ob = bounds.obstacles[o]
    h = bounds.obstacle_height[o]
    dv = q - wp.vec3(ob[0], ob[1], ob[2])
    if h < 0.0:
        return wp.length(dv) - ob[3], dv
    if dv[2] <= h + OBSTACLE_TOP_MARGIN:
        dv = wp.vec3(dv[0], dv[1], 0.0)
        return wp.length(dv) - ob[3], dv
    return 1.0e9, dv


@wp.func
def avoid_obstacles(prm: BehaviourParams, bounds: WorldBounds, st: int, p: wp.vec3, target: wp.vec3):
    """Steers out and up from the spheres and cylinders that are closer than the obstacle margin, but for one
    within that margin of the flower being approached (steering away from it, a butterfly would never land on
    that flower; the contact keeps it out of the obstacle)."""
    t = target
    for o in range(bounds.n_obstacles):
        near, dv = obstacle_gap(bounds, o, p)
        flower_gap, _unused = obstacle_gap(bounds, o, target)
        if st == int(Behaviour.APPROACH) and flower_gap < prm.obstacle_margin:
            near = 1.0e9
        if near < prm.obstacle_margin:
            out = dv / wp.max(wp.length(dv), 1.0e-3)
            t = p + out * OBSTACLE_STEER + wp.vec3(0.0, 0.0, OBSTACLE_LIFT)
    return t


@wp.func
def avoid_stems(prm: BehaviourParams, flower_grid: ColumnGrid, fl: Flowers, p: wp.vec3, f: int, target: wp.vec3):
    """Does not fly through a stem below its flower (the flower ``f`` being approached excepted)."""
    t = target
    sx0, sx1, sy0, sy1 = query_columns(flower_grid, p, STEM_QUERY * prm.stem_clearance)
    for sy in range(sy0, sy1 + 1):
        s_begin, s_end = row_range(flower_grid, sy, sx0, sx1)
        for ks in range(s_begin, s_end):
            k2 = flower_grid.ids[ks]
            if k2 != f and p[2] < fl.stem_top[k2] + STEM_TOP_MARGIN:
                ds = p - fl.head[k2]
                ds = wp.vec3(ds[0], ds[1], 0.0)
                if wp.length(ds) < prm.stem_clearance:
                    t = p + ds / wp.max(wp.length(ds), 1.0e-3) * STEM_STEER + wp.vec3(0.0, 0.0, STEM_LIFT)
    return t


@wp.func
def keep_in_bounds(prm: BehaviourParams, st: int, target: wp.vec3):
    """Targets stay in the world and off the ground, and in the cruising band unless approaching a flower."""
    t = target
    he = prm.half_extent
    if st != int(Behaviour.APPROACH):
        t = wp.vec3(t[0], t[1], wp.clamp(t[2], prm.fly_low, prm.fly_high))
    return wp.vec3(wp.clamp(t[0], -BOUNDS_FRACTION * he[0], BOUNDS_FRACTION * he[0]),
                   wp.clamp(t[1], -BOUNDS_FRACTION * he[1], BOUNDS_FRACTION * he[1]),
                   wp.clamp(t[2], MIN_TARGET_HEIGHT, he[2]))


@wp.kernel(cuda_max_registers=64)  # capped: more warps per SM (benchmarks/ARCHIVE.md, "Fourth pass")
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
    nearest, nearest_d, centroid, n_same, candidate = scan_neighbours(grid, species_id, state, ctl, b, i, p,
                                                                      prm.neighbour_radius)
    target = p
    radius = FREE_TARGET_RADIUS
    limit = float(0.0)
    f = b.flower[i]
    timer = b.timer[i] - prm.frame_dt

    # ---- the state machine: a state may hand over to the next one within the frame
    if st == int(Behaviour.FEEDING):
        st, timer = feeding(prm, b, fl, ctl, i, f, timer)
    if st == int(Behaviour.APPROACH):
        st, timer, target, radius, limit, rng = approach(prm, b, fl, state, ctl, i, f, p, timer, rng)
    if st == int(Behaviour.TAKEOFF):
        st, timer, target, rng = takeoff(prm, b, fl, i, candidate, target, timer, rng)
    if st == int(Behaviour.DANCE):
        st, target, radius, limit = dance(prm, b, state, ctl, i, p, timer, target, radius, limit)
    if st == int(Behaviour.SEARCH):
        st, f, timer, target, radius, rng = search(prm, flower_grid, b, fl, state, i, p, f, timer, radius, rng)

    # ---- steering of every flying butterfly
    if st != int(Behaviour.FEEDING):
        target, radius = steer_flock(prm, state, st, p, target, radius, nearest, nearest_d, centroid, n_same)
        target = avoid_obstacles(prm, bounds, st, p, target)
        target = avoid_stems(prm, flower_grid, fl, p, f, target)
        target = keep_in_bounds(prm, st, target)

    b.state[i] = st
    b.timer[i] = timer
    ctl.cp_points[ctl.cp_start[i]] = wp.vec4(target[0], target[1], target[2], radius)
    ctl.speed_limit[i] = limit


@wp.kernel
def tick(frame: wp.array(dtype=int)):
    """Advances the frame counter on the device (part of the frame's captured graph)."""
    frame[0] = frame[0] + 1
