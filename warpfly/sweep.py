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
"""

from __future__ import annotations

import hashlib
import itertools
import json
import math
import os
import re
import time
import tomllib
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator

from .cluster import check_address, ray_session
from .errors import ConfigError, SimulationError
from . import signals
from .io import atomic_output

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


def run_id(key: dict) -> str:
    """A run's id: of its axis values (``Run.key``), so a resumed sweep knows which combinations are done."""
    return hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]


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
def check_out_dir(out: Path) -> None:
    """A sweep writes into a new folder or one it wrote before (it holds sweep.json), never over other files."""
    if out.exists():
        if not out.is_dir():
            raise ConfigError(f"--out = {str(out)!r}: exists and is not a folder")
        if any(out.iterdir()) and not (out / "sweep.json").is_file():
            raise ConfigError(f"--out = {str(out)!r}: the folder holds other files (a sweep writes into a new folder "
                              "or into its own earlier output)")
    elif not out.parent.is_dir():
        raise ConfigError(f"--out = {str(out)!r}: the folder {str(out.parent)!r} does not exist")
    if not os.access(out if out.exists() else out.parent, os.W_OK | os.X_OK):
        raise ConfigError(f"--out = {str(out)!r}: not writable")


RUN_FILE = re.compile(r"[0-9a-f]{12}\.json")
RUN_FIELDS = ("run", "status", "error")


def fingerprint(sweep: Sweep) -> dict:
    """What a finished run's result depends on besides its axis values (its id): a resumed sweep whose file or
    base scene changed any of these would mix results of two experiments in one table."""
    spec = sweep.spec
    return {"seconds": spec.seconds, "fps": spec.fps, "device": spec.device, "metrics": list(spec.metrics),
            "scene_sha256": hashlib.sha256(sweep.scene_text.encode("utf-8")).hexdigest()}


def _no_constant(name: str):
    raise ValueError(f"{name} is not strict JSON")


def check_state(sweep: Sweep, out: Path) -> None:
    """Before a sweep resumes into ``out``: its runs must have been made by this sweep file and base scene as they
    are now (:func:`fingerprint`), and every run file must be sound (:func:`finished`); else a ConfigError."""
    runs = finished(out)
    if not runs:
        return
    state = out / "sweep.json"
    where = f"--out = {str(out)!r}: sweep.json"
    try:
        old = json.loads(state.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except FileNotFoundError:
        raise ConfigError(f"{where}: missing, but runs/ holds {len(runs)} finished runs: it cannot be told what "
                          "they were made with; use a new --out") from None
    except (OSError, UnicodeDecodeError, ValueError) as err:
        raise ConfigError(f"{where}: not a JSON file ({err}); use a new --out") from None
    if not isinstance(old, dict):
        raise ConfigError(f"{where}: not a JSON object; use a new --out")
    now = fingerprint(sweep)
    for key, value in now.items():
        if key not in old:
            raise ConfigError(f"{where}: {key}: not recorded (an older warpfly's sweep, or tampered with): it cannot be "
                              f"told that its {len(runs)} finished runs match {sweep.where}; use a new --out")
        if old[key] != value:
            what = ("the base scene changed" if key == "scene_sha256" else
                    f"{key} = {json.dumps(old[key])} there, {json.dumps(value)} in {sweep.where} now")
            raise ConfigError(f"--out = {str(out)!r}: its {len(runs)} finished runs were made with another sweep: "
                              f"{what}; the table would mix both. Use a new --out, or remove {str(out / 'runs')!r} "
                              "to run every combination again")
    finished(out, sweep=sweep)  # each run's length too


def finished(out: Path, retry_failed: bool = False, sweep: Sweep | None = None) -> dict[str, dict]:
    """The results already in ``out/runs`` (failed ones left out with ``retry_failed``), each file validated: a
    JSON object whose ``run`` is its name and the id of its axis values, a known status, numbers (or null) for
    every metric and, with ``sweep``, a run of its length. A damaged one is a ConfigError naming the file and
    the entry. Hidden files (a killed driver's temporary ones) are not results."""
    done = {}
    folder = out / "runs"
    if not folder.is_dir():
        return done
    for f in sorted(folder.iterdir()):
        if f.name.startswith(".") or not RUN_FILE.fullmatch(f.name):
            continue
        r = _read_run(f, f"--out = {str(out)!r}: runs/{f.name}", sweep)
        if not (retry_failed and r["status"] != "ok"):
            done[r["run"]] = r
    return done


def _read_run(f: Path, where: str, sweep: Sweep | None) -> dict:
    def bad(why: str):
        raise ConfigError(f"{where}: {why} (a damaged or foreign run file: remove it to run its combination again)")

    try:
        r = json.loads(f.read_text(encoding="utf-8"), parse_constant=_no_constant)
    except (OSError, UnicodeDecodeError, ValueError) as err:
        bad(f"not a JSON file ({err})")
    if not isinstance(r, dict):
        bad(f"not a JSON object but a {type(r).__name__}")
    for key in RUN_FIELDS:
        if key not in r:
            bad(f"{key}: missing")
        if not isinstance(r[key], str):
            bad(f"{key} = {r[key]!r}: not a string")
    if r["run"] != f.stem:
        bad(f"run = {r['run']!r}: not the file's name")
    key = {k.removeprefix("axis."): v for k, v in r.items() if k.startswith("axis.")}
    if run_id(key) != r["run"]:
        bad(f"its axis values {json.dumps(key, sort_keys=True)} are not those of run {r['run']}")
    if r["status"] not in ("ok", "failed"):
        bad(f"status = {r['status']!r}: not 'ok' or 'failed'")
    for k, v in r.items():
        if k in RUN_FIELDS or k.startswith("axis."):
            continue
        if v is not None and (isinstance(v, bool) or not isinstance(v, (int, float))):
            bad(f"{k} = {json.dumps(v)}: not a number")
    if r["status"] == "ok":
        for k in ("butterflies", "simulated_s"):
            if not isinstance(r.get(k), (int, float)):
                bad(f"{k}: missing")
        if sweep is not None:
            fps = sweep.spec.fps
            want = max(1, round(sweep.spec.seconds * fps)) / fps
            if not abs(r["simulated_s"] - want) <= 0.5 / fps:
                bad(f"simulated_s = {r['simulated_s']:g}: this sweep's runs simulate {want:g} s (a run of another "
                    "sweep file, or one edited since)")
    return r


def strict(doc):
    """``doc`` with every non-finite float as None (strict JSON has no NaN or Infinity)."""
    if isinstance(doc, float):
        return doc if math.isfinite(doc) else None
    if isinstance(doc, dict):
        return {k: strict(v) for k, v in doc.items()}
    if isinstance(doc, (list, tuple)):
        return [strict(v) for v in doc]
    return doc


def write_json(path: Path, doc) -> None:
    with atomic_output(path) as tmp:
        tmp.write_text(json.dumps(strict(doc), indent=2, allow_nan=False, default=str))


def write_state(sweep: Sweep, out: Path) -> None:
    """``out/sweep.json`` (the sweep file's fields and :func:`fingerprint`) and the ``runs`` folder."""
    (out / "runs").mkdir(parents=True, exist_ok=True)
    write_json(out / "sweep.json", {"sweep": sweep.where, "scene": sweep.scene_where, **sweep.spec.model_dump(),
                                    **fingerprint(sweep)})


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
        with ray_session("warpfly sweep", ray_address, workers) as session:
            _run_todo(session, sweep, todo, out, summary, progress)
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
    except KeyboardInterrupt as err:  # Ctrl-C, or SIGTERM / SIGHUP (warpfly.signals)
        summary["interrupted"] = True
        summary["signal"] = signals.number(err)
        session.cancel(list(pending))
    finally:
        bar.close()


def write_table(results: list[dict], out: Path, axes: list[str]) -> None:
    """results.csv and results.parquet (one row per run), and one plot per metric under plots/."""
    import pyarrow as pa
    import pyarrow.csv as pacsv
    import pyarrow.parquet as pq

    if not results:
        return
    columns = list(dict.fromkeys(k for r in results for k in r))
    rows = sorted(results, key=lambda r: json.dumps([r.get(f"axis.{a}") for a in axes], sort_keys=True, default=str))
    table = pa.table({c: [_cell(r.get(c)) for r in rows] for c in columns})
    with atomic_output(out / "results.csv") as tmp:
        pacsv.write_csv(table, str(tmp))
    with atomic_output(out / "results.parquet") as tmp:
        pq.write_table(table, str(tmp))
    plot_metrics(rows, out / "plots", axes)


def _cell(v):
    """Table cells: axis values that are lists or tables as JSON text, None for missing numbers."""
    if isinstance(v, (list, dict)):
        return json.dumps(v)
    return v


def plot_metrics(rows: list[dict], folder: Path, axes: list[str]) -> None:
    """One PNG per numeric metric: the metric against the first axis, a line per combination of the others."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    folder.mkdir(exist_ok=True)
    metric_cols = [c for c in dict.fromkeys(k for r in rows for k in r)
                   if not c.startswith("axis.") and c not in ("run", "status", "error", "butterflies", "simulated_s")]
    x_axis = f"axis.{axes[0]}"
    xs = list(dict.fromkeys(json.dumps(r.get(x_axis), default=str) for r in rows))
    for col in metric_cols:
        if not any(isinstance(r.get(col), (int, float)) and not isinstance(r.get(col), bool) for r in rows):
            continue
        fig, ax = plt.subplots(figsize=(6, 3.6))
        groups: dict[str, list] = {}
        for r in rows:
            label = ", ".join(f"{a}={json.dumps(r.get(f'axis.{a}'), default=str)}" for a in axes[1:]) or col
            groups.setdefault(label, []).append(r)
        for label, rs in list(groups.items())[:12]:
            pts = [(xs.index(json.dumps(r.get(x_axis), default=str)), r.get(col)) for r in rs
                   if isinstance(r.get(col), (int, float))]
            if pts:
                ax.plot(*zip(*sorted(pts)), marker="o", label=label)
        ax.set_xticks(range(len(xs)), [x.strip('"') for x in xs], rotation=20, fontsize=8)
        ax.set_xlabel(axes[0])
        ax.set_ylabel(col)
        if len(groups) > 1:
            ax.legend(fontsize=7)
        fig.tight_layout()
        with atomic_output(folder / f"{col}.png") as tmp:
            fig.savefig(tmp, dpi=100, format="png")
        plt.close(fig)
