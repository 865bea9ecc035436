"""Streamed trajectories: .zarr and .npz hold the same unit-named arrays and metadata, are written in constant
memory, appear only when complete, and open_trajectory reads both."""

import tracemalloc

import numpy as np
import pytest
from small_world import small_scene

from warpfly import record, trajectory
from warpfly.errors import ConfigError
from warpfly.scene import parse_scene


def scene_run(tmp_path):
    return record.SceneRun.from_scene(small_scene(tmp_path), device="cpu")


def test_zarr_and_npz_hold_the_same_arrays_and_metadata(tmp_path):
    """Both formats: the same names (units in them), values, enums by name, scene text, seed, dt, versions, flowers."""
    paths = []
    for suffix in (".zarr", ".npz"):
        out = tmp_path / f"run{suffix}"
        record.record(scene_run(tmp_path), out, 5)
        paths.append(out)
    z, n = (trajectory.open_trajectory(p) for p in paths)
    assert z.format == "zarr" and n.format == "npz"
    assert z.names == sorted(n.names)
    for name in ("pos_cm", "vel_cm_s", "flap_deg", "yaw_deg", "mode", "behaviour", "flower", "time_s", "species_id",
                 "flower_xy_cm", "flower_kind"):
        assert name in z.names
        np.testing.assert_array_equal(z.array(name), n.array(name), err_msg=name)
    assert z["pos_cm"].shape == (6, 7, 3) and z.frames == 6 and z.n == 7
    assert z.attrs == n.attrs
    assert z.enum("mode")["PERCHED"] == 6 and z.enum("behaviour")["FEEDING"] == 2 and z.enum("flower_kind")["daisy"] == 0
    assert z.attrs["units"]["vel_cm_s"] == "cm/s" and z["flap_deg"].attrs["unit"] == "deg"
    assert z.attrs["seed"] == 0 and z.attrs["dt_s"] == pytest.approx(1 / 12000) and z.attrs["complete"] is True
    assert z.attrs["versions"]["warp-lang"] and z.attrs["device"] == "cpu" and z.species == ["ageha", "monshiro"]
    assert z.load_scene().scene == small_scene(tmp_path).scene  # the scene's TOML reads back to the same scene
    assert parse_scene(n.attrs["scene_toml"], "x").scene == small_scene(tmp_path).scene
    assert z.flowers()["xy"].shape == (6, 2)
    np.testing.assert_array_equal(z["time_s"][:], np.arange(6) * 400 / 12000)
    assert np.ptp(z.array("flap_deg"), axis=0).max() > 10.0  # the wings flap


def test_zarr_is_chunked_per_block_of_frames_and_compressed(tmp_path):
    """A Zarr trajectory's arrays are chunked by whole frames (a block of frames per chunk), compressed."""
    out = tmp_path / "run.zarr"
    run = scene_run(tmp_path)
    w = trajectory.TrajectoryWriter(out, n=7, frames=9, fields=run.fields(), static=run.static(), attrs=run.attrs(),
                                    chunk_frames=4)
    for _ in range(9):
        w.write(run.values(), run.swarm.time)
    w.commit()
    t = trajectory.open_trajectory(out)
    a = t["pos_cm"]
    assert a.chunks == (4, 7, 3) and a.compressors and len(list((out / "pos_cm").rglob("*"))) >= 3


@pytest.mark.parametrize("suffix", [".zarr", ".npz"])
def test_memory_does_not_grow_with_the_frames(tmp_path, suffix):
    """Peak memory while writing 200 frames is about that of 40 (what is held is one chunk, not the clip)."""
    peaks = []
    for frames in (40, 200):
        run = record.SpeciesRun([("ageha", 400)], seed=0, coefficients="dickinson1999", fps=600.0, device="cpu")
        w = trajectory.TrajectoryWriter(tmp_path / f"r{frames}{suffix}", n=400, frames=frames, fields=run.fields(),
                                        static=run.static(), attrs=run.attrs(), chunk_frames=8).open()
        values = run.values()
        tracemalloc.start()
        for _ in range(frames):
            w.write(values, 0.0)
        w.commit()
        peaks.append(tracemalloc.get_traced_memory()[1])
        tracemalloc.stop()
    per_frame = 400 * (3 * 4 * 2 + 4 * 8 + 4 + 1 + 4 + 4 + 1)
    assert peaks[1] < peaks[0] + 20 * per_frame, peaks  # 160 more frames held would be 160 * per_frame


@pytest.mark.parametrize("suffix", [".zarr", ".npz"])
def test_an_interrupted_run_leaves_nothing_and_keeps_an_older_file(tmp_path, suffix):
    """A run that fails midway leaves no output and no temporary file; an older output stays as it was."""
    out = tmp_path / f"run{suffix}"
    record.record(scene_run(tmp_path), out, 2)
    before = trajectory.open_trajectory(out).array("pos_cm")
    run = scene_run(tmp_path)
    calls = []

    def failing_step():
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        run.world.step_frame()

    run.step = failing_step
    with pytest.raises(KeyboardInterrupt):
        record.record(run, out, 8)
    assert sorted(p.name for p in tmp_path.iterdir()) == sorted(["small.toml", out.name])
    np.testing.assert_array_equal(trajectory.open_trajectory(out).array("pos_cm"), before)


def test_bad_paths_are_clear_errors(tmp_path):
    """A wrong extension, a missing folder, a folder that is not a trajectory, a file that is not one."""
    for path, text in ((tmp_path / "run.csv", "extension"), (tmp_path / "nope" / "run.zarr", "does not exist")):
        with pytest.raises(ConfigError, match=text):
            trajectory.check_path(path)
    (tmp_path / "photos.zarr").mkdir()
    with pytest.raises(ConfigError, match="not a warpfly trajectory"):
        trajectory.check_path(tmp_path / "photos.zarr")
    np.savez(tmp_path / "other.npz", x=np.zeros(3))
    with pytest.raises(ConfigError, match="not a warpfly trajectory"):
        trajectory.open_trajectory(tmp_path / "other.npz")
    with pytest.raises(ConfigError, match="no such file"):
        trajectory.open_trajectory(tmp_path / "missing.zarr")


@pytest.mark.parametrize("suffix", [".npz", ".zarr"])
def test_a_disk_that_fills_mid_run_leaves_no_partial(tmp_path, suffix):
    """`simulate --out run.npz` whose writes fail part way (a file size limit: each write past 256 KiB fails with
    EFBIG, as on a full disk): one line, a non-zero exit, and nothing left in the folder (the streamed .npz's
    partial stayed: closing its array files flushed them, that raised, and the removal never ran)."""
    import resource
    import signal
    import subprocess
    import sys

    def limit():
        signal.signal(signal.SIGXFSZ, signal.SIG_IGN)  # the write fails (EFBIG) rather than the process dying
        resource.setrlimit(resource.RLIMIT_FSIZE, (256 << 10, resource.RLIM_INFINITY))

    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "simulate", "--species", "ageha:300", "--seconds", "2",
                        "--fps", "60", "--out", "run" + suffix, "-q"], cwd=tmp_path, capture_output=True, text=True,
                       preexec_fn=limit, timeout=600)
    assert r.returncode != 0 and "Traceback" not in r.stderr, r.stderr
    assert r.stderr.startswith("warpfly: error: ") and r.stderr.count("\n") == 1, r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == [], list(tmp_path.rglob("*"))
