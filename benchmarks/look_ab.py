"""What the look costs (issue 17): the bench scene (warpfly.bench.bench_scene: the meadow scaled to N butterflies,
an overview orbit camera) end to end (simulate, poses, draw, splat, read-back, encode; 10 frames to start the
encoder, then the timed ones), with shadows and motion blur on and off, in one process.

    python benchmarks/look_ab.py [--device cuda] [--n 100000] [--size 1920x1080] [--frames 60] [--json A.json]
    python benchmarks/look_ab.py --table A.json [OLD.json] [--sidecars clip.json ...]   (the Markdown table)
    python benchmarks/look_ab.py --scene meadow --size 320x180 --frames 24 --variant 'shadows + blur (default)'
        (one variant of the default clip, e.g. under this checkout and an older one in turn: a change's cost)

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
    "shadows + blur of 8 poses": {"blur_poses": 8},
    "shadows, no blur": {"shutter_s": 0.0},
    "blur, no shadows": {"shadows": False},
    "neither": {"shadows": False, "shutter_s": 0.0},
    "grass as before (one tier, one colour)": {"grass_variation": False},
    "flat ground to the horizon (no terrain)": {"terrain": False},
    "straight stems without leaves' variation (no plant variation)": {"plant_variation": False},
    "no ambient occlusion": {"ambient_occlusion": False},
    "the look before issue 30's meadow (none of the four)": {"terrain": False, "grass_variation": False,
                                                           "plant_variation": False, "ambient_occlusion": False},
}


TARGET_FPS = 60.0  # issue 17: 1e5 butterflies at 1080p, shadows and blur on, end to end


def table(paths: list[str], sidecars: list[str]) -> str:
    """The runs of ``paths`` (this script's --json files) and the render sidecars as one Markdown table."""
    lines = ["| run | variant | shadows | blur poses | frames/s end to end | ms sim / poses / draw / splat / read-back "
             "/ encode | target |", "|---|---|---|---|---|---|---|"]
    for path in paths:
        d = json.loads(Path(path).read_text())
        run = f"N={d['n']} {d['size'][0]}x{d['size'][1]} {d['device']}"
        for r in d["rows"]:
            ms = " / ".join(f"{r['ms'][k]:.1f}" for k in ("simulation", "poses", "draw", "splat", "readback", "encode"))
            on = r["variant"] == "shadows + blur (default)"
            target = ("met" if r["fps_end_to_end"] >= TARGET_FPS else "MISSED") if on else ""
            lines.append(f"| {run} | {r['variant']} | {r['shadows']} | {r['copies']} | {r['fps_end_to_end']:.1f} | "
                         f"{ms} | {target} |")
    for path in sidecars:
        if not Path(path).exists():
            lines.append(f"| {path} | (no sidecar: the render failed) | | | | | |")
            continue
        s = json.loads(Path(path).read_text())
        ms = s["ms_per_frame"]
        fps = 1000.0 / max(sum(ms.values()), 1e-9)
        split = " / ".join(f"{ms[k]:.1f}" for k in ("simulation", "poses", "draw", "splat", "readback", "encode"))
        lines.append(f"| warpfly render {Path(path).stem}: N={s['butterflies']} {s['width']}x{s['height']} "
                     f"{s['device']} | {s['scene']['camera']['mode']}, shutter {s['shutter_deg']:g} deg | "
                     f"{s['shadows']} | {s['blur_poses']} | {fps:.1f} | {split} | |")
    gl = {json.loads(Path(p).read_text())["rows"][0]["gl"] for p in paths}
    return "\n".join(lines) + f"\n\nGL: {', '.join(sorted(gl))}; target {TARGET_FPS:g} frames/s with shadows and blur on."


def run(world, loaded, w: int, h: int, fps: float, device: str, frames: int, over: dict) -> dict:
    """One variant: 10 frames to start the encoder, then ``frames`` timed frames end to end."""
    r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=w, height=h, **over))
    try:
        with tempfile.TemporaryDirectory() as tmp:
            sink = FrameSink(Path(tmp) / "look.mp4", w, h, fps)
            warm = RenderTimes()
            for _ in range(10):
                warm.frame(world, r, sink)
            times = RenderTimes()
            wp.synchronize_device(device)
            t0 = time.perf_counter()
            for _ in range(frames):
                times.frame(world, r, sink)
            t = (time.perf_counter() - t0) / frames
            sink.commit()
        return {"fps_end_to_end": 1.0 / t, "ms": times.per_frame_ms(), "drawn": r.drawn(), "far": r.far,
                "gl": r.paths()["gl_renderer"], "pose_upload": r.paths()["pose_upload"],
                "copies": getattr(r, "copies", 1), "shadows": r.settings.shadows}
    finally:
        r.close()


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--table", nargs="+", default=None, help="print the table of these --json files and exit")
    ap.add_argument("--sidecars", nargs="*", default=[], help="with --table: render sidecars to add")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--n", type=int, default=100_000)
    ap.add_argument("--size", default="1920x1080")
    ap.add_argument("--frames", type=int, default=60)
    ap.add_argument("--json", default=None, help="also write the results here")
    ap.add_argument("--scene", default=None, help="instead of the bench scene: this scene (e.g. meadow, the default "
                    "clip: its camera and fps), a fresh world per variant and round (the same frames for each)")
    ap.add_argument("--rounds", type=int, default=1, help="the variants this many times, interleaved (median)")
    ap.add_argument("--variant", action="append", default=None, help="only these variants (repeatable; e.g. "
                    "'shadows + blur (default)')")
    a = ap.parse_args()
    if a.table:
        print(table(a.table, a.sidecars))
        return
    quiet_warp()
    w, h = (int(v) for v in a.size.split("x"))
    if a.scene:
        from warpfly.scene import load_scene

        loaded = load_scene(a.scene, {"render": {"width": w, "height": h}})
        fps = loaded.scene.render.fps
    else:
        loaded = bench_scene(a.n)
        fps = FPS
    world = World(loaded, device=a.device, fps=fps)
    fields = {f.name for f in dataclasses.fields(RenderSettings)}
    variants = VARIANTS if "shutter_s" in fields else {"before (this checkout's default)": {}}
    if a.variant:
        variants = {k: v for k, v in variants.items() if k in a.variant}
    runs = {name: [] for name in variants}
    for _ in range(a.rounds):
        for name, over in variants.items():
            if a.scene:
                world = World(loaded, device=a.device, fps=fps)
            runs[name].append(run(world, loaded, w, h, fps, a.device, a.frames, over) | {"variant": name})
    rows = []
    for name, rs in runs.items():
        row = sorted(rs, key=lambda r: r["fps_end_to_end"])[len(rs) // 2]  # the median round
        row["fps_rounds"] = [r["fps_end_to_end"] for r in rs]
        rows.append(row)
        split = " / ".join(f"{row['ms'][k]:.1f}" for k in ("simulation", "poses", "draw", "splat", "readback", "encode"))
        print(f"{name:28s} {row['fps_end_to_end']:7.1f} frames/s  ms sim/poses/draw/splat/read-back/encode {split}  "
              f"drawn {row['drawn']['butterflies']}", flush=True)
    a.n = world.n
    print(f"N={a.n}, {w}x{h}, {fps:g} fps, {a.scene or 'bench scene'}, {a.rounds} round(s), device {a.device} ({rows[0]['gl']}), far level {rows[0]['far']}, "
          f"pose upload {rows[0]['pose_upload']}")
    if a.json:
        Path(a.json).write_text(json.dumps({"n": a.n, "size": [w, h], "fps": fps, "device": a.device, "rows": rows,
                                            "scene": a.scene or "bench", "rounds": a.rounds},
                                           indent=2))


if __name__ == "__main__":
    main()
