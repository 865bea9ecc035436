"""Trajectories: a swarm's state per frame, streamed to disk as the run goes (Zarr or NumPy .npz), and read back.

Every array is named with its unit (``pos_cm``, ``vel_cm_s``, ``flap_deg``); enums are small integers whose
names are in the attributes (``enums``); the attributes also hold the scene (TOML text), seed, time step, frame
rate, versions and device, and static arrays hold the species of each butterfly and the flowers. Both formats
carry the same names: a Zarr group's attributes are the ``.npz``'s ``attrs.*`` entries (nested keys joined
with dots), and :func:`open_trajectory` reads either into the same :class:`Trajectory`.

Writing streams: ``.zarr`` keeps one chunk of frames per array in memory (chunks of whole frames, compressed
with Blosc/zstd), ``.npz`` appends each frame to one raw ``.npy`` file per array and zips them at the end, so
memory does not grow with the number of frames. The output appears under its name only when complete (before
that it lives under a hidden temporary name beside it, which a checkpoint can point to for resuming).
"""

from __future__ import annotations

import json
import math
import os
import re
import shutil
import tempfile
import zipfile
from importlib.metadata import version
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .io import atomic_output, check_output_path, publish

FORMAT = "warpfly-trajectory"
VERSION = 1
SUFFIXES = (".zarr", ".npz")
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


# ---------------------------------------------------------------------- writing
def check_path(path, what: str = "--out") -> Path:
    """Validates a trajectory output before any work: .zarr (a folder; an existing one must be a trajectory,
    which is replaced) or .npz, in a writable folder."""
    p = Path(path)
    if p.suffix.lower() == ".zarr" and p.exists():
        if not (p / "zarr.json").is_file() or json.loads((p / "zarr.json").read_text()).get("attributes", {}).get(
                "format") != FORMAT:
            raise ConfigError(f"{what} = {str(path)!r}: exists and is not a warpfly trajectory (not replaced)")
        parent = p.parent
        if not os.access(parent, os.W_OK | os.X_OK):
            raise ConfigError(f"{what} = {str(path)!r}: the folder {str(parent)!r} is not writable")
        return p
    return check_output_path(p, SUFFIXES, what)


def publish_folder(tmp: Path, path: Path) -> None:
    """Moves a finished folder into place; an older one under that name is replaced (moved aside first, then
    removed), so the name always holds a complete folder."""
    old = None
    if path.exists():
        old = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".old", dir=path.parent))
        os.replace(path, old / path.name)
    try:
        publish(tmp, path)
    except BaseException:  # the older folder goes back under its name
        if old is not None and not path.exists():
            os.replace(old / path.name, path)
        raise
    finally:
        if old is not None:
            shutil.rmtree(old, ignore_errors=True)


class TrajectoryWriter:
    """Streams a trajectory to ``path`` (.zarr or .npz) frame by frame; ``commit()`` moves it into place,
    ``abort()`` removes it.

    Args:
        path: the output (validated by :func:`check_path`).
        n: butterflies.
        frames: frames that will be written (the arrays' first axis).
        fields: per-frame arrays: name -> (dtype, per-butterfly shape, unit, description).
        static: arrays written once (species ids, flowers).
        attrs: attributes (JSON-able: scene text, seed, versions...).
        resume: a :meth:`cursor` of an earlier writer: continue writing its temporary output.
    """

    def __init__(self, path, *, n: int, frames: int, fields: dict, static: dict | None = None,
                 attrs: dict | None = None, resume: dict | None = None, chunk_frames: int | None = None):
        self.path = Path(path)
        self.kind = self.path.suffix.lower().lstrip(".")
        self.n, self.frames, self.fields = n, frames, dict(fields)
        largest = max(np.dtype(dt).itemsize * int(np.prod(shape, dtype=int)) for dt, shape, *_ in fields.values()) * n
        self.chunk_frames = chunk_frames or int(np.clip(CHUNK_BYTES // max(largest, 1), 1, 256))
        if resume is not None:
            self.tmp = Path(resume["tmp"])
            self.written = int(resume["frames"])
            self.resume_label = resume.get("label", "checkpoint")
            self._check_partial(static or {}, attrs or {})
            self._open(create=False)
        else:
            self.written = 0
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent))
            try:
                self._open(create=True, static=static or {}, attrs=attrs or {})
            except BaseException:  # a failure or a signal (warpfly.signals) while it is being laid out
                self.abort()
                raise

    def _check_partial(self, static: dict, attrs: dict) -> None:
        """The partial output a checkpoint points to, before anything is written to it: a hidden folder beside the
        output of this writer's name pattern, laid out for these butterflies and frames, holding the frames the
        cursor says were written (never another folder, which a commit would move or zip and remove)."""
        tmp, out = self.tmp, self.path
        where = f"{self.resume_label}: its partial output {str(tmp)!r}"
        pattern = re.compile(re.escape(f".{out.name}.") + r"[A-Za-z0-9_]+\.partial")
        if tmp.parent.resolve() != out.parent.resolve() or not pattern.fullmatch(tmp.name):
            raise ConfigError(f"{where}: not the hidden partial output of {str(out)!r} (cannot resume)")
        if not tmp.is_dir() or tmp.is_symlink():
            raise ConfigError(f"{where}: is gone (cannot resume)")
        if not 1 <= self.written <= self.frames:
            raise ConfigError(f"{where}: its cursor says {self.written} of {self.frames} frames")
        shapes = {k: (self.frames, self.n, *shape) for k, (_, shape, *_) in self.fields.items()} | {"time_s": (self.frames,)}
        dtypes = {k: np.dtype(v[0]) for k, v in self.fields.items()} | {"time_s": np.dtype("f8")}
        try:
            if self.kind == "zarr":
                meta = json.loads((tmp / "zarr.json").read_text())
                a = meta.get("attributes", {})
                if a.get("format") != FORMAT or a.get("butterflies") != self.n or a.get("frames") != self.frames:
                    raise ConfigError(f"{where}: holds {a.get('butterflies')} butterflies and {a.get('frames')} frames, "
                                      f"the run {self.n} and {self.frames} (cannot resume)")
                for k, shape in shapes.items():
                    m = json.loads((tmp / k / "zarr.json").read_text())
                    if tuple(m.get("shape", ())) != shape or np.dtype(m.get("data_type")) != dtypes[k]:
                        raise ConfigError(f"{where}: {k} is {m.get('data_type')} {tuple(m.get('shape', ()))}, the run "
                                          f"writes {dtypes[k]} {shape} (cannot resume)")
            else:
                for k, shape in shapes.items():
                    with open(tmp / f"{k}.npy", "rb") as fh:
                        np.lib.format.read_magic(fh)
                        got, _, dt = np.lib.format.read_array_header_2_0(fh)
                        header = fh.tell()
                    if tuple(got) != shape or dt != dtypes[k]:
                        raise ConfigError(f"{where}: {k} is {dt} {tuple(got)}, the run writes {dtypes[k]} {shape} "
                                          "(cannot resume)")
                    frame_bytes = dtypes[k].itemsize * int(np.prod(shape[1:], dtype=int))
                    if (tmp / f"{k}.npy").stat().st_size < header + self.written * frame_bytes:
                        raise ConfigError(f"{where}: {k} holds fewer than the {self.written} frames its cursor says "
                                          "(cannot resume)")
            self._check_same_run(static, attrs, where)
        except ConfigError:
            raise
        except (OSError, ValueError, TypeError, AttributeError, KeyError) as err:
            raise ConfigError(f"{where}: damaged ({type(err).__name__}: {' '.join(str(err).split())}; cannot resume)") from None

    def _check_same_run(self, static: dict, attrs: dict, where: str) -> None:
        """The partial output was written by the run being resumed: the same species per butterfly, flowers, scene,
        species names, seed and rates."""
        tmp = self.tmp
        if self.kind == "zarr":
            import zarr

            g = zarr.open_group(str(tmp), mode="r")
            stored = dict(g.attrs)

            def array(k):
                return np.asarray(g[k][...])
        else:
            stored = unflatten({f.name[:-4]: np.load(f, allow_pickle=False) for f in tmp.glob("attrs.*.npy")})

            def array(k):
                return np.load(tmp / f"{k}.npy", allow_pickle=False)
        for k, v in static.items():
            got = array(k)
            if got.shape != np.shape(v) or not np.array_equal(got, v):
                raise ConfigError(f"{where}: its {k} is not the resumed run's (a checkpoint of another run; cannot "
                                  "resume)")
        for k in ("scene_toml", "species", "seed", "fps", "substeps_per_frame", "coefficients"):
            if k in attrs and json.dumps(stored.get(k)) != json.dumps(attrs[k]):
                raise ConfigError(f"{where}: its {k} is not the resumed run's (a checkpoint of another run; cannot "
                                  "resume)")

    # ------------------------------------------------------------------ layout
    def _units(self) -> dict:
        return {k: v[2] for k, v in self.fields.items()} | {"time_s": "s"}

    def _open(self, create: bool, static: dict | None = None, attrs: dict | None = None) -> None:
        shapes = {k: (self.frames, self.n, *shape) for k, (dt, shape, *_) in self.fields.items()}
        shapes["time_s"] = (self.frames,)
        dtypes = {k: np.dtype(v[0]) for k, v in self.fields.items()} | {"time_s": np.dtype("f8")}
        self._buf = {k: np.zeros((self.chunk_frames, *shapes[k][1:]), dtypes[k]) for k in shapes}
        self._buf_start, self._buf_count = self.written, 0
        full_attrs = None
        if create:
            full_attrs = {"format": FORMAT, "version": VERSION, "frames": self.frames, "butterflies": self.n,
                          "every_chunk": True,
                          "enums": enums(), "units": self._units() | {k: v[0] for k, v in STATIC_UNITS.items()},
                          **(attrs or {})}
        if self.kind == "zarr":
            import zarr
            from zarr.codecs import BloscCodec, Crc32cCodec

            if create:
                g = zarr.open_group(str(self.tmp), mode="w")
                # a checksum per chunk: a flipped byte is an error when read, never other numbers
                comp = [BloscCodec(cname="zstd", clevel=3, shuffle="shuffle"), Crc32cCodec()]
                for k, shape in shapes.items():
                    a = g.create_array(k, shape=shape, dtype=dtypes[k], chunks=(self.chunk_frames, *shape[1:]),
                                       compressors=comp, fill_value=0, config=EVERY_CHUNK)
                    a.attrs.update(self._array_attrs(k))
                for k, v in (static or {}).items():
                    a = g.create_array(k, shape=v.shape, dtype=v.dtype, compressors=comp, fill_value=0,
                                       config=EVERY_CHUNK)
                    if v.size:
                        a[...] = v
                    a.attrs.update(self._array_attrs(k))
                g.attrs.update(full_attrs)
            self._group = zarr.open_group(str(self.tmp), mode="r+")
            self._arrays = {k: self._group[k].with_config(EVERY_CHUNK) for k in shapes}
        else:
            self._files = {}
            self._frame_bytes = {k: dtypes[k].itemsize * int(np.prod(shapes[k][1:], dtype=int)) for k in shapes}
            if create:
                for k, v in (static or {}).items():
                    np.save(self.tmp / f"{k}.npy", v)
                for k, v in flatten(full_attrs).items():
                    np.save(self.tmp / f"{k}.npy", v)
            for k in shapes:
                f = self.tmp / f"{k}.npy"
                if create:
                    with open(f, "wb") as fh:
                        np.lib.format.write_array_header_2_0(
                            fh, {"descr": np.lib.format.dtype_to_descr(dtypes[k]), "fortran_order": False,
                                 "shape": shapes[k]})
                fh = open(f, "r+b")
                np.lib.format.read_magic(fh)
                np.lib.format.read_array_header_2_0(fh)
                self._header = getattr(self, "_header", {})
                self._header[k] = fh.tell()
                fh.seek(self._header[k] + self.written * self._frame_bytes[k])
                fh.truncate()
                self._files[k] = fh

    def _array_attrs(self, k: str) -> dict:
        if k == "time_s":
            return {"unit": "s", "description": "simulated time of the frame"}
        unit, desc = (self.fields[k][2], self.fields[k][3]) if k in self.fields else STATIC_UNITS.get(k, ("1", ""))
        out = {"unit": unit, "description": desc}
        if k in ENUM_OF:
            out["enum"] = enums()[ENUM_OF[k]]
        return out

    # ------------------------------------------------------------------ frames
    def write(self, values: dict[str, np.ndarray], time_s: float) -> None:
        """Appends one frame (every per-frame array; ``time_s`` the simulated time [s])."""
        from . import signals

        signals.check()  # a signal whose Terminated a finalizer swallowed (warpfly.signals.check)
        if self.written >= self.frames:
            raise ValueError(f"trajectory {self.path}: all {self.frames} frames were written")
        if self.kind == "npz":
            for k in self.fields:
                self._files[k].write(np.ascontiguousarray(values[k], dtype=self._buf[k].dtype).tobytes())
            self._files["time_s"].write(np.float64(time_s).tobytes())
        else:
            j = self._buf_count
            for k in self.fields:
                self._buf[k][j] = values[k]
            self._buf["time_s"][j] = time_s
            self._buf_count += 1
            if (self._buf_start + self._buf_count) % self.chunk_frames == 0:
                self._flush_buffer()
        self.written += 1

    def _flush_buffer(self) -> None:
        a, c = self._buf_start, self._buf_count
        if c:
            for k, arr in self._arrays.items():
                arr[a:a + c] = self._buf[k][:c]
        self._buf_start, self._buf_count = a + c, 0

    def cursor(self) -> dict:
        """Writes what is buffered and returns where the output stands (for a checkpoint)."""
        if self.kind == "zarr":
            self._flush_buffer()
        else:
            for fh in self._files.values():
                fh.flush()
                os.fsync(fh.fileno())
        return {"tmp": str(self.tmp.resolve()), "frames": self.written, "path": str(self.path.resolve())}

    def _close_files(self, *, raising: bool = True) -> None:
        """Closes every open array file (all of them, whichever fails); the first error goes on if ``raising``."""
        files, self._files = getattr(self, "_files", {}), {}
        first = None
        for fh in files.values():
            try:
                fh.close()
            except OSError as err:  # (a full disk: the close's flush fails)
                first = first or err
        if first is not None and raising:
            raise first

    def commit(self) -> Path:
        """Finishes the output and moves it into place (its ``complete`` attribute says all frames are there)."""
        if self.written != self.frames:
            raise ValueError(f"trajectory {self.path}: {self.written} of {self.frames} frames written")
        if self.kind == "zarr":
            self._flush_buffer()
            self._group.attrs["complete"] = True
            publish_folder(self.tmp, self.path)
        else:
            self._close_files()
            np.save(self.tmp / "attrs.complete.npy", np.asarray(True))
            with atomic_output(self.path) as out:
                with zipfile.ZipFile(out, "w", compression=zipfile.ZIP_DEFLATED, compresslevel=1, allowZip64=True) as zf:
                    for f in sorted(self.tmp.iterdir()):
                        zf.write(f, arcname=f.name)
            shutil.rmtree(self.tmp, ignore_errors=True)
        return self.path

    def keep(self) -> None:
        """Leaves the temporary output for a later resume (after an interruption with a checkpoint)."""
        if self.kind == "zarr":
            self._flush_buffer()
        self._close_files()

    def abort(self) -> None:
        """Removes the temporary output (whatever closing its files says: on a full disk their flush fails)."""
        self._close_files(raising=False)
        shutil.rmtree(self.tmp, ignore_errors=True)


# ---------------------------------------------------------------------- reading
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
