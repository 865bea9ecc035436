"""`warpfly render --chunks K`: windows of a clip rendered by Ray workers (a local Ray of 2 CPUs) and joined: the
joined clip has the single-process render's frames, a killed worker is retried, Ctrl-C leaves nothing behind.

Two live CPU renders of one frame can differ in a few pixels (a known issue being investigated elsewhere), so
frames are compared with tests/test_replay.py's tolerance; the windows' start states are the single run's
exactly (warpfly.checkpoint, tested there)."""

import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from small_world import small_scene, small_scene_file
from test_replay import close_frames

ray = pytest.importorskip("ray", reason="Ray is the [cluster] extra")

from warpfly.chunked import MIN_CHUNK_FRAMES, render_chunked, windows  # noqa: E402
from warpfly.render import render_job  # noqa: E402
from safety_cli import as_a_terminal_gives_it  # noqa: E402



@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


@pytest.mark.parametrize("start, frames, chunks", [(0, 100, 4), (5, 17, 4), (0, 7, 3), (3, 64, 64), (0, 33, 1)])
def test_windows_cover_the_clip_once(start, frames, chunks):
    """Windows are contiguous, cover [start, start + frames) exactly, number at most `chunks`, and hold at least
    MIN_CHUNK_FRAMES frames each unless the clip is shorter."""
    w = windows(start, frames, chunks)
    assert 1 <= len(w) <= chunks
    assert w[0][0] == start and sum(c for _, c in w) == frames
    assert all(a + c == b for (a, c), (b, _) in zip(w[:-1], w[1:]))
    assert all(c >= min(MIN_CHUNK_FRAMES, frames) for _, c in w)


def pngs(folder):
    return [np.asarray(Image.open(p)) for p in sorted(folder.glob("frame_*.png"))]


def test_chunked_frames_equal_a_single_render(tmp_path, local_ray):
    """16 frames from frame 2 as 2 windows on 2 workers: the same frames as one process renders, in order."""
    loaded = small_scene(tmp_path)
    render_job(loaded, tmp_path / "single", frames=16, start_frame=2, quiet=True)
    meta = render_chunked(loaded, tmp_path / "chunked", chunks=2, frames=16, start_frame=2, quiet=True)
    a, b = pngs(tmp_path / "single"), pngs(tmp_path / "chunked")
    assert len(a) == len(b) == 16
    assert [c["start_frame"] for c in meta["chunks"]] == [2, 10]
    for k, (x, y) in enumerate(zip(a, b)):
        assert close_frames(x, y), f"frame {k} differs"
    # a frame of another time would differ by far more than the tolerance: the comparison can fail
    assert not close_frames(a[0], a[-1])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]


def test_chunked_look_and_follow_camera_equal_a_single_render(tmp_path, local_ray):
    """With issue 17's look on (shadows, motion blur of 8 poses over 4 samples: the poses' dither follows the
    clip's frame) and a follow camera (its springs carried into each window from the checkpoint pass): 16 frames
    from frame 2 as 2 windows are the frames of one render."""
    loaded = small_scene(tmp_path, {"camera": {"mode": "follow", "follow_index": 0},
                                    "render": {"samples": 4, "shadows": True, "shutter_deg": 180.0, "blur_poses": 8}})
    single = render_job(loaded, tmp_path / "single", frames=16, start_frame=2, quiet=True)
    meta = render_chunked(loaded, tmp_path / "chunked", chunks=2, frames=16, start_frame=2, quiet=True)
    assert single["shadows"] and single["blur_poses"] == 8 and meta["blur_poses"] == 8
    assert meta["camera_state"] == single["camera_state"]  # the springs where one render leaves them
    a, b = pngs(tmp_path / "single"), pngs(tmp_path / "chunked")
    assert len(a) == len(b) == 16
    for k, (x, y) in enumerate(zip(a, b)):
        assert close_frames(x, y), f"frame {k} differs"


def test_a_chunked_mp4_has_every_frame(tmp_path, local_ray):
    """An MP4 of 3 windows joined by stream copy decodes to every frame, like the single-process MP4."""
    from warpfly.video import probe

    loaded = small_scene(tmp_path)
    render_chunked(loaded, tmp_path / "c.mp4", chunks=3, frames=27, quiet=True)
    render_job(loaded, tmp_path / "s.mp4", frames=27, quiet=True)
    assert probe(tmp_path / "c.mp4")["frames"] == probe(tmp_path / "s.mp4")["frames"] == 27
    # the poster beside it: the single render's (the best frame of all windows)
    c, s = (json.loads((tmp_path / f"{x}.json").read_text()) for x in ("c", "s"))
    assert c["poster"] == str(tmp_path / "c.png") and c["poster_frame"] == s["poster_frame"]
    assert close_frames(np.asarray(Image.open(tmp_path / "c.png")), np.asarray(Image.open(tmp_path / "s.png")))


def test_a_killed_worker_is_retried(tmp_path, local_ray):
    """SIGKILL to a window's worker mid-render: Ray runs the window again and the joined clip is complete."""
    loaded = small_scene(tmp_path)
    killed = []

    def kill_one():
        deadline = time.time() + 120
        while time.time() < deadline and not killed:
            r = subprocess.run(["pgrep", "-f", "ray::_render_window"], capture_output=True, text=True)
            pids = [int(p) for p in r.stdout.split()]
            if pids:
                time.sleep(0.5)
                os.kill(pids[0], signal.SIGKILL)
                killed.append(pids[0])
            time.sleep(0.1)

    t = threading.Thread(target=kill_one)
    t.start()
    render_chunked(loaded, tmp_path / "k", chunks=2, frames=24, quiet=True, max_retries=2)
    t.join()
    assert killed, "no worker was found to kill"
    assert len(pngs(tmp_path / "k")) == 24


@pytest.mark.parametrize("sig", [signal.SIGINT, signal.SIGTERM, signal.SIGHUP])
def test_a_signal_leaves_nothing(tmp_path, request, sig):
    """SIGINT, SIGTERM or SIGHUP to `warpfly render --chunks` while its workers render: exit 128 + N with warpfly's
    one line (SIGTERM was Ray's: exit 15 or -6 and a C++ stack dump), no traceback, no output, no temporary file
    beside it, and none of the workers' `warpfly-chunk-*` folders left in the temporary folder (they leaked: Ray
    kills its workers before their cleanup runs)."""
    scene = small_scene_file(tmp_path)
    out = tmp_path / "out"
    out.mkdir()
    tmp = Path(tempfile.mkdtemp(prefix="wf", dir="/tmp"))  # short: Ray's sockets go under it (107 bytes at most)
    request.addfinalizer(lambda: shutil.rmtree(tmp, ignore_errors=True))
    cmd = [sys.executable, "-m", "warpfly.cli", "render", str(scene), "--frames", "40", "--chunks", "2", "--workers",
           "2", "-q", "--out", str(out / "clip.mp4")]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env={**os.environ, "TMPDIR": str(tmp)}, preexec_fn=as_a_terminal_gives_it)
    deadline = time.time() + 120
    while time.time() < deadline and not list(tmp.rglob("warpfly-chunk-*")):  # a worker has made its piece's folder
        time.sleep(0.1)
    assert list(tmp.rglob("warpfly-chunk-*")), "no worker started"
    time.sleep(1.0)
    proc.send_signal(sig)
    try:
        _, err = proc.communicate(timeout=120)
    except subprocess.TimeoutExpired:  # a hang fails the test without leaving the process behind
        proc.kill()
        raise
    assert proc.returncode == 128 + sig, err
    assert "Traceback" not in err and "SIGTERM received" not in err and f"interrupted ({signal.Signals(sig).name})" in err, err
    assert list(out.iterdir()) == []
    assert not list(tmp.rglob("warpfly-chunk*")), list(tmp.rglob("*"))
