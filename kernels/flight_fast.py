"""The fused flight kernel of kernels/flight.py compiled with fast math (approximate transcendentals, flushed
denormals): the same code in a module of its own, so both variants can run side by side. Used where its
accuracy against the float64 reference is acceptable (tests/test_flight.py checks it; BENCHMARKS.md)."""

import warp as wp

from . import flight

wp.set_module_options({"enable_backward": False, "fast_math": True})

advance = wp.Kernel(flight.advance.func, key="advance_fast_math", module=wp.get_module(__name__))
