"""SIGTERM and SIGHUP (what `timeout`, job schedulers and a closed terminal send) unwind like Ctrl-C: the signal
raises :class:`warpfly.errors.Terminated` in the main thread, so every ``finally`` and ``except BaseException``
on the way out removes its temporary files. A second signal while that cleanup runs ends the process at once."""

from __future__ import annotations

import contextlib
import os
import signal
import threading

from .errors import Terminated

SIGNALS = tuple(getattr(signal, name) for name in ("SIGTERM", "SIGHUP") if hasattr(signal, name))

_raised = 0  # the signal raised as Terminated (0: none yet)


def handler(signum, _frame):
    global _raised
    if _raised:  # the cleanup of the first one is running: the user insists
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return
    _raised = signum
    raise Terminated(signum)


def check() -> None:
    """Raises Terminated again if a signal came and its Terminated was swallowed on the way: with `simulate --out
    x.zarr` the SIGTERM was lost about every other time (the main thread went on writing frames, no message),
    somewhere in zarr's synchronous wrapper over its I/O thread (not pinned down). Called once per frame by the
    writers (trajectory, video, USD); after a Terminated that unwound, no code calls it."""
    if _raised:
        raise Terminated(_raised)


def number(err: KeyboardInterrupt) -> int:
    """The signal that raised ``err``: a Terminated's, else the one received since :func:`install` (a Terminated
    that Ray's wait turned into a plain KeyboardInterrupt), else SIGINT (Ctrl-C)."""
    return int(err.signum if isinstance(err, Terminated) else _raised or signal.SIGINT)


def received() -> int:
    """The signal raised as Terminated since :func:`install` (0: none)."""
    return _raised


def install() -> dict:
    """Installs the handlers (main thread only; a no-op elsewhere, where Python cannot set them); returns the
    handlers they replace, for :func:`restore`."""
    global _raised
    if threading.current_thread() is not threading.main_thread():
        return {}
    _raised = 0
    return {sig: signal.signal(sig, handler) for sig in SIGNALS}


@contextlib.contextmanager
def deferred():
    """SIGINT, SIGTERM and SIGHUP recorded, not raised, while the block runs, then raised as they would have been
    (main thread only). For calls into code that catches exceptions raised inside it: Blender runs its Cycles
    engine's Python during a render and swallows what the handler raised there, so a SIGTERM mid-frame was lost."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    came: list[int] = []
    sigs = [signal.SIGINT, *SIGNALS]
    before = {sig: signal.signal(sig, lambda signum, _frame: came.append(signum)) for sig in sigs}
    try:
        yield
    finally:
        for sig, h in before.items():
            signal.signal(sig, h)
        for sig in came:  # each as it came, by the handler it would have met (an ignored one stays ignored)
            if callable(before[sig]):
                before[sig](sig, None)


def restore(previous: dict) -> None:
    """Puts back the handlers :func:`install` replaced."""
    for sig, handler in previous.items():
        signal.signal(sig, handler if handler is not None else signal.SIG_DFL)


def name(signum: int) -> str:
    """'SIGTERM' for 15, and so on."""
    try:
        return signal.Signals(signum).name
    except ValueError:
        return f"signal {signum}"
