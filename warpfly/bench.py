"""``warpfly bench``: simulation and rendering throughput, variants side by side in one run.

Simulation variants of the full per-frame pipeline (neighbour grid + behaviours + 200 flight substeps per
1/60 s frame), all on the same swarm:
  fused        one launch of the fused substep kernel per frame (state in registers)
  per-substep  one launch per substep
  graph        the whole frame captured once as a CUDA graph and replayed (CUDA only)
and, for the flight model alone (manual control, no behaviours), the fused kernel against array code of the same
model, what a user would otherwise write: on the CPU the vectorised NumPy reference (warpfly.reference, float64),
on CUDA the same substep in PyTorch on the same GPU and swarm (warpfly.peer, eager or torch.compile, float32,
checked against the float64 reference) when PyTorch is installed.
Throughput is butterfly-substeps per second. Rendering: frames per second at 720p and 1080p, and end to end
(simulate + render + encode) per frame.
"""

from __future__ import annotations

import math
import tempfile
import time
from pathlib import Path

import numpy as np
import warp as wp

from .scene import load_scene, scale_population
from .swarm import Swarm
from .world import World

FPS = 60.0
SUBSTEPS = 200  # 12000 / 60

# Floating-point work of one substep of one butterfly in kernels/flight.py (autopilot), counted from the code
# (+, -, *, / and comparisons-free arithmetic; an FMA counts as 2; special functions separately), for the
# fast-math CUDA kernel (sin, cos, asin from the hardware/libm: the variant whose fraction of peak is reported).
# The precise kernel (the CPU's) replaces the phase's 4 sines/cosines and each wing's asin, sin and cos by
# polynomials: roughly 130 FLOP more and 10 special functions fewer per substep.
FLOPS_PER_SUBSTEP = {
    "control: target vector, reach test, phi_h, psi_v": 24,
    "control: altitude mode and command (10)-(14)": 16,
    "control: turn, offset slew, speed limit": 12,
    "kinematics: half-stroke phase, flapping easing": 22,
    "kinematics: feathering, pitching": 16,
    "body frame (fwd, left, up)": 8,
    "body frame: v into it, the wings' force out of it": 31,
    "wings x2: normal, flapping velocity (body frame)": 2 * 10,
    "wings x2: v_r, |v_r|, alpha, C_l/C_d, lift and drag": 2 * 45,
    "forces, Euler (8)(9), ground/blow-up checks, phase": 24,
}
SPECIAL_PER_SUBSTEP = {  # sqrt, sin, cos, asin, atan2, pow, floor
    "control": 6,  # |p - c|, cos/sin yaw, 2 atan2, sqrt
    "kinematics": 6,  # cos/sin(pi u), floor, sin + pow (feathering), cos (pitching)
    "body frame": 4,
    "wings": 2 + 2 * 6,  # cos/sin phi; per wing sqrt, asin, sin, cos, sqrt, divide
    "euler": 1,
}
BYTES_PER_BUTTERFLY_LAUNCH = 4 * (2 * 3 + 2 * 3 + 2 * 11 + 4 + 14 + 4)  # state in+out, control, outputs


def flops_per_substep() -> int:
    return sum(FLOPS_PER_SUBSTEP.values())


def specials_per_substep() -> int:
    return sum(SPECIAL_PER_SUBSTEP.values())


def peak_fp32(device: str) -> tuple[float, str]:
    """The device's FP32 arithmetic limit [FLOP/s] (FMA = 2), from its SM count and clock; CPU: None."""
    d = wp.get_device(device)
    if not d.is_cuda:
        return float("nan"), "CPU: no arithmetic limit reported"
    sms = d.sm_count
    name = d.name
    clock = 1.98e9 if "H100" in name or "H200" in name else 1.5e9
    return sms * 128 * 2 * clock, f"{name}: {sms} SMs x 128 FP32 lanes x 2 x {clock / 1e9:.2f} GHz"


def bench_scene(n: int, seed: int = 0):
    """The meadow scaled to n butterflies at the default scene's density (scene.scale_population: the ground and
    the flowers grow with n), without obstacles, seen from an overview camera."""
    over = scale_population(load_scene().scene, n)
    over["population"]["seed"] = seed
    side = over["world"]["size_cm"][0]
    over |= {
        "behaviour": {"obstacles": []},
        "render": {"fps": FPS},
        # an overview: the whole field in view (every butterfly is drawn, most of them small and far)
        "camera": {"mode": "orbit", "look_at_cm": [0.0, 0.0, 0.0], "orbit_radius_cm": 0.6 * side,
                   "orbit_height_cm": 0.3 * side, "orbit_period_s": 40.0},
    }
    return load_scene(None, over)


def timed(fn, repeats: int, device: str) -> float:
    """Mean wall time of ``fn()`` over ``repeats`` calls [s], the device synchronised before and after."""
    wp.synchronize_device(device)
    t0 = time.perf_counter()
    for _ in range(repeats):
        fn()
    wp.synchronize_device(device)
    return (time.perf_counter() - t0) / repeats


def repeats_for(fn, frames: int, device: str, min_seconds: float = 0.5, most: int = 100) -> int:
    """How many calls of ``fn`` to time: at least ``frames``, and enough for ``min_seconds`` of work (one call
    timed here), so that small, fast cases are not a handful of milliseconds at the mercy of a noisy machine."""
    t = timed(fn, 1, device)
    return max(frames, min(most, math.ceil(min_seconds / max(t, 1e-9))))


def simulation(n: int, device: str, *, frames: int = 3, numpy_substeps: int = 20, peer: str = "eager") -> dict:
    """Butterfly-substeps per second of each variant at population n (same run, same swarm)."""
    out: dict = {"n": n}
    world = World(bench_scene(n), device=device, fps=FPS, fast_math=False)  # precise: the fast-math variant is below
    world.step_frame()  # compile, warm up
    t = timed(world.step_frame, repeats_for(world.step_frame, frames, device), device)
    out["fused"] = n * SUBSTEPS / t

    sw = world.swarm

    def per_substep():
        world.behaviour.update()
        for _ in range(SUBSTEPS):
            sw.advance(1, check=False)
        sw.check()

    per_substep()
    t = timed(per_substep, max(1, frames // 3), device)
    out["per_substep"] = n * SUBSTEPS / t
    if wp.get_device(device).is_cuda:
        world.capture()
        world.step_frame()
        t = timed(world.step_frame, frames * 3, device)
        out["graph"] = n * SUBSTEPS / t
        fast = World(bench_scene(n), device=device, fps=FPS, fast_math=True)
        fast.capture()
        fast.step_frame()
        t = timed(fast.step_frame, frames * 3, device)
        out["graph_fast_math"] = n * SUBSTEPS / t
        del fast
    out["ms_per_frame_fused"] = 1000.0 * n * SUBSTEPS / out["fused"]

    # the flight model alone, manual control: fused kernel vs vectorised NumPy (float64)
    from . import reference as ref

    rng = np.random.default_rng(0)
    sid = rng.integers(0, 4, n)
    species = world.loaded.species
    start = (species, sid % len(species), rng.uniform(-100, 100, (n, 3)))
    start_kw = {"yaw_deg": rng.uniform(-180, 180, n), "phase": rng.uniform(0, 1, n), "device": device}
    manual = Swarm(*start, **start_kw, fast_math=False)  # vs NumPy: precise
    manual.advance(SUBSTEPS)
    step = lambda: manual.advance(SUBSTEPS)  # noqa: E731
    t = timed(step, repeats_for(step, frames, device), device)
    out["flight_fused"] = n * SUBSTEPS / t
    if n <= 200_000:
        P, st, ctl = ref.from_swarm(manual)
        t0 = time.perf_counter()
        ref.run(P, st, ctl, n=numpy_substeps)
        out["numpy"] = n * numpy_substeps / (time.perf_counter() - t0)
        out["fused_over_numpy"] = out["flight_fused"] / out["numpy"]
    if wp.get_device(device).is_cuda:
        # the same swarm under the fast-math kernel, warpfly's default on CUDA (the peer's float32 compares with it)
        fast = Swarm(*start, **start_kw, fast_math=True)
        fast.advance(SUBSTEPS)
        step = lambda: fast.advance(SUBSTEPS)  # noqa: E731
        out["flight_fused_fast_math"] = n * SUBSTEPS / timed(step, repeats_for(step, frames, device), device)
        del fast
    if wp.get_device(device).is_cuda and peer != "none":
        out["peer"] = torch_peer_row(manual, peer)
        if "substeps_per_s" in out["peer"]:
            out["fused_over_peer"] = out["flight_fused"] / out["peer"]["substeps_per_s"]
            out["fused_fast_math_over_peer"] = out["flight_fused_fast_math"] / out["peer"]["substeps_per_s"]
    out["realtime_butterflies_fused"] = out["fused"] / 12000.0
    # the fastest variant of the full pipeline (on CUDA: the captured frame with fast math, warpfly's default there)
    out["best_variant"] = max(("fused", "graph", "graph_fast_math"), key=lambda k: out.get(k, 0.0))
    out["ms_per_frame_best"] = 1000.0 * n * SUBSTEPS / out[out["best_variant"]]
    out["realtime_butterflies_best"] = out[out["best_variant"]] / 12000.0
    return out


def torch_peer_row(swarm, mode: str) -> dict:
    """The PyTorch peer (warpfly.peer) on ``swarm`` (manual control, the swarm's device): eager runs of 20 substeps
    (launch-bound: longer runs change nothing), torch.compile runs of a frame's 200, or why it did not run."""
    from .peer import torch_peer

    try:
        import torch  # noqa: F401
    except ImportError:
        return {"skipped": "PyTorch is not installed (pip install torch)"}
    try:
        if mode == "compile":
            return torch_peer(swarm, SUBSTEPS, compile=True, reps=3)
        return torch_peer(swarm, 20, reps=3)
    except Exception as err:  # noqa: BLE001 - torch.compile's own failures: reported, the kernel's figures stand
        return {"skipped": f"{type(err).__name__}: {str(err).splitlines()[0][:200]}"}


FAR_VARIANTS = ("instanced", "merged", "splat")  # SceneRenderer(far=...)
FAR_VARIANTS_MAX = 100_000  # above this, only the default (the merged variant alone takes gigabytes at 1e6)


def rendering(n: int, device: str, sizes=((1280, 720), (1920, 1080)), frames: int = 3, e2e_frames: int = 40) -> dict:
    """Draw-only frames per second at each size, and end to end (simulate + pose upload + draw + read-back +
    encode, steady state: see below)."""
    from .render import RenderSettings, SceneRenderer

    out: dict = {"n": n}
    loaded = bench_scene(n)
    world = World(loaded, device=device, fps=FPS)
    for w, h in sizes:
        if h == sizes[-1][1] and n <= FAR_VARIANTS_MAX:  # the largest size: each way of drawing the far level
            out[f"draw_fps_{h}p_far"] = {}
            for far in FAR_VARIANTS:
                r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=w, height=h, far=far))
                r.draw(color_only=True)
                out[f"draw_fps_{h}p_far"][far] = 1.0 / timed(lambda: r.draw(color_only=True), frames, device)
                r.close()
        r = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, width=w, height=h))
        r.draw(color_only=True)
        t = timed(lambda: r.draw(color_only=True), frames, device)
        out[f"draw_fps_{h}p"] = 1.0 / t
        out["far_level"] = r.far
        t, times, out[f"drain_ms_{h}p"] = end_to_end(world, r, w, h, e2e_frames)
        out[f"end_to_end_fps_{h}p"] = 1.0 / t
        out[f"ms_{h}p"] = times.per_frame_ms()
        out["gl_renderer"] = r.paths()["gl_renderer"]
        out[f"drawn_{h}p"] = r.drawn()
        r.close()
    return out


def end_to_end(world: World, r, width: int, height: int, frames: int, encoder: str = "libx264", overlap: bool = True):
    """Seconds per video frame end to end (simulate, pose upload, draw, read-back, hand to the encoder) in the
    steady state, the per-stage :class:`~warpfly.render.RenderTimes`, and the final drain [ms].

    Steady state: the encoder (its own thread, and x264's frame threads and lookahead) needs ~10 frames to start
    up and flushes the last ones at the end, fixed costs per video that would dominate a short run (8 frames at
    1080p: 54 ms per frame through the drain vs 16 ms per frame over 60 on the 2-core CPU). So: 10 frames
    untimed, then ``frames`` timed; the final drain is reported apart. ``overlap``: as the render job draws, each
    frame while the next is simulated (:meth:`RenderTimes.overlapped`); False: the stages one after another."""
    from .render import RenderTimes
    from .video import FrameSink

    with tempfile.TemporaryDirectory() as tmp:
        sink = FrameSink(Path(tmp) / "bench.mp4", width, height, FPS, encoder=encoder)
        one = RenderTimes.overlapped if overlap else RenderTimes.frame
        warm = RenderTimes()
        for _ in range(10 if frames >= 20 else 1):
            one(warm, world, r, sink)
        times = RenderTimes()
        wp.synchronize_device(world.device)
        t0 = time.perf_counter()
        for _ in range(frames):
            one(times, world, r, sink)
        t = (time.perf_counter() - t0) / frames
        t4 = time.perf_counter()
        sink.commit()
        return t, times, 1000.0 * (time.perf_counter() - t4)


def behaviour_cost(n: int, device: str, frames: int = 5) -> dict:
    """Per-frame cost of the neighbour grid build and of the behaviour kernel [ms] (issue: O(N) per frame)."""
    world = World(bench_scene(n), device=device, fps=FPS)
    b, sw = world.behaviour, world.swarm
    world.step_frame()
    grid = timed(lambda: b.grid.build(sw.state.pos), frames, device)
    both = timed(b.update, frames, device)
    return {"n": n, "grid_ms": 1000 * grid, "behaviour_ms": 1000 * (both - grid), "total_ms": 1000 * both,
            "ns_per_butterfly": 1e9 * both / n}


def run(device: str, sizes_sim, sizes_render, frames: int = 3, sizes_behaviour=(), e2e_frames: int = 40,
        peer: str = "eager") -> dict:
    peak, how = peak_fp32(device)
    res = {"device": str(wp.get_device(device)), "device_name": wp.get_device(device).name, "fps": FPS,
           "substeps_per_frame": SUBSTEPS, "flops_per_substep": flops_per_substep(),
           "special_functions_per_substep": specials_per_substep(), "bytes_per_butterfly_per_launch": BYTES_PER_BUTTERFLY_LAUNCH,
           "peak_fp32_flops": peak, "peak_fp32_basis": how, "simulation": [], "rendering": []}
    for n in sizes_sim:
        r = simulation(n, device, frames=frames, peer=peer)
        best = r[r["best_variant"]]
        r["fraction_of_fp32_peak"] = best * flops_per_substep() / peak if math.isfinite(peak) else None
        res["simulation"].append(r)
    for n in sizes_render:
        res["rendering"].append(rendering(n, device, frames=frames, e2e_frames=e2e_frames))
    res["behaviour"] = [behaviour_cost(n, device) for n in sizes_behaviour]
    return res


def format_results(res: dict) -> str:
    lines = [f"device: {res['device']} ({res['device_name']}); frame = {res['substeps_per_frame']} substeps (1/{res['fps']:g} s); "
             f"~{res['flops_per_substep']} FLOP + {res['special_functions_per_substep']} special functions per substep"]
    head = (f"{'N':>9} | {'fused':>9} {'per-substep':>11} {'graph':>9} {'graph fast':>10} | {'flight fused':>12} {'numpy':>9} {'fused/numpy':>11} "
            f"| {'ms/frame':>8} {'realtime N':>10} {'%peak':>6}")
    lines += ["simulation, butterfly-substeps/s (ms/frame, realtime N: the fastest variant):", head, "-" * len(head)]
    f = lambda x: "-" if x is None else f"{x:9.3g}"  # noqa: E731
    ratio = lambda r: f"{r['fused_over_numpy']:.1f}x" if "fused_over_numpy" in r else "-"  # noqa: E731
    for r in res["simulation"]:
        pk = r.get("fraction_of_fp32_peak")
        lines.append(f"{r['n']:>9} | {f(r['fused'])} {f(r['per_substep']):>11} {f(r.get('graph')):>9} {f(r.get('graph_fast_math')):>10} | "
                     f"{f(r['flight_fused']):>12} {f(r.get('numpy')):>9} {ratio(r):>11} | "
                     f"{r.get('ms_per_frame_best', r['ms_per_frame_fused']):8.2f} "
                     f"{r.get('realtime_butterflies_best', r['realtime_butterflies_fused']):10.0f} {('-' if pk is None else f'{100 * pk:5.1f}'):>6}")
    peers = [r for r in res["simulation"] if "peer" in r]
    if peers:
        lines.append("flight alone against the same model as PyTorch array code (warpfly.peer) on this device:")
        for r in peers:
            pr = r["peer"]
            if "skipped" in pr:
                lines.append(f"{r['n']:>9} | peer not run: {pr['skipped']}")
                continue
            e = pr["err"]
            lines.append(f"{r['n']:>9} | warpfly fast math {r['flight_fused_fast_math']:9.3g}, precise {r['flight_fused']:9.3g} | "
                         f"{pr['name']} {pr['substeps_per_s']:9.3g} | warpfly/peer {r['fused_fast_math_over_peer']:.1f}x "
                         f"(precise {r['fused_over_peer']:.1f}x) | peer vs float64 reference after "
                         f"{pr['check_substeps']} substeps: {e['pos_cm']:.2g} cm, {e['vel_cm_s']:.2g} cm/s")
    if res.get("behaviour"):
        head = f"{'N':>9} | {'grid ms':>8} {'behaviour ms':>12} {'total ms':>9} {'ns/butterfly':>12}"
        lines += ["behaviours + neighbours, per frame:", head, "-" * len(head)]
        for r in res["behaviour"]:
            lines.append(f"{r['n']:>9} | {r['grid_ms']:8.2f} {r['behaviour_ms']:12.2f} {r['total_ms']:9.2f} {r['ns_per_butterfly']:12.1f}")
    if res["rendering"]:
        head = (f"{'N':>9} | {'draw 720p':>9} {'e2e 720p':>9} {'draw 1080p':>10} {'e2e 1080p':>10} | "
                "1080p ms: sim / poses / draw / splat / read-back / encode wait | drawn: high / low / far / culled")
        lines += ["rendering, frames/s (" + res["rendering"][0].get("gl_renderer", "") + "):", head, "-" * len(head)]
        for r in res["rendering"]:
            m = r.get("ms_1080p", {})
            split = " / ".join(f"{m.get(k, 0):.1f}" for k in ("simulation", "poses", "draw", "splat", "readback", "encode"))
            d = r.get("drawn_1080p", {}).get("butterflies", {})
            drawn = " / ".join(str(d.get(k, "-")) for k in ("high", "low", "far", "culled"))
            lines.append(f"{r['n']:>9} | {r['draw_fps_720p']:9.1f} {r['end_to_end_fps_720p']:9.1f} {r['draw_fps_1080p']:10.1f} "
                         f"{r['end_to_end_fps_1080p']:10.1f} | {split} | {drawn}")
        lines.append("draw 1080p frames/s by far level (default: " + res["rendering"][0].get("far_level", "?") + "): " +
                     "; ".join(f"N={r['n']}: " + ", ".join(f"{k} {v:.1f}" for k, v in r.get("draw_fps_1080p_far", {}).items())
                               for r in res["rendering"]))
    return "\n".join(lines)
