"""Every kind of output warpfly writes, chosen by the path's suffix in this one place: its suffixes, the commands
that write it, the check that refuses a bad path before any work (warpfly.io's rules: a writable folder, no
folder clobbered, a folder output only where nothing of the user's is), and its sink (warpfly.sinks' protocol),
which :func:`sink` makes: the one way a job gets a writer."""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path
from typing import Callable

from .errors import ConfigError

__all__ = ["KINDS", "Kind", "check", "is_kind", "kind_of", "segment_suffix", "sink", "suffixes"]


@dataclass(frozen=True)
class Kind:
    name: str
    suffixes: tuple[str, ...]  # () : a folder named without an extension
    commands: tuple[str, ...]  # the warpfly commands whose --out writes it
    folder: bool  # the output is a folder (replaced whole, never merged into)
    check: Callable[[Path, str], Path]  # (path, option name) -> path, or a one-line ConfigError
    sink: Callable[..., object]  # (path, **the writer's options) -> its warpfly.sinks.Sink, made, not opened


def _file(path: Path, what: str) -> Path:
    from .io import check_output_path

    return check_output_path(path, kind_of(path, None, what).suffixes, what)


def _png(path: Path, what: str) -> Path:
    from .io import check_png_folder

    return check_png_folder(path, what)


def _trajectory(path: Path, what: str) -> Path:
    from .trajectory_writer import check_path

    return check_path(path, what)


def _frames(path: Path, **options):
    from .video import FrameSink

    return FrameSink(path, **options)


def _trajectory_sink(path: Path, **options):
    from .trajectory_writer import TrajectoryWriter

    return TrajectoryWriter(path, **options)


def _usd(path: Path, **options):
    from .export.usd import UsdSink

    return UsdSink(path, **options)


def _glb(path: Path, **options):
    from .export.glb import GlbSink

    return GlbSink(path, **options)


KINDS: tuple[Kind, ...] = (
    Kind("mp4", (".mp4",), ("render",), False, _file, _frames),
    Kind("png", (), ("render",), True, _png, _frames),
    Kind("zarr", (".zarr",), ("simulate",), True, _trajectory, _trajectory_sink),
    Kind("npz", (".npz",), ("simulate",), False, _trajectory, _trajectory_sink),
    Kind("usd", (".usd", ".usda", ".usdc"), ("export",), False, _file, _usd),
    Kind("glb", (".glb",), ("export",), False, _file, _glb),
)


def suffixes(*names: str) -> tuple[str, ...]:
    """The suffixes of the kinds named, in the registry's order."""
    return tuple(s for k in KINDS if k.name in names for s in k.suffixes)


def kind_of(path, command: str | None, what: str = "--out") -> Kind:
    """The kind a ``command`` (None: any) writes to ``path``, by its suffix (none, or a trailing separator: a
    folder kind); a suffix the command does not write is one line naming the option, the value and the
    suffixes it accepts."""
    p = Path(path)
    kinds = [k for k in KINDS if command is None or command in k.commands]
    for k in kinds:
        if p.suffix.lower() in k.suffixes or (not k.suffixes and (p.suffix == "" or str(path).endswith(os.sep))):
            return k
    files = [s for k in kinds for s in k.suffixes]
    if any(not k.suffixes for k in kinds):
        raise ConfigError(f"{what} = {str(path)!r}: use a {' or '.join(files)} file, or a folder (no extension) for "
                          "a PNG sequence")
    raise ConfigError(f"{what} = {str(path)!r}: the extension must be one of {', '.join(files)}")


def check(path, command: str, what: str = "--out") -> Path:
    """Validates ``path`` as ``command``'s output (of the kind :func:`kind_of` gives) before any work."""
    return kind_of(path, command, what).check(Path(path), what)


def sink(path, command: str | None, what: str = "--out", **options):
    """The sink (warpfly.sinks.Sink) of the kind ``command`` (None: any) writes to ``path``, made with the
    writer's ``options`` (frame size, fields, the stage's world, ...): its path checked, nothing written yet."""
    k = kind_of(path, command, what)
    return k.sink(k.check(Path(path), what), **options)


def is_kind(path, name: str) -> bool:
    """``path`` names an output of the kind ``name`` (by its suffix, as :func:`kind_of` chooses)."""
    try:
        return kind_of(path, None).name == name
    except ConfigError:
        return False


def segment_suffix(name: str) -> str:
    """How a segment of an output of the kind ``name`` is named: its first suffix (none for a folder kind)."""
    return "".join(suffixes(name)[:1])
