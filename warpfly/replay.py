"""Replay: a saved trajectory drawn again (``warpfly render --from run.zarr``) without simulating.

:class:`ReplayWorld` stands in for a :class:`~warpfly.world.World` where the renderer and the render job read
one: per frame it loads the trajectory's positions and angles into the device arrays the pose kernels read (the
float64 degrees stored convert back to the run's float32 radians exactly), so a replayed frame is posed as the
live render of the same scene and seed was. It can jump to any frame (``advance_to``), so a window of a clip
(``--start-frame``) costs no simulation.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .errors import ConfigError
from .kernels.types import SwarmState
from .trajectory import ANGLES, Trajectory
from .world import WorldView

__all__ = ["ReplayWorld"]


class ReplaySwarm:
    """The part of a :class:`~warpfly.swarm.Swarm` the renderer reads: ``state`` (pos, vel, yaw, pitch, flap,
    feather, mode), species, ids, size, device and time. A trajectory has no half strokes (stroke_from, stroke_to, ...):
    a replay draws one pose per frame (no motion blur: :attr:`ReplayWorld.sub_frame_poses`)."""

    def __init__(self, traj: Trajectory, species, device: str):
        self.n = traj.n
        self.device = device
        self.species = species
        self.species_id_np = traj.array("species_id").astype(np.int32)
        self.fast_math = bool(traj.attrs.get("fast_math", False))
        self.time = 0.0
        s = self.state = SwarmState()
        s.pos = wp.zeros(self.n, dtype=wp.vec3, device=device)
        s.vel = wp.zeros(self.n, dtype=wp.vec3, device=device)  # (the follow camera's direction of flight)
        # what the pose kernels read for sub-frame poses (unused with one pose, but never a null array)
        for a in ("phase", "stroke_from", "stroke_to", "stroke_freq", "pitch_rate"):
            setattr(s, a, wp.zeros(self.n, dtype=float, device=device))
        s.held = wp.zeros(self.n, dtype=int, device=device)
        s.mode = wp.zeros(self.n, dtype=int, device=device)
        for a in ANGLES:
            setattr(s, a, wp.zeros(self.n, dtype=float, device=device))


class ReplayWorld(WorldView):
    """A trajectory as the render job's world: ``frame`` is the frame loaded, :meth:`step_frame` loads the next.

    Args:
        traj: the trajectory (:func:`warpfly.trajectory.open_trajectory`).
        loaded: its scene (:meth:`Trajectory.load_scene`, with render overrides such as another camera).
        device: where the pose kernels run.
    """

    sub_frame_poses = False  # the renderer's motion blur needs the beat's half strokes, which are not recorded

    def __init__(self, traj: Trajectory, loaded, device: str = "cpu"):
        if not traj.verified:
            traj.verify()
        if traj.attrs.get("species") != loaded.species_names:
            raise ConfigError(f"{traj.path}: its species {traj.attrs.get('species')} are not its scene's")
        self.traj, self.loaded = traj, loaded
        self.fps = traj.fps
        self.substeps_per_frame = int(traj.attrs["substeps_per_frame"])
        self.swarm = ReplaySwarm(traj, loaded.species, device)
        self.n = self.swarm.n
        self.flowers = traj.flowers()
        self.frames = traj.frames
        self.frame = -1
        self.load(0)

    def load(self, k: int) -> None:
        """Poses every butterfly as in frame ``k`` of the trajectory."""
        if not 0 <= k < self.frames:
            raise ConfigError(f"frame {k}: the trajectory {self.traj.path} has frames 0 to {self.frames - 1}")
        s, t = self.swarm.state, self.traj
        s.pos.assign(np.asarray(t["pos_cm"][k], dtype=np.float32))
        s.vel.assign(np.asarray(t["vel_cm_s"][k], dtype=np.float32))
        for a in ANGLES:
            getattr(s, a).assign(np.radians(np.asarray(t[f"{a}_deg"][k], dtype=np.float64)).astype(np.float32))
        s.mode.assign(np.asarray(t["mode"][k], dtype=np.int32))  # (a perched butterfly is drawn on its flower)
        self.swarm.time = float(t["time_s"][k])
        self.frame = k

    def step_frame(self) -> None:
        self.load(self.frame + 1)

    def advance_to(self, frame: int, progress=None) -> None:
        self.load(frame)
