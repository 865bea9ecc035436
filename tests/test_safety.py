"""Output safety (issue 15): a user's files are never deleted or replaced by an incomplete output, a failed write
or a signal leaves nothing behind, a blow-up of the positions is caught, and the messages name what the user
wrote. Each test reproduces one reported case (it failed before the fix). Signals:
tests/test_safety_signals.py; messages: tests/test_safety_messages.py; what they share: tests/safety_cli.py."""

import errno
import json
import os
import subprocess

import numpy as np
import pytest

from warpfly import errors
from warpfly.errors import ConfigError, SimulationError
from warpfly.scene import load_scene
from safety_cli import SCENE, cli, here, hidden, load_scene_text, one_line_error  # noqa: F401, F811 (here: a fixture)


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



# ---------------------------------------------------------------------- the outputs merged from main

def test_chunk_join_replaces_only_an_earlier_sequence(tmp_path):
    """render --chunks into a folder of an earlier warpfly sequence replaces it (it failed: the folder was
    rmdir'ed, which a non-empty one refuses); a folder that holds other files is left alone."""
    from warpfly import outputs
    from warpfly.chunked import _join

    seq = tmp_path / "seq"
    seq.mkdir()
    for k in range(3):
        (seq / f"frame_{k:06d}.png").write_bytes(b"old")
    (seq / "render.json").write_text("{}")
    pieces = [{"files": {"frame_000000.png": b"a", "frame_000001.png": b"b"}}, {"files": {"frame_000000.png": b"c"}}]
    _join(pieces, outputs.sink(seq, "render"))
    assert sorted(p.name for p in seq.iterdir()) == [f"frame_{k:06d}.png" for k in range(3)]
    assert (seq / "frame_000002.png").read_bytes() == b"c" and hidden(tmp_path) == []
    sink = outputs.sink(seq, "render")  # (checked when the render starts; the folder changes during it)
    (seq / "holiday.jpg").write_text("x")
    with pytest.raises(errors.OutputError, match="other files"):
        _join(pieces, sink)
    assert (seq / "holiday.jpg").read_text() == "x" and hidden(tmp_path) == []


def test_a_failed_segment_join_is_a_one_line_error_and_keeps_the_old_video(tmp_path):
    """Joining MP4 segments (render --checkpoint, --chunks) that ffmpeg cannot read: an OutputError (it was a
    RuntimeError, a traceback), the earlier video untouched, no temporary file."""
    from warpfly.video import concat_mp4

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
