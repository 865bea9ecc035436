"""The flight kernel against the float64 oracle beyond manual flight with moving wings: the controller (control
points, decisions, turns and sharp turns, every altitude mode, the speed-limit brake), the ground and obstacle
contacts, held wings, and every lift/drag model (tests/oracle.py, warpfly.reference).

Step by step: the oracle starts from the kernel's state before every substep and the next state is compared
field by field (continuous fields to float32 rounding, discrete ones exactly), so a wrong branch shows at the
substep it is taken, however chaotic the flight that follows."""

import numpy as np
import pytest

import oracle
from warpfly import reference as ref
from warpfly.coefficients import get_coefficients
from warpfly.kernels.types import Mode
from warpfly.species import PRESETS
from warpfly.swarm import Swarm

SPECIES = [PRESETS[k] for k in ("ageha", "monshiro", "ruri_tateha", "ichimonji_seseri")]
TOL = {"pos": 2e-4, "vel": 2e-3, "phase": 2e-6, "a0": 2e-6, "a1": 2e-6, "freq": 1e-4, "offset": 2e-6, "cmd": 2e-4,
       "cmd_hold_angle": 1e-6, "bearing": 5e-5, "yaw": 2e-5, "pitch": 2e-6,
       "pitch_rate": 2e-3}
EXACT = ("held", "mode", "sharp", "cp_index", "cp_passed", "cmd_hold")


def wrapped(a):
    return np.angle(np.exp(1j * a))


def compare(kernel: oracle.State, expected: oracle.State, k: int):
    sure = ~expected.edge  # (a butterfly on an obstacle's surface to rounding: contact or not is the rounding's call)
    for name, tol in TOL.items():
        a, b = getattr(kernel, name), getattr(expected, name)
        d = np.abs(wrapped(a - b) if name in ("yaw", "bearing") else a - b)
        if name in ("pos", "vel"):
            d = d[sure]
        assert d.max() <= tol, f"substep {k}: {name} differs by {d.max():.3g} (butterfly {np.unravel_index(d.argmax(), d.shape)[0]})"
    for name in EXACT:
        a, b = getattr(kernel, name), getattr(expected, name)
        assert np.array_equal(a, b), f"substep {k}: {name} differs for butterflies {np.flatnonzero(a != b)}"


def step_by_step(swarm, steps, coeff=None):
    """Runs ``steps`` one-substep launches, each checked against the oracle from the kernel's previous state;
    returns the states seen (for what the run reached)."""
    coeff = get_coefficients(coeff)
    seen = []
    for k in range(steps):
        P, S, st, w = oracle.from_swarm(swarm)
        expected = oracle.step(P, S, st, w, swarm.steps, coeff)
        swarm.advance(1, check=False)
        got = oracle.from_swarm(swarm)[2]
        compare(got, expected, k)
        got.edge = expected.edge
        seen.append(got)
    edge = np.mean([s.edge.mean() for s in seen])
    assert edge < 0.25, f"{edge:.0%} of the butterfly-substeps were not checked (on a surface to rounding)"
    return seen


def controlled_swarm(device):
    """Butterflies of every species with control points placed to reach every mode: level ahead (cruise; the
    glider fast enough to glide), far above (climb), below (descend; Monshiro far below: dive), behind (a sharp
    turn), small loops of points they reach, and speed limits for some."""
    rng = np.random.default_rng(4)
    rows, sid, pos, vel, yaw = [], [], [], [], []
    for k in range(4):
        for case in ("ahead", "above", "below", "deep", "behind", "loop"):
            sid.append(k)
            p = np.array([0.0, 0.0, 100.0]) + rng.uniform(-20, 20, 3)
            y = rng.uniform(-np.pi, np.pi)
            fwd = np.array([np.cos(y), np.sin(y), 0.0])
            speed = 420.0 if (k == 2 and case == "ahead") else rng.uniform(50, 250)
            target = {"ahead": p + 400 * fwd, "above": p + [0, 0, 800], "below": p + 300 * fwd - [0, 0, 150],
                      "deep": p + 50 * fwd - [0, 0, 2000], "behind": p - 300 * fwd + [0, 50, 0],
                      "loop": p + 8 * fwd}[case]
            pts = [[*target, 5.0]] + ([[*(p + 8 * fwd + [0, 8, 0]), 5.0], [*(p + 16 * fwd), 5.0]] if case == "loop" else [])
            rows.append(pts)
            pos.append(p)
            vel.append(speed * fwd)
            yaw.append(np.degrees(y))
    n = len(sid)
    sw = Swarm(SPECIES, sid, pos, vel=vel, yaw_deg=yaw, phase=rng.uniform(0, 1, n), control_points=rows,
               loop=[int(len(r) > 1) for r in rows], device=device, fast_math=False)
    limits = np.where(np.arange(n) % 3 == 0, 120.0, 0.0).astype(np.float32)
    sw.control.speed_limit.assign(limits)
    return sw


def test_controller_matches_the_oracle_step_by_step(device):
    """400 substeps of controlled flight, each against the oracle; the run reaches every mode, points, sharp
    turns and the brake (so a wrong threshold, a wrong command or a wrong turn is caught where it acts)."""
    sw = controlled_swarm(device)
    seen = step_by_step(sw, 400)
    modes = {int(m) for s in seen for m in s.mode}
    assert {Mode.CLIMB, Mode.CRUISE, Mode.DESCEND, Mode.DIVE, Mode.GLIDE} <= modes, modes
    assert seen[-1].cp_passed.sum() >= 3 and max(s.sharp.sum() for s in seen) >= 2
    braking = np.flatnonzero(sw.control.speed_limit.numpy() > 0)
    assert any((np.linalg.norm(s.vel[braking], axis=1) > 120.0).any() for s in seen)  # the brake acted


def contact_swarm(device, hold):
    """Manual butterflies dropped onto the ground, into a sphere and into a cylinder, wings held or moving. Those
    dropped onto the ground hold their wings raised (30-60 deg, as a butterfly at rest does): the half-stroke that
    takes the wings to a low hold angle is a full downstroke, and with issue 14's defaults (retuned shapes, the
    wang2004_re1000 lift/drag) it throws most of them, sliding on the ground, back into the air (3 of 24 rested)."""
    rng = np.random.default_rng(8)
    n = 24
    starts = np.array([[0.0, 0.0, 0.5], [40.0, 0.0, 12.0], [-40.0, 0.0, 20.0]])
    pos = starts[np.arange(n) % 3] + rng.uniform(-3, 3, (n, 3)) * [1, 1, 0]
    vel = rng.uniform(-80, 80, (n, 3)) - [0, 0, 60]
    sw = Swarm(SPECIES, np.arange(n) % 4, pos, vel=vel, yaw_deg=rng.uniform(-180, 180, n), phase=rng.uniform(0, 1, n),
               device=device, fast_math=False)
    sw.set_bounds(0.0, spheres=[(40.0, 0.0, 10.0, 6.0)], cylinders=[(-40.0, 0.0, 0.0, 5.0, 50.0)])
    angle = rng.uniform(-30, 60, n)
    angle[::3] = 30.0 + (angle[::3] + 30.0) / 3.0  # the ground group: -30..60 -> 30..60 deg
    sw.set_manual(hold=hold, hold_angle_deg=angle)
    return sw


@pytest.mark.parametrize("hold", [1, 0], ids=["held-wings", "flapping"])
def test_contacts_match_the_oracle_step_by_step(device, hold):
    """The ground and obstacle contacts (projected onto the surface, no velocity into it), with held or
    flapping wings, each substep against the oracle; butterflies do rest on the ground and slide on both
    obstacles."""
    sw = contact_swarm(device, hold)
    seen = step_by_step(sw, 400)
    z = np.array([s.pos[:, 2] for s in seen])
    assert (z == 0.0).any(axis=0).sum() >= 4  # resting on the ground
    on_sphere = [np.abs(np.linalg.norm(s.pos - [40, 0, 10], axis=1) - 6.0) < 1e-4 for s in seen]
    on_cyl = [(np.abs(np.hypot(s.pos[:, 0] + 40, s.pos[:, 1]) - 5.0) < 1e-4) & (s.pos[:, 2] <= 50) for s in seen]
    assert np.any(on_sphere) and np.any(on_cyl)
    if hold:  # at rest on the ground with held wings: the velocity into it never builds up (it is at most one
        # substep's acceleration: gravity and the held wings' force, 1e-2..2e-1 cm/s; kept, it would reach 40)
        resting = (z[-30:] == 0.0).all(axis=0)
        assert resting.sum() >= 4
        assert np.all(np.array([s.vel[resting, 2] for s in seen[-30:]]) >= -0.5)


def test_held_wings_free_run_matches_the_reference(device):
    """Held wings (gliding, diving, perched-in-air) over 600 fused substeps against the float64 reference, to
    the float32 rounding bound of test_flight's reference test."""
    rng = np.random.default_rng(12)
    n = 32
    sw = Swarm(SPECIES, np.arange(n) % 4, rng.uniform(-50, 50, (n, 3)), vel=rng.uniform(-200, 200, (n, 3)),
               yaw_deg=rng.uniform(-180, 180, n), phase=rng.uniform(0, 1, n), device=device, fast_math=False)
    sw.set_manual(hold=1, hold_angle_deg=rng.uniform(-40, 80, n), offset_deg=rng.uniform(-20, 20, n))
    sw.advance(1)  # the hold is latched at the first half-stroke boundary: let both start from the same state
    P, st, ctl = ref.from_swarm(sw)
    steps = 600
    sw.advance(steps)
    out = ref.run(P, st, ctl, n=steps)
    eps = 2.0**-24
    np.testing.assert_allclose(sw.state.vel.numpy(), out.vel, atol=2 * steps * eps * np.abs(out.vel).max(), rtol=0)
    np.testing.assert_allclose(sw.state.pos.numpy(), out.pos, rtol=0,
                               atol=2 * steps * eps * (np.abs(out.pos).max() + np.abs(out.vel).max() * steps / 12000))
    assert np.abs(out.vel - st.vel).max() > 10.0  # gravity and drag changed them far beyond the tolerance


@pytest.mark.parametrize("model", ["wang2004", "table"])
def test_every_coefficient_model_matches_the_reference(device, model):
    """Flapping flight with Wang 2004 and with a user table, 1200 substeps against the float64 reference."""
    coeff = get_coefficients(model if model != "table" else
                             {"alpha_deg": [0, 20, 45, 70, 90], "cl": [0.0, 1.1, 1.5, 0.8, 0.0], "cd": [0.2, 0.6, 1.6, 2.6, 3.0]})
    rng = np.random.default_rng(3)
    n = 32
    sw = Swarm(SPECIES, np.arange(n) % 4, rng.uniform(-50, 50, (n, 3)), vel=rng.uniform(-150, 150, (n, 3)),
               yaw_deg=rng.uniform(-180, 180, n), phase=rng.uniform(0, 1, n), coefficients=coeff, device=device,
               fast_math=False)
    P, st, ctl = ref.from_swarm(sw)
    steps = 1200
    sw.advance(steps)
    out = ref.run(P, st, ctl, coeff=coeff, n=steps)
    eps = 2.0**-24
    np.testing.assert_allclose(sw.state.vel.numpy(), out.vel, atol=4 * steps * eps * np.abs(out.vel).max(), rtol=0)
    assert np.abs(out.vel - st.vel).max() > 10.0
    other = ref.run(P, st, ctl, coeff=get_coefficients("dickinson1999"), n=steps)
    assert np.abs(other.vel - out.vel).max() > 100 * 4 * steps * eps * np.abs(out.vel).max()  # the model matters
