"""The size guard (warpfly.guard): what a run needs is counted from what warpfly allocates, a run that cannot fit
is refused before it starts, a long one is announced."""

import numpy as np
import pytest
from click.testing import CliRunner

from warpfly import guard
from warpfly.cli import main
from warpfly.errors import ConfigError


def test_recorded_bytes_per_frame_are_what_the_recorder_keeps(tmp_path):
    """RECORD_BYTES is a recorded frame's size per butterfly, for a swarm and for a scene (behaviours too): every
    array of a written trajectory with a frame and a butterfly axis counted."""
    from warpfly import record
    from warpfly.scene import load_scene
    from warpfly.trajectory import open_trajectory

    runs = {"swarm": record.SpeciesRun([("ageha", 2), ("monshiro", 1)], seed=0, coefficients="dickinson1999",
                                       fps=60.0, device="cpu"),
            "scene": record.SceneRun.from_scene(load_scene(None, {"population": {"mix": {"ageha": 2, "monshiro": 1}},
                                                                  "flowers": {"count": 4}}), device="cpu", fps=30.0)}
    for kind, run in runs.items():
        out = tmp_path / f"{kind}.npz"
        record.record(run, out, 4)
        with open_trajectory(out) as t:
            per_frame = [t.array(k) for k in t.names]
            per_frame = [a for a in per_frame if a.ndim >= 2 and a.shape[:2] == (t.frames, 3)]
            assert t.frames == 5 and len(per_frame) >= 10
            assert sum(a.nbytes for a in per_frame) == t.frames * 3 * guard.RECORD_BYTES[kind], kind


def test_struct_bytes_are_the_allocated_arrays():
    """bytes_per_butterfly counts every array of the state and control structs as they are allocated."""
    from warpfly.kernels.types import SwarmControl, SwarmState
    from warpfly.species import PRESETS
    from warpfly.swarm import Swarm

    n = 5
    sw = Swarm([PRESETS["ageha"]], [0] * n, np.zeros((n, 3)), control_points=[[[1, 0, 0, 1]]] * n)
    for struct, obj in ((SwarmState, sw.state), (SwarmControl, sw.control)):
        allocated = sum(getattr(obj, name).capacity for name in struct.vars if name != "cp_points")
        per = guard.struct_bytes(struct) - (16 if struct is SwarmControl else 0)  # cp_points: one per point
        assert allocated == n * per, struct.__name__


def test_estimates_grow_with_the_run():
    a = guard.estimate_simulate(1000, 100, 200, scene=True)
    assert guard.estimate_simulate(2000, 100, 200, scene=True).host_bytes > 1.9 * a.host_bytes
    assert guard.estimate_simulate(1000, 200, 200, scene=True).seconds == pytest.approx(2 * a.seconds)
    r = guard.estimate_render(300, 300, 400, flowers=300, width=1280, height=720, samples=4, png=True)
    assert r.output_bytes == pytest.approx(300 * 1280 * 720 * 3 * guard.PNG_BYTES_PER_PIXEL)
    assert 10 < r.seconds < 3600  # the default render: minutes, not hours or milliseconds


def test_a_run_that_cannot_fit_is_refused(tmp_path, capsys):
    """More than the free memory or disk: refused naming what it needs and what is free; a long run that fits is
    announced (unless quiet); a short one is not."""
    est = guard.estimate_simulate(10**7, 600, 200, scene=False)
    # trajectories are streamed: the host memory does not grow with the frames, the output does
    longer = guard.estimate_simulate(10**7, 60000, 200, scene=False)
    assert longer.host_bytes == est.host_bytes and longer.output_bytes > 90 * est.output_bytes
    with pytest.raises(ConfigError, match=r"10000000 butterflies, 600 frames recorded.*needs about .* of host memory, "
                                          r"and 1.0 GiB is free: it cannot fit"):
        guard.check(est, device="cpu", out=tmp_path / "t.npz", host_free=2.0**30, disk_free=1e15)
    with pytest.raises(ConfigError, match="disk space"):
        guard.check(est, device="cpu", out=tmp_path / "t.npz", host_free=1e15, disk_free=1e6)
    with pytest.raises(ConfigError, match="memory on cuda:0"):
        guard.check(guard.Estimate(2e9, 0, 0, 1, "x", "y"), device="cuda:0", out=tmp_path / "t.npz", host_free=1e15,
                    device_free=1e9, disk_free=1e15)
    guard.check(est, device="cpu", out=tmp_path / "t.npz", host_free=1e15, disk_free=1e15)
    assert "this will take about" in capsys.readouterr().err
    guard.check(est, device="cpu", out=tmp_path / "t.npz", host_free=1e15, disk_free=1e15, quiet=True)
    short = guard.estimate_simulate(10, 10, 200, scene=False)
    guard.check(short, device="cpu", out=tmp_path / "t.npz", host_free=1e15, disk_free=1e15)
    assert capsys.readouterr().err == ""


def test_the_cli_refuses_before_allocating(tmp_path, monkeypatch):
    """`simulate --species ageha:100000000`: refused at once (no 100-million-butterfly swarm made first)."""
    import warpfly.swarm

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(warpfly.swarm.Swarm, "__init__", lambda *a, **k: pytest.fail("allocated before the guard"))
    r = CliRunner().invoke(main, ["simulate", "--species", "ageha:100000000", "--seconds", "10", "-q"])
    assert r.exit_code == 2 and "cannot fit" in r.stderr and r.stderr.count("\n") == 1, r.stderr
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".usdc", ".usda", ".glb"])
def test_export_estimates_are_what_an_export_writes(tmp_path, suffix):
    """The export's output estimate grows with the butterflies as the files it writes do: the growth from 40 to
    160 butterflies (the static meadow cancels) within 25 % of the estimate's for binary and text USD, and no more
    than it (but not under 40 % of it) for glTF."""
    pytest.importorskip("pxr", reason="USD export is the [export] extra")
    from warpfly import export
    from warpfly.scene import load_scene

    sizes, est = [], []
    for n in (40, 160):
        loaded = load_scene(None, {"population": {"mix": {"ageha": n}}, "flowers": {"count": 10},
                                   "render": {"seconds": 0.5, "fps": 24.0}})
        out = tmp_path / f"e{n}{suffix}"
        if suffix == ".glb":
            export.export_glb(loaded, out, frame=2)
        else:
            export.export_usd(loaded, out, frames=12)
        sizes.append(out.stat().st_size)
        est.append(guard.estimate_export(n, 1 if suffix == ".glb" else 12, 2 if suffix == ".glb" else 0, 400,
                                         flowers=10, fmt="glb" if suffix == ".glb" else "usd",
                                         text=suffix == ".usda").output_bytes)
    grew, said = sizes[1] - sizes[0], est[1] - est[0]
    if suffix == ".glb":  # its nodes' matrices are JSON text, of as many digits as the poses need: at most said
        assert 0.4 * said < grew <= said, (sizes, est)
    else:
        assert grew == pytest.approx(said, rel=0.25), (sizes, est)


def test_the_cli_refuses_an_export_that_cannot_fit_before_any_work(tmp_path, monkeypatch):
    """`export --butterflies 50000000` (no guard: it allocated a world and ran out of memory) and a .glb of a
    frame past the clip (it simulated to it) are refused at once in one line, nothing written."""
    pytest.importorskip("pxr", reason="USD export is the [export] extra")
    import warpfly.world

    monkeypatch.chdir(tmp_path)
    monkeypatch.setattr(warpfly.world.World, "__init__", lambda *a, **k: pytest.fail("work before the guard"))
    for args, needle in ((["--butterflies", "50000000", "--out", "x.usdc"], "50000000 butterflies, "),
                         (["--butterflies", "50000000", "--format", "glb", "--out", "x.glb"], "frame 0 as glTF"),
                         (["--format", "glb", "--start-frame", "100000000", "--out", "x.glb"], "--start-frame = 100000000")):
        r = CliRunner().invoke(main, ["export", *args, "-q"])
        assert r.exit_code == 2 and needle in r.stderr and r.stderr.count("\n") == 1, (args, r.stderr)
        assert list(tmp_path.iterdir()) == []


def test_a_render_needs_at_least_what_its_world_and_its_frames_hold(monkeypatch):
    """Lower bounds any estimate must respect, from what a render holds (not the estimate's own formula): on
    CUDA the device holds the simulated world and more (the instance buffers), so at least what simulating the same
    world needs; the host holds at least one colour frame per sample; and the simulation's time shares out over
    the cores: twice the cores, half the simulation's seconds; more samples, more host memory, per sample."""
    n, frames, sub = 20_000, 240, 100
    for samples in (0, 4):
        r = guard.estimate_render(n, frames, sub, flowers=500, width=1280, height=720, samples=samples, png=False,
                                  on_cuda=True)
        s = guard.estimate_simulate(n, frames, sub, scene=True, flowers=500, on_cuda=True)
        assert r.device_bytes > s.device_bytes
        assert r.host_bytes >= 1280 * 720 * 3 * max(samples, 1)
    # multisampled buffers are per sample: the host's bytes grow in proportion to the samples beyond the world's
    host = {k: guard.estimate_render(n, frames, sub, flowers=500, width=1280, height=720, samples=k,
                                     png=False).host_bytes for k in (2, 4, 8)}
    assert host[8] - host[4] == pytest.approx(2 * (host[4] - host[2])) and host[4] > host[2]
    monkeypatch.setattr(guard, "CPU_CORES_USED", 64)
    secs = {}
    for cores in (1, 2):
        monkeypatch.setattr(guard.os, "sched_getaffinity", lambda _pid, c=cores: set(range(c)), raising=False)
        monkeypatch.setattr(guard.os, "cpu_count", lambda c=cores: c)
        secs[cores] = guard.estimate_simulate(n, frames, sub, scene=True).seconds
    assert secs[2] == pytest.approx(secs[1] / 2)
