"""A render plan: what is rendered (a window of frames of a world: live, replayed from a trajectory, or resumed
from a checkpoint), where it goes (its output's sink, from warpfly.outputs) and how it runs (in this process, in
resumable segments, as Ray chunks). ``warpfly render`` builds one from its options (:func:`render_plan`, the scene
overrides through the one table :data:`SCENE_OPTIONS`) and executes it (:meth:`RenderPlan.execute`)."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from .errors import ConfigError

__all__ = ["RenderPlan", "SCENE_OPTIONS", "existing", "render_plan", "scene_options"]

# a command's parameter -> (its option, the scene field it sets): every command that overrides a scene field
SCENE_OPTIONS = {
    "encoder": ("--encoder", "render.encoder"), "width": ("--width", "render.width"),
    "height": ("--height", "render.height"), "fps": ("--fps", "render.fps"),
    "seconds": ("--seconds", "render.seconds"), "samples": ("--samples", "render.samples"),
    "far_level": ("--far", "render.far"), "seed": ("--seed", "population.seed"),
    "follow_index": ("--follow", "camera.follow_index"), "camera_mode": ("--camera", "camera.mode"),
    "camera_position": ("--camera-position", "camera.position_cm"), "look_at": ("--look-at", "camera.look_at_cm"),
}


def scene_options(params: dict) -> dict[str, tuple[str, object]]:
    """The options among a command's ``params`` (parameter -> value) that set scene fields: option -> (the
    field, its value as the scene takes it: a list for a triple; None: not given), for warpfly.options."""
    def value(v):
        return (list(v) if v else None) if isinstance(v, tuple) else v

    return {SCENE_OPTIONS[k][0]: (SCENE_OPTIONS[k][1], value(v)) for k, v in params.items() if k in SCENE_OPTIONS}


@dataclass
class RenderPlan:
    """One render, decided before any work: ``execute`` runs it and returns the output's sidecar."""

    loaded: object  # the scene (None: resumed from ``checkpoint``, which holds it)
    out: Path | None  # where: the output (its sink: ``sink``); None: the checkpoint's
    sink: object = None  # the output's warpfly.sinks.Sink, made from the registry (the path checked)
    start_frame: int = 0  # what: frames start_frame .. start_frame + frames - 1
    frames: int | None = None  # None: to the end of the scene's clip (a replay: of the trajectory)
    source: str = "live"  # the world: "live" (simulated), "replay" (``world``, a ReplayWorld) or "checkpoint"
    world: object = None
    run_as: str = "process"  # how: "process", "segments" (checkpointed, resumable) or "chunks" (Ray)
    checkpoint: str | None = None  # segments: the checkpoint written after each, or the one resumed
    every_s: float | None = None  # segments: wall time between checkpoints
    chunks: dict = field(default_factory=dict)  # chunks: chunks, ray_address, workers, gpus_per_chunk
    device: str | None = "cpu"
    blender: dict | None = None  # --engine cycles/eevee: render_blender's engine, samples, f-stop
    quiet: bool = False
    replayed_from: str | None = None

    def execute(self) -> dict:
        common = {"quiet": self.quiet}
        if self.source == "checkpoint":
            from .render.resumable import resume

            return resume(self.checkpoint, device=self.device, **common)
        common |= {"device": self.device, "frames": self.frames, "start_frame": self.start_frame}
        if self.run_as == "chunks":
            from .chunked import render_chunked

            return render_chunked(self.loaded, self.out, blender=self.blender, **self.chunks, **common)
        if self.run_as == "segments":
            from .render.resumable import render_resumable

            return render_resumable(self.loaded, self.out, checkpoint_path=self.checkpoint, every_s=self.every_s,
                                    **common)
        if self.blender is not None:
            from .blender.job import render_blender

            meta = render_blender(self.loaded, self.out, world=self.world, **common, **self.blender)
        else:
            from .render import render_job

            meta = render_job(self.loaded, self.out, world=self.world, **common)
        return meta | {"replayed_from": self.replayed_from} if self.replayed_from is not None else meta


def render_plan(scene, out, params: dict, *, blender: dict | None, every_s: float) -> RenderPlan:
    """The plan of ``warpfly render SCENE --out OUT`` with its other ``params`` (the click parameters, their
    combinations already checked): the output and the checkpoint checked, the scene read with the options'
    overrides (for ``--from``: the trajectory's scene), the device resolved."""
    from . import outputs
    from .io import check_distinct
    from .options import check_option, load_with_options, option_overrides

    p = params
    sink = outputs.sink(out, "render")
    if p["checkpoint_path"] is not None:
        from .checkpoint import check_path

        check_path(p["checkpoint_path"])
    sidecars = {} if sink.poster is None else {"--out's sidecar": Path(out).with_suffix(".json"),
                                               "--out's poster": sink.poster}
    check_distinct({"--out": out, **sidecars, "--checkpoint": p["checkpoint_path"]},
                   {"SCENE": existing(scene), "--from": p["from_path"]})
    given, over = option_overrides(scene_options(p))
    if p["follow_index"] is not None:
        over["camera"].setdefault("mode", "follow")
    plan = RenderPlan(None, Path(out), sink, start_frame=p["start_frame"], frames=p["frames"], blender=blender,
                      quiet=p["quiet"], chunks={k: p[k] for k in ("chunks", "ray_address", "workers", "gpus_per_chunk")})
    if p["from_path"] is not None:
        from .replay import ReplayWorld
        from .trajectory import open_trajectory

        plan.device = _device(p["device"])
        traj = open_trajectory(p["from_path"])
        traj.verify()
        for option, (path, value) in given.items():  # checked alone, blamed as options
            check_option(option, path, value)
        plan.loaded = traj.load_scene(over or None)
        if plan.frames is None:
            plan.frames = traj.frames - plan.start_frame
        if plan.start_frame + plan.frames > traj.frames or plan.frames < 1:
            raise ConfigError(f"--start-frame {plan.start_frame} --frames {plan.frames}: the trajectory "
                              f"{p['from_path']} has {traj.frames} frames")
        plan.world, plan.source, plan.replayed_from = ReplayWorld(traj, plan.loaded, plan.device), "replay", \
            str(p["from_path"])
        return plan
    derived = {}
    if p["butterflies"] is not None:  # (the scale is the scene file's population's)
        from .scene import scale_population

        derived["--butterflies"] = p["butterflies"]
        base = load_with_options(scene, {}, given)
        for key, value in scale_population(base.scene, p["butterflies"], keep_density=not p["keep_world"]).items():
            over[key] = over.get(key, {}) | value
    plan.loaded = load_with_options(scene, over, given, derived)
    plan.device = _device(p["device"])
    if p["chunks"] is not None:
        plan.run_as = "chunks"
    elif p["checkpoint_path"] is not None:
        plan.run_as, plan.checkpoint, plan.every_s = "segments", p["checkpoint_path"], p["checkpoint_every"] or every_s
    return plan


def _device(name):
    """The device resolved (Warp starts here: a refusal before it comes without importing it)."""
    from .runtime import resolve_device

    return resolve_device(name)


def existing(path):
    """An argument that names an existing file or folder (a scene may be a shipped scene's name instead)."""
    return path if path is not None and Path(path).exists() else None
