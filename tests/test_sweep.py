"""`warpfly sweep`: sweep files validated before any work, runs as Ray tasks on a local Ray of 2 CPUs, one table,
resumable, a blow-up reported and not fatal, a killed worker retried, Ctrl-C keeping what finished."""

import csv
import json
import os
import signal
import subprocess
import sys
import threading
import time

import pytest

ray = pytest.importorskip("ray", reason="Ray is the [cluster] extra")

from warpfly.errors import ConfigError  # noqa: E402
from warpfly.sweep import load_sweep, run_sweep  # noqa: E402
from safety_cli import as_a_terminal_gives_it  # noqa: E402

SPECIES = """
[species.feather]
common_name = "Featherweight"
flight_type = "fluttering"
mass_g = 0.3
wing_area_cm2 = 13.75
wing_length_cm = 5.5
k_p = 0.58
pitch_up_deg = 30.0
pitch_down_deg = -20.0
k_offset = 1.0
turn_rate_deg_s = 166.0
phi_max_deg = 30.0
flap_max_up_deg = 90.0
flap_max_down_deg = -75.0
flap_min_up_deg = 5.0
flap_min_down_deg = -5.0
feather_up_deg = 20.0
feather_down_deg = -5.0
freq_max_hz = 15.0
freq_min_hz = 7.0
cp_radius_cm = 1.0
psi_up_deg = 60.0
psi_down_deg = -80.0
"""
SCENE = """
name = "tiny"
[world]
size_cm = [300.0, 300.0, 200.0]
[flowers]
count = 8
seed = 3
[population]
seed = 5
mix = { ageha = 6, feather = 6 }
height_cm = [50.0, 100.0]
""" + SPECIES



def write(tmp_path, axes: str, seconds=1.0, extra=""):
    (tmp_path / "tiny.toml").write_text(SCENE)
    p = tmp_path / "s.toml"
    p.write_text(f'name = "t"\nscene = "tiny.toml"\nseconds = {seconds}\nfps = 30.0\n{extra}\n[axes]\n{axes}\n')
    return p


@pytest.fixture(scope="module")
def local_ray():
    """One local Ray of 2 CPUs for the in-process tests (starting one costs seconds)."""
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    yield
    ray.shutdown()


def rows(out):
    with open(out / "results.csv") as fh:
        return list(csv.DictReader(fh))


@pytest.mark.parametrize("axes, field", [
    ('"population.seeed" = [1]', "population.seeed"),
    ('"behaviour.dance_probability" = [0.5, 2.0]', "behaviour.dance_probability"),
    ('butterflies = [10, -3]', "axes.butterflies"),
    ('"population.seed" = []', "axes.population.seed"),
])
def test_bad_sweep_files_are_refused_before_any_work(tmp_path, axes, field):
    """An unknown scene field, a value out of range, a bad population size or an empty axis: one ConfigError
    naming the field, before Ray starts."""
    with pytest.raises(ConfigError, match=field.replace(".", r"\.")):
        load_sweep(write(tmp_path, axes))


def test_sweep_runs_gathers_and_resumes(tmp_path, local_ray):
    """4 runs on 2 workers: one row per run with its axis values and metrics, plots, strict-JSON run files; the
    same seed gives the same metrics; a second call runs nothing; a lost run file is run again, alone."""
    sw = load_sweep(write(tmp_path, '"population.seed" = [1, 2]\n"behaviour.dance_probability" = [0.0, 0.5]'))
    out = tmp_path / "out"
    res = run_sweep(sw, out, progress=False)
    assert res["ran"] == 4 and res["failed"] == 0
    table = rows(out)
    assert len(table) == 4 and {r["status"] for r in table} == {"ok"}
    assert {(r["axis.population.seed"], r["axis.behaviour.dance_probability"]) for r in table} == \
        {("1", "0"), ("1", "0.5"), ("2", "0"), ("2", "0.5")}
    for r in table:
        assert float(r["mean_speed_cm_s.ageha"]) > 10 and float(r["nearest_neighbour_cm"]) > 0
        assert float(r["wall_s"]) > 0 and r["butterflies"] == "12"
    assert (out / "results.parquet").stat().st_size > 0 and (out / "plots" / "nearest_neighbour_cm.png").is_file()
    for f in (out / "runs").glob("*.json"):
        json.loads(f.read_text(), parse_constant=lambda c: pytest.fail(f"{f}: {c} is not strict JSON"))
    assert res["ran"] == 4 and run_sweep(sw, out, progress=False)["ran"] == 0
    first = sorted((out / "runs").glob("*.json"))[0]
    before = json.loads(first.read_text())
    first.unlink()
    again = run_sweep(sw, out, progress=False)
    assert again["ran"] == 1 and again["skipped"] == 3
    after = json.loads(first.read_text())
    assert after["mean_speed_cm_s.ageha"] == before["mean_speed_cm_s.ageha"]  # CPU runs are deterministic
    assert not [p for p in out.rglob("*") if p.name.startswith(".")]  # no temporary files left


def test_a_blow_up_is_reported_not_fatal(tmp_path, local_ray):
    """A species of 0.1 mg blows up: its run is a failed row naming the species; the other run completes."""
    sw = load_sweep(write(tmp_path, '"species.feather.mass_g" = [0.3, 0.0001]'))
    res = run_sweep(sw, tmp_path / "out", progress=False)
    assert res["ran"] == 2 and res["failed"] == 1
    by_mass = {r["axis.species.feather.mass_g"]: r for r in rows(tmp_path / "out")}
    assert by_mass["0.3"]["status"] == "ok"
    # named by the scene's name for the species (issue 15), not its common name "Featherweight"
    assert by_mass["0.0001"]["status"] == "failed" and "(feather)" in by_mass["0.0001"]["error"]
    assert by_mass["0.0001"]["blowups"] == "1"


def test_a_killed_worker_is_retried(tmp_path, local_ray):
    """SIGKILL to a worker mid-run: Ray runs it again (resources.max_retries) and every run ends ok."""
    sw = load_sweep(write(tmp_path, '"population.seed" = [1, 2]', seconds=6.0,
                          extra="[resources]\nmax_retries = 2"))
    killed = []

    def kill_one():
        deadline = time.time() + 60
        while time.time() < deadline and not killed:
            r = subprocess.run(["pgrep", "-f", "ray::run_one"], capture_output=True, text=True)
            pids = [int(p) for p in r.stdout.split()]
            if pids:
                time.sleep(0.3)  # inside the run (a run here takes seconds)
                try:
                    os.kill(pids[0], signal.SIGKILL)
                    killed.append(pids[0])
                except ProcessLookupError:  # that task ended first: wait for the next one
                    pass
            time.sleep(0.05)

    t = threading.Thread(target=kill_one)
    t.start()
    res = run_sweep(sw, tmp_path / "out", progress=False)
    t.join()
    assert killed, "no worker was found to kill"
    assert res["ran"] == 2 and res["failed"] == 0
    assert {r["status"] for r in rows(tmp_path / "out")} == {"ok"}


def test_ctrl_c_keeps_finished_runs_and_resumes(tmp_path):
    """SIGINT to `warpfly sweep` after its first run: exit 130, the finished runs and a table are kept, nothing
    half-written; the same command again runs only what is left (nothing, if the Ctrl-C came after the last run)."""
    p = write(tmp_path, '"population.seed" = [1, 2, 3, 4, 5, 6]', seconds=3.0)
    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "warpfly.cli", "sweep", str(p), "--out", str(out), "--workers", "1", "-q"]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            preexec_fn=as_a_terminal_gives_it)
    deadline = time.time() + 120
    # finished runs only: a run being written is a hidden temporary file (.ID.XXXX.json) that "*.json" also matches
    finished = lambda: [f for f in (out / "runs").glob("*.json") if not f.name.startswith(".")]  # noqa: E731
    while time.time() < deadline and not finished():
        time.sleep(0.2)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "resume" in err and "Traceback" not in err
    done = len(finished())
    # (Ray can hand several finished runs back at once: the Ctrl-C may then come after the last one, outside the
    # runs' loop, where it once made the command say that no output was written)
    assert 1 <= done <= 6 and len(rows(out)) == done
    assert not [q for q in out.rglob("*") if q.name.startswith(".")]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert len(rows(out)) == 6


def test_an_interrupt_as_ray_stops_still_keeps_the_finished_runs(tmp_path, local_ray, monkeypatch):
    """A Ctrl-C that surfaces after the runs' loop (as Ray's session ends; in one CI run the command's Ctrl-C came
    out there, and said that no output was written): the sweep is interrupted, not failed, and the table holds
    every run that finished."""
    import warpfly.sweep as ws

    real = ws._run_todo

    def then_interrupted(*args, **kwargs):
        real(*args, **kwargs)
        raise KeyboardInterrupt

    monkeypatch.setattr(ws, "_run_todo", then_interrupted)
    sw = load_sweep(write(tmp_path, '"population.seed" = [1]', seconds=0.1))
    try:
        res = run_sweep(sw, tmp_path / "out", progress=False)
    except KeyboardInterrupt:
        pytest.fail("the interrupt escaped run_sweep: the command would say that no output was written")
    assert res["interrupted"] and res["signal"] == signal.SIGINT and res["ran"] == 1
    assert len(rows(tmp_path / "out")) == 1
