"""How long the README's quick start takes: `warpfly render` on the built-in scene, whole processes, on this machine.

    python benchmarks/default_render.py [--rounds 2]   # measure, save benchmarks/results/default_render.json
    python benchmarks/default_render.py --doc          # rewrite the README's and docs/rendering.md's sentences
    python benchmarks/default_render.py --check        # exit 1 if they are not what the saved results say

A run is the command a new user types (`python -m warpfly.cli render -q --out clip.mp4` in an empty folder), timed
from outside the process; the first one starts with an empty Warp kernel cache (what a fresh machine pays),
then the default and `--samples 0` alternate for ``--rounds`` rounds. Each run's sidecar gives its time per
stage. tests/test_default_render_doc.py runs the check, so the documents' figures are the measured ones.
"""

from __future__ import annotations

import argparse
import datetime
import json
import os
import platform
import re
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "default_render.json"
DOCS = (ROOT / "README.md", ROOT / "docs" / "rendering.md")
VARIANTS = {"default": [], "samples 0": ["--samples", "0"]}


def cpu_model() -> str:
    for line in Path("/proc/cpuinfo").read_text().splitlines() if Path("/proc/cpuinfo").exists() else []:
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor() or platform.machine()


def one_run(args: list[str], cache: str) -> dict:
    """One `warpfly render` process in an empty folder with Warp's kernel cache at ``cache``: its wall time and its
    sidecar's figures."""
    with tempfile.TemporaryDirectory() as tmp:
        env = dict(os.environ) | {"WARP_CACHE_PATH": cache}
        t0 = time.perf_counter()
        subprocess.run([sys.executable, "-m", "warpfly.cli", "render", "-q", "--out", "clip.mp4", *args], cwd=tmp,
                       env=env, check=True)
        wall = time.perf_counter() - t0
        side = json.loads((Path(tmp) / "clip.json").read_text())
    return {"wall_s": round(wall, 2), "frames": side["frames"], "size": [side["width"], side["height"]],
            "ms_per_frame": {k: round(v, 1) for k, v in side["ms_per_frame"].items()},
            "gl_renderer": side["gl_renderer"]}


def measure(rounds: int) -> dict:
    runs = []
    with tempfile.TemporaryDirectory() as cache:
        runs.append({"variant": "default", "cold": True} | one_run([], cache))
        print(runs[-1], flush=True)
        for _ in range(rounds):
            for name, args in VARIANTS.items():
                runs.append({"variant": name, "cold": False} | one_run(args, cache))
                print(runs[-1], flush=True)
    commit = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                            text=True).stdout.strip()
    return {"date": datetime.date.today().isoformat(), "commit": commit, "cpu": cpu_model(), "cpus": os.cpu_count(),
            "command": f"python benchmarks/default_render.py --rounds {rounds}", "runs": runs}


def _span(xs: list[float]) -> str:
    lo, hi = min(xs), max(xs)
    return f"{lo:.0f} s" if round(lo) == round(hi) else f"{lo:.0f}-{hi:.0f} s"


def sections(doc: dict) -> dict[str, str]:
    """The documents' sentences from the saved results."""
    runs = doc["runs"]
    default = [r["wall_s"] for r in runs if r["variant"] == "default"]
    cold = [r["wall_s"] for r in runs if r["cold"]]
    s0 = [r["wall_s"] for r in runs if r["variant"] == "samples 0"]
    warm = [r["wall_s"] for r in runs if r["variant"] == "default" and not r["cold"]]
    cpu = re.sub(r"\s+\d+-Core Processor$", "", doc["cpu"])
    ratio = sum(s0) / len(s0) / (sum(warm) / len(warm))
    return {
        "default-render": f"the built-in scene renders in {_span(default)} ({doc['cpus']}-core {cpu}, "
                          f"{doc['date']}; {cold[0]:.0f} s the first time, on an empty kernel cache)",
        "samples-0": f"`samples = 0` takes the default render from {_span(warm)} to {_span(s0)} on a {doc['cpus']}-core "
                     f"CPU-only machine, x{ratio:.2f}",
    }


def render(text: str, doc: dict) -> str:
    for name, body in sections(doc).items():
        pattern = re.compile(rf"(<!-- {name} -->).*?(<!-- /{name} -->)", re.S)
        text = pattern.sub(lambda m: m.group(1) + body + m.group(2), text)
    return text


def stale(doc: dict) -> list[str]:
    """What in the documents is not what ``doc`` (the saved results) says: a document whose sentences differ, or
    a sentence whose markers no document has."""
    texts = {path: path.read_text() for path in DOCS}
    out = [f"{path.relative_to(ROOT)}: its figures differ" for path, text in texts.items() if render(text, doc) != text]
    every = "".join(texts.values())
    return out + [f"no document has <!-- {name} -->" for name in sections(doc) if f"<!-- {name} -->" not in every]


def main() -> None:
    ap = argparse.ArgumentParser()
    ap.add_argument("--rounds", type=int, default=2)
    ap.add_argument("--doc", action="store_true", help="rewrite the documents from the saved results")
    ap.add_argument("--check", action="store_true", help="exit 1 if the documents are not what the results say")
    a = ap.parse_args()
    if a.rounds < 1:
        ap.error(f"--rounds must be at least 1 (got {a.rounds}): the documents quote both variants")
    if not (a.doc or a.check):
        RESULTS.write_text(json.dumps(measure(a.rounds), indent=1) + "\n")
        print(f"wrote {RESULTS.relative_to(ROOT)}; now: python benchmarks/default_render.py --doc")
        return
    doc = json.loads(RESULTS.read_text())
    if a.check:
        if problems := stale(doc):
            sys.exit(f"not what {RESULTS.relative_to(ROOT)} says ({'; '.join(problems)}): "
                     "run python benchmarks/default_render.py --doc")
        return
    for path in DOCS:
        path.write_text(render(path.read_text(), doc))


if __name__ == "__main__":
    main()
