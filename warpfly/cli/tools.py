"""``warpfly scenes``, ``warpfly bench`` and ``warpfly sweep``."""

from __future__ import annotations

import sys

import click

from . import main


@main.command()
@click.argument("name", required=False)
@click.option("--schema", is_flag=True, help="print the scene file's JSON schema (every field, its type and default)")
def scenes(name, schema):
    """List the shipped scenes (what each is: its population, flowers and clip), or print scene NAME (to copy
    and change: warpfly scenes meadow > mine.toml)."""
    from ..errors import ConfigError

    if schema:
        import json

        from ..scenedoc import json_schema

        if name is not None:
            raise ConfigError(f"--schema: prints the schema of every scene file; not with a scene name ({name!r})")
        click.echo(json.dumps(json_schema(), indent=2))
        return
    texts = shipped_scene_texts()
    if name is None:
        rows = [scene_summary(n, t) for n, t in texts.items()]
        width = max(len(n) for n in texts)
        for n, row in zip(texts, rows):
            click.echo(f"{n:<{width}}  {row['description']}\n{'':<{width}}  {row['butterflies']} butterflies "
                       f"({', '.join(f'{k} {v}' for k, v in row['mix'].items() if v)}), {row['flowers']} flowers, "
                       f"{row['seconds']:g} s at {row['fps']:g} fps, {row['width']}x{row['height']}")
        return
    if name not in texts:
        from ..species import did_you_mean

        raise ConfigError(f"scene {name!r}: not a shipped scene ({', '.join(texts)}){did_you_mean(name, texts, True)}")
    click.echo(texts[name], nl=False)


def shipped_scene_texts() -> dict[str, str]:
    """Shipped scene name -> its TOML text, by name (warpfly.scene.shipped_scenes without importing it)."""
    from importlib import resources

    folder = resources.files("warpfly.scenes")
    return {x.name.removesuffix(".toml"): x.read_text(encoding="utf-8")
            for x in sorted(folder.iterdir(), key=lambda x: x.name) if x.name.endswith(".toml")}


def scene_summary(name: str, text: str) -> dict:
    """What ``warpfly scenes`` says of a shipped scene: the file's first comment line, the population (by
    species), the flowers (procedural and explicit), the clip (seconds, fps, size). Read from the TOML (a fast
    start); a field the file leaves out is the scene model's default (tests/test_first_minutes.py checks these
    against the loaded scene)."""
    import tomllib

    data = tomllib.loads(text)
    described = next((ln.lstrip("#").strip() for ln in text.splitlines() if ln.startswith("#")), "")
    pop, fl, r = data.get("population", {}), data.get("flowers", {}), data.get("render", {})

    def default(table, field):
        from ..scene import Scene

        return getattr(getattr(Scene(), table), field)

    def get(raw, table, field):
        return raw[field] if field in raw else default(table, field)

    mix = get(pop, "population", "mix")
    flowers = get(fl, "flowers", "count") + len(fl.get("explicit", []))
    return {"name": name, "description": described, "mix": dict(mix), "butterflies": sum(mix.values()),
            "flowers": flowers, "seconds": get(r, "render", "seconds"), "fps": get(r, "render", "fps"),
            "width": get(r, "render", "width"), "height": get(r, "render", "height")}


@main.command()
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda or cuda:N")
@click.option("--sizes", default=None, help="populations for the simulation, comma-separated (CPU 100,1000,10000; CUDA 10000,...,4000000)")
@click.option("--render-sizes", default=None, help="populations for rendering (CPU 100,1000,10000; CUDA 10000,100000,1000000); 0 = none")
@click.option("--behaviour-sizes", default=None, help="populations for the behaviour/neighbour cost (CPU 1000,10000,100000; CUDA 10000,100000,1000000); 0 = none")
@click.option("--frames", type=click.IntRange(min=1), default=3, show_default=True, help="timed frames per measurement (at least; simulation cases run for >= 0.5 s)")
@click.option("--e2e-frames", type=click.IntRange(min=1), default=40, show_default=True,
              help="timed end-to-end frames per rendering size (after 10 to start the encoder)")
@click.option("--peer", type=click.Choice(["eager", "compile", "none"]), default="eager", show_default=True,
              help="on CUDA: the flight model as PyTorch array code beside the kernel (eager, torch.compile, or none)")
@click.option("--json", "as_json", is_flag=True, help="print the results as one JSON document")
def bench(device, sizes, render_sizes, behaviour_sizes, frames, e2e_frames, peer, as_json):
    """Simulation and rendering throughput, variants side by side in one run (see BENCHMARKS.md)."""
    import json

    from .. import bench as b
    from ..errors import ConfigError
    from ..runtime import resolve_device

    device = resolve_device(device)
    cuda = device.startswith("cuda")

    def parse(text, default, name):
        if text is None:
            return default
        try:
            vals = [int(float(x)) for x in text.split(",") if x.strip()]
        except ValueError:
            raise ConfigError(f"{name} = {text!r}: expected comma-separated whole numbers") from None
        if any(v < 0 for v in vals):
            raise ConfigError(f"{name} = {text!r}: populations cannot be negative")
        return [v for v in vals if v > 0]

    sim = parse(sizes, [10_000, 100_000, 1_000_000, 4_000_000] if cuda else [100, 1000, 10_000], "--sizes")
    ren = parse(render_sizes, [10_000, 100_000, 1_000_000] if cuda else [100, 1000, 10_000], "--render-sizes")
    beh = parse(behaviour_sizes, [10_000, 100_000, 1_000_000] if cuda else [1000, 10_000, 100_000], "--behaviour-sizes")
    res = b.run(device, sim, ren, frames=frames, sizes_behaviour=beh, e2e_frames=e2e_frames, peer=peer)
    click.echo(json.dumps(res, indent=2) if as_json else b.format_results(res))

@main.command()
@click.argument("sweep_file", metavar="SWEEP.toml")
@click.option("--out", "out", default=None, help="output folder (default: sweep-NAME); rerun to resume")
@click.option("--ray", "ray_address", default=None, help="join a Ray cluster at ADDRESS (default: start a local Ray)")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="local Ray: CPUs to use (default: all)")
@click.option("--retry-failed", is_flag=True, help="run again the runs that failed last time")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar or summary")
def sweep(sweep_file, out, ray_address, workers, retry_failed, quiet):
    """Run every combination of a sweep file's axes (scene fields by dotted path, seeds, coefficient presets,
    population sizes) as Ray tasks and gather their metrics (mean speed per species, flower visits, dance time,
    nearest-neighbour distance, blow-ups, wall time) into results.csv / results.parquet and one plot per metric.
    Finished runs are kept as they finish: an interrupted sweep resumes where it stopped."""
    from pathlib import Path

    from ..sweep import load_sweep, run_sweep

    sw = load_sweep(sweep_file)
    out_path = Path(out or f"sweep-{sw.spec.name}")
    res = run_sweep(sw, out_path, ray_address=ray_address, workers=workers, retry_failed=retry_failed,
                    progress=not quiet and sys.stderr.isatty())
    if not quiet:
        click.echo(f"{res['out']}: {res['runs']} runs ({res['skipped']} done before, {res['ran']} run now, "
                   f"{res['failed']} failed); table {res.get('table')}")
    if res["interrupted"]:
        from .. import signals

        click.echo(f"warpfly: interrupted ({signals.name(res['signal'])}); finished runs are kept: run the same "
                   "command again to resume", err=True)
        sys.exit(128 + res["signal"])
