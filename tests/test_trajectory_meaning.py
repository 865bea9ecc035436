"""Trajectories, replay and checkpoints checked against independent computations (issue 28): the Zarr chunks a
writer lays out for 1e5-1e6 butterflies (read from the store's own metadata, not the writer's attributes) hold
whole frames and stay within the chunk budget; every array a :class:`ReplayWorld` loads equals the stored frame
(read with NumPy / zarr directly) and the live world's state of that frame; a `simulate --checkpoint` run
interrupted twice and resumed twice equals an uninterrupted run bit for bit on the CPU."""

import json

import numpy as np
import pytest
from small_world import small_scene

from warpfly import record
from warpfly.errors import ConfigError
from warpfly.replay import ReplayWorld
from warpfly.trajectory import BEHAVIOUR_FIELDS, CHUNK_BYTES, FRAME_FIELDS, TrajectoryWriter, open_trajectory
from warpfly.world import World

ANGLES = ("yaw", "pitch", "flap", "feather")


def frame_bytes(dtype: str, shape: tuple, n: int) -> int:
    return np.dtype(dtype).itemsize * int(np.prod(shape, dtype=np.int64)) * n


@pytest.mark.parametrize("n", [1_000, 100_000, 300_000, 1_000_000])
def test_zarr_chunks_hold_whole_frames_within_the_budget(tmp_path, n):
    """For n butterflies (nothing simulated: the writer lays out the store), every per-frame array's chunk is a
    block of whole frames, as many as fit the chunk budget (CHUNK_BYTES of the largest per-frame array, one
    frame when a frame alone is larger, at most 256): no chunk of 1e6 butterflies holds the clip, none of 1e3 a
    single frame. The chunk shapes are read from each array's zarr.json; the writer's buffers are one chunk."""
    fields = FRAME_FIELDS | BEHAVIOUR_FIELDS
    frames = 12_000
    w = TrajectoryWriter(tmp_path / "big.zarr", n=n, frames=frames, fields=fields).open()
    try:
        largest = max(frame_bytes(dt, shape, n) for dt, shape, *_ in fields.values())
        want = max(1, min(256, CHUNK_BYTES // largest))  # frames per chunk, computed here from the budget
        total = 0
        for name, (dt, shape, *_) in fields.items():
            meta = json.loads((w.tmp / name / "zarr.json").read_text())
            chunk = meta["chunk_grid"]["configuration"]["chunk_shape"]
            assert meta["shape"] == [frames, n, *shape], name
            assert chunk == [want, n, *shape], (name, chunk)  # whole frames: every butterfly, every component
            nbytes = want * frame_bytes(dt, shape, n)
            assert nbytes <= max(CHUNK_BYTES, frame_bytes(dt, shape, n)), (name, nbytes)
            total += nbytes
        # as many frames as fit: one more frame of the largest array would pass the budget (or the 256 cap)
        assert want == 256 or (want + 1) * largest > CHUNK_BYTES
        held = sum(b.nbytes for k, b in w._buf.items() if k != "time_s")
        assert held == total  # what the writer holds in memory is one chunk of each array
    finally:
        w.abort()
    assert not w.tmp.exists()


def stored(path):
    """The per-frame arrays and static arrays of a trajectory read with NumPy or zarr directly (not warpfly)."""
    if path.suffix == ".npz":
        with np.load(path, allow_pickle=False) as z:
            return {k: z[k] for k in z.files}
    import zarr

    g = zarr.open_group(str(path), mode="r")
    return {k: np.asarray(g[k][...]) for k in g.array_keys()}


@pytest.mark.parametrize("suffix", [".npz", ".zarr"])
def test_every_array_a_replay_loads_is_the_trajectory_s(tmp_path, suffix):
    """At frames 6, 0, 9, 3 (out of order: a jump back too) the replay's positions, velocities, the four angles
    (float32 radians of the stored float64 degrees) and time are the stored frame's and the live world's state at
    that frame, bit for bit; its species, flowers, frame count, rates are the file's."""
    loaded = small_scene(tmp_path)
    out = tmp_path / f"run{suffix}"
    record.record(record.SceneRun.from_scene(loaded, device="cpu"), out, 9)
    raw = stored(out)
    live = World(loaded, fps=None)
    states = {}
    for k in range(10):
        live.advance_to(k)
        s = live.swarm.state
        states[k] = {"pos": s.pos.numpy().copy(), "vel": s.vel.numpy().copy(), "time": live.swarm.time,
                     **{a: getattr(s, a).numpy().copy() for a in ANGLES}}
    replay = ReplayWorld(open_trajectory(out), loaded)
    assert (replay.frames, replay.n) == (10, 7) and replay.fps == live.fps
    assert replay.substeps_per_frame == live.substeps_per_frame
    np.testing.assert_array_equal(replay.swarm.species_id_np, raw["species_id"])
    np.testing.assert_array_equal(replay.swarm.species_id_np, live.swarm.species_id_np)
    for key, name in (("xy", "flower_xy_cm"), ("height", "flower_height_cm"), ("kind", "flower_kind"),
                      ("color", "flower_color_rgb"), ("capacity", "flower_capacity"),
                      ("head_radius", "flower_head_radius_cm")):
        np.testing.assert_array_equal(replay.flowers[key], raw[name], err_msg=name)
        np.testing.assert_array_equal(replay.flowers[key], loaded.flowers[key], err_msg=name)
    moved = False
    for k in (6, 0, 9, 3):
        replay.advance_to(k)
        s = replay.swarm.state
        assert replay.frame == k
        got = {"pos": s.pos.numpy(), "vel": s.vel.numpy(), **{a: getattr(s, a).numpy() for a in ANGLES}}
        np.testing.assert_array_equal(got["pos"], raw["pos_cm"][k])
        np.testing.assert_array_equal(got["vel"], raw["vel_cm_s"][k])
        for a in ANGLES:
            np.testing.assert_array_equal(got[a], np.radians(raw[f"{a}_deg"][k]).astype(np.float32), err_msg=a)
        for key, v in got.items():
            assert v.dtype == states[k][key].dtype
            np.testing.assert_array_equal(v, states[k][key], err_msg=f"frame {k}: {key}")
        assert replay.swarm.time == raw["time_s"][k] == states[k]["time"]
        moved |= not np.array_equal(got["vel"], states[0]["vel"])
    assert moved  # the frames differ: a replay stuck at one frame would fail
    # step_frame (what a render of the replay calls) loads the next frame; past the last one is one ConfigError
    replay.advance_to(3)
    replay.step_frame()
    assert replay.frame == 4
    np.testing.assert_array_equal(replay.swarm.state.pos.numpy(), raw["pos_cm"][4])
    replay.advance_to(9)
    with pytest.raises(ConfigError, match=r"frame 10: the trajectory .* has frames 0 to 9"):
        replay.step_frame()
    with pytest.raises(ConfigError, match=r"frame -1: "):
        replay.load(-1)


def test_a_run_interrupted_twice_and_resumed_twice_equals_an_uninterrupted_one(tmp_path, monkeypatch):
    """`simulate --checkpoint` of the small scene (behaviours on) to 14 frames, stopped at frame 4, resumed,
    stopped again at frame 10, resumed to the end (from frame 10: the resumed run kept checkpointing): every array and attribute of its trajectory (.npz and .zarr)
    equals the uninterrupted run's bit for bit (but for the wall-clock-free attributes, which all agree too)."""
    frames = 14
    for suffix in (".npz", ".zarr"):
        full = tmp_path / f"full{suffix}"
        record.record(record.SceneRun.from_scene(small_scene(tmp_path), device="cpu"), full, frames)

        step = record.SceneRun.step
        stops = []

        def interrupting(self, at):
            if self.frame == at:
                stops.append(at)
                raise KeyboardInterrupt
            step(self)

        out, ck = tmp_path / f"run{suffix}", tmp_path / f"ck{suffix}.npz"
        monkeypatch.setattr(record.SceneRun, "step", lambda self: interrupting(self, 4))
        with pytest.raises(KeyboardInterrupt):
            record.record(record.SceneRun.from_scene(small_scene(tmp_path), device="cpu"), out, frames,
                          checkpoint_path=ck, every_s=1e-9)
        monkeypatch.setattr(record.SceneRun, "step", lambda self: interrupting(self, 10))
        flown = []
        with pytest.raises(KeyboardInterrupt):
            record.resume(ck, progress=flown.append)
        assert stops == [4, 10] and not out.exists()
        monkeypatch.setattr(record.SceneRun, "step", step)
        run, path = record.resume(ck, progress=flown.append)
        assert run.frame == frames and path == out
        # each resume went on from the last frame written (a resumed run checkpoints as the first did)
        assert len(flown) == (10 - 4) + (frames - 10)
        a, b = stored(full), stored(out)
        assert sorted(a) == sorted(b)
        for name in a:
            np.testing.assert_array_equal(a[name], b[name], err_msg=f"{suffix}: {name}")
        ta, tb = open_trajectory(full), open_trajectory(out)
        assert ta.attrs == tb.attrs
        ta.close()
        tb.close()
        assert a["pos_cm"].shape == (frames + 1, 7, 3) and not np.array_equal(a["pos_cm"][4], a["pos_cm"][10])
    assert not [p for p in tmp_path.iterdir() if p.name.startswith(".")]  # no partial output left


@pytest.mark.parametrize("suffix", [".npz", ".zarr"])
def test_a_trajectory_at_one_frame_per_second_opens(tmp_path, suffix):
    """A scene's frame rate may be any rate above 0 (docs/scene-fields.md: render.fps > 0): a trajectory recorded
    at 1 fps opens, verifies and says its rate (the reader's bound is the scene's, not 'above 1')."""
    run = record.SpeciesRun([("ageha", 1)], seed=0, coefficients="dickinson1999", fps=1.0, device="cpu")
    out = tmp_path / f"slow{suffix}"
    record.record(run, out, 1)
    traj = open_trajectory(out)
    traj.verify()
    assert traj.fps == 1.0 and traj.frames == 2
