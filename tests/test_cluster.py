"""`warpfly tune --workers`: a round's candidates split into slices flown as Ray tasks give the result of one
local batch (candidates fly independently), with the progress bar's full count."""

import subprocess
import sys

import numpy as np
import pytest

from warpfly import tune

ray = pytest.importorskip("ray", reason="Ray is the [cluster] extra")

OBJECTIVE = """
[search]
species = "ageha"
coefficients = "wang2004"
candidates = 10
rounds = 2
seconds = 0.5
seed = 5
table1_protocol = "fixed"

[parameters]
pitch_lag = [-0.5, 0.5]
downstroke_fraction = [0.4, 0.6]

[[target]]
flight = "table1.B"
measure = "speed"
at_s = 0.5
min = -10.0
max = 10.0
"""


@pytest.fixture(scope="module")
def objective(tmp_path_factory):
    path = tmp_path_factory.mktemp("tune") / "objective.toml"
    path.write_text(OBJECTIVE)
    return path


@pytest.fixture(scope="module")
def local_ray():
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield ray
    ray.shutdown()


def test_slices_on_ray_give_the_local_batch_result(objective, local_ray):
    """Three slices per round (uneven: 4 + 3 + 3) on two workers: the same candidates, scores and values as one
    batch, bit for bit on the CPU, and the progress bar reaches its total."""
    from warpfly.cluster import tune_on_ray

    obj = tune.load_objective(objective)
    local = tune.run(obj)
    ticks = []
    remote = tune_on_ray(obj, slices=3, progress=ticks.append)
    assert remote.params == local.params
    np.testing.assert_array_equal(remote.scores, local.scores)
    for label, v in local.values.items():
        np.testing.assert_array_equal(remote.values[label], v)
    assert sum(ticks) == obj.samples() * obj.search.rounds and min(ticks) >= 0
    assert tune.result_toml(remote) == tune.result_toml(local)


def test_cli_workers_writes_what_a_local_run_writes(objective, tmp_path):
    """`warpfly tune OBJ --workers 2` (its own local Ray) writes the species TOML a run without it writes."""
    outs = []
    for extra in ([], ["--workers", "2"]):
        out = tmp_path / f"tuned{len(extra)}.toml"
        r = subprocess.run([sys.executable, "-m", "warpfly.cli", "tune", str(objective), "--out", str(out), "-q", *extra],
                           capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        outs.append(out.read_text())
    assert outs[0] == outs[1]


def test_gpus_per_task_without_workers_is_refused_before_any_work(objective, tmp_path):
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "tune", str(objective), "--out", str(tmp_path / "t.toml"),
                        "--gpus-per-task", "1"], capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "--gpus-per-task 1.0: only with --workers or --ray" in r.stderr
    assert "Traceback" not in r.stderr and not (tmp_path / "t.toml").exists()
