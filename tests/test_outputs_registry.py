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


# ---------------------------------------------------------------------- every registered sink, through the protocol
def _frames(path, _world):
    import numpy as np

    sink = outputs.sink(path, "render", width=64, height=48, fps=30.0)
    return sink, [(np.full((48, 64, 3), 60 * k, np.uint8),) for k in range(3)]


def _trajectory(path, _world):
    import numpy as np

    fields = {"x_cm": ("f4", (3,), "cm", "a position")}
    sink = outputs.sink(path, "simulate", n=4, frames=3, fields=fields)
    return sink, [({"x_cm": np.full((4, 3), k, np.float32)}, 0.1 * k) for k in range(3)]


def _usd(path, world):
    sink = outputs.sink(path, "export", loaded=world.loaded, world=world, frames=2)
    return sink, [(0,), (1,)]


def _glb(path, _world):
    return outputs.sink(path, "export"), [(b"glTF",), (b"-rest",)]


MAKERS = {"mp4": _frames, "png": _frames, "zarr": _trajectory, "npz": _trajectory, "usd": _usd, "glb": _glb}
KIND_NAMES = [k.name for k in outputs.KINDS]


@pytest.fixture(scope="module")
def world(tmp_path_factory):
    """The small scene's world (the USD sink authors its stage from one)."""
    from safety_cli import load_scene_text
    from warpfly.world import World

    return World(load_scene_text(tmp_path_factory.mktemp("scene")))


def made(kind_name, tmp_path, world):
    """A sink of the kind (its first suffix, or a folder name), the items it is written, and its output path."""
    kind = next(k for k in outputs.KINDS if k.name == kind_name)
    path = tmp_path / name_of(kind)
    sink, items = MAKERS[kind_name](path, world)
    return sink, items, path


def old_output(kind_name, path):
    """What the user had under the name before: a file of theirs, or for a folder kind the one kind of folder
    warpfly replaces (an earlier PNG sequence; an earlier trajectory); its bytes, to compare after."""
    if kind_name == "png":
        path.mkdir()
        (path / "frame_000000.png").write_bytes(b"old")
    elif kind_name == "zarr":
        path.mkdir()
        (path / "zarr.json").write_text('{"attributes": {"format": "warpfly-trajectory"}, "old": 1}')
    else:
        path.write_bytes(b"old")
    return snapshot(path)


def snapshot(path):
    if path.is_dir():
        return {p.relative_to(path).as_posix(): p.read_bytes() for p in sorted(path.rglob("*")) if p.is_file()}
    return path.read_bytes() if path.exists() else None


def test_every_registered_kind_has_a_sink_following_the_protocol(tmp_path, world):
    """Each kind of the registry makes a warpfly.sinks.Sink of its own name, without writing anything."""
    from warpfly.sinks import Sink

    assert set(MAKERS) == set(KIND_NAMES)
    for name in KIND_NAMES:
        sink, _, path = made(name, tmp_path, world)
        assert isinstance(sink, Sink) and sink.kind == name and sink.path == path
        assert list(tmp_path.iterdir()) == [], name


@pytest.mark.parametrize("kind_name", KIND_NAMES)
def test_an_aborted_sink_leaves_nothing_and_the_old_output_untouched(tmp_path, world, kind_name):
    sink, items, path = made(kind_name, tmp_path, world)
    before = old_output(kind_name, path)
    sink.open()
    for item in items:
        sink.write(*item)
    assert hidden(tmp_path) != [], "the sink writes beside its output, under a hidden name"
    sink.abort()
    sink.abort()  # (again: a no-op)
    assert hidden(tmp_path) == [] and snapshot(path) == before and sorted(os.listdir(tmp_path)) == [path.name]


@pytest.mark.parametrize("kind_name", KIND_NAMES)
def test_a_commit_replaces_the_old_output_in_one_move(tmp_path, world, monkeypatch, kind_name):
    """Until the commit the old output is whole under its name; the new one arrives by one move onto the name
    (before which the old one was still whole), and nothing hidden stays."""
    sink, items, path = made(kind_name, tmp_path, world)
    before = old_output(kind_name, path)
    moves = []
    real = {"replace": os.replace, "rename": os.rename}

    def watched(op):
        def move(src, dst, *a, **k):
            if Path(dst).absolute() == path.absolute():
                moves.append(snapshot(path) if path.exists() else "moved aside")
            return real[op](src, dst, *a, **k)
        return move

    for op in real:
        monkeypatch.setattr(os, op, watched(op))
    with sink:
        for item in items:
            sink.write(*item)
            assert snapshot(path) == before
        sink.commit()
    assert len(moves) == 1 and moves[0] in (before, "moved aside"), moves
    assert snapshot(path) != before and hidden(tmp_path) == []


@pytest.mark.parametrize("kind_name", KIND_NAMES)
def test_a_failed_commit_keeps_the_old_output_and_leaves_nothing(tmp_path, world, monkeypatch, kind_name):
    """The move into place fails (a full disk, a signal): inside ``with sink`` the error goes on, the old output
    is whole under its name and nothing hidden stays. (Only the first move onto the name fails: putting an old
    folder back is a move onto it too.)"""
    sink, items, path = made(kind_name, tmp_path, world)
    before = old_output(kind_name, path)
    real = {"replace": os.replace, "rename": os.rename}
    failed = []

    def failing(op):
        def move(src, dst, *a, **k):
            if Path(dst).absolute() == path.absolute() and not failed:
                failed.append(src)
                raise KeyboardInterrupt
            return real[op](src, dst, *a, **k)
        return move

    for op in real:
        monkeypatch.setattr(os, op, failing(op))
    with pytest.raises(KeyboardInterrupt):
        with sink:
            for item in items:
                sink.write(*item)
            sink.commit()
    monkeypatch.undo()
    assert failed and snapshot(path) == before and hidden(tmp_path) == [], hidden(tmp_path)


def test_a_segment_is_named_by_its_kind_and_recognised_by_it():
    """A segment of an MP4 is a .mp4, of a PNG sequence a folder (no suffix), and a name is of a kind only by its
    suffix: a .txt or a .zarr is no segment of an MP4 or a PNG sequence (a checkpoint naming one is refused)."""
    assert outputs.segment_suffix("mp4") == ".mp4" and outputs.segment_suffix("png") == ""
    assert outputs.is_kind("segment_0000.mp4", "mp4") and outputs.is_kind("segment_0000", "png")
    for name in ("segment_0000.txt", "segment_0000.zarr", "segment_0000.mp4"):
        assert not outputs.is_kind(name, "png"), name
    assert not outputs.is_kind("segment_0000.txt", "mp4") and not outputs.is_kind("segment_0000", "mp4")
