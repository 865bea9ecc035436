"""Output paths: validated before any work starts, written under a temporary name and moved into place."""

from __future__ import annotations

import contextlib
import os
import tempfile
from pathlib import Path

from .errors import ConfigError


def check_output_path(path: str | os.PathLike, allowed_suffixes: tuple[str, ...], what: str = "output") -> Path:
    """Fails early, naming the value, if ``path`` has a wrong extension or its folder is missing/unwritable."""
    p = Path(path)
    if p.suffix.lower() not in allowed_suffixes:
        raise ConfigError(f"{what} = {str(path)!r}: the extension must be one of {', '.join(allowed_suffixes)}")
    parent = p.parent if str(p.parent) else Path(".")
    if not parent.is_dir():
        raise ConfigError(f"{what} = {str(path)!r}: the folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"{what} = {str(path)!r}: the folder {str(parent)!r} is not writable")
    if p.is_dir():
        raise ConfigError(f"{what} = {str(path)!r}: is a folder")
    return p


def publish(tmp: Path, path: Path) -> None:
    """Moves a finished temporary file or folder into place, with the permissions a plain open() would give."""
    umask = os.umask(0)
    os.umask(umask)
    os.chmod(tmp, (0o777 if Path(tmp).is_dir() else 0o666) & ~umask)
    os.replace(tmp, path)


@contextlib.contextmanager
def atomic_output(path: Path, suffix: str | None = None):
    """Yields a temporary path beside ``path``; moves it into place only if the block succeeds."""
    path = Path(path)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.stem}.", suffix=suffix or path.suffix, dir=path.parent or ".")
    os.close(fd)
    tmp = Path(tmp)
    try:
        yield tmp
        publish(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
