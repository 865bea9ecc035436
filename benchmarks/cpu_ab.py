"""Same-process A/B of the CPU flight kernel: this checkout's against an older commit's, alternating launches.

    python benchmarks/cpu_ab.py REF [ROUNDS] [THREADS]

REF's ``kernels/`` is extracted (git archive) into a temporary package and its flight kernel launched on the
same swarms as this checkout's (its structs are swapped for this checkout's, so both take the same arrays; this
works while SwarmState, SwarmControl, WorldBounds and SpeciesParams keep their fields). Two pairs of swarms:
the bench scene at N = 1e3 (autopilot, behaviours' control points) and a manual swarm; ROUNDS launches of 200
substeps each, the order alternating every round. Prints min and median ns per substep (per thread) of each and
their ratios: on a shared, noisy machine the ratio within one process is what to trust (BENCHMARKS.md).
"""

import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import warp as wp

ref = sys.argv[1] if len(sys.argv) > 1 else "HEAD"
rounds = int(sys.argv[2]) if len(sys.argv) > 2 else 30
threads = int(sys.argv[3]) if len(sys.argv) > 3 else 1
n = 1000

repo = Path(__file__).resolve().parents[1]
tmp = Path(tempfile.mkdtemp(prefix="warpfly_ab_"))
pkg = tmp / "warpfly_ab_old"
pkg.mkdir()
archive = subprocess.run(["git", "-C", str(repo), "archive", ref, "kernels"], check=True, capture_output=True).stdout
subprocess.run(["tar", "-x", "-C", str(pkg), "--strip-components=1"], input=archive, check=True)
for name, structs in (("flight.py", ["SwarmState", "SwarmControl", "WorldBounds"]), ("control.py", ["SpeciesParams"])):
    f = pkg / name
    src = f.read_text()
    for s in structs:
        src = src.replace(f"class {s}:", f"class _Old{s}:")
    here = "warpfly.kernels." + name[:-3]
    src = src.replace("import warp as wp\n", f"import warp as wp\nfrom {here} import {', '.join(structs)}  # A/B: same structs\n", 1)
    f.write_text(src)
sys.path.insert(0, str(tmp))
wp.config.quiet = True

import warpfly_ab_old.flight as old_flight  # noqa: E402

from warpfly.bench import SUBSTEPS, bench_scene  # noqa: E402
from warpfly.swarm import Swarm  # noqa: E402
from warpfly.world import World  # noqa: E402


def autopilot_pair():
    out = []
    for k in range(2):
        w = World(bench_scene(n), device="cpu", fps=60.0, fast_math=False)
        w.swarm.cpu_threads = threads
        if k == 1:
            w.swarm.kernel = old_flight.advance
        for _ in range(3):
            w.step_frame()
        out.append(w.swarm)
    return out


def manual_pair():
    species = World(bench_scene(16), device="cpu").loaded.species
    out = []
    for k in range(2):
        rng = np.random.default_rng(0)
        sid = rng.integers(0, 4, n) % len(species)
        m = Swarm(species, sid, rng.uniform(-100, 100, (n, 3)), yaw_deg=rng.uniform(-180, 180, n),
                  phase=rng.uniform(0, 1, n), device="cpu", fast_math=False)
        m.cpu_threads = threads
        if k == 1:
            m.kernel = old_flight.advance
        m.advance(SUBSTEPS)
        out.append(m)
    return out


print(f"this checkout vs {ref}: N = {n}, {threads} thread(s), {rounds} launches of {SUBSTEPS} substeps each")
for label, pair in (("autopilot", autopilot_pair()), ("manual", manual_pair())):
    ts = [[], []]
    for r in range(rounds):
        for k in (0, 1) if r % 2 == 0 else (1, 0):
            t0 = time.perf_counter()
            pair[k].advance(SUBSTEPS)
            ts[k].append(time.perf_counter() - t0)
    ns = lambda x: 1e9 * x * threads / (n * SUBSTEPS)  # noqa: E731
    mn, md = [min(t) for t in ts], [statistics.median(t) for t in ts]
    dpos = np.abs(pair[0].state.pos.numpy() - pair[1].state.pos.numpy()).max()
    print(f"{label:9s} new min {ns(mn[0]):6.1f} med {ns(md[0]):6.1f} | old min {ns(mn[1]):6.1f} med {ns(md[1]):6.1f} "
          f"ns/substep | new/old min {mn[0] / mn[1]:.3f} med {md[0] / md[1]:.3f} | max |dpos| {dpos:.2e} cm")
