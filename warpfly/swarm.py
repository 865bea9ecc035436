"""The swarm: owns every Warp array of a simulation and launches the fused flight kernel.

Python orchestrates, kernels compute: all arrays are allocated once in :class:`Swarm`; :meth:`Swarm.advance`
launches :func:`warpfly.kernels.flight.advance` for any number of 12 kHz substeps; no per-butterfly Python loops.
Time is counted in integer substeps (``Swarm.steps``), never accumulated in floating point.
"""

from __future__ import annotations

import math
import os
from collections.abc import Sequence
from concurrent.futures import ThreadPoolExecutor

import numpy as np
import warp as wp

from .coefficients import CoefficientModel, get_coefficients
from .errors import ConfigError, SimulationError
from .kernels import flight
from .kernels.control import SpeciesParams
from .modes import Mode
from .species import Species

DT = 1.0 / 12000.0
"""The paper's time step (section 5) [s]."""
SUBSTEPS_PER_SECOND = 12000
CPU_SLICE_MIN = 256  # below 2x this many butterflies one CPU launch is cheaper than several threads


def init_warp() -> None:
    """Initialises Warp once (quietly: see warpfly/kernels/__init__.py)."""
    wp.init()


def resolve_device(device: str | None) -> str:
    """'cpu', 'cuda' or 'cuda:N'; a clear error when CUDA is asked for and absent."""
    init_warp()
    device = device or "cpu"
    if device.startswith("cuda") and not wp.is_cuda_available():
        raise ConfigError(f"device = {device!r}: no CUDA device is available on this machine (use --device cpu)")
    if device not in ("cpu",) and not device.startswith("cuda"):
        raise ConfigError(f"device = {device!r}: must be 'cpu', 'cuda' or 'cuda:N'")
    if device.startswith("cuda:"):
        index = device.partition(":")[2]
        if not index.isdigit() or int(index) >= wp.get_cuda_device_count():
            raise ConfigError(f"device = {device!r}: this machine has {wp.get_cuda_device_count()} CUDA device(s)")
    return str(wp.get_device(device))


def pack_species(sp: Species) -> SpeciesParams:
    """Table 2 fields in degrees -> the kernels' radians struct."""
    r = math.radians
    p = SpeciesParams()
    p.mass = sp.mass_g
    p.wing_area = sp.wing_area_cm2
    p.wing_length = sp.wing_length_cm
    p.k_p = sp.k_p
    p.pitch_up = r(sp.pitch_up_deg)
    p.pitch_down = r(sp.pitch_down_deg)
    p.k_offset = sp.k_offset
    p.turn_rate = r(sp.turn_rate_deg_s)
    p.phi_max = r(sp.phi_max_deg)
    p.flap_max_up = r(sp.flap_max_up_deg)
    p.flap_max_down = r(sp.flap_max_down_deg)
    p.flap_min_up = r(sp.flap_min_up_deg)
    p.flap_min_down = r(sp.flap_min_down_deg)
    p.feather_up = r(sp.feather_up_deg)
    p.feather_down = r(sp.feather_down_deg)
    p.freq_max = sp.freq_max_hz
    p.freq_min = sp.freq_min_hz
    p.can_glide = int(sp.can_glide)
    p.glide_upper = sp.glide_speed_upper_cm_s or 0.0
    p.glide_lower = sp.glide_speed_lower_cm_s or 0.0
    p.can_dive = int(sp.can_dive)
    p.psi_up = r(sp.psi_up_deg)
    p.psi_down = r(sp.psi_down_deg)
    p.psi_drop = r(sp.psi_drop_deg if sp.psi_drop_deg is not None else -90.0)
    p.downstroke_fraction = sp.shape.downstroke_fraction
    p.flap_cycloid = sp.shape.flap_cycloid
    p.feather_lead = sp.shape.feather_lead
    p.feather_sharpness = sp.shape.feather_sharpness
    p.pitch_lag = sp.shape.pitch_lag
    p.offset_rate = r(sp.shape.offset_rate_deg_s)
    return p


def _as_vec3s(x, n: int, name: str) -> np.ndarray:
    a = np.asarray(x, dtype=np.float64)
    if a.shape == (3,):
        a = np.tile(a, (n, 1))
    if a.shape != (n, 3):
        raise ConfigError(f"{name}: expected shape ({n}, 3), got {a.shape}")
    if not np.all(np.isfinite(a)):
        raise ConfigError(f"{name}: values must be finite")
    return a


def _per_butterfly(x, n: int, name: str, dtype=np.float64) -> np.ndarray:
    a = np.asarray(x, dtype=dtype)
    if a.ndim == 0:
        a = np.full(n, a, dtype=dtype)
    if a.shape != (n,):
        raise ConfigError(f"{name}: expected {n} values, got shape {a.shape}")
    return a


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
        fast_math: compile the flight kernel with fast math (approximate transcendentals; see BENCHMARKS.md).
            None (default): on CUDA devices, where tests/test_flight.py checks it against the float64 reference
            (2.6x the throughput on an H100); never on the CPU, where it gains nothing.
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
        self.device = resolve_device(device)
        if fast_math is None:
            fast_math = wp.get_device(self.device).is_cuda
        self.fast_math = bool(fast_math)
        if fast_math:
            from .kernels import flight_fast

            self.kernel = flight_fast.advance
        else:
            self.kernel = flight.advance
        self.block_dim = 128  # CUDA threads per block of the flight launch (BENCHMARKS.md: occupancy)
        self.species = list(species)
        sid = _per_butterfly(species_id, np.asarray(species_id).size, "species_id", np.int32)
        n = self.n = int(sid.size)
        if n == 0:
            raise ConfigError("a swarm needs at least one butterfly")
        if sid.min() < 0 or sid.max() >= len(self.species):
            raise ConfigError(f"species_id: values must lie in 0..{len(self.species) - 1}")
        self.species_id_np = sid
        self.coefficients = get_coefficients(coefficients)
        self.steps = 0  # substeps taken, an integer: time = steps * DT
        self.dt = DT
        dev = self.device

        # Model
        self.species_params = wp.array([pack_species(s) for s in self.species], dtype=SpeciesParams, device=dev)
        self.species_id = wp.array(sid, dtype=int, device=dev)
        self.table_cl = wp.array(self.coefficients.cl_table.astype(np.float32), dtype=float, device=dev)
        self.table_cd = wp.array(self.coefficients.cd_table.astype(np.float32), dtype=float, device=dev)

        # Control: manual inputs default to full-amplitude, maximum-frequency level flight
        sp = self.species
        yaw0 = np.radians(_per_butterfly(yaw_deg, n, "yaw_deg"))
        col = lambda f: np.array([f(sp[k]) for k in sid], dtype=np.float32)  # noqa: E731 (setup only)
        c = self.control = flight.SwarmControl()
        c.up = wp.array(np.radians(col(lambda s: s.flap_max_up_deg)), dtype=float, device=dev)
        c.down = wp.array(np.radians(col(lambda s: s.flap_max_down_deg)), dtype=float, device=dev)
        c.freq = wp.array(col(lambda s: s.freq_max_hz), dtype=float, device=dev)
        c.offset = wp.zeros(n, dtype=float, device=dev)
        c.yaw = wp.array(yaw0.astype(np.float32), dtype=float, device=dev)
        c.hold = wp.zeros(n, dtype=int, device=dev)
        c.hold_angle = wp.zeros(n, dtype=float, device=dev)
        c.speed_limit = wp.zeros(n, dtype=float, device=dev)
        c.perch = wp.zeros(n, dtype=int, device=dev)
        self.set_control_points(control_points, loop)
        self.set_bounds(None)

        # State
        p0 = _as_vec3s(pos, n, "pos")
        v0 = _as_vec3s(vel if vel is not None else np.zeros(3), n, "vel")
        tau0 = _per_butterfly(phase, n, "phase")
        if np.any(tau0 < 0) or np.any(tau0 >= 1):
            raise ConfigError("phase: initial beat phases must lie in [0, 1)")
        d = col(lambda s: s.shape.downstroke_fraction)
        up = np.radians(col(lambda s: s.flap_max_up_deg))
        down = np.radians(col(lambda s: s.flap_max_down_deg))
        in_down = tau0 < d
        s = self.state = flight.SwarmState()
        s.pos = wp.array(p0.astype(np.float32), dtype=wp.vec3, device=dev)
        s.vel = wp.array(v0.astype(np.float32), dtype=wp.vec3, device=dev)
        s.phase = wp.array(tau0.astype(np.float32), dtype=float, device=dev)
        s.stroke_from = wp.array(np.where(in_down, up, down).astype(np.float32), dtype=float, device=dev)
        s.stroke_to = wp.array(np.where(in_down, down, up).astype(np.float32), dtype=float, device=dev)
        s.stroke_freq = wp.array(col(lambda s_: s_.freq_max_hz), dtype=float, device=dev)
        s.held = wp.zeros(n, dtype=int, device=dev)
        s.yaw = wp.array(yaw0.astype(np.float32), dtype=float, device=dev)
        s.offset = wp.zeros(n, dtype=float, device=dev)
        s.mode = wp.full(n, int(Mode.CRUISE), dtype=int, device=dev)
        s.sharp = wp.zeros(n, dtype=int, device=dev)
        s.cp_index = wp.zeros(n, dtype=int, device=dev)
        s.cp_passed = wp.zeros(n, dtype=int, device=dev)
        s.cmd = wp.zeros(n, dtype=wp.vec4, device=dev)
        s.cmd_hold = wp.full(n, -1, dtype=int, device=dev)  # no decision yet
        s.cmd_hold_angle = wp.zeros(n, dtype=float, device=dev)
        s.bearing = wp.zeros(n, dtype=float, device=dev)
        s.flap = wp.zeros(n, dtype=float, device=dev)
        s.feather = wp.zeros(n, dtype=float, device=dev)
        s.pitch = wp.zeros(n, dtype=float, device=dev)
        s.status = wp.zeros(n, dtype=int, device=dev)
        self.blowup_count = wp.zeros(1, dtype=int, device=dev)
        self._on_cpu = wp.get_device(dev).is_cpu
        # its host copy for the per-frame check (pinned, allocated once; the same memory on the CPU)
        self._blowup_host = self.blowup_count if self._on_cpu else wp.zeros(1, dtype=int, device="cpu", pinned=True)
        self.cpu_threads = min(os.cpu_count() or 1, 8)
        self._pool = ThreadPoolExecutor(self.cpu_threads) if self._on_cpu and self.cpu_threads > 1 else None
        self.advance(0)  # fills the angle outputs (flap, feather, pitch) for the initial state

    # ------------------------------------------------------------------ control
    def set_control_points(self, control_points: Sequence | None, loop=False) -> None:
        """Sets each butterfly's control-point sequence ((x, y, z, radius) rows [cm]); None or [] = manual."""
        n, dev = self.n, self.device
        seqs = list(control_points) if control_points is not None else [None] * n
        if len(seqs) != n:
            raise ConfigError(f"control_points: expected one sequence per butterfly ({n}), got {len(seqs)}")
        counts = np.zeros(n, dtype=np.int32)
        rows = []
        for i, seq in enumerate(seqs):
            if seq is None or len(seq) == 0:
                continue
            a = np.asarray(seq, dtype=np.float64).reshape(-1, 4)
            if np.any(a[:, 3] <= 0) or not np.all(np.isfinite(a)):
                raise ConfigError(f"control_points[{i}]: radius must be positive and values finite, got {a.tolist()}")
            counts[i] = len(a)
            rows.append(a)
        pts = np.concatenate(rows) if rows else np.zeros((1, 4))
        start = np.concatenate([[0], np.cumsum(counts)[:-1]]).astype(np.int32)
        c = self.control
        c.cp_points = wp.array(pts.astype(np.float32), dtype=wp.vec4, device=dev)
        c.cp_start = wp.array(start, dtype=int, device=dev)
        c.cp_count = wp.array(counts, dtype=int, device=dev)
        c.cp_loop = wp.array(_per_butterfly(loop, n, "loop", np.int32), dtype=int, device=dev)

    def set_bounds(self, ground_z: float | None = None, spheres=(), cylinders=()) -> None:
        """Hard world constraints: the ground plane z = ground_z (None: no ground) [cm], spheres
        (x, y, z, radius) and vertical cylinders (x, y, z_base, radius, height) [cm]."""
        b = self.bounds = flight.WorldBounds()
        b.ground_z = -1.0e30 if ground_z is None else float(ground_z)
        rows = [list(sph)[:4] for sph in spheres] + [list(cyl)[:4] for cyl in cylinders]
        heights = [-1.0] * len(spheres) + [float(cyl[4]) for cyl in cylinders]
        b.n_obstacles = len(rows)
        b.obstacles = wp.array(np.asarray(rows or [[0, 0, 0, 0]], np.float32), dtype=wp.vec4, device=self.device)
        b.obstacle_height = wp.array(np.asarray(heights or [-1.0], np.float32), dtype=float, device=self.device)

    def update_control_points(self, points) -> None:
        """Overwrites the control-point coordinates in place (same layout as the last set_control_points)."""
        a = np.asarray(points, dtype=np.float32).reshape(-1, 4)
        if a.shape[0] != self.control.cp_points.shape[0]:
            raise ConfigError(f"control points: expected {self.control.cp_points.shape[0]} rows, got {a.shape[0]}")
        self.control.cp_points.assign(a)

    def set_manual(self, *, up_deg=None, down_deg=None, freq_hz=None, offset_deg=None, yaw_deg=None, hold=None, hold_angle_deg=None):
        """Sets manual inputs (used by butterflies without control points); scalars or one value per butterfly."""
        c, n = self.control, self.n
        for arr, val, deg, name in (
            (c.up, up_deg, True, "up_deg"),
            (c.down, down_deg, True, "down_deg"),
            (c.freq, freq_hz, False, "freq_hz"),
            (c.offset, offset_deg, True, "offset_deg"),
            (c.yaw, yaw_deg, True, "yaw_deg"),
            (c.hold_angle, hold_angle_deg, True, "hold_angle_deg"),
        ):
            if val is not None:
                v = _per_butterfly(val, n, name)
                arr.assign((np.radians(v) if deg else v).astype(np.float32))
        if hold is not None:
            c.hold.assign(_per_butterfly(hold, n, "hold", np.int32))

    # ------------------------------------------------------------------ stepping
    def _launch(self, n_substeps: int, first: int, count: int) -> None:
        wp.launch(
            self.kernel,
            dim=count,
            inputs=[
                self.species_params,
                self.species_id,
                int(self.coefficients.kind),
                self.table_cl,
                self.table_cd,
                float(self.dt),
                int(n_substeps),
                int(first),
                int(self.steps % flight.CONTROL_INTERVAL),  # the controller's phase
                self.control,
                self.bounds,
                self.state,
                self.blowup_count,
            ],
            device=self.device,
            block_dim=self.block_dim,
        )

    def advance(self, n_substeps: int, *, check: bool = True) -> None:
        """Advances every butterfly by ``n_substeps`` steps of DT in one launch (state stays in registers).

        On the CPU, where a Warp launch runs on one thread, large swarms are split into ``cpu_threads`` slices
        launched from as many Python threads at once (Warp's CPU launch releases the GIL); each butterfly is
        computed exactly as in a single launch, so results are identical.
        """
        threads = self.cpu_threads if self._on_cpu and self.n >= 2 * CPU_SLICE_MIN else 1
        if threads <= 1:
            self._launch(n_substeps, 0, self.n)
        else:
            bounds = np.linspace(0, self.n, threads + 1).astype(int)
            futures = [self._pool.submit(self._launch, n_substeps, int(a), int(b - a)) for a, b in zip(bounds[:-1], bounds[1:])]
            for f in futures:
                f.result()
        self.steps += int(n_substeps)
        if check:
            self.check()

    def check(self) -> None:
        """Raises :class:`SimulationError` if any butterfly blew up (NaN or runaway speed)."""
        if self._blowup_host is not self.blowup_count:
            wp.copy(self._blowup_host, self.blowup_count)
            wp.synchronize_device(self.device)
        if int(self._blowup_host.numpy()[0]) > 0:
            bad = np.flatnonzero(self.state.status.numpy())
            names = sorted({self.species[self.species_id_np[k]].common_name or str(self.species_id_np[k]) for k in bad})
            raise SimulationError(
                f"numerical blow-up at t = {self.time:.4f} s: {bad.size} butterfly(ies) reached NaN or a speed above "
                f"{flight.MAX_SPEED} cm/s (first index {bad[0]}, species: {', '.join(names)})"
            )

    @property
    def time(self) -> float:
        """Simulated time [s], from the integer step count."""
        return self.steps / SUBSTEPS_PER_SECOND

    def snapshot(self) -> dict[str, np.ndarray]:
        """Host copies of the state: positions, velocities, angles in degrees, modes."""
        s = self.state
        return {
            "pos": s.pos.numpy().copy(),
            "vel": s.vel.numpy().copy(),
            "yaw_deg": np.degrees(s.yaw.numpy()),
            "pitch_deg": np.degrees(s.pitch.numpy()),
            "flap_deg": np.degrees(s.flap.numpy()),
            "feather_deg": np.degrees(s.feather.numpy()),
            "phase": s.phase.numpy().copy(),
            "mode": s.mode.numpy().copy(),
            "cp_index": s.cp_index.numpy().copy(),
            "cp_passed": s.cp_passed.numpy().copy(),
            "perch": self.control.perch.numpy().copy(),
        }
