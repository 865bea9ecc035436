"""The state: what changes, one entry per butterfly (Newton's ``State``), as the kernels'
:class:`~warpfly.kernels.types.SwarmState` struct of arrays; its initial values and host snapshots."""

from __future__ import annotations

import numpy as np
import warp as wp

from ..errors import ConfigError
from ..kernels.types import Mode, SwarmState
from .model import Model, per_butterfly

FLOAT32_MAX = float(np.finfo(np.float32).max)  # the state is float32: larger values would become inf


def as_vec3s(x, n: int, name: str) -> np.ndarray:
    """One 3-vector for all or one per butterfly -> shape (n, 3), finite."""
    a = np.asarray(x, dtype=np.float64)
    if a.shape == (3,):
        a = np.tile(a, (n, 1))
    if a.shape != (n, 3):
        raise ConfigError(f"{name}: expected shape ({n}, 3), got {a.shape}")
    if not np.all(np.isfinite(a)) or np.abs(a).max(initial=0.0) > FLOAT32_MAX:
        raise ConfigError(f"{name}: values must be finite (and at most {FLOAT32_MAX:.1e} in size: float32)")
    return a


def initial_state(model: Model, pos, *, vel=None, yaw_deg=0.0, phase=0.0) -> SwarmState:
    """Butterflies at ``pos`` [cm] with velocity ``vel`` [cm/s] (default 0), heading ``yaw_deg`` [deg] and beat
    phase ``phase`` in [0, 1), flapping at their species' maximum amplitude and frequency, in cruise mode.
    The wing-angle outputs are filled by the stepper's first (zero-substep) launch."""
    n, dev = model.n, model.device
    p0 = as_vec3s(pos, n, "pos")
    v0 = as_vec3s(vel if vel is not None else np.zeros(3), n, "vel")
    yaw0 = np.radians(per_butterfly(yaw_deg, n, "yaw_deg"))
    tau0 = per_butterfly(phase, n, "phase")
    if np.any(tau0 < 0) or np.any(tau0 >= 1):
        raise ConfigError("phase: initial beat phases must lie in [0, 1)")
    d = model.param("downstroke_fraction")
    up = model.param("flap_max_up")
    down = model.param("flap_max_down")
    in_down = tau0 < d
    s = SwarmState()
    s.pos = wp.array(p0.astype(np.float32), dtype=wp.vec3, device=dev)
    s.vel = wp.array(v0.astype(np.float32), dtype=wp.vec3, device=dev)
    s.phase = wp.array(tau0.astype(np.float32), dtype=float, device=dev)
    s.stroke_from = wp.array(np.where(in_down, up, down).astype(np.float32), dtype=float, device=dev)
    s.stroke_to = wp.array(np.where(in_down, down, up).astype(np.float32), dtype=float, device=dev)
    s.stroke_freq = wp.array(model.param("freq_max"), dtype=float, device=dev)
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
    s.pitch_rate = wp.zeros(n, dtype=float, device=dev)  # a dynamic pitch starts level and at rest
    s.blowup_substep = wp.zeros(n, dtype=int, device=dev)
    return s


def snapshot(state: SwarmState, perch: wp.array | None = None) -> dict[str, np.ndarray]:
    """Host copies of the state: positions [cm], velocities [cm/s], angles [deg], phase, modes, control points
    reached, and (given the control's ``perch``) who is perched."""
    s = state
    out = {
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
    }
    if perch is not None:
        out["perch"] = perch.numpy().copy()
    return out
