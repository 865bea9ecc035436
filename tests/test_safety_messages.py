"""Output safety, the messages (issue 15): a bad option, scene or output folder is one line naming what the user
wrote (no traceback, exit 2, nothing written), a blow-up names the species, and a quiet run prints nothing."""

import os
import subprocess
import sys
import time

import numpy as np
import pytest

from warpfly.errors import SimulationError
from safety_cli import MINE, SCENE, cli, here, load_scene_text, one_line_error  # noqa: F401, F811 (here: a fixture)


# ---------------------------------------------------------------------- tracebacks -> one line
@pytest.mark.parametrize("args, needles", [
    (["simulate", "--seconds", "inf"], ["--seconds", "finite"]),
    (["simulate", "--seconds", "nan"], ["--seconds", "finite"]),
    (["simulate", "--seconds", "0"], ["--seconds", "above 0"]),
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

    sink = FrameSink(tmp_path / "a.mp4", 64, 48, 30.0).open()  # (the encoder started)
    assert sink._proc is not None and sink.tmp.exists()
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
