"""What a render's sidecar (render.json) says about its own run: the stage times are parts of the wall time."""

from test_render import small_scene

from warpfly.render.job import render_job


def test_the_stage_times_are_parts_of_the_wall_time(tmp_path):
    """Every stage's time per frame (simulation, poses, draw, splat, read-back, encode) is at least 0, and they add
    up, over the frames, to no more than the call's wall time; the start-up is a part of it too."""
    loaded = small_scene(tmp_path)
    meta = render_job(loaded, tmp_path / "v.mp4", frames=3, quiet=True)
    ms = meta["ms_per_frame"]
    assert set(ms) == {"simulation", "poses", "draw", "splat", "readback", "encode"}
    assert all(v >= 0.0 for v in ms.values()), ms
    wall = meta["wall_seconds"]
    assert 0.0 <= meta["startup_seconds"] <= wall
    assert sum(ms.values()) * meta["frames"] / 1000.0 <= wall, (ms, wall)
