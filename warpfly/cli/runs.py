"""``warpfly simulate``, ``warpfly render`` and ``warpfly export``: fly a scene and write an output."""

from __future__ import annotations

import click

from ..io import check_distinct
from ..options import SEED_MAX, FiniteFloat
from ..plan import existing as _file
from ..plan import scene_options
from . import main

SPECIES_COUNT_MAX = 100_000_000  # as a scene's population.mix
CHECKPOINT_EVERY_S = 300.0  # --checkpoint without --checkpoint-every: this often [s of wall time]


@main.command()
@click.option("--scene", "scene", default=None, help="simulate a scene file or shipped scene (behaviours included) instead of --species")
@click.option("--species", "mix", default="ageha:1,monshiro:1,ruri_tateha:1,ichimonji_seseri:1", show_default=True,
              help="species mix, NAME[:COUNT],... (Table 2 presets: ageha, monshiro, ruri_tateha, ichimonji_seseri)")
@click.option("--seconds", type=FiniteFloat(min=0, min_open=True), default=None,
              help="simulated time [s] (default 1, or with --scene the scene's render.seconds)")
@click.option("--fps", type=FiniteFloat(min=1, max=12000), default=None,
              help="recorded frames per second (default 60, or with --scene the scene's render.fps)")
@click.option("--seed", type=click.IntRange(0, SEED_MAX), default=None,
              help="random seed of the initial placement (default 0, or the scene's)")
@click.option("--coefficients", default=None, help="lift/drag preset (default: warpfly.coefficients.DEFAULT, wang2004_re1000)")
@click.option("--device", default="cpu", show_default=True, help="cpu, cuda or cuda:N")
@click.option("--out", "out", default="trajectory.npz", show_default=True,
              help="output: .zarr (streamed, chunked, compressed) or .npz")
@click.option("--checkpoint", "checkpoint_path", default=None, help="save the complete state to this .npz file "
              "every --checkpoint-every seconds and at the end (resume with --resume)")
@click.option("--checkpoint-every", "checkpoint_every", type=FiniteFloat(min=0, min_open=True), default=None,
              help=f"seconds of wall time between checkpoints (default {CHECKPOINT_EVERY_S:g})")
@click.option("--resume", "resume_path", default=None, help="continue the run of this checkpoint into its output")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar or summary")
def simulate(scene, mix, seconds, fps, seed, coefficients, device, out, checkpoint_path, checkpoint_every, resume_path,
             quiet):
    """Simulate butterflies and write their trajectory (positions, velocities, wing angles, flight modes, and
    with --scene the behaviour states, per frame) to a .zarr folder or an .npz file, streamed as the run goes.
    Without --scene: the --species mix in level manual flight from random positions."""
    from .. import guard
    from ..errors import ConfigError
    from ..outputs import check
    from ..progress import Progress

    if checkpoint_every is not None and checkpoint_path is None and resume_path is None:
        raise ConfigError("--checkpoint-every: needs --checkpoint PATH")
    ctx = click.get_current_context()
    given = [k for k in ctx.params if ctx.get_parameter_source(k) == click.core.ParameterSource.COMMANDLINE]
    if resume_path is not None:
        extra = [k for k in given if k not in ("resume_path", "device", "quiet", "checkpoint_every")]
        if extra:
            raise ConfigError(f"--resume: continues the checkpointed run as it was; not with {_option(extra[0])}")
        from .. import record
        from ..runtime import resolve_device

        device = resolve_device(device) if "device" in given else None
        run, meta = record.load_run(resume_path, device)  # validates the checkpoint before any work
        rec = meta["record"]
        check(rec["out"], "simulate")  # .zarr or .npz (warpfly.outputs)
        check_distinct({"the checkpoint's output": rec["out"]}, {"--resume": resume_path})
        with Progress(rec["frames"], initial=run.frame, desc="warpfly simulate", quiet=quiet) as bar:
            run, out_path = record.resume(resume_path, device=device, progress=bar.update, every_s=checkpoint_every)
    else:
        out_path = check(out, "simulate")  # .zarr or .npz (warpfly.outputs)
        if checkpoint_path is not None:
            from .. import checkpoint

            checkpoint.check_path(checkpoint_path)
        check_distinct({"--out": out, "--checkpoint": checkpoint_path}, {"--scene": _file(scene)})
        if scene is not None:
            from ..options import load_with_options, option_overrides

            # through the one option -> scene field table (warpfly.plan): checked as options, blamed as options
            opts, over = option_overrides(scene_options({"seed": seed, "fps": fps}))
            loaded = load_with_options(scene, over, opts)
            fps = fps or loaded.scene.render.fps
            seconds = seconds or loaded.scene.render.seconds
            n, flowers = sum(loaded.scene.population.mix.values()), len(loaded.flowers["height"])
        else:
            fps, seconds = fps or 60.0, seconds or 1.0
            pairs = parse_mix(mix)
            n, flowers = sum(k for _, k in pairs), 0
        from .. import record
        from ..kernels.types import SUBSTEPS_PER_SECOND
        from ..runtime import resolve_device

        device = resolve_device(device)
        frames = max(1, round(seconds * fps))
        guard.check(guard.estimate_simulate(n, frames, max(1, round(SUBSTEPS_PER_SECOND / fps)), scene=scene is not None,
                                            flowers=flowers, on_cuda=device.startswith("cuda")),
                    device=device, out=out_path, quiet=quiet)
        if scene is not None:
            run = record.SceneRun.from_scene(loaded, device=device, fps=fps)
        else:
            from ..coefficients import DEFAULT as DEFAULT_COEFFICIENTS

            run = record.SpeciesRun(pairs, seed=0 if seed is None else seed, coefficients=coefficients or DEFAULT_COEFFICIENTS,
                                    fps=fps, device=device)
        every = (checkpoint_every or CHECKPOINT_EVERY_S) if checkpoint_path is not None else None
        with Progress(frames, desc="warpfly simulate", quiet=quiet) as bar:
            record.record(run, out_path, frames, checkpoint_path=checkpoint_path, every_s=every, progress=bar.update)
    if not quiet:
        click.echo(f"wrote {out_path}: {run.swarm.n} butterflies, {run.frame + 1} frames, {run.swarm.time:.3f} s simulated")

@main.command()
@click.argument("scene", required=False)
@click.option("--out", "out", default="warpfly.mp4", show_default=True,
              help="output: a .mp4 file (H.264, yuv420p) or a folder for a PNG sequence")
@click.option("--encoder", type=click.Choice(["libx264", "h264_nvenc"]), default=None,
              help="H.264 encoder of an MP4: libx264 (CPU) or h264_nvenc (the GPU's; scene's render.encoder)")
@click.option("--width", type=int, help="frame width [px] (scene's render.width)")
@click.option("--height", type=int, help="frame height [px] (scene's render.height)")
@click.option("--fps", type=FiniteFloat(), help="frames per second (scene's render.fps)")
@click.option("--seconds", type=FiniteFloat(), help="clip length [s] (scene's render.seconds)")
@click.option("--frames", type=click.IntRange(min=1), help="number of frames (instead of --seconds)")
@click.option("--seed", type=click.IntRange(0, SEED_MAX), help="population seed (scene's population.seed)")
@click.option("--butterflies", type=click.IntRange(min=1), help="scale the scene's species mix to this many butterflies "
              "(the ground and the flower field grow with them, keeping the scene's density)")
@click.option("--keep-world", is_flag=True, help="with --butterflies: keep the scene's world and flowers (denser swarm)")
@click.option("--samples", type=click.IntRange(min=0), help="pyrender: anti-aliasing samples per pixel, 0/2/4/8, 0 = off "
              "(scene's render.samples); cycles/eevee: samples per pixel (default 64)")
@click.option("--engine", type=click.Choice(["pyrender", "cycles", "eevee"]), default="pyrender", show_default=True,
              help="pyrender (fast), or Blender's Cycles or EEVEE (film quality; docs/blender.md)")
@click.option("--f-stop", "f_stop", type=FiniteFloat(min=0), help="cycles/eevee: the f-number for depth of field "
              "(default 0: none), focused on what the camera looks at")
@click.option("--far", "far_level", type=click.Choice(["auto", "instanced", "merged", "splat"]),
              help="how butterflies and flowers a few pixels wide are drawn (scene's render.far; auto: splat on CUDA)")
@click.option("--camera", "camera_mode", type=click.Choice(["fixed", "orbit", "follow", "flyby"]),
              help="camera mode (flyby: along the scene's camera.path_cm, or a loop through the swarm)")
@click.option("--camera-position", nargs=3, type=FiniteFloat(), help="fixed camera position X Y Z [cm]")
@click.option("--look-at", nargs=3, type=FiniteFloat(), help="camera target X Y Z [cm]")
@click.option("--follow", "follow_index", type=click.IntRange(min=0), help="follow butterfly N (implies --camera follow)")
@click.option("--device", default="cpu", show_default=True, help="simulation device: cpu, cuda or cuda:N")
@click.option("--start-frame", "start_frame", type=click.IntRange(min=0), default=0, show_default=True,
              help="first frame to draw (0 = the initial state); the world gets there by simulating (with --from: "
              "directly); with --frames M a window of the clip")
@click.option("--from", "from_path", default=None, help="replay a trajectory (simulate --scene ... --out run.zarr) "
              "instead of simulating: its scene, with this command's camera and render options")
@click.option("--checkpoint", "checkpoint_path", default=None, help="render in segments, saving the complete state "
              "to this .npz file after each (about every --checkpoint-every seconds); resume with --resume")
@click.option("--checkpoint-every", "checkpoint_every", type=FiniteFloat(min=0, min_open=True), default=None,
              help="seconds of wall time between checkpoints (default 300)")
@click.option("--resume", "resume_path", default=None, help="continue the render of this checkpoint")
@click.option("--chunks", type=click.IntRange(min=1), default=None,
              help="render the clip as this many windows of frames on Ray workers, joined without re-encoding "
                   "(pip install \"warpfly[cluster]\")")
@click.option("--ray", "ray_address", default=None, help="with --chunks: join the Ray cluster at ADDRESS (default: a local Ray)")
@click.option("--workers", type=click.IntRange(min=1), default=None, help="with --chunks, a local Ray: CPUs (default: all)")
@click.option("--gpus-per-chunk", type=FiniteFloat(min=0), default=0.0, show_default=True,
              help="with --chunks: GPUs each window asks Ray for (with --device cuda)")
@click.option("--preview", is_flag=True, help="instead of the video: a contact sheet of 12 evenly spaced frames at a "
              "third of the size, as OUT-preview.png (OUT.mp4) or OUT/preview.png (a folder)")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar or summary")
def render(scene, out, encoder, width, height, fps, seconds, frames, seed, butterflies, keep_world, samples, engine, f_stop,
           far_level, camera_mode,
           camera_position, look_at, follow_index, device, start_frame, from_path, checkpoint_path, checkpoint_every,
           resume_path, chunks, ray_address, workers, gpus_per_chunk, preview, quiet):
    """Render SCENE (a scene file, or a shipped scene name; default: the built-in meadow) offscreen to a video."""
    from pathlib import Path

    from ..errors import ConfigError
    from ..plan import RenderPlan, render_plan

    # (Warp, pyrender and the GL stack are imported once the options and the scene are known good: an error in
    # either comes before any of that work)
    ctx = click.get_current_context()
    given = [k for k, v in ctx.params.items() if ctx.get_parameter_source(k) == click.core.ParameterSource.COMMANDLINE]
    if resume_path is not None:
        from ..runtime import resolve_device

        extra = [k for k in given if k not in ("resume_path", "device", "quiet")]
        if extra:
            raise ConfigError(f"--resume: continues the checkpointed render as it was; not with {_option(extra[0])}")
        plan = RenderPlan(None, None, source="checkpoint", checkpoint=resume_path, quiet=quiet,
                          device=resolve_device(device) if "device" in given else None)
        _render_summary(plan.execute(), quiet)
        return
    if checkpoint_every is not None and checkpoint_path is None:
        raise ConfigError("--checkpoint-every: needs --checkpoint PATH")
    blender = None  # --engine cycles/eevee: what render_blender is told beyond the scene
    if engine != "pyrender":  # (checked, and bpy found, before any work)
        from ..blender import cli_options

        blender = cli_options(engine, samples, f_stop, [_option(k) for k in ("checkpoint_path", "preview", "far_level")
                                                        if k in given])
        ctx.params["samples"] = None  # (the scene's render.samples is pyrender's anti-aliasing)
    elif f_stop is not None:
        raise ConfigError("--f-stop: needs --engine cycles or eevee")
    for name in ("ray_address", "workers", "gpus_per_chunk"):
        if name in given and chunks is None:
            raise ConfigError(f"{_option(name)}: needs --chunks K")
    if chunks is not None:
        for name in ("from_path", "checkpoint_path"):
            if name in given:
                raise ConfigError(f"--chunks: not with {_option(name)}")
    if preview:
        for name in ("from_path", "checkpoint_path", "chunks", "start_frame"):
            if name in given:
                raise ConfigError(f"--preview: not with {_option(name)}")
    if from_path is not None:
        extra = [k for k in given if k in ("scene", "fps", "seconds", "seed", "butterflies", "keep_world", "checkpoint_path")]
        if extra:
            raise ConfigError(f"--from: the trajectory's scene and frames are replayed; not with {_option(extra[0])}")
    plan = render_plan(scene, out, ctx.params, blender=blender, every_s=CHECKPOINT_EVERY_S)
    if plan.source == "replay":
        _render_summary(plan.execute(), quiet)
        return
    loaded, device = plan.loaded, plan.device
    from .. import guard
    from ..kernels.types import SUBSTEPS_PER_SECOND
    from ..world import window_length

    if preview:
        from ..render.job import preview_path, render_preview

        sheet = preview_path(Path(out))
        if not sheet.parent.is_dir():
            raise ConfigError(f"--out = {out!r}: the folder {str(sheet.parent)!r} does not exist")
        res = render_preview(loaded, sheet, device=device, frames=frames)
        if not quiet:
            click.echo(f"wrote {res['output']}: frames {', '.join(map(str, res['frames']))} in {res['seconds']:.1f} s")
        return
    r = loaded.scene.render
    n_frames = window_length(loaded.scene, frames, start_frame)
    guard.check(guard.estimate_render(sum(loaded.scene.population.mix.values()), start_frame + n_frames,
                                      max(1, round(SUBSTEPS_PER_SECOND / r.fps)), flowers=len(loaded.flowers["height"]),
                                      width=r.width, height=r.height, samples=r.samples,  # (pyrender's estimate)
                                      png=plan.sink.kind == "png", on_cuda=device.startswith("cuda")),
                device=device, out=Path(out), quiet=quiet or chunks is not None or blender is not None)
    # (quiet with chunks: the time is split; with Blender: the estimate is pyrender's, its own bar times the frames)
    _render_summary(plan.execute(), quiet)

def _render_summary(meta: dict, quiet: bool) -> None:
    if not quiet:
        from ..progress import clock

        t = meta["ms_per_frame"]
        took = ""
        if meta.get("wall_seconds") is not None:
            took = f" in {clock(meta['wall_seconds'])}" + (f" (start-up {clock(meta['startup_seconds'])})"
                                                           if meta.get("startup_seconds") is not None else "")
        click.echo(f"wrote {meta['output']}: {meta['frames']} frames {meta['width']}x{meta['height']} at {meta['fps']:g} fps, "
                   f"{meta['butterflies']} butterflies, {meta['flowers']} flowers ({meta['gl_renderer']}){took}; ms/frame: "
                   + ", ".join(f"{k} {v:.1f}" for k, v in t.items() if k != "splat" or meta["far_level"] == "splat"))

@main.command()
@click.argument("scene", required=False)
@click.option("--out", "out", default="warpfly.usd", show_default=True,
              help="output: .usd / .usdc (binary), .usda (text), or with --format glb a .glb")
@click.option("--format", "fmt", type=click.Choice(["usd", "glb"]), default=None,
              help="usd: the animated clip; glb: one frame (--start-frame) as glTF binary (default: from --out)")
@click.option("--seconds", type=FiniteFloat(min=0, min_open=True), help="clip length [s] (scene's render.seconds)")
@click.option("--frames", type=click.IntRange(min=1), help="number of frames (instead of --seconds)")
@click.option("--start-frame", "start_frame", type=click.IntRange(min=0), default=0, show_default=True,
              help="first frame exported (0 = the initial state; glb: the frame exported)")
@click.option("--seed", type=click.IntRange(0, SEED_MAX), help="population seed (scene's population.seed)")
@click.option("--butterflies", type=click.IntRange(min=1), help="scale the scene's species mix to this many butterflies")
@click.option("--from", "from_path", default=None, help="export a trajectory (simulate --scene ... --out run.zarr) "
              "instead of simulating")
@click.option("--device", default="cpu", show_default=True, help="simulation device: cpu, cuda or cuda:N")
@click.option("--f-stop", "f_stop", type=FiniteFloat(min=0), default=0.0, show_default=True,
              help="USD: the camera's f-number (0: no depth of field), focused on what it looks at")
@click.option("-q", "--quiet", is_flag=True, help="no progress bar or summary")
def export(scene, out, fmt, seconds, frames, start_frame, seed, butterflies, from_path, device, f_stop, quiet):
    """Export SCENE's animated swarm as USD (one PointInstancer per species, body and wings as prototypes, a time
    sample per frame; flowers, obstacles, ground and the camera), or one frame as glTF binary (--format glb)."""
    from pathlib import Path

    from .. import guard
    from ..errors import ConfigError
    from ..outputs import check, kind_of
    from ..progress import Progress
    from ..scene import scale_population

    # the output, the options and the scene checked before Warp, the kernels and USD are imported (a fast error)
    kind = kind_of(check(out, "export"), "export").name  # usd or glb (warpfly.outputs)
    fmt = fmt or kind
    check_distinct({"--out": out}, {"SCENE": _file(scene), "--from": from_path})
    if fmt != kind:
        raise ConfigError(f"--out = {out!r}: --format {fmt} writes {'a .glb' if fmt == 'glb' else '.usd, .usda or .usdc'}")
    if from_path is not None:
        ctx = click.get_current_context()
        bad = [k for k in ("scene", "seconds", "seed", "butterflies")
               if ctx.get_parameter_source(k) == click.core.ParameterSource.COMMANDLINE]
        if bad:
            raise ConfigError(f"--from: the trajectory's scene and frames are exported; not with {_option(bad[0])}")
    else:
        from ..options import load_with_options, option_overrides

        # through the one option -> scene field table (warpfly.plan): checked as options, blamed as options
        opts, over = option_overrides(scene_options({"seconds": seconds, "seed": seed}))
        loaded = load_with_options(scene, over, opts)
        if butterflies is not None:
            for key, value in scale_population(loaded.scene, butterflies).items():
                over[key] = over.get(key, {}) | value
            loaded = load_with_options(scene, over, opts, {"--butterflies": butterflies})
    from .. import export as ex
    from ..kernels.types import SUBSTEPS_PER_SECOND
    from ..runtime import resolve_device

    if fmt == "usd":
        ex.require_usd()
    device = resolve_device(device)
    world = None
    if from_path is not None:
        from ..replay import ReplayWorld
        from ..trajectory import open_trajectory

        traj = open_trajectory(from_path)
        traj.verify()
        loaded = traj.load_scene()
        world = ReplayWorld(traj, loaded, device)
        if frames is None:
            frames = traj.frames - start_frame
    from ..world import window_length

    if fmt == "glb":
        if from_path is not None:
            if start_frame >= traj.frames:
                raise ConfigError(f"--start-frame = {start_frame}: the trajectory has {traj.frames} frames (0 to "
                                  f"{traj.frames - 1})")
        else:
            window_length(loaded.scene, None, start_frame)  # (a frame of the clip, as USD's windows are)
        n_frames = 1
    else:
        n_frames = window_length(loaded.scene, frames, start_frame)
    fps = loaded.scene.render.fps
    guard.check(guard.estimate_export(world.n if world is not None else sum(loaded.scene.population.mix.values()),
                                      n_frames, start_frame, max(1, round(SUBSTEPS_PER_SECOND / fps)),
                                      flowers=len(loaded.flowers["height"]), fmt=fmt,
                                      text=Path(out).suffix.lower() == ".usda", simulate=from_path is None,
                                      on_cuda=device.startswith("cuda")), device=device, out=Path(out), quiet=quiet)
    if fmt == "glb":
        meta = ex.export_glb(loaded, out, device=device, frame=start_frame, world=world)
    else:
        with Progress(n_frames, desc="warpfly export", quiet=quiet) as bar:
            meta = ex.export_usd(loaded, out, device=device, frames=frames, start_frame=start_frame, world=world,
                                 progress=bar.update, f_stop=f_stop)
    if not quiet:
        extra = f", {meta['clips']} clip layers in {meta['frames_folder']}" if meta.get("clips") else ""
        click.echo(f"wrote {meta['output']}: {meta['butterflies']} butterflies, {meta['frames']} frame(s) from frame "
                   f"{meta['start_frame']}{extra}")


def _option(param: str) -> str:
    """A click parameter's option name (``from_path`` -> ``--from``)."""
    names = {"from_path": "--from", "checkpoint_path": "--checkpoint", "resume_path": "--resume", "mix": "--species",
             "ray_address": "--ray",
             "far_level": "--far", "camera_mode": "--camera", "follow_index": "--follow", "scene": "SCENE"}
    return names.get(param, "--" + param.replace("_", "-"))


def parse_mix(text: str) -> list[tuple[str, int]]:
    """'ageha:10,monshiro:5' -> [('ageha', 10), ('monshiro', 5)]; a bare name means 1."""
    from ..errors import ConfigError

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
        if not 1 <= k <= SPECIES_COUNT_MAX:
            raise ConfigError(f"--species {text!r}: count of {name!r} must be from 1 to {SPECIES_COUNT_MAX}, got {k}")
        out.append((name.strip(), k))
    if not out:
        raise ConfigError(f"--species {text!r}: name at least one species")
    return out
