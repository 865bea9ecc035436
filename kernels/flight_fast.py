"""The fused flight kernel of kernels/flight.py compiled with fast math (approximate transcendentals, flushed
denormals) and the hardware's sine and cosine: the same code in a module of its own, so both variants can run
side by side. Used on CUDA, where tests/test_flight.py checks its accuracy against the float64 reference."""

import warp as wp

from . import flight
from .types import MODULE_OPTIONS

wp.set_module_options({**MODULE_OPTIONS, "fast_math": True})

# capped at 128 registers, like the precise kernel: more warps per SM hide the latency of the substep's long
# dependent chains better than the few spills cost (BENCHMARKS.md, "Third pass")
advance = wp.Kernel(flight.advance_function(False, False), key="advance_fast_math", module=wp.get_module(__name__),
                    options={"cuda_max_registers": 128})
