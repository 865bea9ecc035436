"""Checkpoints: every field of every wp.struct is saved (new fields too), and a resumed run is bit-identical to an
uninterrupted one on the CPU (world, simulate, render)."""

import re

import numpy as np
import pytest
import warp as wp
from small_world import small_scene

from warpfly import checkpoint, record, trajectory
from warpfly.errors import ConfigError
from warpfly.kernels import types as kt
from warpfly.world import World

STRUCTS = {"swarm.state": kt.SwarmState, "swarm.control": kt.SwarmControl, "swarm.bounds": kt.WorldBounds,
           "behaviour.data": kt.BehaviourData, "behaviour.flowers": kt.Flowers, "behaviour.params": kt.BehaviourParams}


def test_a_checkpoint_holds_every_field_of_every_struct(tmp_path):
    """Every declared field of the swarm's and behaviours' structs is in a world's checkpoint, plus the counters."""
    world = World(small_scene(tmp_path))
    arrays = checkpoint.world_arrays(world)
    for prefix, struct in STRUCTS.items():
        for name in struct.vars:
            assert f"{prefix}.{name}" in arrays, f"{prefix}.{name}"
    for key in ("swarm.steps", "behaviour.frame", "world.frame", "swarm.blowup_count"):
        assert key in arrays


@wp.struct
class Probe:
    """A struct like one a later change might add fields to: arrays of scalars and vectors, scalars, a vector,
    an unset array and a nested struct."""

    a: wp.array(dtype=float)
    v: wp.array(dtype=wp.vec3)
    m: wp.array(dtype=wp.mat44)
    unset: wp.array(dtype=int)
    k: int
    x: float
    e: wp.vec3
    inner: kt.WorldBounds


def probe() -> "Probe":
    """A Probe with every kind of field filled: arrays of scalars, vectors and matrices, scalars, a nested struct."""
    p = Probe()
    p.a = wp.array(np.arange(4, dtype=np.float32), dtype=float)
    p.v = wp.array(np.ones((2, 3), np.float32), dtype=wp.vec3)
    p.m = wp.array(np.tile(np.eye(4, dtype=np.float32), (2, 1, 1)), dtype=wp.mat44)
    p.k, p.x, p.e = 7, 0.25, wp.vec3(1.0, 2.0, 3.0)
    p.inner = kt.WorldBounds()
    p.inner.ground_z, p.inner.n_obstacles = -2.0, 1
    p.inner.obstacles = wp.array(np.ones((1, 4), np.float32), dtype=wp.vec4)
    p.inner.obstacle_height = wp.array(np.ones(1, np.float32), dtype=float)
    return p


def test_save_and_restore_go_by_the_declared_fields():
    """A struct's fields, whatever they are, round-trip: arrays in place (same buffer), scalars, vectors, nested."""
    p = probe()
    saved = {}
    checkpoint.save_struct(p, "probe", saved)
    a_buffer = p.a.ptr
    p.a.zero_()
    p.v.zero_()
    p.m.zero_()
    p.k, p.x, p.e, p.inner.ground_z = 0, 0.0, wp.vec3(0.0), 0.0
    p.inner.obstacles.zero_()
    checkpoint.restore_struct(p, "probe", saved)
    assert p.a.ptr == a_buffer and p.a.numpy().tolist() == [0, 1, 2, 3] and p.v.numpy().sum() == 6
    assert np.array_equal(p.m.numpy()[1], np.eye(4)) and p.unset is None
    assert (p.k, p.x, list(p.e), p.inner.ground_z, p.inner.n_obstacles) == (7, 0.25, [1, 2, 3], -2.0, 1)
    assert p.inner.obstacles.numpy().sum() == 4
    del saved["probe.e"]
    with pytest.raises(ConfigError, match="probe.e"):
        checkpoint.restore_struct(p, "probe", saved)


def test_restore_never_swaps_in_an_array_of_another_size():
    """An array of another shape or dtype, a null where the struct has an array, a non-finite float: refused naming
    the entry, and nothing of the struct is changed (the checks come before any assignment)."""
    p = probe()
    good = {}
    checkpoint.save_struct(p, "probe", good)
    zeroed = {k: np.zeros_like(v) for k, v in good.items()}
    for key, value, needle in (("probe.v", np.zeros((1, 3), np.float32), "shape (1, 3), the run's is (2, 3)"),
                               ("probe.a", np.zeros(4, np.float64), "dtype float64"),
                               ("probe.inner.obstacles", np.zeros((5, 4), np.float32), "shape (5, 4)"),
                               ("probe.x", np.array(np.nan, np.float32), "not finite"),
                               ("probe.a", np.array([0, 1, np.inf, 3], np.float32), "not finite"),
                               ("probe.k", np.zeros(3, np.int32), "shape (3,)")):
        bad = zeroed | {key: value}
        with pytest.raises(ConfigError, match=re.escape(key) + ".*" + re.escape(needle)):
            checkpoint.restore_struct(p, "probe", bad)
        assert p.a.numpy().tolist() == [0, 1, 2, 3] and p.v.numpy().sum() == 6 and p.k == 7  # untouched
        assert p.inner.obstacles.shape == (1,)
    with pytest.raises(ConfigError, match="probe.unset: set where the run has none"):
        checkpoint.restore_struct(p, "probe", {k: v for k, v in zeroed.items() if not k.startswith("probe.unset")}
                                  | {"probe.unset": np.zeros(2, np.int32)})


def state_digest(world) -> dict:
    return checkpoint.world_arrays(world) | {"rng": np.asarray(world.rng.bit_generator.state["state"]["state"])}


def test_a_resumed_world_is_bit_identical_on_the_cpu(tmp_path):
    """World A runs 2k frames; world B runs k, is checkpointed, rebuilt from the file and runs k more: every state
    array (swarm, behaviours, occupancy, counters, RNG) is bit-identical to A's."""
    loaded = small_scene(tmp_path)
    a, b = World(loaded), World(loaded)
    k = 6
    a.advance_to(k)
    b.advance_to(k)
    b.save_checkpoint(tmp_path / "ck.npz")
    del b
    c, _ = World.from_checkpoint(tmp_path / "ck.npz")
    assert c.frame == k
    a.advance_to(2 * k)
    c.advance_to(2 * k)
    x, y = state_digest(a), state_digest(c)
    assert x.keys() == y.keys()
    for key in x:
        np.testing.assert_array_equal(x[key], y[key], err_msg=key)


@pytest.mark.parametrize("suffix", [".zarr", ".npz"])
def test_an_interrupted_simulation_resumes_into_the_same_trajectory(tmp_path, suffix):
    """`simulate --checkpoint` interrupted at frame 7 keeps only a hidden partial output; `--resume` finishes it, and
    the trajectory equals an uninterrupted run's, bit for bit."""
    full = tmp_path / f"full{suffix}"
    record.record(record.SceneRun.from_scene(small_scene(tmp_path), device="cpu"), full, 12)
    out, ck = tmp_path / f"run{suffix}", tmp_path / "ck.npz"
    run = record.SceneRun.from_scene(small_scene(tmp_path), device="cpu")
    step = run.step

    def interrupted():
        if run.frame == 7:
            raise KeyboardInterrupt
        step()

    run.step = interrupted
    with pytest.raises(KeyboardInterrupt):
        record.record(run, out, 12, checkpoint_path=ck, every_s=1e-9)
    assert not out.exists() and ck.exists()
    _, out_path = record.resume(ck)
    a, b = trajectory.open_trajectory(full), trajectory.open_trajectory(out_path)
    assert a.names == b.names
    for name in a.names:
        np.testing.assert_array_equal(a.array(name), b.array(name), err_msg=name)
    assert [p.name for p in tmp_path.iterdir() if p.name.startswith(".")] == []  # the partial output moved into place
    with pytest.raises(ConfigError, match="complete"):
        record.resume(ck)


def test_a_species_run_resumes_too(tmp_path):
    """`simulate --species` (no scene) checkpoints and resumes the same way."""
    def run():
        return record.SpeciesRun([("ageha", 3), ("monshiro", 2)], seed=4, coefficients="dickinson1999", fps=60.0,
                                 device="cpu")

    record.record(run(), tmp_path / "full.npz", 10)
    r = run()
    step = r.step
    r.step = lambda: (_ for _ in ()).throw(KeyboardInterrupt) if r.frame == 4 else step()
    with pytest.raises(KeyboardInterrupt):
        record.record(r, tmp_path / "run.npz", 10, checkpoint_path=tmp_path / "ck.npz", every_s=1e-9)
    record.resume(tmp_path / "ck.npz")
    a, b = (trajectory.open_trajectory(tmp_path / f) for f in ("full.npz", "run.npz"))
    np.testing.assert_array_equal(a.array("pos_cm"), b.array("pos_cm"))
    np.testing.assert_array_equal(a.array("flap_deg"), b.array("flap_deg"))


def test_a_checkpoint_resumes_on_the_device_asked_for(tmp_path, device):
    """A species run and a scene run checkpointed on the CPU, resumed with an explicit device, continue on that
    device (on a machine with CUDA: a CPU checkpoint resumed on the GPU); without one, on the checkpoint's own."""
    runs = {"species": record.SpeciesRun([("ageha", 2)], seed=1, coefficients="dickinson1999", fps=60.0,
                                         device="cpu"),
            "scene": record.SceneRun.from_scene(small_scene(tmp_path), device="cpu")}
    for name, r in runs.items():
        step, done = r.step, []

        def interrupted(step=step, done=done):
            if len(done) == 2:
                raise KeyboardInterrupt
            done.append(1)
            return step()

        r.step = interrupted
        with pytest.raises(KeyboardInterrupt):
            record.record(r, tmp_path / f"{name}.npz", 6, checkpoint_path=tmp_path / f"{name}-ck.npz", every_s=1e-9)
        run, _ = record.load_run(tmp_path / f"{name}-ck.npz", device)
        assert str(wp.get_device(run.swarm.device)) == str(wp.get_device(device)), name
        run, _ = record.load_run(tmp_path / f"{name}-ck.npz")
        assert str(wp.get_device(run.swarm.device)) == "cpu", name


def test_bad_checkpoints_are_clear_errors(tmp_path):
    """A missing file, a file that is not a checkpoint, a render checkpoint given to simulate."""
    with pytest.raises(ConfigError, match="no such checkpoint"):
        checkpoint.read(tmp_path / "nope.npz")
    np.savez(tmp_path / "x.npz", a=np.zeros(2))
    with pytest.raises(ConfigError, match="not a warpfly checkpoint"):
        checkpoint.read(tmp_path / "x.npz")
    World(small_scene(tmp_path)).save_checkpoint(tmp_path / "w.npz")
    with pytest.raises(ConfigError, match="not a checkpoint of `warpfly simulate`"):
        record.load_run(tmp_path / "w.npz")


def test_a_resumed_wander_world_is_bit_identical_on_every_device(tmp_path, device):
    """Without flower visits (behaviour "wander": no behaviour kernel, no atomics) a resumed world continues bit for
    bit on CUDA too (fast-math flight kernel included); with visits, CUDA's landing order (atomics on the flowers'
    occupancy) can differ between any two runs, resumed or not."""
    loaded = small_scene(tmp_path, {"behaviour": {"mode": "wander"}})
    a, b = World(loaded, device=device), World(loaded, device=device)
    a.advance_to(4)
    b.advance_to(4)
    b.save_checkpoint(tmp_path / "ck.npz")
    c, _ = World.from_checkpoint(tmp_path / "ck.npz")
    assert c.device == a.device and c.swarm.fast_math == a.swarm.fast_math
    a.advance_to(9)
    c.advance_to(9)
    x, y = checkpoint.world_arrays(a), checkpoint.world_arrays(c)
    for key in x:
        np.testing.assert_array_equal(x[key], y[key], err_msg=key)


def test_resume_options_are_checked_before_any_work(tmp_path, monkeypatch):
    """`--resume` takes the run as it was (no --scene or --seconds beside it); `--checkpoint-every` needs a
    checkpoint; a render checkpoint is not a simulate one: one-line errors, exit 2."""
    from click.testing import CliRunner

    from warpfly.cli import main

    World(small_scene(tmp_path)).save_checkpoint(tmp_path / "w.npz")
    monkeypatch.chdir(tmp_path)
    for args, text in ((["simulate", "--resume", "w.npz", "--seconds", "2"], "not with --seconds"),
                       (["simulate", "--checkpoint-every", "5"], "needs --checkpoint"),
                       (["simulate", "--resume", "w.npz"], "not a checkpoint of `warpfly simulate`"),
                       (["render", "--resume", "w.npz", "--frames", "3"], "not with --frames"),
                       (["render", "--resume", "w.npz"], "not a checkpoint of `warpfly render`")):
        r = CliRunner().invoke(main, args)
        assert r.exit_code == 2 and text in r.output, (args, r.output)
