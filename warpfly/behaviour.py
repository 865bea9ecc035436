"""Swarm behaviours (flower visits, dancing, separation, obstacles): the Python side of kernels/behaviour.py.

Allocates every array once; :meth:`Behaviours.update` runs once per video frame: rebuild the neighbour column
grid over the butterflies, then one launch of :func:`warpfly.kernels.behaviour.behave`.
"""

from __future__ import annotations

import math

import numpy as np
import warp as wp

from .kernels.behaviour import BehaviourData, BehaviourParams, Flowers, behave, tick
from .kernels.grid import ColumnGrid, column_keys, column_starts_by_column, column_starts_by_point
from .modes import Behaviour


FLOWER_COLUMN_CM = 50.0  # flower queries: 12 cm (stems) and the flower search radius


class ColumnGridBuilder:
    """Builds a :class:`warpfly.kernels.grid.ColumnGrid` over ``n`` points, arrays allocated once.

    Columns are at least ``min_cell`` wide (a query of that radius then reads at most 3 x 3 columns, as 3 row
    ranges); wider where the world would otherwise need more than ``max_columns`` of them (a sparse world's
    queries test more points per column instead of clearing and scanning empty ones).
    """

    def __init__(self, size_cm, n: int, min_cell: float, device: str, max_columns: int | None = None):
        sx, sy = float(size_cm[0]), float(size_cm[1])
        max_columns = max_columns or max(4 * n, 4096)
        cell = max(float(min_cell), math.sqrt(sx * sy / max_columns), 1.0e-3)
        g = self.grid = ColumnGrid()
        g.origin_x, g.origin_y = -0.5 * sx, -0.5 * sy
        g.inv_cell = 1.0 / cell
        g.nx, g.ny = max(1, math.ceil(sx / cell)), max(1, math.ceil(sy / cell))
        self.n = n
        g.ids = wp.zeros(2 * max(n, 1), dtype=int, device=device)
        g.keys = wp.zeros(2 * max(n, 1), dtype=int, device=device)
        g.first = wp.zeros(g.nx * g.ny + 1, dtype=int, device=device)
        self._bits = max(1, int(g.nx * g.ny).bit_length())  # the sort looks at these key bits only
        self.device = device
        self.by_column = wp.get_device(device).is_cuda  # how first[] is found (kernels/grid.py)

    def build(self, points: wp.array) -> None:
        """Sorts the points into their columns (no host synchronisation: capturable in a CUDA graph)."""
        g = self.grid
        wp.launch(column_keys, self.n, inputs=[points, g], device=self.device)
        wp.utils.radix_sort_pairs(g.keys, g.ids, self.n, end_bit=self._bits)
        if self.by_column:
            wp.launch(column_starts_by_column, g.nx * g.ny + 1, inputs=[g, self.n], device=self.device)
        else:
            wp.launch(column_starts_by_point, self.n + 1, inputs=[g, self.n], device=self.device)


class Behaviours:
    """Owns the behaviour state of a :class:`warpfly.world.World` (one control point per butterfly)."""

    def __init__(self, world, rng: np.random.Generator):
        self.world = world
        sw = world.swarm
        dev = sw.device
        sc = world.loaded.scene
        bh = sc.behaviour
        n = sw.n
        self.n = n
        # one control point per butterfly, set each frame by the behaviour kernel
        start = np.column_stack([sw.state.pos.numpy(), np.full(n, 5.0)]).astype(np.float32)
        sw.set_control_points([row[None, :] for row in start], loop=0)
        hx, hy, hz = sc.world.size_cm[0] / 2, sc.world.size_cm[1] / 2, sc.world.size_cm[2]

        fl = world.loaded.flowers
        nf = len(fl["height"])
        f = self.flowers = Flowers()
        heads = np.column_stack([fl["xy"], fl["height"] + 0.5]).astype(np.float32).reshape(-1, 3)
        f.head = wp.array(heads if nf else np.zeros((1, 3), np.float32), dtype=wp.vec3, device=dev)
        f.radius = wp.array(fl["head_radius"].astype(np.float32) if nf else np.ones(1, np.float32), dtype=float, device=dev)
        f.stem_top = wp.array(fl["height"].astype(np.float32) if nf else np.zeros(1, np.float32), dtype=float, device=dev)
        f.color = wp.array(fl["color"].astype(np.float32) if nf else np.zeros((1, 3), np.float32), dtype=wp.vec3, device=dev)
        f.capacity = wp.array(fl["capacity"].astype(np.int32) if nf else np.zeros(1, np.int32), dtype=int, device=dev)
        f.occupancy = wp.zeros(max(nf, 1), dtype=int, device=dev)
        f.count = nf
        self.flower_grid = ColumnGridBuilder(sc.world.size_cm, nf, FLOWER_COLUMN_CM, dev)
        self.flower_grid.build(f.head)  # flowers do not move: once

        b = self.data = BehaviourData()
        names = world.loaded.species_names
        sid = sw.species_id_np
        pref = np.zeros((n, 3), np.float32)
        weight = np.zeros(n, np.float32)
        for k, name in enumerate(names):
            if name in bh.color_preference:
                pref[sid == k] = bh.color_preference[name]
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
        b.cruise_speed = wp.full(n, 250.0, dtype=float, device=dev)
        b.closed_angle = wp.array(np.radians([sw.species[k].flap_max_up_deg for k in sid]).astype(np.float32),
                                  dtype=float, device=dev)

        p = self.params = BehaviourParams()
        p.frame_dt = world.substeps_per_frame / 12000.0
        p.seed = int(sc.population.seed)
        p.half_extent = wp.vec3(hx, hy, hz)
        lo, hi = sc.population.height_cm
        p.fly_low = float(min(lo, 0.9 * hz))
        p.fly_high = float(min(hi, 0.95 * hz))
        p.slowdown = bh.approach_slowdown_cm
        p.separation = bh.separation_cm
        p.neighbour_radius = bh.neighbour_radius_cm
        p.flower_search = 150.0
        p.dance_probability = bh.dance_probability
        p.attraction = bh.attraction
        p.feed_min, p.feed_max = bh.feed_seconds
        self.grid = ColumnGridBuilder(sc.world.size_cm, n, max(bh.neighbour_radius_cm, 1.0), dev)
        self.frame = wp.zeros(1, dtype=int, device=dev)

    def update(self) -> None:
        """One frame of behaviour: neighbour grid, then the behaviour kernel (all butterflies at once)."""
        sw = self.world.swarm
        self.grid.build(sw.state.pos)
        wp.launch(behave, self.n,
                  inputs=[self.params, self.frame, sw.species_id, self.grid.grid, self.flower_grid.grid, self.flowers,
                          sw.bounds, self.data, sw.state, sw.control],
                  device=sw.device)
        wp.launch(tick, 1, inputs=[self.frame], device=sw.device)

    def snapshot(self) -> dict[str, np.ndarray]:
        return {"behaviour": self.data.state.numpy().copy(), "flower": self.data.flower.numpy().copy(),
                "feeds": self.data.feeds.numpy().copy(), "occupancy": self.flowers.occupancy.numpy().copy()}


__all__ = ["Behaviours", "ColumnGridBuilder"]
