"""A sweep's output folder: ``runs/RUN.json`` per finished run (named by the id of its axis values), checked when a
sweep resumes into it; ``sweep.json`` (what the runs were made with); the table (``results.csv``,
``results.parquet``) and one plot per metric (``plots/METRIC.png``). Everything is written atomically."""

from __future__ import annotations

import hashlib
import json
import math
import os
import re
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import ConfigError
from .io import atomic_output

if TYPE_CHECKING:
    from .sweep import Sweep

__all__ = ["check_out_dir", "check_state", "finished", "plot_metrics", "run_id", "write_json", "write_state",
           "write_table"]


def run_id(key: dict) -> str:
    """A run's id: of its axis values (``Run.key``), so a resumed sweep knows which combinations are done."""
    return hashlib.sha1(json.dumps(key, sort_keys=True).encode()).hexdigest()[:12]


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
