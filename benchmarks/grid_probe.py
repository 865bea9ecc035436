"""Where a column-grid build's time goes on the GPU (1e6 points of the bench scene), and a correctness check."""
import time
import numpy as np
import warp as wp
from warpfly.bench import bench_scene, FPS
from warpfly.world import World
from warpfly.kernels.grid import column_keys, column_starts_by_column, column_starts_by_point

dev = "cuda:0"
world = World(bench_scene(1_000_000), device=dev, fps=FPS, fast_math=True)
b, sw = world.behaviour, world.swarm
gb = b.grid
g = gb.grid

def t(fn, reps=10):
    fn(); wp.synchronize_device(dev)
    t0 = time.perf_counter()
    for _ in range(reps):
        fn()
    wp.synchronize_device(dev)
    return 1e3 * (time.perf_counter() - t0) / reps

print("keys ms", t(lambda: wp.launch(column_keys, gb.n, inputs=[sw.state.pos, g], device=dev)))
def sort():
    wp.launch(column_keys, gb.n, inputs=[sw.state.pos, g], device=dev)
    wp.utils.radix_sort_pairs(g.keys, g.ids, gb.n, end_bit=gb._bits)
print("keys+sort ms", t(sort), "bits", gb._bits, "columns", g.nx * g.ny)
sort(); wp.synchronize_device(dev)
print("starts by point ms", t(lambda: wp.launch(column_starts_by_point, gb.n + 1, inputs=[g, gb.n], device=dev)))
print("starts by column ms", t(lambda: wp.launch(column_starts_by_column, g.nx * g.ny + 1, inputs=[g, gb.n], device=dev)))
print("build ms", t(lambda: gb.build(sw.state.pos)))
k = g.keys.numpy()[: gb.n]; f = g.first.numpy()
print("keys sorted", bool(np.all(np.diff(k) >= 0)), "first ok", bool(f[0] == 0 and f[-1] == gb.n and np.all(np.diff(f) >= 0)))
