"""The paper's behaviour control (section 4.1): each mode's rule on constructed states, sharp turns, glide
hysteresis, dive, and no wing-angle jumps on mode changes."""

import math

import numpy as np
import pytest
import warp as wp

from warpfly.kernels.control import altitude_mode, mode_command
from warpfly.kernels.types import SpeciesParams
from warpfly.kernels.types import Mode
from warpfly.species import PRESETS
from warpfly.sim import pack_species
from warpfly.swarm import Swarm


@wp.kernel
def _command(sp: wp.array(dtype=SpeciesParams), psi: wp.array(dtype=float), speed: wp.array(dtype=float),
             prev: wp.array(dtype=int), mode_out: wp.array(dtype=int), cmd: wp.array2d(dtype=float)):
    i = wp.tid()
    m = altitude_mode(sp[0], psi[i], speed[i], prev[i])
    up, down, freq, offset, hold, hold_angle = mode_command(sp[0], m, psi[i])
    mode_out[i] = m
    cmd[i, 0] = up
    cmd[i, 1] = down
    cmd[i, 2] = freq
    cmd[i, 3] = offset
    cmd[i, 4] = float(hold)
    cmd[i, 5] = hold_angle


def command(name, psi_deg, speed=0.0, prev=Mode.CRUISE, device="cpu"):
    """(mode, up [deg], down [deg], freq [Hz], offset [deg], hold, hold angle [deg]) for target elevations."""
    psi = np.atleast_1d(np.asarray(psi_deg, dtype=np.float32))
    n = psi.size
    sp = wp.array([pack_species(PRESETS[name])], dtype=SpeciesParams, device=device)
    mode = wp.zeros(n, dtype=int, device=device)
    cmd = wp.zeros((n, 6), dtype=float, device=device)
    wp.launch(_command, n, inputs=[sp, wp.array(np.radians(psi), dtype=float, device=device),
                                   wp.array(np.full(n, speed, np.float32), dtype=float, device=device),
                                   wp.array(np.full(n, int(prev), np.int32), dtype=int, device=device), mode, cmd],
              device=device)
    c = cmd.numpy()
    return mode.numpy(), np.degrees(c[:, 0]), np.degrees(c[:, 1]), c[:, 2], np.degrees(c[:, 3]), c[:, 4], np.degrees(c[:, 5])


@pytest.mark.parametrize("name", list(PRESETS))
def test_climb_cruise_descend_rules(device, name):
    """Straight above: climb at maximum amplitude and frequency, offset k psi_up (13). At the middle of the
    cruise band: the midpoint amplitude and frequency (10)(11), offset k psi_v (12). Below psi_down (above
    psi_drop): descend at minimum amplitude and frequency, offset k psi_down (14)."""
    s = PRESETS[name]
    mid = s.psi_down_deg + 0.5 * (s.psi_up_deg - s.psi_down_deg)
    low = s.psi_down_deg - 0.5 * (s.psi_down_deg - (s.psi_drop_deg if s.psi_drop_deg is not None else -90.0))
    mode, up, down, freq, offset, hold, _ = command(name, [90.0, mid, low], device=device)
    assert list(mode) == [Mode.CLIMB, Mode.CRUISE, Mode.DESCEND]
    np.testing.assert_allclose([up[0], down[0], freq[0], offset[0]],
                               [s.flap_max_up_deg, s.flap_max_down_deg, s.freq_max_hz, s.k_offset * s.psi_up_deg], atol=1e-4)
    np.testing.assert_allclose([up[1], down[1], freq[1], offset[1]],
                               [(s.flap_max_up_deg + s.flap_min_up_deg) / 2, (s.flap_max_down_deg + s.flap_min_down_deg) / 2,
                                (s.freq_max_hz + s.freq_min_hz) / 2, s.k_offset * mid], atol=1e-4)
    np.testing.assert_allclose([up[2], down[2], freq[2], offset[2]],
                               [s.flap_min_up_deg, s.flap_min_down_deg, s.freq_min_hz, s.k_offset * s.psi_down_deg], atol=1e-4)
    assert not hold.any()


def test_dive_only_for_species_with_psi_drop(device):
    """Monshiro dives below psi_drop (wings held at up_max); Ageha, with no psi_drop, only descends."""
    mode, _, _, _, offset, hold, angle = command("monshiro", [-70.0], device=device)
    assert mode[0] == Mode.DIVE and hold[0] == 1 and angle[0] == pytest.approx(90.0)
    assert offset[0] == pytest.approx(0.5 * -25.0)  # as in descend (14)
    mode, *_ = command("ageha", [-89.0], device=device)
    assert mode[0] == Mode.DESCEND


def test_glide_hysteresis(device):
    """Ruri-tateha in cruise glides above the upper target speed (350 cm/s), keeps gliding down to the lower
    one (200 cm/s), and flaps again below it or when the mode becomes descend."""
    psi = 20.0  # cruise band 0..45
    assert command("ruri_tateha", psi, speed=360.0, prev=Mode.CRUISE, device=device)[0][0] == Mode.GLIDE
    assert command("ruri_tateha", psi, speed=300.0, prev=Mode.CRUISE, device=device)[0][0] == Mode.CRUISE
    assert command("ruri_tateha", psi, speed=300.0, prev=Mode.GLIDE, device=device)[0][0] == Mode.GLIDE
    assert command("ruri_tateha", psi, speed=190.0, prev=Mode.GLIDE, device=device)[0][0] == Mode.CRUISE
    assert command("ruri_tateha", -10.0, speed=300.0, prev=Mode.GLIDE, device=device)[0][0] == Mode.DESCEND
    m, up, down, freq, offset, hold, angle = command("ruri_tateha", psi, speed=360.0, device=device)
    assert hold[0] == 1 and angle[0] == 0.0  # wings fixed horizontal
    assert command("ageha", 0.0, speed=900.0, device=device)[0][0] == Mode.CRUISE  # not a glider


def fly_to(name, target, *, vel=(0.0, 0.0, 0.0), phase=0.0, yaw=0.0, device="cpu"):
    return Swarm([PRESETS[name]], [0], [[0.0, 0.0, 100.0]], vel=[vel], yaw_deg=yaw, phase=phase,
                 control_points=[[list(target) + [1.0]]], device=device)


def test_dive_holds_the_wings_at_up_max(device):
    """A diving Monshiro raises its wings to up_max within one beat and holds them there (frequency 0)."""
    sw = fly_to("monshiro", (50.0, 0.0, -1000.0), device=device)  # far below: psi_v < psi_drop
    sw.advance(int(12000 / 15))  # one beat at the slowest frequency
    assert sw.state.mode.numpy()[0] == Mode.DIVE
    flaps = []
    for _ in range(20):
        sw.advance(10)
        flaps.append(sw.state.flap.numpy()[0])
    np.testing.assert_allclose(np.degrees(flaps), 90.0, atol=1e-4)
    assert sw.state.held.numpy()[0] == 1
    assert sw.state.vel.numpy()[0, 2] < -50  # it drops


def heading_error(sw, target):
    p = sw.state.pos.numpy()[0]
    yaw = sw.state.yaw.numpy()[0]
    want = math.atan2(target[1] - p[1], target[0] - p[0])
    return abs(math.degrees(math.remainder(want - yaw, 2 * math.pi)))


@pytest.mark.parametrize("name", ["ageha", "ichimonji_seseri"])
def test_sharp_turn_completes_within_one_downstroke(device, name):
    """A target 120 degrees off the heading (> phi_max): the butterfly faces it by the end of the next
    downstroke, far faster than its turning rate would allow."""
    s = PRESETS[name]
    target = (-100.0, 173.2, 100.0)  # 120 degrees to the left
    sw = fly_to(name, target, phase=0.999, device=device)
    sw.advance(2)  # crosses the top: a downstroke begins and the sharp turn is latched
    assert sw.state.sharp.numpy()[0] == 1
    f = sw.state.stroke_freq.numpy()[0]
    downstroke = s.shape.downstroke_fraction / f
    sw.advance(int(math.ceil(downstroke * 12000)) + 1)
    assert heading_error(sw, target) < 3.0
    assert 120.0 > s.turn_rate_deg_s * downstroke * 1.5  # the normal turning rate would need far longer


def test_turn_mode_turns_at_the_turning_rate(device):
    """Within phi_max the heading turns at the species' turning rate (Table 2, read as deg/s)."""
    s = PRESETS["ageha"]
    a = math.radians(25.0)  # < phi_max = 30
    sw = fly_to("ageha", (1000 * math.cos(a), 1000 * math.sin(a), 100.0), phase=0.5, device=device)
    sw.advance(600)  # 0.05 s
    assert sw.state.sharp.numpy()[0] == 0
    assert math.degrees(sw.state.yaw.numpy()[0]) == pytest.approx(s.turn_rate_deg_s * 0.05, rel=1e-3)


def test_mode_changes_never_make_a_wing_angle_jump(device):
    """Targets alternating far above and far below switch climb / descend / dive repeatedly; the flapping angle
    changes by at most its largest angular velocity times dt from one substep to the next."""
    sw = fly_to("monshiro", (100.0, 0.0, 10000.0), device=device)
    flaps, modes = [], []
    for k in range(3000):
        if k % 500 == 0:
            z = 10000.0 if (k // 500) % 2 == 0 else -10000.0
            sw.update_control_points([[100.0 + k, 0.0, z, 1.0]])
        sw.advance(1)
        flaps.append(sw.state.flap.numpy()[0])
        modes.append(sw.state.mode.numpy()[0])
    jumps = np.abs(np.diff(np.degrees(flaps)))
    s = PRESETS["monshiro"]
    amp = s.flap_max_up_deg - s.flap_max_down_deg
    d = min(s.shape.downstroke_fraction, 1 - s.shape.downstroke_fraction)
    bound = amp * 2.0 * s.freq_max_hz / d / 12000  # peak rate of the easing is at most 2x the mean rate
    assert jumps.max() <= bound
    assert {Mode.CLIMB, Mode.DIVE} <= set(modes)


def test_control_point_array_equals_the_list_form():
    """An (N, K, 4) array of control points sets the same CSR arrays as the per-butterfly list (the vectorised path
    large swarms take), and a bad radius is refused naming the butterfly."""
    from warpfly.errors import ConfigError

    rng = np.random.default_rng(2)
    pts = rng.uniform(-50, 50, (5, 3, 4))
    pts[..., 3] = rng.uniform(1, 5, (5, 3))
    a = Swarm([PRESETS["ageha"]], np.zeros(5, int), np.zeros((5, 3)), control_points=list(pts), loop=1)
    b = Swarm([PRESETS["ageha"]], np.zeros(5, int), np.zeros((5, 3)), control_points=pts, loop=1)
    for name in ("cp_points", "cp_start", "cp_count", "cp_loop"):
        np.testing.assert_array_equal(getattr(a.control, name).numpy(), getattr(b.control, name).numpy())
    pts[3, 1, 3] = -1.0
    with pytest.raises(ConfigError, match=r"control_points\[3\]"):
        b.set_control_points(pts)
