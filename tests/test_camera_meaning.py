"""Camera paths and culling checked for what they mean: every camera mode moves continuously over the whole clip
(and a loop comes back to where it started), each at the speed its definition gives; the pose kernels keep
every part whose scaled bounding sphere touches the view, at each of the frustum's planes."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from warpfly.kernels import poses as kp
from warpfly.render.camera import frustum, lens, look_at, make_camera
from warpfly.scene import Camera, parse_scene
from warpfly.world import World

SCENE = """
name = "cameras"
[world]
size_cm = [800.0, 800.0, 300.0]
[flowers]
count = 0
[population]
mix = { ageha = 2 }
area_cm = [200.0, 120.0]
height_cm = [60.0, 150.0]
[behaviour]
mode = "wander"
[render]
fps = 24.0
seconds = 2.0
"""
FPS, SECONDS = 24.0, 2.0


def poses_over_the_clip(camera: dict, frames: int, *, fly: bool = False) -> np.ndarray:
    """The renderer's camera (make_camera) at every frame 0 .. frames - 1; a follow camera over a flying world,
    the others over a clock."""
    loaded = parse_scene(SCENE, "cameras.toml", {"camera": camera})
    if fly:
        world = World(loaded, fps=FPS)
    else:
        world = SimpleNamespace(time=0.0, scene=loaded.scene)
    cam = make_camera(loaded.scene.camera, world, loaded.scene.render.seconds)
    out = []
    for k in range(frames):
        if fly and k:
            world.step_frame()
        elif not fly:
            world.time = k / FPS
        out.append(cam.pose(world))
    return np.array(out)


def steps(p: np.ndarray):
    """Per frame: how far the eye moved [cm] and how far the view axis turned [deg]."""
    move = np.linalg.norm(np.diff(p[:, :3, 3], axis=0), axis=1)
    axis = -p[:, :3, 2]
    turn = np.degrees(np.arccos(np.clip(np.sum(axis[1:] * axis[:-1], axis=1), -1, 1)))
    return move, turn


def assert_upright(p: np.ndarray):
    """Orthonormal camera frames with a level horizon (no roll: the x axis horizontal)."""
    r = p[:, :3, :3]
    np.testing.assert_allclose(r.transpose(0, 2, 1) @ r, np.tile(np.eye(3), (len(p), 1, 1)), atol=1e-9)
    np.testing.assert_allclose(r[:, 2, 0], 0.0, atol=1e-9)


def test_orbit_is_a_closed_circle_at_constant_speed():
    """An orbit of period 1 s over the 2 s clip: every frame's eye on the circle at the orbit's height, one
    frame's arc (2 pi r / period / fps) apart, looking at its centre; frame 24 is frame 0 again."""
    cam = {"mode": "orbit", "look_at_cm": [10.0, -20.0, 50.0], "orbit_radius_cm": 300.0, "orbit_height_cm": 120.0,
           "orbit_period_s": 1.0}
    p = poses_over_the_clip(cam, int(FPS * SECONDS) + 1)
    assert_upright(p)
    eye = p[:, :3, 3]
    np.testing.assert_allclose(np.hypot(eye[:, 0] - 10.0, eye[:, 1] + 20.0), 300.0, rtol=1e-9)
    np.testing.assert_allclose(eye[:, 2], 120.0)
    move, _ = steps(p)
    chord = 2 * 300.0 * math.sin(math.pi / FPS)
    np.testing.assert_allclose(move, chord, rtol=1e-6)
    to_centre = np.array([10.0, -20.0, 50.0]) - eye
    np.testing.assert_allclose(-p[:, :3, 2], to_centre / np.linalg.norm(to_centre, axis=1)[:, None], atol=1e-9)
    np.testing.assert_allclose(p[24], p[0], atol=1e-9)
    np.testing.assert_allclose(p[48], p[0], atol=1e-9)
    assert abs(math.atan2(eye[0, 1] + 20.0, eye[0, 0] - 10.0) + math.pi / 2) < 1e-9  # starts in front (-y)


def test_default_flyby_loops_once_over_the_clip():
    """The default flyby: a loop over half the population's area (an ellipse of semi-axes 50 x 30 cm) at the lower
    third of its heights (90 cm), travelled at constant speed once in the clip: frame 48 (t = 2 s) is frame 0's
    pose again, the last frame one step before it, every step the same length (the loop's length / 48), the
    view turning smoothly."""
    p = poses_over_the_clip({"mode": "flyby", "look_ahead_cm": 25.0}, int(FPS * SECONDS) + 1)
    assert_upright(p)
    eye = p[:, :3, 3]
    np.testing.assert_allclose(eye[:, 2], 90.0, atol=1e-9)
    np.testing.assert_allclose(np.hypot(eye[:, 0] / 50.0, eye[:, 1] / 30.0), 1.0, atol=0.02)
    move, turn = steps(p)
    a, b = 50.0, 30.0
    h = ((a - b) / (a + b)) ** 2
    perimeter = math.pi * (a + b) * (1 + 3 * h / (10 + math.sqrt(4 - 3 * h)))  # Ramanujan's
    assert move.sum() == pytest.approx(perimeter, rel=0.01)
    np.testing.assert_allclose(move, move.mean(), rtol=0.03)
    np.testing.assert_allclose(p[-1], p[0], atol=1e-6)
    assert turn.sum() == pytest.approx(360.0, rel=0.02)  # the view turns once round with the loop
    # it looks at the path 25 cm ahead: the eye's own track, read 25 cm of arc further on (interpolated over the
    # frames' eyes), is where each frame's view axis points, horizontally
    arc = np.concatenate([[0.0], np.cumsum(move)])
    ahead = np.stack([np.interp((arc[:-1] + 25.0) % arc[-1], arc, eye[:, j]) for j in range(3)], axis=1)
    to = ahead - eye[:-1]
    np.testing.assert_allclose(-p[:-1, :3, 2], to / np.linalg.norm(to, axis=1)[:, None], atol=0.01)
    angle = np.unwrap(np.arctan2(eye[:, 1] / 30.0, eye[:, 0] / 50.0))
    assert abs(angle[-1] - angle[0]) == pytest.approx(2 * math.pi, rel=1e-6)  # once round


def test_open_flyby_eases_from_its_first_point_to_its_last():
    """An open path of three points: the camera starts at the first point at rest, ends at the last at rest
    (easing over a tenth at each end), passes the middle one, and no step is longer than the constant speed
    between (length / (0.9 x clip)) allows or differs much from the step before."""
    path = [[-200.0, 0.0, 80.0], [0.0, 100.0, 100.0], [200.0, 0.0, 80.0]]
    p = poses_over_the_clip({"mode": "flyby", "path_cm": path, "look_ahead_cm": 30.0}, int(FPS * SECONDS) + 1)
    assert_upright(p)
    eye = p[:, :3, 3]
    np.testing.assert_allclose(eye[0], path[0], atol=1e-6)
    np.testing.assert_allclose(eye[-1], path[-1], atol=1e-6)
    assert np.linalg.norm(eye - path[1], axis=1).min() < 10.0
    move, turn = steps(p)
    length = move.sum()
    assert length > 2 * math.dist(path[0], path[1]) - 1.0
    assert move.max() <= length / (0.9 * FPS * SECONDS) * 1.02
    assert move[0] < 0.2 * move.max() and move[-1] < 0.2 * move.max()
    assert np.abs(np.diff(move)).max() < 0.25 * move.max()
    assert turn.max() < 10.0


def test_follow_and_fixed_cameras_are_continuous():
    """Over the whole clip the follow camera (springs behind a flying butterfly) never jumps: no step of the eye
    longer than a butterfly's frame of flight at 500 cm/s, no roll, the butterfly always inside the framing cone
    (atan(frame_box tan(fov / 2)) about the view axis), and the view never turning faster than the butterfly
    moves across it (plus 2 degrees a frame): the framing turns the view just enough, not onto the butterfly; the
    fixed camera does not move at all."""
    loaded = parse_scene(SCENE, "cameras.toml", {"camera": {"mode": "follow", "follow_index": 1}})
    world = World(loaded, fps=FPS)
    cam = make_camera(loaded.scene.camera, world, SECONDS)
    p, bug = [], []
    for k in range(int(FPS * SECONDS)):
        if k:
            world.step_frame()
        p.append(cam.pose(world))
        bug.append(world.swarm.state.pos.numpy()[1].copy())
    p, bug = np.array(p), np.array(bug, float)
    assert_upright(p)
    move, turn = steps(p)
    assert move.max() < 500.0 / FPS
    assert move.sum() > 1.0  # it did follow
    seen = bug - p[:, :3, 3]
    seen /= np.linalg.norm(seen, axis=1)[:, None]
    c = loaded.scene.camera
    limit = math.degrees(math.atan(c.frame_box * math.tan(math.radians(c.fov_deg) / 2)))
    off_axis = np.degrees(np.arccos(np.clip(np.sum(seen * -p[:, :3, 2], axis=1), -1, 1)))
    assert off_axis.max() <= limit + 1e-6, off_axis
    across = np.degrees(np.arccos(np.clip(np.sum(seen[1:] * seen[:-1], axis=1), -1, 1)))
    assert np.all(turn <= across + 2.0), np.c_[turn, across]
    q = poses_over_the_clip({"mode": "fixed", "position_cm": [100.0, -400.0, 150.0]}, 10)
    np.testing.assert_array_equal(q, np.tile(q[0], (10, 1, 1)))
    np.testing.assert_allclose(q[0], look_at([100.0, -400.0, 150.0], [0.0, 0.0, 60.0]))


# ---------------------------------------------------------------------- culling at every plane, scaled bounds
W, H = 128, 72
CAM = Camera(mode="fixed", position_cm=[30.0, -250.0, 90.0], look_at_cm=[-20.0, 10.0, 50.0], fov_deg=45.0)


def plane_probes(r: float):
    """Sphere centres (camera frame) at distance k r outside each side plane and the near plane, for k = 0.98
    (touching the view: kept) and 1.02 (culled), at several depths."""
    v = math.radians(CAM.fov_deg) / 2
    h = math.atan(W / H * math.tan(v))
    sides = {  # (point on the plane at depth 1, inward normal)
        "left": ((-math.tan(h), 0, -1), (math.cos(h), 0, -math.sin(h))),
        "right": ((math.tan(h), 0, -1), (-math.cos(h), 0, -math.sin(h))),
        "bottom": ((0, -math.tan(v), -1), (0, math.cos(v), -math.sin(v))),
        "top": ((0, math.tan(v), -1), (0, -math.cos(v), -math.sin(v))),
    }
    out = []
    for name, (edge, inward) in sides.items():
        for depth in (40.0, 150.0, 500.0):
            for k in (0.98, 1.02):
                out.append((name, k, depth * np.array(edge) - k * r * np.array(inward)))
    for k in (0.98, 1.02):  # in front of the lens, outside the near plane (1 cm) towards the camera
        out.append(("near", k, np.array([0.0, 0.0, -1.0 + k * r])))
    return out


def rotation(axis, angle):
    axis = np.asarray(axis, float) / np.linalg.norm(axis)
    x, y, z = axis
    c, s = math.cos(angle), math.sin(angle)
    k = np.array([[0, -z, y], [z, 0, -x], [-y, x, 0]])
    return np.eye(3) + s * k + (1 - c) * k @ k


def view(device):
    lns = lens(CAM, W, H, (800.0, 800.0, 300.0))
    pose = look_at(CAM.position_cm, CAM.look_at_cm)
    planes, _ = frustum(lns, W, H, pose)
    v = kp.View()
    v.planes = wp.array(planes, dtype=wp.vec4, device=device)
    v.eye = wp.vec3(*pose[:3, 3].astype(np.float32))
    v.focal_px = 50.0
    v.copies, v.shutter = 1, 0.0
    return v, pose


def test_static_parts_touching_the_view_are_kept(device):
    """A static part (a mesh of radius 2 cm about its origin) scaled by (1, 1.5, 4) and turned about an oblique
    axis: its bounds are a sphere of 2 x 4 = 8 cm; placed 0.98 of that outside any plane it is drawn, 1.02
    culled."""
    v, pose = view(device)
    r0, scale = 2.0, np.diag([1.0, 1.5, 4.0])
    turn = rotation([0.3, -0.5, 0.8], 1.1)
    cases = plane_probes(r0 * 4.0)
    got = []
    for _name, _k, c in cases:
        m = np.eye(4)
        m[:3, :3] = pose[:3, :3] @ turn @ scale
        m[:3, 3] = (pose @ np.append(c, 1.0))[:3]
        fam = kp.Family()
        fam.poses = wp.array(m[None].astype(np.float32), dtype=wp.mat44, device=device)
        fam.radius, fam.size, fam.px_high, fam.px_low, fam.count_at = r0, 1.0, 1.0e9, 0.0, 0
        v.counts = wp.zeros(2, dtype=int, device=device)
        far = kp.Far()
        far.mode = kp.FAR_NONE
        wp.launch(kp.static_instances, 1, inputs=[fam, v, None, far, 1], device=device)
        got.append(int(v.counts.numpy().sum()))
    assert got == [1 if k < 1 else 0 for _n, k, _c in cases], [(n, k) for (n, k, _), g in zip(cases, got)]


def test_butterflies_touching_the_view_are_kept(device):
    """A butterfly (bounding sphere of its family's radius, 9 cm) 0.98 of it outside any plane is drawn, 1.02
    culled."""
    v, pose = view(device)
    r = 9.0
    cases = plane_probes(r)
    centres = np.array([(pose @ np.append(c, 1.0))[:3] for _n, _k, c in cases], np.float32)
    n = len(centres)
    b = kp.Butterflies()
    b.pos = wp.array(centres, dtype=wp.vec3, device=device)
    fam = kp.Family()
    fam.radius, fam.size, fam.px_high, fam.px_low, fam.count_at = r, 1.0, 1.0e9, 0.0, 0
    fam.cap_high = fam.cap_low = 1 << 30
    far = kp.Far()
    far.mode = kp.FAR_NONE
    got = []
    for i in range(n):
        fam.members = wp.array([i], dtype=int, device=device)
        v.counts = wp.zeros(3, dtype=int, device=device)
        wp.launch(kp.butterfly_instances, 1, inputs=[b, fam, v, kp.Parts(), kp.Parts(), far, 1], device=device)
        got.append(int(v.counts.numpy().sum()))
    assert got == [1 if k < 1 else 0 for _n, k, _c in cases], [(n, k) for (n, k, _), g in zip(cases, got)]


def test_the_default_clip_keeps_the_tree_and_the_boulder_in_view():
    """The built-in scene's flyby is composed for its clip: at every frame the tree's trunk (at 1 m up) and the
    boulder lie inside the middle 90 % of the 16:9 frame, in front of the camera, by the pinhole model written
    here (the first path flew past them: its last 4 s showed stems and the horizon)."""
    from warpfly.scene import load_scene

    loaded = load_scene(None)
    sc = loaded.scene
    obstacles = sc.behaviour.obstacles
    boulder = next(o for o in obstacles if o.shape == "sphere")
    tree = next(o for o in obstacles if o.shape == "cylinder")
    targets = {"tree": np.array([tree.center_cm[0], tree.center_cm[1], 100.0]),
               "boulder": np.array([boulder.center_cm[0], boulder.center_cm[1], boulder.radius_cm / 2])}
    cam = make_camera(sc.camera, SimpleNamespace(time=0.0, scene=sc), sc.render.seconds)
    tan_v = math.tan(math.radians(sc.camera.fov_deg) / 2)
    tan_h = tan_v * sc.render.width / sc.render.height
    frames = round(sc.render.seconds * sc.render.fps)
    for k in range(frames):
        pose = cam.pose(SimpleNamespace(time=k / sc.render.fps, scene=sc))
        for name, p in targets.items():
            x, y, z = (np.linalg.inv(pose) @ np.append(p, 1.0))[:3]  # camera frame: looking down -z
            assert z < 0, (k, name)
            assert abs(x / -z) < 0.9 * tan_h and abs(y / -z) < 0.9 * tan_v, (k, name, x / -z / tan_h, y / -z / tan_v)
