"""The size guard: before a run starts, an estimate of the memory it needs (on the device and on the host), of
its output's size and of its time, from the population, the flowers and the frame count. A run that cannot fit
the machine's free memory or the output folder's free disk space is refused (one line saying what it needs,
what there is, and what to change); a long one is announced with its expected duration.

The memory is counted from the arrays warpfly allocates per butterfly (the kernels' structs, read from
kernels/types.py, so a field added there is counted) and per recorded frame (warpfly.trajectory); the time from
throughputs measured on this project's machines (BENCHMARKS.md) and is rough: a run takes about that long.
"""

from __future__ import annotations

import math
import os
import shutil
import sys
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from .errors import ConfigError

GIB = 2.0**30
# per butterfly besides the structs: neighbour grid (keys, ids, sort scratch), its control point, a render's
# instance matrices (3 levels x 3 parts x 4x4 float32, in a staging array and in GL's buffer)
GRID_BYTES = 32
CONTROL_POINT_BYTES = 16
RENDER_BYTES = 2 * 3 * 3 * 64
FLOWER_BYTES = 96  # a flower's arrays on the device (head, radius, stem, colour, capacity, occupancy, grid)


def _record_bytes() -> dict[str, int]:
    """A recorded frame's bytes per butterfly: warpfly.trajectory.FRAME_FIELDS and, for a scene, its
    BEHAVIOUR_FIELDS (tests/test_guard.py checks it against a written trajectory)."""
    from .trajectory import BEHAVIOUR_FIELDS, FRAME_FIELDS

    def size(fields):
        return sum(np.dtype(dt).itemsize * int(np.prod(shape, dtype=int)) for dt, shape, *_ in fields.values())

    return {"swarm": size(FRAME_FIELDS), "scene": size(FRAME_FIELDS) + size(BEHAVIOUR_FIELDS)}


RECORD_BYTES = _record_bytes()
# trajectories are streamed (warpfly.trajectory.TrajectoryWriter): the host holds at most one chunk of frames
# (CHUNK_BYTES of the largest array, every field) besides the world, whatever the frame count
HEADROOM = 0.9  # of the free memory / disk a run may use
# throughputs for the estimates, from the measured figures (BENCHMARKS.md; how each was measured:
# benchmarks/ARCHIVE.md): butterfly-substeps per second, behaviours included, and rendering
CPU_SUBSTEPS_PER_CORE_S = 6.0e6
CPU_CORES_USED = 8  # warpfly.sim.stepper: at most 8 CPU threads
CUDA_SUBSTEPS_S = 3.0e10
CPU_DRAW_S_PER_MPIXEL = 0.15  # llvmpipe: the meadow without anti-aliasing
MSAA_FACTOR = 1.7  # ... with multisampling
CUDA_FRAME_S = 0.012  # one frame at 1080p on a GPU, 1e5 butterflies, end to end
PNG_BYTES_PER_PIXEL = 0.5  # a PNG frame at compress_level 1 (rendered frames: 0.25-0.5 of the raw RGB)
NPZ_RATIO = 0.9  # compressed trajectories: float32 state compresses little


@dataclass
class Estimate:
    """What a run needs [bytes, s] and what it is (for the messages)."""

    device_bytes: float
    host_bytes: float
    output_bytes: float
    seconds: float
    what: str  # e.g. "300 butterflies, 300 frames"
    advice: str  # what to ask for instead


def struct_bytes(struct) -> int:
    """Bytes per element of a struct of arrays (one entry per butterfly in every array field)."""
    import warp as wp

    total = 0
    for var in struct.vars.values():
        dtype = getattr(var.type, "dtype", None)
        if dtype is not None:
            total += wp.types.type_size_in_bytes(dtype)
    return total


def bytes_per_butterfly(behaviours: bool, render: bool) -> tuple[int, int]:
    """(device, host) bytes per butterfly of a world (the host's render staging and GL buffers included)."""
    from .kernels.types import BehaviourData, SwarmControl, SwarmState

    device = struct_bytes(SwarmState) + struct_bytes(SwarmControl) + CONTROL_POINT_BYTES
    if behaviours:
        device += struct_bytes(BehaviourData) + GRID_BYTES
    host = RENDER_BYTES if render else 0
    return device, host


def _cores() -> int:
    return min(len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count() or 1,
               CPU_CORES_USED)


def sim_seconds(n: int, substeps: float, on_cuda: bool) -> float:
    rate = CUDA_SUBSTEPS_S if on_cuda else CPU_SUBSTEPS_PER_CORE_S * _cores()
    return n * substeps / rate


def estimate_simulate(n: int, frames: int, substeps_per_frame: int, *, scene: bool, flowers: int = 0,
                      on_cuda: bool = False) -> Estimate:
    """``warpfly simulate``: the swarm, and ``frames`` + 1 recorded frames (the initial state too)."""
    from .trajectory import CHUNK_BYTES

    dev, _ = bytes_per_butterfly(behaviours=scene, render=False)
    per_frame = n * RECORD_BYTES["scene" if scene else "swarm"]
    record = (frames + 1) * per_frame
    device = n * dev + flowers * FLOWER_BYTES
    chunk_frames = int(np.clip(CHUNK_BYTES // max(n * 12, 1), 1, 256))  # as TrajectoryWriter (pos: 12 B)
    host = min(frames + 1, chunk_frames) * per_frame + (0 if on_cuda else device)
    return Estimate(device if on_cuda else 0.0, host, NPZ_RATIO * record,
                    sim_seconds(n, frames * substeps_per_frame, on_cuda), f"{n} butterflies, {frames} frames recorded",
                    "fewer butterflies or fewer recorded frames (--seconds, --fps)")


def estimate_render(n: int, frames: int, substeps_per_frame: int, *, flowers: int, width: int, height: int,
                    samples: int, png: bool, on_cuda: bool = False) -> Estimate:
    """``warpfly render``: the world, its instance buffers and the frames' time (simulation and drawing)."""
    dev, host_n = bytes_per_butterfly(behaviours=True, render=True)
    device = n * dev + flowers * FLOWER_BYTES
    pixels = width * height
    frame_bytes = pixels * (3 + 4 + 4) * max(samples, 1)  # colour, depth and the resolved frame, per sample
    host = n * host_n + 8 * frame_bytes + (0 if on_cuda else device)
    if on_cuda:
        draw = CUDA_FRAME_S * pixels / (1920 * 1080)
    else:
        draw = CPU_DRAW_S_PER_MPIXEL * pixels / 1e6 * (MSAA_FACTOR if samples else 1.0)
    seconds = sim_seconds(n, frames * substeps_per_frame, on_cuda) + frames * draw
    output = frames * pixels * 3 * PNG_BYTES_PER_PIXEL if png else 0.0  # an MP4 is small by comparison
    return Estimate(device + n * RENDER_BYTES / 2 if on_cuda else 0.0, host, output, seconds,
                    f"{n} butterflies, {flowers} flowers, {frames} frames at {width}x{height}",
                    "fewer butterflies, fewer frames (--seconds, --fps, --frames) or a smaller frame (--width, --height)")


# `warpfly export`, from exports measured on the CI kind of machine (benchmarks/ARCHIVE.md, thirteenth pass)
GLB_HOST_BYTES = 16 << 10  # per butterfly: trimesh's scene graph of its three parts
GLB_FILE_BYTES = 1700  # per butterfly in the .glb, at most (its matrices are JSON text of varying length)
GLB_S_PER_BUTTERFLY = 4.0e-4  # building and writing that graph
USDA_RATIO = 4.0  # a .usda's text against the binary time samples


def estimate_export(n: int, frames: int, start_frame: int, substeps_per_frame: int, *, flowers: int, fmt: str,
                    text: bool = False, simulate: bool = True, on_cuda: bool = False) -> Estimate:
    """``warpfly export``: the world flown (``simulate``; a replay reads its frames) from frame 0 through
    ``start_frame`` + ``frames`` - 1, and the USD time samples of ``frames`` frames (streamed in clip layers of
    ``warpfly.export.CLIP_BYTES``) or one frame's glTF scene graph (``fmt`` 'glb', ``frames`` 1)."""
    from .export import CLIP_BYTES, frame_bytes

    dev, _ = bytes_per_butterfly(behaviours=True, render=False)
    device = n * dev + flowers * FLOWER_BYTES if simulate else n * RECORD_BYTES["scene"]
    flown = (start_frame + frames) * substeps_per_frame if simulate else 0
    if fmt == "glb":
        host = n * GLB_HOST_BYTES
        output = n * GLB_FILE_BYTES
        seconds = sim_seconds(n, flown, on_cuda) + n * GLB_S_PER_BUTTERFLY
        what = f"{n} butterflies, frame {start_frame} as glTF"
    else:
        per_frame = frame_bytes(n)
        host = min(frames * per_frame, CLIP_BYTES + per_frame) + n * RENDER_BYTES
        output = frames * per_frame * (USDA_RATIO if text else 1.0)
        seconds = sim_seconds(n, flown, on_cuda)
        what = f"{n} butterflies, {frames} frames from frame {start_frame} as USD"
    return Estimate(device if on_cuda else 0.0, host + (0 if on_cuda else device), output, seconds, what,
                    "fewer butterflies (--butterflies), fewer frames (--seconds, --frames) or an earlier "
                    "--start-frame" + ("" if fmt == "glb" else ", or .usdc rather than .usda" if text else ""))


def host_available() -> float:
    """Bytes of memory the machine can give a new allocation now (MemAvailable on Linux)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return float(line.split()[1]) * 1024
    except OSError:
        pass
    try:
        return float(os.sysconf("SC_AVPHYS_PAGES") * os.sysconf("SC_PAGE_SIZE"))
    except (ValueError, OSError, AttributeError):
        return math.inf


def device_available(device: str) -> float:
    """Free memory of a CUDA device [bytes] (inf for the CPU: its memory is the host's)."""
    import warp as wp

    d = wp.get_device(device)
    return float(d.free_memory) if d.is_cuda else math.inf


def disk_available(path: Path) -> float:
    folder = Path(path).parent if str(Path(path).parent) else Path(".")
    try:
        return float(shutil.disk_usage(folder).free)
    except OSError:
        return math.inf


def duration(seconds: float) -> str:
    """'45 s', '12 min', '3.5 h', '2.1 days'."""
    if seconds < 90:
        return f"{max(seconds, 1):.0f} s"
    if seconds < 5400:
        return f"{seconds / 60:.0f} min"
    if seconds < 48 * 3600:
        return f"{seconds / 3600:.1f} h"
    return f"{seconds / 86400:.1f} days"


def gib(x: float) -> str:
    return f"{x / GIB:.1f} GiB" if x >= 0.1 * GIB else f"{x / 2**20:.0f} MiB"


def check(est: Estimate, *, device: str, out: Path, quiet: bool = False, announce_s: float = 60.0,
          host_free: float | None = None, device_free: float | None = None, disk_free: float | None = None) -> None:
    """Refuses (ConfigError) a run that does not fit the free memory or disk; announces a long one on stderr.
    The ``*_free`` arguments replace what the machine says (for tests)."""
    host_free = host_available() if host_free is None else host_free
    device_free = device_available(device) if device_free is None else device_free
    disk_free = disk_available(out) if disk_free is None else disk_free
    for need, free, where in ((est.host_bytes, host_free, "host memory"), (est.device_bytes, device_free,
                              f"memory on {device}"), (est.output_bytes, disk_free, f"disk space for {out}")):
        if need > HEADROOM * free:
            raise ConfigError(f"this run ({est.what}) needs about {gib(need)} of {where}, and {gib(free)} is free: "
                              f"it cannot fit; ask for {est.advice}")
    if not quiet and est.seconds >= announce_s:
        print(f"warpfly: {est.what}: this will take about {duration(est.seconds)} "
              f"(memory: {gib(est.host_bytes)} host" + (f", {gib(est.device_bytes)} on {device}" if
                                                         est.device_bytes else "") + ")", file=sys.stderr)


__all__ = ["Estimate", "check", "estimate_export", "estimate_render", "estimate_simulate"]
