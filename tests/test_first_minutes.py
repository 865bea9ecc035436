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
