"""How far a resumed run departs from an uninterrupted one, and two uninterrupted runs from each other.

    python benchmarks/resume_divergence.py [--device cuda] [--butterflies 2000] [--frames 60] [--at 30]

Runs the meadow scene (scaled to N butterflies, flower visits on) three times on one device: A and B
uninterrupted for FRAMES frames, C checkpointed at frame AT, rebuilt from the file and run to FRAMES. Prints, per
frame after AT, how many butterflies' positions differ between A and B and between A and C, and whether the
state at the checkpoint was restored bit for bit. On the CPU all counts are 0; on CUDA, A-B differences come
from the flower-occupancy atomics (which of two butterflies arriving in the same frame gets the last place),
and A-C should look like A-B, not worse.
"""

import argparse
import tempfile
from pathlib import Path

import numpy as np

from warpfly import checkpoint
from warpfly.runtime import quiet_warp, resolve_device
from warpfly.scene import load_scene, scale_population
from warpfly.world import World

quiet_warp()
ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
ap.add_argument("--device", default="cpu")
ap.add_argument("--butterflies", type=int, default=2000)
ap.add_argument("--frames", type=int, default=60)
ap.add_argument("--at", type=int, default=30)
a = ap.parse_args()
dev = resolve_device(a.device)
loaded = load_scene("meadow", scale_population(load_scene("meadow").scene, a.butterflies))
runs = [World(loaded, device=dev) for _ in range(3)]
for w in runs:
    w.advance_to(a.at)
with tempfile.TemporaryDirectory() as d:
    ck = Path(d) / "ck.npz"
    runs[2].save_checkpoint(ck)
    saved = checkpoint.world_arrays(runs[2])
    runs[2], _ = World.from_checkpoint(ck)
restored = checkpoint.world_arrays(runs[2])
print("restored bit for bit at frame", a.at, ":", all(np.array_equal(saved[k], restored[k]) for k in saved))
print("frame  differ(A,B)  differ(A,resumed)  fed(A)")
for k in range(a.at + 1, a.frames + 1):
    for w in runs:
        w.step_frame()
    p = [w.swarm.state.pos.numpy() for w in runs]
    fed = int(runs[0].behaviour.data.feeds.numpy().sum())
    print(f"{k:5d}  {int((p[0] != p[1]).any(axis=1).sum()):11d}  {int((p[0] != p[2]).any(axis=1).sum()):17d}  {fed:6d}")
