"""Warp start-up and device selection for warpfly's commands and API."""

from __future__ import annotations

import os
import sys
import tempfile

import warp as wp

from .errors import ConfigError

_quiet = False  # set by quiet_warp(): Warp's start-up messages are held back
CUDA_NOTE = ""  # what Warp said at start-up about CUDA (held back by quiet_warp; told when CUDA is asked for)


def quiet_warp() -> None:
    """No start-up banner or per-module compile lines from Warp, and no "Could not find or load the NVIDIA CUDA
    driver" on a machine without one (the CLI's default; a library user's Warp configuration is left alone
    unless they call this)."""
    global _quiet
    wp.config.log_level = wp.LOG_WARNING
    _quiet = True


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
    """Initialises Warp once."""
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
