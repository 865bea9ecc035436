"""Writing a trajectory: the output checked before any work, then streamed frame by frame (``.zarr``: one chunk of
frames per array in memory; ``.npz``: one raw ``.npy`` per array, zipped at the end) under a hidden temporary name,
moved into place only when complete; a checkpoint's cursor resumes the temporary output after checking it is the
same run's."""

from __future__ import annotations

import json
import os
import re
import shutil
import tempfile
import zipfile
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .io import atomic_output, check_output_path, publish
from .sinks import Sink
from .trajectory_fields import (CHUNK_BYTES, ENUM_OF, EVERY_CHUNK, FORMAT, STATIC_UNITS, SUFFIXES, VERSION, enums,
                                flatten, unflatten)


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


class TrajectoryWriter(Sink):
    """Streams a trajectory to ``path`` (.zarr or .npz) frame by frame (warpfly.sinks' protocol): ``open()`` lays
    out the temporary output (or checks the one a cursor resumes; ``write`` opens it too), ``commit()`` moves it
    into place, ``abort()`` removes it, ``keep()`` leaves it for a resume.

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
        self._static, self._attrs, self._resume = static or {}, attrs or {}, resume
        self.written = 0 if resume is None else int(resume["frames"])
        self.tmp: Path | None = None

    def open(self) -> TrajectoryWriter:
        if self.tmp is not None:
            return self
        if self._resume is not None:
            tmp = Path(self._resume["tmp"])
            self.resume_label = self._resume.get("label", "checkpoint")
            self._check_partial(tmp, self._static, self._attrs)
            self.tmp = tmp
            self._open(create=False)
            return self
        self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name}.", suffix=".partial", dir=self.path.parent))
        try:
            self._open(create=True, static=self._static, attrs=self._attrs)
        except BaseException:  # a failure or a signal (warpfly.signals) while it is being laid out
            self.abort()
            raise
        return self

    def _check_partial(self, tmp: Path, static: dict, attrs: dict) -> None:
        """The partial output a checkpoint points to, before anything is written to it: a hidden folder beside the
        output of this writer's name pattern, laid out for these butterflies and frames, holding the frames the
        cursor says were written (never another folder, which a commit would move or zip and remove)."""
        out = self.path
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
            self._check_same_run(tmp, static, attrs, where)
        except ConfigError:
            raise
        except (OSError, ValueError, TypeError, AttributeError, KeyError) as err:
            raise ConfigError(f"{where}: damaged ({type(err).__name__}: {' '.join(str(err).split())}; cannot resume)") from None

    def _check_same_run(self, tmp: Path, static: dict, attrs: dict, where: str) -> None:
        """The partial output was written by the run being resumed: the same species per butterfly, flowers, scene,
        species names, seed and rates."""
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

        self.open()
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

    def commit(self, sidecar: str | None = None) -> Path:
        """Finishes the output and moves it into place (its ``complete`` attribute says all frames are there; a
        trajectory carries its description in its attributes, so ``sidecar`` must be None)."""
        if sidecar is not None:
            raise ValueError(f"trajectory {self.path}: a trajectory has no sidecar")
        self.open()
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
        if self.tmp is None:
            return
        if self.kind == "zarr":
            self._flush_buffer()
        self._close_files()

    def abort(self) -> None:
        """Removes the temporary output (whatever closing its files says: on a full disk their flush fails)."""
        self._close_files(raising=False)
        if self.tmp is not None:
            shutil.rmtree(self.tmp, ignore_errors=True)
