"""The output-safety rules over every kind in warpfly.outputs' registry, through the command that writes it: a bad
location refused before any work, nothing of the user's clobbered, an interrupted write leaving nothing behind. A
kind added to the registry is covered here at once (its first suffix, or a folder name for a folder kind)."""

import os
from pathlib import Path

import pytest

from warpfly import outputs
from safety_cli import cli, here, hidden, one_line_error  # noqa: F401, F811 (here: a fixture)

# each command run small, the arguments before --out
RUN = {"render": ["render", "base.toml", "--frames", "2", "-q"],
       "simulate": ["simulate", "--scene", "base.toml", "--seconds", "0.05", "-q"],
       "export": ["export", "base.toml", "-q"]}
CASES = [pytest.param(k, c, id=f"{k.name}-{c}") for k in outputs.KINDS for c in k.commands]


def name_of(kind) -> str:
    return "out" + (kind.suffixes[0] if kind.suffixes else "")


@pytest.fixture
def no_work(monkeypatch):
    """A world being made (the first work of every writing command) fails the test."""
    from warpfly import world

    def started(*_a, **_k):
        raise AssertionError("work started before the output was refused")

    monkeypatch.setattr(world.World, "__init__", started)


def test_every_command_of_the_registry_is_run_here():
    assert {c for k in outputs.KINDS for c in k.commands} <= set(RUN)
    assert all(callable(k.check) for k in outputs.KINDS)


@pytest.mark.skipif(not os.path.isdir("/proc"), reason="needs /proc")
@pytest.mark.parametrize("kind, command", CASES)
def test_an_unwritable_folder_is_refused_before_any_work(here, no_work, kind, command):
    code, _, err = cli(*RUN[command], "--out", f"/proc/{name_of(kind)}")
    assert code == 2, err
    one_line_error(code, err, "--out", f"/proc/{name_of(kind)}", "'/proc'")


@pytest.mark.parametrize("kind, command", CASES)
def test_a_folder_of_the_users_is_never_clobbered(here, no_work, kind, command):
    mine = here / name_of(kind)
    mine.mkdir()
    (mine / "mine.txt").write_text("mine")
    code, _, err = cli(*RUN[command], "--out", mine.name)
    assert code == 2, err
    one_line_error(code, err, "--out", repr(mine.name))
    assert os.listdir(mine) == ["mine.txt"] and (mine / "mine.txt").read_text() == "mine" and hidden(here) == []


@pytest.mark.parametrize("kind, command", [c for c in CASES if c.values[0].folder])
def test_a_file_of_the_users_is_not_replaced_by_a_folder(here, no_work, kind, command):
    (here / name_of(kind)).write_text("mine")
    code, _, err = cli(*RUN[command], "--out", name_of(kind))
    assert code == 2, err
    one_line_error(code, err, "--out", repr(name_of(kind)))
    assert (here / name_of(kind)).read_text() == "mine" and hidden(here) == []


@pytest.mark.parametrize("command", sorted(RUN))
def test_an_unknown_suffix_names_every_suffix_the_command_writes(here, no_work, command):
    code, _, err = cli(*RUN[command], "--out", "out.xyz")
    assert code == 2, err
    written = [s for k in outputs.KINDS if command in k.commands for s in k.suffixes]
    one_line_error(code, err, "--out", "'out.xyz'", *written)


@pytest.mark.parametrize("kind, command", CASES)
def test_an_interrupted_write_leaves_nothing_and_keeps_the_old_file(here, monkeypatch, kind, command):
    """Ctrl-C the moment the finished output (or anything named after it) would be moved into place: exit 130,
    no output, no hidden temporary file, an earlier file under the name untouched."""
    if not kind.folder:
        (here / name_of(kind)).write_bytes(b"old")
    real = {"replace": os.replace, "rename": os.rename}

    def interrupted(op):
        def move(src, dst, *a, **k):
            dst = Path(dst).absolute()
            if dst.parent == here and dst.name.startswith("out"):
                raise KeyboardInterrupt
            return real[op](src, dst, *a, **k)
        return move

    with monkeypatch.context() as m:
        for op in real:
            m.setattr(os, op, interrupted(op))
        code, _, err = cli(*RUN[command], "--out", name_of(kind))
    assert code == 130 and "interrupted" in err, err
    left = sorted(p.name for p in here.iterdir())
    assert left == (["base.toml"] if kind.folder else ["base.toml", name_of(kind)]), left
    if not kind.folder:
        assert (here / name_of(kind)).read_bytes() == b"old"


def test_the_one_joiner_renumbers_png_segments_in_order_and_leaves_nothing_on_a_failure(tmp_path):
    """video.join_segments (render --checkpoint's and --chunks' joiner): segment frames renumbered in segment
    order, byte for byte, other files left behind; refused over a folder of the user's, with no hidden folder and every segment's
    frames back in place (a resume joins them again)."""
    from warpfly.errors import OutputError
    from warpfly.video import join_segments

    segs = [tmp_path / "parts" / f"s{i}" for i in range(2)]
    for i, seg in enumerate(segs):
        seg.mkdir(parents=True)
        for k in range(2 + i):
            (seg / f"frame_{k:06d}.png").write_bytes(f"seg{i}-frame{k}".encode())
        (seg / "render.json").write_text("{}")
    want = [f"seg{i}-frame{k}".encode() for i in range(2) for k in range(2 + i)]
    mine = tmp_path / "mine"
    mine.mkdir()
    (mine / "holiday.jpg").write_text("x")
    with pytest.raises(OutputError, match="holds other files"):
        join_segments(segs, mine, "png")
    assert os.listdir(mine) == ["holiday.jpg"] and hidden(tmp_path) == []
    assert [(s / f"frame_{k:06d}.png").read_bytes() for i, s in enumerate(segs) for k in range(2 + i)] == want
    join_segments(segs, tmp_path / "clip", "png")
    assert sorted(os.listdir(tmp_path / "clip")) == [f"frame_{k:06d}.png" for k in range(5)]
    assert [(tmp_path / "clip" / f"frame_{k:06d}.png").read_bytes() for k in range(5)] == want
    assert hidden(tmp_path) == [] and all((s / "render.json").exists() for s in segs)


def test_the_one_joiner_joins_mp4_segments_with_every_frame(tmp_path):
    import numpy as np

    from warpfly.video import FrameSink, join_segments, mp4_frames, probe

    segs = []
    for i, n in enumerate((2, 3)):
        sink = FrameSink(tmp_path / f"seg{i}.mp4", 64, 48, 30.0)
        for k in range(n):
            sink.write(np.full((48, 64, 3), 40 * (i * 3 + k), np.uint8))
        segs.append(sink.commit())
    join_segments(segs, tmp_path / "clip.mp4", "mp4")
    assert mp4_frames(tmp_path / "clip.mp4") == 5 and probe(tmp_path / "clip.mp4")["frames"] == 5
    assert hidden(tmp_path) == []
