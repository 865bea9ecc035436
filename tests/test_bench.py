"""The benchmark's variants compute the same trajectory (small sizes, not timed), and `warpfly bench` runs."""

import json
import subprocess
import sys

import numpy as np
import pytest
import warp as wp

from warpfly import bench
from warpfly.world import World


def _frames(world, frames, per_substep=False):
    sw = world.swarm
    for _ in range(frames):
        if per_substep:
            world.behaviour.update()
            for _ in range(world.substeps_per_frame):
                sw.advance(1, check=False)
            world.frame += 1
        else:
            world.step_frame()
    return sw.state.pos.numpy().copy(), sw.state.vel.numpy().copy()


def test_fused_per_substep_and_graph_agree(device):
    """Fused launches, one launch per substep and (CUDA) the captured frame give the same trajectory."""
    n = 600  # above the CPU threading threshold: the threaded split is exercised too
    a = _frames(World(bench.bench_scene(n), device=device, fps=60), 4)
    b = _frames(World(bench.bench_scene(n), device=device, fps=60), 4, per_substep=True)
    if wp.get_device(device).is_cpu:
        np.testing.assert_array_equal(a[0], b[0])
        np.testing.assert_array_equal(a[1], b[1])
    else:
        # On the GPU the order in which butterflies win a flower (an atomic) varies from run to run, so a
        # butterfly that lost a flower in one run and won it in the other flies elsewhere: all but those agree.
        same = np.all(np.abs(a[0] - b[0]) < 1e-2, axis=1)
        assert same.mean() > 0.98
        g = World(bench.bench_scene(n), device=device, fps=60)
        assert g.capture()  # runs one warm-up frame, captures the next
        pos = _frames(g, 3)
        assert np.all(np.abs(pos[0] - a[0]) < 1e-2, axis=1).mean() > 0.98


def test_graph_replay_of_the_flight_model_is_exact(device):
    """Without behaviours (no atomics), the captured graph and the fused launches agree to rounding."""
    from warpfly.species import PRESETS
    from warpfly.swarm import Swarm

    if not wp.get_device(device).is_cuda:
        pytest.skip("graph capture is CUDA only")
    rng = np.random.default_rng(2)
    n = 256
    args = ([*PRESETS.values()], rng.integers(0, 4, n), rng.uniform(-50, 50, (n, 3)))
    kw = {"phase": rng.uniform(0, 1, n), "device": device}
    s1, s2 = Swarm(*args, **kw), Swarm(*args, **kw)
    s1.advance(800)
    with wp.ScopedCapture(device=device) as cap:
        s2.advance(200, check=False)
    for _ in range(4):
        wp.capture_launch(cap.graph)
    np.testing.assert_allclose(s1.state.pos.numpy(), s2.state.pos.numpy(), atol=1e-3)


def test_cpu_thread_split_is_exact():
    """Splitting a CPU launch over threads computes every butterfly exactly as one launch does."""
    w1 = World(bench.bench_scene(800), device="cpu", fps=60)
    w2 = World(bench.bench_scene(800), device="cpu", fps=60)
    w1.swarm.stepper.cpu_threads = 1
    w2.swarm.stepper.cpu_threads = 3  # three slices, whatever the machine's core count
    np.testing.assert_array_equal(_frames(w1, 3)[0], _frames(w2, 3)[0])


def test_flop_model_is_consistent():
    """The FLOP model counts both wings and every stage of the substep: each numbered stage of the kernel's loop
    (kernels/flight.py) has an entry, and the per-wing entries count two wings."""
    import inspect
    import re

    from warpfly.kernels import flight

    stages = re.findall(r"# ---- \d\. (\w+)", inspect.getsource(flight.advance_function))
    keys = {"behaviour": "control", "wing": "kinematics", "forces": "wings", "explicit": "Euler", "beat": "phase"}
    assert len(stages) == 5 and all(any(keys[s] in k for k in bench.FLOPS_PER_SUBSTEP) for s in stages), stages
    wings = {k: v for k, v in bench.FLOPS_PER_SUBSTEP.items() if k.startswith("wings x2")}
    assert len(wings) >= 2 and all(v % 2 == 0 and v >= 2 * 10 for v in wings.values())
    assert bench.flops_per_substep() == sum(bench.FLOPS_PER_SUBSTEP.values())
    assert set(bench.SPECIAL_PER_SUBSTEP) == {"control", "kinematics", "body frame", "wings", "euler"}


def test_bench_command_runs(tmp_path):
    """`warpfly bench --json` on tiny sizes prints the variants side by side and the NumPy ratio."""
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "bench", "--sizes", "50", "--render-sizes", "20", "--e2e-frames", "2", "--behaviour-sizes", "30",
                        "--frames", "1", "--json"], capture_output=True, text=True, timeout=600,
                       env={**__import__("os").environ, "PYOPENGL_PLATFORM": "egl"})
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    sim = doc["simulation"][0]
    assert sim["n"] == 50 and sim["fused"] > 0 and sim["per_substep"] > 0 and sim["numpy"] > 0
    assert doc["behaviour"][0]["total_ms"] > 0
    assert doc["rendering"][0]["draw_fps_720p"] > 0 and doc["rendering"][0]["end_to_end_fps_1080p"] > 0
