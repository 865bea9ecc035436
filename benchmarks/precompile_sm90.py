"""Compiles warpfly's CUDA kernels for sm_90 (H100/H200) on a machine without a GPU, into a Warp kernel cache.

    WARP_CACHE_PATH=.device/cache python benchmarks/precompile_sm90.py [MODULE ...]

Warp's NVRTC compiles without a driver; the cubins land in the cache under the names Warp looks for at run time,
so a GPU machine started with the same WARP_CACHE_PATH (the folder carried there) loads them instead of spending
its device time compiling. Default modules: every kernel module of warpfly.kernels, and the flight-kernel
variants the stepper makes on CUDA (warpfly.sim.stepper.cuda_variants, where it exists).
"""

import importlib
import sys
import time

import warp as wp

DEFAULT = ["warpfly.kernels.flight", "warpfly.kernels.flight_fast", "warpfly.kernels.behaviour",
           "warpfly.kernels.grid", "warpfly.kernels.targets", "warpfly.kernels.poses", "warpfly.kernels.splat"]


def main() -> None:
    wp.config.log_level = wp.LOG_WARNING
    wp.init()
    names = sys.argv[1:] or DEFAULT
    modules = []
    for name in names:
        try:
            importlib.import_module(name)
            modules.append(name)
        except ImportError:
            print(f"skip {name}: not in this checkout")
    try:
        from warpfly.sim import stepper

        modules += [k.module for k in getattr(stepper, "cuda_variants", lambda: [])()]
    except ImportError:
        pass
    from warpfly.sim.stepper import BLOCK_DIM

    for m in modules:
        mod = m if isinstance(m, wp.Module) else wp.get_module(m)
        # a module's hash includes its block size: the flight kernels launch in blocks of BLOCK_DIM, the rest 256
        block_dim = BLOCK_DIM if "flight" in mod.name or "advance" in mod.name else mod.options["block_dim"]
        saved, mod.options["block_dim"] = mod.options["block_dim"], block_dim
        t0 = time.perf_counter()
        wp.compile_aot_module(mod, arch=90)
        mod.options["block_dim"] = saved
        print(f"{mod.name:60s} block {block_dim:4d} {time.perf_counter() - t0:6.1f} s")
    print("cache:", wp.config.kernel_cache_dir)


if __name__ == "__main__":
    main()
