"""Wing motion blur that looks like blur (issue 30): the nearest butterflies' wings are drawn at as many sub-frame
poses as keep the steps of their tips under a few pixels, so the fan they sweep shows no discrete copies."""

import math

import numpy as np
from test_render import H, W, butterfly_mask, place, small_scene

from warpfly import render
from warpfly.world import World

OLD = {"blur_poses_low": 0, "blur_poses_high": 0}  # every wing at the scene's blur_poses (4): the look before


def facing_scene(tmp_path):
    """One Monshiro (22 Hz, the meadow's 24 fps and 270 degree shutter: most of a beat per exposure) 14 cm in front
    of the camera, seen from behind along its body axis: its wings beat about the view's axis, so their tips sweep
    arcs around the image's centre."""
    return small_scene(tmp_path, population={"mix": {"monshiro": 1}}, flowers={"explicit": []},
                       world={"grass_tufts_per_m2": 0.0},
                       render={"shadows": False, "fps": 24.0, "shutter_deg": 270.0, "blur_poses": 4},
                       camera={"position_cm": [0.0, -10.0, 40.0], "look_at_cm": [0.0, 0.0, 40.0], "fov_deg": 40.0})


def pin(world):
    place(world, [[0.0, 0.0, 40.0]], yaw_deg=90.0)
    world.swarm.state.vel.zero_()


def swept(world, shutter: float, n: int = 48) -> np.ndarray:
    """The pixels the simulated wings covered during the exposure that ends ``shutter`` [s] from now: the union of
    their masks at n instants, the simulation stepped in between (the body held still). Leaves the world at the
    exposure's end."""
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(world.loaded.scene, width=W, height=H,
                                                                     shutter_s=0.0))
    per = round(12000 * shutter / n)  # substeps between the instants
    mask = np.zeros((H, W), bool)
    for _ in range(n):
        world.swarm.advance(per)
        pin(world)
        mask |= butterfly_mask(r)
    r.close()
    return mask


def shown(world, **settings) -> np.ndarray:
    """Where the blurred frame differs from the background (the butterfly moved out of view)."""
    r = render.SceneRenderer(world, render.RenderSettings.from_scene(world.loaded.scene, width=W, height=H,
                                                                     **settings))
    img = r.draw(color_only=True)[0].astype(int)
    assert r.drawn()["butterflies"]["high"] == 1
    place(world, [[0.0, -300.0, 40.0]])
    bg = r.draw(color_only=True)[0].astype(int)
    pin(world)
    r.close()
    return np.abs(img - bg).max(axis=2) > 6


def arc_profile(mask: np.ndarray, r0: float, r1: float, bins: int = 60) -> np.ndarray:
    """The share of the pixels of a ring around the image's centre (radii r0-r1 [px]) in ``mask``, per angle bin."""
    y, x = np.mgrid[:H, :W]
    dx, dy = x + 0.5 - W / 2, y + 0.5 - H / 2
    rad = np.hypot(dx, dy)
    ring = (rad >= r0) & (rad < r1)
    b = ((np.arctan2(dy, dx) + math.pi) / (2 * math.pi) * bins).astype(int) % bins
    total = np.bincount(b[ring], minlength=bins)
    hit = np.bincount(b[ring & mask], minlength=bins)
    return hit / np.maximum(total, 1)


def jumps(profile: np.ndarray, passed: np.ndarray) -> np.ndarray:
    """The changes of a ring's profile between neighbouring sectors the wings passed through."""
    both = passed & np.roll(passed, -1)
    return np.abs(np.roll(profile, -1) - profile)[both]


def test_blurred_wings_show_no_discrete_copies(tmp_path):
    """Along the ring that the outer half of the wings sweeps, every 6 degree sector the simulated wings passed
    through during the exposure (their masks at 48 instants) shows the blurred wing, and the share of it that
    does changes little from one sector to the next: no copy stands apart. With every wing at 4 poses (the look
    before) the tips' steps are sectors wide: sectors between the copies show nothing, next to sectors full."""
    loaded = facing_scene(tmp_path)
    world = World(loaded)
    shutter = 0.75 / 24
    assert math.isclose(render.RenderSettings.from_scene(loaded.scene).shutter_s, shutter)
    for _ in range(3):
        world.step_frame()
        pin(world)
    truth = swept(world, shutter)  # (the frame is then drawn at the exposure's end)
    ys, xs = np.nonzero(truth)
    reach = np.hypot(xs + 0.5 - W / 2, ys + 0.5 - H / 2).max()  # the wing tips' radius [px]
    assert reach > 45, reach  # wings over 40 px long: the high level
    r0, r1 = 0.55 * reach, 0.9 * reach
    passed = arc_profile(truth, r0, r1) > 0.25
    assert passed.sum() >= 30, passed.sum()  # the wings swept half the ring
    smooth, old = (arc_profile(shown(world, **kw), r0, r1) for kw in ({}, OLD))
    assert smooth[passed].min() > 0.0, np.round(smooth[passed], 2)
    assert jumps(smooth, passed).max() < 0.3, np.round(smooth[passed], 2)
    assert (old[passed] == 0).sum() >= 10, np.round(old[passed], 2)
    assert jumps(old, passed).max() > 0.5, np.round(old[passed], 2)


def test_the_sidecar_says_how_many_poses_a_wing_takes(tmp_path):
    """render.json's ``wing_poses``: the most sub-frame poses a wing is drawn at on the low and high levels (the
    settings' blur_poses_low / blur_poses_high, never fewer than the body's blur_poses) and the tip step they keep
    under; with the shutter closed one pose and no step."""
    from warpfly.render.job import render_job
    from warpfly.scene import load_scene

    facing_scene(tmp_path)
    cases = [({"shutter_deg": 270.0, "blur_poses": 4}, {"low": 4, "high": 32, "gap_px": 4.0}),
             ({"shutter_deg": 270.0, "blur_poses": 32}, {"low": 32, "high": 32, "gap_px": 4.0}),
             ({"shutter_deg": 0.0, "blur_poses": 4}, {"low": 1, "high": 1, "gap_px": None})]
    for k, (over, want) in enumerate(cases):
        loaded = load_scene(tmp_path / "small.toml", overrides={"render": {**over, "width": W, "height": H}})
        meta = render_job(loaded, tmp_path / f"v{k}", frames=1, quiet=True)
        assert meta["wing_poses"] == want, (over, meta["wing_poses"])
        assert meta["blur_poses"] == (over["blur_poses"] if over["shutter_deg"] else 1)
