"""``warpfly render --chunks K``: one clip rendered as K windows of frames by Ray workers, joined without
re-encoding.

One fast simulation pass (no drawing) brings a world to each window's first frame and checkpoints it there
(warpfly.checkpoint: the complete state); each window is then a Ray task that rebuilds its world from that
checkpoint and renders its frames (``render_job(start_frame=..., world=...)``) into a piece of its own. The
pieces come back through Ray's object store (no shared folder is needed on a cluster) and are joined by ffmpeg's
concat demuxer with stream copy (MP4) or renumbered (PNG folder), into the output atomically. On the CPU the
joined clip's frames are those of a single-process render. A worker that dies is retried (Ray ``max_retries``);
an interrupted job leaves no file behind.

GPUs: each task asks Ray for ``gpus_per_chunk`` GPUs; Ray sets the task's CUDA_VISIBLE_DEVICES, so its CUDA device
is ``cuda:0``, and EGL_DEVICE_ID (the GPU pyrender's EGL context is made on) is set to the same GPU.
"""

from __future__ import annotations

import os
import sys
import tempfile
import time
from pathlib import Path

from .errors import ConfigError
from .io import strict_json

MIN_CHUNK_FRAMES = 8  # H.264 pieces shorter than this join with a stall (warpfly.render.resumable)


def windows(start: int, frames: int, chunks: int, min_frames: int = MIN_CHUNK_FRAMES) -> list[tuple[int, int]]:
    """``frames`` frames from ``start`` cut into at most ``chunks`` contiguous windows (first frame, count) of at
    least ``min_frames`` each (fewer windows if the clip is short), as even as can be."""
    k = max(1, min(chunks, frames // min_frames if frames >= min_frames else 1))
    cuts = [start + round(i * frames / k) for i in range(k + 1)]
    return [(a, b - a) for a, b in zip(cuts[:-1], cuts[1:])]


def _render_window(scene_toml: str, where: str, checkpoint: bytes | None, start: int, count: int, suffix: str,
                   device: str, fps: float, camera_state: dict | None = None, tmp_root: str | None = None,
                   blender: dict | None = None) -> dict:
    """One window (a Ray task): the world from the checkpoint (or the scene at frame 0), ``count`` frames from
    ``start`` rendered into a temporary piece named with the output's ``suffix``; returns its files (a file's
    bytes, or a folder's frames by name: :func:`piece_files`), its poster's bytes if it has one, and the sidecar. The
    piece's folder is made in the driver's ``tmp_root`` where this machine has it (a local Ray), so the driver
    removes it even when the worker is killed. ``blender``: render with warpfly.blender (its engine, samples,
    f-stop) instead of pyrender."""
    import ray

    from .runtime import quiet_warp, resolve_device

    quiet_warp()
    gpus = ray.get_gpu_ids() if ray.is_initialized() else []
    if gpus:
        os.environ["EGL_DEVICE_ID"] = str(int(gpus[0]))
    from .render import render_job
    from .scene import parse_scene
    from .world import World

    root = tmp_root if tmp_root is not None and os.path.isdir(tmp_root) else None
    with tempfile.TemporaryDirectory(prefix="warpfly-chunk-", dir=root) as tmp:
        tmp = Path(tmp)
        if checkpoint is not None:
            (tmp / "start.npz").write_bytes(checkpoint)
            world, _ = World.from_checkpoint(tmp / "start.npz", device=resolve_device(device))
            loaded = world.loaded
        else:
            loaded = parse_scene(scene_toml, where)
            world = World(loaded, device=resolve_device(device), fps=fps)
        out = tmp / f"piece{suffix}"
        if blender is not None:
            from .blender.job import render_blender

            meta = render_blender(loaded, out, device=world.device, frames=count, quiet=True, start_frame=start,
                                  world=world, camera_state=camera_state, **blender)
        else:
            meta = render_job(loaded, out, device=world.device, frames=count, quiet=True, start_frame=start,
                              world=world, camera_state=camera_state)
        poster = Path(meta["poster"]).read_bytes() if meta.get("poster") else None
        return {"start": start, "count": count, "files": piece_files(out), "poster": poster, "meta": dict(meta)}


def piece_files(out: Path) -> dict[str, bytes]:
    """A finished piece as bytes: {"": the file} for a file output, {name: bytes} of a folder's frames."""
    if not out.is_dir():
        return {"": out.read_bytes()}
    return {p.name: p.read_bytes() for p in sorted(out.glob("*.png"))}


def _stateful_camera(loaded, world):
    """The scene's camera if it has a state that depends on every frame before (the follow camera), else None."""
    from .render import camera as cm
    from .render.settings import RenderSettings

    s = RenderSettings.from_scene(loaded.scene)
    c = cm.make_camera(s.camera, world, s.clip_seconds)
    return c if hasattr(c, "state_dict") else None


def render_chunked(loaded, out, *, chunks: int, device: str = "cpu", frames: int | None = None, start_frame: int = 0,
                   ray_address: str | None = None, workers: int | None = None, gpus_per_chunk: float = 0.0,
                   max_retries: int = 2, quiet: bool = False, blender: dict | None = None) -> dict:
    """Renders ``loaded`` to ``out`` (.mp4 or PNG folder) in ``chunks`` windows on Ray; returns the sidecar.
    ``blender``: each window rendered by warpfly.blender.job.render_blender with these options."""
    from . import outputs
    from .cluster import check_address, import_ray, ray_session

    ray = import_ray("warpfly render --chunks")
    check_address(ray_address)
    from tqdm import tqdm

    from .render.job import bring_to, camera_state_json, frame_sink
    from .scenedoc import to_toml
    from .world import World, window_length

    out = Path(out)
    sc = loaded.scene
    sink = frame_sink(out, sc.render)  # (the output and the encoder checked before any work)
    if chunks < 1:
        raise ConfigError(f"--chunks = {chunks}: must be at least 1")
    n_frames = window_length(sc, frames, start_frame)
    wins = windows(start_frame, n_frames, chunks)
    t0 = time.perf_counter()
    # the driver's temporary folder: the start checkpoints, and the local workers' pieces (removed from here
    # whatever happens to the workers: a signal takes Ray down with its workers before their cleanup runs)
    with tempfile.TemporaryDirectory(prefix="warpfly-chunks-") as tmp:
        # the one fast pass: a checkpoint at each window's first frame (the first window starts from the scene)
        world = World(loaded, device=device, fps=sc.render.fps)
        cam = _stateful_camera(loaded, world)
        starts, cams = [], []
        for first, _ in wins:
            if first == 0:
                starts.append(None)
                cams.append(None)
                continue
            if cam is not None:  # a follow camera: its springs after the frame before the window
                bring_to(world, cam, first - 1)
                cam.pose(world)
                cams.append(camera_state_json(cam))
            else:
                cams.append(None)
            world.advance_to(first)
            path = Path(tmp) / f"frame{first}.npz"
            world.save_checkpoint(path)
            starts.append(path.read_bytes())
        del world
        t_sim = time.perf_counter() - t0
        with ray_session("warpfly render --chunks", ray_address, workers) as session:
            task = ray.remote(num_cpus=1, num_gpus=gpus_per_chunk, max_retries=max_retries,
                              retry_exceptions=False)(_render_window)
            text = to_toml(sc)
            refs = [task.remote(text, loaded.where, ray.put(ck) if ck is not None else None, first, count,
                                outputs.segment_suffix(sink.kind), device, sc.render.fps, cs, tmp, blender)
                    for (first, count), ck, cs in zip(wins, starts, cams)]
            bar = tqdm(total=len(refs), unit="chunk", desc="warpfly render", disable=quiet or not sys.stderr.isatty())
            pieces = {}
            try:
                for _, piece in session.as_completed(refs):
                    pieces[piece["start"]] = piece
                    bar.update(1)
            finally:
                bar.close()
    t_render = time.perf_counter() - t0 - t_sim
    ordered = [pieces[first] for first, _ in wins]
    meta = dict(ordered[0]["meta"])
    best = None
    if sink.poster is not None:  # the poster: the best of the pieces' (the first of equals, as in one render)
        best = max(ordered, key=lambda p: (p["meta"]["poster_score"], -p["start"]))
        meta |= {"poster": str(sink.poster), "poster_frame": best["meta"]["poster_frame"],
                 "poster_score": best["meta"]["poster_score"]}
    # where one render ends: the last window's camera and what its last frame drew (not the first window's)
    meta["camera_state"] = ordered[-1]["meta"].get("camera_state")
    meta["drawn_last_frame"] = ordered[-1]["meta"]["drawn_last_frame"]
    meta.update({"output": str(out), "frames": n_frames, "start_frame": start_frame, "chunks": [
        {"start_frame": p["start"], "frames": p["count"], "ms_per_frame": p["meta"]["ms_per_frame"]} for p in ordered],
        "chunked": {"windows": len(wins), "workers": workers, "ray_address": ray_address,
                    "checkpoint_pass_s": t_sim, "render_s": t_render},
        "simulated_seconds": ordered[-1]["meta"]["simulated_seconds"]})
    meta["wall_seconds"] = time.perf_counter() - t0  # this call's up to the join (the first window's was there)
    _join(ordered, sink, strict_json(meta), best["poster"] if best is not None else None)
    from .render.job import Clip

    return Clip(meta)  # (a notebook shows the video)


def _join(pieces: list[dict], sink, sidecar: str | None = None, poster: bytes | None = None) -> None:
    """The pieces, in order, into the output by its ``sink``'s join (warpfly.video.join_segments: MP4s joined by
    stream copy, PNG frames renumbered into a new folder), with the ``sidecar`` text and the ``poster``."""
    from . import outputs

    out = sink.path
    with tempfile.TemporaryDirectory(prefix=f".{out.name}.", dir=out.parent) as tmp:
        paths = []
        for i, p in enumerate(pieces):
            paths.append(Path(tmp) / f"piece{i:04d}{outputs.segment_suffix(sink.kind)}")
            if "" in p["files"]:
                paths[-1].write_bytes(p["files"][""])
                continue
            paths[-1].mkdir()
            for name, data in p["files"].items():
                (paths[-1] / name).write_bytes(data)
        sink.join(paths, sidecar, poster)
