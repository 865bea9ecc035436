"""The render job of ``warpfly render --engine cycles|eevee``: the window simulated into a USD stage in a temporary
folder, the stage made into a Blender scene (:mod:`.stage`), each frame rendered by Blender and handed to
warpfly's sinks (warpfly.video.FrameSink: MP4 or PNG folder), with the sidecar (per-frame times) and the poster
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
from ..io import atomic_output, strict_json
from . import ENGINES, SAMPLES, check_engine, import_bpy, quiet_fds

POSTER_RULE = "the frame with the most of the frame's pixels changed by the swarm's motion (the first of equals)"


def _read_png(path: Path) -> np.ndarray:
    from PIL import Image

    with Image.open(path) as im:
        return np.asarray(im.convert("RGB")).copy()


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
    from ..render.job import Clip, poster_path
    from ..video import FrameSink, check_encoder, check_output
    from ..world import World, window_length
    from .stage import build, check_gpu, focus_track

    t_call = time.perf_counter()
    check_engine(engine)
    out = Path(out)
    kind = check_output(out)
    sc = loaded.scene
    r = sc.render
    if kind == "mp4":
        check_encoder(r.encoder)
    if f_stop < 0 or not np.isfinite(f_stop):
        raise ConfigError(f"--f-stop = {f_stop}: must be 0 (no depth of field) or a positive f-number")
    require_usd()
    bpy = import_bpy()
    log: list[str] = []
    with quiet_fds(log):
        gpu, gpu_names = check_gpu(bpy, engine) if device.startswith("cuda") else (None, [])
    n_frames = window_length(sc, frames, start_frame)
    samples = max(1, SAMPLES if samples is None else samples)
    sink = bar = None
    with tempfile.TemporaryDirectory(prefix="warpfly-blender-") as tmp:
        tmp = Path(tmp)
        try:
            if world is None:
                world = World(loaded, device=device, fps=r.fps)
            bar = Progress(n_frames, desc=f"warpfly render ({engine})", quiet=quiet, started=t_call)
            t0 = time.perf_counter()
            stage = tmp / "stage.usdc"
            summary = export_usd(loaded, stage, frames=n_frames, start_frame=start_frame, world=world, f_stop=f_stop,
                                 camera_state=camera_state)
            t_sim = time.perf_counter() - t0
            with quiet_fds(log):
                scene = build(bpy, stage, loaded, engine=engine, samples=samples, width=r.width, height=r.height,
                              frames=(start_frame, start_frame + n_frames - 1), gpu=gpu, f_stop=f_stop,
                              denoise=denoise)
            focus = focus_track(stage) if f_stop > 0 else None
            t_build = time.perf_counter() - t0 - t_sim
            sink = FrameSink(out, r.width, r.height, r.fps, crf=r.crf, preset=r.preset, encoder=r.encoder)
            frame_s, encode_s = [], 0.0
            poster, poster_frame, poster_score, previous = None, -1, -1.0, None
            t_first = None
            still = tmp / "frame.png"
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
                encode_s += time.perf_counter() - t2
                frame_s.append(t2 - t1)
                score = 0.0 if previous is None else float(np.mean(np.any(image != previous, axis=2)))
                if score > poster_score:
                    poster, poster_frame, poster_score = image, k, score
                previous = image
                t_first = t_first or time.perf_counter()
                bar.update(1)
            bar.close()
            t2 = time.perf_counter()
            sink.finish()
            encode_s += time.perf_counter() - t2
            n = max(1, n_frames)
            meta = {
                "scene": sc.model_dump(), "scene_file": loaded.where, "output": str(out), "format": kind,
                "frames": n_frames, "start_frame": start_frame, "width": r.width, "height": r.height, "fps": r.fps,
                "butterflies": world.n, "flowers": int(len(loaded.flowers["height"])), "seed": sc.population.seed,
                "device": world.device, "engine": engine, "blender_engine": ENGINES[engine],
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
                "frame_seconds": frame_s,
                "ms_per_frame": {"simulation": 1000.0 * t_sim / n, "scene": 1000.0 * t_build / n,
                                 "render": 1000.0 * sum(frame_s) / n, "encode": 1000.0 * encode_s / n},
                "startup_seconds": (t_first or time.perf_counter()) - t_call,
            }
            meta["wall_seconds"] = time.perf_counter() - t_call
            if kind == "mp4":
                meta |= {"poster": str(poster_path(out)), "poster_frame": poster_frame, "poster_score": poster_score,
                         "poster_rule": POSTER_RULE}
            sink.publish(strict_json(meta))
            if kind == "mp4":
                from PIL import Image

                with atomic_output(poster_path(out)) as p:
                    Image.fromarray(poster).save(p, format="PNG")
            return Clip(meta)
        except BaseException:
            if bar is not None:
                bar.close(complete=False)
            if sink is not None:
                sink.abort()
            raise
        finally:
            bpy.ops.wm.read_factory_settings(use_empty=True)  # the stage's images and caches released
