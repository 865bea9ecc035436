"""What the look costs (issue 17): the bench scene (warpfly.bench.bench_scene: the meadow scaled to N butterflies,
an overview orbit camera) end to end (simulate, poses, draw, splat, read-back, encode; 10 frames to start the
encoder, then the timed ones), with shadows and motion blur on and off, in one process.

    python benchmarks/look_ab.py [--device cuda] [--n 100000] [--size 1920x1080] [--frames 60]

Run under an older checkout's package (PYTHONPATH=.device/old) it times that code's default frame only (the
"before": no shadows, no blur). One line per variant: frames/s end to end and the per-stage split [ms].
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import tempfile
import time
from pathlib import Path

import warp as wp

from warpfly.bench import FPS, bench_scene
from warpfly.render import RenderSettings, RenderTimes, SceneRenderer
from warpfly.runtime import quiet_warp
from warpfly.video import FrameSink
from warpfly.world import World

VARIANTS = {  # RenderSettings fields
    "shadows + blur (default)": {},
    "shadows, no blur": {"shutter_s": 0.0},
    "blur, no shadows": {"shadows": False},
    "neither": {"shadows": False, "shutter_s": 0.0},
}


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--json", default=None, help="also write the results here")
    a = ap.parse_args()
    quiet_warp()
    w, h = (int(v) for v in a.size.split("x"))
    loaded = bench_scene(a.n)
    world = World(loaded, device=a.device, fps=FPS)
    fields = {f.name for f in dataclasses.fields(RenderSettings)}
    variants = VARIANTS if "shutter_s" in fields else {"before (this checkout's default)": {}}
    rows = []
    for name, over in variants.items():
        r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=w, height=h, **over))
        with tempfile.TemporaryDirectory() as tmp:
            sink = FrameSink(Path(tmp) / "look.mp4", w, h, FPS)
            warm = RenderTimes()
            for _ in range(10):
                warm.frame(world, r, sink)
            times = RenderTimes()
            wp.synchronize_device(a.device)
            t0 = time.perf_counter()
            for _ in range(a.frames):
                times.frame(world, r, sink)
            t = (time.perf_counter() - t0) / a.frames
            sink.commit()
        row = {"variant": name, "fps_end_to_end": 1.0 / t, "ms": times.per_frame_ms(), "drawn": r.drawn(),
               "far": r.far, "gl": r.paths()["gl_renderer"], "pose_upload": r.paths()["pose_upload"],
               "copies": getattr(r, "copies", 1), "shadows": r.settings.shadows}
        rows.append(row)
        split = " / ".join(f"{row['ms'][k]:.1f}" for k in ("simulation", "poses", "draw", "splat", "readback", "encode"))
        print(f"{name:28s} {row['fps_end_to_end']:7.1f} frames/s  ms sim/poses/draw/splat/read-back/encode {split}  "
              f"drawn {row['drawn']['butterflies']}", flush=True)
        r.close()
    print(f"N={a.n}, {w}x{h}, {FPS:g} fps, device {a.device} ({rows[0]['gl']}), far level {rows[0]['far']}, "
          f"pose upload {rows[0]['pose_upload']}")
    if a.json:
        Path(a.json).write_text(json.dumps({"n": a.n, "size": [w, h], "fps": FPS, "device": a.device, "rows": rows},
                                           indent=2))


if __name__ == "__main__":
    main()
