"""The fused flight kernel against the float64 reference, and the physics checks of section 3."""

import math

import numpy as np
import pytest
import warp as wp

from warpfly import reference as ref
from warpfly.coefficients import get_coefficients
from warpfly.kernels.aero import wing_force
from warpfly.kernels.types import LiftDrag, Mode
from warpfly.sim.model import pack_lift_drag
from warpfly.species import PRESETS, with_shape
from warpfly.swarm import DT, Swarm

SPECIES = list(PRESETS.values())
DYNAMIC_PITCH = {"pitch_model": "dynamic", "pitch_frequency_hz": 15.0, "pitch_damping": 1.0, "pitch_arm_cm": 0.3,
                 "pitch_gyration_cm": 1.0}


def random_manual_case(species, n, seed):
    """Random valid states and manual inputs for n butterflies of one species."""
    rng = np.random.default_rng(seed)
    sp = species
    pos = rng.uniform(-100, 100, (n, 3))
    vel = rng.uniform(-150, 150, (n, 3))
    yaw = rng.uniform(-180, 180, n)
    phase = rng.uniform(0, 1, n)
    up = rng.uniform(sp.flap_min_up_deg, sp.flap_max_up_deg, n)
    down = rng.uniform(sp.flap_max_down_deg, sp.flap_min_down_deg, n)
    freq = rng.uniform(sp.freq_min_hz, sp.freq_max_hz, n)
    offset = rng.uniform(-20, 20, n)
    return pos, vel, yaw, phase, up, down, freq, offset


@pytest.mark.parametrize("fast_math", [False, True], ids=["exact", "fast_math"])
@pytest.mark.parametrize("name", list(PRESETS))
def test_kernel_matches_float64_reference(device, name, fast_math):
    """1200 fused substeps (0.1 s, more than one beat) from random valid states agree with the float64 reference.

    Tolerance: explicit Euler adds a small increment to v and p every substep, and float32 rounds each sum by
    up to half an ulp, i.e. 2^-24 |v| relative; over n substeps these roundings add up to at most
    n * 2^-24 * max|v| (and likewise for p). We allow twice that bound (for the rounding of the forces
    themselves): 0.03 cm/s for |v| ~ 200 cm/s over 1200 steps. A modelling difference (a wrong sign, angle or
    equation) shows up as a difference of order the flapping force, ~100 cm/s per beat: far above it.
    """
    from warpfly.tune import SHAPE_RANGES, random_shapes

    base = PRESETS[name]
    n = 64
    variants = [base] + [with_shape(base, **sh) for sh in random_shapes(3, seed=11, ranges=SHAPE_RANGES)]
    variants += [with_shape(v, **DYNAMIC_PITCH) for v in variants[:2]]
    pos, vel, yaw, phase, up, down, freq, offset = random_manual_case(base, n, seed=7)
    swarm = Swarm(variants, np.arange(n) % len(variants), pos, vel=vel, yaw_deg=yaw, phase=phase, device=device,
                  fast_math=fast_math)
    swarm.set_manual(up_deg=up, down_deg=down, freq_hz=freq, offset_deg=offset, yaw_deg=yaw)
    P, st, ctl = ref.from_swarm(swarm)
    steps = 1200
    for _ in range(6):
        swarm.advance(steps // 6)
    out = ref.run(P, st, ctl, n=steps)
    s = swarm.state
    # fast math: transcendentals good to ~2^-21 relative (CUDA's __sinf etc. over our angle ranges) instead of
    # 2^-24: allow 8x the float32 bound
    eps = 2.0**-24 * (8 if fast_math else 1)
    tol_v = 2 * steps * eps * np.abs(out.vel).max()
    tol_p = 2 * steps * eps * (np.abs(out.pos).max() + np.abs(out.vel).max() * steps * DT)
    np.testing.assert_allclose(s.vel.numpy(), out.vel, atol=tol_v, rtol=0)
    np.testing.assert_allclose(s.pos.numpy(), out.pos, atol=tol_p, rtol=0)
    np.testing.assert_allclose(s.phase.numpy(), out.phase, atol=2 * steps * eps)  # phase < 1: same bound
    # the dynamic pitch, a state like v; its rate changes by ~1/50 of itself per substep (the drive is stiff),
    # far faster than v, and each change brings its rounding: allow 4x the bound of v
    dyn = P.pitch_dynamic
    tol_q = 4 * steps * eps * np.abs(out.pitch_rate).max()
    np.testing.assert_allclose(s.pitch_rate.numpy()[dyn], out.pitch_rate[dyn], atol=tol_q, rtol=0)
    np.testing.assert_allclose(s.pitch.numpy()[dyn], out.pitch[dyn], atol=2 * steps * eps + tol_q * steps * DT, rtol=0)
    # a prescribed pitch is a function of the phase and the offset: within their rounding (planted: the reference
    # reporting it at the substep's start phase, as it did, is off by up to ~5e-3 rad)
    np.testing.assert_allclose(s.pitch.numpy()[~dyn], out.pitch[~dyn], atol=8 * steps * eps, rtol=0)
    # the run really flapped and pitched: velocity and pitch rate changed by far more than the tolerance
    assert np.abs(out.vel - vel).max() > 10.0
    assert dyn.sum() >= n // 4 and np.abs(out.pitch_rate[dyn]).max() > 1.0


def test_free_fall_with_wings_held_is_exact_euler(device):
    """With zero aerodynamic coefficients and wings held, the kernel is exactly explicit Euler (8)(9) in gravity."""
    zero = {"alpha_deg": [0, 90], "cl": [0, 0], "cd": [0, 0]}
    n = 4
    swarm = Swarm(SPECIES, np.arange(n), np.zeros((n, 3)), coefficients=zero, device=device, fast_math=False)
    swarm.set_manual(hold=1, hold_angle_deg=0.0)
    steps = 1200
    swarm.advance(steps)
    # Euler (8)(9) in exact arithmetic: v_k = -g k dt, z_k = z0 - g dt^2 k (k - 1) / 2 (p uses v(t), not v(t+dt))
    g = 980.0
    vz = swarm.state.vel.numpy()[:, 2]
    z = swarm.state.pos.numpy()[:, 2]
    # ... and the same recursion in float32 as the kernel does it: equal to rounding (a few ulps)
    v32, z32 = np.float32(0.0), np.float32(0.0)
    for sp in SPECIES[:1]:
        dv = np.float32(-sp.mass_g * g) * (np.float32(DT) / np.float32(sp.mass_g))
        for _ in range(steps):
            z32 = z32 + v32 * np.float32(DT)
            v32 = v32 + dv
    np.testing.assert_allclose(vz, v32, rtol=1e-6)
    np.testing.assert_allclose(z, z32, rtol=1e-6)
    eps = 2.0**-24
    np.testing.assert_allclose(vz, -g * steps * DT, atol=steps * eps * 98.0)
    z_exact = -g * DT**2 * steps * (steps - 1) / 2
    tol_z = steps * eps * 5.0  # |z| <= 4.9 cm
    np.testing.assert_allclose(z, z_exact, atol=tol_z)
    # it is (9) with v(t): semi-implicit Euler (p from v(t+dt)) would put z lower by g dt^2 k, 8.2e-3 cm
    z_semi_implicit = -g * DT**2 * steps * (steps + 1) / 2
    assert np.all(np.abs(z - z_semi_implicit) > 10 * tol_z)


def test_fast_math_wings_in_still_air_feel_no_force(device):
    """At rest at the top of the stroke (flapping velocity 0) a butterfly meets no airflow, |v_r| = 0: the fast-math
    kernel's wing gains, which take no branch there (kernels/aero.py), give no force, not 0 * inf: one substep is
    free fall. Planted: the gains without the floor under |v_r|^2: NaN, fails."""
    n = 4
    swarm = Swarm(SPECIES, np.arange(n), np.zeros((n, 3)), phase=0.0, device=device, fast_math=True)
    swarm.advance(1)
    np.testing.assert_allclose(swarm.state.vel.numpy(), np.tile([0.0, 0.0, -980.0 * DT], (n, 1)), rtol=1e-6, atol=0)


@wp.kernel
def _force(vb: wp.array(dtype=wp.vec3), vw: wp.array(dtype=wp.vec3), nrm: wp.array(dtype=wp.vec3),
           area: float, ld: LiftDrag, out: wp.array(dtype=wp.vec3)):
    i = wp.tid()
    out[i] = wing_force(vb[i], vw[i], nrm[i], area, ld)


def eval_force(vb, vw, nrm, device, area=10.0):
    m = get_coefficients()
    arr = lambda x: wp.array(np.asarray(x, np.float32), dtype=wp.vec3, device=device)  # noqa: E731
    out = wp.zeros(len(vb), dtype=wp.vec3, device=device)
    wp.launch(_force, len(vb), inputs=[arr(vb), arr(vw), arr(nrm), area, pack_lift_drag(m, device), out], device=device)
    return out.numpy()


def test_reversing_flapping_velocity_reverses_its_force(device):
    """In still air (v = 0), F(-v_w) = -F(v_w): lift (C_l odd) and drag (along v_r) both flip."""
    rng = np.random.default_rng(1)
    vw = rng.normal(0, 200, (32, 3))
    nrm = rng.normal(0, 1, (32, 3))
    nrm /= np.linalg.norm(nrm, axis=1, keepdims=True)
    f1 = eval_force(np.zeros((32, 3)), vw, nrm, device)
    f2 = eval_force(np.zeros((32, 3)), -vw, nrm, device)
    np.testing.assert_allclose(f1, -f2, atol=1e-3 * np.abs(f1).max())
    assert np.abs(f1).max() > 1.0


def test_lift_and_drag_directions_and_units(device):
    """Air from below a horizontal wing at 100 cm/s: drag along the flow, magnitude 1/2 rho v^2 S C_d [dyn]."""
    f = eval_force([[0, 0, -100.0]], [[0, 0, 0]], [[0, 0, 1.0]], device, area=10.0)[0]
    cd90 = get_coefficients()(90.0)[1]
    assert f[0] == pytest.approx(0, abs=1e-4) and f[1] == pytest.approx(0, abs=1e-4)
    assert f[2] == pytest.approx(0.5 * 1.2e-3 * 100.0**2 * 10.0 * cd90, rel=1e-5)  # 207.7 dyn upwards
    # flow along a wing pitched up by 20 deg: positive angle of attack gives lift upwards, drag backwards
    a = math.radians(20)
    f = eval_force([[100.0, 0, 0]], [[0, 0, 0]], [[-math.sin(a), 0, math.cos(a)]], device)[0]
    assert f[2] > 0 and f[0] < 0


def test_symmetric_wings_feel_no_sideways_force(device):
    """Flying straight along the heading, the left and right forces cancel sideways: no drift off course."""
    n = 8
    yaw = np.linspace(-170, 170, n)
    swarm = Swarm(SPECIES, np.arange(n) % 4, np.zeros((n, 3)), yaw_deg=yaw, phase=np.linspace(0, 0.9, n), device=device)
    for _ in range(10):
        swarm.advance(120)
    v = swarm.state.vel.numpy()
    heading = np.column_stack([np.cos(np.radians(yaw)), np.sin(np.radians(yaw))])
    sideways = v[:, 0] * -heading[:, 1] + v[:, 1] * heading[:, 0]
    assert np.abs(sideways).max() < 1e-2 * np.abs(v).max()
    assert np.abs(v).max() > 50


def test_mixed_swarm_of_1000_flies_one_second_without_nan(device):
    """1000 butterflies of all four species advance 1 simulated second (12000 substeps) without NaN."""
    n = 1000
    rng = np.random.default_rng(3)
    swarm = Swarm(SPECIES, rng.integers(0, 4, n), rng.uniform(-500, 500, (n, 3)),
                  yaw_deg=rng.uniform(-180, 180, n), phase=rng.uniform(0, 1, n), device=device)
    for _ in range(10):
        swarm.advance(1200)
    assert swarm.steps == 12000 and swarm.time == 1.0
    assert np.all(np.isfinite(swarm.state.pos.numpy()))
    assert np.all((swarm.state.phase.numpy() >= 0) & (swarm.state.phase.numpy() < 1))
    assert np.all(swarm.state.mode.numpy() == int(Mode.MANUAL))


def test_phase_stays_wrapped_and_time_is_integer_steps(device):
    """Over many beats the phase stays in [0, 1) and time comes from an integer step count."""
    swarm = Swarm(SPECIES[:1], [0], [[0, 0, 0]], device=device)
    swarm.set_manual(freq_hz=15.0)
    swarm.advance(12000 * 3)
    assert 0 <= swarm.state.phase.numpy()[0] < 1
    assert swarm.steps == 36000 and swarm.time == 3.0


def test_same_seed_same_trajectory_on_cpu():
    """Determinism: the same setup gives bit-identical trajectories on the CPU."""
    def run():
        rng = np.random.default_rng(5)
        n = 16
        sw = Swarm(SPECIES, rng.integers(0, 4, n), rng.uniform(-50, 50, (n, 3)), yaw_deg=rng.uniform(-180, 180, n),
                   phase=rng.uniform(0, 1, n), device="cpu")
        sw.advance(2400)
        return sw.state.pos.numpy()

    np.testing.assert_array_equal(run(), run())


def test_blow_up_is_detected_and_reported(device):
    """A runaway speed stops the run with an error naming the species, instead of rendering garbage."""
    from warpfly.errors import SimulationError

    swarm = Swarm(SPECIES[:1], [0], [[0, 0, 0]], vel=[[6000.0, 0, 0]], device=device)
    with pytest.raises(SimulationError, match="blow-up.*Ageha"):
        swarm.advance(10)


def test_dynamic_pitch_with_a_stiff_drive_and_no_arm_follows_the_prescribed_curve(device):
    """With the wings' force point at the centre of mass (no moment) and a drive far faster than the beat, the
    dynamic pitch follows the prescribed curve (offset + pitching) to within a few degrees; a softer drive lags."""
    base = with_shape(PRESETS["ageha"], pitch_model="prescribed")
    stiff = with_shape(base, pitch_model="dynamic", pitch_frequency_hz=500.0, pitch_damping=1.0, pitch_arm_cm=0.0)
    soft = with_shape(stiff, pitch_frequency_hz=15.0)
    sw = Swarm([base, stiff, soft], [0, 1, 2], np.zeros((3, 3)), device=device)
    sw.advance(6000)  # the dynamic ones start level: let the start pass
    err_stiff, err_soft = [], []
    for _ in range(60):
        sw.advance(20)
        p = np.degrees(sw.state.pitch.numpy())
        err_stiff.append(abs(p[1] - p[0]))
        err_soft.append(abs(p[2] - p[0]))
    assert max(err_stiff) < 3.0
    assert max(err_soft) > 10.0


def test_an_upward_force_ahead_of_the_centre_of_mass_pitches_the_head_up(device):
    """Wings held level, the body sinking: the air from below pushes the wings up; with the wings' force point
    ahead of the centre of mass the head goes up, behind it down (the moment's sign), and the drive brings it back."""
    base = with_shape(PRESETS["ageha"], pitch_model="dynamic", pitch_frequency_hz=2.0, pitch_damping=1.0)
    ahead, behind = with_shape(base, pitch_arm_cm=0.5), with_shape(base, pitch_arm_cm=-0.5)
    sw = Swarm([ahead, behind], [0, 1], np.zeros((2, 3)), vel=[0.0, 0.0, -100.0], device=device)
    sw.set_manual(hold=1, hold_angle_deg=0.0, offset_deg=0.0)
    for a in (sw.state.stroke_from, sw.state.stroke_to):
        a.zero_()
    sw.state.held.fill_(1)
    sw.advance(120)
    pitch = np.degrees(sw.state.pitch.numpy())
    assert pitch[0] > 0.5 and pitch[1] < -0.5


SPECIALISED_CASES = {  # lift/drag preset, control, pitch of the swarm's species
    "dickinson-points-prescribed": ("dickinson1999", "points", False),
    "wang-manual-dynamic": ("wang2004", "manual", True),
    "table-mixed-both": ("flat_plate", "mixed", None),
}


@pytest.mark.parametrize("case", list(SPECIALISED_CASES))
def test_specialised_kernels_compute_what_the_generic_kernel_computes(device, case):
    """The flight kernel compiled for one lift/drag model, control kind and pitch model (what CUDA launches) gives
    the generic kernel's trajectory to float32 rounding: each compilation fuses multiply-adds its own way (on the
    CPU too: kernels.types.MODULE_OPTIONS)."""
    from warpfly.kernels.types import ControlKind

    coeff, control, dynamic = SPECIALISED_CASES[case]
    n = 48
    rng = np.random.default_rng(2)
    species = [with_shape(s, **DYNAMIC_PITCH) if dynamic or (dynamic is None and k % 2) else s
               for k, s in enumerate(SPECIES)]
    pos = rng.uniform(-200, 200, (n, 3))
    pts = rng.uniform(-400, 400, (n, 3, 4))
    pts[..., 3] = 40.0
    if control == "manual":
        pts = None
    elif control == "mixed":
        pts = [list(p) if k % 3 else None for k, p in enumerate(pts)]
    runs = {}
    for specialise in (False, True):
        sw = Swarm(species, np.arange(n) % 4, pos, yaw_deg=30.0, control_points=pts,
                   loop=True, coefficients=coeff, device=device, fast_math=False)
        sw.stepper.specialise = specialise
        sw.set_manual(freq_hz=9.0, offset_deg=5.0)
        sw.advance(2400)  # 0.2 s: several beats and control decisions
        runs[specialise] = (sw.state.pos.numpy(), sw.state.vel.numpy(), sw.state.pitch.numpy(), sw.state.mode.numpy())
        kernel = sw.kernel
    assert kernel.key.startswith("advance_precise_")  # the specialised one ran
    assert sw.controls.kind == {"points": ControlKind.POINTS, "manual": ControlKind.MANUAL,
                                "mixed": ControlKind.MIXED}[control]
    for generic, special in zip(runs[False], runs[True]):
        np.testing.assert_allclose(special, generic, rtol=1e-4, atol=1e-2)
    assert np.abs(runs[True][1]).max() > 10.0  # they flew




def test_specialised_kernels_carry_the_pitch_rate_across_launches(device):
    """A dynamic pitch's rate is a state carried from launch to launch (a prescribed pitch's kernel has none): the
    kernel compiled for the dynamic pitch gives the generic kernel's pitch over many short launches. Planted: the
    rate zeroed at each launch in every kernel compiled for one pitch model, not only the prescribed one's: fails."""
    n = 8
    species = [with_shape(s, **DYNAMIC_PITCH) for s in SPECIES]
    pos = np.random.default_rng(3).uniform(-100, 100, (n, 3))
    runs = []
    for specialise in (False, True):
        sw = Swarm(species, np.arange(n) % 4, pos, yaw_deg=30.0, device=device, fast_math=False)
        sw.stepper.specialise = specialise
        sw.set_manual(freq_hz=9.0, offset_deg=5.0)
        for _ in range(12):
            sw.advance(100)
        runs.append((sw.state.pitch_rate.numpy(), sw.state.pitch.numpy()))
    assert sw.kernel.key.startswith("advance_precise_") and sw.kernel.key.split("_")[2].endswith("1")  # dynamic
    for generic, special in zip(*runs):
        np.testing.assert_allclose(special, generic, rtol=1e-4, atol=1e-3)
    assert np.abs(runs[0][0]).max() > 1.0  # it pitched

@pytest.mark.parametrize("specialise", [False, True], ids=["generic", "points"])
def test_fast_math_controller_matches_the_oracle_step_by_step(device, specialise):
    """The fast-math kernel's controller (its own code shape: the next control point found inside the decision's
    branch, the species read at each decision) against the oracle, substep by substep, as the precise kernel is in
    tests/test_oracle.py: every mode, points reached, sharp turns. ``points``: the variant a CUDA run of control
    points launches (flight.specialised). Planted: the fast path's next point not loaded (the reached point kept
    as the target): fails."""
    from test_oracle import controlled_swarm, step_by_step

    sw = controlled_swarm(device)
    sw.stepper.fast_math = True
    sw.stepper.specialise = specialise
    seen = step_by_step(sw, 400)
    assert sw.kernel.key.startswith("advance_fast_math")
    assert {int(m) for s in seen for m in s.mode} >= {Mode.CLIMB, Mode.CRUISE, Mode.DESCEND, Mode.DIVE, Mode.GLIDE}
    assert seen[-1].cp_passed.sum() >= 3 and max(s.sharp.sum() for s in seen) >= 2
