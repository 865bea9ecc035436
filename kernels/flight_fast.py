"""The fused flight kernel of kernels/flight.py compiled with fast math (approximate transcendentals, flushed
denormals): the same code in a module of its own, so both variants can run side by side. Used where its
accuracy against the float64 reference is acceptable (tests/test_flight.py checks it; BENCHMARKS.md)."""

import warp as wp

from . import flight

wp.set_module_options({"enable_backward": False, "fast_math": True})

# At most 128 registers per thread: the compiler's choice (196 for sm_90) leaves one 256-thread block per SM; capped,
# 2-3x the warps hide the latency of the long dependent chains better than the spills (232 B) cost. Flight alone at
# 1e6 on an H100: 2.8e10 -> 3.6e10 substeps/s (benchmarks/gpu_probe.py occupancy; BENCHMARKS.md).
advance = wp.Kernel(flight.advance_function(False, False), key="advance_fast_math", module=wp.get_module(__name__),
                    options={"cuda_max_registers": 128})
