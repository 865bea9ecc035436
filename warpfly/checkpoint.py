"""Checkpoints: the complete state of a run in one file, so that it can be resumed where it stopped.

Every ``wp.struct`` a run owns (the swarm's state, control and bounds, the behaviours' data, flowers with their
occupancy, and parameters) is saved field by field by iterating the struct's declared fields, so a field added
to a struct is included without touching this module. Besides the structs: integer counters (substeps, frames,
the behaviour kernel's frame counter, which seeds its random draws), the NumPy generator's state and the run's
description (scene text, fps, device). On the CPU a resumed run is bit-identical to an uninterrupted one.

The file is an uncompressed ``.npz`` (one array per struct field, ``<struct>.<field>``) with a JSON ``meta``
entry; it is written atomically (:func:`warpfly.io.atomic_output`), so a crash while saving keeps the last one.
"""

from __future__ import annotations

import json
import math
import re
from pathlib import Path

import numpy as np
import warp as wp

from .errors import ConfigError
from .io import atomic_output, check_output_path

FORMAT = "warpfly-checkpoint"
NUMBER_MAX = 1e12  # as a scene's numbers (warpfly.scene.NUMBER_MAX)
VERSION = 1
SUFFIXES = (".npz",)


# ---------------------------------------------------------------------- wp.structs, field by field
def struct_fields(struct) -> list[str]:
    """The declared fields of a ``wp.struct`` class or instance, in declaration order."""
    cls = getattr(struct, "_cls", struct)
    return list(cls.vars)


def save_struct(obj, prefix: str, out: dict[str, np.ndarray]) -> None:
    """Host copies of every field of the struct instance ``obj`` into ``out`` as ``prefix.field`` (nested structs
    as ``prefix.field.sub``); an unset (null) array field is stored as an empty marker so restore leaves it unset."""
    for name, var in obj._cls.vars.items():
        key = f"{prefix}.{name}"
        value = getattr(obj, name)
        if wp.types.is_array(var.type):
            out[key] = np.array([]) if value is None else value.numpy().copy()
            if value is None:
                out[key + ".__null__"] = np.array(True)
        elif _is_struct(var.type):
            save_struct(value, key, out)
        else:
            out[key] = np.array(value, dtype=_scalar_dtype(var.type), copy=True)  # a vector field is a ctypes buffer: copy it


class Entries(dict):
    """A checkpoint's arrays by entry name; ``label`` names the file in every error (``--resume = 'ck.npz'``)."""

    label = "checkpoint"


def refuse(data, entry: str, what: str):
    """The one-line error of a damaged or foreign checkpoint: the file, the entry, what is wrong."""
    raise ConfigError(f"{getattr(data, 'label', 'checkpoint')}: {entry}: {what}")


def check_struct(obj, prefix: str, data) -> None:
    """Checks, touching nothing, that ``data`` holds every field of the live struct ``obj`` as :func:`restore_struct`
    needs it: each array of the live array's dtype and shape (null where the live one is null), each scalar or
    vector of its size, every float finite."""
    for name, var in obj._cls.vars.items():
        key = f"{prefix}.{name}"
        if _is_struct(var.type):
            check_struct(getattr(obj, name), key, data)
            continue
        if key not in data:
            refuse(data, key, "missing (damaged, or written by another warpfly version)")
        value = data[key]
        if not isinstance(value, np.ndarray) or value.dtype.kind not in "biuf":
            refuse(data, key, f"not a numeric array ({getattr(value, 'dtype', type(value).__name__)})")
        if wp.types.is_array(var.type):
            current = getattr(obj, name)
            null = f"{key}.__null__" in data
            if current is None or null:
                if (current is None) != null:
                    refuse(data, key, "set where the run has none" if current is None else "unset where the run has one")
                continue
            want = np.dtype(_scalar_dtype(var.type.dtype))
            shape = _host_shape(current)
        else:
            want = np.dtype(_scalar_dtype(var.type))
            shape = tuple(getattr(var.type, "_shape_", ()))
        if value.dtype != want:
            refuse(data, key, f"dtype {value.dtype}, the run's is {want}")
        if value.shape != shape:
            refuse(data, key, f"shape {value.shape}, the run's is {shape}")
        if value.dtype.kind == "f" and not np.isfinite(value).all():
            refuse(data, key, "holds values that are not finite (NaN or infinity)")


def restore_struct(obj, prefix: str, data) -> None:
    """Sets every field of ``obj`` from ``data`` (as :func:`save_struct` wrote it), once :func:`check_struct` found
    every field of the live struct's dtype and shape: arrays are overwritten in place (so CUDA graphs and other
    holders of the array see the restored values), never replaced by arrays of another size."""
    check_struct(obj, prefix, data)
    _assign_struct(obj, prefix, data)


def _assign_struct(obj, prefix: str, data) -> None:
    for name, var in obj._cls.vars.items():
        key = f"{prefix}.{name}"
        if _is_struct(var.type):
            _assign_struct(getattr(obj, name), key, data)
            continue
        value = data[key]
        if wp.types.is_array(var.type):
            current = getattr(obj, name)
            if current is not None:
                current.assign(value)
        elif wp.types.type_is_vector(var.type) or wp.types.type_is_matrix(var.type):
            setattr(obj, name, var.type(*np.asarray(value).ravel().tolist()))
        else:
            setattr(obj, name, value.item())


def _is_struct(t) -> bool:
    return not wp.types.is_array(t) and isinstance(getattr(t, "vars", None), dict)  # a wp.struct class


def _scalar_dtype(t):
    base = getattr(t, "_wp_scalar_type_", t)
    return wp.dtype_to_numpy(base)


def _host_shape(arr: wp.array) -> tuple:
    """The shape of ``arr.numpy()`` (a vector or matrix dtype adds its own axes)."""
    return tuple(arr.shape) + tuple(getattr(arr.dtype, "_shape_", ()))


# ---------------------------------------------------------------------- the file
def write(path: Path, arrays: dict[str, np.ndarray], meta: dict) -> None:
    """Writes a checkpoint file atomically."""
    path = Path(path)
    with atomic_output(path) as tmp:
        with open(tmp, "wb") as fh:
            np.savez(fh, meta=np.array(json.dumps({"format": FORMAT, "version": VERSION, **meta})), **arrays)


def read(path, what: str = "--resume") -> tuple[Entries, dict]:
    """The arrays and the meta of a checkpoint file, validated: a clear one-line error (naming the file, the entry
    and what is wrong) if it is not a warpfly checkpoint, is damaged, or its description (scene, population,
    frame counts, rates) is not one a run can resume from. The arrays are checked against the live run's
    structs when they are restored (:func:`restore_world`, :func:`restore_swarm`)."""
    p = Path(path)
    label = f"{what} = {str(path)!r}"
    if not p.is_file():
        raise ConfigError(f"{label}: no such checkpoint file")
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = Entries({k: z[k] for k in z.files})
        meta = json.loads(str(arrays.pop("meta")))
    except Exception as err:  # noqa: BLE001 (any unreadable file is a user error here)
        raise ConfigError(f"{label}: not a warpfly checkpoint ({type(err).__name__}: {' '.join(str(err).split())})") from None
    arrays.label = label
    if not isinstance(meta, dict) or meta.get("format") != FORMAT:
        raise ConfigError(f"{label}: not a warpfly checkpoint")
    if meta.get("version") != VERSION:
        raise ConfigError(f"{label}: checkpoint version {meta.get('version')}, this warpfly reads {VERSION}")
    check_meta(arrays, meta)
    return arrays, meta


def read_meta(path, what: str = "--resume") -> dict:
    """The validated meta of a checkpoint (:func:`read`)."""
    return read(path, what)[1]


def stored_device(path, key: str, device: str, what: str = "--resume") -> str:
    """The device a checkpoint ran on, if this machine has it (else the one-line error naming the entry)."""
    from .runtime import resolve_device

    try:
        return resolve_device(device)
    except ConfigError as err:
        raise ConfigError(f"{what} = {str(path)!r}: meta.{key}: {err} (or resume with --device)") from None


# ---------------------------------------------------------------------- the description, checked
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
    from .options import SEED_MAX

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
            flowers = len(loaded.flowers["height"])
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
            _check_counter(data, "run.frame")
    if "record" in meta:
        frames = _get(data, meta, "record.frames", int, lo=1, hi=FRAMES_MAX)
        out = _get(data, meta, "record.out", str)
        if Path(out).suffix.lower() not in (".zarr", ".npz"):
            refuse(data, "meta.record.out", f"= {out!r}: not a .zarr or .npz trajectory")
        complete = _get(data, meta, "record.complete", bool)
        _get(data, meta, "record.every_s", (int, float), lo=1e-9, optional=True)
        at = _check_counter(data, "run.frame" if (run or {}).get("kind") == "species" else "world.frame")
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


def check_path(path, what: str = "--checkpoint") -> Path:
    """Validates a checkpoint path before any work (an .npz file in a writable folder)."""
    return check_output_path(path, SUFFIXES, what)


class Periodic:
    """Says when the next checkpoint is due: every ``every_s`` seconds of wall time (None: never)."""

    def __init__(self, every_s: float | None, clock=None):
        import time

        self.clock = clock or time.monotonic
        self.every_s = every_s
        self.last = self.clock()

    def due(self) -> bool:
        if self.every_s is None:
            return False
        if self.clock() - self.last >= self.every_s:
            self.last = self.clock()
            return True
        return False


# ---------------------------------------------------------------------- a swarm and a world
# fields a run's scene fixes (indices into other arrays, obstacles, flowers, behaviour parameters): a checkpoint
# must hold what the run rebuilt from its scene, bit for bit
FIXED = ("swarm.control.cp_start", "swarm.control.cp_count", "swarm.control.cp_loop", "swarm.bounds.",
         "behaviour.flowers.head", "behaviour.flowers.radius", "behaviour.flowers.stem_top", "behaviour.flowers.color",
         "behaviour.flowers.capacity", "behaviour.flowers.count", "behaviour.params.")


def _live(prefix_objs) -> dict[str, np.ndarray]:
    out: dict[str, np.ndarray] = {}
    for prefix, obj in prefix_objs:
        save_struct(obj, prefix, out)
    return out


def _check_fixed(data, live: dict) -> None:
    """The scene's fixed fields equal the live run's; every other float is at most NUMBER_MAX in size (the fixed
    ones may hold sentinels: no ground is -1e30)."""
    for key, value in live.items():
        if key.endswith(".__null__"):
            continue
        if key.startswith(FIXED):
            if not np.array_equal(data[key], value):
                refuse(data, key, "differs from the run's scene (a checkpoint of another scene, or tampered with)")
        elif data[key].dtype.kind == "f" and data[key].size and np.abs(data[key]).max() > NUMBER_MAX:
            refuse(data, key, f"holds {np.abs(data[key]).max():.3g}: beyond {NUMBER_MAX:g}, as no number of a run is")


def _check_counter(data, key: str, lo: int = 0) -> int:
    if key not in data:
        refuse(data, key, "missing (damaged, or written by another warpfly version)")
    v = data[key]
    if not isinstance(v, np.ndarray) or v.dtype.kind not in "iu" or v.size != 1:
        refuse(data, key, f"not a whole number ({getattr(v, 'dtype', '?')} {getattr(v, 'shape', '')})")
    k = int(v.ravel()[0])
    if k < lo:
        refuse(data, key, f"= {k}: must be at least {lo}")
    return k


def _check_in(data, key: str, allowed, what: str) -> None:
    bad = ~np.isin(data[key], np.asarray(list(allowed)))
    if bad.any():
        i = int(np.flatnonzero(bad.ravel())[0])
        refuse(data, key, f"entry {i} = {data[key].ravel()[i]}: {what}")


def _check_range(data, key: str, lo, hi, what: str) -> None:
    v = data[key]
    bad = (v < lo) | (v > hi)
    if bad.any():
        i = int(np.flatnonzero(bad.ravel())[0])
        x = v.ravel()[i]
        refuse(data, key, f"entry {i} = {f'{x:.6g}' if v.dtype.kind == 'f' else x}: {what}")


def check_swarm(swarm, data) -> None:
    """Checks, touching nothing, that ``data`` is a state of the live ``swarm`` (see :func:`check_struct`): its
    fixed fields equal the swarm's, indices point into their arrays, enums are known, positions lie within the
    swarm's bound, speeds below blow-up, no butterfly blown up."""
    from .kernels.types import MAX_SPEED, Mode

    parts = (("swarm.state", swarm.state), ("swarm.control", swarm.control), ("swarm.bounds", swarm.bounds))
    for prefix, obj in parts:
        check_struct(obj, prefix, data)
    _check_fixed(data, _live(parts))
    _check_counter(data, "swarm.steps")
    if "swarm.blowup_count" not in data or np.asarray(data["swarm.blowup_count"]).shape != (1,) \
            or np.asarray(data["swarm.blowup_count"]).dtype != np.int32:
        refuse(data, "swarm.blowup_count", "missing or not one int32")
    if int(data["swarm.blowup_count"][0]) != 0 or (data["swarm.state.status"] != 0).any():
        refuse(data, "swarm.state.status", "a butterfly is marked blown up (a run that stopped cannot be resumed)")
    limit = float(swarm.bounds.limit)
    _check_range(data, "swarm.state.pos", -limit, limit, f"beyond the run's bound of +-{limit:g} cm")
    speed = np.linalg.norm(data["swarm.state.vel"].astype(np.float64), axis=-1)
    if (speed > float(MAX_SPEED)).any():
        i = int(np.argmax(speed))
        refuse(data, "swarm.state.vel", f"butterfly {i} at {speed[i]:.3g} cm/s (blow-up is above {float(MAX_SPEED):g})")
    _check_in(data, "swarm.state.mode", [int(m) for m in Mode], "not a flight mode")
    _check_range(data, "swarm.state.phase", 0.0, 1.0, "a beat phase is in [0, 1]")
    for key in ("swarm.state.held", "swarm.state.sharp", "swarm.control.perch"):
        _check_in(data, key, (0, 1), "must be 0 or 1")
    count = data["swarm.control.cp_count"]
    cp = data["swarm.state.cp_index"]
    bad = (cp < 0) | ((count > 0) & (cp >= count))
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        refuse(data, "swarm.state.cp_index", f"butterfly {i} at control point {cp[i]} of {count[i]}")
    _check_range(data, "swarm.state.cp_passed", 0, np.iinfo(np.int32).max, "must not be negative")


def check_behaviour(behaviour, swarm_n: int, data) -> None:
    """Checks, touching nothing, the behaviours' part of ``data`` against the live ``behaviour``."""
    from .kernels.types import Behaviour

    parts = (("behaviour.data", behaviour.data), ("behaviour.flowers", behaviour.flowers),
             ("behaviour.params", behaviour.params))
    for prefix, obj in parts:
        check_struct(obj, prefix, data)
    _check_fixed(data, _live(parts))
    f = len(data["behaviour.flowers.capacity"])
    _check_in(data, "behaviour.data.state", [int(b) for b in Behaviour], "not a behaviour state")
    _check_range(data, "behaviour.data.flower", -1, f - 1, f"not a flower (the run has {f})")
    _check_range(data, "behaviour.data.last_flower", -1, f - 1, f"not a flower (the run has {f})")
    _check_range(data, "behaviour.data.partner", -1, swarm_n - 1, f"not a butterfly (the run has {swarm_n})")
    for key in ("behaviour.data.feeds", "behaviour.data.passed_seen"):
        _check_range(data, key, 0, np.iinfo(np.int32).max, "must not be negative")
    occ, cap = data["behaviour.flowers.occupancy"], data["behaviour.flowers.capacity"]
    bad = (occ < 0) | (occ > cap)
    if bad.any():
        i = int(np.flatnonzero(bad)[0])
        refuse(data, "behaviour.flowers.occupancy", f"flower {i} holds {occ[i]} of its capacity {cap[i]}")
    frame = data.get("behaviour.frame")
    if not isinstance(frame, np.ndarray) or frame.shape != (1,) or frame.dtype != np.int32 or frame[0] < 0:
        refuse(data, "behaviour.frame", "missing, or not one non-negative int32")


def swarm_arrays(swarm) -> dict[str, np.ndarray]:
    """Everything that changes in a :class:`warpfly.swarm.Swarm`: state, control, bounds, substep count."""
    out: dict[str, np.ndarray] = {}
    save_struct(swarm.state, "swarm.state", out)
    save_struct(swarm.control, "swarm.control", out)
    save_struct(swarm.bounds, "swarm.bounds", out)
    out["swarm.steps"] = np.asarray(swarm.steps, dtype=np.int64)
    out["swarm.blowup_count"] = swarm.stepper.blowup_count.numpy().copy()
    return out


def restore_swarm(swarm, data, *, checked: bool = False) -> None:
    """Sets ``swarm``'s state from ``data`` once :func:`check_swarm` passed (``checked``: the caller ran it)."""
    if not checked:
        check_swarm(swarm, data)
    _assign_struct(swarm.state, "swarm.state", data)
    _assign_struct(swarm.control, "swarm.control", data)
    _assign_struct(swarm.bounds, "swarm.bounds", data)
    swarm.steps = int(data["swarm.steps"])
    swarm.stepper.blowup_count.assign(data["swarm.blowup_count"])


def world_arrays(world) -> dict[str, np.ndarray]:
    """Everything that changes in a :class:`warpfly.world.World`: the swarm's, the behaviours' (data, flowers and
    their occupancy, parameters, the frame counter that seeds the behaviour kernel's random draws) and the
    world's frame count."""
    out = swarm_arrays(world.swarm)
    b = world.behaviour
    if b is not None:
        save_struct(b.data, "behaviour.data", out)
        save_struct(b.flowers, "behaviour.flowers", out)
        save_struct(b.params, "behaviour.params", out)
        out["behaviour.frame"] = b.frame.numpy().copy()
    out["world.frame"] = np.asarray(world.frame, dtype=np.int64)
    return out


def check_world(world, data) -> None:
    """Checks, touching nothing, that ``data`` is a state of the live ``world`` (its swarm, its behaviours, a frame
    count that agrees with the substeps taken)."""
    check_swarm(world.swarm, data)
    b = world.behaviour
    if (b is not None) != ("behaviour.frame" in data):
        refuse(data, "behaviour", "its behaviours do not match the scene's (visit / wander)")
    if b is not None:
        check_behaviour(b, world.swarm.n, data)
    frame = _check_counter(data, "world.frame")
    steps = int(data["swarm.steps"])
    if steps != frame * world.substeps_per_frame:
        refuse(data, "swarm.steps", f"= {steps}: frame {frame} at {world.substeps_per_frame} substeps a frame is "
                                    f"{frame * world.substeps_per_frame}")


def restore_world(world, data) -> None:
    """Sets ``world``'s state from ``data``: everything is checked (:func:`check_world`) before anything is set."""
    check_world(world, data)
    restore_swarm(world.swarm, data, checked=True)
    b = world.behaviour
    if b is not None:
        _assign_struct(b.data, "behaviour.data", data)
        _assign_struct(b.flowers, "behaviour.flowers", data)
        _assign_struct(b.params, "behaviour.params", data)
        b.frame.assign(data["behaviour.frame"])
    world.frame = int(data["world.frame"])
