"""A checkpoint's description (its JSON ``meta``) checked against itself and its arrays before anything is
restored: the scene or species mix it rebuilds, rates, frame counts, cursors, render segments."""

from __future__ import annotations

import math
import re
from pathlib import Path

import numpy as np

from .checkpoint_structs import check_counter, refuse
from .errors import ConfigError
from .limits import SEED_MAX

__all__ = ["check_meta"]

FRAMES_MAX = 36000 * 12000  # a scene's longest clip (render.seconds <= 36000) at the highest --fps of simulate
DEVICE = re.compile(r"cpu|cuda(:\d+)?")
SEGMENT = re.compile(r"segment_\d{4}(\.mp4)?")


def _get(data, meta: dict, path: str, kind, *, lo=None, hi=None, optional: bool = False):
    """``meta``'s value at the dotted ``path`` if it is of ``kind`` (and within [lo, hi]); else the one-line error."""
    node = meta
    for part in path.split("."):
        if not isinstance(node, dict) or part not in node:
            if optional:
                return None
            refuse(data, f"meta.{path}", "missing")
        node = node[part]
    if node is None and optional:
        return None
    return _typed(data, f"meta.{path}", node, kind, lo, hi)


def _typed(data, entry: str, value, kind, lo=None, hi=None):
    ok = isinstance(value, kind) and not (kind in (int, (int, float)) and isinstance(value, bool))
    if ok and isinstance(value, float) and not math.isfinite(value):
        refuse(data, entry, f"= {value}: not a finite number")
    if not ok:
        refuse(data, entry, f"= {value!r}: not {getattr(kind, '__name__', 'a number')}")
    if (lo is not None and value < lo) or (hi is not None and value > hi):
        refuse(data, entry, f"= {value!r}: must be from {lo} to {hi}")
    return value


def _rows(data, key: str) -> int:
    v = data.get(key)
    if not isinstance(v, np.ndarray) or v.ndim < 1:
        refuse(data, key, "missing or not an array")
    return int(v.shape[0])


def check_meta(data, meta: dict) -> None:
    """The checkpoint's description against itself and its arrays: the scene (or species mix) it rebuilds has as
    many butterflies (and flowers) as the arrays; rates, frame counts and cursors are in range."""
    n = _rows(data, "swarm.state.pos")
    if "world" in meta:
        from .scene import parse_scene

        text = _get(data, meta, "world.scene_toml", str)
        where = _get(data, meta, "world.scene_file", str)
        try:
            loaded = parse_scene(text, f"{where} (its scene)")
        except ConfigError as err:
            refuse(data, "meta.world.scene_toml", str(err))
        sc = loaded.scene
        want = sum(sc.population.mix.values())
        if want != n:
            refuse(data, "swarm.state.pos", f"{n} butterflies, its scene has {want} (a checkpoint of another scene, "
                                            "or tampered with)")
        if sc.behaviour.mode == "visit":
            flowers = max(len(loaded.flowers["height"]), 1)  # a scene without flowers keeps one placeholder row
            if _rows(data, "behaviour.flowers.head") != flowers:
                refuse(data, "behaviour.flowers.head", f"{_rows(data, 'behaviour.flowers.head')} flowers, its scene "
                                                       f"has {flowers}")
        _get(data, meta, "world.fps", (int, float), lo=1e-3, hi=12000)
        _get(data, meta, "world.device", str)
        if not DEVICE.fullmatch(meta["world"]["device"]):
            refuse(data, "meta.world.device", f"= {meta['world']['device']!r}: not cpu, cuda or cuda:N")
        _get(data, meta, "world.fast_math", bool)
        rng = _get(data, meta, "world.rng", dict)
        try:
            np.random.default_rng().bit_generator.state = rng
        except Exception as err:  # noqa: BLE001 (NumPy's own check of a generator state)
            refuse(data, "meta.world.rng", f"not a random generator state ({err})")
    run = meta.get("run")
    if run is not None:
        kind = _get(data, meta, "run.kind", str)
        if kind not in ("scene", "species"):
            refuse(data, "meta.run.kind", f"= {kind!r}: not scene or species")
        if kind == "scene" and "world" not in meta:
            refuse(data, "meta.world", "missing")
        if kind == "species":
            mix = _get(data, meta, "run.mix", list)
            if not mix or not all(isinstance(m, list) and len(m) == 2 and isinstance(m[0], str)
                                  and isinstance(m[1], int) and not isinstance(m[1], bool) and m[1] >= 1 for m in mix):
                refuse(data, "meta.run.mix", f"= {mix!r}: not a species mix [[NAME, COUNT], ...]")
            if sum(k for _, k in mix) != n:
                refuse(data, "swarm.state.pos", f"{n} butterflies, its species mix has {sum(k for _, k in mix)}")
            _get(data, meta, "run.seed", int, lo=0, hi=SEED_MAX)
            _get(data, meta, "run.coefficients", str)
            _get(data, meta, "run.fps", (int, float), lo=1, hi=12000)
            device = _get(data, meta, "run.device", str)
            if not DEVICE.fullmatch(device):
                refuse(data, "meta.run.device", f"= {device!r}: not cpu, cuda or cuda:N")
            check_counter(data, "run.frame")
    if "record" in meta:
        frames = _get(data, meta, "record.frames", int, lo=1, hi=FRAMES_MAX)
        out = _get(data, meta, "record.out", str)
        if Path(out).suffix.lower() not in (".zarr", ".npz"):
            refuse(data, "meta.record.out", f"= {out!r}: not a .zarr or .npz trajectory")
        complete = _get(data, meta, "record.complete", bool)
        _get(data, meta, "record.every_s", (int, float), lo=1e-9, optional=True)
        at = check_counter(data, "run.frame" if (run or {}).get("kind") == "species" else "world.frame")
        if at > frames:
            refuse(data, "world.frame" if "world" in meta else "run.frame", f"= {at}: the run records {frames} frames")
        if not complete:
            _get(data, meta, "record.cursor", dict)
            _get(data, meta, "record.cursor.tmp", str)
            _get(data, meta, "record.cursor.frames", int, lo=1, hi=frames + 1)
    if "render" in meta:
        job_frames = _get(data, meta, "render.frames", int, lo=1, hi=FRAMES_MAX)
        _get(data, meta, "render.out", str)
        _get(data, meta, "render.start_frame", int, lo=0, hi=FRAMES_MAX)
        _get(data, meta, "render.every_s", (int, float), lo=1e-9)
        _get(data, meta, "render.ms_per_frame", (int, float), lo=1e-9, optional=True)
        _get(data, meta, "render.complete", bool, optional=True)
        segments = _get(data, meta, "render.segments", list)
        done = 0
        for j, seg in enumerate(segments):
            if not isinstance(seg, dict) or not isinstance(seg.get("name"), str) \
                    or not SEGMENT.fullmatch(seg["name"]) or not isinstance(seg.get("sidecar"), dict):
                refuse(data, f"meta.render.segments.{j}", "not a segment (name, frames, sidecar)")
            done += _typed(data, f"meta.render.segments.{j}.frames", seg.get("frames"), int, 1, FRAMES_MAX)
        if done > job_frames:
            refuse(data, "meta.render.segments", f"{done} frames rendered of a clip of {job_frames}")
