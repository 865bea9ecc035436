"""Property-based tests (hypothesis): scene files and option sets mutated from the shipped scene, valid and
invalid. Every one either loads (every number in it finite, everything inside its world) or is refused with a
ConfigError naming the file and a field; every run of the CLI either succeeds or exits 2 with one line, never
prints a traceback, never leaves a file behind and never touches an existing output unless it succeeded.

Budget (tests/fuzzing.py): a fixed, derandomised example count in CI (seconds); ``WARPFLY_FUZZ=long python -m
pytest -q tests/test_fuzz.py`` runs a random, much longer one by hand (see docs/reliability.md). Damaged
checkpoints and trajectories are tests/test_fuzz_damage.py.
"""

import copy
import json
import math
import os
import re
import tomllib
from importlib import resources

import pytest
from click.testing import CliRunner
from hypothesis import event, given
from hypothesis import strategies as st

from warpfly.cli import main
from warpfly.errors import ConfigError
from warpfly.scene import parse_scene, scale_mix

from fuzzing import budget


# ---------------------------------------------------------------------- scenes as data, and back to TOML
def toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        return "nan" if math.isnan(v) else ("inf" if v == math.inf else "-inf" if v == -math.inf else repr(v))
    if isinstance(v, str):  # a TOML basic string: JSON's escapes, but no surrogate pairs and DEL escaped
        return json.dumps(v, ensure_ascii=False).replace("\x7f", "\\u007f")
    if isinstance(v, list):
        return "[" + ", ".join(toml_value(x) for x in v) + "]"
    return "{ " + ", ".join(f"{json.dumps(str(k))} = {toml_value(x)}" for k, x in v.items()) + " }"


def to_toml(data: dict) -> str:
    """A scene dict as TOML: top-level values, then one [table] per table (tables inside it inline)."""
    lines = [f"{json.dumps(k)} = {toml_value(v)}" for k, v in data.items() if not isinstance(v, dict)]
    for k, v in data.items():
        if isinstance(v, dict):
            lines.append(f"[{json.dumps(k)}]")
            lines += [f"{json.dumps(str(kk))} = {toml_value(vv)}" for kk, vv in v.items()]
    return "\n".join(lines) + "\n"


def meadow() -> dict:
    """The shipped scene, with the optional tables filled in too (a custom species, an explicit flower, the
    camera and render fields), so that mutations reach every part of the schema."""
    from warpfly.species import PRESETS

    data = tomllib.loads(resources.files("warpfly.scenes").joinpath("meadow.toml").read_text(encoding="utf-8"))
    mine = PRESETS["monshiro"].model_dump(exclude_none=True)
    mine["shape"] = dict(mine["shape"])
    data["species"] = {"mine": mine}
    data["population"]["mix"]["mine"] = 5
    data["flowers"]["explicit"] = [{"kind": "daisy", "position_cm": [10.0, 20.0], "height_cm": 30.0, "capacity": 2}]
    data["camera"] |= {"mode": "orbit", "position_cm": [0.0, -300.0, 150.0], "follow_index": 0, "follow_distance_cm": 40.0}
    data["behaviour"]["waypoints"] = 8
    return data


def small(data: dict) -> dict:
    """The same scene, cheap to run: 4 butterflies, 3 flowers, a 64x48 frame."""
    d = copy.deepcopy(data)
    d["population"]["mix"] = {"ageha": 1, "monshiro": 1, "mine": 2}
    d["flowers"]["count"] = 3
    d["render"] |= {"width": 64, "height": 48, "samples": 0}
    return d


def paths(node, prefix=()):
    yield prefix
    if isinstance(node, dict):
        for k, v in node.items():
            yield from paths(v, (*prefix, k))
    elif isinstance(node, list):
        for i, v in enumerate(node):
            yield from paths(v, (*prefix, i))


SPECIAL_FLOATS = [math.nan, math.inf, -math.inf, 0.0, -0.0, -1.0, 1e-3, 0.5, 1.0, 2.0, 45.0, 100.0, 1e6, 1e13, 1e39,
                  5e-324]
SPECIAL_INTS = [-1, 0, 1, 2, 3, 7, 2**31, 10**8 + 1, 10**20]
KEYS = st.text("abcdefghijklmnopqrstuvwxyz_", min_size=1, max_size=8)
SCALARS = st.one_of(st.sampled_from(SPECIAL_FLOATS), st.floats(), st.sampled_from(SPECIAL_INTS), st.integers(),
                    st.booleans(), st.text(max_size=6))
VALUES = st.one_of(SCALARS, st.lists(SCALARS, max_size=4), st.dictionaries(KEYS, SCALARS, max_size=2))
# for scenes that are run: no large valid count or tiny fps (a run must stay cheap), invalid values all kinds
RUN_FLOATS = [math.nan, math.inf, -math.inf, -1.0, 0.0, 0.5, 2.0, 30.0, 100.0, 1e13, 1e39]
RUN_INTS = [-1, 0, 1, 2, 3, 10**20]
RUN_SCALARS = st.one_of(st.sampled_from(RUN_FLOATS), st.sampled_from(RUN_INTS), st.booleans(), st.text(max_size=4))
RUN_VALUES = st.one_of(RUN_SCALARS, st.lists(RUN_SCALARS, max_size=4))


@st.composite
def mutated(draw, base: dict, values=VALUES, max_edits: int = 3, min_edits: int = 1) -> dict:
    """``base`` with min_edits..max_edits edits: a value replaced (by any kind of value), a number scaled a
    little (mostly still valid), a key removed, or a key added."""
    data = copy.deepcopy(base)
    for _ in range(draw(st.integers(min_edits, max_edits))):
        where = draw(st.sampled_from([p for p in paths(data) if p]))
        *up, leaf = where
        parent = data
        for k in up:
            parent = parent[k]
        op = draw(st.sampled_from(["set", "set", "scale", "scale", "drop", "add"]))
        value = parent[leaf]
        if op == "scale" and isinstance(value, (int, float)) and not isinstance(value, bool):
            k = draw(st.sampled_from([0.5, 0.9, 1.1, 1.5, 2.0]))
            parent[leaf] = type(value)(value * k) if isinstance(value, float) else max(0, round(value * k))
        elif op in ("set", "scale"):
            parent[leaf] = draw(values)
        elif op == "drop":
            del parent[leaf]
        elif isinstance(parent, dict):
            parent[draw(KEYS)] = draw(values)
    return data


def finite(x) -> bool:
    if isinstance(x, float):
        return math.isfinite(x)
    if isinstance(x, dict):
        return all(finite(v) for v in x.values())
    if isinstance(x, (list, tuple)):
        return all(finite(v) for v in x)
    return True


FIELD = re.compile(r"^fuzz\.toml: (\[[a-z_.]+\]|[a-z_]+|not valid TOML)")  # a field, or a table as [name]


# ---------------------------------------------------------------------- scenes: validation
@budget(ci=300, long=20000)
@given(mutated(meadow()))
def test_a_mutated_scene_loads_sane_or_is_refused_naming_a_field(data):
    """Refused: a ConfigError that names the file and a field, one error per line. Loaded: every number finite,
    the flowers and the start area inside the world, the population and heights as validated."""
    try:
        loaded = parse_scene(to_toml(data), "fuzz.toml")
    except ConfigError as err:
        for line in str(err).splitlines():
            assert FIELD.match(line), line
        event("refused")
        return
    event("loaded")
    sc = loaded.scene
    assert finite(sc.model_dump())
    sx, sy, sz = sc.world.size_cm
    fl = loaded.flowers
    assert (abs(fl["xy"][:, 0]) <= sx / 2 + 1e-9).all() and (abs(fl["xy"][:, 1]) <= sy / 2 + 1e-9).all()
    assert (fl["height"] < sz).all() and sum(sc.population.mix.values()) >= 1
    area = sc.population.area_cm
    assert area is None or (area[0] <= sx and area[1] <= sy)
    assert sc.population.height_cm[1] <= sz and loaded.species


# ---------------------------------------------------------------------- the command line: runs
def run(args, folder):
    """(exit code, stderr) of `warpfly ARGS` in this process, in ``folder``; an exception is a traceback."""
    cwd = os.getcwd()
    os.chdir(folder)
    try:
        r = CliRunner().invoke(main, args)
    finally:
        os.chdir(cwd)
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"warpfly {' '.join(args)}: traceback {r.exception!r}") from r.exception
    return r.exit_code, r.stderr


OPTIONS = {  # render options with values valid (listed twice: drawn more often) and invalid
    "--width": st.sampled_from(["48", "48", "64", "64", "63", "0", "-320", "nan", "100000", "x"]),
    "--height": st.sampled_from(["32", "32", "48", "48", "47", "-1", "inf"]),
    "--fps": st.sampled_from(["12", "12", "30", "30", "0", "-5", "nan", "inf", "1e9"]),
    "--seed": st.sampled_from(["0", "0", "9", "9", "-1", "99999999999999999999", "2147483648"]),
    "--samples": st.sampled_from(["0", "0", "2", "2", "3"]),
    "--far": st.sampled_from(["instanced", "merged", "splat", "auto", "far"]),
    "--camera": st.sampled_from(["fixed", "fixed", "orbit", "orbit", "follow", "drone"]),
    "--camera-position": st.sampled_from(["0 -150 80", "0 -150 80", "0 0 50", "nan 0 0", "1e39 0 0", "0 0"]),
    "--look-at": st.sampled_from(["0 0 50", "0 0 60", "0 0 60", "inf 0 0"]),
    "--follow": st.sampled_from(["0", "0", "3", "3", "4", "-1"]),
    "--butterflies": st.sampled_from(["1", "2", "2", "5", "5", "0", "-3"]),
}


@st.composite
def option_set(draw) -> list[str]:
    chosen = draw(st.lists(st.sampled_from(sorted(OPTIONS)), unique=True, max_size=3))
    args = []
    for name in chosen:
        args += [name, *draw(OPTIONS[name]).split()]
    return args


def check_outcome(code, err, folder, before: dict, outputs: tuple[str, ...]):
    """Exit 0, or 2 with one 'warpfly: error:' line; nothing but the scene and the outputs in the folder, and
    the outputs as they were unless the run succeeded."""
    assert code in (0, 2), (code, err)
    event(f"exit {code}" + (": " + err.removeprefix("warpfly: error: ").split(":")[0][:40] if code else ""))
    if code == 2:
        lines = [ln for ln in err.splitlines() if ln.strip()]
        assert len(lines) == 1 and lines[0].startswith("warpfly: error: "), err
    names = sorted(p.name for p in folder.iterdir())
    assert names == sorted(["fuzz.toml", *before]), names  # no temporary file, nothing else
    for name, content in before.items():
        if code != 0:
            assert (folder / name).read_bytes() == content, name
        else:
            assert (folder / name).read_bytes() != content, name


@budget(ci=20, long=400)
@given(scene=mutated(small(meadow()), values=RUN_VALUES, max_edits=1, min_edits=0), options=option_set())
def test_a_fuzzed_render_succeeds_or_exits_2_and_leaves_the_old_output(tmp_path_factory, scene, options):
    from warpfly.video import mp4_frames

    folder = tmp_path_factory.mktemp("render")
    (folder / "fuzz.toml").write_text(to_toml(scene))
    # an MP4 comes with its sidecar and its poster frame (issue 17): all three are the old output until a success
    before = {"out.mp4": b"old video", "out.json": b'{"old": 1}', "out.png": b"old poster"}
    for name, content in before.items():
        (folder / name).write_bytes(content)
    code, err = run(["render", "fuzz.toml", "--out", "out.mp4", "--frames", "2", "-q", *options], folder)
    check_outcome(code, err, folder, before, ("out.mp4", "out.json", "out.png"))
    if code == 0:
        assert mp4_frames(folder / "out.mp4") == 2
        json.loads((folder / "out.json").read_text(), parse_constant=lambda c: pytest.fail(c))
        assert (folder / "out.png").read_bytes().startswith(b"\x89PNG\r\n\x1a\n")


@budget(ci=12, long=400)
@given(scene=mutated(small(meadow()), values=RUN_VALUES, max_edits=1, min_edits=0),
       seconds=st.sampled_from(["0.05", "0.05", "0.05", "0", "-1", "nan", "inf"]),
       fps=st.sampled_from(["30", "30", "30", "0", "1e5", "nan"]))
def test_a_fuzzed_simulation_succeeds_or_exits_2(tmp_path_factory, scene, seconds, fps):
    import numpy as np

    folder = tmp_path_factory.mktemp("sim")
    (folder / "fuzz.toml").write_text(to_toml(scene))
    before = {"t.npz": b"old trajectory"}
    (folder / "t.npz").write_bytes(before["t.npz"])
    code, err = run(["simulate", "--scene", "fuzz.toml", "--seconds", seconds, "--fps", fps, "--out", "t.npz", "-q"],
                    folder)
    check_outcome(code, err, folder, before, ("t.npz",))
    if code == 0:
        from warpfly.trajectory import open_trajectory

        with open_trajectory(folder / "t.npz") as t:
            assert np.isfinite(t.array("pos_cm")).all() and np.isfinite(t.array("vel_cm_s")).all()


# ---------------------------------------------------------------------- small properties
@budget(ci=300, long=20000)
@given(st.dictionaries(KEYS, st.integers(0, 10**8), min_size=1, max_size=6).filter(lambda m: sum(m.values()) > 0),
       st.integers(1, 10**8))
def test_scale_mix_gives_exactly_n_never_negative(mix, n):
    out = scale_mix(mix, n)
    assert sum(out.values()) == n and min(out.values()) >= 0 and list(out) == list(mix)
    total = sum(mix.values())
    assert all(abs(out[k] - v * n / total) < 1 for k, v in mix.items())


@budget(ci=150, long=5000)
@given(st.binary(max_size=600))
def test_mp4_reader_refuses_garbage_with_a_value_error(data):
    """Whatever bytes a broken encode left, the check reads them without crashing: ValueError or a count."""
    import tempfile
    from pathlib import Path

    from warpfly.video import mp4_frames

    with tempfile.TemporaryDirectory() as d:
        p = Path(d) / "x.mp4"
        p.write_bytes(data)
        try:
            assert mp4_frames(p) >= 0
        except ValueError:
            pass


@budget(ci=100, long=2000)
@given(st.lists(st.sampled_from(["frame_000000.png", "frame_000001.png", "render.json", "holiday.jpg", ".hidden",
                                 "frame_1.png", "sub/"]), unique=True, max_size=4))
def test_png_folder_accepted_only_if_empty_or_ours(tmp_path_factory, names):
    from warpfly.io import check_png_folder

    folder = tmp_path_factory.mktemp("png") / "seq"
    folder.mkdir()
    for n in names:
        (folder / n.rstrip("/")).mkdir() if n.endswith("/") else (folder / n).write_text("x")
    ours = all(n in ("frame_000000.png", "frame_000001.png", "render.json") for n in names)
    try:
        check_png_folder(folder)
        assert ours, names
    except ConfigError as err:
        assert not ours and "holds other files" in str(err), (names, err)
    assert sorted(p.name for p in folder.iterdir()) == sorted(n.rstrip("/") for n in names)
