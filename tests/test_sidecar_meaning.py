"""What a run says about itself: a render's sidecar (render.json), its stage times parts of the wall time; an
export's progress, one step a frame."""

from test_render import small_scene

from warpfly.render.job import render_job


def test_the_stage_times_are_parts_of_the_wall_time(tmp_path, device):
    """Every stage's time per frame (simulation, poses, draw, splat, read-back, encode) is at least 0, and they add
    up, over the frames, to no more than the call's wall time; the start-up is a part of it too (on CUDA with the
    far level splatted, its read-back and splat times included)."""
    loaded = small_scene(tmp_path)
    meta = render_job(loaded, tmp_path / "v.mp4", frames=3, quiet=True, device=device)
    ms = meta["ms_per_frame"]
    assert set(ms) == {"simulation", "poses", "draw", "splat", "readback", "encode"}
    assert all(v >= 0.0 for v in ms.values()), ms
    wall = meta["wall_seconds"]
    assert 0.0 <= meta["startup_seconds"] <= wall
    assert sum(ms.values()) * meta["frames"] / 1000.0 <= wall, (ms, wall)


def test_an_export_s_progress_counts_its_frames(tmp_path):
    """``export_usd``'s progress callback is told of every frame written, once: its steps add up to the frames."""
    import pytest

    pytest.importorskip("pxr")
    from small_world import small_scene as export_scene

    from warpfly import export as ex

    steps = []
    got = ex.export_usd(export_scene(tmp_path), tmp_path / "s.usdc", frames=4, start_frame=2, progress=steps.append)
    assert got["frames"] == 4 and sum(steps) == 4 and all(s > 0 for s in steps), steps
