"""Scale on one GPU: memory per butterfly (device and host), the full pipeline's substeps/s and end-to-end video
frames per second, for the bench scene grown to N (flowers and ground with it).

    python benchmarks/scale.py --sizes 1000000,10000000 --width 1920 --height 1080 --frames 30 [--encoder X]

Memory: the device's used memory (cudaMemGetInfo through Warp) and this process's resident host memory (VmRSS)
before and after building the world, after the renderer, and per butterfly. Prints a short table last and writes
the whole result as JSON (--json PATH). Run on the GPU machine (benchmarks/gpu.sh scale).
"""

import argparse
import gc
import json
import time

import warp as wp

from warpfly import bench
from warpfly.runtime import quiet_warp


def rss() -> int:
    """This process's resident memory [B]."""
    with open("/proc/self/status") as fh:
        for line in fh:
            if line.startswith("VmRSS:"):
                return int(line.split()[1]) * 1024
    return 0


def device_used(dev: str) -> int:
    d = wp.get_device(dev)
    return int(d.total_memory - d.free_memory) if d.is_cuda else 0


def one(n: int, dev: str, w: int, h: int, frames: int, encoder: str | None) -> dict:
    from warpfly.render import RenderSettings, SceneRenderer
    from warpfly.world import World

    gc.collect()
    m0, d0 = rss(), device_used(dev)
    t0 = time.perf_counter()
    loaded = bench.bench_scene(n)
    world = World(loaded, device=dev, fps=bench.FPS, fast_math=True)
    gc.collect()
    m1, d1 = rss(), device_used(dev)
    out = {"n": n, "build_s": time.perf_counter() - t0, "flowers": int(len(world.flowers["xy"]))}
    world.capture()
    world.step_frame()
    t = bench.timed(world.step_frame, 10, dev)
    out["pipeline_substeps_per_s"] = n * world.substeps_per_frame / t
    out["frame_sim_ms"] = 1e3 * t
    r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=w, height=h))
    r.draw(color_only=True)
    gc.collect()
    m2, d2 = rss(), device_used(dev)
    out |= {"host_world_B_per_butterfly": (m1 - m0) / n, "device_world_B_per_butterfly": (d1 - d0) / n,
            "host_render_B_per_butterfly": (m2 - m1) / n, "device_render_B_per_butterfly": (d2 - d1) / n,
            "host_rss_GB": m2 / 1e9, "device_used_GB": d2 / 1e9}
    out["draw_fps"] = 1.0 / bench.timed(lambda: r.draw(color_only=True), 5, dev)
    t, times, _ = bench.end_to_end(world, r, w, h, frames, encoder or "libx264", overlap=False)
    out["end_to_end_fps_in_sequence"] = 1.0 / t
    out["ms_per_frame_in_sequence"] = times.per_frame_ms()
    t, times, out["drain_ms"] = bench.end_to_end(world, r, w, h, frames, encoder or "libx264")
    out["end_to_end_fps"] = 1.0 / t  # as `warpfly render` draws: the next frame simulated behind this one
    out["ms_per_frame"] = times.per_frame_ms()
    out["drawn"] = r.drawn()
    out["gl_renderer"] = r.paths()["gl_renderer"]
    r.close()
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sizes", default="1000000,10000000")
    ap.add_argument("--width", type=int, default=1920)
    ap.add_argument("--height", type=int, default=1080)
    ap.add_argument("--frames", type=int, default=30)
    ap.add_argument("--encoder", default=None, help="the video encoder (warpfly.video.FrameSink's encoder)")
    ap.add_argument("--device", default="cuda:0" if wp.is_cuda_available() else "cpu")
    ap.add_argument("--json", default=None)
    a = ap.parse_args()
    quiet_warp()
    rows = []
    for n in [int(x) for x in a.sizes.split(",")]:
        rows.append(one(n, a.device, a.width, a.height, a.frames, a.encoder))
        if a.json:
            with open(a.json, "w") as fh:
                json.dump(rows, fh, indent=2, default=str)
        gc.collect()
    print(f"{'N':>9s} {'B/bfly dev':>10s} {'B/bfly host':>11s} {'rss GB':>7s} {'dev GB':>7s} {'substeps/s':>11s} "
          f"{'draw fps':>9s} {'e2e fps':>8s} {'in seq.':>8s}  per frame ms (sim poses draw splat readback encode; "
          "sim: the part not behind the drawing)")
    for o in rows:
        ms = " ".join(f"{v:.1f}" for v in o["ms_per_frame"].values())
        dev_b = o["device_world_B_per_butterfly"] + o["device_render_B_per_butterfly"]
        host_b = o["host_world_B_per_butterfly"] + o["host_render_B_per_butterfly"]
        print(f"{o['n']:9d} {dev_b:10.0f} {host_b:11.0f} {o['host_rss_GB']:7.2f} {o['device_used_GB']:7.2f} "
              f"{o['pipeline_substeps_per_s']:11.3g} {o['draw_fps']:9.1f} {o['end_to_end_fps']:8.1f} "
              f"{o['end_to_end_fps_in_sequence']:8.1f}  {ms}")


if __name__ == "__main__":
    main()
