"""``warpfly experiment`` and ``warpfly tune``: the paper's experiments and the parameter search."""

from __future__ import annotations

from pathlib import Path

import click

from ..options import FiniteFloat
from . import main


@main.command()
@click.argument("name", metavar="EXPERIMENT", type=click.Choice(["table1", "claims", "species", "course"]))
@click.option("--seconds", type=FiniteFloat(min=0.1), help="simulated time (table1 60, claims 12, species 20, course 60)")
@click.option("--protocol", type=click.Choice(["fixed", "controlled"]), default=None,
              help="table1 only: one reading instead of both (fixed first, then controlled)")
@click.option("--pitch-model", type=click.Choice(["paper", "dynamic"]), default="paper", show_default=True,
              help="table1 and claims: the paper's prescribed body pitch, or the dynamic pitch (beyond the paper)")
@click.option("--plot", "plot", default=None, help="also write a PNG plot to this path")
@click.option("--json", "as_json", is_flag=True, help="print the results as one JSON document instead of a table")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda or cuda:N")
def experiment(name, seconds, protocol, pitch_model, plot, as_json, device):
    """Reproduce the paper's experiments: table1 (feathering/pitching, Table 1), claims (Table 1's claims in every
    species), species (Fig. 14: straight course per species), course (Fig. 15: eight control points).

    \b
    table1 flies Table 2's Ageha with each row's feathering and pitching angles, from rest at the top of the
    stroke, for --seconds; speeds are along the course (+x), averaged over 0.2 s. The paper says only "Table 2's
    Ageha parameters"; both readings are printed, or the one --protocol names:
      fixed       the controller off, every row at the same flapping: the controller's level-flight command for
                  Table 2's Ageha (eq. 10-12 at psi_v = 0: +53.6/-45.0 deg, 11.57 Hz, offset 0), heading +x:
                  only the wing motion differs between the rows; nothing holds the height
      controlled  the paper's controller on a straight level course (a control point kept 200 cm ahead at the
                  start height): amplitude, frequency and head offset are the controller's (eq. 10-14); each
                  row's mean body pitch, mean offset and height change show how it got its speed
    --pitch-model dynamic flies the opt-in dynamic body pitch (beyond the paper) instead of the paper's
    prescribed pitching (docs/calibration.md, "Table 1 protocol"; docs/model.md)."""
    import json

    from .. import experiments
    from ..errors import ConfigError
    from ..io import atomic_output, check_output_path
    from ..runtime import resolve_device

    if protocol is not None and name != "table1":
        raise ConfigError(f"--protocol = {protocol!r}: applies to table1 only, not {name}")
    if pitch_model != "paper" and name not in ("table1", "claims"):
        raise ConfigError(f"--pitch-model = {pitch_model!r}: applies to table1 and claims only, not {name}")
    if plot is not None and name == "claims":
        raise ConfigError(f"--plot = {plot!r}: claims has no plot (its table is the result)")
    plot_path = None if plot is None else check_output_path(plot, (".png",), "--plot")
    device = resolve_device(device)
    fn = getattr(experiments, name)
    kwargs = {"device": device}
    if seconds is not None:
        kwargs["seconds"] = seconds
    if name in ("table1", "claims"):
        kwargs["pitch_model"] = pitch_model
    protocols = [protocol] if protocol else list(experiments.TABLE1_PROTOCOLS) if name == "table1" else [None]
    results = []
    for k, p in enumerate(protocols):
        kw = kwargs | ({} if p is None else {"protocol": p})
        if plot_path is not None and k == 0:  # the plot (of the first table) replaces an earlier one once complete
            with atomic_output(plot_path) as tmp:
                results.append(fn(**kw, plot=tmp))
            results[-1]["plot"] = str(plot_path)
        else:
            results.append(fn(**kw))
    if as_json:
        doc = results[0] if len(results) == 1 else {"experiment": name, "tables": results}
        click.echo(json.dumps(doc, indent=2))
    else:
        click.echo("\n\n".join(experiments.format_table(r) for r in results))
        if plot_path is not None:
            click.echo(f"plot: {plot_path}")

@main.command()
@click.argument("objective")
@click.option("--out", "out", default=None, help="species TOML to write (default: tuned-SPECIES.toml)")
@click.option("--name", "name", default=None, help="the species' name in the TOML (default: the objective's species)")
@click.option("--candidates", type=click.IntRange(min=2), help="candidates per round (objective's search.candidates)")
@click.option("--rounds", type=click.IntRange(min=1, max=20), help="search rounds (objective's search.rounds)")
@click.option("--seconds", type=click.FloatRange(min=0, min_open=True), help="simulated time per flight [s] (objective's search.seconds)")
@click.option("--seed", type=int, help="random seed of the search (objective's search.seed)")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda or cuda:N")
@click.option("--workers", type=click.IntRange(min=1), default=None,
              help="fly each round as this many slices, Ray tasks on a local Ray of as many CPUs")
@click.option("--ray", "ray_address", default=None, help="fly each round's slices on the Ray cluster at ADDRESS")
@click.option("--gpus-per-task", type=click.FloatRange(min=0), default=0.0, show_default=True,
              help="with --workers/--ray: GPUs per slice (with --device cuda)")
@click.option("--json", "as_json", is_flag=True, help="print the best candidate's targets as one JSON document")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar or summary")
def tune(objective, out, name, candidates, rounds, seconds, seed, device, workers, ray_address, gpus_per_task,
         as_json, quiet):
    """Automatic parameter tuning (the paper's future work): fly thousands of candidate parameter sets of one
    species as one batch, score them against the targets of OBJECTIVE (an objective TOML file, or a shipped one:
    ageha, monshiro, ruri_tateha, ichimonji_seseri), and write the best as a species TOML a scene can load.
    With --workers or --ray each round's candidates are split into slices flown as Ray tasks (pip install
    "warpfly[cluster]"); the result is the same as one batch's. The file format: docs/calibration.md,
    "warpfly tune"."""
    import json

    from .. import tune as tn
    from ..errors import ConfigError
    from ..io import atomic_output, check_distinct, check_output_path
    from ..progress import Progress
    from ..runtime import resolve_device

    obj = tn.load_objective(objective)
    over = {k: v for k, v in (("candidates", candidates), ("rounds", rounds), ("seconds", seconds), ("seed", seed))
            if v is not None}
    if over:
        obj = tn.with_search(obj, **over)
    out_path = check_output_path(out or f"tuned-{name or obj.name}.toml", (".toml",), "--out")
    if Path(objective).is_file():
        check_distinct({"--out": out_path}, {"OBJECTIVE": objective})
    device = resolve_device(device)
    if gpus_per_task and not (workers or ray_address):
        raise ConfigError(f"--gpus-per-task {gpus_per_task}: only with --workers or --ray")
    if gpus_per_task and not device.startswith("cuda"):
        raise ConfigError(f"--gpus-per-task {gpus_per_task}: the slices fly on the CPU (--device {device})")
    bar = Progress(obj.samples() * obj.search.rounds, unit="sample", quiet=quiet,
                   desc=f"warpfly tune {obj.name}: {obj.search.rounds} x {obj.search.candidates} candidates")
    if workers or ray_address:
        from ..cluster import import_ray, tune_on_ray

        import_ray("warpfly tune --workers")  # before any work: a clear error if Ray is missing
        try:
            result = tune_on_ray(obj, address=ray_address, workers=workers, slices=workers, gpus_per_task=gpus_per_task,
                                 device=device, progress=bar.update)
        finally:
            bar.close()
    else:
        result = tn.run(obj, device=device, progress=bar.update)
        bar.close()
    with atomic_output(out_path) as tmp:
        tmp.write_text(tn.result_toml(result, name), encoding="utf-8")
    report = result.report()
    if as_json:
        click.echo(json.dumps({"objective": obj.where, "out": str(out_path), "score": float(result.scores[result.best_index]),
                               "parameters": result.params[result.best_index], "targets": report}, indent=2))
    elif not quiet:
        click.echo(tn.format_report(result))
        click.echo(f"wrote {out_path}")
