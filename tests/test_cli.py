"""The command line: `warpfly simulate` writes trajectories; bad options are clear errors."""

import json
import subprocess
import sys

import numpy as np


def warpfly(*args, cwd):
    return subprocess.run([sys.executable, "-m", "warpfly.cli", *args], capture_output=True, text=True, timeout=300,
                          cwd=cwd)


def test_simulate_writes_positions_velocities_and_wing_angles(tmp_path):
    """`warpfly simulate` writes per-frame positions, velocities, wing angles and modes for every butterfly."""
    out = tmp_path / "traj.npz"
    r = warpfly("simulate", "--species", "ageha:3,ichimonji_seseri:2", "--seconds", "0.5", "--fps", "30", "--out",
                str(out), "--device", "cpu", cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    d = np.load(out)
    assert d["pos_cm"].shape == (16, 5, 3) and d["vel_cm_s"].shape == (16, 5, 3)
    assert d["flap_deg"].shape == (16, 5) and d["feather_deg"].shape == (16, 5) and d["mode"].shape == (16, 5)
    assert np.ptp(d["flap_deg"], axis=0).min() > 10.0  # the wings flap
    assert d["time_s"][-1] == 0.5
    assert d["attrs.species"].tolist() == ["ageha", "ichimonji_seseri"] and str(d["attrs.device"]) == "cpu"
    assert d["attrs.enums.mode.CRUISE"] == 1


def test_simulate_a_scene_records_behaviours(tmp_path):
    """`warpfly simulate --scene meadow` records the behaviour state per frame too; same seed, same file."""
    a, b = tmp_path / "a.npz", tmp_path / "b.npz"
    for out in (a, b):
        r = warpfly("simulate", "--scene", "meadow", "--seconds", "0.2", "--out", str(out), cwd=tmp_path)
        assert r.returncode == 0, r.stderr
    da, db = np.load(a), np.load(b)
    assert da["behaviour"].shape == da["mode"].shape and da["pos_cm"].shape[1] == 300
    np.testing.assert_array_equal(da["pos_cm"], db["pos_cm"])


def test_bad_options_are_one_line_errors(tmp_path):
    """Unknown species, a bad count, a missing CUDA device, a wrong extension: one line naming the value."""
    for args, text in ((["--species", "moth:2"], "unknown species 'moth'"),
                       (["--species", "ageha:x"], "count 'x' of 'ageha'"),
                       (["--device", "cuda:7"], "device"),
                       (["--out", "traj.csv"], "extension")):
        r = warpfly("simulate", *args, cwd=tmp_path)
        assert r.returncode == 2 and text in r.stderr and "Traceback" not in r.stderr, (args, r.stderr)
    assert list(tmp_path.iterdir()) == []


def test_scenes_lists_and_prints_shipped_scenes(tmp_path):
    """`warpfly scenes` lists the shipped scenes; `warpfly scenes meadow` prints one that loads again."""
    from warpfly.scene import load_scene

    r = warpfly("scenes", cwd=tmp_path)
    assert r.returncode == 0 and "meadow" in r.stdout.split()
    r = warpfly("scenes", "meadow", cwd=tmp_path)
    (tmp_path / "mine.toml").write_text(r.stdout)
    assert load_scene(tmp_path / "mine.toml").scene.name == "meadow"
    r = warpfly("scenes", "nope", cwd=tmp_path)
    assert r.returncode == 2 and "not a shipped scene" in r.stderr


def test_render_options_reach_the_sidecar(tmp_path):
    """`warpfly render` options on the command line: the far level drawn by the splat kernel, frames, size."""
    out = tmp_path / "clip.mp4"
    r = warpfly("render", "--far", "splat", "--frames", "3", "--width", "96", "--height", "64", "--samples", "0",
                "-q", "--out", str(out), cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    side = json.loads((tmp_path / "clip.json").read_text())
    assert side["far_level"] == "splat" and side["frame_readback"] == "host" and side["samples"] == 0
    assert side["frames"] == 3 and (side["width"], side["height"]) == (96, 64) and out.stat().st_size > 0


def _float_options():
    import click

    from warpfly.cli import main

    for name, command in sorted(main.commands.items()):
        for param in command.params:
            if isinstance(param, click.Option) and param.type.name in ("float", "float range"):
                yield name, command, param


def test_every_float_option_refuses_nan_and_infinities(tmp_path, monkeypatch):
    """`--checkpoint-every nan` was accepted (click's FloatRange lets NaN and inf through): the render died after
    its first segment, simulate never checkpointed. Every float option of every command (science.py's too) is a
    FiniteFloat, and nan, inf and -inf are refused as the option's bad value, exit 2, before any work."""
    from click.testing import CliRunner

    from warpfly.options import FiniteFloat

    monkeypatch.chdir(tmp_path)
    found = list(_float_options())
    assert {(n, p.name) for n, _, p in found} >= {("simulate", "checkpoint_every"), ("render", "checkpoint_every"),
                                                  ("render", "gpus_per_chunk"), ("export", "seconds"),
                                                  ("tune", "seconds"), ("tune", "gpus_per_task")}
    for name, command, param in found:
        assert isinstance(param.type, FiniteFloat), (name, param.name, param.type)
        flag = param.opts[0]
        dummies = ["x.toml"] * sum(1 for p in command.params if not p.opts[0].startswith("-") and p.required)
        for bad in ("nan", "inf", "-inf", "NaN"):
            r = CliRunner().invoke(main_group(), [name, flag, *([bad] * param.nargs), *dummies])
            assert r.exit_code == 2 and "not a finite number" in r.output and f"'{flag}'" in r.output, (name, flag, r.output)
    assert list(tmp_path.iterdir()) == []


def main_group():
    from warpfly.cli import main

    return main


def _option_help(command: str, flag: str) -> str:
    """The lines of ``warpfly COMMAND --help`` that describe ``flag`` (up to the next option)."""
    from click.testing import CliRunner

    out = CliRunner().invoke(main_group(), [command, "--help"], terminal_width=200).output
    lines = out.splitlines()
    start = next(i for i, ln in enumerate(lines) if ln.strip().startswith(flag + " "))
    end = next((i for i in range(start + 1, len(lines)) if lines[i].strip().startswith("-")), len(lines))
    return " ".join(lines[start:end])


def test_the_help_of_experiment_and_tune_says_the_device_default():
    """`warpfly experiment --help` and `warpfly tune --help` say --device's default, cpu (planted: experiment's
    show_default off -> fails)."""
    for command in ("experiment", "tune"):
        assert "[default: cpu]" in _option_help(command, "--device"), command


def test_tune_seconds_takes_any_positive_time(monkeypatch, tmp_path):
    """`warpfly tune --seconds` is open at 0: 0.5 and 0.01 s reach the search as given, 0 and below are refused
    naming the option (planted: the range's minimum 1 -> fails)."""
    from click.testing import CliRunner

    import warpfly.tune as tn

    class Reached(Exception):
        pass

    def run(obj, **kw):
        raise Reached(obj.search.seconds)

    monkeypatch.setattr(tn, "run", run)
    monkeypatch.chdir(tmp_path)
    (tmp_path / "obj.toml").write_text('[search]\nspecies = "ageha"\nseconds = 2.0\n[parameters]\n'
                                       'pitch_lag = [-0.5, 0.5]\n[[target]]\nflight = "table1.B"\n'
                                       'measure = "speed"\nat_s = 0.01\nmin = -10.0\nmax = 10.0\n')
    for seconds in (0.5, 0.01):
        r = CliRunner().invoke(main_group(), ["tune", "obj.toml", "--seconds", str(seconds), "-q"])
        assert isinstance(r.exception, Reached) and r.exception.args == (seconds,), r.output
    for bad in ("0", "-0.5"):
        r = CliRunner().invoke(main_group(), ["tune", "obj.toml", "--seconds", bad, "-q"])
        assert r.exit_code == 2 and "'--seconds'" in r.output and "above 0" in r.output, r.output
    assert [p.name for p in tmp_path.iterdir()] == ["obj.toml"]


def test_every_option_with_a_default_says_it_in_its_help():
    """`-h` tells a user what an option they leave out becomes: every option of every command with a default
    (not a flag) shows it (click's show_default) or names it in its help text."""
    import click

    from warpfly.cli import main

    def commands(cmd, path):
        if isinstance(cmd, click.Group):
            for name, sub in cmd.commands.items():
                yield from commands(sub, [*path, name])
        else:
            yield " ".join(path), cmd

    silent = []
    for where, cmd in commands(main, []):
        for p in cmd.params:
            default = p.default
            unset = type(default).__name__ == "Sentinel"  # (click's UNSET: no default)
            if not isinstance(p, click.Option) or p.is_flag or default is None or callable(default) or unset:
                continue
            if not (p.show_default or "default" in (p.help or "")):
                silent.append(f"{where} {p.opts[0]}")
    assert not silent, silent
    assert "ageha:1,monshiro:1" in warpfly_help("simulate")


def warpfly_help(command: str) -> str:
    from click.testing import CliRunner

    from warpfly.cli import main

    return CliRunner().invoke(main, [command, "-h"]).output
