"""What a trajectory holds: its per-frame and static arrays with their units, the enums it stores by value, the
versions it records, and its attributes flattened into ``.npz`` entries (``attrs.seed``, ...) and back."""

from __future__ import annotations

from importlib.metadata import version

import numpy as np

from .outputs import suffixes

FORMAT = "warpfly-trajectory"
VERSION = 1
SUFFIXES = suffixes("zarr", "npz")  # (warpfly.outputs, the registry)
VERSIONS = ("warpfly", "warp-lang", "numpy", "zarr")
CHUNK_BYTES = 8 << 20  # a Zarr chunk holds about this many bytes of the largest per-frame array

# per-frame arrays: name -> (dtype, per-butterfly shape, unit, what it is). Angles are float64 degrees: the
# kernels' float32 radians convert to them and back exactly, so a replay poses every butterfly as the run did.
FRAME_FIELDS = {
    "pos_cm": ("f4", (3,), "cm", "centre of mass"),
    "vel_cm_s": ("f4", (3,), "cm/s", "velocity"),
    "yaw_deg": ("f8", (), "deg", "heading, 0 = +x, counter-clockwise seen from above"),
    "pitch_deg": ("f8", (), "deg", "body pitch (offset + pitching)"),
    "flap_deg": ("f8", (), "deg", "flapping angle"),
    "feather_deg": ("f8", (), "deg", "feathering angle"),
    "phase": ("f4", (), "1", "beat phase in [0, 1), 0 = top of the stroke"),
    "mode": ("i1", (), "enum", "flight mode (enums.mode)"),
    "cp_index": ("i4", (), "1", "index of the current control point"),
    "cp_passed": ("i4", (), "1", "control points reached so far"),
    "perch": ("i1", (), "1", "1: standing on a flower"),
}
BEHAVIOUR_FIELDS = {
    "behaviour": ("i1", (), "enum", "behaviour state (enums.behaviour)"),
    "flower": ("i4", (), "1", "flower approached or fed on (index into the flower arrays), -1: none"),
    "feeds": ("i4", (), "1", "landings so far"),
}
ENUM_OF = {"mode": "mode", "behaviour": "behaviour", "flower_kind": "flower_kind"}
# every chunk stored, zeros too (Zarr skips chunks equal to the fill value): a missing chunk is then damage, never
# frames of zeros (attribute ``every_chunk``)
EVERY_CHUNK = {"write_empty_chunks": True}
ANGLES = ("yaw", "pitch", "flap", "feather")
DEGREES = tuple(f"{a}_deg" for a in ANGLES)
DEGREES_MAX = 1.0e6  # [deg]: a recorded angle beyond this is damage (yaw accumulates turns, and no more)
POSITION_MAX = 1.0e7  # [cm]: 100 km, the bound of a run without a world (a world's is smaller)
FRAMES_MAX = 36000 * 12000  # a scene's longest clip at the highest --fps of simulate


def enums() -> dict[str, dict[str, int]]:
    """The enums trajectories store by value: flight mode, behaviour state, flower kind (name -> value)."""
    from .assets.flowers import FLOWER_KINDS
    from .kernels.types import Behaviour, Mode

    return {"mode": {m.name: int(m) for m in Mode}, "behaviour": {b.name: int(b) for b in Behaviour},
            "flower_kind": {k: i for i, k in enumerate(FLOWER_KINDS)}}


def frame_values(swarm, behaviour=None) -> dict[str, np.ndarray]:
    """One frame of a swarm (and its behaviours) as the trajectory's arrays (host copies)."""
    s = swarm.state
    out = {"pos_cm": s.pos.numpy(), "vel_cm_s": s.vel.numpy(), "phase": s.phase.numpy(), "mode": s.mode.numpy(),
           "cp_index": s.cp_index.numpy(), "cp_passed": s.cp_passed.numpy(), "perch": swarm.control.perch.numpy()}
    for a in ANGLES:
        out[f"{a}_deg"] = np.degrees(getattr(s, a).numpy().astype(np.float64))
    if behaviour is not None:
        d = behaviour.data
        out |= {"behaviour": d.state.numpy(), "flower": d.flower.numpy(), "feeds": d.feeds.numpy()}
    return out


def flower_arrays(flowers: dict) -> dict[str, np.ndarray]:
    """Static arrays of the flowers as :func:`warpfly.scene.layout_flowers` lays them out."""
    return {"flower_xy_cm": np.asarray(flowers["xy"], np.float64).reshape(-1, 2),
            "flower_height_cm": np.asarray(flowers["height"], np.float64),
            "flower_kind": np.asarray(flowers["kind"], np.int8),
            "flower_color_rgb": np.asarray(flowers["color"], np.float64).reshape(-1, 3),
            "flower_capacity": np.asarray(flowers["capacity"], np.int32),
            "flower_head_radius_cm": np.asarray(flowers["head_radius"], np.float64)}


STATIC_UNITS = {"species_id": ("1", "index into attrs species"), "flower_xy_cm": ("cm", "flower stem position"),
                "flower_height_cm": ("cm", "stem height"), "flower_kind": ("enum", "flower kind (enums.flower_kind)"),
                "flower_color_rgb": ("1", "head colour, RGB in [0, 1]"),
                "flower_capacity": ("1", "butterflies that can feed at once"),
                "flower_head_radius_cm": ("cm", "head radius")}


def versions() -> dict[str, str]:
    out = {}
    for p in VERSIONS:
        try:
            out[p] = version(p)
        except Exception:  # noqa: BLE001 (a package not installed has no version to record)
            out[p] = "not installed"
    return out


# ---------------------------------------------------------------------- attributes <-> flat npz entries
def flatten(d: dict, prefix: str = "attrs") -> dict[str, np.ndarray]:
    """Nested attributes as ``.npz`` entries: ``attrs.seed``, ``attrs.enums.mode.CLIMB``, ... (real arrays)."""
    out = {}
    for k, v in d.items():
        key = f"{prefix}.{k}"
        if isinstance(v, dict):
            out |= flatten(v, key) if v else {key + ".__empty__": np.array(True)}
        else:
            out[key] = np.asarray(v)
    return out


def unflatten(entries: dict, prefix: str = "attrs") -> dict:
    out: dict = {}
    for key, value in entries.items():
        if not key.startswith(prefix + "."):
            continue
        *path, leaf = key[len(prefix) + 1:].split(".")
        node = out
        for p in path:
            node = node.setdefault(p, {})
        if leaf == "__empty__":
            continue
        v = np.asarray(value)
        node[leaf] = v.item() if v.ndim == 0 else v.tolist()
    return out
