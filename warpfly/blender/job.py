"""The render job of ``warpfly render --engine cycles|eevee``: the window simulated into a USD stage in a temporary
folder, the stage made into a Blender scene (:mod:`.stage`), each frame rendered by Blender and handed to
warpfly's frame sink (warpfly.outputs' sink of the output: MP4 or PNG folder), with the sidecar (per-frame times) and the poster
published only when the whole render succeeded."""

from __future__ import annotations

import platform
import tempfile
import time
from importlib.metadata import version
from pathlib import Path

import numpy as np

from .. import signals
from ..errors import ConfigError, OutputError
from ..io import strict_json
from . import ENGINES, SAMPLES, check_engine, import_bpy, quiet_fds

POSTER_RULE = "the frame with the most of the frame's pixels changed by the swarm's motion (the first of equals)"


def _read_png(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB")).copy()


class _Shots:
    """The frames Blender rendered into a sink: time per frame, time handing them over, the poster (by
    :data:`POSTER_RULE`) and when the first was handed over."""

    def __init__(self):
        self.frame_s: list[float] = []
        self.encode_s = 0.0
        self.poster, self.poster_frame, self.poster_score = None, -1, -1.0
        self.t_first = None

    def render(self, bpy, scene, sink, bar, focus, still: Path, log: list, start_frame: int, n_frames: int) -> None:
        previous = None
        for k in range(start_frame, start_frame + n_frames):
            t1 = time.perf_counter()
            scene.frame_set(k)
            if focus is not None:  # (a follow camera's focus moves with its butterfly)
                scene.camera.data.dof.focus_distance = focus[k]
            scene.render.filepath = str(still)
            still.unlink(missing_ok=True)
            with signals.deferred(), quiet_fds(log):  # (a signal is raised between frames, not inside Cycles)
                bpy.ops.render.render(write_still=True)
            if not still.is_file():
                said = [line for line in "".join(log[-1:]).splitlines() if line.strip()][-3:]
                raise OutputError(f"Blender wrote no frame {k}: {' / '.join(said) or 'no message'}")
            image = _read_png(still)
            del log[:-1]  # (what Blender said about this frame is kept until the next)
            t2 = time.perf_counter()
            sink.write(image)
            self.encode_s += time.perf_counter() - t2
            self.frame_s.append(t2 - t1)
            score = 0.0 if previous is None else float(np.mean(np.any(image != previous, axis=2)))
            if score > self.poster_score:
                self.poster, self.poster_frame, self.poster_score = image, k, score
            previous = image
            self.t_first = self.t_first or time.perf_counter()
            bar.update(1)


def render_blender(loaded, out, *, engine: str = "cycles", samples: int | None = None, device: str = "cpu",
                   frames: int | None = None, start_frame: int = 0, world=None, quiet: bool = False,
                   f_stop: float = 0.0, camera_state: dict | None = None, denoise: bool = True) -> dict:
    """Renders ``loaded`` to ``out`` (.mp4 or a PNG folder) with Blender's ``engine`` (cycles or eevee); returns the
    sidecar (a warpfly.render.job.Clip). As warpfly.render.render_job: ``frames`` from ``start_frame`` (the world
    gets there by simulating, or from ``world``: a World or a ReplayWorld), nothing under ``out`` unless the whole
    render succeeds.

    Args:
        samples: samples per pixel (default warpfly.blender.SAMPLES; at least 1; Cycles denoises them).
        device: the simulation's device; ``cuda``: Cycles renders on the GPU too (OptiX, else CUDA), one line
            if it has none.
        f_stop: the camera's f-number for depth of field (0: none), focused on what the camera looks at.
    """
    from ..export import export_usd, require_usd
    from ..progress import Progress
    from ..render.job import Clip, frame_sink
    from ..world import World, window_length
    from .stage import build, check_gpu, focus_track

    t_call = time.perf_counter()
    check_engine(engine)
    out = Path(out)
    sc = loaded.scene
    r = sc.render
    sink = frame_sink(out, r)  # (the output and the encoder checked before any work)
    if f_stop < 0 or not np.isfinite(f_stop):
        raise ConfigError(f"--f-stop = {f_stop}: must be 0 (no depth of field) or a positive f-number")
    require_usd()
    bpy = import_bpy()
    log: list[str] = []
    with quiet_fds(log):
        gpu, gpu_names = check_gpu(bpy, engine) if device.startswith("cuda") else (None, [])
    n_frames = window_length(sc, frames, start_frame)
    samples = max(1, SAMPLES if samples is None else samples)
    with tempfile.TemporaryDirectory(prefix="warpfly-blender-") as tmp:
        tmp = Path(tmp)
        try:
            if world is None:
                world = World(loaded, device=device, fps=r.fps)
            with Progress(n_frames, desc=f"warpfly render ({engine})", quiet=quiet, started=t_call) as bar:
                t0 = time.perf_counter()
                stage = tmp / "stage.usdc"
                summary = export_usd(loaded, stage, frames=n_frames, start_frame=start_frame, world=world,
                                     f_stop=f_stop, camera_state=camera_state)
                t_sim = time.perf_counter() - t0
                with quiet_fds(log):
                    scene = build(bpy, stage, loaded, engine=engine, samples=samples, width=r.width,
                                  height=r.height, frames=(start_frame, start_frame + n_frames - 1), gpu=gpu,
                                  f_stop=f_stop, denoise=denoise)
                focus = focus_track(stage) if f_stop > 0 else None
                t_build = time.perf_counter() - t0 - t_sim
                with sink:  # (opened for the frames; aborted, and the bar closed unfinished, if anything fails)
                    shots = _Shots()
                    shots.render(bpy, scene, sink, bar, focus, tmp / "frame.png", log, start_frame, n_frames)
                    bar.close()
                    t2 = time.perf_counter()
                    sink.finish()
                    shots.encode_s += time.perf_counter() - t2
                    n = max(1, n_frames)
                    meta = {
                        "scene": sc.model_dump(), "scene_file": loaded.where, "output": str(out), "format": sink.kind,
                        "frames": n_frames, "start_frame": start_frame, "width": r.width, "height": r.height,
                        "fps": r.fps, "butterflies": world.n, "flowers": int(len(loaded.flowers["height"])),
                        "seed": sc.population.seed, "device": world.device, "engine": engine,
                        "blender_engine": ENGINES[engine],
                        "render_device": (f"{gpu}: {', '.join(gpu_names)}" if gpu else "CPU") if engine == "cycles"
                        else "Blender's OpenGL context (a GPU's, else Mesa's software rasteriser)",
                        "gl_renderer": f"Blender {bpy.app.version_string} {engine} on "
                                       + (gpu or "CPU" if engine == "cycles" else "OpenGL"),
                        "far_level": "none", "samples": samples, "denoise": denoise and engine == "cycles",
                        "f_stop": f_stop, "shutter_deg": r.shutter_deg, "motion_blur": r.shutter_deg > 0,
                        "drawn_last_frame": None, "simulated_seconds": summary["simulated_seconds"],
                        "camera_state": summary["camera_state"],
                        "versions": {p: version(p) for p in ("warpfly", "warp-lang", "usd-core", "bpy", "numpy")},
                        "python": platform.python_version(),
                        "frame_seconds": shots.frame_s,
                        "ms_per_frame": {"simulation": 1000.0 * t_sim / n, "scene": 1000.0 * t_build / n,
                                         "render": 1000.0 * sum(shots.frame_s) / n,
                                         "encode": 1000.0 * shots.encode_s / n},
                        "startup_seconds": (shots.t_first or time.perf_counter()) - t_call,
                    }
                    meta["wall_seconds"] = time.perf_counter() - t_call
                    if sink.poster is not None:
                        meta |= {"poster": str(sink.poster), "poster_frame": shots.poster_frame,
                                 "poster_score": shots.poster_score, "poster_rule": POSTER_RULE}
                    sink.commit(strict_json(meta), poster=shots.poster if sink.poster is not None else None)
            return Clip(meta)
        finally:
            bpy.ops.wm.read_factory_settings(use_empty=True)  # the stage's images and caches released
