"""Where a GPU frame's time goes at scale: renders N butterflies at 1080p under cProfile (benchmarks/gpu.sh)."""
import cProfile
import pstats
import sys
import time

import warp as wp

from warpfly.bench import bench_scene
from warpfly.render import SceneRenderer
from warpfly.world import World

n = int(sys.argv[1]) if len(sys.argv) > 1 else 100_000
world = World(bench_scene(n), device="cuda:0", fps=60)
r = SceneRenderer(world, 1920, 1080)
r.draw(color_only=True)
r.draw(color_only=True)
print("interop:", r.interop, r.interop_error, "detail:", r.detail)
for label, fn in (("upload", r.upload_poses), ("draw", lambda: r.draw(upload=False, color_only=True))):
    wp.synchronize()
    t = time.perf_counter()
    for _ in range(5):
        fn()
    wp.synchronize()
    print(label, "ms", 1000 * (time.perf_counter() - t) / 5)
prof = cProfile.Profile()
prof.enable()
for _ in range(5):
    r.draw(upload=False, color_only=True)
prof.disable()
pstats.Stats(prof).sort_stats("tottime").print_stats(12)
