"""The short table of benchmarks/gpu_figures.sh's raw logs (issue 33's figures), Markdown.

    python benchmarks/figures_table.py RAW_DIR

Reads what is there (a step cut short leaves its row out or marked): pipeline.txt (gpu_probe.py pipeline),
scale.json (scale.py), look_ab.json (look_ab.py), tests.txt (pytest's last line), peer.json (peer_torch.py).
"""

from __future__ import annotations

import json
import re
import sys
from pathlib import Path

TARGETS = {"pipeline": 6e10, "flight": 7e10, "e2e_1e6": 60.0, "e2e_1e5": 60.0}


def status(value: float, target: float) -> str:
    return "met" if value >= target else f"{target / value:.2f}x short"


def pipeline_rows(path: Path) -> list[str]:
    rows = []
    if not path.exists():
        return ["| full pipeline / flight alone | (no pipeline.txt) | |"]
    by_n: dict[int, dict] = {}
    for line in path.read_text().splitlines():
        m = re.match(r"\s*(\d{5,})\s+([\d.]+)\s+([\d.e+]+)\s+([\d.]+)\s+([\d.e+]+)", line)
        if not m:
            continue
        n, frame_ms, sub_s, flight_ms, flight_s = int(m[1]), float(m[2]), float(m[3]), float(m[4]), float(m[5])
        kind = "generic" if "(generic)" in line else "specialised"
        by_n.setdefault(n, {})[kind] = (frame_ms, sub_s, flight_ms, flight_s)
    for n, d in by_n.items():
        s, g = d.get("specialised"), d.get("generic")
        if s:
            gen = f" (generic {g[1]:.3g})" if g else ""
            rows.append(f"| full pipeline at {n:.0e}, specialised{' (generic in the same run)' if g else ''} | "
                        f"{s[1]:.3g} substeps/s{gen}, {s[0]:.2f} ms a frame | {TARGETS['pipeline']:.0e}: "
                        f"{status(s[1], TARGETS['pipeline'])} |")
            gen = f" (generic {g[3]:.3g})" if g else ""
            rows.append(f"| flight kernel alone at {n:.0e} | {s[3]:.3g} substeps/s{gen}, {s[2]:.2f} ms per 200 "
                        f"substeps | {TARGETS['flight']:.0e}: "
                        f"{status(s[3], TARGETS['flight'])} |")
    return rows or ["| full pipeline / flight alone | (pipeline.txt has no rows: cut short?) | |"]


def scale_rows(path: Path) -> list[str]:
    if not path.exists():
        return ["| 1e6 / 1e7 at 1080p end to end | (no scale.json) | |"]
    rows = []
    for o in json.loads(path.read_text()):
        n = o["n"]
        ms = o.get("ms_per_frame", {})
        split = " / ".join(f"{v:.1f}" for v in ms.values())
        dev_b = o["device_world_B_per_butterfly"] + o["device_render_B_per_butterfly"]
        fps = o.get("end_to_end_fps")
        target = ""
        if n == 1_000_000 and fps:
            target = f"60: {status(fps, 60.0)}"
        elif n == 10_000_000 and fps:
            target = ("3e10 and 10 fps: " + ("met" if o["pipeline_substeps_per_s"] >= 3e10 and fps >= 10 else "MISSED"))
        rows.append(f"| {n:.0e} at 1080p, default look (scale.py) | {fps:.1f} fps end to end ({o.get('end_to_end_fps_in_sequence', float('nan')):.1f} "
                    f"in sequence), ms sim/poses/draw/splat/read-back/encode {split}; pipeline "
                    f"{o['pipeline_substeps_per_s']:.3g} substeps/s; {o['device_used_GB']:.2f} GB device "
                    f"({dev_b:.0f} B/butterfly); GL {o.get('gl_renderer', '?')} | {target} |")
    return rows


def look_rows(path: Path) -> list[str]:
    if not path.exists():
        return ["| 1e5 at 1080p, default look (look_ab.py) | (no look_ab.json) | |"]
    d = json.loads(path.read_text())
    rows = []
    for r in d["rows"]:
        rounds = ", ".join(f"{v:.1f}" for v in r.get("fps_rounds", []))
        split = " / ".join(f"{r['ms'][k]:.1f}" for k in ("simulation", "poses", "draw", "splat", "readback", "encode"))
        default = r["variant"].endswith("(default)")
        target = f"60: {status(r['fps_end_to_end'], 60.0)}" if default else ""
        rows.append(f"| {d['n']:.0e} at {d['size'][0]}x{d['size'][1]}, {r['variant']} (look_ab.py, in sequence) | "
                    f"{r['fps_end_to_end']:.1f} fps median of {d.get('rounds', 1)} (rounds {rounds}); ms {split} | {target} |")
    return rows


def tests_row(path: Path) -> list[str]:
    if not path.exists():
        return ["| CUDA tests | (no tests.txt) | |"]
    lines = [x for x in path.read_text().splitlines() if re.search(r"\d+ (passed|failed|error)", x)]
    return [f"| CUDA tests (pytest -k cuda) | {lines[-1].strip('= ') if lines else '(no summary: cut short?)'} | |"]


def peer_row(path: Path) -> list[str]:
    if not path.exists():
        return []
    d = json.loads(path.read_text())
    rows = []
    for r in d.get("rows", []):
        rows.append(f"| peer: {r['name']} at {r['n']:.0e} | {r['substeps_per_s']:.3g} substeps/s; warpfly's kernel / "
                    f"peer = {r.get('ratio', float('nan')):.1f}x; largest velocity difference from the float64 reference "
                    f"{r.get('err', {}).get('vel_cm_s', float('nan')):.3g} cm/s | |")
    return rows


def main() -> None:
    raw = Path(sys.argv[1])
    gpu = (raw / "gpu.txt").read_text().strip().splitlines() if (raw / "gpu.txt").exists() else []
    print("| figure | measured | target |\n|---|---|---|")
    for f, name in ((pipeline_rows, "pipeline.txt"), (scale_rows, "scale.json"), (look_rows, "look_ab.json"),
                    (tests_row, "tests.txt"), (peer_row, "peer.json")):
        try:
            rows = f(raw / name)
        except Exception as err:  # a log cut short: say so, go on with the others
            rows = [f"| {name} | (unreadable: {type(err).__name__}: {err}) | |"]
        for r in rows:
            print(r)
    print("\n" + " | ".join(gpu[:4]))


if __name__ == "__main__":
    main()
