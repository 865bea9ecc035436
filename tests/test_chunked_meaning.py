"""A chunked render's sidecar against a single render's (issue 28): `render --chunks` writes the sidecar one
process would, in every field that does not depend on the windows (the output's name, its poster's, the per-frame
timings and the chunked job's own `chunks` / `chunked` entries). The camera orbits close and fast, so what is
drawn changes over the clip: the last frame's levels of detail and culling differ from those at the end of the
first window, and the best poster frame lies in the second window."""

import json

import numpy as np
import pytest
from PIL import Image
from small_world import small_scene
from test_replay import close_frames

ray = pytest.importorskip("ray", reason="Ray is the [cluster] extra")

from warpfly.chunked import render_chunked  # noqa: E402
from warpfly.render import render_job  # noqa: E402

# the orbit passes through the swarm once a second: butterflies come near (low level), go far, leave the view
CAMERA = {"camera": {"mode": "orbit", "orbit_radius_cm": 60.0, "orbit_height_cm": 70.0, "orbit_period_s": 1.0,
                     "look_at_cm": [0.0, 0.0, 60.0]}}
WINDOW_ONLY = {"output", "poster", "ms_per_frame", "startup_seconds", "wall_seconds"}  # name the file or time the work
CHUNKED_ONLY = {"chunks", "chunked"}


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def test_a_chunked_sidecar_equals_a_single_render_s(tmp_path, local_ray):
    """16 frames from frame 2 as an MP4 in 2 windows: its sidecar (read from the file) equals the single render's in
    every field but the file names and timings, the drawn counts of the last frame (not the first window's last),
    the poster frame and score (the best of all windows) and the simulated time included; its poster is the same
    picture."""
    loaded = small_scene(tmp_path, CAMERA)
    render_job(loaded, tmp_path / "single.mp4", frames=16, start_frame=2, quiet=True)
    render_chunked(loaded, tmp_path / "chunked.mp4", chunks=2, frames=16, start_frame=2, quiet=True)
    single = json.loads((tmp_path / "single.json").read_text())
    chunked = json.loads((tmp_path / "chunked.json").read_text())
    assert set(chunked) - set(single) == CHUNKED_ONLY
    assert set(single) - set(chunked) == set()
    differ = {k: (chunked[k], single[k]) for k in sorted(set(single) - WINDOW_ONLY) if chunked[k] != single[k]}
    assert not differ, differ
    assert chunked["output"] == str(tmp_path / "chunked.mp4") and chunked["poster"] == str(tmp_path / "chunked.png")
    assert set(chunked["ms_per_frame"]) == set(single["ms_per_frame"])
    # the wall time is the chunked call's (it holds the checkpoint pass and the windows' render, both measured
    # inside it), not one window's
    parts = chunked["chunked"]["checkpoint_pass_s"] + chunked["chunked"]["render_s"]
    assert chunked["wall_seconds"] >= parts, (chunked["wall_seconds"], parts)
    assert [(c["start_frame"], c["frames"]) for c in chunked["chunks"]] == [(2, 8), (10, 8)]
    # the scene makes the comparison able to fail: what the first window drew last is not the clip's last frame,
    # and the poster comes from the second window
    first = render_job(loaded, tmp_path / "first.mp4", frames=8, start_frame=2, quiet=True)
    assert first["drawn_last_frame"] != single["drawn_last_frame"]
    assert single["poster_frame"] >= 10 and first["poster_score"] < single["poster_score"]
    assert close_frames(np.asarray(Image.open(tmp_path / "chunked.png")), np.asarray(Image.open(tmp_path / "single.png")))


@pytest.mark.parametrize("chunks", [0, -2])
def test_fewer_than_one_chunk_is_refused_before_any_work(tmp_path, chunks):
    """The API's chunks (the CLI's --chunks is an IntRange from 1) below 1 is one ConfigError, nothing written
    (not a one-window render)."""
    from warpfly.errors import ConfigError

    loaded = small_scene(tmp_path)
    with pytest.raises(ConfigError, match=rf"--chunks = {chunks}: must be at least 1"):
        render_chunked(loaded, tmp_path / "out.mp4", chunks=chunks, frames=8, quiet=True)
    assert not (tmp_path / "out.mp4").exists() and not (tmp_path / "out.json").exists()
