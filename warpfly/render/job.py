"""The render job (``warpfly render``): a scene simulated and drawn frame by frame into an MP4 or a PNG folder,
each stage timed, with a JSON sidecar that says how the frames were made and (for an MP4) a poster frame PNG
beside it; and the preview (``warpfly render --preview``): a contact sheet of evenly spaced frames."""

from __future__ import annotations

import math
import platform
import time
from dataclasses import dataclass, field, replace
from importlib.metadata import version
from pathlib import Path

import numpy as np
import warp as wp

from .. import outputs
from ..io import atomic_output, strict_json
from ..progress import Progress
from ..runtime import sync_stream
from ..scene import Camera, LoadedScene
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
    _side: object = field(default=None, repr=False, compare=False)  # overlapped(): the simulation's CUDA stream

    def per_frame_ms(self) -> dict[str, float]:
        n = max(self.frames, 1)
        return {k: 1000.0 * getattr(self, k) / n for k in ("simulation", "poses", "draw", "splat", "readback",
                                                            "encode")}

    def frame(self, world: World, renderer: SceneRenderer, sink, step: bool = True):
        """One video frame, each stage timed: simulate (unless ``step`` is False: the first frame shows the
        initial state), pose upload, draw, read-back, hand to the encoder; returns the frame. The device is
        synchronised after the simulation and the upload, so GPU work is counted in the stage that launched it."""
        dev = world.device
        t0 = time.perf_counter()
        if step:
            world.step_frame()
            wp.synchronize_device(dev)
        t1 = time.perf_counter()
        renderer.upload_poses()
        wp.synchronize_device(dev)
        t2 = time.perf_counter()
        color = self._draw_and_hand_over(renderer, sink)
        self.simulation += t1 - t0
        self.poses += t2 - t1
        return color

    def _draw_and_hand_over(self, renderer: SceneRenderer, sink):
        """Draws the posed frame, reads it back and gives it to the encoder, timing those stages."""
        t0 = time.perf_counter()
        rb0, sp0 = renderer.readback_s, renderer.splat_s
        color, _ = renderer.draw(upload=False, color_only=True)
        t1 = time.perf_counter()
        sink.write(color)
        rb, sp = renderer.readback_s - rb0, renderer.splat_s - sp0
        self.draw += t1 - t0 - rb - sp
        self.splat += sp
        self.readback += rb
        self.encode += time.perf_counter() - t1
        self.frames += 1
        return color

    def overlapped(self, world: World, renderer: SceneRenderer, sink, step_next: bool = True):
        """One video frame of the current state with the next frame's simulation behind its drawing: the pose
        upload (which also takes the splatted level's copy of the state: SceneRenderer.hold_state), then, unless
        ``step_next`` is False (the clip's last frame), the world's next frame queued (on CUDA on a stream of its
        own, after the upload), this frame drawn, read back and handed to the encoder, and the next frame waited
        for and checked for blow-up (before anything draws it). Returns the frame: the frames :meth:`frame` gives
        when it steps before each draw (the CPU does the same work, in this order). ``simulation`` counts the time
        spent queueing the next frame and waiting for it after the encoder took this one."""
        dev = wp.get_device(world.device)
        renderer.hold_state()
        t0 = time.perf_counter()
        renderer.upload_poses()
        sync_stream(dev)
        t1 = time.perf_counter()
        if step_next:
            if dev.is_cuda:
                if self._side is None:
                    self._side = wp.Stream(dev)
                with wp.ScopedStream(self._side):  # (waits for this frame's upload first)
                    world.launch_frame()
            else:
                world.launch_frame()
        t2 = time.perf_counter()
        color = self._draw_and_hand_over(renderer, sink)
        t3 = time.perf_counter()
        if step_next:
            if dev.is_cuda:
                dev.stream.wait_stream(self._side)  # the blow-up check reads what the side stream wrote
            world.finish_frame()
        self.simulation += (t2 - t1) + (time.perf_counter() - t3)
        self.poses += t1 - t0
        return color


class Poster:
    """Keeps the frame with the most butterflies drawn at the near levels (the first of equals): the clip's
    poster. Costs a frame's copy when a better one comes."""

    def __init__(self):
        self.image: np.ndarray | None = None
        self.frame, self.score = -1, -1

    def offer(self, k: int, image: np.ndarray, drawn: dict) -> None:
        b = drawn["butterflies"]
        score = 4 * b["high"] + b["low"]
        if score > self.score:
            self.image, self.frame, self.score = image.copy(), k, score


def bring_to(world, cam, frame: int, camera_state: dict | None = None) -> None:
    """Steps ``world`` to ``frame`` (simulating, drawing nothing). A camera with a state (the follow camera's
    springs) starts from ``camera_state`` if given, else it sees each frame on the way, so that it is where one
    render from the world's frame would have it."""
    if not hasattr(cam, "state_dict"):
        world.advance_to(frame)
        return
    if camera_state is not None:
        cam.load_state_dict(camera_state)
        world.advance_to(frame)
        return
    if world.frame < frame:
        cam.pose(world)
        while world.frame < frame:
            world.step_frame()
            cam.pose(world)


def camera_state_json(cam) -> dict | None:
    """A camera's state (:meth:`FollowCamera.state_dict`) as JSON (None for the cameras without one)."""
    st = cam.state_dict() if hasattr(cam, "state_dict") else None
    return None if st is None else {k: (float(v) if k == "t" else [float(x) for x in v]) for k, v in st.items()}


INLINE_MAX_BYTES = 64 << 20  # a notebook shows an MP4 inline up to this size (base64 in the page), else its poster


class Clip(dict):
    """A render's sidecar (a dict, as :func:`render_job` always returned) that a notebook shows inline: the MP4
    itself as a ``<video>`` (its poster frame instead when the file is over :data:`INLINE_MAX_BYTES`), or the last
    frame of a PNG folder."""

    def _repr_html_(self) -> str:
        import base64
        import html

        out = Path(self["output"])
        if out.suffix.lower() == ".mp4" and out.is_file() and out.stat().st_size <= INLINE_MAX_BYTES:
            data = base64.b64encode(out.read_bytes()).decode("ascii")
            w, h = self.get("width", ""), self.get("height", "")
            return (f'<video controls loop width="{w}" height="{h}" title="{html.escape(out.name)}">'
                    f'<source src="data:video/mp4;base64,{data}" type="video/mp4"></video>')
        still = Path(self["poster"]) if self.get("poster") else None
        if still is None or not still.is_file():
            frames = sorted(out.glob("frame_*.png")) if out.is_dir() else []
            still = frames[-1] if frames else None
        if still is None:
            return f"<pre>{html.escape(str(out))}: {self.get('frames', '?')} frames</pre>"
        data = base64.b64encode(still.read_bytes()).decode("ascii")
        return f'<img src="data:image/png;base64,{data}" title="{html.escape(out.name)}">'


def preview_path(out: Path) -> Path:
    """The contact sheet of ``render --preview``: ``clip.mp4`` -> ``clip-preview.png``, a folder -> in it."""
    out = Path(out)
    if out.suffix.lower() == ".mp4":
        return out.with_name(out.stem + "-preview.png")
    return out / "preview.png"


def render_job(loaded: LoadedScene, out, *, device: str = "cpu", frames: int | None = None, quiet: bool = False,
               camera: Camera | None = None, start_frame: int = 0, world=None, camera_state: dict | None = None) -> Clip:
    """Renders a validated scene to ``out`` (.mp4 or a PNG folder) with a JSON sidecar; returns the sidecar (a
    :class:`Clip`: in a notebook it shows the video inline).

    Args:
        loaded: the scene.
        out: a .mp4 path or a folder (PNG sequence).
        device: simulation device.
        frames: number of frames (default: the scene's seconds x fps).
        quiet: no progress (else on stderr: a bar on a terminal, a line every few seconds elsewhere, and how
            long the render takes when its first frames say it passes a minute: warpfly.progress).
        camera: instead of the scene's camera.
        start_frame: the first frame drawn is frame ``start_frame`` of the clip (frame 0 shows the initial state);
            the world gets there by simulating (or from wherever ``world`` is: e.g. a checkpoint at an earlier frame).
        world: the world to draw (a :class:`World` at a frame <= ``start_frame``, or a
            :class:`warpfly.replay.ReplayWorld`); default: a new world of ``loaded``.
        camera_state: a follow camera's springs after frame ``start_frame - 1`` (the sidecar's ``camera_state`` of
            the window before, as warpfly.chunked computes it); without it a follow camera starting after the world's
            frame sees every frame on the way (as in one render from the world's frame).

    Nothing appears under ``out`` unless the whole render succeeds. The sidecar's ``wall_seconds`` is the call's
    wall time, ``startup_seconds`` the part of it before the first frame was handed to the encoder (the world and
    GL set-up, Warp's kernels and the shaders loaded or compiled, the first frame drawn; with ``start_frame`` the
    simulation up to it).
    """
    t_call = time.perf_counter()
    out = Path(out)
    r = loaded.scene.render
    sink = frame_sink(out, r)  # (the output and the encoder checked before any work)
    n_frames = window_length(loaded.scene, frames, start_frame)
    if world is None:
        world = World(loaded, device=device, fps=r.fps)
    renderer = SceneRenderer(world, RenderSettings.from_scene(loaded.scene, camera=camera))
    try:
        bring_to(world, renderer.camera, start_frame, camera_state)
        with sink, Progress(n_frames, desc="warpfly render", quiet=quiet, started=t_call) as bar:
            times = RenderTimes()
            poster = Poster()
            t_first = None
            for k in range(n_frames):
                frame = times.overlapped(world, renderer, sink, step_next=k + 1 < n_frames)
                poster.offer(k, frame, renderer.drawn())
                t_first = t_first or time.perf_counter()
                bar.update(1)
            bar.close()
            t0 = time.perf_counter()
            sink.finish()  # the encoder's last frames, its exit status and the finished file checked
            times.encode += time.perf_counter() - t0
            meta = sidecar(loaded, out, sink.kind, n_frames, world, renderer, times) | {"start_frame": start_frame}
            meta["camera_state"] = camera_state_json(renderer.camera)
            meta["startup_seconds"] = t_first - t_call
            meta["wall_seconds"] = time.perf_counter() - t_call  # (the poster's PNG, written after, is not counted)
            if sink.poster is not None:
                meta |= {"poster": str(sink.poster), "poster_frame": start_frame + poster.frame,
                         "poster_score": poster.score}
            # the output and its sidecar replace what was there only now, then the poster
            sink.commit(strict_json(meta), poster=poster.image if sink.poster is not None else None)
        return Clip(meta)
    finally:
        renderer.close()


def frame_sink(out: Path, r):
    """The sink of a render's frames (warpfly.outputs: an MP4 or a PNG folder) at the scene's ``render`` size,
    rate and encoding, made (its path and encoder checked), not opened."""
    return outputs.sink(out, "render", width=r.width, height=r.height, fps=r.fps, crf=r.crf, preset=r.preset,
                        encoder=r.encoder)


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
        "shadows": renderer.settings.shadows,
        "shutter_deg": r.shutter_deg,
        "blur_poses": renderer.copies,
        "wing_poses": {"low": renderer.wing_copies[0], "high": renderer.wing_copies[1],
                       "gap_px": renderer.settings.blur_gap_px if renderer.copies > 1 else None},
        "drawn_last_frame": renderer.drawn(),
        "simulated_seconds": world.time,
        "substeps_per_frame": world.substeps_per_frame,
        "versions": {p: version(p) for p in VERSIONS},
        "python": platform.python_version(),
        "ms_per_frame": times.per_frame_ms(),
    }


def render_preview(loaded: LoadedScene, out, *, device: str = "cpu", tiles: int = 12, scale: float = 1 / 3,
                   frames: int | None = None, camera: Camera | None = None) -> dict:
    """A contact sheet of the clip ``render_job`` would make: ``tiles`` evenly spaced frames (the first and the
    last among them) at ``scale`` of the frame size, in a grid with their times, as one PNG at ``out``. The whole
    clip is simulated (and a follow camera moved every frame); only the tiles are drawn. Returns
    {"output", "frames": the frame indices, "seconds"}."""
    from PIL import Image, ImageDraw

    out = Path(out)
    r = loaded.scene.render
    n_frames = frames if frames is not None else max(1, round(r.seconds * r.fps))
    tiles = max(1, min(tiles, n_frames))
    picks = sorted({round(k * (n_frames - 1) / max(tiles - 1, 1)) for k in range(tiles)})
    settings = RenderSettings.from_scene(loaded.scene, camera=camera)
    w, h = (max(16, 2 * round(scale * v / 2)) for v in (settings.width, settings.height))
    t0 = time.perf_counter()
    world = World(loaded, device=device, fps=r.fps)
    renderer = SceneRenderer(world, replace(settings, width=w, height=h))
    cols = min(4, math.ceil(math.sqrt(len(picks))))
    rows = -(-len(picks) // cols)
    sheet = Image.new("RGB", (cols * w, rows * h), (0, 0, 0))
    draw = ImageDraw.Draw(sheet)
    try:
        todo = iter(picks)
        nxt = next(todo)
        for k in range(n_frames):
            if k:
                world.step_frame()
            if k != nxt:
                renderer.camera.pose(world)  # (a follow camera's springs see every frame)
                continue
            image, _ = renderer.draw(color_only=True)
            i = picks.index(k)
            x, y = (i % cols) * w, (i // cols) * h
            sheet.paste(Image.fromarray(image), (x, y))
            draw.text((x + 4, y + 3), f"{k / r.fps:.1f} s", fill=(255, 255, 255))
            nxt = next(todo, None)
            if nxt is None:
                break
    finally:
        renderer.close()
    with atomic_output(out) as tmp:
        sheet.save(tmp, format="PNG")
    return {"output": str(out), "frames": picks, "seconds": time.perf_counter() - t0}
