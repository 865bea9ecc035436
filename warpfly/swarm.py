"""The swarm: many butterflies flying by the paper's model, a thin facade over the simulation layer.

:class:`Swarm` composes the :class:`~warpfly.sim.Model` (species, lift/drag), the state
(:class:`~warpfly.kernels.types.SwarmState`), the :class:`~warpfly.sim.Control` and the
:class:`~warpfly.sim.Stepper`; :meth:`Swarm.advance` runs any number of 12 kHz substeps in one launch. Time is
counted in integer substeps (``Swarm.steps``), never accumulated in floating point.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from .coefficients import CoefficientModel
from .kernels.types import DT, SUBSTEPS_PER_SECOND
from .runtime import init_warp, resolve_device
from .sim import Control, Model, Stepper, initial_state, pack_species, snapshot, world_bounds
from .species import Species

__all__ = ["DT", "SUBSTEPS_PER_SECOND", "Swarm", "init_warp", "pack_species", "resolve_device"]  # re-exported for the API


class Swarm:
    """Many butterflies, each with its own species, flying by the paper's model.

    Args:
        species: the species table; butterfly i flies ``species[species_id[i]]``.
        species_id: index into ``species`` per butterfly, shape (N,).
        pos: initial centres of mass [cm], shape (N, 3).
        vel: initial velocities [cm/s], shape (N, 3) (default 0).
        yaw_deg: initial headings [deg], 0 = +x, counter-clockwise from above.
        phase: initial beat phases in [0, 1).
        control_points: per butterfly a sequence of (x, y, z, radius) [cm], or None for manual control.
        loop: per butterfly, whether its control points repeat.
        coefficients: lift/drag preset name or table (see :mod:`warpfly.coefficients`).
        device: 'cpu' or 'cuda[:N]'.
        fast_math: compile the flight kernel with fast math (approximate transcendentals). None (default): on
            CUDA devices, where tests/test_flight.py checks it against the float64 reference; never on the CPU.

    Attributes:
        model, state, control (the :class:`SwarmControl` struct; ``controls`` its owner), bounds, stepper.
    """

    def __init__(
        self,
        species: Sequence[Species],
        species_id,
        pos,
        *,
        vel=None,
        yaw_deg=0.0,
        phase=0.0,
        control_points: Sequence | None = None,
        loop=False,
        coefficients: str | dict | CoefficientModel | None = None,
        device: str | None = "cpu",
        fast_math: bool | None = None,
    ):
        self.model = Model(species, species_id, coefficients=coefficients, device=device)
        self.controls = Control(self.model, yaw_deg, control_points, loop)
        self.state = initial_state(self.model, pos, vel=vel, yaw_deg=yaw_deg, phase=phase)
        self.bounds = world_bounds(self.model.device)
        self.stepper = Stepper(self.model, fast_math)
        self.steps = 0  # substeps taken, an integer: time = steps * DT
        self.advance(0)  # fills the angle outputs (flap, feather, pitch) for the initial state

    # ------------------------------------------------------------------ what the model and stepper hold
    @property
    def n(self) -> int:
        return self.model.n

    @property
    def device(self) -> str:
        return self.model.device

    @property
    def species(self) -> list[Species]:
        return self.model.species

    @property
    def species_id(self):
        return self.model.species_id

    @property
    def species_id_np(self) -> np.ndarray:
        return self.model.species_id_np

    @property
    def coefficients(self) -> CoefficientModel:
        return self.model.coefficients

    @property
    def dt(self) -> float:
        return self.model.dt

    @property
    def control(self):
        """The kernels' :class:`~warpfly.kernels.types.SwarmControl` (arrays)."""
        return self.controls.data

    @property
    def fast_math(self) -> bool:
        return self.stepper.fast_math

    @property
    def kernel(self):
        """The flight kernel this swarm's launches use."""
        return self.stepper.kernel_for(self.controls.kind)

    @kernel.setter
    def kernel(self, k) -> None:  # benchmarks swap in kernel variants
        self.stepper.kernel = k

    @property
    def time(self) -> float:
        """Simulated time [s], from the integer step count."""
        return self.steps / SUBSTEPS_PER_SECOND

    # ------------------------------------------------------------------ control
    def set_control_points(self, control_points: Sequence | None, loop=False) -> None:
        """Sets each butterfly's control-point sequence ((x, y, z, radius) rows [cm]); None or [] = manual."""
        self.controls.set_control_points(control_points, loop)

    def update_control_points(self, points) -> None:
        """Overwrites the control-point coordinates in place (same layout as the last set_control_points)."""
        self.controls.update_control_points(points)

    def set_manual(self, **inputs) -> None:
        """Sets manual inputs (see :meth:`warpfly.sim.Control.set_manual`)."""
        self.controls.set_manual(**inputs)

    def set_bounds(self, ground_z: float | None = None, spheres=(), cylinders=()) -> None:
        """Hard world constraints (see :func:`warpfly.sim.world_bounds`) [cm]."""
        self.bounds = world_bounds(self.device, ground_z, spheres, cylinders)

    # ------------------------------------------------------------------ stepping
    def advance(self, n_substeps: int, *, check: bool = True) -> None:
        """Advances every butterfly by ``n_substeps`` steps of DT in one launch (see :meth:`Stepper.step`)."""
        self.stepper.step(self.state, self.control, self.bounds, n_substeps, self.steps, self.controls.kind)
        self.steps += int(n_substeps)
        if check:
            self.check()

    def check(self) -> None:
        """Raises :class:`warpfly.errors.SimulationError` if any butterfly blew up (NaN or runaway speed)."""
        self.stepper.check(self.state, self.time)

    def snapshot(self) -> dict[str, np.ndarray]:
        """Host copies of the state: positions, velocities, angles in degrees, modes (warpfly.sim.snapshot)."""
        return snapshot(self.state, self.control.perch)
