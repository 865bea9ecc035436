"""Warp start-up and device selection for warpfly's commands and API.

warpfly is quiet by default, in the library as on the command line: Warp's start-up banner, its line per kernel
module loaded or compiled and, on a machine without an NVIDIA driver, its "Could not find or load the NVIDIA CUDA
driver" are held back (Warp's warnings and errors are not). ``warpfly.verbose(True)`` or ``WARPFLY_VERBOSE=1``
lets them through; a Warp log level set before warpfly is imported (anything but Warp's default) is kept."""

from __future__ import annotations

import os
import sys
import tempfile

import warp as wp

from .errors import ConfigError

_quiet = False  # Warp's start-up messages are held back (quiet_warp)
_saved_level = None  # Warp's log level before quiet_warp() raised it
CUDA_NOTE = ""  # what Warp said at start-up about CUDA (held back when quiet; told when CUDA is asked for)


def is_verbose() -> bool:
    """Whether Warp's messages are let through: ``warpfly.verbose(True)``, else the environment's
    ``WARPFLY_VERBOSE`` (1, true, yes or on)."""
    import warpfly

    if warpfly._verbose is not None:
        return warpfly._verbose
    return os.environ.get("WARPFLY_VERBOSE", "").strip().lower() in ("1", "true", "yes", "on")


def quiet_warp() -> None:
    """No start-up banner or per-module compile lines from Warp, and no "Could not find or load the NVIDIA CUDA
    driver" on a machine without one (warpfly's default, see the module's docstring)."""
    global _quiet, _saved_level
    if not _quiet:
        _saved_level = wp.config.log_level
        wp.config.log_level = max(wp.config.log_level, wp.LOG_WARNING)
    _quiet = True


def loud_warp() -> None:
    """Warp's messages let through again (``warpfly.verbose(True)``): its log level as it was."""
    global _quiet
    if _quiet and _saved_level is not None:
        wp.config.log_level = _saved_level
    _quiet = False


def apply_verbosity() -> None:
    """Quiet or verbose as :func:`is_verbose` says (on import, and whenever ``warpfly.verbose`` is called)."""
    if is_verbose():
        loud_warp()
    elif wp.config.log_level == wp.LOG_INFO:  # (Warp's default: a level the user chose is theirs)
        quiet_warp()


def _init_holding_cuda_note() -> None:
    """wp.init() with the process's stderr (Warp's native code prints there) caught: the CUDA driver line is kept
    in CUDA_NOTE, anything else is passed on."""
    global CUDA_NOTE
    sys.stderr.flush()
    saved = os.dup(2)
    with tempfile.TemporaryFile() as caught:
        os.dup2(caught.fileno(), 2)
        try:
            wp.init()
        finally:
            sys.stderr.flush()
            os.dup2(saved, 2)
            os.close(saved)
        caught.seek(0)
        lines = [ln for ln in caught.read().decode(errors="replace").splitlines() if ln.strip()]
    note = [ln for ln in lines if "CUDA driver" in ln]
    if note:  # (a second init prints nothing: keep what the first said)
        CUDA_NOTE = " ".join(ln.removeprefix("Warp CUDA warning: ") for ln in note)
    rest = [ln for ln in lines if ln not in note]
    if rest:
        sys.stderr.write("\n".join(rest) + "\n")


def init_warp() -> None:
    """Initialises Warp once (quietly unless verbose, see the module's docstring)."""
    if _quiet:
        _init_holding_cuda_note()
    else:
        wp.init()


def resolve_device(device: str | None) -> str:
    """'cpu', 'cuda' or 'cuda:N'; a clear error when CUDA is asked for and absent."""
    init_warp()
    device = device or "cpu"
    if device.startswith("cuda") and not wp.is_cuda_available():
        why = f"; Warp: {CUDA_NOTE}" if CUDA_NOTE else ""
        raise ConfigError(f"device = {device!r}: no CUDA device is available on this machine (use --device cpu){why}")
    if device not in ("cpu",) and not device.startswith("cuda"):
        raise ConfigError(f"device = {device!r}: must be 'cpu', 'cuda' or 'cuda:N'")
    if device.startswith("cuda:"):
        index = device.partition(":")[2]
        if not index.isdigit() or int(index) >= wp.get_cuda_device_count():
            raise ConfigError(f"device = {device!r}: this machine has {wp.get_cuda_device_count()} CUDA device(s)")
    return str(wp.get_device(device))


def sync_stream(device) -> None:
    """Waits for the work queued on ``device``'s current stream (the CPU: all its work), not for other streams':
    the drawing synchronises with its own work while the next frame's simulation runs on another stream."""
    d = wp.get_device(device)
    if d.is_cuda:
        wp.synchronize_stream(d.stream)
    else:
        wp.synchronize_device(d)


apply_verbosity()
