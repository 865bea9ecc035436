"""Test configuration: every device test runs on the CPU, and on CUDA when a CUDA device is present.

Warp's kernel cache (its default folder in the user's cache directory) is shared by all tests of a run, so each
kernel module compiles once per run; it is never inside the repository.
"""

import os


os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
os.environ.setdefault("PYGLET_HEADLESS", "1")

import warp as wp  # noqa: E402

from warpfly.runtime import init_warp, quiet_warp  # noqa: E402

quiet_warp()
init_warp()  # (as warpfly starts Warp: no CUDA-driver warning on a CPU-only machine)

DEVICES = ["cpu"] + (["cuda:0"] if wp.is_cuda_available() else [])


def pytest_generate_tests(metafunc):
    if "device" in metafunc.fixturenames:
        metafunc.parametrize("device", DEVICES)


def pytest_report_header(config):
    """Says when this process ignores SIGINT: a shell without job control starts its background commands so
    (POSIX), and children inherit it; the tests that send SIGINT start theirs as a terminal would
    (tests/safety_cli.py as_a_terminal_gives_it), so they do not depend on how the suite was started."""
    import signal

    if signal.getsignal(signal.SIGINT) == signal.SIG_IGN:
        return "SIGINT is ignored in this process (started in the background by a shell without job control)"
    return None
