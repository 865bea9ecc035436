"""Output paths: validated before any work starts, written under a temporary name and moved into place.

What a user already has is never deleted or replaced unless the new output is complete: files are written
beside their target under a hidden temporary name and renamed over it only when finished (and, for videos,
verified); a PNG folder is written only where there is nothing, an empty folder, or a PNG sequence warpfly
wrote before. A failure or a signal (warpfly.signals) removes the temporary file.
"""

from __future__ import annotations

import contextlib
import json
import math
import os
import re
import shutil
import tempfile
from pathlib import Path

from .errors import ConfigError, OutputError
from .outputs import suffixes

__all__ = ["EXPORT_SUFFIXES", "GLB_SUFFIXES", "PNG_FRAME", "PNG_SIDECAR", "USD_SUFFIXES", "atomic_output",
           "check_distinct", "check_output_path", "check_png_folder", "check_writable_folder", "publish", "remove",
           "strict_json", "sweep", "temp_file", "temp_folder", "write_error"]

# what a PNG sequence folder of warpfly's holds (warpfly.video): a folder holding only these may be replaced
PNG_FRAME = re.compile(r"frame_\d{6}\.png")
PNG_SIDECAR = "render.json"


def _folder_of(path: Path) -> Path:
    return path.parent if str(path.parent) else Path(".")


def check_writable_folder(folder: Path, what: str, value) -> None:
    """The folder exists and a file can be created in it (tried: access bits say yes for root on /proc)."""
    if not folder.is_dir():
        raise ConfigError(f"{what} = {str(value)!r}: the folder {str(folder)!r} does not exist")
    if not os.access(folder, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} = {str(value)!r}: the folder {str(folder)!r} is not writable")
    probe = None
    try:
        fd, probe = tempfile.mkstemp(prefix=".warpfly-probe.", dir=folder)
        os.close(fd)
    except OSError as err:
        raise ConfigError(f"{what} = {str(value)!r}: cannot write in the folder {str(folder)!r}: "
                          f"{err.strerror or err}") from None
    finally:
        remove(Path(probe) if probe else None)  # (also when a signal arrives in between)


def check_output_path(path: str | os.PathLike, allowed_suffixes: tuple[str, ...], what: str = "output") -> Path:
    """Fails early, naming the value, if ``path`` has a wrong extension, is a folder, or its folder is
    missing or cannot be written."""
    p = Path(path)
    if p.suffix.lower() not in allowed_suffixes:
        raise ConfigError(f"{what} = {str(path)!r}: the extension must be one of {', '.join(allowed_suffixes)}")
    if p.is_dir():
        raise ConfigError(f"{what} = {str(path)!r}: is a folder")
    check_writable_folder(_folder_of(p), what, path)
    return p


def _same(a: Path, b: Path) -> bool:
    try:
        if a.exists() and b.exists():
            return os.path.samefile(a, b)
    except OSError:
        pass
    return a.resolve() == b.resolve()


USD_SUFFIXES = suffixes("usd")  # warpfly export's outputs (warpfly.outputs, the registry)
GLB_SUFFIXES = suffixes("glb")
EXPORT_SUFFIXES = suffixes("usd", "glb")


def check_distinct(outputs: dict, inputs: dict | None = None) -> None:
    """Every output path of a command differs from every other output and from every input (option name ->
    path; None: not given), through links too: ``--out run.npz --checkpoint run.npz`` would have the last write
    replace the other."""
    outs = [(k, Path(v)) for k, v in outputs.items() if v is not None]
    ins = [(k, Path(v)) for k, v in (inputs or {}).items() if v is not None]
    for i, (name, path) in enumerate(outs):
        for other, q in outs[:i] + ins:
            if _same(path, q):
                raise ConfigError(f"{name} = {str(path)!r}: the same path as {other} ({str(q)!r}); one would "
                                  "overwrite the other")


def check_png_folder(path: str | os.PathLike, what: str = "--out") -> Path:
    """A PNG sequence goes to a new folder, an empty one, or one holding only an earlier warpfly PNG sequence
    (frame_NNNNNN.png and render.json): never the current folder or one above it, never a folder of other
    files (their names are in the error)."""
    p = Path(path)
    if p.exists() and not p.is_dir():
        raise ConfigError(f"{what} = {str(path)!r}: exists and is not a folder")
    here = Path.cwd().resolve()
    full = p.resolve()
    if p.name in ("", ".", "..") or full == here or full in here.parents:
        raise ConfigError(f"{what} = {str(path)!r}: a PNG sequence needs a folder of its own (a new or empty "
                          "one), not the current folder or one above it")
    if p.is_dir():
        others = foreign_files(p)
        if others:
            shown = ", ".join(others[:3]) + (f" and {len(others) - 3} more" if len(others) > 3 else "")
            raise ConfigError(f"{what} = {str(path)!r}: the folder holds other files ({shown}); a PNG sequence is "
                              "written only into a new or empty folder")
    check_writable_folder(_folder_of(full), what, path)
    return p


def foreign_files(folder: Path) -> list[str]:
    """Entries of ``folder`` that are not part of a warpfly PNG sequence, sorted."""
    try:
        names = os.listdir(folder)
    except OSError as err:
        raise ConfigError(f"--out = {str(folder)!r}: cannot read the folder: {err.strerror or err}") from None
    return sorted(n for n in names if not (PNG_FRAME.fullmatch(n) or n == PNG_SIDECAR) or (folder / n).is_dir())


def write_error(path: Path, err: OSError) -> OutputError:
    """The one-line error of a failed write (the output itself was not touched)."""
    return OutputError(f"writing {str(path)!r} failed: {err.strerror or err}; nothing was written under that name")


# every temporary file or folder made here and not yet removed or published: a signal that lands between its
# creation and the caller's bookkeeping (``self.tmp = temp_file(...)``) cannot leak it, the CLI sweeps these
LIVE: set[Path] = set()


@contextlib.contextmanager
def _signals_held():
    """SIGINT, SIGTERM and SIGHUP held back (main thread) while a temporary path is made and registered."""
    import signal
    import threading

    sigs = {getattr(signal, n) for n in ("SIGINT", "SIGTERM", "SIGHUP") if hasattr(signal, n)}
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "pthread_sigmask"):
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, sigs)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def sweep() -> None:
    """Removes every temporary path still registered (the CLI, when a run fails or is interrupted)."""
    for tmp in list(LIVE):
        remove(tmp)


def temp_file(path: Path, suffix: str) -> Path:
    """A new hidden empty file beside ``path`` (``.NAME.XXXX<suffix>``)."""
    with _signals_held():
        try:
            fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix, dir=_folder_of(path))
        except OSError as err:
            raise write_error(path, err) from None
        os.close(fd)
        LIVE.add(Path(tmp))
    return Path(tmp)


def temp_folder(path: Path) -> Path:
    """A new hidden empty folder beside ``path`` (``.NAME.XXXX.partial``)."""
    with _signals_held():
        try:
            tmp = Path(tempfile.mkdtemp(prefix=f".{path.name}.", suffix=".partial", dir=_folder_of(path)))
        except OSError as err:
            raise write_error(path, err) from None
        LIVE.add(tmp)
    return tmp


def remove(tmp: Path | None) -> None:
    """Removes a temporary file or folder if it is there (never raises: used while unwinding)."""
    if tmp is None:
        return
    LIVE.discard(Path(tmp))
    try:
        if tmp.is_dir() and not tmp.is_symlink():
            shutil.rmtree(tmp, ignore_errors=True)
        elif tmp.exists() or tmp.is_symlink():
            tmp.unlink()
    except OSError:
        pass


def _open_permissions(tmp: Path) -> None:
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, (0o777 if Path(tmp).is_dir() else 0o666) & ~umask)


def publish(tmp: Path, path: Path) -> None:
    """Moves a finished temporary file or folder into place, with the permissions a plain open() would give.
    A folder replaces only a missing, empty or earlier warpfly PNG folder, and the earlier one is removed only
    once the new one is in place."""
    LIVE.discard(Path(tmp))  # (moved into place, or removed by its owner on a failure)
    try:
        _open_permissions(tmp)
        if not Path(tmp).is_dir():
            os.replace(tmp, path)
            return
        if not path.exists():
            os.rename(tmp, path)
            return
        if not path.is_dir() or foreign_files(path):
            raise OutputError(f"{str(path)!r} changed during the run (it now holds other files); the new frames were "
                              "not put there")
        old = temp_folder(path)
        os.rmdir(old)
        os.rename(path, old)
        try:
            os.rename(tmp, path)
        except BaseException:  # (a signal too): the earlier sequence goes back under its name
            os.rename(old, path)
            raise
        remove(old)
    except OSError as err:
        raise write_error(path, err) from None


@contextlib.contextmanager
def atomic_output(path: Path, suffix: str | None = None):
    """Yields a temporary path beside ``path``; moves it into place only if the block succeeds. A failed write
    (a full disk, ...) becomes an :class:`OutputError`; the temporary file never outlives the block."""
    path = Path(path)
    tmp = temp_file(path, suffix or path.suffix)
    try:
        try:
            yield tmp
        except OSError as err:
            raise write_error(path, err) from None
        publish(tmp, path)
    finally:
        remove(tmp)


def _finite(obj):
    if isinstance(obj, float) and not math.isfinite(obj):
        return None
    if isinstance(obj, dict):
        return {k: _finite(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_finite(v) for v in obj]
    return obj


def strict_json(obj, indent: int | None = 2) -> str:
    """JSON that strict parsers read: a number that is not finite is written as null (never NaN/Infinity)."""
    return json.dumps(_finite(obj), indent=indent, allow_nan=False)
