"""The ``warpfly`` command line."""

from __future__ import annotations

import sys

import click

from .errors import WarpflyError


class _Group(click.Group):
    """Prints user errors (bad scene, bad option, blow-up) as one clear message, never a traceback."""

    def invoke(self, ctx):
        try:
            return super().invoke(ctx)
        except WarpflyError as err:
            click.echo(f"warpfly: error: {err}", err=True)
            sys.exit(2)


def parse_mix(text: str) -> list[tuple[str, int]]:
    """'ageha:10,monshiro:5' -> [('ageha', 10), ('monshiro', 5)]; a bare name means 1."""
    from .errors import ConfigError

    out = []
    for part in text.split(","):
        part = part.strip()
        if not part:
            continue
        name, _, count = part.partition(":")
        try:
            k = int(count) if count else 1
        except ValueError:
            raise ConfigError(f"--species {text!r}: count {count!r} of {name!r} is not a whole number") from None
        if k < 1:
            raise ConfigError(f"--species {text!r}: count of {name!r} must be at least 1, got {k}")
        out.append((name.strip(), k))
    if not out:
        raise ConfigError(f"--species {text!r}: name at least one species")
    return out


@click.group(cls=_Group, context_settings={"help_option_names": ["-h", "--help"]})
@click.version_option(package_name="warpfly")
def main():
    """warpfly: butterfly swarms by the flight model of Anzai et al. (IPSJ 2000), on NVIDIA Warp."""
    from .runtime import quiet_warp

    quiet_warp()


@main.command()
@click.option("--scene", "scene", default=None, help="simulate a scene file or shipped scene (behaviours included) instead of --species")
@click.option("--species", "mix", default="ageha:1,monshiro:1,ruri_tateha:1,ichimonji_seseri:1", show_default=True,
              help="species mix, NAME[:COUNT],... (Table 2 presets: ageha, monshiro, ruri_tateha, ichimonji_seseri)")
@click.option("--seconds", type=click.FloatRange(min=0, min_open=True), default=1.0, show_default=True, help="simulated time [s]")
@click.option("--fps", type=click.FloatRange(min=1, max=12000), default=60.0, show_default=True, help="recorded frames per second")
@click.option("--seed", type=int, default=None, help="random seed of the initial placement (default 0, or the scene's)")
@click.option("--coefficients", default="dickinson1999", show_default=True, help="lift/drag preset")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda or cuda:N")
@click.option("--out", "out", default="trajectory.npz", show_default=True, help="output .npz file")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar or summary")
def simulate(scene, mix, seconds, fps, seed, coefficients, device, out, quiet):
    """Simulate butterflies and write their trajectory (positions, velocities, wing angles, flight modes, and
    with --scene the behaviour states, per frame) to an .npz file. Without --scene: the --species mix in level
    manual flight from random positions."""
    import numpy as np
    from tqdm import tqdm

    from .io import check_output_path
    from .species import get_species
    from .swarm import Swarm
    from .trajectory import Recorder, save_npz
    from .trajectory import simulate as run

    out_path = check_output_path(out, (".npz",), "--out")
    if scene is not None:
        _simulate_scene(scene, seconds, fps, seed, device, out_path, quiet)
        return
    seed = 0 if seed is None else seed
    pairs = parse_mix(mix)
    species = [get_species(name) for name, _ in pairs]
    sid = np.concatenate([np.full(k, i) for i, (_, k) in enumerate(pairs)])
    rng = np.random.default_rng(seed)
    n = sid.size
    pos = np.column_stack([rng.uniform(-50, 50, n), rng.uniform(-50, 50, n), rng.uniform(80, 120, n)])
    swarm = Swarm(species, sid, pos, yaw_deg=rng.uniform(-180, 180, n), phase=rng.uniform(0, 1, n),
                  coefficients=coefficients, device=device)
    frames = max(1, round(seconds * fps))
    bar = tqdm(total=frames, unit="frame", disable=quiet or not sys.stderr.isatty())
    rec = run(swarm, seconds, fps, Recorder(), progress=bar.update)
    bar.close()
    meta = {"species": [name for name, _ in pairs], "species_id": sid.tolist(), "seed": seed, "dt": swarm.dt,
            "fps": fps, "device": swarm.device, "coefficients": swarm.coefficients.name}
    save_npz(out_path, rec, meta)
    if not quiet:
        click.echo(f"wrote {out_path}: {n} butterflies, {len(rec.time)} frames, {swarm.time:.3f} s simulated")


def _simulate_scene(scene, seconds, fps, seed, device, out_path, quiet):
    """`simulate --scene`: a scene's world (behaviours included), recorded per frame."""
    from tqdm import tqdm

    from .runtime import resolve_device
    from .scene import load_scene
    from .trajectory import save_npz
    from .trajectory import simulate as run
    from .world import World

    device = resolve_device(device)
    over = {"render": {"fps": fps}} | ({"population": {"seed": seed}} if seed is not None else {})
    loaded = load_scene(scene, over)
    seed = loaded.scene.population.seed
    world = World(loaded, device=device, fps=fps)
    bar = tqdm(total=max(1, round(seconds * fps)), unit="frame", disable=quiet or not sys.stderr.isatty())
    rec = run(world, seconds, progress=bar.update)
    bar.close()
    meta = {"scene": loaded.where, "species": loaded.species_names, "species_id": world.swarm.species_id_np.tolist(),
            "seed": seed, "dt": world.swarm.dt, "fps": fps, "device": world.device}
    save_npz(out_path, rec, meta)
    if not quiet:
        click.echo(f"wrote {out_path}: {world.n} butterflies, {len(rec.time)} frames, {world.time:.3f} s simulated")


@main.command()
@click.argument("scene", required=False)
@click.option("--out", "out", default="warpfly.mp4", show_default=True,
              help="output: a .mp4 file (H.264, yuv420p) or a folder for a PNG sequence")
@click.option("--width", type=int, help="frame width [px] (scene's render.width)")
@click.option("--height", type=int, help="frame height [px] (scene's render.height)")
@click.option("--fps", type=float, help="frames per second (scene's render.fps)")
@click.option("--seconds", type=float, help="clip length [s] (scene's render.seconds)")
@click.option("--frames", type=click.IntRange(min=1), help="number of frames (instead of --seconds)")
@click.option("--seed", type=int, help="population seed (scene's population.seed)")
@click.option("--butterflies", type=click.IntRange(min=1), help="scale the scene's species mix to this many butterflies "
              "(the ground and the flower field grow with them, keeping the scene's density)")
@click.option("--keep-world", is_flag=True, help="with --butterflies: keep the scene's world and flowers (denser swarm)")
@click.option("--samples", type=click.Choice(["0", "2", "4", "8"]), help="anti-aliasing samples per pixel, 0 = off (scene's render.samples)")
@click.option("--far", "far_level", type=click.Choice(["auto", "instanced", "merged", "splat"]),
              help="how butterflies and flowers a few pixels wide are drawn (scene's render.far; auto: splat on CUDA)")
@click.option("--camera", "camera_mode", type=click.Choice(["fixed", "orbit", "follow", "flyby"]),
              help="camera mode (flyby: along the scene's camera.path_cm, or a loop through the swarm)")
@click.option("--camera-position", nargs=3, type=float, help="fixed camera position X Y Z [cm]")
@click.option("--look-at", nargs=3, type=float, help="camera target X Y Z [cm]")
@click.option("--follow", "follow_index", type=click.IntRange(min=0), help="follow butterfly N (implies --camera follow)")
@click.option("--device", default="cpu", show_default=True, help="simulation device: cpu, cuda or cuda:N")
@click.option("--preview", is_flag=True, help="instead of the video: a contact sheet of 12 evenly spaced frames at a "
              "third of the size, as OUT-preview.png (OUT.mp4) or OUT/preview.png (a folder)")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar or summary")
def render(scene, out, width, height, fps, seconds, frames, seed, butterflies, keep_world, samples, far_level, camera_mode,
           camera_position, look_at, follow_index, device, preview, quiet):
    """Render SCENE (a scene file, or a shipped scene name; default: the built-in meadow) offscreen to a video."""
    from pathlib import Path

    from .errors import ConfigError
    from .render import render_job
    from .runtime import resolve_device
    from .scene import load_scene, scale_population
    from .video import check_output

    check_output(Path(out))
    device = resolve_device(device)
    over: dict = {}
    rnd = {k: v for k, v in (("width", width), ("height", height), ("fps", fps), ("seconds", seconds),
                             ("samples", None if samples is None else int(samples)), ("far", far_level)) if v is not None}
    if rnd:
        over["render"] = rnd
    if seed is not None:
        over["population"] = {"seed": seed}
    cam = {}
    if follow_index is not None:
        cam |= {"mode": "follow", "follow_index": follow_index}
    if camera_mode:
        cam["mode"] = camera_mode
    if camera_position:
        cam["position_cm"] = list(camera_position)
    if look_at:
        cam["look_at_cm"] = list(look_at)
    if cam:
        over["camera"] = cam
    loaded = load_scene(scene)
    if butterflies is not None:
        for key, value in scale_population(loaded.scene, butterflies, keep_density=not keep_world).items():
            over[key] = over.get(key, {}) | value
    if over:
        loaded = load_scene(scene, over)
    if preview:
        from .render.job import preview_path, render_preview

        sheet = preview_path(Path(out))
        if not sheet.parent.is_dir():
            raise ConfigError(f"--out = {out!r}: the folder {str(sheet.parent)!r} does not exist")
        res = render_preview(loaded, sheet, device=device, frames=frames)
        if not quiet:
            click.echo(f"wrote {res['output']}: frames {', '.join(map(str, res['frames']))} in {res['seconds']:.1f} s")
        return
    meta = render_job(loaded, out, device=device, frames=frames, quiet=quiet)
    if not quiet:
        t = meta["ms_per_frame"]
        click.echo(f"wrote {meta['output']}: {meta['frames']} frames {meta['width']}x{meta['height']} at {meta['fps']:g} fps, "
                   f"{meta['butterflies']} butterflies, {meta['flowers']} flowers ({meta['gl_renderer']}); ms/frame: "
                   + ", ".join(f"{k} {v:.1f}" for k, v in t.items() if k != "splat" or meta["far_level"] == "splat"))


@main.command()
@click.argument("name", type=click.Choice(["table1", "species", "course"]))
@click.option("--seconds", type=click.FloatRange(min=0.1), help="simulated time (table1 60, species 20, course 60)")
@click.option("--plot", "plot", default=None, help="PNG plot path (default: warpfly-NAME.png)")
@click.option("--json", "as_json", is_flag=True, help="print the results as one JSON document instead of a table")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda or cuda:N")
def experiment(name, seconds, plot, as_json, device):
    """Reproduce the paper's experiments: table1 (feathering/pitching, Table 1), species (Fig. 14: straight
    course per species), course (Fig. 15: eight control points)."""
    import json

    from . import experiments
    from .io import check_output_path
    from .runtime import resolve_device

    plot_path = check_output_path(plot or f"warpfly-{name}.png", (".png",), "--plot")
    device = resolve_device(device)
    fn = getattr(experiments, name)
    kwargs = {"device": device, "plot": plot_path}
    if seconds is not None:
        kwargs["seconds"] = seconds
    result = fn(**kwargs)
    result["plot"] = str(plot_path)
    if as_json:
        click.echo(json.dumps(result, indent=2))
    else:
        click.echo(experiments.format_table(result))
        click.echo(f"plot: {plot_path}")


@main.command()
@click.argument("name", required=False)
def scenes(name):
    """List the shipped scenes, or print scene NAME (to copy and change: warpfly scenes meadow > mine.toml)."""
    from importlib import resources

    from .errors import ConfigError
    from .scene import shipped_scenes

    names = shipped_scenes()
    if name is None:
        click.echo("\n".join(names))
        return
    if name not in names:
        raise ConfigError(f"scene {name!r}: not a shipped scene ({', '.join(names)})")
    click.echo(resources.files("warpfly.scenes").joinpath(f"{name}.toml").read_text(encoding="utf-8"), nl=False)


@main.command()
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda or cuda:N")
@click.option("--sizes", default=None, help="populations for the simulation, comma-separated (CPU 100,1000,10000; CUDA 10000,...,4000000)")
@click.option("--render-sizes", default=None, help="populations for rendering (CPU 100,1000,10000; CUDA 10000,100000,1000000); 0 = none")
@click.option("--behaviour-sizes", default=None, help="populations for the behaviour/neighbour cost (CPU 1000,10000,100000; CUDA 10000,100000,1000000); 0 = none")
@click.option("--frames", type=click.IntRange(min=1), default=3, show_default=True, help="timed frames per measurement (at least; simulation cases run for >= 0.5 s)")
@click.option("--e2e-frames", type=click.IntRange(min=1), default=40, show_default=True,
              help="timed end-to-end frames per rendering size (after 10 to start the encoder)")
@click.option("--json", "as_json", is_flag=True, help="print the results as one JSON document")
def bench(device, sizes, render_sizes, behaviour_sizes, frames, e2e_frames, as_json):
    """Simulation and rendering throughput, variants side by side in one run (see BENCHMARKS.md)."""
    import json

    from . import bench as b
    from .errors import ConfigError
    from .runtime import resolve_device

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
    res = b.run(device, sim, ren, frames=frames, sizes_behaviour=beh, e2e_frames=e2e_frames)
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

    from .sweep import load_sweep, run_sweep

    sw = load_sweep(sweep_file)
    out_path = Path(out or f"sweep-{sw.spec.name}")
    res = run_sweep(sw, out_path, ray_address=ray_address, workers=workers, retry_failed=retry_failed,
                    progress=not quiet and sys.stderr.isatty())
    if not quiet:
        click.echo(f"{res['out']}: {res['runs']} runs ({res['skipped']} done before, {res['ran']} run now, "
                   f"{res['failed']} failed); table {res.get('table')}")
    if res["interrupted"]:
        click.echo("warpfly: interrupted; finished runs are kept: run the same command again to resume", err=True)
        sys.exit(130)


if __name__ == "__main__":
    main()
