"""warpfly.peer.difference: the error `warpfly bench` reports beside a peer's speed is the largest difference
from the reference, per quantity (issue 28: only the PyTorch tests, skipped without torch, read it)."""

import numpy as np

from warpfly import peer
from warpfly import reference as ref
from warpfly.species import PRESETS
from warpfly.swarm import Swarm


def test_difference_is_the_largest_absolute_difference_per_quantity():
    rng = np.random.default_rng(1)
    sw = Swarm([PRESETS["ageha"]], [0] * 5, rng.uniform(-50, 50, (5, 3)), vel=rng.uniform(-80, 80, (5, 3)),
               phase=rng.uniform(0, 1, 5))
    _, st, _ = ref.from_swarm(sw)
    state = {k: np.asarray(v, np.float64) for k, v in peer.state_of(sw).items()}
    assert peer.difference(state, st, 5)["pos_cm"] < 1e-5  # the same swarm: float32 rounding only
    state["py"][3] += 0.75
    state["vz"][1] -= 2.5
    state["phase"][4] += 0.125
    d = peer.difference(state, st, 5)
    assert abs(d["pos_cm"] - 0.75) < 1e-4 and abs(d["vel_cm_s"] - 2.5) < 1e-4 and abs(d["phase"] - 0.125) < 1e-6
    assert abs(d["max_abs_vel"] - np.abs(sw.state.vel.numpy()).max()) < 1e-4
    assert peer.difference(state, peer.subset(st, 3), 3)["pos_cm"] < 1e-5  # the first 3 only: butterfly 3 out
