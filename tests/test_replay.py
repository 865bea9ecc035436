"""Replay and windows of a clip: `render --from` poses every butterfly exactly as the live render did, and
`render --start-frame K --frames M` (and a checkpointed, interrupted, resumed render) draws the live clip's frames.

Two live CPU renders of the same frame can differ in a few pixels (a known issue being investigated elsewhere),
so instance buffers are compared exactly and pixels with that tolerance."""

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from PIL import Image
from small_world import small_scene, small_scene_file

from warpfly import checkpoint, record, render
from warpfly.errors import ConfigError
from warpfly.render import resumable
from warpfly.replay import ReplayWorld
from warpfly.trajectory import open_trajectory
from warpfly.world import World


def close_frames(a: np.ndarray, b: np.ndarray) -> bool:
    """Equal but for a few pixels (at most 0.5 % differ by more than 16 levels)."""
    bad = (np.abs(a.astype(int) - b.astype(int)).max(axis=2) > 16).sum()
    return bad <= max(20, 0.005 * a.shape[0] * a.shape[1])


def instance_rows(r) -> list[np.ndarray]:
    """The rows the pose kernels wrote for this frame, per butterfly batch (CPU: the host staging arrays)."""
    return [b.host.numpy()[:b.count].copy() for b in r.instances.butterfly_batches if b.host is not None]


def test_a_replayed_frame_equals_the_live_frame(tmp_path):
    """Frame k of a replay (from .zarr and from .npz) has the live render's instance buffers bit for bit, and its
    pixels within the tolerance."""
    loaded = small_scene(tmp_path)
    for suffix in (".zarr", ".npz"):
        record.record(record.SceneRun.from_scene(loaded, device="cpu"), tmp_path / f"run{suffix}", 8)
    settings = render.RenderSettings.from_scene(loaded.scene)

    def frames(world):  # one renderer at a time: GL contexts are not shared
        r = render.SceneRenderer(world, settings)
        out = []
        try:
            for k in (0, 5, 8):
                world.advance_to(k)
                img, _ = r.draw(color_only=True)
                out.append((world.time, instance_rows(r), img))
        finally:
            r.close()
        return out

    live = frames(World(loaded, fps=loaded.scene.render.fps))
    assert all(sum(len(x) for x in rows) == 3 * 7 for _, rows, _ in live)  # the test's camera sees every butterfly
    for suffix in (".zarr", ".npz"):
        replay = frames(ReplayWorld(open_trajectory(tmp_path / f"run{suffix}"), loaded))
        for (t0, rows0, img0), (t1, rows1, img1) in zip(live, replay):
            assert t0 == t1
            for a, b in zip(rows0, rows1, strict=True):
                np.testing.assert_array_equal(a, b)
            assert close_frames(img0, img1)


def test_a_window_of_the_clip_is_the_clip_s_frames(tmp_path):
    """`render_job(start_frame=3, frames=4)` draws frames 3..6 of the full clip: the world reached frame 3 by
    simulating."""
    loaded = small_scene(tmp_path)
    full = render.render_job(loaded, tmp_path / "full", frames=7, quiet=True)
    part = render.render_job(loaded, tmp_path / "part", frames=4, start_frame=3, quiet=True)
    assert part["start_frame"] == 3 and part["frames"] == 4 and part["simulated_seconds"] == full["simulated_seconds"]
    for j in range(4):
        a = np.asarray(Image.open(tmp_path / "full" / f"frame_{3 + j:06d}.png"))
        b = np.asarray(Image.open(tmp_path / "part" / f"frame_{j:06d}.png"))
        assert close_frames(a, b), j


def interrupt_segmented_render(monkeypatch, loaded, out, ck, segment: int) -> None:
    """A checkpointed render of 7 frames in segments of 2, interrupted (Ctrl-C) as segment ``segment`` starts."""
    monkeypatch.setattr(resumable, "FIRST_SEGMENT", 2)
    monkeypatch.setattr(resumable, "MIN_SEGMENT", 2)
    calls = []
    job = resumable.render_job

    def interrupted(*args, **kw):
        calls.append(1)
        if len(calls) == segment:
            raise KeyboardInterrupt
        return job(*args, **kw)

    monkeypatch.setattr(resumable, "render_job", interrupted)
    with pytest.raises(KeyboardInterrupt):
        resumable.render_resumable(loaded, out, checkpoint_path=ck, every_s=1e-9, frames=7)
    monkeypatch.setattr(resumable, "render_job", job)


def test_an_interrupted_render_resumes_to_the_whole_clip(tmp_path, monkeypatch):
    """A checkpointed render interrupted in its third segment resumes from the checkpoint: the PNG folder then
    holds every frame of the uninterrupted render; nothing appeared under the output's name before."""
    loaded = small_scene(tmp_path)
    full = tmp_path / "full"
    render.render_job(loaded, full, frames=7, quiet=True)
    out, ck = tmp_path / "clip", tmp_path / "ck.npz"
    interrupt_segmented_render(monkeypatch, loaded, out, ck, segment=3)
    assert not out.exists() and ck.exists()
    meta = resumable.resume(ck)
    frames = sorted(out.glob("frame_*.png"))
    assert len(frames) == 7 and meta["frames"] == 7 and meta["segments"] >= 3
    for j, f in enumerate(frames):
        assert close_frames(np.asarray(Image.open(f)), np.asarray(Image.open(full / f"frame_{j:06d}.png"))), j
    assert json.loads((out / "render.json").read_text())["frames"] == 7
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # no parts folder left
    ref = World(loaded)  # the state after the last frame: bit-identical to an uninterrupted run's
    ref.advance_to(6)
    saved, _ = checkpoint.read(ck)
    for key, value in checkpoint.world_arrays(ref).items():
        np.testing.assert_array_equal(saved[key], value, err_msg=key)


def test_two_checkpointed_renders_to_one_output_never_share_their_parts(tmp_path, monkeypatch):
    """Two `render --checkpoint` runs to the same output shared and wiped one hidden parts folder (both exit 0,
    one run's frames the other's, or 51 of 100 frames): each run now has a parts folder of its own, a resume
    finishes its own clip and leaves the other's parts alone, and a folder the user named like the old parts
    folder is never touched. A checkpoint pointing at another folder, or at a segment with fewer frames than it
    says, or at a segment that is not a name of the output's kind in the parts folder (an MP4 segment of a PNG
    folder, another suffix, a path out of it to a folder of frames), is refused before anything is drawn."""
    from damage import rewrite_checkpoint

    mine = tmp_path / ".clip.parts"
    mine.mkdir()
    (mine / "notes.txt").write_text("mine")
    a, b = small_scene(tmp_path), small_scene(tmp_path, {"population": {"seed": 5}})
    full_b = tmp_path / "full_b"
    render.render_job(b, full_b, frames=7, quiet=True)
    out = tmp_path / "clip"
    interrupt_segmented_render(monkeypatch, a, out, tmp_path / "a.npz", segment=3)
    interrupt_segmented_render(monkeypatch, b, out, tmp_path / "b.npz", segment=3)
    parts = {k: checkpoint.read(tmp_path / f"{k}.npz")[1]["render"]["parts"] for k in "ab"}
    assert parts["a"] != parts["b"]
    for key, value, needle in (("parts", str(tmp_path), "not the hidden parts folder"),
                               ("parts", str(mine), "not the hidden parts folder"),
                               ("segments.1.frames", 3, "holds 2 frames, the checkpoint says 3"),
                               ("segments.0.name", "segment_0000.mp4", "not a segment of"),
                               ("segments.0.name", "segment_0000.txt", "not a segment"),
                               ("segments.0.name", "../full_b", "not a segment")):
        def edit(arrays, meta):
            node = meta["render"]
            *path, leaf = key.split(".")
            for p in path:
                node = node[int(p)] if p.isdigit() else node[p]
            node[leaf] = value
        rewrite_checkpoint(tmp_path / "b.npz", tmp_path / "bad.npz", edit)
        with pytest.raises(ConfigError, match=needle):
            resumable.resume(tmp_path / "bad.npz")
    resumable.resume(tmp_path / "a.npz")
    assert not Path(parts["a"]).exists() and len(list(Path(parts["b"]).glob("segment_*/frame_*.png"))) == 4
    resumable.resume(tmp_path / "b.npz")
    frames = sorted(out.glob("frame_*.png"))
    assert len(frames) == 7 and not Path(parts["b"]).exists()
    for j, f in enumerate(frames):
        assert close_frames(np.asarray(Image.open(f)), np.asarray(Image.open(full_b / f"frame_{j:06d}.png"))), j
    assert (mine / "notes.txt").read_text() == "mine"


def test_a_resumed_follow_render_keeps_the_camera_and_the_poster(tmp_path, monkeypatch):
    """A follow camera's springs go on across segments and across --resume (the segment sidecars carry them): the
    resumed MP4's camera ends where one render's does, and its poster is one render's poster frame."""
    loaded = small_scene(tmp_path, {"camera": {"mode": "follow", "follow_index": 0}})
    full = render.render_job(loaded, tmp_path / "full.mp4", frames=7, quiet=True)
    out, ck = tmp_path / "clip.mp4", tmp_path / "ck.npz"
    interrupt_segmented_render(monkeypatch, loaded, out, ck, segment=2)
    meta = resumable.resume(ck)
    assert meta["segments"] >= 2 and meta["camera_state"] == full["camera_state"]
    assert meta["poster_frame"] == full["poster_frame"] and (tmp_path / "clip.png").exists()
    assert close_frames(np.asarray(Image.open(tmp_path / "clip.png")), np.asarray(Image.open(tmp_path / "full.png")))


def test_cli_replays_a_window_and_joins_mp4_segments(tmp_path):
    """`simulate --scene --out run.zarr`, `render --from run.zarr --start-frame 2 --frames 3 --camera fixed`, and a
    checkpointed `render` whose segments are joined into one MP4 with every frame."""
    from warpfly.video import probe

    scene = small_scene_file(tmp_path)

    def warpfly(*args):
        r = subprocess.run([sys.executable, "-m", "warpfly.cli", *args], capture_output=True, text=True, timeout=300,
                           cwd=tmp_path)
        assert r.returncode == 0, r.stderr
        return r

    warpfly("simulate", "--scene", str(scene), "--out", "run.zarr", "-q")
    assert open_trajectory(tmp_path / "run.zarr").frames == 10  # the scene's 0.3 s at 30 fps, and frame 0
    warpfly("render", "--from", "run.zarr", "--start-frame", "2", "--frames", "3", "--camera", "fixed", "--out",
            "replay.mp4", "-q")
    assert probe(tmp_path / "replay.mp4")["frames"] == 3
    warpfly("render", str(scene), "--frames", "25", "--checkpoint", "ck.npz", "--checkpoint-every", "0.000001",
            "--out", "it's\nclip.mp4", "-q")  # (a quote and a newline in the name: no path of the user's is in
    assert probe(tmp_path / "it's\nclip.mp4")["frames"] == 25  # ffmpeg's concat list) segments of 10, 15 frames
    assert json.loads((tmp_path / "it's\nclip.json").read_text())["segments"] == 2
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", "--from", "run.zarr", "--seed", "3"],
                       capture_output=True, text=True, cwd=tmp_path)
    assert r.returncode == 2 and "--seed" in r.stderr and "Traceback" not in r.stderr


def test_a_replay_draws_one_pose_per_butterfly_even_with_a_shutter(tmp_path):
    """Motion blur needs the beat's half strokes, which a trajectory does not record: with a 180 degree shutter
    the live renderer draws blur_poses sub-frame poses per butterfly, a replay's renderer one (no blur)."""
    loaded = small_scene(tmp_path, {"render": {"shutter_deg": 180.0, "blur_poses": 4}})
    record.record(record.SceneRun.from_scene(loaded, device="cpu"), tmp_path / "run.npz", 2)
    settings = render.RenderSettings.from_scene(loaded.scene)
    for world, copies in ((World(loaded, fps=loaded.scene.render.fps), 4),
                          (ReplayWorld(open_trajectory(tmp_path / "run.npz"), loaded), 1)):
        r = render.SceneRenderer(world, settings)  # one renderer at a time: GL contexts are not shared
        try:
            assert r.copies == copies and r.instances.copies == copies
        finally:
            r.close()
