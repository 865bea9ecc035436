"""The control: what steers the butterflies (Newton's ``Control``), and the world's hard bounds.

Control-point sequences (section 4.1) in CSR layout, the manual inputs used by butterflies without control
points, and what the behaviours set each frame (speed limits, perching), as the kernels'
:class:`~warpfly.kernels.types.SwarmControl` struct of arrays. Degrees at this interface, radians inside.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np
import warp as wp

from ..errors import ConfigError
from ..kernels.types import ControlKind, SwarmControl, WorldBounds
from .model import Model, per_butterfly


class Control:
    """Owns a swarm's :class:`SwarmControl` (``self.data``): the control points (see :meth:`set_control_points`)
    and manual inputs, which default to full-amplitude, maximum-frequency level flight along the initial heading
    ``yaw_deg`` [deg]. ``kind`` says whether every butterfly, none or some follow control points
    (:class:`~warpfly.kernels.types.ControlKind`; the stepper compiles the flight kernel for it on CUDA)."""

    def __init__(self, model: Model, yaw_deg=0.0, control_points: Sequence | None = None, loop=False):
        n, dev = model.n, model.device
        self.n, self.device = n, dev
        yaw0 = np.radians(per_butterfly(yaw_deg, n, "yaw_deg"))
        c = self.data = SwarmControl()
        c.up = wp.array(model.param("flap_max_up"), dtype=float, device=dev)
        c.down = wp.array(model.param("flap_max_down"), dtype=float, device=dev)
        c.freq = wp.array(model.param("freq_max"), dtype=float, device=dev)
        c.offset = wp.zeros(n, dtype=float, device=dev)
        c.yaw = wp.array(yaw0.astype(np.float32), dtype=float, device=dev)
        c.hold = wp.zeros(n, dtype=int, device=dev)
        c.hold_angle = wp.zeros(n, dtype=float, device=dev)
        c.speed_limit = wp.zeros(n, dtype=float, device=dev)
        c.perch = wp.zeros(n, dtype=int, device=dev)
        self.set_control_points(control_points, loop)

    def set_control_points(self, control_points: Sequence | np.ndarray | None, loop=False) -> None:
        """Sets each butterfly's control-point sequence ((x, y, z, radius) rows [cm]); None or [] = manual. An
        array of shape (N, K, 4) gives every butterfly K points at once (no per-butterfly Python work)."""
        n, dev = self.n, self.device
        if isinstance(control_points, np.ndarray) and control_points.ndim == 3:
            self._set_point_array(control_points, loop)
            return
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
        c = self.data
        c.cp_points = wp.array(pts.astype(np.float32), dtype=wp.vec4, device=dev)
        c.cp_start = wp.array(start, dtype=int, device=dev)
        c.cp_count = wp.array(counts, dtype=int, device=dev)
        self.kind = (ControlKind.POINTS if counts.all() else ControlKind.MANUAL if not counts.any()
                     else ControlKind.MIXED)
        c.cp_loop = wp.array(per_butterfly(loop, n, "loop", np.int32), dtype=int, device=dev)

    def _set_point_array(self, pts: np.ndarray, loop) -> None:
        n, dev = self.n, self.device
        if pts.shape[0] != n or pts.shape[2] != 4 or pts.shape[1] < 1:
            raise ConfigError(f"control_points: expected shape ({n}, K, 4), got {pts.shape}")
        bad = ~(np.isfinite(pts).all(axis=(1, 2)) & (pts[:, :, 3] > 0).all(axis=1))
        if bad.any():
            i = int(np.flatnonzero(bad)[0])
            raise ConfigError(f"control_points[{i}]: radius must be positive and values finite, got {pts[i].tolist()}")
        k = pts.shape[1]
        c = self.data
        c.cp_points = wp.array(pts.reshape(-1, 4).astype(np.float32), dtype=wp.vec4, device=dev)
        c.cp_start = wp.array(np.arange(n, dtype=np.int32) * k, dtype=int, device=dev)
        c.cp_count = wp.full(n, k, dtype=int, device=dev)
        self.kind = ControlKind.POINTS
        c.cp_loop = wp.array(per_butterfly(loop, n, "loop", np.int32), dtype=int, device=dev)

    def update_control_points(self, points) -> None:
        """Overwrites the control-point coordinates in place (same layout as the last set_control_points)."""
        a = np.asarray(points, dtype=np.float32).reshape(-1, 4)
        if a.shape[0] != self.data.cp_points.shape[0]:
            raise ConfigError(f"control points: expected {self.data.cp_points.shape[0]} rows, got {a.shape[0]}")
        self.data.cp_points.assign(a)

    def set_manual(self, *, up_deg=None, down_deg=None, freq_hz=None, offset_deg=None, yaw_deg=None, hold=None,
                   hold_angle_deg=None) -> None:
        """Sets manual inputs (used by butterflies without control points); scalars or one value per butterfly."""
        c, n = self.data, self.n
        for arr, val, deg, name in (
            (c.up, up_deg, True, "up_deg"),
            (c.down, down_deg, True, "down_deg"),
            (c.freq, freq_hz, False, "freq_hz"),
            (c.offset, offset_deg, True, "offset_deg"),
            (c.yaw, yaw_deg, True, "yaw_deg"),
            (c.hold_angle, hold_angle_deg, True, "hold_angle_deg"),
        ):
            if val is not None:
                v = per_butterfly(val, n, name)
                arr.assign((np.radians(v) if deg else v).astype(np.float32))
        if hold is not None:
            c.hold.assign(per_butterfly(hold, n, "hold", np.int32))


POSITION_LIMIT = 1.0e7  # [cm] (100 km): the default bound beyond which a position is numerical blow-up


def world_bounds(device: str, ground_z: float | None = None, spheres=(), cylinders=(),
                 limit: float | None = None) -> WorldBounds:
    """Hard world constraints: the ground plane z = ground_z (None: no ground) [cm], spheres (x, y, z, radius)
    and vertical cylinders (x, y, z_base, radius, height) [cm]; a butterfly with |x|, |y| or |z| above ``limit``
    [cm] (default POSITION_LIMIT) has blown up."""
    b = WorldBounds()
    b.ground_z = -1.0e30 if ground_z is None else float(ground_z)
    b.limit = POSITION_LIMIT if limit is None else float(limit)
    rows = [list(sph)[:4] for sph in spheres] + [list(cyl)[:4] for cyl in cylinders]
    heights = [-1.0] * len(spheres) + [float(cyl[4]) for cyl in cylinders]
    b.n_obstacles = len(rows)
    b.obstacles = wp.array(np.asarray(rows or [[0, 0, 0, 0]], np.float32), dtype=wp.vec4, device=device)
    b.obstacle_height = wp.array(np.asarray(heights or [-1.0], np.float32), dtype=float, device=device)
    return b
