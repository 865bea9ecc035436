"""docs/blender.md's side-by-side frame and costs, generated.

    python benchmarks/blender_doc.py run [--frames 2] [--samples 16]   # render, save the log and the images
    python benchmarks/blender_doc.py doc                                # the doc's generated block from the log

``run`` renders the built-in meadow at 1280 x 720 from frame START (the flyby among the flowers) with pyrender
and with Cycles (``--samples`` per pixel, denoised) on this machine, saves the timings in
``benchmarks/results/DATE-cpu-blender/log.json`` and both first frames side by side (each at half size) as
``docs/img/blender-side-by-side.png``; ``doc`` writes the block between ``<!-- blender-costs -->`` and
``<!-- /blender-costs -->`` in docs/blender.md from the newest log (tests/test_blender_doc.py checks it)."""

from __future__ import annotations

import argparse
import datetime as dt
import json
import os
import platform
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "blender.md"
IMAGE = ROOT / "docs" / "img" / "blender-side-by-side.png"
START = 48  # 2 s into the meadow's flyby
MARK = ("<!-- blender-costs -->", "<!-- /blender-costs -->")


def newest_log() -> Path:
    logs = sorted(ROOT.glob("benchmarks/results/*-cpu-blender/log.json"))
    if not logs:
        raise SystemExit("no benchmarks/results/*-cpu-blender/log.json: run `python benchmarks/blender_doc.py run` first")
    return logs[-1]


def run(frames: int, samples: int) -> Path:
    from PIL import Image, ImageDraw

    from warpfly.blender.job import render_blender
    from warpfly.render import render_job
    from warpfly.scene import load_scene

    loaded = load_scene("meadow", {"render": {"width": 1280, "height": 720}})
    day = dt.date.today().isoformat()
    folder = ROOT / "benchmarks" / "results" / f"{day}-cpu-blender"
    folder.mkdir(exist_ok=True)
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        pyr = render_job(loaded, tmp / "pyrender", frames=frames, start_frame=START, quiet=True)
        cyc = render_blender(loaded, tmp / "cycles", engine="cycles", samples=samples, frames=frames,
                             start_frame=START, quiet=True)
        a, b = (Image.open(tmp / n / "frame_000000.png").convert("RGB").resize((640, 360), Image.LANCZOS)
                for n in ("pyrender", "cycles"))
    ms = pyr["ms_per_frame"]
    log = {
        "date": day,
        "machine": f"{platform.node()}: {os.cpu_count()} CPUs ({platform.processor() or platform.machine()})",
        "load_average": os.getloadavg(), "scene": "meadow", "width": 1280, "height": 720, "start_frame": START,
        "frames": frames, "samples": samples,
        "pyrender": {"gl_renderer": pyr["gl_renderer"], "render_s_per_frame": sum(v for k, v in ms.items()
                                                                                   if k != "simulation") / 1000.0,
                     "simulation_s_per_frame": ms["simulation"] / 1000.0, "msaa_samples": pyr["samples"]},
        "cycles": {"render_device": cyc["render_device"], "frame_seconds": cyc["frame_seconds"],
                   "simulation_s_per_frame": cyc["ms_per_frame"]["simulation"] / 1000.0,
                   "scene_s": cyc["ms_per_frame"]["scene"] * frames / 1000.0},
        "command": f"python benchmarks/blender_doc.py run --frames {frames} --samples {samples}",
    }
    (folder / "log.json").write_text(json.dumps(log, indent=2) + "\n")
    sheet = Image.new("RGB", (1280, 360))
    sheet.paste(a, (0, 0))
    sheet.paste(b, (640, 0))
    draw = ImageDraw.Draw(sheet)
    draw.text((8, 6), "pyrender", fill=(255, 255, 255))
    draw.text((648, 6), f"Cycles, {samples} samples, denoised", fill=(255, 255, 255))
    IMAGE.parent.mkdir(exist_ok=True)
    sheet.save(IMAGE, format="PNG")
    return folder / "log.json"


def block(log: dict) -> str:
    """The doc's generated block: the costs measured, as sentences and a table."""
    c, p = log["cycles"], log["pyrender"]
    first, rest = c["frame_seconds"][0], c["frame_seconds"][1:]
    steady = sum(rest) / len(rest) if rest else first
    return (f"Measured {log['date']} by `{log['command']}` on {log['machine']} (shared with other jobs: load "
            f"average {log['load_average'][0]:.1f}), the meadow (300 butterflies, 300 flowers) at "
            f"{log['width']}x{log['height']} from frame {log['start_frame']}, {log['frames']} frames:\n\n"
            "| renderer | s per frame (rendering) | notes |\n|---|---|---|\n"
            f"| pyrender ({p['gl_renderer']}) | {p['render_s_per_frame']:.2f} | {p['msaa_samples']}x MSAA, "
            f"sub-frame poses for the blur |\n"
            f"| Cycles ({c['render_device']}) | {steady:.1f} (the first: {first:.1f}) | {log['samples']} samples, "
            f"OpenImageDenoise, motion blur, global illumination |\n\n"
            f"Not counted: simulating the world to frame {log['start_frame']} (both), and on the Cycles path "
            f"writing the USD stage as it goes, then Blender's import of it and the scene's set-up "
            f"({c['scene_s']:.1f} s); the first Cycles frame also loads its kernels. A GPU's cost could not be "
            "measured: this machine has none, and bpy 5.0.1 is built for CPython 3.11 only while the GPU machines lent "
            "to this work run Python 3.12 (with no network to fetch another); no GPU number is given.\n")


def doc() -> None:
    log = json.loads(newest_log().read_text())
    text = DOC.read_text()
    a, b = text.index(MARK[0]) + len(MARK[0]), text.index(MARK[1])
    DOC.write_text(text[:a] + "\n" + block(log) + text[b:])


def main(argv=None) -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    sub = ap.add_subparsers(dest="what", required=True)
    r = sub.add_parser("run")
    r.add_argument("--frames", type=int, default=2)
    r.add_argument("--samples", type=int, default=16)
    sub.add_parser("doc")
    args = ap.parse_args(argv)
    if args.what == "run":
        print(run(args.frames, args.samples))
    else:
        doc()


if __name__ == "__main__":
    sys.exit(main())
