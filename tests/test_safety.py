"""Output safety (issue 15): a user's files are never deleted or replaced by an incomplete output, a failed write
or a signal leaves nothing behind, a blow-up of the positions is caught, and the messages name what the user
wrote. Each test reproduces one reported case (it failed before the fix)."""

import errno
import json
import os
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
from click.testing import CliRunner

from warpfly.cli import main
from warpfly import errors
from warpfly.errors import ConfigError, SimulationError
from warpfly.scene import load_scene
from test_scene import BASE

SCENE = BASE + """[render]
width = 64
height = 48
fps = 30.0
seconds = 0.1
"""  # tests/test_scene.py's small scene (400 x 400 x 200 cm, 3 flowers, 2 Ageha), drawn tiny


@pytest.fixture
def here(tmp_path, monkeypatch):
    """A fresh current folder holding base.toml."""
    (tmp_path / "base.toml").write_text(SCENE)
    monkeypatch.chdir(tmp_path)
    return tmp_path


def cli(*args):
    """``warpfly ARGS`` in this process: (exit code, stdout, stderr); an exception escaping the CLI fails the test
    (it would have been a traceback)."""
    r = CliRunner().invoke(main, list(args))
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"warpfly {' '.join(args)} raised {r.exception!r}") from r.exception
    return r.exit_code, r.stdout, r.stderr


def one_line_error(code, err, *needles):
    """Exit 2 (or the code given first), one line on stderr naming every needle, no traceback."""
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert len(lines) == 1 and lines[0].startswith("warpfly: error: "), err
    assert "Traceback" not in err
    for n in needles:
        assert n in lines[0], (n, lines[0])


def _mine():
    from warpfly.species import PRESETS

    fields = PRESETS["ageha"].model_dump(exclude_none=True)
    fields.pop("shape")
    return "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in fields.items()) + "\n"


MINE = _mine()  # a custom species' table (Ageha's fields)


def hidden(folder):
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# ---------------------------------------------------------------------- data loss
def test_png_folder_never_deletes_what_is_in_it(here):
    """`--out pics` onto a folder holding a photo, `--out .`, `--out ..`: refused, nothing removed (the render
    used to delete holiday.jpg, and wipe the current or parent folder)."""
    (here / "pics").mkdir()
    (here / "pics" / "holiday.jpg").write_text("x")
    code, _, err = cli("render", "base.toml", "--out", "pics", "--frames", "2", "-q")
    one_line_error(code, err, "--out = 'pics'", "holiday.jpg")
    assert code == 2 and sorted(p.name for p in (here / "pics").iterdir()) == ["holiday.jpg"]
    for out in (".", "..", str(here), "./"):
        code, _, err = cli("render", "base.toml", "--out", out, "--frames", "2", "-q")
        assert code == 2 and "folder of its own" in err, (out, err)
    assert sorted(p.name for p in here.iterdir()) == ["base.toml", "pics"]


def test_png_folder_replaces_only_an_earlier_sequence(here):
    """An empty folder, and a folder of warpfly's own frames, are written (the earlier frames replaced once the
    new ones are complete); a folder that gained another file during the run is left alone."""
    from warpfly.io import publish, temp_folder

    (here / "seq").mkdir()
    code, _, err = cli("render", "base.toml", "--out", "seq", "--frames", "3", "-q")
    assert code == 0, err
    assert sorted(p.name for p in (here / "seq").iterdir()) == [f"frame_{k:06d}.png" for k in range(3)] + ["render.json"]
    code, _, err = cli("render", "base.toml", "--out", "seq", "--frames", "2", "-q")
    assert code == 0, err
    assert len(list((here / "seq").glob("frame_*.png"))) == 2 and hidden(here) == []
    new = temp_folder(here / "seq")
    (new / "frame_000000.png").write_text("new")
    (here / "seq" / "notes.txt").write_text("mine")
    with pytest.raises(errors.OutputError, match="changed during the run"):
        publish(new, here / "seq")
    assert (here / "seq" / "notes.txt").read_text() == "mine"


def slow_ffmpeg(tmp_path, limit_kib):
    """An ffmpeg whose writes fail past ``limit_kib`` KiB, as on a full disk (RLIMIT_FSIZE: the write fails with
    EFBIG instead of ENOSPC, through the same paths)."""
    import imageio_ffmpeg

    exe = tmp_path / "ffmpeg-small-disk"
    exe.write_text(f"#!/bin/sh\ntrap '' XFSZ\nulimit -f {limit_kib}\nexec {imageio_ffmpeg.get_ffmpeg_exe()} \"$@\"\n")
    exe.chmod(0o755)
    return str(exe)


def busy_scene(tmp_path):
    """A scene whose MP4 does not fit in 24 KiB."""
    p = tmp_path / "busy.toml"
    p.write_text(SCENE.replace("width = 64", "width = 320").replace("height = 48", "height = 240")
                 .replace("count = 3", "count = 60").replace("ageha = 2", "ageha = 40"))
    return load_scene(p)


def test_encoder_failure_keeps_the_old_video_and_sidecar(tmp_path, monkeypatch):
    """ffmpeg failing to write its trailer (a full disk): the render fails, the earlier o.mp4 and o.json are
    untouched, no temporary file stays (it used to exit 0 and replace o.mp4 with a file without a moov atom)."""
    from warpfly import render

    old_video, old_side = os.urandom(20000), b'{"old": true}'
    (tmp_path / "o.mp4").write_bytes(old_video)
    (tmp_path / "o.json").write_bytes(old_side)
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", slow_ffmpeg(tmp_path, 24))
    with pytest.raises(errors.OutputError, match="o.mp4.*failed"):
        render.render_job(busy_scene(tmp_path), tmp_path / "o.mp4", frames=150, quiet=True)
    assert (tmp_path / "o.mp4").read_bytes() == old_video and (tmp_path / "o.json").read_bytes() == old_side
    assert hidden(tmp_path) == []


def test_full_disk_on_a_real_tmpfs(tmp_path):
    """The reported case itself, where this machine lets us mount a 44 KiB tmpfs (root on Linux)."""
    mnt = tmp_path / "small"
    mnt.mkdir()
    if os.geteuid() != 0 or subprocess.run(["mount", "-t", "tmpfs", "-o", "size=44k", "tmpfs", str(mnt)],
                                           capture_output=True).returncode != 0:
        pytest.skip("cannot mount a tmpfs here")
    try:
        from warpfly import render

        (mnt / "o.mp4").write_bytes(b"\0" * 20000)
        with pytest.raises(errors.OutputError, match="No space left on device"):
            render.render_job(busy_scene(tmp_path), mnt / "o.mp4", frames=150, quiet=True)
        assert [p.name for p in mnt.iterdir()] == ["o.mp4"] and (mnt / "o.mp4").read_bytes() == b"\0" * 20000
    finally:
        subprocess.run(["umount", str(mnt)], check=False)


def test_mp4_is_checked_before_it_is_published(tmp_path):
    """The finished file is read back: a truncated MP4 (no moov atom) or one frame short is not an MP4 of the
    render (mp4_frames reads the sample table; the render's own file has every frame)."""
    from warpfly import render
    from warpfly.video import mp4_frames

    out = tmp_path / "c.mp4"
    render.render_job(load_scene_text(tmp_path), out, frames=5, quiet=True)
    assert mp4_frames(out) == 5
    data = out.read_bytes()
    (tmp_path / "cut.mp4").write_bytes(data[: len(data) // 2])
    with pytest.raises(ValueError):
        mp4_frames(tmp_path / "cut.mp4")
    moov = data.index(b"moov") - 4
    (tmp_path / "nomoov.mp4").write_bytes(data[:moov])
    with pytest.raises(ValueError, match="moov"):
        mp4_frames(tmp_path / "nomoov.mp4")


def load_scene_text(tmp_path, text=SCENE):
    p = tmp_path / "base.toml"
    p.write_text(text)
    return load_scene(p)


def test_failed_writes_of_npz_and_png_are_one_line_errors(here, monkeypatch):
    """No space left while writing an .npz or a PNG: exit 1 with one line, nothing under the name, no temp
    file, an earlier file kept (it used to be a traceback)."""
    def full(*_a, **_k):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    import zipfile

    (here / "t.npz").write_bytes(b"old")
    monkeypatch.setattr(zipfile.ZipFile, "write", full)  # the streamed .npz is zipped at the end
    code, _, err = cli("simulate", "--seconds", "0.05", "--out", "t.npz", "-q")
    assert code == 1 and "No space left on device" in err and "t.npz" in err, err
    assert (here / "t.npz").read_bytes() == b"old" and hidden(here) == []
    monkeypatch.undo()
    monkeypatch.chdir(here)
    from PIL import Image

    monkeypatch.setattr(Image.Image, "save", full)
    code, _, err = cli("render", "base.toml", "--out", "seq", "--frames", "2", "-q")
    assert code == 1 and "No space left on device" in err, err
    assert not (here / "seq").exists() and hidden(here) == []


def start(args, cwd):
    return subprocess.Popen([sys.executable, "-m", "warpfly.cli", *args], cwd=cwd, stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE, text=True)


def wait_for_hidden(folder, proc, prefix, timeout=240):
    """Until the output's temporary file (``.PREFIX.XXXX...``) is there."""
    t0 = time.monotonic()
    while time.monotonic() - t0 < timeout and proc.poll() is None:
        if any(p.name.startswith(f".{prefix}.") for p in folder.iterdir()):
            return
        time.sleep(0.05)
    raise AssertionError(f"no temporary file appeared: {proc.communicate()}")


@pytest.mark.parametrize("sig, out", [(signal.SIGTERM, "t.mp4"), (signal.SIGHUP, "seq")])
def test_sigterm_and_sighup_clean_up_like_ctrl_c(here, sig, out):
    """SIGTERM (what `timeout` and job schedulers send) and SIGHUP mid-render: exit 128 + N, one line, and no
    .NAME.XXXX.partial.mp4 or .frames.XXXX.partial/ left (they used to stay)."""
    p = start(["render", "base.toml", "--out", out, "--frames", "100000", "-q"], here)
    wait_for_hidden(here, p, out.removesuffix(".mp4"))
    p.send_signal(sig)
    _, err = p.communicate(timeout=120)
    assert p.returncode == 128 + sig and "interrupted" in err and "Traceback" not in err, err
    assert sorted(x.name for x in here.iterdir()) == ["base.toml"]


def test_sigterm_wrapped_by_a_c_library_is_still_the_signal(here):
    """A SIGTERM that lands inside a C call comes back as another exception (PyOpenGL's ctypes callbacks wrap it:
    ctypes.ArgumentError "argument 2: Terminated: 15", seen in the full suite): still exit 143, one line, no
    traceback, nothing left behind."""
    code = ("import ctypes, os, signal\n"
            "from warpfly.cli import main\n"
            "from warpfly.errors import Terminated\n"
            "from warpfly.render import renderer\n"
            "real = renderer.SceneRenderer.upload_poses\n"
            "def wrapped(self, *a, **kw):\n"
            "    try:\n"
            "        os.kill(os.getpid(), signal.SIGTERM)\n"
            "    except Terminated as err:\n"
            "        raise ctypes.ArgumentError(f'argument 2: {err!r}')\n"
            "    return real(self, *a, **kw)\n"
            "renderer.SceneRenderer.upload_poses = wrapped\n"
            "main(['render', 'base.toml', '--out', 't.mp4', '--frames', '3', '-q'])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=here, capture_output=True, text=True, timeout=300)
    assert r.returncode == 143 and "interrupted" in r.stderr and "Traceback" not in r.stderr, r.stderr
    assert sorted(x.name for x in here.iterdir()) == ["base.toml"]


def test_sigterm_while_the_npz_is_written(here):
    """SIGTERM arriving while the trajectory is being saved: the hidden .NAME.XXXX.npz is removed."""
    code = ("import os, signal, sys, numpy as np\n"
            "from warpfly.cli import main\n"
            "import zipfile\n"
            "real = zipfile.ZipFile.write\n"
            "def slow(self, *a, **kw):\n"
            "    real(self, *a, **kw)\n"
            "    os.kill(os.getpid(), signal.SIGTERM)\n"
            "zipfile.ZipFile.write = slow\n"
            "main(['simulate', '--seconds', '0.05', '--out', 't.npz', '-q'])\n")
    r = subprocess.run([sys.executable, "-c", code], cwd=here, capture_output=True, text=True, timeout=300)
    assert r.returncode == 143 and "Traceback" not in r.stderr, r.stderr
    assert sorted(x.name for x in here.iterdir()) == ["base.toml"]


def test_atomic_output_removes_its_temp_file_on_an_exception(tmp_path):
    """An exception inside the block: no temporary file, the earlier file untouched; a failed write inside it
    is an OutputError naming the file."""
    from warpfly.io import atomic_output

    target = tmp_path / "x.csv"
    target.write_text("old")
    with pytest.raises(RuntimeError):
        with atomic_output(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert target.read_text() == "old" and hidden(tmp_path) == []
    with pytest.raises(errors.OutputError, match="x.csv"):
        with atomic_output(target) as tmp:
            raise OSError(errno.ENOSPC, "No space left on device")
    with atomic_output(target) as tmp:
        tmp.write_text("new")
    assert target.read_text() == "new" and hidden(tmp_path) == []


# ---------------------------------------------------------------------- wrong results without an error
def test_position_blow_up_is_caught_with_its_substep_time(device):
    """A position sent to infinity (an infinite obstacle) with a finite velocity stops the run at the substep it
    happened, naming the butterfly and its species; a blow-up at the first substep of advance(12000) is at
    t = 1/12000 s, not 1 s (the end of the launch)."""
    from warpfly.species import PRESETS
    from warpfly.swarm import Swarm

    sw = Swarm([PRESETS["ageha"]], [0], [[0.0, 0.0, 100.0]], device=device, species_names=["big"])
    sw.set_bounds(0.0, [(0.0, 0.0, 0.0, 1.0e30)])  # the butterfly is inside: pushed out to 1e30 cm
    with pytest.raises(SimulationError, match=r"t = 0\.00008 s: butterfly 0 \(big\): its position .* left the bound"):
        sw.advance(12000)
    sw = Swarm([PRESETS["ageha"]], [0], [[0.0, 0.0, 100.0]], device=device)
    sw.advance(600)
    sw.state.vel.assign(np.array([[6000.0, 0.0, 0.0]], np.float32))
    with pytest.raises(SimulationError, match=r"t = 0\.05008 s: butterfly 0 \(Ageha.*speed"):
        sw.advance(12000)


def test_a_world_bounds_its_butterflies(tmp_path):
    """A butterfly far outside its world (4 diagonals) is a blow-up naming the scene's name for its species."""
    from warpfly.world import World

    world = World(load_scene_text(tmp_path))
    pos = world.swarm.state.pos.numpy()
    pos[1] = [1.0e4, 0.0, 50.0]
    world.swarm.state.pos.assign(pos)
    with pytest.raises(SimulationError, match=r"butterfly 1 \(ageha\): its position \[10000"):
        world.step_frame()


def test_start_positions_that_overflow_float32_are_refused():
    from warpfly.species import PRESETS
    from warpfly.swarm import Swarm

    with pytest.raises(ConfigError, match="pos: values must be finite"):
        Swarm([PRESETS["ageha"]], [0], [[1.0e39, 0.0, 0.0]])


def test_sidecar_is_strict_json(tmp_path):
    """The sidecar holds no NaN or Infinity (strict parsers reject them); what is not finite becomes null."""
    from warpfly import render
    from warpfly.io import strict_json

    def strict(text):
        return json.loads(text, parse_constant=lambda c: pytest.fail(f"non-strict JSON constant {c}"))

    assert strict(strict_json({"a": [1.0, float("nan")], "b": float("inf")})) == {"a": [1.0, None], "b": None}
    render.render_job(load_scene_text(tmp_path), tmp_path / "s.mp4", frames=2, quiet=True)
    assert strict((tmp_path / "s.json").read_text())["frames"] == 2


def test_butterflies_fewer_than_species(here):
    """`--butterflies 2` on a 1:2:2:2 mix: 2 butterflies of the largest shares (it failed with
    'population.mix.ageha = -1', a value the user never wrote)."""
    from warpfly.scene import scale_mix

    assert scale_mix({"ageha": 1, "monshiro": 2, "ruri_tateha": 2, "ichimonji_seseri": 2}, 2) == {
        "ageha": 0, "monshiro": 1, "ruri_tateha": 1, "ichimonji_seseri": 0}
    (here / "mix.toml").write_text(SCENE.replace("ageha = 2", "ageha = 1, monshiro = 2, ruri_tateha = 2, "
                                                                  "ichimonji_seseri = 2"))
    code, _, err = cli("render", "mix.toml", "--butterflies", "2", "--out", "m.mp4", "--frames", "2", "-q")
    assert code == 0, err
    assert json.loads((here / "m.json").read_text())["butterflies"] == 2


# ---------------------------------------------------------------------- tracebacks -> one line
@pytest.mark.parametrize("args, needles", [
    (["simulate", "--seconds", "inf"], ["--seconds", "finite"]),
    (["simulate", "--seconds", "nan"], ["--seconds", "finite"]),
    (["simulate", "--fps", "nan"], ["--fps", "finite"]),
    (["experiment", "table1", "--seconds", "nan"], ["--seconds", "finite"]),
    (["simulate", "--species", "ageha:99999999999999999999"], ["--species", "ageha"]),
    (["simulate", "--seed", "-1"], ["--seed", "-1"]),
    (["render", "base.toml", "--seed", "-1"], ["--seed", "-1"]),
    (["render", "base.toml", "--camera", "fixed", "--camera-position", "0", "0", "50", "--look-at", "0", "0", "50"],
     ["--camera-position 0 0 50", "--look-at 0 0 50", "at least 1 cm"]),
    (["render", "base.toml", "--camera-position", "nan", "0", "0"], ["--camera-position", "finite"]),
    (["render", "adir"], ["adir", "is a folder"]),
    (["render", "base.toml", "--width", "-320"], ["--width = -320"]),
    (["render", "base.toml", "--width", "641"], ["--width 641", "even"]),
    (["render", "base.toml", "--fps", "nan"], ["--fps", "finite"]),
])
def test_bad_options_are_one_line_errors(here, args, needles):
    """Each used to be a traceback (or, for --width, to blame the scene file for the option's value)."""
    (here / "adir").mkdir()
    code, _, err = cli(*args, "--out" if args[0] != "experiment" else "--plot",
                       "x.mp4" if args[0] == "render" else ("x.npz" if args[0] == "simulate" else "x.png"))
    assert code == 2, err
    one_line_error(code, err, *needles)
    assert not err.removeprefix("warpfly: error: ").startswith("base.toml")  # the option is blamed, not the file


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc")
@pytest.mark.parametrize("cmd, out", [("simulate", "/proc/x.npz"), ("render", "/proc/x.mp4")])
def test_unwritable_output_folder(here, cmd, out):
    code, _, err = cli(cmd, *(["base.toml"] if cmd == "render" else []), "--out", out, "-q")
    one_line_error(code, err, "--out", "/proc")
    assert code == 2


@pytest.mark.parametrize("edit, needles", [
    (lambda t: b"\xff" + t.encode(), ["not a text file in UTF-8"]),
    (lambda t: t.replace("[400.0, 400.0, 200.0]", "[nan, 400.0, 200.0]"), ["world.size_cm.0 = nan"]),
    (lambda t: t.replace("[400.0, 400.0, 200.0]", "[inf, 400.0, 200.0]"), ["world.size_cm.0 = inf"]),
    (lambda t: t.replace("[400.0, 400.0, 200.0]", "[1e-3, 400.0, 200.0]"), ["world.size_cm.0 = 0.001"]),
    (lambda t: t.replace("[400.0, 400.0, 200.0]", "[1e39, 400.0, 200.0]"), ["world.size_cm.0"]),
    (lambda t: t.replace("mix = { ageha = 2 }", "mix = { ageha = 2 }\nheight_cm = [nan, 100.0]"),
     ["population.height_cm.0 = nan"]),
    (lambda t: t.replace("count = 3", "count = 3\nheight_cm = [nan, 40.0]"), ["flowers.height_cm.0 = nan"]),
    (lambda t: t.replace("mix = { ageha = 2 }", "mix = { ageha = 2 }\nseed = -1"), ["population.seed = -1"]),
    (lambda t: t.replace("count = 3", "count = 3\nseed = -1"), ["flowers.seed = -1"]),
    (lambda t: t + "[camera]\nmode = 'fixed'\nposition_cm = [nan, 0.0, 0.0]\n", ["camera.position_cm.0 = nan"]),
    (lambda t: t + "[camera]\norbit_radius_cm = inf\n", ["camera.orbit_radius_cm = inf"]),
    # accepted silently before (exit 0, a nonsense video or trajectory)
    (lambda t: t.replace("[400.0, 400.0, 200.0]", "[1e30, 400.0, 200.0]"), ["world.size_cm.0"]),
    (lambda t: t.replace("mix = { ageha = 2 }", "mix = { ageha = 2 }\narea_cm = [50000.0, 50000.0]"),
     ["population.area_cm", "larger than the world"]),
    (lambda t: t.replace("mix = { ageha = 2 }", "mix = { ageha = 2 }\nheight_cm = [50.0, 900.0]"),
     ["population.height_cm", "above the world"]),
    (lambda t: t + "[behaviour]\nobstacles = [{ shape = 'sphere', center_cm = [nan, 0.0, 0.0], radius_cm = 5.0 }]\n",
     ["behaviour.obstacles.0.center_cm.0 = nan"]),
    (lambda t: t + "[behaviour]\nobstacles = [{ shape = 'sphere', center_cm = [9000.0, 0.0, 0.0], radius_cm = 5.0 }]\n",
     ["behaviour.obstacles.0.center_cm", "outside the world"]),
    (lambda t: t + "[behaviour]\nobstacles = [{ shape = 'sphere', center_cm = [0.0, 0.0, 0.0], radius_cm = inf }]\n",
     ["behaviour.obstacles.0.radius_cm = inf"]),
    (lambda t: t + "[behaviour]\nobstacles = [{ shape = 'sphere', center_cm = [0.0, 0.0, 0.0], radius_cm = 1e39 }]\n",
     ["behaviour.obstacles.0.radius_cm"]),
    (lambda t: t + "[behaviour]\nfeed_seconds = [nan, 1.0]\n", ["behaviour.feed_seconds.0 = nan"]),
    (lambda t: t + "[behaviour]\nfeed_seconds = [-5.0, -1.0]\n", ["feed_seconds"]),
    (lambda t: t.replace("count = 3", "count = true"), ["flowers.count = True"]),
    (lambda t: t.replace("ageha = 2", "mine = 2") + "[species.mine]\n" + MINE.replace("mass_g = 0.319", "mass_g = inf"),
     ["species.mine.mass_g = inf"]),
])
def test_bad_scenes_are_one_line_errors(here, edit, needles):
    """Each used to be a traceback, or (the second group) was accepted and gave a nonsense run."""
    text = edit(SCENE)
    (here / "bad.toml").write_bytes(text if isinstance(text, bytes) else text.encode())
    code, _, err = cli("render", "bad.toml", "--out", "x.mp4", "-q")
    one_line_error(code, err, "bad.toml", *needles)
    assert code == 2 and sorted(p.name for p in here.iterdir()) == ["bad.toml", "base.toml"]


@pytest.mark.parametrize("obstacle", ["radius_cm = inf", "radius_cm = 1e39"])
def test_an_infinite_obstacle_is_refused_by_simulate(here, obstacle):
    """An obstacle of infinite radius sent every position to infinity and `simulate` exited 0."""
    (here / "o.toml").write_text(SCENE + "[behaviour]\nobstacles = [{ shape = 'sphere', center_cm = [0.0, 0.0, 0.0], "
                                 f"{obstacle} }}]\n")
    code, _, err = cli("simulate", "--scene", "o.toml", "--seconds", "0.1", "--out", "t.npz", "-q")
    one_line_error(code, err, "behaviour.obstacles.0.radius_cm")
    assert code == 2 and not (here / "t.npz").exists()


# ---------------------------------------------------------------------- messages
def test_custom_species_blow_up_names_the_species(tmp_path):
    """A species of the scene's own without a common name is named by its scene name (it showed as 'species: 0')."""
    from warpfly.species import PRESETS
    from warpfly.world import World

    fields = PRESETS["monshiro"].model_dump(exclude_none=True)
    fields.pop("shape")
    fields["common_name"] = ""
    lines = "\n".join(f"{k} = {v!r}".replace("'", '"') for k, v in fields.items())
    loaded = load_scene_text(tmp_path, SCENE.replace("ageha = 2", "mine = 2") + "[species.mine]\n" + lines + "\n")
    world = World(loaded)
    world.swarm.state.vel.assign(np.full((2, 3), 1e4, np.float32))
    with pytest.raises(SimulationError, match=r"butterfly 0 \(mine\)"):
        world.step_frame()


def test_an_aborted_encoder_prints_nothing(tmp_path, capfd, caplog):
    """Aborting before any frame (an early error, Ctrl-C): no "No frames have been written" from the encoder."""
    from warpfly.video import FrameSink

    sink = FrameSink(tmp_path / "a.mp4", 64, 48, 30.0)
    sink.abort()
    time.sleep(0.2)
    out, err = capfd.readouterr()
    assert err == "" and out == "" and not [r for r in caplog.records if r.levelname == "WARNING"], (err, caplog.text)
    assert list(tmp_path.iterdir()) == []


def test_no_cuda_warning_on_a_cpu_run(tmp_path):
    """`warpfly simulate --device cpu -q` prints nothing, also on a machine without the CUDA driver (Warp's
    'Could not find or load the NVIDIA CUDA driver' used to be printed by every command)."""
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "simulate", "--seconds", "0.02", "--device", "cpu", "-q",
                        "--out", str(tmp_path / "t.npz")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0 and r.stderr == "" and r.stdout == "", r.stderr


# ---------------------------------------------------------------------- the outputs merged from main
@pytest.mark.parametrize("args, prefix", [
    (["simulate", "--seconds", "100000", "--out", "t.zarr"], "t.zarr"),
    (["simulate", "--scene", "base.toml", "--seconds", "100000", "--out", "t.npz"], "t"),
    (["export", "base.toml", "--seconds", "3000", "--out", "t.usd"], "t.usd"),
])
def test_sigterm_during_a_streamed_trajectory_or_export(here, args, prefix):
    """SIGTERM while a trajectory (.zarr, streamed .npz) or a USD export is written: exit 143, one line, nothing
    left beside base.toml (the hidden .NAME.XXXX.partial folders are removed). Each is tried at a few moments
    after the start: with .zarr the signal was lost about every other time and the run went on
    (warpfly.signals.check)."""
    if args[0] == "export":
        pytest.importorskip("pxr", reason="USD export is the [export] extra")
    for delay in (0.0, 0.3, 0.6):
        p = start(args + ["-q"], here)
        wait_for_hidden(here, p, prefix)
        time.sleep(delay)
        p.send_signal(signal.SIGTERM)
        try:
            _, err = p.communicate(timeout=60)
        except subprocess.TimeoutExpired:
            p.kill()
            p.communicate()
            raise AssertionError(f"still running 60 s after SIGTERM (sent {delay} s after the start)") from None
        assert p.returncode == 143 and "interrupted" in err and "Traceback" not in err, err
        assert sorted(x.name for x in here.iterdir()) == ["base.toml"]


def test_chunk_join_replaces_only_an_earlier_sequence(tmp_path):
    """render --chunks into a folder of an earlier warpfly sequence replaces it (it failed: the folder was
    rmdir'ed, which a non-empty one refuses); a folder that holds other files is left alone."""
    from warpfly.chunked import _join

    seq = tmp_path / "seq"
    seq.mkdir()
    for k in range(3):
        (seq / f"frame_{k:06d}.png").write_bytes(b"old")
    (seq / "render.json").write_text("{}")
    pieces = [{"pngs": [b"a", b"b"]}, {"pngs": [b"c"]}]
    _join(pieces, seq, "png", None)
    assert sorted(p.name for p in seq.iterdir()) == [f"frame_{k:06d}.png" for k in range(3)]
    assert (seq / "frame_000002.png").read_bytes() == b"c" and hidden(tmp_path) == []
    (seq / "holiday.jpg").write_text("x")
    with pytest.raises(errors.OutputError, match="other files"):
        _join(pieces, seq, "png", None)
    assert (seq / "holiday.jpg").read_text() == "x" and hidden(tmp_path) == []


def test_a_failed_segment_join_is_a_one_line_error_and_keeps_the_old_video(tmp_path):
    """Joining MP4 segments (render --checkpoint, --chunks) that ffmpeg cannot read: an OutputError (it was a
    RuntimeError, a traceback), the earlier video untouched, no temporary file."""
    from warpfly.render.resumable import concat_mp4

    (tmp_path / "o.mp4").write_bytes(b"old")
    (tmp_path / "seg.mp4").write_bytes(b"not an mp4")
    with pytest.raises(errors.OutputError, match="joining the segments of .*o.mp4.* failed"):
        concat_mp4([tmp_path / "seg.mp4"], tmp_path / "o.mp4")
    assert (tmp_path / "o.mp4").read_bytes() == b"old" and hidden(tmp_path) == []


def test_a_failed_folder_publish_puts_the_older_trajectory_back(tmp_path, monkeypatch):
    """Replacing a .zarr trajectory: if the new folder cannot be moved into place, the older one is back under its
    name (it stayed in a hidden .NAME.XXXX.old folder, then was removed)."""
    from warpfly import trajectory_writer

    old, new = tmp_path / "t.zarr", tmp_path / ".t.zarr.new.partial"
    old.mkdir()
    (old / "zarr.json").write_text("old")
    new.mkdir()

    def fail(*_a):
        raise errors.OutputError("disk full")

    monkeypatch.setattr(trajectory_writer, "publish", fail)
    with pytest.raises(errors.OutputError):
        trajectory_writer.publish_folder(new, old)
    assert (old / "zarr.json").read_text() == "old"
    assert hidden(tmp_path) == [new.name]  # the caller's temporary folder, which its abort() removes


def test_a_signal_right_after_a_temp_file_is_made_leaves_nothing(here, monkeypatch):
    """A signal landing after the hidden file exists but before its owner has its name (the full suite once left
    .t.XXXX.partial.mp4 after a SIGTERM sent the moment it appeared): the CLI sweeps every registered temp path."""
    from warpfly import io, video

    def interrupted(self, *_a):
        io.temp_file(self.path, ".partial.mp4")  # made, but never stored in self.tmp
        raise KeyboardInterrupt

    monkeypatch.setattr(video.FrameSink, "_start", interrupted)
    code, _, err = cli("render", "base.toml", "--out", "t.mp4", "--frames", "2", "-q")
    assert code == 130 and "interrupted" in err
    assert sorted(p.name for p in here.iterdir()) == ["base.toml"]
