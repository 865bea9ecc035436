"""warpfly: butterfly swarms by the flight model of Anzai, Muraoka, Chiba & Saito (IPSJ Journal, 2000)."""

from pathlib import Path as _Path

__version__ = "0.1.0"
__all__ = ["open_trajectory", "verbose"]  # what docs/api.md uses (tests/test_api_docs.py)

# In an installed warpfly, warpfly.kernels and warpfly.scenes are subpackages (pyproject.toml maps the
# repository's kernels/ and scenes/ there). When Python finds this source folder instead (``python -m ...``
# run from the repository root puts the root first on sys.path), they live beside it: look there too.
_here = _Path(__file__).resolve().parent
if not (_here / "kernels").is_dir() and (_here.parent / "kernels" / "__init__.py").is_file() \
        and (_here.parent / "pyproject.toml").is_file():
    __path__.append(str(_here.parent))  # noqa: F821 (the package's own __path__)


_verbose: bool | None = None  # verbose(): None = as the environment's WARPFLY_VERBOSE says


def verbose(on: bool = True) -> None:
    """Lets Warp's messages through (``on``) or holds them back (the default): its start-up banner, a line per
    kernel module loaded or compiled, and on a machine without an NVIDIA driver "Could not find or load the
    NVIDIA CUDA driver". ``WARPFLY_VERBOSE=1`` in the environment does the same for the library and the commands.
    Warp's warnings and errors always come through."""
    global _verbose
    import sys

    _verbose = bool(on)
    runtime = sys.modules.get("warpfly.runtime")
    if runtime is not None:
        runtime.apply_verbosity()


def __getattr__(name):
    """``warpfly.open_trajectory`` without importing Warp on ``import warpfly``."""
    if name == "open_trajectory":
        from .trajectory import open_trajectory

        return open_trajectory
    raise AttributeError(f"module 'warpfly' has no attribute {name!r}")
