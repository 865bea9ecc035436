"""A scene brought to life: the swarm of a scene, its flowers on the device, and the per-frame pipeline.

Per video frame: behaviours choose each butterfly's control points (warpfly.behaviour), then the fused flight
kernel runs the 12 kHz substeps up to the frame's time (the paper's physics and controller move everything).
The world is the only part of the simulation that reads the scene: it hands plain parameters down to the
swarm and the behaviours.
"""

from __future__ import annotations

import numpy as np
import warp as wp

from .kernels.types import SUBSTEPS_PER_SECOND
from .scene import LoadedScene
from .swarm import Swarm

__all__ = ["World", "WorldView", "window_length"]

BLOWUP_REACH = 4.0  # world diagonals from the origin (as far as the camera sees): farther is blow-up, not flight


def window_length(scene, frames: int | None = None, start_frame: int = 0) -> int:
    """How many frames a window of a scene's clip has: ``frames``, or from ``start_frame`` to the end of the
    scene's clip (render.seconds x render.fps); a clear error when that is none."""
    from .errors import ConfigError

    r = scene.render
    total = max(1, round(r.seconds * r.fps))
    n = frames if frames is not None else total - start_frame
    if n < 1:
        raise ConfigError(f"--start-frame = {start_frame}: the clip has {total} frames (0 to {total - 1})")
    return n


class WorldView:
    """What a world shows the renderer besides its swarm: the scene, species names, device, time (shared by
    :class:`World` and :class:`warpfly.replay.ReplayWorld`, which have ``loaded`` and ``swarm``)."""

    @property
    def scene(self):
        """The validated scene (warpfly.scene.Scene) this world was made from."""
        return self.loaded.scene

    @property
    def species_names(self) -> list[str]:
        """The scene's names of the swarm's species, in species-index order."""
        return self.loaded.species_names

    @property
    def device(self) -> str:
        return self.swarm.device

    @property
    def time(self) -> float:
        return self.swarm.time

    def frame_png(self, width: int = 480, height: int = 270) -> bytes:
        """The world as it is now, drawn by the scene's camera and look at ``width`` x ``height`` [px]: PNG bytes
        (what a notebook shows for a world: :meth:`_repr_png_`)."""
        import io

        from PIL import Image

        from .render import RenderSettings, SceneRenderer

        renderer = SceneRenderer(self, RenderSettings.from_scene(self.scene, width=width, height=height))
        try:
            color = renderer.draw(color_only=True)[0]
        finally:
            renderer.close()
        buf = io.BytesIO()
        Image.fromarray(color).save(buf, format="PNG")
        return buf.getvalue()

    def _repr_png_(self) -> bytes:
        return self.frame_png()

    def launch_frame(self) -> None:
        """Goes to the next frame, possibly without waiting for it (see :meth:`World.launch_frame`); here: all of
        :meth:`step_frame`."""
        self.step_frame()

    def finish_frame(self) -> None:
        """Completes :meth:`launch_frame` (nothing left to do here)."""


class World(WorldView):
    """Owns the swarm and the scene's device data; :meth:`step_frame` advances one frame.

    Args:
        loaded: a validated scene.
        device: 'cpu' or 'cuda[:N]'.
        fps: frames per second of the pipeline (substeps per frame = SUBSTEPS_PER_SECOND / fps, rounded).
        fast_math: the flight kernel compiled with fast math (default: on CUDA; see warpfly.swarm.Swarm).
    """

    def __init__(self, loaded: LoadedScene, *, device: str = "cpu", fps: float | None = None, fast_math: bool | None = None):
        self.loaded = loaded
        sc = loaded.scene
        self.fps = fps or sc.render.fps
        self.substeps_per_frame = max(1, round(SUBSTEPS_PER_SECOND / self.fps))
        pop = sc.population
        counts = [pop.mix[k] for k in loaded.species_names]
        sid = np.concatenate([np.full(c, i, dtype=np.int32) for i, c in enumerate(counts)])
        n = sid.size
        rng = np.random.default_rng(pop.seed)
        sx, sy, sz = sc.world.size_cm
        ax, ay = pop.area_cm or [0.8 * sx, 0.8 * sy]
        z_lo, z_hi = pop.height_cm
        z_hi = min(z_hi, 0.95 * sz)
        pos = np.column_stack([rng.uniform(-ax / 2, ax / 2, n), rng.uniform(-ay / 2, ay / 2, n),
                               rng.uniform(min(z_lo, z_hi), z_hi, n)])
        yaw = rng.uniform(-180, 180, n)
        phase = rng.uniform(0, 1, n)
        self.rng = rng
        self.swarm = Swarm(loaded.species, sid, pos, yaw_deg=yaw, phase=phase, coefficients=sc.coefficients,
                           device=device, fast_math=fast_math, species_names=loaded.species_names)
        self.n = n
        self.behaviour = None
        b = sc.behaviour
        # the ground (z = 0) and the scene's obstacles are hard contacts in every behaviour mode
        self.swarm.set_bounds(0.0, [(*o.center_cm, o.radius_cm) for o in b.obstacles if o.shape == "sphere"],
                              [(*o.center_cm, o.radius_cm, o.height_cm) for o in b.obstacles if o.shape == "cylinder"],
                              limit=BLOWUP_REACH * float(np.linalg.norm(sc.world.size_cm)))
        if b.mode == "wander":
            k = b.waypoints
            wx = rng.uniform(-ax / 2, ax / 2, (n, k))
            wy = rng.uniform(-ay / 2, ay / 2, (n, k))
            wz = rng.uniform(min(z_lo, z_hi), z_hi, (n, k))
            r = np.full((n, k), b.waypoint_radius_cm)
            cps = np.stack([wx, wy, wz, r], -1)
            self.swarm.set_control_points(cps, loop=1)
        else:
            from .behaviour import Behaviours, behaviour_params

            lo, hi = pop.height_cm
            params = behaviour_params(b, frame_dt=self.substeps_per_frame / SUBSTEPS_PER_SECOND, seed=pop.seed,
                                      world_size_cm=sc.world.size_cm, fly_band_cm=(min(lo, 0.9 * sz), min(hi, 0.95 * sz)))
            preferences = [b.color_preference.get(name) for name in loaded.species_names]
            self.behaviour = Behaviours(self.swarm, loaded.flowers, params, preferences=preferences,
                                        cruise_speed_cm_s=b.cruise_speed_cm_s, world_size_cm=sc.world.size_cm, rng=rng)
        self.frame = 0
        self.graph = None

    @property
    def flowers(self) -> dict:
        """The scene's flowers as laid out (warpfly.scene.layout_flowers)."""
        return self.loaded.flowers

    def _frame_work(self) -> None:
        if self.behaviour is not None:
            self.behaviour.update()
        self.swarm.advance(self.substeps_per_frame, check=False)

    def capture(self) -> bool:
        """Captures one frame's launches (neighbour grid, behaviours, flight substeps) as a CUDA graph that
        :meth:`step_frame` then replays; False (nothing captured) on the CPU."""
        if not wp.get_device(self.device).is_cuda:
            return False
        self._frame_work()  # warm-up: compiles and allocates outside the capture
        steps = self.swarm.steps
        with wp.ScopedCapture(device=self.device) as cap:
            self._frame_work()
        self.swarm.steps = steps  # the capture recorded the work without running it
        self.swarm.stepper.launches.pop()
        self.graph = cap.graph
        self.frame += 1
        return True

    def step_frame(self) -> None:
        """Behaviours (once per frame), then the substeps of one frame in one launch (or one graph replay);
        raises :class:`warpfly.errors.SimulationError` on numerical blow-up."""
        self.launch_frame()
        self.finish_frame()

    def launch_frame(self) -> None:
        """The first half of :meth:`step_frame`: queues the frame's work on the device's current stream without
        waiting for it (meanwhile a renderer may draw the frame before it). Until :meth:`finish_frame` the state is
        the next frame's in the making: read nothing of it."""
        if self.graph is not None:
            wp.capture_launch(self.graph)
            self.swarm.stepper.launches.append((self.swarm.steps, self.substeps_per_frame))
            self.swarm.steps += self.substeps_per_frame
        else:
            self._frame_work()

    def finish_frame(self) -> None:
        """The second half of :meth:`step_frame`: waits for the frame's work and checks it for blow-up."""
        self.swarm.check()
        self.frame += 1

    # ------------------------------------------------------------------ reaching a frame, checkpoints
    def advance_to(self, frame: int, progress=None) -> None:
        """Steps frames (simulating, drawing nothing) until :attr:`frame` is ``frame``; ``progress(1)`` per frame."""
        from .errors import ConfigError

        if frame < self.frame:
            raise ConfigError(f"frame {frame}: this world is already at frame {self.frame} (it cannot step back)")
        while self.frame < frame:
            self.step_frame()
            if progress is not None:
                progress(1)

    def save_checkpoint(self, path, meta: dict | None = None) -> None:
        """Writes the complete state (see :mod:`warpfly.checkpoint`) and how to rebuild this world to ``path``;
        ``meta`` (JSON-able) is stored with it."""
        from . import checkpoint
        from .scenedoc import to_toml

        info = {"world": {"scene_toml": to_toml(self.scene), "scene_file": self.loaded.where, "fps": self.fps,
                          "device": self.device, "fast_math": self.swarm.fast_math,
                          "rng": self.rng.bit_generator.state}}
        checkpoint.write(path, checkpoint.world_arrays(self), info | (meta or {}))

    def restore(self, arrays: dict, rng_state: dict | None = None) -> None:
        """Sets this world's state from a checkpoint's arrays (a world built from the same scene and fps)."""
        from . import checkpoint

        if self.graph is not None:
            raise RuntimeError("restore before capture(): a captured graph holds the arrays it was captured with")
        checkpoint.restore_world(self, arrays)
        if rng_state is not None:
            self.rng.bit_generator.state = rng_state

    @classmethod
    def from_checkpoint(cls, path, *, device: str | None = None) -> tuple[World, dict]:
        """The world of a checkpoint file at the frame it was saved (``device``: instead of the one it ran on),
        and the checkpoint's meta."""
        from . import checkpoint
        from .scene import parse_scene

        arrays, meta = checkpoint.read(path)
        w = meta["world"]
        loaded = parse_scene(w["scene_toml"], w["scene_file"])
        world = cls(loaded, device=device or w["device"], fps=w["fps"],
                    fast_math=w["fast_math"] if device is None else None)
        world.restore(arrays, w["rng"])
        return world, meta
