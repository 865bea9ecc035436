"""Tests that reach the case they name (issue 15): several butterflies at one flower, converging courses, every
threshold 1 degree either side, the instance matrices against the geometry the flight model documents, culling
at the frustum's edge, the scene's bounds at their edge, the lift/drag formulas at many angles from their
published constants, and the course's retry count. Each was written against a small plausible bug that the
suite let through before (named in each docstring)."""

import math
from types import SimpleNamespace

import numpy as np
import pytest
import warp as wp

from warpfly.errors import ConfigError
from warpfly.kernels.control import altitude_mode
from warpfly.kernels.types import Behaviour, Mode, SpeciesParams
from warpfly.scene import parse_scene
from warpfly.species import PRESETS
from warpfly.world import World

GARDEN = """
name = "one flower"
[world]
size_cm = [300.0, 300.0, 200.0]
[flowers]
count = 0
explicit = [ { kind = "sunflower", position_cm = [0.0, 0.0], height_cm = 40.0, capacity = 2 },
             { kind = "daisy", position_cm = [60.0, 0.0], height_cm = 30.0, capacity = 1 } ]
[population]
seed = 3
area_cm = [80.0, 80.0]
height_cm = [50.0, 80.0]
mix = { ageha = 4, monshiro = 4 }
[behaviour]
feed_seconds = [3.0, 4.0]
dance_probability = 0.0
"""


def test_capacity_holds_with_a_crowd_at_each_flower():
    """Eight butterflies, two flowers of capacity 2 and 1: each flower is full most of the time and never holds
    more than its capacity (planted: a landing allowed when occupancy == capacity, off by one)."""
    world = World(parse_scene(GARDEN, "garden.toml"))
    cap = world.behaviour.flowers.capacity.numpy()
    most = np.zeros(2, int)
    full = np.zeros(2, int)
    frames = 15 * 30
    for _ in range(frames):
        world.step_frame()
        b = world.behaviour.snapshot()
        feeding = np.bincount(b["flower"][b["behaviour"] == int(Behaviour.FEEDING)], minlength=2)
        assert np.all(feeding <= cap) and np.array_equal(b["occupancy"][:2], feeding)
        most = np.maximum(most, feeding)
        full += feeding == cap
    assert np.array_equal(most, cap) and np.all(full > frames // 4)  # the case is reached, and often


def test_capacity_when_a_crowd_arrives_in_the_same_frame():
    """All eight butterflies reach the sunflower (capacity 2) in the same frame: exactly two land, the others
    search again, and the flower's occupancy says two (planted: a landing allowed when occupancy == capacity)."""
    world = World(parse_scene(GARDEN, "garden.toml"))
    b, n = world.behaviour.data, world.n
    head = world.behaviour.flowers.head.numpy()[0]
    world.swarm.state.pos.assign(np.tile(head, (n, 1)).astype(np.float32))
    b.state.assign(np.full(n, int(Behaviour.APPROACH), np.int32))
    b.flower.assign(np.zeros(n, np.int32))
    b.timer.assign(np.full(n, 10.0, np.float32))
    world.behaviour.update()
    snap = world.behaviour.snapshot()
    landed = snap["behaviour"] == int(Behaviour.FEEDING)
    assert landed.sum() == 2 and snap["occupancy"][0] == 2 and world.swarm.control.perch.numpy().sum() == 2
    assert np.all(snap["behaviour"][~landed] != int(Behaviour.FEEDING))


SEPARATE = """
name = "head on"
[world]
size_cm = [600.0, 600.0, 300.0]
[flowers]
count = 0
[population]
height_cm = [50.0, 200.0]
mix = { ageha = 2 }
[behaviour]
separation_cm = 6.0
attraction = 0.0
search_step_cm = 1.0
dance_probability = 0.0
"""


def test_separation_on_converging_courses():
    """Two butterflies 10 cm apart flying at each other (within 3 separation distances): each one's next target
    is 40 cm away from the other and above it; a third, far away, searches beside itself (planted: separation
    reversed, or switched off)."""
    world = World(parse_scene(SEPARATE.replace("ageha = 2", "ageha = 3"), "headon.toml"))
    sw = world.swarm
    sw.state.pos.assign(np.array([[-5, 0, 100], [5, 0, 100], [200, 200, 100]], np.float32))
    sw.state.vel.assign(np.array([[150, 0, 0], [-150, 0, 0], [0, 0, 0]], np.float32))
    sw.state.yaw.assign(np.array([0.0, math.pi, 0.0], np.float32))
    world.behaviour.update()
    target = sw.control.cp_points.numpy()[sw.control.cp_start.numpy()]
    assert target[0, 0] < -40 and target[1, 0] > 40 and np.all(target[:2, 2] > 105)  # away and up
    assert np.abs(target[:2, 1]).max() < 1e-3
    assert np.linalg.norm(target[2, :2] - [200, 200]) < 2  # nobody near: no steering
    world.behaviour.update()  # and the next frame, still converging: still away
    target = sw.control.cp_points.numpy()[sw.control.cp_start.numpy()]
    assert target[0, 0] < -40 and target[1, 0] > 40


# ---------------------------------------------------------------------- thresholds, 1 degree either side
@wp.kernel
def _modes(sp: wp.array(dtype=SpeciesParams), psi: wp.array(dtype=float), speed: wp.array(dtype=float),
           prev: wp.array(dtype=int), out: wp.array(dtype=int)):
    i = wp.tid()
    out[i] = altitude_mode(sp[0], psi[i], speed[i], prev[i])


def modes(name, psi_deg, speed=0.0, prev=Mode.CRUISE, device="cpu"):
    """The altitude modes the kernel picks for target elevations ``psi_deg`` at ``speed`` after mode ``prev``."""
    from warpfly.sim import pack_species

    psi = np.radians(np.asarray(psi_deg, np.float64)).astype(np.float32)
    n = len(psi)
    out = wp.zeros(n, dtype=int, device=device)
    wp.launch(_modes, n, inputs=[wp.array([pack_species(PRESETS[name])], dtype=SpeciesParams, device=device),
                                 wp.array(psi, dtype=float, device=device),
                                 wp.array(np.full(n, speed, np.float32), dtype=float, device=device),
                                 wp.array(np.full(n, int(prev), np.int32), dtype=int, device=device), out],
              device=device)
    return [Mode(m) for m in out.numpy()]


@pytest.mark.parametrize("name", list(PRESETS))
def test_climb_and_descend_thresholds_one_degree_either_side(device, name):
    """Cruise 1 degree inside psi_up and psi_down, climb / descend 1 degree outside; Monshiro dives 1 degree
    below psi_drop and descends 1 degree above it (planted: the thresholds moved by a few degrees)."""
    s = PRESETS[name]
    got = modes(name, [s.psi_up_deg + 1, s.psi_up_deg - 1, s.psi_down_deg + 1, s.psi_down_deg - 1], device=device)
    assert got == [Mode.CLIMB, Mode.CRUISE, Mode.CRUISE, Mode.DESCEND]
    if s.psi_drop_deg is not None:
        assert modes(name, [s.psi_drop_deg + 1, s.psi_drop_deg - 1], device=device) == [Mode.DESCEND, Mode.DIVE]


def test_glide_speeds_one_cm_s_either_side(device):
    """Ruri-tateha glides from 1 cm/s above its upper target speed, and keeps gliding to 1 cm/s above the lower."""
    s = PRESETS["ruri_tateha"]
    hi, lo = s.glide_speed_upper_cm_s, s.glide_speed_lower_cm_s
    assert modes("ruri_tateha", [20.0], hi + 1, device=device) == [Mode.GLIDE]
    assert modes("ruri_tateha", [20.0], hi - 1, device=device) == [Mode.CRUISE]
    assert modes("ruri_tateha", [20.0], lo + 1, Mode.GLIDE, device=device) == [Mode.GLIDE]
    assert modes("ruri_tateha", [20.0], lo - 1, Mode.GLIDE, device=device) == [Mode.CRUISE]


@pytest.mark.parametrize("name", ["ageha", "ruri_tateha"])
def test_sharp_turn_threshold_one_degree_either_side(device, name):
    """A downstroke starting with the target 1 degree beyond phi_max is a sharp turn, 1 degree within it not."""
    from warpfly.swarm import Swarm

    s = PRESETS[name]
    flags = []
    for a in (s.phi_max_deg + 1, s.phi_max_deg - 1):
        t = (1000 * math.cos(math.radians(a)), 1000 * math.sin(math.radians(a)), 100.0)
        sw = Swarm([s], [0], [[0.0, 0.0, 100.0]], phase=0.999, control_points=[[[*t, 1.0]]], device=device)
        sw.advance(2)  # crosses the top of the stroke: the downstroke's turn is latched
        flags.append(int(sw.state.sharp.numpy()[0]))
    assert flags == [1, 0]


# ---------------------------------------------------------------------- poses against the documented geometry
def body_axes(yaw, pitch):
    """Forward (pitch + = head up), left and up of the body, from what the angles mean."""
    fwd = np.array([math.cos(pitch) * math.cos(yaw), math.cos(pitch) * math.sin(yaw), math.sin(pitch)])
    left = np.array([-math.sin(yaw), math.cos(yaw), 0.0])
    return fwd, left, np.cross(fwd, left)


def expected_matrices(p, yaw, pitch, phi, beta, root):
    """kernels/flight.py's geometry: a wing of side s flapped by phi spans (0, s cos phi, sin phi) in the body
    frame, its normal before feathering is n0 = (0, -s sin phi, cos phi), feathering beta (+ = leading edge up)
    turns it to cos(beta) n0 - sin(beta) x; the right wing's mesh is the left's mirrored in y."""
    fwd, left, up = body_axes(yaw, pitch)
    B = np.column_stack([fwd, left, up])
    out = [np.eye(4)]
    out[0][:3, :3], out[0][:3, 3] = B, p
    for s in (1.0, -1.0):
        n0 = np.array([0.0, -s * math.sin(phi), math.cos(phi)])
        x = np.array([1.0, 0.0, 0.0])
        chord = math.cos(beta) * x + math.sin(beta) * n0  # the leading edge's direction
        normal = math.cos(beta) * n0 - math.sin(beta) * x
        span = np.array([0.0, s * math.cos(phi), math.sin(phi)])
        local_y = s * span  # the mesh's +y: along the span for the left wing, against it for the mirrored right
        m = np.eye(4)
        m[:3, :3] = B @ np.column_stack([chord, local_y, normal])
        m[:3, 3] = p + B @ np.array([root[0], s * root[1], root[2]])
        out.append(m)
    return out


def test_instance_matrices_match_the_flight_models_geometry(device):
    """Body, left and right wing matrices of kernels/poses.py for random poses, against the geometry written
    independently from the flight model's definitions (planted: the body pitch's sign; the right wing not
    mirrored)."""
    from warpfly.kernels import poses as kp

    @wp.kernel
    def k(p: wp.array(dtype=wp.vec3), a: wp.array(dtype=wp.vec4), rt: wp.array(dtype=wp.vec3),
          out: wp.array2d(dtype=wp.mat44)):
        i = wp.tid()
        body, left, right = kp.butterfly_matrices(p[i], a[i][0], a[i][1], a[i][2], a[i][3], rt[i])
        out[i, 0] = body
        out[i, 1] = left
        out[i, 2] = right

    rng = np.random.default_rng(6)
    n = 40
    p = rng.uniform(-100, 100, (n, 3)).astype(np.float32)
    ang = np.column_stack([rng.uniform(-np.pi, np.pi, n), rng.uniform(-0.8, 0.8, n), rng.uniform(-1.4, 1.5, n),
                           rng.uniform(-0.6, 0.6, n)]).astype(np.float32)
    rt = rng.uniform(0.1, 0.4, (n, 3)).astype(np.float32)
    out = wp.zeros((n, 3), dtype=wp.mat44, device=device)
    wp.launch(k, n, inputs=[wp.array(p, dtype=wp.vec3, device=device), wp.array(ang, dtype=wp.vec4, device=device),
                            wp.array(rt, dtype=wp.vec3, device=device), out], device=device)
    got = out.numpy()
    for i in range(n):
        want = expected_matrices(p[i].astype(float), *ang[i].astype(float), rt[i].astype(float))
        for j in range(3):
            np.testing.assert_allclose(got[i, j], want[j], atol=2e-4, err_msg=f"butterfly {i}, part {j}")
    # and what the wings do: both tips rise together when the wings flap up
    tips = [expected_matrices(np.zeros(3), 0.0, 0.0, 0.5, 0.0, np.zeros(3))[j][:3, :3] @ [0, s, 0] for j, s in
            ((1, 1.0), (2, -1.0))]
    assert tips[0][2] > 0.4 and tips[1][2] > 0.4 and tips[0][1] > 0 > tips[1][1]


def test_culling_at_the_frustums_edge(device):
    """A bounding sphere just outside the left edge of the view by 0.98 of its radius is kept, by 1.02 culled
    (planted: the frustum planes left unnormalised)."""
    from warpfly.kernels import poses as kp
    from warpfly.render.camera import frustum, lens, look_at
    from warpfly.scene import Camera

    @wp.kernel
    def k(c: wp.array(dtype=wp.vec3), r: float, view: kp.View, out: wp.array(dtype=int)):
        i = wp.tid()
        out[i] = kp.view_level(c[i], r, view, 1.0, 1.0e9, 0.0)

    w, h = 320, 180
    cam = Camera(mode="fixed", position_cm=[10.0, -300.0, 80.0], look_at_cm=[30.0, 0.0, 60.0], fov_deg=50.0)
    lns = lens(cam, w, h, (800.0, 800.0, 300.0))
    pose = look_at(cam.position_cm, cam.look_at_cm)
    planes, _ = frustum(lns, w, h, pose)
    half = math.atan(w / h * math.tan(math.radians(cam.fov_deg) / 2))  # horizontal half angle
    edge = np.array([-math.sin(half), 0.0, -math.cos(half)])  # on the left plane, in the camera's frame
    inward = np.array([math.cos(half), 0.0, -math.sin(half)])
    r = 5.0
    pts = []
    for depth in (50.0, 200.0, 600.0):
        for k_out in (0.98, 1.02):
            q = depth * edge - k_out * r * inward
            pts.append((pose @ np.append(q, 1.0))[:3])
    view = kp.View()
    view.planes = wp.array(planes, dtype=wp.vec4, device=device)
    view.eye = wp.vec3(*pose[:3, 3].astype(np.float32))
    view.focal_px = 100.0
    view.counts = wp.zeros(1, dtype=int, device=device)
    out = wp.zeros(len(pts), dtype=int, device=device)
    wp.launch(k, len(pts), inputs=[wp.array(np.array(pts, np.float32), dtype=wp.vec3, device=device), r, view, out],
              device=device)
    assert [int(x) >= 0 for x in out.numpy()] == [True, False] * 3


# ---------------------------------------------------------------------- scene bounds at their edge
def test_flowers_inside_the_world_to_the_centimetre():
    """An explicit flower 1 cm inside the world's edge is kept, 1 cm outside refused; a flower area the world's
    size is kept, 1 cm larger refused (planted: both bounds loosened)."""
    base = 'name = "b"\n[world]\nsize_cm = [400.0, 300.0, 200.0]\n[population]\nmix = { ageha = 1 }\n[flowers]\n'
    flower = "explicit = [ {{ kind = 'daisy', position_cm = [{x}, {y}] }} ]\n"
    for x, y in ((199.0, 0.0), (0.0, -149.0)):
        parse_scene(base + flower.format(x=x, y=y), "edge.toml")
    for x, y in ((201.0, 0.0), (0.0, -151.0)):
        with pytest.raises(ConfigError, match="outside the world"):
            parse_scene(base + flower.format(x=x, y=y), "edge.toml")
    parse_scene(base + "count = 5\narea_cm = [400.0, 300.0]\n", "edge.toml")
    for area in ("[401.0, 300.0]", "[400.0, 301.0]"):
        with pytest.raises(ConfigError, match="larger than the world"):
            parse_scene(base + f"count = 5\narea_cm = {area}\n", "edge.toml")


# ---------------------------------------------------------------------- lift and drag from the publications
@pytest.mark.parametrize("model", ["dickinson1999", "wang2004"])
def test_lift_and_drag_formulas_at_every_5_degrees(device, model):
    """The kernel's C_l, C_d at 2.5, 7.5, ..., 87.5 degrees against the formulas with the constants as
    published (written here, not imported): Dickinson, Lehmann & Sane 1999 C_L = 0.225 + 1.58 sin(2.13 a -
    7.20), C_D = 1.92 - 1.55 cos(2.04 a - 9.82); Wang, Birch & Dickinson 2004 C_L = 1.2 sin 2a, C_D = 1.4 -
    cos 2a (planted: a shared Dickinson constant changed with the polynomials refit to it)."""
    from warpfly.coefficients import get_coefficients
    from warpfly.kernels.aero import coefficients
    from warpfly.kernels.types import LiftDrag
    from warpfly.sim.model import pack_lift_drag

    @wp.kernel
    def k(s: wp.array(dtype=float), ld: LiftDrag, out: wp.array(dtype=wp.vec2)):
        i = wp.tid()
        a, b = coefficients(s[i], ld)
        out[i] = wp.vec2(a, b)

    a = np.arange(2.5, 90.0, 5.0)
    m = get_coefficients(model)
    out = wp.zeros(len(a), dtype=wp.vec2, device=device)
    wp.launch(k, len(a), inputs=[wp.array(np.sin(np.radians(a)).astype(np.float32), dtype=float, device=device),
                                 pack_lift_drag(m, device), out], device=device)
    got = out.numpy()
    r = np.radians
    if model == "dickinson1999":
        cl, cd = 0.225 + 1.58 * np.sin(r(2.13 * a - 7.20)), 1.92 - 1.55 * np.cos(r(2.04 * a - 9.82))
    else:
        cl, cd = 1.2 * np.sin(r(2 * a)), 1.4 - np.cos(r(2 * a))
    np.testing.assert_allclose(got[:, 0], cl, atol=2e-5)
    np.testing.assert_allclose(got[:, 1], cd, atol=2e-5)


# ---------------------------------------------------------------------- the course's retries
def test_retries_count_the_approaches_that_missed():
    """A butterfly that comes near its point, leaves without reaching it, comes back and reaches it: one retry;
    one that reaches it at once: none (test_fig15 only asserted retries >= 0); once the course is done (every point
    passed: the target stays on the last one), circling that last point is no retry."""
    from warpfly.experiments import retries

    def fake(x, idx):  # a CourseRun's fields retries() reads; cp_passed counts the points reached, as the kernel's
        x, idx = np.asarray(x, float), np.asarray(idx)
        return SimpleNamespace(x=x[:, None], y=np.zeros((len(x), 1)), z=np.zeros((len(x), 1)), cp_index=idx[:, None],
                               cp_passed=idx[:, None].copy())

    points = np.array([[100.0, 0.0, 0.0, 1.0], [200.0, 0.0, 0.0, 1.0]])
    x = np.concatenate([np.linspace(0, 95, 20), np.linspace(95, 20, 10), np.linspace(20, 100, 10), [150, 199]])
    idx = np.concatenate([np.zeros(39, int), [1, 1, 1]])
    assert retries(fake(x, idx), 0, points) == 1
    assert retries(fake(np.linspace(0, 100, 30), np.r_[np.zeros(29, int), 1]), 0, points) == 0
    # both points reached at once, then the butterfly flies away from the last one and back, twice: no retry
    x = np.concatenate([np.linspace(0, 200, 40)] + [np.linspace(200, 100, 10), np.linspace(100, 200, 10)] * 2)
    idx = np.r_[np.zeros(20, int), np.ones(19, int), np.full(len(x) - 39, 2)]  # cp_index past the end: done
    assert retries(fake(x, idx), 0, points) == 0


def test_a_flower_beside_an_obstacle_is_reachable():
    """A flower whose head is closer to a boulder than the obstacle margin: butterflies land on it (the soak
    found Monshiro going 600 s without a visit: each approach was steered away from the boulder, timed out, and
    the same flower was chosen again)."""
    scene = GARDEN.replace(
        'explicit = [ { kind = "sunflower", position_cm = [0.0, 0.0], height_cm = 40.0, capacity = 2 },\n'
        '             { kind = "daisy", position_cm = [60.0, 0.0], height_cm = 30.0, capacity = 1 } ]',
        'explicit = [ { kind = "daisy", position_cm = [43.0, 0.0], height_cm = 30.0, capacity = 1 } ]').replace(
        "mix = { ageha = 4, monshiro = 4 }", "mix = { monshiro = 3 }") + (
        "obstacles = [ { shape = 'sphere', center_cm = [0.0, 0.0, 0.0], radius_cm = 40.0 } ]\n")
    world = World(parse_scene(scene, "boulder.toml"))
    head = world.behaviour.flowers.head.numpy()[0]
    assert np.linalg.norm(head) - 40.0 < world.loaded.scene.behaviour.obstacle_margin_cm  # the case
    for _ in range(20 * 30):
        world.step_frame()
    assert world.behaviour.snapshot()["feeds"].sum() >= 2
