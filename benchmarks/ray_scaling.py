"""Scaling on Ray (issue 18): wall time of a sweep and of a chunked render with 1, 2, 4 local workers, as
speed-up over one worker and efficiency = speed-up / workers. Each command runs as a user would run it (its own
local Ray started and shut down, inside the timing).

    python benchmarks/ray_scaling.py [--workers 1,2,4] [--json PATH]

The sweep: docs/examples/meadow-sweep.toml (12 runs) at --seconds; the render: the meadow at 320x180 for
--frames frames in 4 chunks, and once without --chunks (one process, no Ray) for reference.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def timed(args: list[str]) -> float:
    t0 = time.perf_counter()
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", *args], capture_output=True, text=True)
    if r.returncode != 0:
        raise SystemExit(f"{' '.join(args)} failed:\n{r.stderr[-2000:]}")
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--workers", default="1,2,4")
    ap.add_argument("--frames", type=int, default=48)
    ap.add_argument("--chunks", type=int, default=4)
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    workers = [int(x) for x in a.workers.split(",")]
    rows = []
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        render = ["render", "meadow", "--width", "320", "--height", "180", "--frames", str(a.frames), "-q"]
        t_single = timed(render + ["--out", str(tmp / "single.mp4")])
        for w in workers:
            t_sweep = timed(["sweep", str(ROOT / "docs/examples/meadow-sweep.toml"), "--out", str(tmp / f"sweep{w}"),
                             "--workers", str(w), "-q"])
            t_render = timed(render + ["--out", str(tmp / f"chunked{w}.mp4"), "--chunks", str(a.chunks),
                                       "--workers", str(w)])
            rows.append({"workers": w, "sweep_s": t_sweep, "chunked_render_s": t_render})
    for r in rows:
        r["sweep_speedup"] = rows[0]["sweep_s"] / r["sweep_s"]
        r["sweep_efficiency"] = r["sweep_speedup"] * rows[0]["workers"] / r["workers"]
        r["render_speedup"] = rows[0]["chunked_render_s"] / r["chunked_render_s"]
        r["render_efficiency"] = r["render_speedup"] * rows[0]["workers"] / r["workers"]
    doc = {"cpus": os.cpu_count(), "frames": a.frames, "chunks": a.chunks, "single_render_s": t_single, "rows": rows}
    if a.json:
        Path(a.json).write_text(json.dumps(doc, indent=2))
    print(f"CPUs {os.cpu_count()}; one-process render (no Ray) {t_single:.1f} s")
    print(f"{'workers':>7s} {'sweep s':>8s} {'speed-up':>8s} {'eff.':>5s} {'render s':>9s} {'speed-up':>8s} {'eff.':>5s}")
    for r in rows:
        print(f"{r['workers']:7d} {r['sweep_s']:8.1f} {r['sweep_speedup']:8.2f} {r['sweep_efficiency']:5.2f} "
              f"{r['chunked_render_s']:9.1f} {r['render_speedup']:8.2f} {r['render_efficiency']:5.2f}")


if __name__ == "__main__":
    main()
