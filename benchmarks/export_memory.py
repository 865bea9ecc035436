"""Peak memory of streamed outputs: a trajectory (.zarr, .npz) and a USD export of N butterflies over a clip.

    python benchmarks/export_memory.py [--butterflies 100000] [--seconds 10] [--fps 30] [--full] [--device cpu]
                                       [--out DIR] [--json]

Each case runs in a fresh process (so its peak resident set size is its own: VmHWM from /proc) on the meadow
scene scaled to N butterflies (the flower field and the ground grow with them, warpfly render --butterflies
does the same): build the world, record its peak RSS ("world"), then write the output frame by frame and read
the peak again ("peak"). The per-frame data (N x 3 parts for USD, N x the trajectory's arrays) is what the
writers must not accumulate; the simulation's substeps are not: without --full, each frame advances one 12 kHz
substep instead of 1/fps worth (memory is the same, the CPU time ~400 times less). Also run at a fifth of the
clip, so a peak that grew with the frame count would show.
"""

from __future__ import annotations

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

CASES = ("trajectory.zarr", "trajectory.npz", "export.usd")


def vm_hwm_mb() -> float:
    """This process's peak resident set size [MB] (Linux)."""
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith("VmHWM:"):
            return int(line.split()[1]) / 1024.0
    raise RuntimeError("no VmHWM in /proc/self/status")


def case(kind: str, n: int, seconds: float, fps: float, full: bool, device: str, out_dir: Path) -> dict:
    """One case in this process: returns its sizes, times and peaks."""
    from warpfly.runtime import quiet_warp
    from warpfly.scene import load_scene, scale_population

    quiet_warp()
    base = load_scene("meadow")
    loaded = load_scene("meadow", scale_population(base.scene, n) | {"render": {"fps": fps, "seconds": seconds}})
    frames = max(1, round(seconds * fps))
    t0 = time.perf_counter()
    if kind.startswith("trajectory"):
        from warpfly.record import SceneRun, record

        run = SceneRun.from_scene(loaded, device=device, fps=fps)
        world = run.world
    else:
        from warpfly.world import World

        world = World(loaded, device=device, fps=fps)
    if not full:
        world.substeps_per_frame = 1
    world_mb = vm_hwm_mb()
    t1 = time.perf_counter()
    out = out_dir / ("run" + Path(kind).suffix if kind.startswith("trajectory") else "swarm.usd")
    if kind.startswith("trajectory"):
        record(run, out, frames)
        info = {"frames": frames + 1}
    else:
        from warpfly.export import export_usd

        info = export_usd(loaded, out, frames=frames, world=world)
    t2 = time.perf_counter()
    size = sum(f.stat().st_size for f in out_dir.rglob("*") if f.is_file())
    return {"case": kind, "butterflies": world.n, "flowers": int(len(loaded.flowers["height"])), "frames": info["frames"],
            "clips": info.get("clips"), "world_mb": round(world_mb, 1), "peak_mb": round(vm_hwm_mb(), 1),
            "output_mb": round(size / 1e6, 1), "setup_s": round(t1 - t0, 1), "write_s": round(t2 - t1, 1),
            "substeps_per_frame": world.substeps_per_frame, "device": world.device}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--butterflies", type=int, default=100_000)
    ap.add_argument("--seconds", type=float, default=10.0)
    ap.add_argument("--fps", type=float, default=30.0)
    ap.add_argument("--full", action="store_true", help="simulate every substep (slow on a CPU)")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--out", default=None, help="folder for the outputs (default: a temporary one, removed)")
    ap.add_argument("--json", action="store_true")
    ap.add_argument("--case", default=None, help=argparse.SUPPRESS)  # internal: one case in this process
    a = ap.parse_args()
    if a.case:
        print(json.dumps(case(a.case, a.butterflies, a.seconds, a.fps, a.full, a.device, Path(a.out))))
        return
    rows = []
    for seconds in (a.seconds / 5, a.seconds):
        for kind in CASES:
            with tempfile.TemporaryDirectory(dir=a.out) as d:
                cmd = [sys.executable, __file__, "--case", kind, "--butterflies", str(a.butterflies), "--seconds",
                       str(seconds), "--fps", str(a.fps), "--device", a.device, "--out", d] + (["--full"] if a.full else [])
                r = subprocess.run(cmd, capture_output=True, text=True, env=os.environ | {"PYTHONUNBUFFERED": "1"})
                if r.returncode != 0:
                    sys.exit(f"{kind}: {r.stderr}")
                rows.append(json.loads(r.stdout.strip().splitlines()[-1]))
                if not a.json:
                    print(json.dumps(rows[-1]), flush=True)
    if a.json:
        print(json.dumps(rows, indent=2))


if __name__ == "__main__":
    main()
