"""The first ten minutes of a new user (issue 32): a quiet library, progress in logs, a fast start (what the
commands import before any work), helpful errors (did you mean), and docs that agree with what CI does."""

import os
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

# the docs/api.md path, printing nothing itself: whatever comes out is warpfly's or Warp's
SILENT_PROGRAM = """
import warpfly
from warpfly.scene import load_scene
from warpfly.world import World
from warpfly.species import PRESETS
from warpfly.swarm import Swarm

loaded = load_scene("meadow", {"population": {"mix": {"ageha": 2, "monshiro": 1}}, "flowers": {"count": 3},
                               "render": {"width": 64, "height": 48, "seconds": 0.2, "samples": 0}})
world = World(loaded, device="cpu")
world.advance_to(2)
world.swarm.snapshot()
sw = Swarm([PRESETS["ageha"]], [0], [[0, 0, 100]], device="cpu")
sw.advance(120)
from warpfly.record import SceneRun, record
record(SceneRun.from_scene(loaded, device="cpu"), "run.zarr", 3)
warpfly.open_trajectory("run.zarr")["pos_cm"][1]
from warpfly.render import render_job
render_job(loaded, "clip.mp4", frames=3, quiet=True)
"""


def _python(code: str, cwd, **env):
    environ = {k: v for k, v in os.environ.items() if k != "WARPFLY_VERBOSE"} | env
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=600, cwd=cwd,
                          env=environ)


def test_the_library_prints_nothing(tmp_path):
    """Importing warpfly, stepping worlds and swarms, recording and rendering: no Warp banner, no "Module ...
    load" line, no CUDA driver warning on a machine without one (the CLI's quiet, in the library too)."""
    res = _python(SILENT_PROGRAM, tmp_path)
    assert res.returncode == 0, res.stderr
    assert res.stdout == "" and res.stderr == "", (res.stdout + res.stderr)[:2000]


def test_verbose_lets_warps_messages_through(tmp_path):
    step = ("from warpfly.species import PRESETS\nfrom warpfly.swarm import Swarm\n"
            "Swarm([PRESETS['ageha']], [0], [[0, 0, 100]], device='cpu').advance(12)\n")
    for how, code, env in (("warpfly.verbose(True)", "import warpfly\nwarpfly.verbose(True)\n" + step, {}),
                           ("WARPFLY_VERBOSE=1", step, {"WARPFLY_VERBOSE": "1"})):
        res = _python(code, tmp_path, **env)
        assert res.returncode == 0, res.stderr
        out = res.stdout + res.stderr
        assert "Warp " in out and "initialized" in out, (how, out)
        assert re.search(r"Module warpfly\.kernels\.\S+ \S+ load on device 'cpu'", out), (how, out)
    # and back: verbose(False) after verbose(True), before Warp starts
    res = _python("import warpfly\nwarpfly.verbose(True)\nwarpfly.verbose(False)\n" + step, tmp_path)
    assert res.stdout + res.stderr == "", res.stdout + res.stderr


class _Clock:
    """A fake time.perf_counter: ``now`` is set by the test."""

    def __init__(self):
        self.now = 0.0

    def __call__(self):
        return self.now


T0 = 1000.0  # the fake clock's start (perf_counter's zero is arbitrary: never 0 here, so a sum shows)


def _progress_run(monkeypatch, total, startup_s, frame_s, every="5"):
    """A Progress fed ``total`` updates, the first after ``startup_s``, then one per ``frame_s``; what it said."""
    import io

    from warpfly import progress

    clock = _Clock()
    clock.now = T0
    monkeypatch.setattr(progress.time, "perf_counter", clock)
    monkeypatch.setenv("WARPFLY_PROGRESS_S", every)
    out = io.StringIO()  # not a terminal, as a log
    with progress.Progress(total, desc="warpfly render", stream=out) as bar:
        clock.now = T0 + startup_s
        bar.update(1)
        for _ in range(total - 1):
            clock.now += frame_s
            bar.update(1)
    return out.getvalue().splitlines(), bar


def test_progress_in_a_log_is_a_line_every_few_seconds(monkeypatch):
    """Not a terminal (CI, nohup, a pipe): a plain line every 5 s with frame k/N, the pace and the time left, and
    a run that its first frames say passes a minute says so (issue 32: 225 s said nothing)."""
    lines, bar = _progress_run(monkeypatch, total=100, startup_s=18.0, frame_s=2.0)
    frames = [ln for ln in lines if re.fullmatch(r"warpfly render: frame \d+/100 \(\d+ %\).*", ln)]
    # 18 s of start-up, then 2 s a frame: a line at frames 1, 4, 7, ... (every 6 s, the first update >= 5 s on)
    assert 25 <= len(frames) <= 40, lines
    assert "frame 4/100 (4 %), 0.5 frame/s, about 3 min 12 s left" in " | ".join(lines)
    # the estimate: the pace of frames 2-4 (0.5 frame/s, the 18 s of start-up left out), the run in all
    announce = [ln for ln in lines if "measured on this machine" in ln]
    assert announce == ["warpfly render: 100 frames at 0.5 frame/s (measured on this machine over frames 2-4) take "
                        "about 3 min 36 s in all, 3 min 12 s from now"], lines
    assert lines.index(announce[0]) < 3
    assert lines[-1] == "warpfly render: 100 frames in 3 min 36 s"
    assert bar.startup_s == 18.0 and bar.estimate_s == 216.0


def test_a_short_run_is_not_announced(monkeypatch):
    lines, bar = _progress_run(monkeypatch, total=20, startup_s=3.0, frame_s=1.0)
    assert not [ln for ln in lines if "measured" in ln], lines
    assert bar.estimate_s == 22.0
    # a line per update with WARPFLY_PROGRESS_S=0
    lines, _ = _progress_run(monkeypatch, total=5, startup_s=1.0, frame_s=1.0, every="0")
    assert [ln.split(" (")[0] for ln in lines[:4]] == [f"warpfly render: frame {k}/5" for k in range(1, 5)]


def _cli(*args, cwd, **env):
    environ = {k: v for k, v in os.environ.items() if k != "WARPFLY_VERBOSE"} | env
    return subprocess.run([sys.executable, "-m", "warpfly.cli", *args], capture_output=True, text=True, timeout=600,
                          cwd=cwd, env=environ)


def test_commands_report_progress_in_a_log_and_the_sidecar_its_times(tmp_path):
    """simulate and render with stderr a pipe: progress lines; render's sidecar: wall time and start-up."""
    import json

    res = _cli("simulate", "--species", "ageha:1", "--seconds", "0.1", "--fps", "30", "--out", "t.npz", cwd=tmp_path,
               WARPFLY_PROGRESS_S="0")
    assert res.returncode == 0, res.stderr
    assert "warpfly simulate: frame 1/3 (33 %)" in res.stderr, res.stderr
    res = _cli("render", "--width", "64", "--height", "48", "--frames", "3", "--samples", "0", "--butterflies", "3",
               "--out", "c.mp4", cwd=tmp_path, WARPFLY_PROGRESS_S="0")
    assert res.returncode == 0, res.stderr
    assert "warpfly render: frame 2/3 (67 %)" in res.stderr, res.stderr
    meta = json.loads((tmp_path / "c.json").read_text())
    assert 0 < meta["startup_seconds"] < meta["wall_seconds"]
    assert re.search(r" in \d+ s \(start-up \d+ s\)", res.stdout), res.stdout
    res = _cli("simulate", "--species", "ageha:1", "--seconds", "0.1", "--fps", "30", "--out", "q.npz", "-q",
               cwd=tmp_path, WARPFLY_PROGRESS_S="0")
    assert res.returncode == 0 and res.stderr == "" and res.stdout == "", res.stdout + res.stderr


def _scene_fields():
    """(table or None, field, its annotation) of every field of the scene model, tables' fields one level down."""
    from pydantic import BaseModel

    from warpfly.scene import Scene
    from warpfly.species import _unwrap

    for name, info in Scene.model_fields.items():
        kind = _unwrap(info.annotation)
        if isinstance(kind, type) and issubclass(kind, BaseModel):
            for field, sub in kind.model_fields.items():
                yield name, field, _unwrap(sub.annotation)
        else:
            yield None, name, kind


def _typo(word: str) -> str:
    return word + word[-1]  # a doubled last letter: 'width' -> 'widthh'


def _error(data: dict) -> str:
    import pytest

    from warpfly.errors import ConfigError
    from warpfly.scene import parse_scene

    with pytest.raises(ConfigError) as err:
        parse_scene("", "s.toml", data)
    return str(err.value)


def test_every_scene_key_table_and_choice_has_a_did_you_mean():
    """A typo'd field of every table, every table's name, every string choice of every enum field: the error
    suggests the right one."""
    import typing

    tables = set()
    for table, field, kind in _scene_fields():
        data = {table: {_typo(field): 1}} if table else {_typo(field): 1}
        msg = _error(data)
        assert f"unknown field (did you mean {field}?)" in msg, (table, field, msg)
        if table:
            tables.add(table)
        if typing.get_origin(kind) is typing.Literal:
            for choice in typing.get_args(kind):
                if isinstance(choice, str):
                    msg = _error({table: {field: _typo(choice)}})
                    assert f"(did you mean {choice!r}?)" in msg, (table, field, choice, msg)
    for table in tables:
        msg = _error({table[:-1]: {"x": 1}})  # 'behaviour' -> 'behaviou'
        assert f"[{table[:-1]}]: unknown table (did you mean [{table}]?)" in msg, msg
    assert _error({"flowers": {"kinds": ["daisy", "tulp"]}}).endswith(
        "flowers.kinds.1 = 'tulp': must be one of 'daisy', 'tulip', 'cosmos' or 'sunflower' (did you mean 'tulip'?)")
    assert "unknown species 'monshir' (did you mean 'monshiro'?)" in _error({"population": {"mix": {"monshir": 2}}})
    assert "(did you mean 'wang2004_re1000'?)" in _error({"coefficients": "wang2004_re100"})
    # a field in the wrong table: where it belongs
    assert "[population.color_preference]: unknown table (it belongs in [behaviour])" in _error(
        {"population": {"color_preference": {"ageha": [1, 0, 0]}}})


def test_a_typod_table_is_one_short_line(tmp_path):
    """[behavior] (US spelling) with a dozen fields: one line, exit 2, behaviour suggested, none of the table's
    values quoted (the old message quoted the whole table, ~500 characters)."""
    text = (ROOT / "scenes" / "meadow.toml").read_text().replace("[behaviour]", "[behavior]")
    (tmp_path / "us.toml").write_text(text)
    res = _cli("render", "us.toml", cwd=tmp_path)
    assert res.returncode == 2 and res.stdout == ""
    assert res.stderr == "warpfly: error: us.toml: [behavior]: unknown table (did you mean [behaviour]?)\n", res.stderr
    # a long value is cut
    msg = _error({"render": {"preset": "x" * 500}})
    assert len(msg) < 250 and "x" * 60 not in msg and "..." in msg, msg


HEAVY = ("warp", "pyrender", "zarr", "pxr", "ray", "trimesh", "OpenGL")


def test_help_scenes_and_early_errors_import_nothing_heavy(tmp_path):
    """`warpfly --help`, `warpfly scenes`, a scene that does not exist or has a typo, a bad option: none of Warp,
    pyrender, zarr, USD, Ray, trimesh or OpenGL is imported before the answer (a fast start)."""
    (tmp_path / "us.toml").write_text("[behavior]\nmode = 'visit'\n")
    cases = [["--help"], ["render", "--help"], ["scenes"], ["scenes", "meadow"], ["render", "nosuchscene"],
             ["render", "us.toml"], ["simulate", "--scene", "us.toml"], ["render", "--width", "-320"],
             ["export", "us.toml"], ["export", "--seed", "-1"], ["export", "--out", "x.txt"]]
    code = ("import sys\nfrom warpfly.cli import main\n"
            "try:\n    main(sys.argv[1:])\nexcept SystemExit:\n    pass\n"
            f"print('HEAVY', sorted(m for m in {HEAVY!r} if m in sys.modules), file=sys.stderr)\n")
    for args in cases:
        res = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True, timeout=120,
                             cwd=tmp_path)
        assert "HEAVY []" in res.stderr, (args, res.stderr[-500:])
    assert "did you mean 'meadow'" in _cli("render", "medow", cwd=tmp_path).stderr


def test_scenes_lists_each_scene_with_what_it_is(tmp_path):
    """Each shipped scene: its description, population by species, flowers and clip, as the loaded scene has
    them (the listing reads the TOML alone, for speed)."""
    from warpfly.cli.tools import scene_summary, shipped_scene_texts
    from warpfly.scene import load_scene, shipped_scenes

    texts = shipped_scene_texts()
    assert list(texts) == shipped_scenes()
    res = _cli("scenes", cwd=tmp_path)
    assert res.returncode == 0
    for name, text in texts.items():
        row = scene_summary(name, text)
        sc = load_scene(name)
        assert row["butterflies"] == sum(sc.scene.population.mix.values())
        assert row["flowers"] == len(sc.flowers["height"])
        r = sc.scene.render
        assert (row["seconds"], row["fps"], row["width"], row["height"]) == (r.seconds, r.fps, r.width, r.height)
        assert row["description"] and not row["description"].startswith("#")
        assert (f"{row['butterflies']} butterflies" in res.stdout and f"{row['flowers']} flowers" in res.stdout
                and f"{r.seconds:g} s at {r.fps:g} fps" in res.stdout and row["description"] in res.stdout)
    # the scene model's default lift/drag preset is warpfly.coefficients' (named twice, so that a scene reads fast)
    from warpfly.coefficients import DEFAULT
    from warpfly.scene import DEFAULT_COEFFICIENTS

    assert DEFAULT_COEFFICIENTS == DEFAULT


def test_export_blames_its_options_not_the_scene_file(tmp_path):
    """export --seed -1 / --seconds 40000: the option is named, not the scene's population.seed (issue 27,
    item 9), as render names --width -320 and its own --seed."""
    (tmp_path / "small.toml").write_text("[population]\nmix = { ageha = 2 }\n")
    # --seed is one option type in every command (issue 29): export's refusal is render's, word for word
    seed = "warpfly: error: Invalid value for '--seed': -1 is not in the range 0<=x<=2147483647."
    render = _cli("render", "small.toml", "--out", "x.mp4", "--seed", "-1", cwd=tmp_path)
    assert render.returncode == 2 and render.stderr.startswith(seed), render.stderr
    for args, want in ((["--seed", "-1"], seed), (["--seconds", "40000"], "warpfly: error: --seconds = 40000: ")):
        res = _cli("export", "small.toml", "--out", "x.glb", *args, cwd=tmp_path)
        assert res.returncode == 2 and res.stderr.startswith(want) and "small.toml" not in res.stderr, res.stderr
        assert len(res.stderr.splitlines()) == 1


def test_choices_are_refused_in_words(tmp_path):
    """`experiment tabel1`: the argument by name and the choices as a list, with a suggestion (not click's
    "Invalid value for '{table1|claims|species|course}'"); every Choice of every command does the same."""
    import click

    from warpfly.cli import _Choice, main

    res = _cli("experiment", "tabel1", cwd=tmp_path)
    assert res.returncode == 2 and "{" not in res.stderr, res.stderr
    assert ("warpfly: error: Invalid value for 'EXPERIMENT': 'tabel1' is not one of table1, claims, species or "
            "course (did you mean 'table1'?)") in res.stderr, res.stderr
    assert "is not one of fixed, orbit, follow or flyby (did you mean 'orbit'?)" in _cli(
        "render", "--camera", "orbt", cwd=tmp_path).stderr
    choices = [(c.name, p.name, type(p.type)) for c in main.commands.values() for p in c.params
               if isinstance(p.type, click.Choice)]
    assert choices and all(t is _Choice for *_, t in choices), choices


def _apt_packages(text: str) -> set[str]:
    m = re.search(r"apt-get install ([^`\n>]*)", text)
    return {w for w in m.group(1).split() if not w.startswith("-")}


def test_the_readme_and_ci_agree():
    """The README's apt list is what .ci/run installs; .ci/run's comments name no other test command than the
    README's (its header said .[test] while it ran .[test,cluster,export]); a copied scene points to
    docs/scene-fields.md."""
    readme = (ROOT / "README.md").read_text()
    ci = (ROOT / ".ci" / "run").read_text()
    assert _apt_packages(readme) == _apt_packages(ci) and len(_apt_packages(ci)) >= 3, (_apt_packages(readme),
                                                                                          _apt_packages(ci))
    command = readme.split("<!-- test-command -->", 1)[1].split("```bash\n", 1)[1].split("\n", 1)[0]
    for extras in re.findall(r"\.\[[a-z,]+\]", ci):
        assert extras in command, (extras, command)
    copied = (ROOT / "scenes" / "meadow.toml").read_text()
    assert "docs/scene-fields.md" in copied and "warpfly/scene.py" not in copied
    assert (ROOT / "docs" / "scene-fields.md").is_file()


def test_the_source_folder_finds_its_kernels_beside_it(tmp_path):
    """Run from a checkout's root (`python -m warpfly.cli ...` puts the root first on sys.path), Python finds the
    warpfly/ folder, whose kernels/ lie beside it, not in it: the package's __init__ adds the root to its path, so
    warpfly.kernels is the root's kernels/ (laid out here as a checkout is, with the package's own __init__)."""
    import warpfly

    root = tmp_path / "checkout"
    (root / "warpfly").mkdir(parents=True)
    (root / "warpfly" / "__init__.py").write_text(Path(warpfly.__file__).read_text())
    (root / "kernels").mkdir()
    (root / "kernels" / "__init__.py").write_text("WHERE = 'beside'\n")
    (root / "pyproject.toml").write_text("[project]\nname = 'warpfly'\n")
    r = subprocess.run([sys.executable, "-c", "import warpfly.kernels as k; print(k.WHERE, k.__file__)"], cwd=root,
                       capture_output=True, text=True, env={**os.environ, "PYTHONPATH": str(root)}, timeout=60)
    assert r.returncode == 0, r.stderr[-800:]
    where, path = r.stdout.split()
    assert where == "beside" and Path(path) == root / "kernels" / "__init__.py"
