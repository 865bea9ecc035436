"""The render job (``warpfly render``): a scene simulated and drawn frame by frame into an MP4 or a PNG folder,
each stage timed, with a JSON sidecar that says how the frames were made."""

from __future__ import annotations

import json
import platform
import sys
import time
from dataclasses import dataclass
from importlib.metadata import version
from pathlib import Path

import warp as wp
from tqdm import tqdm

from ..io import atomic_output
from ..scene import Camera, LoadedScene
from ..video import FrameSink, check_output
from ..world import World, window_length
from .renderer import SceneRenderer
from .settings import RenderSettings

VERSIONS = ("warpfly", "warp-lang", "pyrender-maintained", "trimesh", "PyOpenGL", "imageio-ffmpeg", "numpy")


@dataclass
class RenderTimes:
    """Wall time per stage, summed over the frames [s]."""

    simulation: float = 0.0
    poses: float = 0.0
    draw: float = 0.0  # drawing, up to the finished frame
    splat: float = 0.0  # the far level rasterised by kernels/splat.py into the frame (far = "splat")
    readback: float = 0.0  # colour (and for the splat, depth) buffer read, and the frame to the host
    encode: float = 0.0  # waiting for the encoder (it runs on its own thread, overlapping the next frames)
    frames: int = 0

    def per_frame_ms(self) -> dict[str, float]:
        n = max(self.frames, 1)
        return {k: 1000.0 * getattr(self, k) / n for k in ("simulation", "poses", "draw", "splat", "readback",
                                                            "encode")}

    def frame(self, world: World, renderer: SceneRenderer, sink, step: bool = True) -> None:
        """One video frame, each stage timed: simulate (unless ``step`` is False: the first frame shows the
        initial state), pose upload, draw, read-back, hand to the encoder. The device is synchronised after the
        simulation and the upload, so GPU work is counted in the stage that launched it."""
        dev = world.device
        t0 = time.perf_counter()
        if step:
            world.step_frame()
            wp.synchronize_device(dev)
        t1 = time.perf_counter()
        renderer.upload_poses()
        wp.synchronize_device(dev)
        t2 = time.perf_counter()
        rb0, sp0 = renderer.readback_s, renderer.splat_s
        color, _ = renderer.draw(upload=False, color_only=True)
        t3 = time.perf_counter()
        sink.write(color)
        t4 = time.perf_counter()
        rb, sp = renderer.readback_s - rb0, renderer.splat_s - sp0
        self.simulation += t1 - t0
        self.poses += t2 - t1
        self.draw += t3 - t2 - rb - sp
        self.splat += sp
        self.readback += rb
        self.encode += t4 - t3
        self.frames += 1


def render_job(loaded: LoadedScene, out, *, device: str = "cpu", frames: int | None = None, quiet: bool = False,
               camera: Camera | None = None, start_frame: int = 0, world=None) -> dict:
    """Renders a validated scene to ``out`` (.mp4 or a PNG folder) with a JSON sidecar; returns the sidecar.

    Args:
        loaded: the scene.
        out: a .mp4 path or a folder (PNG sequence).
        device: simulation device.
        frames: number of frames (default: the scene's seconds x fps).
        quiet: no progress bar.
        camera: instead of the scene's camera.
        start_frame: the first frame drawn is frame ``start_frame`` of the clip (frame 0 shows the initial state);
            the world gets there by simulating (or from wherever ``world`` is: e.g. a checkpoint at an earlier frame).
        world: the world to draw (a :class:`World` at a frame <= ``start_frame``, or a
            :class:`warpfly.replay.ReplayWorld`); default: a new world of ``loaded``.

    Nothing appears under ``out`` unless the whole render succeeds.
    """
    out = Path(out)
    kind = check_output(out)
    r = loaded.scene.render
    n_frames = window_length(loaded.scene, frames, start_frame)
    if world is None:
        world = World(loaded, device=device, fps=r.fps)
    world.advance_to(start_frame)
    renderer = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, camera=camera))
    sink = FrameSink(out, r.width, r.height, r.fps, crf=r.crf, preset=r.preset)
    times = RenderTimes()
    bar = tqdm(total=n_frames, unit="frame", disable=quiet or not sys.stderr.isatty(), desc="warpfly render")
    try:
        for k in range(n_frames):
            times.frame(world, renderer, sink, step=k > 0)
            bar.update(1)
        bar.close()
        t0 = time.perf_counter()
        sink.commit()  # the encoder's last frames
        times.encode += time.perf_counter() - t0
        meta = sidecar(loaded, out, kind, n_frames, world, renderer, times) | {"start_frame": start_frame}
        side = out.with_suffix(".json") if kind == "mp4" else out / "render.json"
        with atomic_output(side) as tmp:
            tmp.write_text(json.dumps(meta, indent=2))
        return meta
    except BaseException:
        bar.close()
        sink.abort()
        raise
    finally:
        renderer.close()


def sidecar(loaded: LoadedScene, out: Path, kind: str, n_frames: int, world: World, renderer: SceneRenderer,
            times: RenderTimes) -> dict:
    """What a render made and how: the scene, the output, the device and GL paths taken, the per-stage times."""
    sc, r = loaded.scene, loaded.scene.render
    paths = renderer.paths()
    return {
        "scene": sc.model_dump(),
        "scene_file": loaded.where,
        "output": str(out),
        "format": kind,
        "frames": n_frames,
        "width": r.width,
        "height": r.height,
        "fps": r.fps,
        "butterflies": world.n,
        "flowers": int(len(loaded.flowers["height"])),
        "seed": sc.population.seed,
        "device": world.device,
        "fast_math": world.swarm.fast_math,
        "gl_renderer": paths["gl_renderer"],
        "pose_upload": paths["pose_upload"],
        "pose_upload_note": paths["pose_upload_note"],
        "far_level": renderer.far,
        "frame_readback": paths["frame_readback"],
        "detail": renderer.settings.detail,
        "samples": renderer.settings.samples,
        "drawn_last_frame": renderer.drawn(),
        "simulated_seconds": world.time,
        "substeps_per_frame": world.substeps_per_frame,
        "versions": {p: version(p) for p in VERSIONS},
        "python": platform.python_version(),
        "ms_per_frame": times.per_frame_ms(),
    }
