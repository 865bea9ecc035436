"""What bounds the GPU's simulation: flight-kernel resources and variants, the behaviours, the full pipeline
(where a 1080p frame's time goes: benchmarks/gpu_probe_render.py).

Run on the GPU machine (benchmarks/gpu.sh probe). Prints short tables; nothing here is used by warpfly itself.

1. Flight kernel: registers and local memory (spills) of every compiled ``advance`` variant, read from the
   cubins in Warp's kernel cache through CuPy; substeps/s of the flight model alone at 1e6 for the precise and
   fast-math modules and for each lift/drag model (Wang's needs no asin/sin/cos of alpha).
2. ``occupancy``: register caps x block sizes of the flight kernel; ``smem``: spilling to shared memory; ``behave``: the behaviour kernel's math and register cap;
   ``pipeline``: the full per-frame pipeline at 1e6 and 4e6 and its parts, for whichever warpfly is imported
   (an older checkout through PYTHONPATH gives an A/B in one session: benchmarks/gpu.sh pipeline).
"""

import os
import sys
import types

import numpy as np
import warp as wp

if os.environ.get("WARPFLY_LINEINFO"):  # Python source lines in the SASS, for Nsight Compute's source page (gpu.sh ncu-src)
    wp.config.lineinfo = True

from warpfly import bench
from warpfly.bench import bench_scene
from warpfly.swarm import Swarm
from warpfly.species import get_species

try:  # warpfly's commands are quiet; an older checkout (an A/B) may predate warpfly.runtime
    from warpfly.runtime import quiet_warp

    quiet_warp()
except ImportError:
    pass

what = sys.argv[1:] or ["flight"]
dev = "cuda:0" if wp.is_cuda_available() else "cpu"


def variant(func, key, fast, options=None):
    """A kernel of ``func`` compiled in a module of its own (a module shares its options): fast math or not, and
    kernel options such as ``cuda_max_registers``."""
    name = f"warpfly_probe_{key}"
    if name not in sys.modules:
        sys.modules[name] = types.ModuleType(name)
        wp.get_module(name).options.update({"enable_backward": False, "fast_math": fast})
    return wp.Kernel(func, key=key, module=wp.get_module(name), options=options or {})


def timed(fn, reps=5):
    fn()  # warm-up (compiles)
    return bench.timed(fn, reps, dev)


def resources(kernels):
    """Registers, local memory (spills and stack) and the occupancy limit of compiled kernels, asked of the CUDA
    driver for the function handles Warp loaded (cuFuncGetAttribute)."""
    import ctypes

    cuda = ctypes.CDLL("libcuda.so.1")
    device = wp.get_device(dev)
    attrs = {"regs": 4, "local B": 3, "const B": 2, "max threads/block": 0}
    print(f"{'kernel':28s} " + " ".join(f"{k:>17s}" for k in attrs))
    for k in kernels:
        try:
            hooks = k.module.get_kernel_hooks(k, device)
        except RuntimeError as err:  # a module not loaded under this object (e.g. a unique module's first name)
            print(f"{k.key:28s} {err}")
            continue
        f = ctypes.c_void_p(hooks.forward)
        vals = []
        for code in attrs.values():
            v = ctypes.c_int(-1)
            cuda.cuFuncGetAttribute(ctypes.byref(v), code, f)
            vals.append(v.value)
        print(f"{k.key:28s} " + " ".join(f"{x:17d}" for x in vals))


def probe_swarm(n, fast, coeff=None, dynamic_pitch=None):
    """n butterflies of the four species spread over 10 m, each looping over two random control points; with
    ``dynamic_pitch`` True or False every species' body pitch made dynamic or prescribed."""
    names = ["ageha", "monshiro", "ruri_tateha", "ichimonji_seseri"]
    species = [get_species(x) for x in names]
    if dynamic_pitch is not None:
        from warpfly.species import with_shape

        shape = ({"pitch_model": "dynamic", "pitch_frequency_hz": 15.0, "pitch_damping": 1.0, "pitch_arm_cm": 0.3,
                  "pitch_gyration_cm": 1.0} if dynamic_pitch else {"pitch_model": "prescribed"})
        species = [with_shape(s, **shape) for s in species]
    rng = np.random.default_rng(0)
    pos = rng.uniform(-500, 500, (n, 3))
    pos[:, 2] = 100.0
    pts = rng.uniform(-500, 500, (n, 2, 4))
    pts[..., 2] = np.abs(pts[..., 2]) * 0.3 + 50
    pts[..., 3] = 30.0
    return Swarm(species, np.arange(n) % 4, pos, device=dev, fast_math=fast,
                 coefficients=coeff, control_points=pts, loop=True)


def flight(n=1_000_000, sub=200):
    rows = []
    for fast in (False, True):
        for coeff in ("dickinson1999", "wang2004"):
            sw = probe_swarm(n, fast, coeff)
            t = timed(lambda: sw.advance(sub, check=False), 5)
            rows.append((("fast" if fast else "precise"), coeff, n * sub / t))
    from warpfly.kernels import flight, flight_fast

    resources([flight.advance, flight_fast.advance])
    print(f"{'math':8s} {'coefficients':14s} {'substeps/s':>10s}  (flight alone, control points, N={n})")
    for r in rows:
        print(f"{r[0]:8s} {r[1]:14s} {r[2]:10.3g}")


def occupancy(n=1_000_000, sub=200):
    """The fast-math flight kernel at 1e6 compiled with a register cap (``cuda_max_registers``; 0 = none, the
    compiler's choice) and launched with several block sizes: what register pressure and occupancy cost."""
    from warpfly.kernels import flight

    caps = [(True, r) for r in (0, 168, 128, 96, 80, 64)] + [(False, 0), (False, 128)]
    kernels = {(fast, r): variant(flight.advance_function(not fast, not fast), f"advance_{'fast' if fast else 'precise'}_r{r}", fast,
                                  {"cuda_max_registers": r} if r else None) for fast, r in caps}
    sw = probe_swarm(n, True)
    rows = []
    for (fast, r), k in kernels.items():
        for block in (64, 128, 256):
            sw.kernel, sw.block_dim = k, block
            t = timed(lambda: sw.advance(sub, check=False), 5)
            rows.append(("fast" if fast else "precise", r, block, n * sub / t))
    resources(list(kernels.values()))
    print(f"{'math':8s} {'reg cap':>8s} {'block':>6s} {'substeps/s':>11s}  (flight alone, N={n})")
    for m, r, block, v in rows:
        print(f"{m:8s} {r:8d} {block:6d} {v:11.3g}")


def pipeline(sizes=None, sub=200):
    """The full per-frame pipeline (graph, fast math) of the bench scene and its parts, for the warpfly that is
    imported (run it with PYTHONPATH at an older checkout for an A/B in one session)."""
    import warpfly
    from warpfly.world import World

    sizes = sizes or [int(x) for x in os.environ.get("PIPE_SIZES", "1000000,4000000").split(",")]
    print(f"warpfly from {warpfly.__file__}")
    print(f"{'N':>9s} {'frame ms':>9s} {'substeps/s':>11s} {'flight ms':>10s} {'flight/s':>10s} {'behave+grid ms':>15s} {'grid ms':>8s}")
    for n in sizes:
        world = World(bench_scene(n), device=dev, fps=bench.FPS, fast_math=True)
        for _ in range(5):  # past the first frames (everybody choosing a flower)
            world.step_frame()
        world.capture()
        t_frame = timed(world.step_frame, 10)
        sw, b = world.swarm, world.behaviour
        t_flight = timed(lambda: sw.advance(sub, check=False), 5)
        t_beh = timed(b.update, 5)
        build = (lambda: b.grid.build(sw.state.pos)) if not hasattr(b, "grid_cell") else (lambda: b.grid.build(sw.state.pos, b.grid_cell))
        t_grid = timed(build, 5)
        print(f"{n:9d} {1e3 * t_frame:9.2f} {n * world.substeps_per_frame / t_frame:11.3g} {1e3 * t_flight:10.2f} {n * sub / t_flight:10.3g} "
              f"{1e3 * t_beh:15.2f} {1e3 * t_grid:8.2f}  {getattr(sw.kernel, 'key', '')}")
        if getattr(sw.stepper, "specialise", False):  # the same world with the generic kernel: an A/B in one run
            sw.stepper.specialise = False
            world.capture()
            t_frame = timed(world.step_frame, 10)
            t_flight = timed(lambda: sw.advance(sub, check=False), 5)
            print(f"{n:9d} {1e3 * t_frame:9.2f} {n * world.substeps_per_frame / t_frame:11.3g} {1e3 * t_flight:10.2f} "
                  f"{n * sub / t_flight:10.3g} {'':15s} {'':8s}  {sw.kernel.key} (generic)")
        del world, sw, b


def smem(n=1_000_000, sub=200):
    """The fast-math flight kernel capped at 128 registers with and without spilling to shared memory
    (``enable_cuda_smem_spilling``) instead of local memory."""
    from warpfly.kernels import flight

    sw = probe_swarm(n, True)
    print(f"{'variant':28s} {'substeps/s':>11s}  (flight alone, fast math, N={n}, block {sw.block_dim})")
    for spill in (False, True, False, True):
        opts = {"cuda_max_registers": 128} | ({"enable_cuda_smem_spilling": True} if spill else {})
        sw.kernel = variant(flight.advance_function(False, False), f"advance_smem{int(spill)}", True, opts)
        t = timed(lambda: sw.advance(sub, check=False), 5)
        print(f"{'cap 128' + (' + smem spilling' if spill else ''):28s} {n * sub / t:11.3g}")


def behave(n=1_000_000):
    """The behaviour kernel at 1e6 (bench scene, after 5 frames) compiled with and without fast math and with
    register caps: behaviours + grid per frame [ms]."""
    import warpfly.behaviour as wb
    from warpfly.kernels import behaviour as kb
    from warpfly.world import World

    world = World(bench_scene(n), device=dev, fps=bench.FPS, fast_math=True)
    for _ in range(5):
        world.step_frame()
    b = world.behaviour
    print(f"{'variant':24s} {'ms':>6s}  (behaviours + grid per frame, N={n})")
    for fast, cap in ((False, 0), (True, 0), (True, 96), (True, 64), (False, 64), (False, 0)):
        wb.behave = variant(kb.behave.func, f"behave_{int(fast)}_{cap}", fast, {"cuda_max_registers": cap} if cap else None)
        t = timed(b.update, 10)
        print(f"{('fast' if fast else 'precise') + (f' cap {cap}' if cap else ''):24s} {1e3 * t:6.3f}")
    wb.behave = kb.behave


def specials(n=1_000_000, sub=200):
    """The flight kernel alone with the phase functions' sines and cosines and Dickinson's coefficients from
    polynomials (kernels/special.py, kernels/aero.py) or from libm / the hardware's functions, fast math and
    precise, on one swarm each (flight.advance_function's two switches)."""
    from warpfly.kernels import flight

    label = lambda poly: "poly" if poly else "libm"  # noqa: E731
    print(f"{'math':8s} {'phase':7s} {'force':7s} {'substeps/s':>11s}  (flight alone, N={n}, cap 128)")
    for fast in (True, False):
        sw = probe_swarm(n, fast)
        for pp, fp in ((False, False), (True, False), (False, True), (True, True)):
            key = f"advance_sp{int(fast)}{int(pp)}{int(fp)}"
            sw.kernel = variant(flight.advance_function(pp, fp), key, fast, {"cuda_max_registers": 128})
            t = timed(lambda: sw.advance(sub, check=False), 5)
            print(f"{'fast' if fast else 'precise':8s} {label(pp):7s} {label(fp):7s} {n * sub / t:11.3g}")
        del sw


def variant_kernels():
    """The flight-kernel variants of the ``variants`` step: label -> (kernel, pitch model of the swarm's species).
    Also compiled ahead of time by benchmarks/precompile_sm90.py."""
    from warpfly.kernels import flight, flight_fast
    from warpfly.kernels.types import Coefficients as C, ControlKind as K, PitchModel as P

    d, w, pts = int(C.DICKINSON1999), int(C.WANG2004), int(K.POINTS)
    pre, dyn = int(P.PRESCRIBED), int(P.DYNAMIC)
    spec = flight.specialised
    return {
        "fast generic (dickinson)": (flight_fast.advance, pre, "dickinson1999"),
        "fast dickinson points prescribed": (spec(True, d, pts, pre), pre, "dickinson1999"),
        "fast dickinson points prescribed r96": (spec(True, d, pts, pre, 96), pre, "dickinson1999"),
        "fast dickinson points prescribed r168": (spec(True, d, pts, pre, 168), pre, "dickinson1999"),
        "fast dickinson points prescribed lean": (spec(True, d, pts, pre, 128, False), pre, "dickinson1999"),
        "fast generic (wang)": (flight_fast.advance, pre, "wang2004"),
        "fast wang points prescribed": (spec(True, w, pts, pre), pre, "wang2004"),
        "fast generic (wang, dynamic pitch)": (flight_fast.advance, dyn, "wang2004"),
        "fast wang points dynamic": (spec(True, w, pts, dyn), dyn, "wang2004"),
        "precise generic (dickinson)": (flight.advance, pre, "dickinson1999"),
        "precise dickinson points prescribed": (spec(False, d, pts, pre), pre, "dickinson1999"),
    }


def variants(n=None, sub=200):
    """The flight kernel alone, generic against compiled for the swarm (warpfly.kernels.flight.specialised: one
    lift/drag model, control points for all, one pitch model), under register caps and the lean launch (no grid-
    stride loop), at N = 1e6 and 4e6 (VARIANT_SIZES); each row in the same session."""
    sizes = [int(x) for x in os.environ.get("VARIANT_SIZES", "1000000,4000000").split(",")] if n is None else [n]
    table = variant_kernels()
    rows = []
    for size in sizes:
        swarms = {}
        for label, (kernel, pitch, coeff) in table.items():
            key = (pitch, coeff, "precise" not in label)
            if key not in swarms:
                swarms.clear()
                swarms[key] = probe_swarm(size, key[2], coeff, dynamic_pitch=bool(pitch))
            sw = swarms[key]
            sw.kernel = kernel
            t = timed(lambda: sw.advance(sub, check=False), 7)
            rows.append((size, label, size * sub / t))
        swarms.clear()
    if dev != "cpu":
        resources([k for k, _, _ in table.values()])
    print(f"{'N':>8s} {'variant':40s} {'substeps/s':>11s}  (flight alone, control points, {sub} substeps a launch)")
    for size, label, v in rows:
        print(f"{size:8d} {label:40s} {v:11.3g}")


def profile(n=1_000_000, sub=200):
    """One warm-up and two launches of each flight kernel (fast math, precise) at 1e6, for Nsight Compute to
    profile (benchmarks/gpu.sh ncu: the launches after the warm-up)."""
    for fast in (True, False):
        sw = probe_swarm(n, fast)
        sw.advance(sub, check=False)
        wp.synchronize_device(dev)
        sw.advance(sub, check=False)
        wp.synchronize_device(dev)
        del sw


STEPS = {"variants": variants, "behave": behave, "profile": profile, "specials": specials, "smem": smem, "pipeline": pipeline,
         "flight": flight, "occupancy": occupancy,
         "regs": lambda: flight(n=1000, sub=10)}  # regs: compile both variants, ask the driver
if __name__ == "__main__":
    for step in what:
        if step in STEPS:
            STEPS[step]()
