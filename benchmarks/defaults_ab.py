"""Same-process A/B of the CPU flight kernel under two sets of defaults: this checkout's presets and lift/drag
default against an older commit's (its species.toml shapes, its default lift/drag preset), on the same kernel.

    python benchmarks/defaults_ab.py REF [ROUNDS] [N]

Two swarms of N butterflies (the four Table 2 species in turn, control points ahead, 200 substeps a launch) are
advanced alternately ROUNDS times; prints the min and median ns per butterfly-substep of each and new/old. On a
shared, noisy machine the min within one process is what to trust (BENCHMARKS.md).
"""

import re
import statistics
import subprocess
import sys
import time
import tomllib
from pathlib import Path

import numpy as np
import warp as wp

from warpfly.coefficients import DEFAULT
from warpfly.species import PRESETS, parse_species
from warpfly.swarm import Swarm

ref = sys.argv[1] if len(sys.argv) > 1 else "main"
rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 30
n = int(sys.argv[3]) if len(sys.argv) > 3 else 1000
repo = Path(__file__).resolve().parents[1]
show = lambda path: subprocess.run(["git", "-C", str(repo), "show", f"{ref}:{path}"], check=True,  # noqa: E731
                                   capture_output=True, text=True).stdout
old_table = tomllib.loads(show("warpfly/presets/species.toml"))["species"]
old_default = re.search(r'^DEFAULT = "(\w+)"', show("warpfly/coefficients.py"), re.M)[1]
names = list(PRESETS)
old_species = [parse_species(k, old_table[k]) for k in names]
new_species = [PRESETS[k] for k in names]
wp.init()
rng = np.random.default_rng(0)
pos = rng.uniform(-100, 100, (n, 3)) + [0, 0, 200]
sid = np.arange(n) % len(names)
cps = [[[pos[i, 0] + 1e4, pos[i, 1], pos[i, 2], 1.0]] for i in range(n)]


def swarm(species, coefficients):
    return Swarm(species, sid, pos, yaw_deg=0.0, phase=rng.uniform(0, 1, n), control_points=cps,
                 coefficients=coefficients, device="cpu")


sw = {"old": swarm(old_species, old_default), "new": swarm(new_species, DEFAULT)}
times = {k: [] for k in sw}
for s in sw.values():
    s.advance(200)  # compile, warm
for _ in range(rounds):
    for k, s in sw.items():
        wp.synchronize()
        t0 = time.perf_counter()
        s.advance(200)
        wp.synchronize()
        times[k].append((time.perf_counter() - t0) / (200 * n) * 1e9)
print(f"ref {ref}: old = its presets + {old_default}; new = this checkout's presets + {DEFAULT}; N = {n}, "
      f"{rounds} rounds of 200 substeps, ns per butterfly-substep")
for k in sw:
    print(f"  {k}: min {min(times[k]):.1f}  median {statistics.median(times[k]):.1f}")
print(f"  new/old: min {min(times['new']) / min(times['old']):.3f}  "
      f"median {statistics.median(times['new']) / statistics.median(times['old']):.3f}")
