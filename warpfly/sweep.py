"""``warpfly sweep``: many runs of one scene (seeds, scene fields, coefficient presets, population sizes) as Ray
tasks, their metrics in one table.

A sweep file (TOML) names a base scene, the axes to vary (any scene field by its dotted path, and
``butterflies`` for the population size, the world growing with it as ``render --butterflies`` does), how long
each run is simulated and which metrics to collect. Every combination of the axes is one run, one Ray task
(``resources``: CPUs and GPUs per run, fractional GPUs for small swarms). Each finished run is written at once as
``runs/RUN.json`` in the output folder (atomically, by the driver), so a sweep interrupted by Ctrl-C or a lost
worker keeps what finished, and running it again skips those runs. At the end (and on interruption) the runs
are gathered into ``results.csv`` and ``results.parquet`` and one plot per metric (``plots/METRIC.png``).

A run whose simulation blows up is reported in the table (``status = "failed"`` and the error), not fatal to the
sweep; a worker process that dies is retried by Ray (``resources.max_retries``). Without ``--ray`` a local Ray
starts with ``--workers`` CPUs; ``--ray ADDRESS`` joins a cluster (its workers need warpfly installed).

The output folder (run files, state, table, plots) is :mod:`warpfly.sweep_output`.
"""

from __future__ import annotations

import itertools
import json
import math
import time
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .cluster import check_address, ray_session
from .errors import ConfigError, SimulationError
from . import signals
from .sweep_output import (check_out_dir, check_state, finished, plot_metrics, run_id, write_json, write_state,
                           write_table)

__all__ = ["Sweep", "load_sweep", "plot_metrics", "run_one", "run_sweep", "write_json", "write_state"]

MAX_RUNS = 10_000  # combinations a sweep file may have (each is validated up front, and each is a Ray task)
METRICS = ("mean_speed", "flower_visits", "dance_time", "nearest_neighbour", "blowups", "wall_time")
SAMPLE_HZ = 10.0  # metrics sample the swarm this often [1/s]
NN_SAMPLE = 4096  # nearest-neighbour distances from at most this many butterflies per sample


class Resources(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)

    num_cpus: float = Field(1.0, gt=0, description="CPUs per run")
    num_gpus: float = Field(0.0, ge=0, description="GPUs per run (fractional: several small runs share one)")
    max_retries: int = Field(2, ge=0, le=20, description="retries of a run whose worker process died")


Value = bool | int | float | str | list | dict


class SweepSpec(BaseModel):
    """A sweep file."""

    model_config = ConfigDict(extra="forbid", frozen=True)

    name: str = "sweep"
    scene: str = Field("meadow", description="a shipped scene name or a scene file (relative to the sweep file)")
    seconds: float = Field(5.0, gt=0, le=36000, description="simulated time per run [s]")
    fps: float = Field(30.0, gt=0, le=240, description="behaviour frames per second")
    device: str = Field("cpu", description="cpu or cuda (on a GPU worker: the GPU Ray assigns)")
    metrics: list[Literal[METRICS]] = list(METRICS)  # type: ignore[valid-type]
    axes: dict[str, Annotated[list[Value], Field(min_length=1)]] = Field(min_length=1)
    resources: Resources = Resources()

    @field_validator("device")
    @classmethod
    def _device(cls, v: str) -> str:
        if v != "cpu" and v != "cuda" and not v.startswith("cuda:"):
            raise ValueError(f"{v!r}: must be 'cpu' or 'cuda'")
        return v


class Run(BaseModel):
    """One combination of the axes: dotted scene paths -> values, and the population size (or None)."""

    model_config = ConfigDict(frozen=True)

    paths: dict[str, Any]
    butterflies: int | None = None

    @property
    def key(self) -> dict:
        return {**self.paths, **({"butterflies": self.butterflies} if self.butterflies is not None else {})}

    @property
    def id(self) -> str:
        return run_id(self.key)



class Sweep:
    """A validated sweep: its spec, the base scene's text and every run (each checked to make a valid scene)."""

    def __init__(self, spec: SweepSpec, scene_text: str, scene_where: str, where: str):
        self.spec, self.scene_text, self.scene_where, self.where = spec, scene_text, scene_where, where
        names = list(spec.axes)
        count = math.prod(len(spec.axes[k]) for k in names)
        if count > MAX_RUNS:
            sizes = " x ".join(f"{len(spec.axes[k])} ({k})" for k in names)
            raise ConfigError(f"{where}: axes: {count} combinations ({sizes}), more than the {MAX_RUNS} one sweep "
                              "runs; split it into several sweep files (each its own --out) or use fewer values")
        self.runs = []
        for combo in itertools.product(*(spec.axes[k] for k in names)):
            values = dict(zip(names, combo))
            n = values.pop("butterflies", None)
            if n is not None and (not isinstance(n, int) or isinstance(n, bool) or n < 1):
                raise ConfigError(f"{where}: axes.butterflies = {n!r}: must be a whole number >= 1")
            self.runs.append(Run(paths=values, butterflies=n))
        for run in self.runs:  # every run's scene is valid before any work starts
            self.scene(run)

    def scene(self, run: Run):
        from .scene import parse_scene, scale_population

        where = f"{self.scene_where} (sweep {self.where}, run {json.dumps(run.key)})"
        loaded = parse_scene(self.scene_text, where, paths=run.paths)
        if run.butterflies is not None:
            loaded = parse_scene(self.scene_text, where, overrides=scale_population(loaded.scene, run.butterflies),
                                 paths=run.paths)
        return loaded


def load_sweep(path: str | Path) -> Sweep:
    """Reads and validates a sweep file; errors name the file, the field and the value."""
    from .scene import read_scene_text
    from .species import format_validation_error

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"sweep {str(path)!r}: no such file")
    try:
        data = tomllib.loads(p.read_text(encoding="utf-8"))
    except (tomllib.TOMLDecodeError, UnicodeDecodeError) as err:
        raise ConfigError(f"{p}: not a valid TOML file: {err}") from None
    try:
        spec = SweepSpec.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, str(p))) from None
    ref = spec.scene
    local = p.parent / ref
    text, where = read_scene_text(local if ref.endswith(".toml") and local.is_file() else ref)
    return Sweep(spec, text, where, str(p))


# ---------------------------------------------------------------------- one run (on a worker)
def measure(world, seconds: float, metrics=METRICS) -> dict:
    """Simulates ``world`` for ``seconds`` and returns the metrics: mean flying speed per species [cm/s], flower
    visits per butterfly, time dancing per butterfly [s], mean nearest-neighbour distance of flying butterflies
    [cm], blow-ups (0 here: a blow-up raises), wall time [s]."""
    from .kernels.types import Behaviour, Mode

    frames = max(1, round(seconds * world.fps))
    every = max(1, round(world.fps / SAMPLE_HZ))
    names = world.species_names
    sid = world.swarm.species_id_np
    speed_sum = np.zeros(len(names))
    speed_n = np.zeros(len(names))
    dancing = 0
    nn = []
    rng = np.random.default_rng(0)
    t0 = time.perf_counter()
    for k in range(1, frames + 1):
        world.step_frame()
        if k % every:
            continue
        s = world.swarm.state
        flying = s.mode.numpy() != int(Mode.PERCHED)
        if "mean_speed" in metrics:
            v = np.linalg.norm(s.vel.numpy(), axis=1)
            speed_sum += np.bincount(sid[flying], v[flying], minlength=len(names))
            speed_n += np.bincount(sid[flying], minlength=len(names))
        if "dance_time" in metrics and world.behaviour is not None:
            dancing += int(np.count_nonzero(world.behaviour.data.state.numpy() == int(Behaviour.DANCE)))
        if "nearest_neighbour" in metrics and np.count_nonzero(flying) > 1:
            from scipy.spatial import cKDTree

            pts = s.pos.numpy()[flying]
            q = pts if len(pts) <= NN_SAMPLE else pts[rng.choice(len(pts), NN_SAMPLE, replace=False)]
            nn.append(float(np.mean(cKDTree(pts).query(q, k=2)[0][:, 1])))
    wall = time.perf_counter() - t0
    out: dict = {"butterflies": world.n, "simulated_s": world.time}
    sample_dt = every / world.fps
    if "mean_speed" in metrics:
        for k, name in enumerate(names):
            out[f"mean_speed_cm_s.{name}"] = float(speed_sum[k] / speed_n[k]) if speed_n[k] else math.nan
    if "flower_visits" in metrics:
        feeds = world.behaviour.data.feeds.numpy().sum() if world.behaviour is not None else 0
        out["flower_visits_per_butterfly"] = float(feeds) / world.n
    if "dance_time" in metrics:
        out["dance_s_per_butterfly"] = dancing * sample_dt / world.n
    if "nearest_neighbour" in metrics:
        out["nearest_neighbour_cm"] = float(np.mean(nn)) if nn else math.nan
    if "blowups" in metrics:
        out["blowups"] = 0
    if "wall_time" in metrics:
        out["wall_s"] = wall
    return out


def run_one(scene_text: str, scene_where: str, where: str, run: dict, seconds: float, fps: float, device: str,
            metrics: list[str], cpu_threads: int) -> dict:
    """One run of a sweep (what a Ray task executes): the scene with the run's values, simulated and measured.
    A blow-up is a result (``status = "failed"``), not an exception."""
    from .runtime import quiet_warp, resolve_device
    from .world import World

    quiet_warp()
    r = Run.model_validate(run)
    sweep = Sweep.__new__(Sweep)
    sweep.scene_text, sweep.scene_where, sweep.where = scene_text, scene_where, where
    loaded = sweep.scene(r)
    out = {"run": r.id, **{f"axis.{k}": v for k, v in r.key.items()}, "status": "ok", "error": ""}
    try:
        world = World(loaded, device=resolve_device(device), fps=fps)
        world.swarm.stepper.cpu_threads = max(1, cpu_threads)
        out |= measure(world, seconds, metrics)
    except SimulationError as err:
        out |= {"status": "failed", "error": str(err), "blowups": 1}
    return out


# ---------------------------------------------------------------------- the driver
def run_sweep(sweep: Sweep, out: Path, *, ray_address: str | None = None, workers: int | None = None,
              retry_failed: bool = False, progress: bool = True) -> dict:
    """Runs every run of ``sweep`` not yet in ``out`` on Ray and gathers the table; returns a summary (with
    ``interrupted`` and ``signal``, its number, when a signal stopped it)."""
    check_address(ray_address)
    check_out_dir(out)
    check_state(sweep, out)
    write_state(sweep, out)
    done = finished(out, retry_failed, sweep)
    todo = [r for r in sweep.runs if r.id not in done]
    summary = {"runs": len(sweep.runs), "skipped": len(sweep.runs) - len(todo), "ran": 0, "failed": 0,
               "interrupted": False, "signal": 0, "out": str(out)}
    if todo:
        try:
            with ray_session("warpfly sweep", ray_address, workers) as session:
                _run_todo(session, sweep, todo, out, summary, progress)
        except KeyboardInterrupt as err:  # during the runs, or while Ray started or stopped: the finished runs are kept
            summary["interrupted"] = True
            summary["signal"] = signals.number(err)
    results = [r for r in finished(out, sweep=sweep).values() if r["run"] in {x.id for x in sweep.runs}]
    write_table(results, out, list(sweep.spec.axes))
    summary["table"] = str(out / "results.csv")
    return summary


def _run_todo(session, sweep: Sweep, todo: list, out: Path, summary: dict, progress: bool) -> None:
    """The runs ``todo`` as Ray tasks, each result written as it arrives (a failed run recorded, Ctrl-C stops)."""
    from tqdm import tqdm

    ray = session.ray
    spec = sweep.spec
    res = spec.resources
    task = ray.remote(num_cpus=res.num_cpus, num_gpus=res.num_gpus, max_retries=res.max_retries,
                      retry_exceptions=False)(run_one)
    threads = max(1, int(res.num_cpus))
    pending = {task.remote(sweep.scene_text, sweep.scene_where, sweep.where, r.model_dump(), spec.seconds,
                           spec.fps, spec.device, list(spec.metrics), threads): r for r in todo}
    bar = tqdm(total=len(todo), unit="run", desc="warpfly sweep", disable=not progress)
    try:
        while pending:
            ready, _ = ray.wait(list(pending), num_returns=1)
            for ref in ready:
                run = pending.pop(ref)
                try:
                    result = ray.get(ref)
                except Exception as err:  # noqa: BLE001 (a run that raised: reported, the sweep goes on)
                    result = {"run": run.id, **{f"axis.{k}": v for k, v in run.key.items()}, "status": "failed",
                              "error": f"{type(err).__name__}: {err}".splitlines()[0]}
                write_json(out / "runs" / f"{run.id}.json", result)
                summary["ran"] += 1
                summary["failed"] += result["status"] != "ok"
                bar.update(1)
    except KeyboardInterrupt:  # Ctrl-C, or SIGTERM / SIGHUP (warpfly.signals): recorded by run_sweep
        session.cancel(list(pending))
        raise
    finally:
        bar.close()
