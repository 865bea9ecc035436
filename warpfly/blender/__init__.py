"""``warpfly render --engine cycles|eevee``: film-quality frames through Blender's renderers (``bpy``, Blender as a
Python module), from the same stage ``warpfly export`` writes.

The path: the scene is simulated (or a trajectory replayed) into a USD stage in a temporary folder
(warpfly.export: the swarm's instancers, the textured wings, the sky image, the sun, the camera's optics), Blender
imports it (:mod:`.stage`: the world's sky from that image, the sun, translucent wings and petals, motion blur over
the scene's shutter, depth of field, the denoiser, the device), and each frame rendered goes to the same sinks as
pyrender's (:mod:`.job`: MP4 or PNG folder, the sidecar with per-frame times, the poster, the atomic publish).

bpy 5.0.1 is installed without its dependencies (``pip install --no-deps bpy==5.0.1``): its metadata pins
``numpy<2`` (the NumPy Blender bundles) while pyrender-maintained and zarr need NumPy 2; with NumPy 2 every part
used here works (only Blender's audio module, unused, fails to load its NumPy bridge, which :func:`import_bpy`
keeps off the terminal).
"""

from __future__ import annotations

import atexit
import contextlib
import os
import signal
import tempfile

from ..errors import ConfigError

ENGINES = {"cycles": "CYCLES", "eevee": "BLENDER_EEVEE"}  # --engine -> Blender's render engine
BPY_VERSION = "5.0.1"
SAMPLES = 64  # --engine cycles/eevee without --samples: samples per pixel (Cycles denoises them)
INSTALL = f'pip install "warpfly[blender]" && pip install --no-deps bpy=={BPY_VERSION}'
@contextlib.contextmanager
def quiet_fds(log: list[str] | None = None):
    """Standard output and error of the process (Blender's C code writes there) go to a file while inside; their
    text is appended to ``log`` after."""
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    with tempfile.TemporaryFile(mode="w+b") as f:
        os.dup2(f.fileno(), 1)
        os.dup2(f.fileno(), 2)
        try:
            yield
        finally:
            sys.stdout.flush()
            sys.stderr.flush()
            os.dup2(saved[0], 1)
            os.dup2(saved[1], 2)
            for fd in saved:
                os.close(fd)
            if log is not None:
                f.seek(0)
                log.append(f.read().decode("utf-8", "replace"))


def import_bpy():
    """bpy, imported once, with its start-up noise kept off the terminal and Python's signal handlers
    (SIGINT, SIGTERM, SIGHUP: warpfly.signals) as they were; a clear error naming the install if it is missing."""
    import sys

    if sys.modules.get("bpy") is not None:
        return sys.modules["bpy"]
    # (what bpy prints on import is dropped: its audio module's NumPy 1 bridge failing under NumPy 2, and the like)
    kept = {s: signal.getsignal(s) for s in (signal.SIGINT, signal.SIGTERM, getattr(signal, "SIGHUP", None)) if s}
    log: list[str] = []
    try:
        with quiet_fds(log):
            import bpy
    except ImportError as err:
        raise ConfigError(f"--engine cycles/eevee needs Blender {BPY_VERSION} as a Python module (bpy, CPython 3.11): "
                          f"{INSTALL} ({err})") from None
    finally:
        for s, h in kept.items():
            if h is not None:
                signal.signal(s, h)
    atexit.register(_quiet_exit)
    check_version(bpy.app.version_string)
    return bpy


def check_version(found: str) -> None:
    """bpy pinned at run time (pip cannot pin it: the extra would not resolve): the importer options, node names
    and unit conventions warpfly.blender.stage relies on are those of Blender 5.0.1."""
    if found.split()[0] != BPY_VERSION:
        raise ConfigError(f"--engine cycles/eevee: bpy {found} is installed; warpfly's Blender path is made for "
                          f"{BPY_VERSION}: pip install --no-deps bpy=={BPY_VERSION}")


def _quiet_exit() -> None:
    """At the interpreter's exit (warpfly's last words said): Blender's own reports as it unloads (a leak count after
    an interrupted render, its Cycles engine's finaliser tripping over an engine already freed) go nowhere."""
    import sys

    sys.stdout.flush()
    sys.stderr.flush()
    null = os.open(os.devnull, os.O_WRONLY)
    os.dup2(null, 1)
    os.dup2(null, 2)


def require_bpy() -> None:
    """The one-line error, before any work, when bpy cannot be imported (``warpfly[blender]`` missing)."""
    import importlib.util

    try:
        spec = importlib.util.find_spec("bpy")
    except (ImportError, ValueError):  # (ValueError: a module set to None in sys.modules)
        spec = None
    if spec is None:
        raise ConfigError(f"--engine cycles/eevee needs Blender {BPY_VERSION} as a Python module (bpy): {INSTALL}")


def check_engine(engine: str) -> str:
    if engine not in ENGINES:
        raise ConfigError(f"--engine = {engine!r}: one of pyrender, {', '.join(ENGINES)}")
    return ENGINES[engine]


def cli_options(engine: str, samples: int | None, f_stop: float | None, clashes: list[str]) -> dict:
    """``warpfly render --engine cycles|eevee``'s options, checked before any work (``clashes``: the pyrender-only
    options given), bpy found: what warpfly.blender.job.render_blender is told beyond the scene."""
    check_engine(engine)
    if clashes:
        raise ConfigError(f"--engine {engine}: not with {clashes[0]}")
    require_bpy()
    return {"engine": engine, "samples": SAMPLES if samples is None else samples, "f_stop": f_stop or 0.0}
