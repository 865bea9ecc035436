"""Reading a trajectory back: :func:`open_trajectory` opens a ``.zarr`` or ``.npz`` into the same
:class:`Trajectory`, whose ``verify`` checks the whole of it (shapes, dtypes, chunks, ranges, the scene) before
it is replayed or exported."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .trajectory_fields import (BEHAVIOUR_FIELDS, DEGREES, DEGREES_MAX, ENUM_OF, FORMAT, FRAME_FIELDS, FRAMES_MAX,
                                POSITION_MAX, STATIC_UNITS, VERSION, enums, unflatten)


class Trajectory:
    """A trajectory read back (:func:`open_trajectory`): arrays by name (``traj["pos_cm"]``: a NumPy array, or
    for Zarr a lazy array that slices to NumPy), ``attrs`` (the metadata), and helpers.

    Attributes:
        path, format ("zarr" or "npz"), attrs, names (array names), frames, n (butterflies).
    """

    def __init__(self, path: Path, fmt: str, arrays, attrs: dict, names: list[str], closer=None):
        self.path, self.format, self._arrays, self.attrs, self.names = path, fmt, arrays, attrs, names
        self._closer = closer
        self.frames = int(self.attrs.get("frames", 0))
        self.n = int(self.attrs.get("butterflies", 0))
        self.verified = False

    def __getitem__(self, name: str):
        if name not in self.names:
            raise KeyError(f"{self.path}: no array {name!r} (arrays: {', '.join(self.names)})")
        return self._arrays[name]

    def __contains__(self, name: str) -> bool:
        return name in self.names

    def array(self, name: str) -> np.ndarray:
        """A whole array as NumPy."""
        return np.asarray(self[name][...])

    def frame(self, k: int, names=None) -> dict[str, np.ndarray]:
        """The per-frame arrays of frame ``k`` (default: all of them)."""
        names = names or [n for n in self.names if n in self.attrs["units"] and n not in STATIC_UNITS and n != "time_s"]
        return {name: np.asarray(self[name][k]) for name in names}

    def enum(self, name: str) -> dict[str, int]:
        """An enum's names and values (``mode``, ``behaviour``, ``flower_kind``)."""
        return dict(self.attrs["enums"][name])

    @property
    def fps(self) -> float:
        return float(self.attrs["fps"])

    @property
    def species(self) -> list[str]:
        return list(self.attrs["species"])

    @property
    def complete(self) -> bool:
        return bool(self.attrs.get("complete", False))

    def flowers(self) -> dict[str, np.ndarray]:
        """The flowers in the layout :func:`warpfly.scene.layout_flowers` gives (what the renderer reads)."""
        return {"xy": self.array("flower_xy_cm"), "height": self.array("flower_height_cm"),
                "kind": self.array("flower_kind").astype(int), "color": self.array("flower_color_rgb"),
                "capacity": self.array("flower_capacity").astype(int),
                "head_radius": self.array("flower_head_radius_cm")}

    def verify(self, what: str = "--from") -> None:
        """Checks the whole trajectory before it is replayed or exported (one line naming the file, the entry and
        what is wrong, else nothing): complete, its attributes in range, every array there with the shape its
        attributes give (frames, butterflies, flowers) and its dtype, every Zarr chunk stored (a deleted chunk
        reads as zeros), every number finite, positions within 100 km, speeds below blow-up, phases in [0, 1],
        enums, species and flower indices known, time not going back. Read block by block (memory: one chunk)."""
        from .assets.flowers import FLOWER_KINDS
        from .kernels.types import MAX_SPEED

        label = f"{what} = {str(self.path)!r}"

        def bad(entry: str, why: str):
            raise ConfigError(f"{label}: {entry}: {why}")

        a = self.attrs
        if a.get("version") != VERSION:
            bad("attrs.version", f"= {a.get('version')!r}, this warpfly reads {VERSION}")
        if a.get("complete") is not True:
            bad("attrs.complete", "the trajectory is incomplete (its run did not finish, or it was damaged); "
                                  "nothing is replayed or exported from it")

        def whole(key: str, lo: int, hi: int) -> int:
            v = a.get(key)
            if not isinstance(v, int) or isinstance(v, bool) or not lo <= v <= hi:
                bad(f"attrs.{key}", f"= {v!r}: not a whole number from {lo} to {hi}")
            return v

        frames = whole("frames", 1, FRAMES_MAX)
        n = whole("butterflies", 1, 2**31 - 1)
        whole("substeps_per_frame", 1, 12000)
        fps = a.get("fps")
        if not isinstance(fps, (int, float)) or isinstance(fps, bool) or not (math.isfinite(fps) and 0 < fps <= 12000):
            bad("attrs.fps", f"= {fps!r}: not a frame rate (0 to 12000)")
        species = a.get("species")
        if not isinstance(species, list) or not species or not all(isinstance(x, str) for x in species):
            bad("attrs.species", f"= {species!r}: not a list of species names")
        behaviour = [k for k in BEHAVIOUR_FIELDS if k in self.names]
        if behaviour and len(behaviour) != len(BEHAVIOUR_FIELDS):
            bad(sorted(set(BEHAVIOUR_FIELDS) - set(behaviour))[0], "missing")
        per_frame = FRAME_FIELDS | (BEHAVIOUR_FIELDS if behaviour else {})
        for k in [*per_frame, "time_s", *STATIC_UNITS]:
            if k not in self.names:
                bad(k, "missing")
        try:
            flowers = self._shape("flower_height_cm")[:1] or (0,)
        except Exception as err:  # noqa: BLE001 (as below)
            bad("flower_height_cm", f"cannot be read ({type(err).__name__}: {' '.join(str(err).split())[:200]})")
        want = {k: ((frames, n, *shape), np.dtype(dt)) for k, (dt, shape, *_) in per_frame.items()}
        want["time_s"] = ((frames,), np.dtype("f8"))
        want |= {"species_id": ((n,), None), "flower_xy_cm": ((*flowers, 2), "f"), "flower_height_cm": (flowers, "f"),
                 "flower_kind": (flowers, "i"), "flower_color_rgb": ((*flowers, 3), "f"),
                 "flower_capacity": (flowers, "i"), "flower_head_radius_cm": (flowers, "f")}
        for k, (shape, dtype) in want.items():
            try:
                got, dt = self._shape(k), self._dtype(k)
            except Exception as err:  # noqa: BLE001 (a damaged member or array header: any reader's error)
                bad(k, f"cannot be read ({type(err).__name__}: {' '.join(str(err).split())[:200]})")
            if len(got) >= 2 and len(shape) >= 2 and got[1] != shape[1] and got[0] == shape[0]:
                bad(k, f"{got[1]} butterflies, attrs.butterflies says {n}")
            if got != tuple(shape):
                bad(k, f"shape {got}, its attributes give {tuple(shape)}")
            if dtype is None or isinstance(dtype, str):  # a kind: integers, or floats of any width
                ok = dt.kind in ("iu" if dtype in (None, "i") else "f")
            else:
                ok = dt == dtype
            if not ok:
                bad(k, f"dtype {dt}, expected {dtype or 'integers'}")
        if self.format == "zarr":
            for k in (want if a.get("every_chunk") else ["pos_cm"]):
                arr = self._arrays[k]
                if arr.nchunks_initialized != arr.nchunks:
                    bad(k, f"{arr.nchunks - arr.nchunks_initialized} of its {arr.nchunks} chunks are missing "
                           "(deleted, or never written): they would read as zeros")
        f = flowers[0]
        ranges = {"pos_cm": (-POSITION_MAX, POSITION_MAX, "beyond 100 km"), "phase": (0.0, 1.0, "a beat phase is in [0, 1]"),
                  "mode": None, "behaviour": None, "species_id": (0, len(species) - 1, f"not a species of attrs.species"),
                  "flower": (-1, f - 1, f"not a flower (the trajectory has {f})"),
                  "flower_kind": (0, len(FLOWER_KINDS) - 1, "not a flower kind"), "flower_color_rgb": (0.0, 1.0, "not a colour in [0, 1]"),
                  "perch": (0, 1, "must be 0 or 1"), "cp_index": (0, 2**31 - 1, "negative"), "cp_passed": (0, 2**31 - 1, "negative"),
                  "feeds": (0, 2**31 - 1, "negative"), "flower_capacity": (0, 2**31 - 1, "negative"),
                  "flower_height_cm": (0.0, POSITION_MAX, "not a height"), "flower_head_radius_cm": (0.0, POSITION_MAX, "not a radius"),
                  "flower_xy_cm": (-POSITION_MAX, POSITION_MAX, "beyond 100 km")}
        for k in DEGREES:
            ranges[k] = (-DEGREES_MAX, DEGREES_MAX, f"beyond +-{DEGREES_MAX:g} degrees")
        enum_values = {k: set(self.attrs.get("enums", {}).get(ENUM_OF[k], {}).values()) or set(enums()[ENUM_OF[k]].values())
                       for k in ("mode", "behaviour")}
        last_t = -math.inf
        dt = a.get("dt_s")
        frame_dt = (a["substeps_per_frame"] * dt if isinstance(dt, float) and math.isfinite(dt) and 0 < dt < 1
                    else None)
        for k in want:
            for start, block in self._blocks(k, bad):
                if block.dtype.kind == "f" and not np.isfinite(block).all():
                    i = int(np.flatnonzero(~np.isfinite(block).ravel())[0])
                    bad(k, f"a value that is not finite (NaN or infinity) at {self._where(k, block, start, i)}")
                if k == "vel_cm_s":
                    speed = np.linalg.norm(block.astype(np.float64), axis=-1)
                    if (speed > float(MAX_SPEED)).any():
                        i = int(np.argmax(speed.ravel()))
                        bad(k, f"{speed.ravel()[i]:.3g} cm/s at {self._where(k, speed, start, i)} (blow-up is above "
                               f"{float(MAX_SPEED):g})")
                elif k == "time_s":
                    d = np.diff(np.concatenate([[last_t], block]))
                    if (d < 0).any():
                        bad(k, f"goes back in time at frame {start + int(np.flatnonzero(d < 0)[0])}")
                    last_t = float(block[-1]) if block.size else last_t
                    if frame_dt is not None:  # frame k is k frames of substeps after frame 0
                        expected = (start + np.arange(block.size)) * frame_dt
                        off = np.abs(block - expected) > 1e-9 * (1.0 + np.abs(expected))
                        if off.any():
                            j = int(np.flatnonzero(off)[0])
                            bad(k, f"frame {start + j} at {block[j]:.6g} s, its frame rate puts it at {expected[j]:.6g} s")
                elif k in enum_values:
                    wrong = ~np.isin(block, list(enum_values[k]))
                    if wrong.any():
                        i = int(np.flatnonzero(wrong.ravel())[0])
                        bad(k, f"{block.ravel()[i]} at {self._where(k, block, start, i)}: not a {ENUM_OF[k]} value")
                elif k in ranges:
                    lo, hi, why = ranges[k]
                    wrong = (block < lo) | (block > hi)
                    if wrong.any():
                        i = int(np.flatnonzero(wrong.ravel())[0])
                        x = block.ravel()[i]
                        bad(k, f"{f'{x:.6g}' if block.dtype.kind == 'f' else x} at {self._where(k, block, start, i)}: "
                               f"{why}")
        if "scene_toml" in a:
            self._check_scene(bad, n, f, species)
        self.verified = True

    def _check_scene(self, bad, n: int, flowers: int, species: list) -> None:
        """The scene in the attributes is the one the arrays were simulated from: its species, population per
        species and flowers are the arrays'."""
        try:
            loaded = self.load_scene()
        except ConfigError as err:
            bad("attrs.scene_toml", str(err))
        mix = loaded.scene.population.mix
        if loaded.species_names != species:
            bad("attrs.scene_toml", f"its species {loaded.species_names} are not attrs.species {species}")
        counts = np.bincount(np.asarray(self._arrays["species_id"][...]).astype(np.int64).clip(0), minlength=len(species))
        want = [mix[k] for k in loaded.species_names]
        if sum(want) != n or counts[:len(want)].tolist() != want:
            bad("attrs.scene_toml", f"its population {dict(zip(loaded.species_names, want))} is not the arrays' "
                                    f"({n} butterflies, {dict(zip(species, counts.tolist()))} by species_id)")
        if loaded.scene.behaviour.mode == "visit" and len(loaded.flowers["height"]) != flowers:
            bad("attrs.scene_toml", f"its {len(loaded.flowers['height'])} flowers are not the arrays' {flowers}")

    def _shape(self, k: str) -> tuple:
        if self.format == "zarr":
            return tuple(self._arrays[k].shape)
        return tuple(self._npz_header(k)[0])

    def _dtype(self, k: str) -> np.dtype:
        return np.dtype(self._arrays[k].dtype) if self.format == "zarr" else np.dtype(self._npz_header(k)[1])

    def _npz_header(self, k: str):
        """(shape, dtype) of an .npz member from its header alone (its data not read)."""
        cache = self.__dict__.setdefault("_headers", {})
        if k not in cache:
            with self._arrays.zip.open(f"{k}.npy") as fh:
                version = np.lib.format.read_magic(fh)
                read = np.lib.format.read_array_header_1_0 if version == (1, 0) else np.lib.format.read_array_header_2_0
                shape, _, dtype = read(fh)
            cache[k] = (tuple(shape), dtype)
        return cache[k]

    def _blocks(self, k: str, bad):
        """(first frame, block) over an array: Zarr one chunk of frames at a time, .npz the whole member."""
        try:
            arr = self._arrays[k]
            if self.format == "zarr" and arr.ndim and arr.shape[0] and arr.chunks[0] < arr.shape[0]:
                step = arr.chunks[0]
                for a0 in range(0, arr.shape[0], step):
                    yield a0, np.asarray(arr[a0:a0 + step])
            else:
                yield 0, np.asarray(arr[...])
        except ConfigError:
            raise
        except Exception as err:  # noqa: BLE001 (a damaged chunk or member: any decoder's error)
            bad(k, f"cannot be read ({type(err).__name__}: {' '.join(str(err).split())[:200]})")

    @staticmethod
    def _where(k: str, block: np.ndarray, start: int, i: int) -> str:
        if k in STATIC_UNITS:
            return f"entry {np.unravel_index(i, block.shape)[0]}"
        idx = np.unravel_index(i, block.shape)
        return f"frame {start + int(idx[0])}" + (f", butterfly {int(idx[1])}" if len(idx) > 1 else "")

    def load_scene(self, overrides: dict | None = None):
        """The scene the trajectory was simulated from (a :class:`warpfly.scene.LoadedScene`), with overrides."""
        from .scene import parse_scene

        if "scene_toml" not in self.attrs:
            raise ConfigError(f"{self.path}: this trajectory was not simulated from a scene (simulate --scene)")
        return parse_scene(self.attrs["scene_toml"], f"{self.path} (its scene)", overrides)

    def close(self) -> None:
        if self._closer is not None:
            self._closer()
            self._closer = None

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def open_trajectory(path) -> Trajectory:
    """Opens a trajectory written by ``warpfly simulate --out`` (.zarr or .npz): the same :class:`Trajectory`
    for both; a clear error if the path is neither."""
    p = Path(path)
    if not p.exists():
        raise ConfigError(f"trajectory {str(path)!r}: no such file or folder")
    try:
        if p.is_dir():
            import zarr

            g = zarr.open_group(str(p), mode="r")
            attrs = dict(g.attrs)
            # the arrays opened one by one (the group's own listing opens them concurrently on zarr's event loop:
            # when one fails, the rest are left pending and die at exit, ~150 lines of asyncio tracebacks after
            # the one-line error)
            names = sorted(d.name for d in p.iterdir() if (d / "zarr.json").is_file()
                           and json.loads((d / "zarr.json").read_text()).get("node_type") == "array")
            t = Trajectory(p, "zarr", {k: zarr.open_array(str(p / k), mode="r") for k in names}, attrs, names)
        else:
            z = np.load(p, allow_pickle=False)
            attrs = unflatten({k: z[k] for k in z.files if k.startswith("attrs.")})
            names = [k for k in z.files if not k.startswith("attrs.")]
            t = Trajectory(p, "npz", z, attrs, names, closer=z.close)
    except ConfigError:
        raise
    except Exception as err:  # noqa: BLE001 (any unreadable input is a user error here)
        raise ConfigError(f"trajectory {str(path)!r}: cannot be read ({type(err).__name__}: {err})") from None
    if t.attrs.get("format") != FORMAT:
        t.close()
        raise ConfigError(f"trajectory {str(path)!r}: not a warpfly trajectory (no format attribute {FORMAT!r})")
    return t
