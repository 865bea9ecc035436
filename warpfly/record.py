"""``warpfly simulate``: a run recorded frame by frame into a streamed trajectory, with checkpoints to resume it.

A run is a :class:`SceneRun` (a scene's :class:`~warpfly.world.World`, behaviours included) or a
:class:`SpeciesRun` (a species mix in level manual flight from random positions). :func:`record` writes its
frames 0..F (frame 0 the initial state) with a :class:`~warpfly.trajectory.TrajectoryWriter`; with a checkpoint
path it saves the complete state every so many seconds of wall time (and at the end), with the writer's cursor,
so :func:`resume` continues an interrupted run into the same output, bit-identical on the CPU.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from . import checkpoint
from .errors import ConfigError
from .trajectory import BEHAVIOUR_FIELDS, FRAME_FIELDS, TrajectoryWriter, flower_arrays, frame_values, versions

__all__ = ["SceneRun", "SpeciesRun", "load_run", "record", "resume"]


class SceneRun:
    """A scene's world, one recorded frame per :meth:`step`."""

    kind = "scene"

    def __init__(self, world):
        self.world = world

    @classmethod
    def from_scene(cls, loaded, *, device: str, fps: float | None = None) -> SceneRun:
        from .world import World

        return cls(World(loaded, device=device, fps=fps))

    @property
    def swarm(self):
        return self.world.swarm

    @property
    def frame(self) -> int:
        return self.world.frame

    def step(self) -> None:
        self.world.step_frame()

    def values(self) -> dict:
        return frame_values(self.world.swarm, self.world.behaviour)

    def fields(self) -> dict:
        return FRAME_FIELDS | (BEHAVIOUR_FIELDS if self.world.behaviour is not None else {})

    def static(self) -> dict:
        return {"species_id": self.swarm.species_id_np.astype(np.int32)} | flower_arrays(self.world.flowers)

    def attrs(self) -> dict:
        from .scenedoc import to_toml

        w, sc = self.world, self.world.scene
        return {"scene_toml": to_toml(sc), "scene_file": w.loaded.where, "scene_name": sc.name,
                "species": w.species_names, "seed": sc.population.seed, "dt_s": w.swarm.dt, "fps": w.fps,
                "substeps_per_frame": w.substeps_per_frame, "device": w.device, "fast_math": w.swarm.fast_math,
                "coefficients": w.swarm.coefficients.name, "versions": versions()}

    def save(self, path, meta: dict) -> None:
        self.world.save_checkpoint(path, {"run": {"kind": self.kind}} | meta)

    @classmethod
    def load(cls, path, device: str | None = None) -> tuple[SceneRun, dict]:
        from .world import World

        world, meta = World.from_checkpoint(path, device=device)
        return cls(world), meta


class SpeciesRun:
    """A species mix in level manual flight from random positions (``simulate --species``): the swarm advances
    ``per_frame`` substeps per recorded frame."""

    kind = "species"

    def __init__(self, pairs: list[tuple[str, int]], *, seed: int, coefficients: str, fps: float, device: str):
        from .kernels.types import SUBSTEPS_PER_SECOND
        from .species import get_species
        from .swarm import Swarm

        self.pairs, self.seed, self.fps = [(str(a), int(b)) for a, b in pairs], int(seed), float(fps)
        self.coefficient_name = coefficients
        species = [get_species(name) for name, _ in self.pairs]
        sid = np.concatenate([np.full(k, i) for i, (_, k) in enumerate(self.pairs)])
        rng = np.random.default_rng(self.seed)
        n = sid.size
        pos = np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), rng.uniform(80, 120, n)])
        self.swarm = Swarm(species, sid, pos, yaw_deg=rng.uniform(-180, 180, n), phase=rng.uniform(0, 1, n),
                           coefficients=coefficients, device=device)
        self.per_frame = max(1, round(SUBSTEPS_PER_SECOND / self.fps))
        self.frame = 0

    def step(self) -> None:
        self.swarm.advance(self.per_frame)
        self.frame += 1

    def values(self) -> dict:
        return frame_values(self.swarm)

    def fields(self) -> dict:
        return dict(FRAME_FIELDS)

    def static(self) -> dict:
        return {"species_id": self.swarm.species_id_np.astype(np.int32)} | flower_arrays(
            {"xy": np.zeros((0, 2)), "height": np.zeros(0), "kind": np.zeros(0, int), "color": np.zeros((0, 3)),
             "capacity": np.zeros(0, int), "head_radius": np.zeros(0)})

    def spec(self) -> dict:
        return {"kind": self.kind, "mix": self.pairs, "seed": self.seed, "coefficients": self.coefficient_name,
                "fps": self.fps, "device": self.swarm.device}

    def attrs(self) -> dict:
        sw = self.swarm
        return {"species": [name for name, _ in self.pairs], "seed": self.seed, "dt_s": sw.dt, "fps": self.fps,
                "substeps_per_frame": self.per_frame, "device": sw.device, "fast_math": sw.fast_math,
                "coefficients": sw.coefficients.name, "versions": versions()}

    def save(self, path, meta: dict) -> None:
        arrays = checkpoint.swarm_arrays(self.swarm)
        arrays["run.frame"] = np.asarray(self.frame, dtype=np.int64)
        checkpoint.write(path, arrays, {"run": self.spec()} | meta)

    @classmethod
    def load(cls, path, device: str | None = None) -> tuple[SpeciesRun, dict]:
        from .species import get_species

        arrays, meta = checkpoint.read(path)
        s = meta["run"]
        for name, _ in s["mix"]:
            try:
                get_species(name)
            except ConfigError as err:
                checkpoint.refuse(arrays, "meta.run.mix", str(err))
        if device is None:
            device = checkpoint.stored_device(path, "run.device", s["device"])
        from .coefficients import get_coefficients

        try:
            get_coefficients(s["coefficients"])
        except ConfigError as err:
            checkpoint.refuse(arrays, "meta.run.coefficients", str(err))
        run = cls(s["mix"], seed=s["seed"], coefficients=s["coefficients"], fps=s["fps"], device=device or s["device"])
        checkpoint.check_swarm(run.swarm, arrays)
        frame = int(arrays["run.frame"])
        if int(arrays["swarm.steps"]) != frame * run.per_frame:
            checkpoint.refuse(arrays, "swarm.steps", f"= {int(arrays['swarm.steps'])}: frame {frame} at "
                                                     f"{run.per_frame} substeps a frame is {frame * run.per_frame}")
        checkpoint.restore_swarm(run.swarm, arrays, checked=True)
        run.frame = frame
        return run, meta


def load_run(path, device: str | None = None):
    """The run of a checkpoint written by :func:`record` and its meta, every part of it validated."""
    meta = checkpoint.read_meta(path)
    if "record" not in meta or "run" not in meta:
        raise ConfigError(f"--resume = {str(path)!r}: not a checkpoint of `warpfly simulate`")
    if meta["run"]["kind"] == "scene":
        if device is None:
            checkpoint.stored_device(path, "world.device", meta["world"]["device"])
        return SceneRun.load(path, device)
    return SpeciesRun.load(path, device)


def record(run, out, frames: int, *, checkpoint_path=None, every_s: float | None = None, progress=None,
           cursor: dict | None = None):
    """Records frames 0..``frames`` of ``run`` into the trajectory ``out`` (.zarr or .npz), streamed; returns its
    path. With ``checkpoint_path``: the complete state is saved every ``every_s`` seconds of wall time and at
    the end; an interrupted run then keeps its partial output (hidden, beside ``out``) for :func:`resume`.
    ``cursor``: continue a partial output (from a checkpoint)."""
    n = run.swarm.n
    writer = TrajectoryWriter(out, n=n, frames=frames + 1, fields=run.fields(), static=run.static(),
                              attrs=run.attrs(), resume=cursor).open()  # (a cursor's partial output checked first)
    clock = checkpoint.Periodic(every_s)
    saved = cursor is not None

    where = str(Path(out).resolve())  # a resume from another folder writes the same output

    def save(complete: bool) -> None:
        run.save(checkpoint_path, {"record": {"out": where, "frames": frames, "cursor": writer.cursor(),
                                              "complete": complete, "every_s": every_s}})

    try:
        if writer.written == 0:
            writer.write(run.values(), run.swarm.time)
        while run.frame < frames:
            run.step()
            writer.write(run.values(), run.swarm.time)
            if progress is not None:
                progress(1)
            if checkpoint_path is not None and clock.due():
                save(False)
                saved = True
        path = writer.commit()
    except BaseException:
        if checkpoint_path is not None and saved:
            writer.keep()
        else:
            writer.abort()
        raise
    if checkpoint_path is not None:
        run.save(checkpoint_path, {"record": {"out": where, "frames": frames, "cursor": None, "complete": True,
                                              "every_s": every_s}})
    return path


def resume(path, *, device: str | None = None, progress=None, every_s: float | None = None):
    """Continues the run of a :func:`record` checkpoint into its output; returns (run, output path)."""
    run, meta = load_run(path, device)
    rec = meta["record"]
    if rec["complete"]:
        raise ConfigError(f"--resume = {str(path)!r}: that run is complete (its output {rec['out']!r} was written)")
    cur = rec["cursor"]
    if run.frame + 1 != int(cur["frames"]):
        raise ConfigError(f"--resume = {str(path)!r}: its state (frame {run.frame}) and its output "
                          f"({cur['frames']} frames) disagree")
    every = every_s if every_s is not None else rec["every_s"]
    out = record(run, rec["out"], rec["frames"], checkpoint_path=path, every_s=every, progress=progress,
                 cursor=cur | {"label": f"--resume = {str(path)!r}"})
    return run, out
