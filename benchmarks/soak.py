"""Soak: the default scene (and scaled populations) simulated for a long time, checking every frame that nothing
goes non-finite, no butterfly is below the ground or inside an obstacle, no flower holds more than its capacity,
flower visits keep happening (no butterfly goes without one for long), and memory stays flat.

    python benchmarks/soak.py                      # meadow, 300 butterflies, 600 simulated seconds
    python benchmarks/soak.py --scale 10           # 3000 butterflies (ground and flowers scaled, same density)
    python benchmarks/soak.py --report             # the table of the saved results (docs/reliability.md)

Writes benchmarks/results/soak-<scale>x.json; exits 1 naming the check that failed. Memory is the process's
resident set, sampled every 10 simulated seconds: after the first minute (kernels compiled, arrays made) it must
not grow by more than 1 % + 8 MiB.
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
WINDOW_S = 60.0  # flower visits are counted per minute


def rss_bytes() -> int:
    with open("/proc/self/statm", encoding="ascii") as fh:
        return int(fh.read().split()[1]) * os.sysconf("SC_PAGE_SIZE")


def soak(scale: float, seconds: float, device: str) -> dict:
    from warpfly.kernels.types import Behaviour
    from warpfly.runtime import quiet_warp
    from warpfly.scene import load_scene, scale_population
    from warpfly.world import World

    quiet_warp()
    base = load_scene()
    n0 = sum(base.scene.population.mix.values())
    loaded = load_scene(None, scale_population(base.scene, round(scale * n0))) if scale != 1 else base
    world = World(loaded, device=device)
    sc = loaded.scene
    n, fps = world.n, world.fps
    frames = round(seconds * fps)
    spheres = np.array([[*o.center_cm, o.radius_cm] for o in sc.behaviour.obstacles if o.shape == "sphere"]).reshape(-1, 4)
    cyls = np.array([[*o.center_cm, o.radius_cm, o.height_cm] for o in sc.behaviour.obstacles
                     if o.shape == "cylinder"]).reshape(-1, 5)
    cap = world.behaviour.flowers.capacity.numpy()[: len(loaded.flowers["height"])]
    last_feed = np.zeros(n)  # simulated time of each butterfly's last landing (0: the start)
    longest_gap = np.zeros(n)
    feeds_prev = np.zeros(n, np.int64)
    visits_per_window, window_visits = [], 0
    feeds_half = feeds_prev
    rss, worst = [], {"z_min": np.inf, "obstacle_depth": 0.0, "over_capacity": 0}
    t_wall = time.perf_counter()
    for f in range(1, frames + 1):
        world.step_frame()  # raises SimulationError on NaN / runaway speed / position
        t = f / fps
        s = world.swarm.state
        p = s.pos.numpy()
        if not (np.isfinite(p).all() and np.isfinite(s.vel.numpy()).all()):
            raise AssertionError(f"non-finite state at t = {t:.2f} s")
        worst["z_min"] = min(worst["z_min"], float(p[:, 2].min()))
        for c in spheres:
            worst["obstacle_depth"] = max(worst["obstacle_depth"], float((c[3] - np.linalg.norm(p - c[:3], axis=1)).max()))
        for c in cyls:
            inside = (p[:, 2] >= c[2]) & (p[:, 2] <= c[2] + c[4])
            if inside.any():
                depth = c[3] - np.hypot(p[inside, 0] - c[0], p[inside, 1] - c[1])
                worst["obstacle_depth"] = max(worst["obstacle_depth"], float(depth.max()))
        b = world.behaviour.snapshot()
        feeding = b["behaviour"] == int(Behaviour.FEEDING)
        occ = np.bincount(b["flower"][feeding], minlength=len(cap))[: len(cap)]
        worst["over_capacity"] = max(worst["over_capacity"], int((occ - cap).max(initial=0)))
        landed = b["feeds"] > feeds_prev
        window_visits += int((b["feeds"] - feeds_prev).sum())
        longest_gap = np.maximum(longest_gap, np.where(landed, t - last_feed, 0.0))
        last_feed = np.where(landed, t, last_feed)
        feeds_prev = b["feeds"].astype(np.int64)
        if f % round(WINDOW_S * fps) == 0:
            visits_per_window.append(window_visits)
            window_visits = 0
        if f % round(10 * fps) == 0:
            rss.append(rss_bytes())
        if f == frames // 2:
            feeds_half = feeds_prev.copy()
    wall = time.perf_counter() - t_wall
    longest_gap = np.maximum(longest_gap, seconds - last_feed)  # the gap still open at the end
    after_first_minute = rss[6:] if len(rss) > 6 else rss
    growth = (max(after_first_minute) - after_first_minute[0]) if after_first_minute else 0
    gaps = np.sort(longest_gap)
    result = {
        "scene": "meadow", "scale": scale, "butterflies": n, "flowers": int(len(cap)), "simulated_s": seconds,
        "frames": frames, "device": world.device, "wall_s": round(wall, 1),
        "butterfly_substeps_per_s": n * frames * world.substeps_per_frame / wall,
        "z_min_cm": worst["z_min"], "deepest_inside_obstacle_cm": worst["obstacle_depth"],
        "most_over_capacity": worst["over_capacity"],
        "visits_per_minute": visits_per_window, "visits_total": int(feeds_prev.sum()),
        "butterflies_never_fed": int((feeds_prev == 0).sum()),
        "butterflies_without_a_visit_in_the_second_half": int((feeds_prev == feeds_half).sum()),
        "longest_time_without_a_visit_s": {"median": float(np.median(gaps)), "p99": float(gaps[int(0.99 * (n - 1))]),
                                           "max": float(gaps[-1])},
        "rss_mib": [round(x / 2**20, 1) for x in rss], "rss_growth_after_first_minute_mib": round(growth / 2**20, 2),
        "machine": f"{platform.machine()}, {os.cpu_count()} CPUs, Python {platform.python_version()}",
        "date": time.strftime("%Y-%m-%d"),
    }
    result["checks"] = checks(result, after_first_minute)
    return result


def checks(r: dict, rss_tail: list[int]) -> dict[str, bool]:
    """What must hold (the script exits 1 if one does not)."""
    limit = 0.01 * (rss_tail[0] if rss_tail else 0) + 8 * 2**20
    return {
        "finite and no blow-up": True,  # (step_frame raised otherwise)
        "never below the ground": r["z_min_cm"] >= 0.0,
        "never inside an obstacle (1e-3 cm)": r["deepest_inside_obstacle_cm"] <= 1e-3,
        "no flower over capacity": r["most_over_capacity"] == 0,
        "visits every minute": len(r["visits_per_minute"]) > 0 and min(r["visits_per_minute"]) > 0,
        "every butterfly visited a flower": r["butterflies_never_fed"] == 0,
        "none stuck: every butterfly visited in the second half": r["butterflies_without_a_visit_in_the_second_half"] == 0,
        "memory flat after the first minute": r["rss_growth_after_first_minute_mib"] * 2**20 <= limit,
    }


def report() -> str:
    rows = ["| run | butterflies | flowers | simulated | wall (this machine) | visits/min (min-max) | longest without a visit: median / p99 / max | lowest z | deepest in an obstacle | RSS growth after 1 min | checks |",
            "|---|---|---|---|---|---|---|---|---|---|---|"]
    for f in sorted(RESULTS.glob("soak-*x.json"), key=lambda p: float(p.stem[5:-1])):
        r = json.loads(f.read_text())
        g = r["longest_time_without_a_visit_s"]
        v = r["visits_per_minute"]
        ok = all(r["checks"].values())
        rows.append(f"| {f.name} | {r['butterflies']} | {r['flowers']} | {r['simulated_s']:.0f} s | {r['wall_s']:.0f} s | "
                    f"{min(v)}-{max(v)} | {g['median']:.0f} / {g['p99']:.0f} / {g['max']:.0f} s | {r['z_min_cm']:.3g} cm | "
                    f"{r['deepest_inside_obstacle_cm']:.2g} cm | {r['rss_growth_after_first_minute_mib']:.1f} MiB | "
                    f"{'all pass' if ok else 'FAILED: ' + ', '.join(k for k, x in r['checks'].items() if not x)} |")
    return "\n".join(rows)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--scale", type=float, default=1.0, help="population relative to the meadow's 300")
    ap.add_argument("--seconds", type=float, default=600.0, help="simulated seconds")
    ap.add_argument("--device", default="cpu")
    ap.add_argument("--report", action="store_true", help="print the table of the saved results")
    args = ap.parse_args()
    if args.report:
        print(report())
        return
    r = soak(args.scale, args.seconds, args.device)
    RESULTS.mkdir(parents=True, exist_ok=True)
    out = RESULTS / f"soak-{args.scale:g}x.json"
    out.write_text(json.dumps(r, indent=1) + "\n")
    print(json.dumps({k: v for k, v in r.items() if k != "rss_mib"}, indent=1))
    failed = [k for k, ok in r["checks"].items() if not ok]
    if failed:
        print(f"soak: FAILED: {', '.join(failed)} (see {out})", file=sys.stderr)
        sys.exit(1)


if __name__ == "__main__":
    main()
