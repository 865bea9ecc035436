"""Issue 33 item 1 (the heading's sine and cosine only when it turns): how often a substep does not turn, per
butterfly and per warp of 32 consecutive butterflies (a GPU skips a branch only when its whole warp does); and
the same for held wings (the fast-math kernel's flapping without a branch).

    python benchmarks/results/2026-12-25-sm90-sass-pass2/turn_probe.py [N] [SUBSTEPS]

The bench scene on the CPU, 30 frames in, then one substep per launch: after substep k the state's bearing
(phi_h after the turn) is what substep k + 1 turns by unless k + 1 is a decision substep (every
CONTROL_INTERVAL), so bearing == 0 there means substep k + 1 would not turn."""

import sys

import numpy as np

from warpfly.bench import bench_scene
from warpfly.kernels.types import CONTROL_INTERVAL
from warpfly.runtime import quiet_warp
from warpfly.world import World

quiet_warp()
n = int(sys.argv[1]) if len(sys.argv) > 1 else 1024
substeps = int(sys.argv[2]) if len(sys.argv) > 2 else 400
w = World(bench_scene(n), device="cpu", fps=60.0)
for _ in range(30):
    w.step_frame()
sw = w.swarm
still = flying = warps_still = warps = held = warps_held = 0
for _ in range(substeps):
    sw.advance(1)
    if sw.steps % CONTROL_INTERVAL == 0:
        continue
    s = sw.state
    live = (s.status.numpy() == 0) & (sw.control.perch.numpy() == 0) & (s.cmd_hold.numpy() >= 0)
    no_turn = (s.bearing.numpy() == 0.0) & live
    still += no_turn.sum()
    flying += live.sum()
    m = len(live) // 32 * 32
    warp_still = (no_turn | ~live)[:m].reshape(-1, 32).all(axis=1)
    warps_still += warp_still.sum()
    warps += len(warp_still)
    h = (s.held.numpy() != 0) & live
    held += h.sum()
    warps_held += ((h | ~live)[:m].reshape(-1, 32).all(axis=1) & live[:m].reshape(-1, 32).any(axis=1)).sum()
print(f"bench scene N={n}, {substeps} substeps: between decisions {still / flying:.3f} of the flying butterflies' "
      f"substeps do not turn; {warps_still / warps:.3f} of the warps' substeps have no butterfly turning")
print(f"held wings: {held / flying:.3f} of the flying butterflies' substeps; {warps_held / warps:.3f} of the warps' "
      f"substeps have every flying butterfly held")
