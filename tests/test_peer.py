"""The array-code peer (warpfly.peer) that `warpfly bench --device cuda` times beside the kernel is the same model:
its NumPy float64 run equals the float64 reference (warpfly/reference.py, written independently with rotation
matrices and an arcsin) to rounding, dynamic pitch, held wings and half-stroke boundaries included; in PyTorch
(where installed) it matches the reference as float32 arithmetic allows."""

import numpy as np
import pytest

from warpfly import peer
from warpfly import reference as ref
from warpfly.species import PRESETS, with_shape


def _case(n=96, seed=3, held=0.25):
    """Every shipped species, one of them with the dynamic pitch; random positions, velocities, phases and manual
    inputs within each species' ranges; a quarter of the wings held, some released on the first substep."""
    species = list(PRESETS.values())
    species[1] = with_shape(species[1], pitch_model="dynamic", pitch_frequency_hz=15.0, pitch_damping=1.0,
                            pitch_arm_cm=0.3, pitch_gyration_cm=1.0)
    sw, rng = peer.random_manual_swarm(n, species=species, seed=seed, held=held)
    sw.advance(1500)  # wings latched and held: the boundaries and holds below start from a flown state
    hold = sw.control.hold.numpy() != 0
    yaw = sw.control.yaw.numpy() * 180.0 / np.pi
    sw.set_manual(**peer.random_manual_inputs(species, np.arange(n) % len(species), rng, yaw,
                                              hold & (rng.uniform(0, 1, n) < 0.5)))
    return sw


def test_numpy_peer_is_the_reference_model():
    sw = _case()
    P, st, ctl = ref.from_swarm(sw)
    assert st.held.any() and P.pitch_dynamic.any() and not P.pitch_dynamic.all()
    steps = 300  # 25 ms: every species through at least one whole beat
    got = peer.run_numpy(P, st, ctl, steps)
    want = ref.run(P, st, ctl, n=steps)
    np.testing.assert_allclose(np.stack([got["px"], got["py"], got["pz"]], -1), want.pos, rtol=0, atol=1e-9)
    np.testing.assert_allclose(np.stack([got["vx"], got["vy"], got["vz"]], -1), want.vel, rtol=0, atol=1e-8)
    np.testing.assert_allclose(got["phase"], want.phase, rtol=0, atol=1e-12)
    np.testing.assert_allclose(got["pitch"], want.pitch, rtol=0, atol=1e-10)
    assert np.abs(want.pos - st.pos).max() > 1.0  # the run moved: a frozen peer would not pass


def test_torch_peer_on_the_cpu_matches_the_reference():
    pytest.importorskip("torch")
    sw = _case(n=64)
    row = peer.torch_peer(sw, 4, dtype="float64")
    assert row["n"] == 64 and row["substeps_per_s"] > 0
    assert row["err"]["pos_cm"] < 1e-9 and row["err"]["vel_cm_s"] < 1e-8
    # float32: without held wings, whose release at a phase of exactly d picks the up- or downstroke by a
    # comparison that float32 and float64 may decide differently
    row32 = peer.torch_peer(_case(n=64, held=0.0), 4, dtype="float32")
    assert row32["err"]["pos_cm"] < 1e-3 and row32["err"]["vel_cm_s"] < 0.05
