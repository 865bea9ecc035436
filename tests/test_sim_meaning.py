"""warpfly.sim's public pieces mean what their docstrings say (issue 28: mutants the flight tests let through)."""

import math

import numpy as np

from warpfly.sim import Model, initial_state
from warpfly.species import PRESETS
from warpfly.swarm import Swarm


def test_initial_state_defaults_are_at_rest_heading_x_at_the_top_of_the_stroke():
    """Left out: velocity 0, heading 0 (+x), phase 0; flapping from Table 2's maximum up-stroke angle (Ageha: 90
    deg, down to -75) at its maximum frequency (15 Hz)."""
    model = Model([PRESETS["ageha"]], [0, 0, 0], device="cpu")
    s = initial_state(model, [[0.0, 0.0, 100.0], [10.0, 0.0, 100.0], [0.0, 10.0, 50.0]])
    np.testing.assert_array_equal(s.vel.numpy(), 0.0)
    np.testing.assert_array_equal(s.yaw.numpy(), 0.0)
    np.testing.assert_array_equal(s.phase.numpy(), 0.0)
    np.testing.assert_allclose(s.stroke_from.numpy(), math.radians(90.0), rtol=1e-6)
    np.testing.assert_allclose(s.stroke_to.numpy(), math.radians(-75.0), rtol=1e-6)
    np.testing.assert_allclose(s.stroke_freq.numpy(), 15.0)
    np.testing.assert_allclose(s.pos.numpy()[2], [0.0, 10.0, 50.0])


def test_a_swarm_left_unturned_heads_along_x():
    """A Swarm made without yaw_deg faces +x, in its state and in its manual heading."""
    swarm = Swarm([PRESETS["monshiro"]], [0, 0], [[0.0, 0.0, 100.0], [5.0, 0.0, 100.0]])
    np.testing.assert_array_equal(swarm.state.yaw.numpy(), 0.0)
    np.testing.assert_array_equal(swarm.control.yaw.numpy(), 0.0)


def test_any_positive_control_point_radius_is_taken_by_both_forms():
    """Radius must be positive, nothing more: 0.5 cm and 1e-3 cm are taken by the list and the (N, K, 4) array
    form alike, 0 refused by both, naming the butterfly."""
    import pytest

    from warpfly.errors import ConfigError

    pts = np.zeros((2, 2, 4))
    pts[:, :, 0] = [[50.0, 100.0], [-50.0, -100.0]]
    pts[:, :, 3] = [[0.5, 1e-3], [0.5, 0.9]]
    for form in (pts, list(pts)):
        swarm = Swarm([PRESETS["ageha"]], [0, 0], np.zeros((2, 3)), control_points=form)
        np.testing.assert_allclose(swarm.control.cp_points.numpy()[:, 3], [0.5, 1e-3, 0.5, 0.9], rtol=1e-6)
    pts[1, 0, 3] = 0.0
    for form in (pts, list(pts)):
        with pytest.raises(ConfigError, match=r"control_points\[1\]: radius must be positive"):
            Swarm([PRESETS["ageha"]], [0, 0], np.zeros((2, 3)), control_points=form)


def test_manual_angles_are_taken_in_degrees_and_held_in_radians():
    """set_manual's *_deg inputs reach the kernels in radians (freq_hz as it is), each one on its own."""
    swarm = Swarm([PRESETS["ageha"]], [0, 0], np.zeros((2, 3)))
    swarm.set_manual(up_deg=[60.0, 45.0], down_deg=-30.0, freq_hz=12.0, offset_deg=10.0, yaw_deg=[90.0, -45.0],
                     hold_angle_deg=20.0)
    c = swarm.control
    for name, want in (("up", [60.0, 45.0]), ("down", [-30.0, -30.0]), ("offset", [10.0, 10.0]),
                       ("yaw", [90.0, -45.0]), ("hold_angle", [20.0, 20.0])):
        np.testing.assert_allclose(getattr(c, name).numpy(), np.radians(want), rtol=1e-6, err_msg=name)
    np.testing.assert_allclose(c.freq.numpy(), 12.0)


def test_dynamic_pitch_constants_by_hand_with_no_unit_values():
    """The packed pitch constants for a shape whose numbers are not 1 (where r^2 = r^3 and 2 pi f = omega would
    hide a wrong power or factor): omega_n^2, 2 zeta omega_n and 1 / (m r^2), by hand."""
    from warpfly.sim.model import pack_species
    from warpfly.species import with_shape

    sp = with_shape(PRESETS["ageha"], pitch_model="dynamic", pitch_frequency_hz=12.0, pitch_damping=0.7,
                    pitch_arm_cm=0.4, pitch_gyration_cm=0.6)
    p = pack_species(sp)
    w = 2 * math.pi * 12.0
    assert p.pitch_dynamic == 1
    assert abs(p.pitch_stiffness / (w * w) - 1) < 1e-6
    assert abs(p.pitch_damping_rate / (2 * 0.7 * w) - 1) < 1e-6
    assert abs(p.pitch_inv_inertia * 0.319 * 0.36 - 1) < 1e-6
    assert abs(p.pitch_arm - 0.4) < 1e-7


def test_a_new_swarm_is_at_time_zero_at_its_start_and_counts_time_in_substeps():
    """Made, a swarm has taken no step (its angle outputs are filled without moving it); 1200 substeps are 0.1 s
    (dt = 1/12000 s)."""
    pos = [[0.0, 0.0, 100.0], [5.0, 0.0, 100.0]]
    swarm = Swarm([PRESETS["ageha"]], [0, 0], pos, vel=[[100.0, 0.0, 0.0]] * 2)
    assert swarm.steps == 0 and swarm.time == 0.0
    np.testing.assert_array_equal(swarm.state.pos.numpy(), np.float32(pos))
    np.testing.assert_array_equal(swarm.state.phase.numpy(), 0.0)
    swarm.advance(1200)
    assert swarm.steps == 1200 and abs(swarm.time - 0.1) < 1e-12
