"""Output safety under signals (issue 15): SIGTERM and SIGHUP, also wrapped by a C library or landing while a file is
written or right after a temporary file is made, unwind like Ctrl-C: exit 128 + N, one line, nothing left behind."""

import signal
import subprocess
import sys
import time

import pytest

from safety_cli import cli, here  # noqa: F401, F811 (here: a fixture)


def start(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "warpfly.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for_hidden(folder, proc, prefix, timeout=240):
    """Until the output's temporary file (``.PREFIX.XXXX...``) is there."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and proc.poll() is None:
        if any(p.name.startswith(f".{prefix}.") for p in folder.iterdir()):
            return
        time.sleep(0.05)
    raise AssertionError(f"no temporary file appeared: {proc.communicate()}")


@pytest.mark.parametrize("sig, out", [(signal.SIGTERM, "t.mp4"), (signal.SIGHUP, "seq")])
def test_sigterm_and_sighup_clean_up_like_ctrl_c(here, sig, out):
    """SIGTERM (what `timeout` and job schedulers send) and SIGHUP mid-render: exit 128 + N, one line, and no
    .NAME.XXXX.partial.mp4 or .frames.XXXX.partial/ left (they used to stay)."""
    p = start(["render", "base.toml", "--out", out, "--frames", "100000", "-q"], here)
    wait_for_hidden(here, p, out.removesuffix(".mp4"))
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + sig and "interrupted" in err and "Traceback" not in err, err
    assert sorted(x.name for x in here.iterdir()) == ["base.toml"]


def test_sigterm_wrapped_by_a_c_library_is_still_the_signal(here):
    """A SIGTERM that lands inside a C call comes back as another exception (PyOpenGL's ctypes callbacks wrap it:
    ctypes.ArgumentError "argument 2: Terminated: 15", seen in the full suite): still exit 143, one line, no
    traceback, nothing left behind."""
    code = ("import ctypes, os, signal\n"
            "from warpfly.cli import main\n"
            "from warpfly.errors import Terminated\n"
            "from warpfly.render import renderer\n"
            "real = renderer.SceneRenderer.upload_poses\n"
            "def wrapped(self, *a, **kw):\n"
            "    try:\n"
            "        os.kill(os.getpid(), signal.SIGTERM)\n"
            "    except Terminated as err:\n"
            "        raise ctypes.ArgumentError(f'argument 2: {err!r}')\n"
            "    return real(self, *a, **kw)\n"
            "renderer.SceneRenderer.upload_poses = wrapped\n"
            "main(['render', 'base.toml', '--out', 't.mp4', '--frames', '3', '-q'])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=here, capture_output=True, text=True, timeout=300)
    assert r.returncode == 143 and "interrupted" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert sorted(x.name for x in here.iterdir()) == ["base.toml"]


def test_sigterm_while_the_npz_is_written(here):
    """SIGTERM arriving while the trajectory is being saved: the hidden .NAME.XXXX.npz is removed."""
    code = ("import os, signal, sys, numpy as np\n"
            "from warpfly.cli import main\n"
            "import zipfile\n"
            "real = zipfile.ZipFile.write\n"
            "def slow(self, *a, **kw):\n"
            "    real(self, *a, **kw)\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "zipfile.ZipFile.write = slow\n"
            "main(['simulate', '--seconds', '0.05', '--out', 't.npz', '-q'])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=here, capture_output=True, text=True, timeout=300)
    assert r.returncode == 143 and "Traceback" not in r.stderr, r.stderr
    assert sorted(x.name for x in here.iterdir()) == ["base.toml"]



@pytest.mark.parametrize("args, prefix", [
    (["simulate", "--seconds", "100000", "--out", "t.zarr"], "t.zarr"),
    (["simulate", "--scene", "base.toml", "--seconds", "100000", "--out", "t.npz"], "t"),
    (["export", "base.toml", "--seconds", "3000", "--out", "t.usd"], "t.usd"),
])
def test_sigterm_during_a_streamed_trajectory_or_export(here, args, prefix):
    """SIGTERM while a trajectory (.zarr, streamed .npz) or a USD export is written: exit 143, one line, nothing
    left beside base.toml (the hidden .NAME.XXXX.partial folders are removed). Each is tried at a few moments
    after the start: with .zarr the signal was lost about every other time and the run went on
    (warpfly.signals.check)."""
    if args[0] == "export":
        pytest.importorskip("pxr", reason="USD export is the [export] extra")
    for delay in (0.0, 0.3, 0.6):
        p = start(args + ["-q"], here)
        wait_for_hidden(here, p, prefix)
        time.sleep(delay)
        p.send_signal(signal.SIGTERM)
        try:
            _, err = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()
            raise AssertionError(f"still running 60 s after SIGTERM (sent {delay} s after the start)") from None
        assert p.returncode == 143 and "interrupted" in err and "Traceback" not in err, err
        assert sorted(x.name for x in here.iterdir()) == ["base.toml"]


def test_a_signal_right_after_a_temp_file_is_made_leaves_nothing(here, monkeypatch):
    """A signal landing after the hidden file exists but before its owner has its name (the full suite once left
    .t.XXXX.partial.mp4 after a SIGTERM sent the moment it appeared): the CLI sweeps every registered temp path."""
    from warpfly import io, video

    def interrupted(self, *_a):
        io.temp_file(self.path, ".partial.mp4")  # made, but never stored in self.tmp
        raise KeyboardInterrupt

    monkeypatch.setattr(video.FrameSink, "_start", interrupted)
    code, _, err = cli("render", "base.toml", "--out", "t.mp4", "--frames", "2", "-q")
    assert code == 130 and "interrupted" in err
    assert sorted(p.name for p in here.iterdir()) == ["base.toml"]
