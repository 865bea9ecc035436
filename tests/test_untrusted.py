"""Inputs warpfly reads back are untrusted (issue 27): a damaged, tampered or foreign checkpoint or trajectory is
refused in one line naming the file, the entry and what is wrong (exit 2) before anything is written; never a
crash (a signal), never a traceback, never exit 0 with an output made of garbage. Each case was a crash, a
traceback or a silent wrong output before the readers were validated."""

import shutil

import numpy as np
import pytest

from damage import cli, interrupted_simulation, refused, rewrite_checkpoint, rewrite_npz, snapshot, zarr_attrs, zarr_write
from small_world import SCENE

from warpfly.replay import ReplayWorld
from warpfly.trajectory import open_trajectory


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    """Two interrupted `simulate --checkpoint` runs, a scene's into a .zarr and a species mix's into an .npz."""
    folder = tmp_path_factory.mktemp("runs")
    return folder, {"scene": interrupted_simulation(folder, "scene", ".zarr"),
                    "species": interrupted_simulation(folder, "species", ".npz")}


def _set(key, value):
    return lambda a, m: a.__setitem__(key, value(a[key]) if callable(value) else value)


def _meta(path, value):
    def edit(a, m):
        *parents, leaf = path.split(".")
        node = m
        for p in parents:
            node = node[p]
        node[leaf] = value(node[leaf]) if callable(value) else value
    return edit


def _nan_at(key, value=np.nan):
    def f(v):
        v = v.copy()
        v.flat[0] = value
        return v
    return _set(key, f)


SCENE_CASES = {
    "fewer rows of pos": (_set("swarm.state.pos", lambda v: v[:2]), "swarm.state.pos: 2 butterflies, its scene has 7"),
    "every state array one row": (lambda a, m: [a.__setitem__(k, v[:1]) for k, v in list(a.items())
                                                if k.startswith("swarm.state.")], "swarm.state.pos"),
    "fewer rows of vel": (_set("swarm.state.vel", lambda v: v[:2]), "swarm.state.vel: shape (2, 3), the run's is (7, 3)"),
    "more flowers": (_set("behaviour.flowers.occupancy", lambda v: np.zeros(40, np.int32)),
                     "behaviour.flowers.occupancy: shape (40,)"),
    "another scene's population": (_meta("world.scene_toml", lambda t: t.replace("ageha = 4", "ageha = 20")),
                                   "swarm.state.pos: 7 butterflies, its scene has 23"),
    "another scene's flowers": (_meta("world.scene_toml", lambda t: t.replace("seed = 0", "seed = 3", 1)),
                                "behaviour.flowers.head: differs from the run's scene"),
    "a scene that does not parse": (_meta("world.scene_toml", "[world\n"), "meta.world.scene_toml"),
    "pos as float64": (_set("swarm.state.pos", lambda v: v.astype(np.float64)), "swarm.state.pos: dtype float64"),
    "an array dropped": (lambda a, m: a.pop("swarm.state.phase"), "swarm.state.phase: missing"),
    "NaN velocity": (_nan_at("swarm.state.vel"), "swarm.state.vel: holds values that are not finite"),
    "NaN wing angle": (_nan_at("swarm.state.flap"), "swarm.state.flap: holds values that are not finite"),
    "3e38 position": (_nan_at("swarm.state.pos", 3e38), "swarm.state.pos: holds 3e+38: beyond 1e+12"),
    "a position beyond the world": (_nan_at("swarm.state.pos", 5e4), "swarm.state.pos: entry 0 = 50000: beyond the run's bound"),
    "a pitch rate of 1e13": (_nan_at("swarm.state.pitch_rate", 1e13), "swarm.state.pitch_rate: holds 1e+13: beyond 1e+12"),
    "a flower index past the flowers": (_nan_at("behaviour.data.flower", 99), "behaviour.data.flower: entry 0 = 99"),
    "a partner past the swarm": (_nan_at("behaviour.data.partner", 1000), "behaviour.data.partner: entry 0 = 1000"),
    "an unknown flight mode": (_nan_at("swarm.state.mode", 17), "swarm.state.mode: entry 0 = 17: not a flight mode"),
    "a control point past the sequence": (_nan_at("swarm.state.cp_index", 5), "swarm.state.cp_index: butterfly 0"),
    "a moved control sequence": (_nan_at("swarm.control.cp_start", 3), "swarm.control.cp_start: differs"),
    "occupancy above capacity": (_nan_at("behaviour.flowers.occupancy", 50), "behaviour.flowers.occupancy: flower 0"),
    "negative steps": (_set("swarm.steps", np.int64(-5)), "swarm.steps: = -5: must be at least 0"),
    "steps disagreeing with the frame": (_set("swarm.steps", lambda v: v + 1), "swarm.steps: = 1201: frame 3"),
    "negative fps": (_meta("world.fps", -30.0), "meta.world.fps: = -30.0"),
    "fewer frames than done": (_meta("record.frames", 1), "world.frame: = 3: the run records 1 frames"),
    "1e12 frames": (_meta("record.frames", 10**12), "meta.record.frames: = 1000000000000"),
    "a cursor of no frames": (_meta("record.cursor.frames", 0), "meta.record.cursor.frames: = 0"),
    "a cursor into another folder": (_meta("record.cursor.tmp", "/tmp"), "its partial output '/tmp': not the hidden"),
    "a garbage generator state": (_meta("world.rng", {"bit_generator": "PCG64", "state": 7}), "meta.world.rng"),
    "an unknown device": (_meta("world.device", "gpu"), "meta.world.device: = 'gpu'"),
    "a meta that is not JSON": (lambda a, m: (m.clear(), m.update(format="warpfly-checkpoint", version=1)),
                                "not a checkpoint of `warpfly simulate`"),
}
SPECIES_CASES = {
    "another mix of the same size": (_meta("run.mix", [["ageha", 1], ["monshiro", 4]]), "its species_id is not"),
    "the mix reordered": (_meta("run.mix", [["monshiro", 3], ["ageha", 2]]), "is not the resumed run's"),
    "a larger mix": (_meta("run.mix", [["ageha", 30], ["monshiro", 2]]), "swarm.state.pos: 5 butterflies, its species mix has 32"),
    "an unknown species": (_meta("run.mix", [["dodo", 3], ["monshiro", 2]]), "meta.run.mix: unknown species 'dodo'"),
    "a mix entry without its count": (_meta("run.mix", [["ageha", 2], ["monshiro"]]), "meta.run.mix: = [['ageha', 2], ['monshiro']]"),
    "a species counted 0": (_meta("run.mix", [["ageha", 0], ["monshiro", 5]]), "meta.run.mix: = [['ageha', 0], ['monshiro', 5]]"),
    "another seed": (_meta("run.seed", 5), "its seed is not the resumed run's"),
    "a negative frame": (_set("run.frame", np.int64(-1)), "run.frame: = -1"),
    "an unknown lift/drag model": (_meta("run.coefficients", "nope"), "meta.run.coefficients"),
    "zero fps": (_meta("run.fps", 0), "meta.run.fps: = 0"),
    "fewer rows of pos": (_set("swarm.state.pos", lambda v: v[:1]), "swarm.state.pos: 1 butterflies, its species mix has 5"),
    "NaN cmd": (_nan_at("swarm.state.cmd"), "swarm.state.cmd: holds values that are not finite"),
}


@pytest.mark.parametrize("kind,case", [("scene", c) for c in SCENE_CASES] + [("species", c) for c in SPECIES_CASES])
def test_a_tampered_checkpoint_is_refused_before_anything_is_written(runs, kind, case):
    """Every array is checked against the run the checkpoint rebuilds (its dtype, shape, the scene's fixed fields,
    indices, enums, bounds, finite values) and the description against itself (population, species, frame counts,
    rates, the partial output it continues): one line naming the file and the entry, exit 2, nothing written."""
    folder, cks = runs
    edit, needle = (SCENE_CASES if kind == "scene" else SPECIES_CASES)[case]
    bad = folder / "tampered.npz"
    rewrite_checkpoint(cks[kind], bad, edit)
    before = snapshot(folder)
    code, text = cli(["simulate", "--resume", bad, "-q"], folder)
    refused(code, text, "--resume = ", "tampered.npz", needle)
    assert snapshot(folder) == before


@pytest.mark.parametrize("damage", ["truncated", "bytes flipped", "empty"])
def test_a_damaged_checkpoint_file_is_refused(runs, damage):
    folder, cks = runs
    data = bytearray(cks["scene"].read_bytes())
    if damage == "truncated":
        data = data[: len(data) // 2]
    elif damage == "bytes flipped":
        for i in range(200, len(data), 997):
            data[i] ^= 0xFF
    else:
        data = bytearray()
    bad = folder / "damaged.npz"
    bad.write_bytes(bytes(data))
    before = snapshot(folder)
    code, text = cli(["simulate", "--resume", bad, "-q"], folder)
    refused(code, text, "--resume = ", "damaged.npz")
    assert snapshot(folder) == before


# ---------------------------------------------------------------------- outputs distinct from inputs and each other
@pytest.mark.parametrize("existing", [False, True])
def test_an_output_that_is_another_output_or_an_input_is_refused(tmp_path, existing):
    """`simulate --out same.npz --checkpoint same.npz` had the final checkpoint replace the trajectory (exit 0);
    the same through a link, and a checkpoint whose output is the checkpoint itself: refused up front, the file
    there untouched."""
    (tmp_path / "small.toml").write_text(SCENE)
    if existing:
        (tmp_path / "same.npz").write_bytes(b"the user's data")
        (tmp_path / "link.npz").symlink_to(tmp_path / "same.npz")
    cases = [(["--out", "same.npz", "--checkpoint", "same.npz"], "--checkpoint = 'same.npz': the same path as --out"),
             (["--out", "same.npz", "--checkpoint", "./same.npz"], "the same path as --out")]
    if existing:
        cases.append((["--out", "same.npz", "--checkpoint", "link.npz"], "--checkpoint = 'link.npz': the same path"))
    for args in ([], ["--scene", "small.toml"]):
        for extra, needle in cases:
            before = snapshot(tmp_path)
            code, text = cli(["simulate", *args, "--seconds", "0.05", "-q", *extra], tmp_path)
            refused(code, text, needle)
            assert snapshot(tmp_path) == before


def test_a_checkpoint_whose_output_is_itself_is_refused(runs):
    folder, cks = runs
    bad = folder / "itself.npz"
    rewrite_checkpoint(cks["species"], bad, _meta("record.out", str(bad)))
    before = snapshot(folder)
    code, text = cli(["simulate", "--resume", bad, "-q"], folder)
    refused(code, text, "the same path as --resume")
    assert snapshot(folder) == before


# ---------------------------------------------------------------------- trajectories
@pytest.fixture(scope="module")
def trajectories(tmp_path_factory):
    """The small scene simulated by the CLI into a .zarr and an .npz (10 frames of 7 butterflies, 6 flowers)."""
    folder = tmp_path_factory.mktemp("traj")
    (folder / "small.toml").write_text(SCENE)
    for out in ("run.zarr", "run.npz"):
        code, text = cli(["simulate", "--scene", "small.toml", "--out", out, "-q"], folder)
        assert code == 0, text
    return folder


def _frame_value(name, value, frame=3, index=(2,)):
    def edit(v):
        v[(frame, *index)] = value
    return edit


def _static_value(name, value):
    def edit(v):
        v[0] = value
    return edit


def _chunk(store, name):
    return next(p for p in (store / name / "c").rglob("*") if p.is_file())


ZARR_CASES = {
    "a pos chunk deleted": (lambda z: _chunk(z, "pos_cm").unlink(), "pos_cm: 1 of its 1 chunks are missing"),
    "a flap chunk deleted": (lambda z: _chunk(z, "flap_deg").unlink(), "flap_deg: 1 of its 1 chunks are missing"),
    "a chunk's bytes flipped": (lambda z: _chunk(z, "pos_cm").write_bytes(bytes(b ^ 0x5A for b in _chunk(z, "pos_cm").read_bytes())),
                                "pos_cm: cannot be read"),
    "complete = false": (lambda z: zarr_attrs(z, lambda a: a.update(complete=False)), "attrs.complete: the trajectory is incomplete"),
    "no complete attribute": (lambda z: zarr_attrs(z, lambda a: a.pop("complete")), "attrs.complete"),
    "butterflies disagreeing": (lambda z: zarr_attrs(z, lambda a: a.update(butterflies=5)), "pos_cm: 7 butterflies, attrs.butterflies says 5"),
    "more frames than the arrays": (lambda z: zarr_attrs(z, lambda a: a.update(frames=50)), "its attributes give (50, 7, 3)"),
    "negative fps": (lambda z: zarr_attrs(z, lambda a: a.update(fps=-30.0)), "attrs.fps"),
    "NaN position": (lambda z: zarr_write(z, "pos_cm", _frame_value("pos_cm", np.nan, 3, (2, 0))),
                     "pos_cm: a value that is not finite (NaN or infinity) at frame 3, butterfly 2"),
    "3e38 position": (lambda z: zarr_write(z, "pos_cm", _frame_value("pos_cm", 3e38, 3, (2, 0))), "pos_cm: 3e+38 at frame 3, butterfly 2: beyond 100 km"),
    "NaN wing angle": (lambda z: zarr_write(z, "flap_deg", _frame_value("flap_deg", np.nan)), "flap_deg: a value that is not finite"),
    "a bad species id": (lambda z: zarr_write(z, "species_id", _static_value("species_id", 9)), "species_id: 9 at entry 0: not a species"),
    "a bad flower kind": (lambda z: zarr_write(z, "flower_kind", _static_value("flower_kind", 42)), "flower_kind: 42 at entry 0: not a flower kind"),
    "an unknown mode": (lambda z: zarr_write(z, "mode", _frame_value("mode", 99)), "mode: 99 at frame 3, butterfly 2: not a mode value"),
    "an array deleted": (lambda z: shutil.rmtree(z / "yaw_deg"), "yaw_deg: missing"),
}
NPZ_CASES = {
    "complete = false": (lambda e: e.__setitem__("attrs.complete", np.asarray(False)), "attrs.complete"),
    "wrong shape": (lambda e: e.__setitem__("pos_cm", e["pos_cm"].reshape(5, 14, 3)), "pos_cm: shape (5, 14, 3), its attributes give (10, 7, 3)"),
    "too few frames": (lambda e: e.__setitem__("pos_cm", e["pos_cm"][:4]), "pos_cm: shape (4, 7, 3), its attributes give (10, 7, 3)"),
    "an array dropped": (lambda e: e.pop("vel_cm_s"), "vel_cm_s: missing"),
    "NaN position": (lambda e: e["pos_cm"].__setitem__((9, 0, 1), np.inf), "pos_cm: a value that is not finite (NaN or infinity) at frame 9, butterfly 0"),
    "NaN wing angle": (lambda e: e["feather_deg"].__setitem__((0, 6), np.nan), "feather_deg: a value that is not finite"),
    "pos as float16": (lambda e: e.__setitem__("pos_cm", e["pos_cm"].astype(np.float16)), "pos_cm: dtype float16"),
    "a bad species id": (lambda e: e["species_id"].__setitem__(1, -1), "species_id: -1 at entry 1"),
    "a bad flower kind": (lambda e: e["flower_kind"].__setitem__(0, 9), "flower_kind: 9 at entry 0"),
    "a flower index past the flowers": (lambda e: e["flower"].__setitem__((2, 2), 6), "flower: 6 at frame 2, butterfly 2"),
    "time going back": (lambda e: e["time_s"].__setitem__(5, 0.0), "time_s: goes back in time at frame 5"),
    "attrs.butterflies a string": (lambda e: e.__setitem__("attrs.butterflies", np.asarray("7")), "attrs.butterflies"),
}
COMMANDS = {"render": ["render", "--from", "{}", "--out", "out.mp4", "-q"],
            "export": ["export", "--from", "{}", "--out", "out.usda", "-q"]}


def _damaged(trajectories, fmt, case):
    folder = trajectories
    bad = folder / f"damaged.{fmt}"
    if bad.is_dir():
        shutil.rmtree(bad)
    if fmt == "zarr":
        shutil.copytree(folder / "run.zarr", bad)
        ZARR_CASES[case][0](bad)
    else:
        rewrite_npz(folder / "run.npz", bad, NPZ_CASES[case][0])
    return bad, (ZARR_CASES if fmt == "zarr" else NPZ_CASES)[case][1]


@pytest.mark.parametrize("fmt,case", [("zarr", c) for c in ZARR_CASES] + [("npz", c) for c in NPZ_CASES])
def test_a_damaged_trajectory_is_refused_before_rendering_or_exporting(trajectories, fmt, case):
    """`render --from` and `export --from` read the whole trajectory first: a deleted chunk (it read as zeros:
    every butterfly at the origin, exit 0), `complete = false`, NaN, infinite or 3e38 positions, NaN wing angles,
    attributes disagreeing with the arrays, a wrong shape or dtype, too few frames, a missing array, a bad
    species id, flower kind or enum: one line naming the file and the array, exit 2, nothing written."""
    bad, needle = _damaged(trajectories, fmt, case)
    for command in ("render", "export") if case in ("NaN position", "complete = false") else ("render",):
        before = snapshot(trajectories)
        code, text = cli([a.format(bad.name) for a in COMMANDS[command]], trajectories)
        refused(code, text, f"--from = '{bad.name}'", needle)
        assert snapshot(trajectories) == before, command


def test_the_undamaged_trajectories_replay(trajectories):
    for fmt in ("zarr", "npz"):
        t = open_trajectory(trajectories / f"run.{fmt}")
        t.verify()
        ReplayWorld(t, t.load_scene())


def test_the_untampered_checkpoints_still_resume(runs, tmp_path):
    """The same runs, untouched, resume (the checks refuse nothing a run wrote)."""
    folder, cks = runs
    for kind in ("scene", "species"):
        code, text = cli(["simulate", "--resume", cks[kind], "-q"], folder)
        assert code == 0, text
    assert (folder / "scene-run.zarr").is_dir() and (folder / "species-run.npz").is_file()


def test_a_damaged_zarr_is_one_line_in_a_real_process(tmp_path):
    """In a whole process (not the forked child the other cases use, which exits before interpreter shutdown): an
    array's metadata that is not JSON is the one-line error and nothing more (zarr's group listing opened the
    arrays concurrently and left the rest pending: ~150 lines of asyncio tracebacks followed the error)."""
    import subprocess
    import sys

    (tmp_path / "small.toml").write_text(SCENE)
    traj = tmp_path / "run.zarr"
    made = subprocess.run([sys.executable, "-m", "warpfly.cli", "simulate", "--scene", str(tmp_path / "small.toml"),
                           "--out", str(traj), "-q"], capture_output=True, text=True, timeout=300)
    assert made.returncode == 0, made.stderr
    (traj / "pos_cm" / "zarr.json").write_text('{"zarr_format": 3, "node_type": "array", garbage')
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", "--from", str(traj), "--out",
                        str(tmp_path / "r.mp4"), "-q"], capture_output=True, text=True, timeout=300)
    assert r.returncode == 2 and r.stdout == "", (r.returncode, r.stdout)
    assert r.stderr.count("\n") == 1 and r.stderr.startswith("warpfly: error: trajectory "), r.stderr
    assert not (tmp_path / "r.mp4").exists()
