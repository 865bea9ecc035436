"""warpfly/course.py's measures of a flight, on signals made by hand (the experiments' and the tuner's numbers
come from these; issue 28: mutants the tuner's tests let through)."""

import math

import numpy as np
import pytest

from warpfly.course import SAMPLE_HZ, CourseRun, level_command
from warpfly.species import PRESETS


def run_of(t, x, z, flap):
    n = x.shape[1]
    zeros = np.zeros_like(x)
    return CourseRun(t=t, x=x, z=z, u=zeros, speed=zeros, flap=flap, mode=np.zeros(x.shape, int),
                     ok=np.ones(n, bool), y=zeros)


def test_level_command_is_eq_10_to_12_at_a_target_straight_ahead():
    """Ageha (Table 2): psi_v = 0 lies 80/140 of the way from psi_down = -80 to psi_up = 60 deg."""
    s = 80.0 / 140.0
    up, down, freq, offset = level_command(PRESETS["ageha"])
    assert up == pytest.approx(5 + (90 - 5) * s)
    assert down == pytest.approx(-5 + (-75 + 5) * s)
    assert freq == pytest.approx(7 + (15 - 7) * s)
    assert offset == 0.0


def test_speed_excursion_and_correlation_of_signals_made_by_hand():
    t = np.arange(0, 2.0, 1 / SAMPLE_HZ)
    beat = np.sin(2 * math.pi * 10 * t)
    x = np.stack([100.0 * t + 3.0, -50.0 * t], 1)  # 100 and -50 cm/s
    # the body opposite to the wings, on a steady climb 40 times the bob's size; a bump of 7 cm at t = 0.25 s
    z = np.stack([20.0 * t - 0.5 * beat, 7.0 * np.exp(-((t - 0.25) / 0.01) ** 2)], 1) + 100.0
    flap = np.stack([30.0 * beat, 30.0 * beat], 1)
    r = run_of(t, x, z, flap)
    np.testing.assert_allclose(r.mean_speed(0.5), [100.0, -50.0])
    np.testing.assert_allclose(r.height_excursion()[1], 7.0, rtol=1e-3)  # from the start: the bump is in
    assert r.height_excursion(0.5)[1] < 1e-6  # after it: gone


def test_a_body_opposite_its_wings_correlates_negatively_while_it_climbs():
    """The sign the experiments read (fig14's fluttering signature): the body bobbing opposite to the wings on a
    steady climb, with the wings' centre drifting too; without the detrending the two drifts read positive."""
    t = np.arange(0, 2.0, 1 / SAMPLE_HZ)
    beat = np.sin(2 * math.pi * 10 * t)
    x = np.zeros((t.size, 1))
    r = run_of(t, x, (100.0 + 20.0 * t - 0.5 * beat)[:, None], (30.0 * beat + 10.0 * t)[:, None])
    assert r.wing_body_correlation(0.0)[0] < 0.0


def test_a_body_exactly_opposite_its_wings_correlates_at_minus_one_while_it_climbs():
    """The drift is removed with the mean: a body exactly opposite its wings on a 40 cm climb reads -1 (the
    end-point detrend without re-centring read -0.018)."""
    t = np.arange(0, 2.0, 1 / SAMPLE_HZ)
    beat = np.sin(2 * math.pi * 10 * t)
    x = np.zeros((t.size, 1))
    r = run_of(t, x, (100.0 + 20.0 * t - 0.5 * beat)[:, None], (30.0 * beat)[:, None])
    assert r.wing_body_correlation(0.0)[0] < -0.99


def test_the_course_point_is_lead_ahead_on_the_course_line():
    """kernels/targets.py: each butterfly's one control point is ``lead`` cm ahead of it along +x, on the line
    y = y0, z = z0, with the course's radius (all four numbers distinct, so a swapped one shows)."""
    import warp as wp

    from warpfly.kernels.targets import lead_targets

    rng = np.random.default_rng(4)
    pos = rng.uniform(-300, 300, (6, 3)).astype(np.float32)
    course = np.column_stack([rng.uniform(50, 150, 6), rng.uniform(-40, 40, 6), rng.uniform(100, 300, 6),
                              rng.uniform(0.5, 3, 6)]).astype(np.float32)  # z0, y0, lead, radius
    start = np.arange(6, dtype=np.int32) * 2  # two slots each: only the first is the course's
    out = wp.zeros(12, dtype=wp.vec4, device="cpu")
    wp.launch(lead_targets, 6, inputs=[wp.array(pos, dtype=wp.vec3), wp.array(course, dtype=wp.vec4),
                                       wp.array(start, dtype=int), out], device="cpu")
    got = out.numpy()
    want = np.column_stack([pos[:, 0] + course[:, 2], course[:, 1], course[:, 0], course[:, 3]])
    np.testing.assert_allclose(got[0::2], want, rtol=1e-6)
    np.testing.assert_array_equal(got[1::2], 0.0)
