"""Swarm behaviours (flower visits, dancing, separation, obstacles): the Python side of kernels/behaviour.py.

Allocates every array once; :meth:`Behaviours.update` runs once per video frame: rebuild the neighbour column
grid over the butterflies, then one launch of :func:`warpfly.kernels.behaviour.behave`. It takes plain
parameters (the scene's ``[behaviour]`` table, the flowers as laid out, the world's size), never the scene.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import warp as wp

from .kernels.behaviour import behave, tick
from .kernels.grid import ColumnGridBuilder
from .kernels.types import Behaviour, BehaviourData, BehaviourParams, Flowers
from .scene import Behaviour as BehaviourSettings
from .swarm import Swarm

FLOWER_COLUMN_CM = 50.0  # flower grid: columns at least this wide (the flower search and stem queries)


def flowers_on_device(flowers: dict, device: str) -> Flowers:
    """The flowers of :func:`warpfly.scene.layout_flowers` as the kernels' struct (one placeholder row if none)."""
    nf = len(flowers["height"])
    f = Flowers()

    def arr(values, empty, dtype):
        return wp.array(values if nf else empty, dtype=dtype, device=device)

    heads = np.column_stack([flowers["xy"], flowers["height"] + 0.5]).astype(np.float32).reshape(-1, 3)
    f.head = arr(heads, np.zeros((1, 3), np.float32), wp.vec3)
    f.radius = arr(flowers["head_radius"].astype(np.float32), np.ones(1, np.float32), float)
    f.stem_top = arr(flowers["height"].astype(np.float32), np.zeros(1, np.float32), float)
    f.color = arr(flowers["color"].astype(np.float32), np.zeros((1, 3), np.float32), wp.vec3)
    f.capacity = arr(flowers["capacity"].astype(np.int32), np.zeros(1, np.int32), int)
    f.occupancy = wp.zeros(max(nf, 1), dtype=int, device=device)
    f.count = nf
    return f


# The kernels' BehaviourParams, each field declared once (tests/test_behaviour_declared.py checks that every field
# has exactly one source and every [behaviour] setting exactly one way to the kernels):
# field <- the scene's [behaviour] setting (the same units)
SETTINGS = {
    "slowdown": "approach_slowdown_cm", "separation": "separation_cm", "neighbour_radius": "neighbour_radius_cm",
    "flower_search": "flower_search_cm", "dance_probability": "dance_probability", "attraction": "attraction",
    "takeoff_seconds": "takeoff_seconds", "takeoff_climb": "takeoff_climb_cm", "approach_timeout": "approach_timeout_s",
    "approach_min_speed": "approach_min_speed_cm_s", "dance_radius": "dance_radius_cm", "dance_height": "dance_height_cm",
    "dance_rate": "dance_turns_per_s", "dance_speed": "dance_speed_cm_s", "search_step": "search_step_cm",
    "obstacle_margin": "obstacle_margin_cm", "stem_clearance": "stem_clearance_cm",
}
# (low, high) fields <- a [behaviour] range setting's two ends [s]
RANGES = {"feed_seconds": ("feed_min", "feed_max"), "dance_seconds": ("dance_min", "dance_max")}
# fields from the run and the world, not from [behaviour]: behaviour_params' own arguments
RUN_FIELDS = ("frame_dt", "seed", "half_extent", "fly_low", "fly_high")
# [behaviour] settings that reach the kernels another way than BehaviourParams (warpfly.world)
ELSEWHERE = {
    "mode": "which behaviours run (World: wander control points or Behaviours)",
    "waypoints": "wander's control points per butterfly (World, Control)",
    "waypoint_radius_cm": "wander's control-point radius (World, Control)",
    "obstacles": "the swarm's hard contacts (Swarm.set_bounds)",
    "cruise_speed_cm_s": "the cruise command far from flowers (Behaviours)",
    "color_preference": "each species' preferred flower colour (Behaviours' preferences)",
}


def behaviour_params(settings: BehaviourSettings, *, frame_dt: float, seed: int, world_size_cm: Sequence[float],
                     fly_band_cm: Sequence[float]) -> BehaviourParams:
    """The kernels' parameter struct from the scene's [behaviour] settings, the frame interval [s], the seed,
    the world's size [cm] and the band of heights the butterflies cruise in [cm]."""
    sx, sy, sz = world_size_cm
    p = BehaviourParams()
    p.frame_dt = frame_dt
    p.seed = int(seed)
    p.half_extent = wp.vec3(sx / 2, sy / 2, sz)
    p.fly_low, p.fly_high = float(fly_band_cm[0]), float(fly_band_cm[1])
    for field, name in SETTINGS.items():
        setattr(p, field, getattr(settings, name))
    for name, (low, high) in RANGES.items():
        lo, hi = getattr(settings, name)
        setattr(p, low, lo)
        setattr(p, high, hi)
    return p


class Behaviours:
    """The behaviour state of a swarm (one control point per butterfly, set every frame).

    Args:
        swarm: the swarm whose control points and perching the behaviours set.
        flowers: the flowers as :func:`warpfly.scene.layout_flowers` lays them out.
        params: :func:`behaviour_params`.
        preferences: per species (the swarm's species order) a preferred flower colour (RGB in [0, 1]) or None.
        cruise_speed_cm_s: speed far from flowers [cm/s].
        world_size_cm: the world's size (the grids cover its ground) [cm].
        rng: the random generator of the initial state (draws the first timers).
    """

    def __init__(self, swarm: Swarm, flowers: dict, params: BehaviourParams, *, preferences: Sequence,
                 cruise_speed_cm_s: float, world_size_cm: Sequence[float], rng: np.random.Generator):
        self.swarm = sw = swarm
        dev = sw.device
        n = self.n = sw.n
        # one control point per butterfly, set each frame by the behaviour kernel
        start = np.column_stack([sw.state.pos.numpy(), np.full(n, 5.0)]).astype(np.float32)
        sw.set_control_points(start[:, None, :], loop=0)
        self.params = params
        self.flowers = flowers_on_device(flowers, dev)
        self.flower_grid = ColumnGridBuilder(world_size_cm, self.flowers.count, FLOWER_COLUMN_CM, dev)
        self.flower_grid.build(self.flowers.head)  # flowers do not move: once

        b = self.data = BehaviourData()
        sid = sw.species_id_np
        pref = np.zeros((n, 3), np.float32)
        weight = np.zeros(n, np.float32)
        for k, colour in enumerate(preferences):
            if colour is not None:
                pref[sid == k] = colour
                weight[sid == k] = 1.0
        b.state = wp.full(n, int(Behaviour.SEARCH), dtype=int, device=dev)
        b.flower = wp.full(n, -1, dtype=int, device=dev)
        b.last_flower = wp.full(n, -1, dtype=int, device=dev)
        b.partner = wp.full(n, -1, dtype=int, device=dev)
        b.timer = wp.array(rng.uniform(0, 1, n).astype(np.float32), dtype=float, device=dev)
        b.passed_seen = wp.zeros(n, dtype=int, device=dev)
        b.feeds = wp.zeros(n, dtype=int, device=dev)
        b.pref_color = wp.array(pref, dtype=wp.vec3, device=dev)
        b.pref_weight = wp.array(weight, dtype=float, device=dev)
        b.cruise_speed = wp.full(n, float(cruise_speed_cm_s), dtype=float, device=dev)
        closed = np.radians([s.flap_max_up_deg for s in sw.species])[sid]  # per species, then per butterfly
        b.closed_angle = wp.array(closed.astype(np.float32), dtype=float, device=dev)
        self.grid = ColumnGridBuilder(world_size_cm, n, max(params.neighbour_radius, 1.0), dev)
        self.frame = wp.zeros(1, dtype=int, device=dev)

    def update(self) -> None:
        """One frame of behaviour: neighbour grid, then the behaviour kernel (all butterflies at once)."""
        sw = self.swarm
        self.grid.build(sw.state.pos)
        wp.launch(behave, self.n,
                  inputs=[self.params, self.frame, sw.species_id, self.grid.grid, self.flower_grid.grid, self.flowers,
                          sw.bounds, self.data, sw.state, sw.control],
                  device=sw.device)
        wp.launch(tick, 1, inputs=[self.frame], device=sw.device)

    def snapshot(self) -> dict[str, np.ndarray]:
        return {"behaviour": self.data.state.numpy().copy(), "flower": self.data.flower.numpy().copy(),
                "feeds": self.data.feeds.numpy().copy(), "occupancy": self.flowers.occupancy.numpy().copy()}


__all__ = ["Behaviours", "behaviour_params", "flowers_on_device"]
