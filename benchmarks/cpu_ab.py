"""Same-process A/B of the CPU flight and behaviour kernels: this checkout's against an older commit's.

    python benchmarks/cpu_ab.py REF [ROUNDS] [THREADS]

REF's ``kernels/`` is extracted (git archive) into a temporary package, and its kernels are launched on the
same swarms as this checkout's, alternating every round: the structs both take (SwarmState, SwarmControl,
WorldBounds, SpeciesParams, ColumnGrid, Flowers, BehaviourData: wherever REF defines them) are swapped for this
checkout's, so both take the same arrays; this works while those structs keep their fields. REF's
BehaviourParams is filled from this checkout's by field name. Cases: the flight kernel on the bench scene at
N = 1e3 (autopilot, behaviours' control points) and on a manual swarm, ROUNDS launches of 200 substeps each; the
behaviour kernel (with the neighbour grid) on the bench scene at N = 1e4, ROUNDS frames. Prints min and median
ns per butterfly-substep (flight) or per butterfly (behaviours) and the ratios new/old: on a shared, noisy
machine the ratio within one process is what to trust (BENCHMARKS.md).
"""

import re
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
n_behave = 10_000
SHARED = {"SwarmState": "types", "SwarmControl": "types", "WorldBounds": "types", "SpeciesParams": "types",
          "Flowers": "types", "BehaviourData": "types", "ColumnGrid": "grid"}

repo = Path(__file__).resolve().parents[1]
tmp = Path(tempfile.mkdtemp(prefix="warpfly_ab_"))
pkg = tmp / "warpfly_ab_old"
pkg.mkdir()
archive = subprocess.run(["git", "-C", str(repo), "archive", ref, "kernels"], check=True, capture_output=True).stdout
subprocess.run(["tar", "-x", "-C", str(pkg), "--strip-components=1"], input=archive, check=True)
for f in pkg.glob("*.py"):
    src = f.read_text().replace("from warpfly.modes import", "from warpfly.kernels.types import")
    defined = [s for s in SHARED if re.search(rf"^class {s}:", src, flags=re.M)]
    for s in defined:
        src = re.sub(rf"^class {s}:", f"class _Old{s}:", src, flags=re.M)
        src = src.replace("import warp as wp\n", f"import warp as wp\nfrom warpfly.kernels.{SHARED[s]} import {s}  # A/B\n", 1)
    f.write_text(src)
sys.path.insert(0, str(tmp))
wp.config.log_level = wp.LOG_WARNING

import warpfly_ab_old.behaviour as old_behaviour  # noqa: E402
import warpfly_ab_old.flight as old_flight  # noqa: E402
from warpfly.kernels import behaviour as new_behaviour  # noqa: E402

from warpfly.bench import SUBSTEPS, bench_scene  # noqa: E402
from warpfly.swarm import Swarm  # noqa: E402
from warpfly.world import World  # noqa: E402

old_params_type = getattr(old_behaviour, "BehaviourParams", None) or old_behaviour.__dict__.get("BehaviourParams")
if old_params_type is None:  # REF keeps BehaviourParams in its types module
    import warpfly_ab_old.types as old_types  # noqa: E402

    old_params_type = old_types.BehaviourParams


def old_params(new):
    """REF's BehaviourParams, its fields copied from this checkout's by name."""
    p = old_params_type()
    for name in old_params_type.vars:
        setattr(p, name, getattr(new, name))
    return p


def as_old(swarm):
    """Makes ``swarm`` launch REF's flight kernel; a REF from before kernels.types.LiftDrag takes the lift/drag
    model as (kind, C_l table, C_d table) instead."""
    swarm.kernel = old_flight.advance
    if "table_cl" not in [a.label for a in old_flight.advance.adj.args]:
        return
    st, m = swarm.stepper, swarm.stepper.model
    from warpfly.kernels.types import CONTROL_INTERVAL

    def launch(kernel, state, control, bounds, n_substeps, step0, first, count):
        wp.launch(kernel, dim=count, inputs=[m.species_params, m.species_id, m.lift_drag.kind, m.lift_drag.cl,
                                             m.lift_drag.cd, float(m.dt), int(n_substeps), int(first),
                                             int(step0 % CONTROL_INTERVAL), control, bounds, state, st.blowup_count],
                  device=m.device, block_dim=st.block_dim)
    st._launch = launch


def autopilot_pair():
    out = []
    for k in range(2):
        w = World(bench_scene(n), device="cpu", fps=60.0, fast_math=False)
        w.swarm.stepper.cpu_threads = threads
        if k == 1:
            as_old(w.swarm)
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
        m.stepper.cpu_threads = threads
        if k == 1:
            as_old(m)
        m.advance(SUBSTEPS)
        out.append(m)
    return out


def behave_pair():
    """Two worlds at n_behave; each 'advance' runs one frame of behaviours (grid + kernel) with one kernel."""
    out = []
    for k in range(2):
        w = World(bench_scene(n_behave), device="cpu", fps=60.0, fast_math=False)
        for _ in range(3):
            w.step_frame()
        b = w.behaviour
        kernel, params = (new_behaviour.behave, b.params) if k == 0 else (old_behaviour.behave, old_params(b.params))

        def frame(_unused, b=b, kernel=kernel, params=params, sw=w.swarm):
            b.grid.build(sw.state.pos)
            wp.launch(kernel, b.n, inputs=[params, b.frame, sw.species_id, b.grid.grid, b.flower_grid.grid, b.flowers,
                                           sw.bounds, b.data, sw.state, sw.control], device="cpu")

        w.advance = frame
        out.append(w)
    return out


print(f"this checkout vs {ref}: {threads} thread(s), {rounds} rounds")
for label, pair, count, per in (("autopilot", autopilot_pair(), n, SUBSTEPS), ("manual", manual_pair(), n, SUBSTEPS),
                                ("behaviour", behave_pair(), n_behave, 1)):
    ts = [[], []]
    for r in range(rounds):
        for k in (0, 1) if r % 2 == 0 else (1, 0):
            t0 = time.perf_counter()
            pair[k].advance(SUBSTEPS)
            ts[k].append(time.perf_counter() - t0)
    ns = lambda x: 1e9 * x * (threads if per > 1 else 1) / (count * per)  # noqa: E731
    mn, md = [min(t) for t in ts], [statistics.median(t) for t in ts]
    unit = "ns/substep" if per > 1 else "ns/butterfly"
    extra = ""
    if per > 1:
        extra = f" | max |dpos| {np.abs(pair[0].state.pos.numpy() - pair[1].state.pos.numpy()).max():.2e} cm"
    print(f"{label:9s} new min {ns(mn[0]):6.1f} med {ns(md[0]):6.1f} | old min {ns(mn[1]):6.1f} med {ns(md[1]):6.1f} "
          f"{unit} | new/old min {mn[0] / mn[1]:.3f} med {md[0] / md[1]:.3f}{extra}")
