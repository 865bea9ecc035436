"""The sweep's table checked against independent computations (issue 28): every combination of every axis is
one run with its own row (its axis values, its own population), and each metric of a row equals what NumPy
computes from a trajectory of the same run, simulated here with warpfly.record from a scene text written here
with the run's values (not through the sweep's own scene building or measuring). A sweep run keeps no
trajectory, so the trajectory is the same scene, seed, frame rate and length recorded by `simulate`.

The metrics' definitions (warpfly/sweep.py): the swarm is sampled at SAMPLE_HZ (every 3rd frame at 30 fps, frame 0
the initial state not among them); mean speed per species over the flying (not perched) butterflies of every
sample; flower visits = landings per butterfly at the end; dance time = butterfly-samples in the dance state x
the sample interval, per butterfly; nearest neighbour = the mean over samples of the mean distance from each
flying butterfly to its nearest flying neighbour."""

import itertools
import json
import math

import numpy as np
import pytest

pytest.importorskip("ray", reason="Ray is the [cluster] extra")
pq = pytest.importorskip("pyarrow.parquet", reason="pyarrow is the [cluster] extra")

from warpfly import record  # noqa: E402
from warpfly.scene import parse_scene  # noqa: E402
from warpfly.sweep import load_sweep, run_sweep  # noqa: E402

BASE = """
name = "busy"
[world]
size_cm = [300.0, 300.0, 200.0]
[flowers]
count = 12
seed = 3
area_cm = [80.0, 80.0]
height_cm = [30.0, 50.0]
capacity = 2
[population]
seed = {seed}
mix = {mix}
area_cm = [60.0, 60.0]
height_cm = [50.0, 80.0]
[behaviour]
feed_seconds = [0.1, 0.3]
takeoff_seconds = 0.3
dance_probability = {dance}
dance_seconds = [0.5, 1.0]
neighbour_radius_cm = 150.0
flower_search_cm = 200.0
"""
SECONDS, FPS = 2.0, 30.0
AXES = {"population.seed": [1, 2], "behaviour.dance_probability": [0.0, 1.0], "butterflies": [6, 10]}
# the base has 5 + 5 butterflies: 6 is 3 + 3 in the same world (the ground only grows), 10 is the base itself
MIX = {6: "{ ageha = 3, monshiro = 3 }", 10: "{ ageha = 5, monshiro = 5 }"}


@pytest.fixture(scope="module")
def swept(tmp_path_factory):
    import ray

    folder = tmp_path_factory.mktemp("sweep")
    (folder / "busy.toml").write_text(BASE.format(seed=0, mix=MIX[10], dance=0.3))
    axes = "\n".join(f'"{k}" = {json.dumps(v)}' for k, v in AXES.items())
    (folder / "s.toml").write_text(f'name = "m"\nscene = "busy.toml"\nseconds = {SECONDS}\nfps = {FPS}\n\n'
                                   f"[axes]\n{axes}\n")
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        summary = run_sweep(load_sweep(folder / "s.toml"), folder / "out", progress=False)
    finally:
        ray.shutdown()
    return folder, summary


def table_rows(out):
    t = pq.read_table(out / "results.parquet").to_pylist()
    return t


def test_every_combination_is_a_distinct_run_with_its_own_row(swept):
    """2 x 2 x 2 axis values: 8 runs, 8 rows, 8 run files, each combination once with its own id; each row's
    population is its axis value and rows that differ only in the seed differ in their metrics."""
    folder, summary = swept
    out = folder / "out"
    assert summary["runs"] == summary["ran"] == 8 and summary["failed"] == 0
    rows = table_rows(out)
    combos = [tuple(r[f"axis.{k}"] for k in AXES) for r in rows]
    assert sorted(combos) == sorted(itertools.product(*AXES.values()))
    assert len({r["run"] for r in rows}) == 8
    assert sorted(f.stem for f in (out / "runs").glob("*.json")) == sorted(r["run"] for r in rows)
    with open(out / "results.csv") as fh:
        assert len(fh.read().strip().splitlines()) == 1 + 8
    for r in rows:
        assert r["status"] == "ok" and r["butterflies"] == r["axis.butterflies"]
        doc = json.loads((out / "runs" / f"{r['run']}.json").read_text())
        assert {k: doc[k] for k in doc if k != "wall_s"} == {k: r[k] for k in doc if k != "wall_s"}
    by = {c: r for c, r in zip(combos, rows)}
    for dance, n in itertools.product(*list(AXES.values())[1:]):
        a, b = by[(1, dance, n)], by[(2, dance, n)]
        assert a["nearest_neighbour_cm"] != b["nearest_neighbour_cm"], (dance, n)


def independent_metrics(traj: dict, n: int, every: int) -> dict:
    """The sweep's metrics from a trajectory's arrays, by their definitions (NumPy only)."""
    perched = traj["enums"]["mode"]["PERCHED"]
    dance = traj["enums"]["behaviour"]["DANCE"]
    frames = traj["pos_cm"].shape[0] - 1
    picks = [k for k in range(1, frames + 1) if k % every == 0]
    sid = traj["species_id"]
    out = {}
    speeds = {s: [] for s in range(len(traj["species"]))}
    nn, dancing = [], 0
    for k in picks:
        flying = traj["mode"][k] != perched
        v = np.sqrt((traj["vel_cm_s"][k].astype(np.float64) ** 2).sum(axis=1))
        for s in speeds:
            speeds[s] += list(v[flying & (sid == s)])
        dancing += int((traj["behaviour"][k] == dance).sum())
        p = traj["pos_cm"][k][flying].astype(np.float64)
        if len(p) > 1:
            d = np.sqrt(((p[:, None, :] - p[None, :, :]) ** 2).sum(axis=2))
            np.fill_diagonal(d, np.inf)
            nn.append(d.min(axis=1).mean())
    for s, name in enumerate(traj["species"]):
        out[f"mean_speed_cm_s.{name}"] = float(np.mean(speeds[s])) if speeds[s] else math.nan
    out["flower_visits_per_butterfly"] = traj["feeds"][-1].sum() / n
    out["dance_s_per_butterfly"] = dancing * (every / FPS) / n
    out["nearest_neighbour_cm"] = float(np.mean(nn)) if nn else math.nan
    out["butterflies"] = n
    out["simulated_s"] = float(traj["time_s"][-1])
    out["blowups"] = 0
    return out


def test_each_metric_equals_an_independent_computation_from_a_trajectory(swept, tmp_path):
    """Each row's metrics against NumPy's from a trajectory of the run (its scene written here from the axis
    values, the sweep's seconds and fps): every metric column of the table, for all 8 runs; dances and flower
    visits do happen (the comparisons are not of zeros)."""
    folder, _ = swept
    rows = table_rows(folder / "out")
    every = round(FPS / 10.0)  # SAMPLE_HZ = 10 per second
    assert every == 3
    danced = visited = 0
    for r in rows:
        seed, dance, n = (r[f"axis.{k}"] for k in AXES)
        loaded = parse_scene(BASE.format(seed=seed, mix=MIX[n], dance=dance), "busy (independent)")
        path = tmp_path / f"run-{r['run']}.npz"
        record.record(record.SceneRun.from_scene(loaded, device="cpu", fps=FPS), path, round(SECONDS * FPS))
        with np.load(path, allow_pickle=False) as z:
            traj = {k: z[k] for k in z.files if not k.startswith("attrs.")}
            enums = {k: z[k] for k in z.files if k.startswith("attrs.enums.")}
            traj["species"] = [str(s) for s in z["attrs.species"]]
        traj["enums"] = {}
        for k, v in enums.items():
            _, _, group, name = k.split(".")
            traj["enums"].setdefault(group, {})[name] = int(v)
        assert traj["pos_cm"].shape == (61, n, 3)
        want = independent_metrics(traj, n, every)
        metric_cols = [c for c in r if not c.startswith("axis.") and c not in ("run", "status", "error", "wall_s")]
        assert sorted(metric_cols) == sorted(want), r["run"]
        for c in metric_cols:
            assert r[c] == pytest.approx(want[c], rel=1e-5, abs=1e-9), (r["run"], c, r[c], want[c])
        assert r["wall_s"] > 0
        danced += want["dance_s_per_butterfly"] > 0
        visited += want["flower_visits_per_butterfly"] > 0
        if dance == 0.0:
            assert want["dance_s_per_butterfly"] == 0
    assert danced >= 2 and visited >= 6


def test_a_plot_has_a_legend_only_when_its_lines_differ_by_another_axis(tmp_path, monkeypatch):
    """A one-axis sweep draws one line per metric and no legend (its one label would be the metric's name, which
    the y axis already says); a two-axis sweep labels each line with the second axis's value."""
    import matplotlib.pyplot as plt

    from warpfly.sweep import plot_metrics

    figs = []
    monkeypatch.setattr(plt, "close", lambda fig=None: figs.append(fig))
    one = [{"run": f"r{i}", "axis.a": a, "speed": float(i)} for i, a in enumerate([1, 2])]
    plot_metrics(one, tmp_path / "one", ["a"])
    two = [{"run": f"r{i}", "axis.a": a, "axis.b": b, "speed": float(i)}
           for i, (a, b) in enumerate(itertools.product([1, 2], [3, 4]))]
    plot_metrics(two, tmp_path / "two", ["a", "b"])
    try:
        assert len(figs) == 2 and (tmp_path / "one" / "speed.png").is_file()
        assert figs[0].axes[0].get_legend() is None
        assert [t.get_text() for t in figs[1].axes[0].get_legend().get_texts()] == ["b=3", "b=4"]
    finally:
        monkeypatch.undo()
        plt.close("all")
