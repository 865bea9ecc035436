"""The README's GPU sentence, from the raw logs of benchmarks/gpu_figures.sh (issue 33): no figure typed by hand.

    python benchmarks/readme_figures.py           # rewrite the sentence between <!-- gpu-figures --> markers
    python benchmarks/readme_figures.py --check   # exit 1 if the README's sentence is not what the logs say

Reads every run folder under RESULTS (each a gpu_figures.sh $OUT: gpu.txt, pipeline.txt, scale.json,
look_ab.json) and quotes each figure as the range over the runs; tests/test_gpu_figures_doc.py runs the check.
"""

from __future__ import annotations

import argparse
import json
import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results" / "2026-12-24-h100"
README = ROOT / "README.md"
MARK = re.compile(r"(<!-- gpu-figures -->)(.*?)(<!-- /gpu-figures -->)", re.S)
SUBSTEP_HZ = 12000.0


def span(values: list[float], fmt: str) -> str:
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def sci_span(values: list[float], digits: int) -> str:
    """4.75-4.90e10: the range's mantissas over the larger's power of ten."""
    e = math.floor(math.log10(max(values)))
    return span([v / 10**e for v in values], f"{{:.{digits}f}}") + f"e{e}"


def read(results: Path) -> dict:
    card, pipe, e2e6, e2e5, big = None, [], [], [], []
    for run in sorted(p for p in results.iterdir() if p.is_dir()):
        gpu = (run / "gpu.txt").read_text() if (run / "gpu.txt").exists() else ""
        m = re.search(r"^(NVIDIA [^,]+),", gpu, re.M)
        card = card or (m[1] if m else None)
        if (run / "pipeline.txt").exists():
            for line in (run / "pipeline.txt").read_text().splitlines():
                m = re.match(r"\s*(\d{6,})\s+[\d.]+\s+([\d.e+]+)\s", line)
                if m and "(generic)" not in line:
                    pipe.append(float(m[2]))
        if (run / "scale.json").exists():
            for o in json.loads((run / "scale.json").read_text()):
                if o["n"] == 1_000_000 and o.get("end_to_end_fps"):
                    e2e6.append(o["end_to_end_fps"])
                if o["n"] >= 10_000_000:
                    big.append((o["n"], o["device_used_GB"], o.get("end_to_end_fps")))
        if (run / "look_ab.json").exists():
            d = json.loads((run / "look_ab.json").read_text())
            e2e5 += [r["fps_end_to_end"] for r in d["rows"] if r["variant"].endswith("(default)")]
    if not (card and pipe and e2e6 and e2e5 and big):
        raise SystemExit(f"{results}: a figure is missing (card {card}, pipeline {pipe}, 1e6 {e2e6}, 1e5 {e2e5}, "
                         f"1e7 {big})")
    # the date is the folder name's start: results/<date>-<machine>
    return {"card": card, "pipe": pipe, "e2e6": e2e6, "e2e5": e2e5, "big": big, "date": results.name[:10]}


def sentence(f: dict) -> str:
    n, gb, fps = max(f["big"])
    rt = [v / SUBSTEP_HZ for v in f["pipe"]]
    return (f"on one {f['card']} ({f['date']}), 1e5 butterflies over 1e5 flowers render at 1080p at "
            f"{span(f['e2e5'], '{:.0f}')} frames/s end to end with the default look (shadows, motion blur; "
            f"simulate, draw, encode; butterflies a few pixels wide are rasterised by a Warp kernel into GL's frame, "
            f"see [docs/rendering.md](docs/rendering.md)), 1e6 at {span(f['e2e6'], '{:.0f}')}; the full simulation "
            f"pipeline (behaviours, neighbours, 200 flight substeps per frame) runs {sci_span(f['pipe'], 2)} "
            f"butterfly-substeps/s ({sci_span(rt, 1)} butterflies in real time at 12 kHz), and "
            f"1e{round(math.log10(n))} butterflies fit one card ({gb:.1f} GB, {fps:.1f} frames/s at 1080p)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    text = README.read_text()
    if not MARK.search(text):
        raise SystemExit(f"{README}: no <!-- gpu-figures --> markers")
    new = MARK.sub(lambda m: m[1] + sentence(read(RESULTS)) + m[3], text)
    if args.check:
        if new != text:
            print(f"{README}: the GPU sentence is not what {RESULTS} says; run benchmarks/readme_figures.py")
            sys.exit(1)
        return
    README.write_text(new)


if __name__ == "__main__":
    main()
