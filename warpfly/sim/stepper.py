"""The stepper: advances a state by any number of 12 kHz substeps in one launch of the fused flight kernel.

It owns the choice of kernel (the precise one, or on CUDA by default the fast-math one whose accuracy against
the float64 reference tests/test_flight.py checks; on CUDA compiled for the swarm's lift/drag model, control kind
and pitch model, :func:`warpfly.kernels.flight.specialised`), the CPU slicing (a Warp CPU launch runs on one thread: large
swarms are split into slices launched from a thread pool), and the blow-up check. Steps are counted in integers by
the caller; the stepper needs the count only for the controller's phase (every CONTROL_INTERVAL substeps).
"""

from __future__ import annotations

import os
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from ..errors import SimulationError
from ..kernels import flight
from ..kernels.types import (CONTROL_INTERVAL, DT, MAX_SPEED, ControlKind, PitchModel, SwarmControl, SwarmState,
                              WorldBounds)
from .model import Model

CPU_SLICE_MIN = 256  # below 2x this many butterflies one CPU launch is cheaper than several threads
BLOCK_DIM = 128  # CUDA threads per block of the flight launch (BENCHMARKS.md, "Third pass": occupancy)
MAX_SUBSTEPS_PER_LAUNCH = 1 << 30  # the flight kernel's in_loop_zero(k) is 0 only below it


class Stepper:
    """Launches the flight kernel for a :class:`Model`.

    Args:
        model: the swarm's model.
        fast_math: the fast-math kernel (kernels/flight_fast.py). None (default): on CUDA devices, never on the
            CPU, where it gains nothing.
        specialise: compile the kernel for the swarm's configuration (:func:`flight.specialised`: the code of
            the lift/drag models, control kinds and pitch models it does not use left out, fewer registers).
            None (default): on CUDA; on the CPU the generic kernel, one compile for every swarm, does as well.

    Attributes:
        kernel: the kernel a launch uses (set it to launch another, e.g. a benchmark's variant; None: the
            stepper's choice for the control's kind, :meth:`kernel_for`).
    """

    def __init__(self, model: Model, fast_math: bool | None = None, specialise: bool | None = None):
        self.model = model
        on_cpu = wp.get_device(model.device).is_cpu
        self.fast_math = bool(not on_cpu if fast_math is None else fast_math)
        self.specialise = bool(not on_cpu if specialise is None else specialise)
        self.kernel = None
        self.block_dim = BLOCK_DIM
        self.blowup_count = wp.zeros(1, dtype=int, device=model.device)
        self._on_cpu = on_cpu
        # its host copy for the per-frame check (pinned, allocated once; the same memory on the CPU)
        self._blowup_host = self.blowup_count if on_cpu else wp.zeros(1, dtype=int, device="cpu", pinned=True)
        # CPU: slices launched at once (settable; WARPFLY_CPU_THREADS caps it, e.g. in a Ray task of one CPU)
        self.cpu_threads = min(int(os.environ.get("WARPFLY_CPU_THREADS") or 0) or os.cpu_count() or 1, 8)
        self._pool: ThreadPoolExecutor | None = None
        self._pool_size = 0
        self._warm = None  # the kernel that has been launched once (its module loaded)
        self.launches: list[tuple[int, int]] = []  # (first substep, substeps) of each launch since the last check

    def kernel_for(self, control_kind: ControlKind = ControlKind.MIXED) -> wp.Kernel:
        """The flight kernel a launch for a control of ``control_kind`` uses."""
        if self.kernel is not None:
            return self.kernel
        if self.specialise:
            m = self.model
            ctl = None if control_kind == ControlKind.MIXED else int(control_kind)
            pitch = m.pitch_kind
            return flight.specialised(self.fast_math, int(m.coefficients.kind), ctl, None if pitch is None else int(pitch))
        if self.fast_math:
            from ..kernels import flight_fast

            return flight_fast.advance
        return flight.advance

    def _launch(self, kernel: wp.Kernel, state: SwarmState, control: SwarmControl, bounds: WorldBounds,
                n_substeps: int, step0: int, first: int, count: int) -> None:
        m = self.model
        wp.launch(
            kernel,
            dim=count,
            inputs=[m.species_params, m.species_id, m.lift_drag, float(m.dt),
                    int(n_substeps), int(first), int(step0 % CONTROL_INTERVAL), control, bounds, state,
                    self.blowup_count],
            device=m.device,
            block_dim=self.block_dim,
        )

    def step(self, state: SwarmState, control: SwarmControl, bounds: WorldBounds, n_substeps: int, step0: int,
             control_kind: ControlKind = ControlKind.MIXED) -> None:
        """Advances every butterfly by ``n_substeps`` substeps of dt in one launch (state stays in registers);
        ``step0`` is the global index of the first of them; ``control_kind`` what ``control`` holds
        (:attr:`warpfly.sim.Control.kind`).

        On the CPU, large swarms are split into ``cpu_threads`` slices launched at once (Warp's CPU launch releases
        the GIL); each butterfly is computed exactly as in a single launch, so results are identical."""
        if not 0 <= n_substeps < MAX_SUBSTEPS_PER_LAUNCH:
            raise ValueError(f"n_substeps: {n_substeps} is not in [0, {MAX_SUBSTEPS_PER_LAUNCH}) (one launch)")
        n = self.model.n
        kernel = self.kernel_for(control_kind)
        self.launches.append((int(step0), int(n_substeps)))
        threads = self.cpu_threads if self._on_cpu and n >= 2 * CPU_SLICE_MIN else 1
        if threads <= 1:
            self._launch(kernel, state, control, bounds, n_substeps, step0, 0, n)
            return
        if self._pool_size != threads:
            if self._pool is not None:
                self._pool.shutdown()
            self._pool, self._pool_size = ThreadPoolExecutor(threads), threads
        cuts = np.linspace(0, n, threads + 1).astype(int)
        slices = [(int(a), int(b - a)) for a, b in zip(cuts[:-1], cuts[1:])]
        if self._warm is not kernel:  # a kernel's first launch loads its module: on this thread, once
            self._launch(kernel, state, control, bounds, n_substeps, step0, *slices.pop(0))
            self._warm = kernel
        futures = [self._pool.submit(self._launch, kernel, state, control, bounds, n_substeps, step0, a, c)
                   for a, c in slices]
        for f in futures:
            f.result()

    def check(self, state: SwarmState, bounds: WorldBounds) -> None:
        """Raises :class:`SimulationError` if any butterfly blew up (NaN, a speed above MAX_SPEED or a position
        beyond ``bounds.limit``), naming the first, its species and the time of the substep it blew up in."""
        launches, self.launches = self.launches, []
        if self._blowup_host is not self.blowup_count:
            wp.copy(self._blowup_host, self.blowup_count)
            wp.synchronize_device(self.model.device)
        if int(self._blowup_host.numpy()[0]) == 0:
            return
        m = self.model
        bad = np.flatnonzero(state.status.numpy())
        if bad.size == 0:  # reported before
            return
        k = state.blowup_substep.numpy()[bad]
        first = bad[np.argmin(k)]  # (in one launch: the earliest; lowest index on a tie)
        p, v = state.pos.numpy()[first], state.vel.numpy()[first]
        if len(launches) == 1:
            when = f"t = {(launches[0][0] + int(k.min())) * DT:.5f} s"
        elif launches:
            when = f"between t = {launches[0][0] * DT:.5f} s and {(launches[-1][0] + launches[-1][1]) * DT:.5f} s"
        else:
            when = "before the last check"
        if not (np.all(np.isfinite(p)) and np.all(np.isfinite(v))):
            why = f"its state stopped being finite (position {p.tolist()} cm, velocity {v.tolist()} cm/s)"
        elif np.linalg.norm(v) >= MAX_SPEED:
            why = f"its speed {np.linalg.norm(v):.4g} cm/s exceeded {MAX_SPEED:g} cm/s (position {p.tolist()} cm)"
        else:
            why = f"its position {p.tolist()} cm left the bound of +-{bounds.limit:.4g} cm"
        names = sorted({m.species_name(int(m.species_id_np[j])) for j in bad if j != first})
        others = f"; {bad.size - 1} more blew up ({', '.join(names)})" if bad.size > 1 else ""
        raise SimulationError(f"numerical blow-up at {when}: butterfly {first} "
                              f"({m.species_name(int(m.species_id_np[first]))}): {why}{others}")


def cuda_variants() -> list[wp.Kernel]:
    """The flight kernels a CUDA run of the shipped presets launches (fast math: the default lift/drag model with
    each control kind and the presets' pitch model; precise: control points), for compiling ahead of time
    (benchmarks/precompile_sm90.py)."""
    from ..coefficients import get_coefficients
    from ..species import PRESETS

    coeff = int(get_coefficients(None).kind)
    pitches = {s.shape.pitch_model for s in PRESETS.values()}
    pitch = int(PitchModel[pitches.pop().upper()]) if len(pitches) == 1 else None
    kinds = [int(ControlKind.POINTS), int(ControlKind.MANUAL), None]
    return [flight.specialised(True, coeff, k, pitch) for k in kinds] + [flight.specialised(False, coeff, kinds[0], pitch)]
