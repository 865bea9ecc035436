"""Checkpoints: the complete state of a run in one file, so that it can be resumed where it stopped.

Every ``wp.struct`` a run owns (the swarm's state, control and bounds, the behaviours' data, flowers with their
occupancy, and parameters) is saved field by field by iterating the struct's declared fields, so a field added
to a struct is included without touching this module. Besides the structs: integer counters (substeps, frames,
the behaviour kernel's frame counter, which seeds its random draws), the NumPy generator's state and the run's
description (scene text, fps, device). On the CPU a resumed run is bit-identical to an uninterrupted one.

The file is an uncompressed ``.npz`` (one array per struct field, ``<struct>.<field>``) with a JSON ``meta``
entry; it is written atomically (:func:`warpfly.io.atomic_output`), so a crash while saving keeps the last one.
The structs field by field are in :mod:`warpfly.checkpoint_structs`, the check of the description in
:mod:`warpfly.checkpoint_meta`.
"""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from .checkpoint_meta import check_meta
from .checkpoint_structs import Entries, assign_struct, check_counter, check_struct, refuse, restore_struct, save_struct
from .errors import ConfigError
from .io import atomic_output, check_output_path
from .limits import NUMBER_MAX

FORMAT = "warpfly-checkpoint"
VERSION = 1
SUFFIXES = (".npz",)

__all__ = ["Periodic", "check_path", "check_swarm", "read", "read_meta", "refuse", "restore_struct", "restore_swarm",
           "restore_world", "save_struct", "stored_device", "swarm_arrays", "world_arrays", "write"]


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
    check_counter(data, "swarm.steps")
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
    assign_struct(swarm.state, "swarm.state", data)
    assign_struct(swarm.control, "swarm.control", data)
    assign_struct(swarm.bounds, "swarm.bounds", data)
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
    frame = check_counter(data, "world.frame")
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
        assign_struct(b.data, "behaviour.data", data)
        assign_struct(b.flowers, "behaviour.flowers", data)
        assign_struct(b.params, "behaviour.params", data)
        b.frame.assign(data["behaviour.frame"])
    world.frame = int(data["world.frame"])
