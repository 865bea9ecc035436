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
from pathlib import Path

import numpy as np
import warp as wp

from .errors import ConfigError
from .io import atomic_output, check_output_path

FORMAT = "warpfly-checkpoint"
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


def restore_struct(obj, prefix: str, data) -> None:
    """Sets every field of ``obj`` from ``data`` (as :func:`save_struct` wrote it). Arrays of the same shape and
    dtype are overwritten in place (so CUDA graphs and other holders of the array see the restored values);
    others are replaced by new arrays on the same device. A field missing from ``data`` is an error."""
    for name, var in obj._cls.vars.items():
        key = f"{prefix}.{name}"
        if _is_struct(var.type):
            restore_struct(getattr(obj, name), key, data)
            continue
        if key not in data:
            raise ConfigError(f"checkpoint: field {key!r} is missing (written by another warpfly version?)")
        value = data[key]
        if wp.types.is_array(var.type):
            current = getattr(obj, name)
            if f"{key}.__null__" in data:
                setattr(obj, name, None)
            elif current is not None and _host_shape(current) == value.shape and current.dtype == var.type.dtype:
                current.assign(value)
            else:
                device = current.device if current is not None else "cpu"
                setattr(obj, name, wp.array(value, dtype=var.type.dtype, device=device))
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


def read(path) -> tuple[dict[str, np.ndarray], dict]:
    """The arrays and the meta of a checkpoint file; a clear error if it is not one."""
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"--resume = {str(path)!r}: no such checkpoint file")
    try:
        with np.load(p, allow_pickle=False) as z:
            arrays = {k: z[k] for k in z.files}
        meta = json.loads(str(arrays.pop("meta")))
    except Exception as err:  # noqa: BLE001 (any unreadable file is a user error here)
        raise ConfigError(f"--resume = {str(path)!r}: not a warpfly checkpoint ({type(err).__name__}: {err})") from None
    if meta.get("format") != FORMAT:
        raise ConfigError(f"--resume = {str(path)!r}: not a warpfly checkpoint")
    if meta.get("version") != VERSION:
        raise ConfigError(f"--resume = {str(path)!r}: checkpoint version {meta.get('version')}, this warpfly reads {VERSION}")
    return arrays, meta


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
def swarm_arrays(swarm) -> dict[str, np.ndarray]:
    """Everything that changes in a :class:`warpfly.swarm.Swarm`: state, control, bounds, substep count."""
    out: dict[str, np.ndarray] = {}
    save_struct(swarm.state, "swarm.state", out)
    save_struct(swarm.control, "swarm.control", out)
    save_struct(swarm.bounds, "swarm.bounds", out)
    out["swarm.steps"] = np.asarray(swarm.steps, dtype=np.int64)
    out["swarm.blowup_count"] = swarm.stepper.blowup_count.numpy().copy()
    return out


def restore_swarm(swarm, data) -> None:
    restore_struct(swarm.state, "swarm.state", data)
    restore_struct(swarm.control, "swarm.control", data)
    restore_struct(swarm.bounds, "swarm.bounds", data)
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


def restore_world(world, data) -> None:
    restore_swarm(world.swarm, data)
    b = world.behaviour
    if (b is not None) != ("behaviour.frame" in data):
        raise ConfigError("checkpoint: its behaviours do not match the scene's (visit / wander)")
    if b is not None:
        restore_struct(b.data, "behaviour.data", data)
        restore_struct(b.flowers, "behaviour.flowers", data)
        restore_struct(b.params, "behaviour.params", data)
        b.frame.assign(data["behaviour.frame"])
    world.frame = int(data["world.frame"])


