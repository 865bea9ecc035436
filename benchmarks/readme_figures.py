"""The README's "How fast" lines, from the saved results (benchmarks/current_figures.py): no figure typed by hand.

    python benchmarks/readme_figures.py           # rewrite the sentences between <!-- gpu-figures --> and
                                                  # <!-- cpu-figures --> markers
    python benchmarks/readme_figures.py --check   # exit 1 if the README's sentences are not what the results say

The GPU sentence quotes the newest result of each figure on the card of issue 33's targets (current_figures.py's
TARGET_CARD: the pipeline, 1e6 and 1e5 at 1080p end to end, the largest scene), each as the range over its session's
runs; the CPU sentence the real-time butterflies of each CPU machine's newest `warpfly bench`.
tests/test_gpu_figures_doc.py runs the check.
"""

from __future__ import annotations

import argparse
import importlib.util
import math
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "README.md"
MARKS = {name: re.compile(rf"(<!-- {name} -->)(.*?)(<!-- /{name} -->)", re.S) for name in ("gpu-figures", "cpu-figures")}
SUBSTEP_HZ = 12000.0


def _figures():
    spec = importlib.util.spec_from_file_location("current_figures", ROOT / "benchmarks" / "current_figures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def span(values: list[float], fmt: str) -> str:
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def sci_span(values: list[float], digits: int) -> str:
    """4.75-4.90e10: the range's mantissas over the larger's power of ten."""
    e = math.floor(math.log10(max(values)))
    return span([v / 10**e for v in values], f"{{:.{digits}f}}") + f"e{e}"


def read(found: dict, card: str) -> dict:
    """The figures of the README's GPU sentence: the newest of each on ``card``."""
    need = ("pipeline", "e2e_1e6", "look_1e5", "big")
    missing = [f for f in need if (f, card) not in found]
    if missing:
        raise SystemExit(f"no result on {card} for {missing}")
    got = {f: [d for _, d in found[(f, card)]["files"]] for f in need}
    pipe = [d["specialised"][0] for by_n in got["pipeline"] for d in by_n.values() if "specialised" in d]
    big = max(got["big"], key=lambda o: o["n"])
    dates = sorted({found[(f, card)]["date"] for f in need})
    return {"card": card, "pipe": pipe, "e2e6": [o["end_to_end_fps"] for o in got["e2e_1e6"]],
            "e2e5": [v for d in got["look_1e5"] for k, v in d.items() if k.endswith("(default)")],
            "big": (big["n"], big["device_used_GB"], big["end_to_end_fps"]),
            "date": dates[0] if len(dates) == 1 else f"{dates[0]} to {dates[-1]}"}


def sentence(f: dict) -> str:
    n, gb, fps = f["big"]
    rt = [v / SUBSTEP_HZ for v in f["pipe"]]
    return (f"on one {f['card']} ({f['date']}), 1e5 butterflies over 1e5 flowers render at 1080p at "
            f"{span(f['e2e5'], '{:.0f}')} frames/s end to end with the default look (shadows, motion blur; "
            f"simulate, draw, encode; butterflies a few pixels wide are rasterised by a Warp kernel into GL's frame, "
            f"see [docs/rendering.md](docs/rendering.md)), 1e6 at {span(f['e2e6'], '{:.0f}')}; the full simulation "
            f"pipeline (behaviours, neighbours, 200 flight substeps per frame) runs {sci_span(f['pipe'], 2)} "
            f"butterfly-substeps/s ({sci_span(rt, 1)} butterflies in real time at 12 kHz), and "
            f"1e{round(math.log10(n))} butterflies fit one card ({gb:.1f} GB, {fps:.1f} frames/s at 1080p)")


def cpu_sentence(found: dict) -> str:
    """870-900 (Intel ..., 2026-12-15) to 1350-1700 (AMD ..., 2026-12-20): each CPU machine's range, slowest first."""
    parts = []
    for (fig, machine), e in found.items():
        if fig == "cpu":
            rt = [round(s["realtime_butterflies_best"], -1) for _, s in e["files"]]
            parts.append((min(rt), f"{span(rt, '{:.0f}')} ({machine.removeprefix('2-core ')}, {e['date']})"))
    if not parts:
        raise SystemExit("no CPU `warpfly bench` result with a named machine")
    return " to ".join(p for _, p in sorted(parts))


def render(text: str) -> str:
    mod = _figures()
    found = mod.collect()
    new = {"gpu-figures": sentence(read(found, mod.TARGET_CARD)), "cpu-figures": cpu_sentence(found)}
    for name, mark in MARKS.items():
        if not mark.search(text):
            raise SystemExit(f"{README}: no <!-- {name} --> markers")
        text = mark.sub(lambda m: m[1] + new[name] + m[3], text)
    return text


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--check", action="store_true")
    args = ap.parse_args()
    text = README.read_text()
    new = render(text)
    if args.check:
        if new != text:
            print(f"{README}: the How fast sentences are not what benchmarks/results/ says; "
                  "run python benchmarks/readme_figures.py")
            sys.exit(1)
        return
    README.write_text(new)


if __name__ == "__main__":
    main()
