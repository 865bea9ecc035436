"""A render that survives interruption (``warpfly render --checkpoint PATH --checkpoint-every S``, ``--resume``).

The clip is rendered in segments, each a complete output of its own (an MP4 or a PNG folder) in a hidden parts
folder beside the output; after each segment the world's complete state is checkpointed with the list of
finished segments (a segment lasts about ``every_s`` seconds of wall time, from the time per frame measured so
far). ``--resume`` rebuilds the world from the checkpoint and renders the remaining segments. At the end the
segments are joined into the output (MP4: the H.264 streams copied one after the other by ffmpeg's concat
demuxer, no re-encoding; PNG: the frames renumbered into one folder) and the parts folder is removed.

A resumed clip's frames are the frames of an uninterrupted render (the state is restored bit for bit on the
CPU); its MP4 differs only in where the encoder starts a new group of pictures (at each segment).
"""

from __future__ import annotations

import math
import re
import shutil
import tempfile
import time
from pathlib import Path

from .. import outputs
from ..errors import ConfigError
from ..io import check_distinct, strict_json
from ..scene import LoadedScene
from ..world import World, window_length
from .job import Clip, render_job

FIRST_SEGMENT = 10  # frames of the first segment, before the time per frame is known
# Segments are at least this long (the last takes what remains): H.264 segments of one or two frames have no
# B-frame delay, and joining one after a segment with a delay leaves a stall of two frames at the join.
MIN_SEGMENT = 8


PARTS_MARKER = ".warpfly-parts"  # in every parts folder a checkpointed render makes


def make_parts_folder(out: Path) -> Path:
    """A new hidden parts folder beside ``out``, of this run alone (``.NAME.XXXX.parts``): two renders to one
    output never share one."""
    parts = Path(tempfile.mkdtemp(prefix=f".{out.name}.", suffix=".parts", dir=out.parent))
    (parts / PARTS_MARKER).write_text(f"segments of {out.name}, written by warpfly render --checkpoint\n")
    return parts


def parts_folder(job: dict, checkpoint_path=None) -> Path:
    """The parts folder of a render job, checked: the hidden folder of the job's output pattern beside it,
    a real folder holding the marker (a checkpoint never makes warpfly fill, join or remove another folder)."""
    out = Path(job["out"])
    where = f"--resume = {str(checkpoint_path)!r}" if checkpoint_path is not None else "render"
    if "parts" not in job or not isinstance(job["parts"], str):
        raise ConfigError(f"{where}: meta.render.parts: missing (a checkpoint of an older warpfly; render again)")
    parts = Path(job["parts"])
    pattern = re.escape(f".{out.name}.") + r"[A-Za-z0-9_]+\.parts"
    if parts.parent.resolve() != out.parent.resolve() or not re.fullmatch(pattern, parts.name):
        raise ConfigError(f"{where}: meta.render.parts = {str(parts)!r}: not the hidden parts folder of "
                          f"{str(out)!r}")
    if not parts.is_dir() or parts.is_symlink() or not (parts / PARTS_MARKER).is_file():
        raise ConfigError(f"{where}: its parts folder {str(parts)!r} is gone or not warpfly's (cannot resume)")
    return parts


def render_resumable(loaded: LoadedScene, out, *, checkpoint_path, every_s: float, device: str = "cpu",
                     frames: int | None = None, start_frame: int = 0, quiet: bool = False) -> dict:
    """Renders frames ``start_frame`` .. ``start_frame + frames - 1`` of ``loaded`` to ``out`` in segments with a
    checkpoint after each (see the module's docstring); returns the output's sidecar."""
    out = Path(out)
    sink = outputs.sink(out, "render")  # (the output checked before any work)
    r = loaded.scene.render
    total = window_length(loaded.scene, frames, start_frame)
    world = World(loaded, device=device, fps=r.fps)
    parts = make_parts_folder(out)
    job = {"out": str(out.resolve()), "parts": str(parts.resolve()), "start_frame": start_frame, "frames": total,
           "segments": [], "every_s": every_s, "ms_per_frame": None}
    try:
        return _segments(world, loaded, job, sink, Path(checkpoint_path), quiet)
    except BaseException:
        if not job["segments"]:  # no checkpoint points to it: nothing to resume
            shutil.rmtree(parts, ignore_errors=True)
        raise


def resume(checkpoint_path, *, device: str | None = None, quiet: bool = False) -> dict:
    """Continues the render of a :func:`render_resumable` checkpoint; returns the output's sidecar."""
    world, meta = World.from_checkpoint(checkpoint_path, device=device)
    if "render" not in meta:
        raise ConfigError(f"--resume = {str(checkpoint_path)!r}: not a checkpoint of `warpfly render`")
    job = meta["render"]
    out = Path(job["out"])
    if job.get("complete"):
        raise ConfigError(f"--resume = {str(checkpoint_path)!r}: that render is complete (its output {str(out)!r} "
                          "was written)")
    sink = outputs.sink(out, "render")
    check_distinct({"the checkpoint's output": out}, {"--resume": checkpoint_path})
    parts = parts_folder(job, checkpoint_path)
    for seg in job["segments"]:
        where = f"--resume = {str(checkpoint_path)!r}: its finished segment {str(parts / seg['name'])!r}"
        if not outputs.is_kind(seg["name"], sink.kind):
            raise ConfigError(f"{where}: not a segment of {str(out)!r}")
        if not (parts / seg["name"]).exists():
            raise ConfigError(f"{where}: is gone (cannot resume)")
        try:
            got = sink.frames_in(parts / seg["name"])
        except (ValueError, OSError) as err:
            raise ConfigError(f"{where}: damaged ({err}; cannot resume)") from None
        if got != seg["frames"]:
            raise ConfigError(f"{where}: holds {got} frames, the checkpoint says {seg['frames']} (cannot resume)")
        if sink.poster is not None:
            poster = seg["sidecar"].get("poster")
            score = seg["sidecar"].get("poster_score")
            if not isinstance(poster, str) or Path(poster).resolve().parent != parts.resolve() or not Path(poster).is_file():
                raise ConfigError(f"{where}: its poster {poster!r} is not in the parts folder (cannot resume)")
            if not isinstance(score, (int, float)) or isinstance(score, bool) or not math.isfinite(score):
                raise ConfigError(f"{where}: its poster_score {score!r} is not a number (cannot resume)")
        ms = seg["sidecar"].get("ms_per_frame")
        if not isinstance(ms, dict) or not all(isinstance(v, (int, float)) and math.isfinite(v) for v in ms.values()):
            raise ConfigError(f"{where}: its ms_per_frame {ms!r} is not a table of times (cannot resume)")
    return _segments(world, world.loaded, job, sink, Path(checkpoint_path), quiet)


def _segments(world: World, loaded: LoadedScene, job: dict, sink, checkpoint_path: Path, quiet: bool) -> dict:
    parts = Path(job["parts"])
    suffix = outputs.segment_suffix(sink.kind)
    done = sum(s["frames"] for s in job["segments"])
    while done < job["frames"]:
        k0 = job["start_frame"] + done
        if job["ms_per_frame"]:
            m = max(1, math.ceil(1000.0 * job["every_s"] / job["ms_per_frame"]))
        else:
            m = FIRST_SEGMENT
        left = job["frames"] - done
        m = max(m, MIN_SEGMENT)
        if left - m < MIN_SEGMENT:
            m = left
        name = f"segment_{len(job['segments']):04d}{suffix}"
        t0 = time.perf_counter()
        cam_state = job["segments"][-1]["sidecar"].get("camera_state") if job["segments"] else None
        meta = render_job(loaded, parts / name, device=world.device, frames=m, start_frame=k0, world=world,
                          quiet=quiet, camera_state=cam_state)  # (a follow camera goes on where it was)
        job["ms_per_frame"] = 1000.0 * (time.perf_counter() - t0) / m
        job["segments"].append({"name": name, "frames": m, "sidecar": meta})
        done += m
        world.save_checkpoint(checkpoint_path, {"render": job})
    meta = _join(sink, parts, job)
    world.save_checkpoint(checkpoint_path, {"render": job | {"complete": True}})
    return Clip(meta)


def _join(sink, parts: Path, job: dict) -> dict:
    """The segments joined into the output by its ``sink``, and the output's sidecar (the last segment's, with the
    whole clip's frames and the per-stage times averaged over the segments)."""
    segs = [s["sidecar"] for s in job["segments"]]
    poster, best = {}, None
    if sink.poster is not None:  # the poster: the best of the segments' (the first of equals, as in one render)
        best = max(range(len(segs)), key=lambda i: (segs[i]["poster_score"], -i))
        poster = {"poster": str(sink.poster), "poster_frame": segs[best]["poster_frame"],
                  "poster_score": segs[best]["poster_score"]}
    meta = dict(segs[-1]) | poster
    meta |= {"output": str(Path(job["out"])), "frames": job["frames"], "start_frame": job["start_frame"],
             "segments": len(segs),
             # the segments' render time (this run's and those before a resume), the first one's start-up
             "wall_seconds": sum(s.get("wall_seconds", 0.0) for s in segs),
             "startup_seconds": segs[0].get("startup_seconds"),
             "ms_per_frame": {k: sum(s["ms_per_frame"][k] * s["frames"] for s in segs) / job["frames"]
                              for k in segs[-1]["ms_per_frame"]}}
    sink.join([parts / s["name"] for s in job["segments"]], strict_json(meta),
              Path(segs[best]["poster"]).read_bytes() if best is not None else None)
    shutil.rmtree(parts, ignore_errors=True)
    return meta
