"""BENCHMARKS.md's current figures, generated from the result files under benchmarks/results/: no figure typed by hand.

    python benchmarks/current_figures.py           # rewrite the block between <!-- current-figures --> markers
    python benchmarks/current_figures.py --check   # exit 1 if BENCHMARKS.md's block is not what the results say
    python benchmarks/current_figures.py --print   # the block on stdout

A session is a folder `results/<date>-<machine>[-pass]/`; for each figure and machine the newest session that has it
gives the value (the range over its files, e.g. run1/ and run2/). Sessions are ordered by the date in the folder name,
then by the UTC time that gpu_figures.sh and the peer runs write at the top of gpu.txt. A GPU session names its card
in gpu.txt (nvidia-smi's line); a CPU session whose files do not name the machine is named in MACHINES, or by a
`machine.txt` of one line in its folder, else its CPU figures are left out. tests/test_current_figures.py runs the
check; benchmarks/readme_figures.py quotes the same figures in the README.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
RESULTS = ROOT / "benchmarks" / "results"
DOC = ROOT / "BENCHMARKS.md"
MARK = re.compile(r"(<!-- current-figures -->\n)(.*?)(<!-- /current-figures -->)", re.S)
TARGET_CARD = "NVIDIA H100 80GB HBM3"  # issue 33's targets are an H100's
SASS = "sm_90 SASS, compiled without a GPU"
# CPU sessions whose files do not name their machine (from the passes that measured them, benchmarks/ARCHIVE.md)
MACHINES = {"2026-12-15-cpu-fma": "2-core Intel Xeon @ 2.00 GHz", "2026-12-20-cpu-amd": "2-core AMD EPYC Zen 5"}


def sessions() -> list[Path]:
    return sorted(p for p in RESULTS.iterdir() if p.is_dir() and re.match(r"\d{4}-\d\d-\d\d-", p.name))


def when(session: Path) -> tuple[str, str]:
    """(date, the latest UTC time its gpu.txt files record, or "")."""
    stamps = [m[0] for g in session.rglob("gpu.txt")
              for m in [re.match(r"\d{4}-\d\d-\d\dT\d\d:\d\d:\d\dZ", g.read_text())] if m]
    return session.name[:10], max(stamps, default="")


def card(session: Path) -> str | None:
    for g in sorted(session.rglob("gpu.txt")):
        m = re.search(r"^(NVIDIA [^,\n]+),", g.read_text(), re.M)
        if m:
            return m[1]
    return None


def cpu_machine(session: Path) -> str | None:
    f = session / "machine.txt"
    return f.read_text().strip() if f.exists() else MACHINES.get(session.name)


def rel(p: Path) -> str:
    return str(p.relative_to(ROOT))


# ---- readers: each gives, for one session, {figure: [(file, data), ...]} --------------------------------------------

def read_pipeline(files: list[Path]) -> dict:
    """gpu_probe.py pipeline: per N, (substeps/s, flight/s) of the specialised kernel and of the generic one."""
    out = {}
    for f in files:
        by_n: dict[int, dict] = {}
        for line in f.read_text().splitlines():
            m = re.match(r"\s*(\d{6,})\s+[\d.]+\s+([\d.e+]+)\s+[\d.]+\s+([\d.e+]+)", line)
            if m:
                kind = "generic" if "(generic)" in line else "specialised"
                by_n.setdefault(int(m[1]), {})[kind] = (float(m[2]), float(m[3]))
        if by_n:  # the flight kernel's figures come from the same lines
            out.setdefault("pipeline", []).append((f, by_n))
            out.setdefault("flight", []).append((f, by_n))
    return out


def read_scale(files: list[Path]) -> dict:
    out = {}
    for f in files:
        for o in json.loads(f.read_text()):
            if o["n"] == 1_000_000 and o.get("end_to_end_fps"):
                out.setdefault("e2e_1e6", []).append((f, o))
            elif o["n"] >= 10_000_000:
                out.setdefault("big", []).append((f, o))
    return out


def read_look(files: list[Path]) -> dict:
    out = {}
    for f in files:
        d = json.loads(f.read_text())
        if d.get("device") == "cuda" and d["n"] == 100_000 and d["size"] == [1920, 1080]:
            out.setdefault("look_1e5", []).append((f, {r["variant"]: r["fps_end_to_end"] for r in d["rows"]}))
    return out


def read_tests(files: list[Path]) -> dict:
    out = {}
    for f in files:
        lines = [x for x in f.read_text().splitlines() if re.search(r"\d+ (passed|failed)", x)]
        if lines:
            summary = re.sub(r",? \d+ deselected| in [\d.]+s.*$", "", lines[-1].strip("= "))
            out.setdefault("tests", []).append((f, summary))
    return out


def read_bench(files: list[Path]) -> dict:
    """`warpfly bench --json`: the peer rows on CUDA, real time and NumPy's ratio on the CPU."""
    out = {}
    for f in files:
        d = json.loads(f.read_text())
        if not isinstance(d, dict) or "simulation" not in d:
            continue
        for s in d["simulation"]:
            if d["device"].startswith("cuda") and s.get("peer"):
                out.setdefault("peer:" + s["peer"]["name"], []).append((f, s))
            elif d["device"] == "cpu" and s.get("realtime_butterflies_best") and s.get("numpy"):
                out.setdefault("cpu", []).append((f, s))
    return out


def read_sass(files: list[Path]) -> dict:
    """sass_sm90.py's stdout; a file named after an older commit (sass_sm90_<hash>.txt) or ``_before`` is its A/B's
    before: its substep loops are shown beside the newer file's, not as rows of their own."""
    before = [f for f in files if re.search(r"_([0-9a-f]{7,40}|before)$", f.stem)]
    own = [f for f in files if f not in before] or files
    out = {}
    for f in own:
        rows, name = [], None
        for line in f.read_text().splitlines():
            m = re.match(r"(\S+)\s+registers\s+(\d+)\s+spills/stack\s+(\d+) B", line)
            if m:
                name = (re.sub(r"_[0-9a-f]{8}$", "", m[1]), int(m[2]), int(m[3]))
                continue
            m = re.match(r"\s+SASS (\d+) instructions, largest inner loop (\d+); LDL (\d+) STL (\d+)", line)
            if m and name:
                rows.append(name + tuple(int(x) for x in m.groups()))
                name = None
        out.setdefault("sass", []).append((f, rows))  # none parsed: the table says so, not an older file's rows
    if before and own != files:
        out["sass_before"] = [(f, _sass_rows(f)) for f in before]
    return out


def _sass_rows(f: Path) -> list[tuple]:
    return read_sass([f])["sass"][0][1]


READERS = ((read_pipeline, "pipeline.txt"), (read_scale, "scale.json"), (read_look, "look_ab.json"),
           (read_tests, "tests.txt"), (read_bench, "*.json"), (read_sass, "sass_sm90*.txt"))


def collect() -> dict[tuple[str, str], dict]:
    """(figure, machine) -> the newest session's {"session", "date", "files": [(path, data)]}."""
    found: dict[tuple[str, str], dict] = {}
    for s in sorted(sessions(), key=when):
        gpu = card(s)
        for reader, pattern in READERS:
            for fig, items in reader(sorted(s.rglob(pattern))).items():
                if fig in ("sass", "sass_before"):
                    machine = SASS
                elif fig == "cpu":
                    machine = cpu_machine(s)
                else:
                    machine = gpu
                if machine:
                    found[(fig, machine)] = {"session": s, "date": s.name[:10], "files": items}
    f = RESULTS / "default_render.json"
    if f.exists():
        d = json.loads(f.read_text())
        found[("default_render", f"{d['cpus']}-core {d['cpu']}")] = {"session": f, "date": d["date"],
                                                                     "files": [(f, d)]}
    return found


# ---- formatting -----------------------------------------------------------------------------------------------------

def span(values, fmt: str = "{:.3g}") -> str:
    lo, hi = fmt.format(min(values)), fmt.format(max(values))
    return lo if lo == hi else f"{lo}-{hi}"


def sci(values) -> str:
    return span(values, "{:.3g}").replace("e+", "e")


def pow10(n: float) -> str:
    """1e6, 4e6, 1e7: a power of ten as written in the text."""
    return f"{n:.0e}".replace("e+0", "e").replace("e+", "e")


def per_n(by_n: dict, fmt) -> str:
    return " / ".join(fmt(v) for _, v in sorted(by_n.items()))


def pipeline_values(entry: dict, kind: str, col: int) -> dict[int, list[float]]:
    out: dict[int, list[float]] = {}
    for _, by_n in entry["files"]:
        for n, d in by_n.items():
            if kind in d:
                out.setdefault(n, []).append(d[kind][col])
    return out


def measured(fig: str, e: dict) -> tuple[str, str, list[float]]:
    """(what, the measured text, the values a target is compared with)."""
    items = [d for _, d in e["files"]]
    if fig in ("pipeline", "flight"):
        col = 0 if fig == "pipeline" else 1
        spec, gen = pipeline_values(e, "specialised", col), pipeline_values(e, "generic", col)
        ns = " / ".join(pow10(n) for n in sorted(spec))
        text = f"{per_n(spec, sci)} at {ns}" + (f" (generic {per_n(gen, sci)})" if gen else "")
        what = ("full pipeline, specialised kernel (generic in the same run), butterfly-substeps/s" if col == 0 else
                "flight kernel alone inside the pipeline, 200 substeps a launch, butterfly-substeps/s")
        return what, text, [v for vs in spec.values() for v in vs]
    if fig == "e2e_1e6":
        ms = {k: [o["ms_per_frame"][key] for o in items] for k, key in (
            ("sim", "simulation"), ("poses", "poses"), ("draw", "draw"), ("splat", "splat"), ("read-back", "readback"))}
        fps = [o["end_to_end_fps"] for o in items]
        text = (f"{span(fps, '{:.1f}')} fps ({span([o['end_to_end_fps_in_sequence'] for o in items], '{:.1f}')} in "
                "sequence); ms: " + ", ".join(f"{k} {span(v, '{:.1f}')}" for k, v in ms.items()))
        return "1e6 at 1080p end to end, default look (scale.py)", text, fps
    if fig == "big":
        o = max(items, key=lambda o: o["n"])
        b = o["device_world_B_per_butterfly"] + o["device_render_B_per_butterfly"]
        text = (f"{sci([o['pipeline_substeps_per_s']])} substeps/s, {o['end_to_end_fps']:.1f} fps at 1080p, "
                f"{o['device_used_GB']:.2f} GB device ({b:.0f} B/butterfly)")
        return f"{pow10(o['n'])} in one scene (scale.py)", text, [
            min(o["pipeline_substeps_per_s"] / 3e10, o["end_to_end_fps"] / 10.0)]
    if fig == "look_1e5":
        default = [v for d in items for k, v in d.items() if k.endswith("(default)")]
        bare = [d["neither"] for d in items if "neither" in d]
        text = f"{span(default, '{:.1f}')} fps" + (f" (neither shadows nor blur: {span(bare, '{:.1f}')})" if bare else "")
        return "1e5 at 1080p end to end, default look (look_ab.py, median of its rounds)", text, default
    if fig == "tests":
        return "CUDA tests (pytest -k cuda)", "; ".join(dict.fromkeys(items)), []
    if fig.startswith("peer:"):
        by_n = {s["n"]: s for s in items}
        ns = " / ".join(pow10(n) for n in sorted(by_n))
        fast = per_n(by_n, lambda s: f"{s['fused_fast_math_over_peer']:.1f}x" if "fused_fast_math_over_peer" in s else "-")
        precise = per_n(by_n, lambda s: f"{s['fused_over_peer']:.1f}x")
        text = (f"{per_n(by_n, lambda s: sci([s['peer']['substeps_per_s']]))} substeps/s at {ns}; warpfly's kernel "
                f"{fast} faster with fast math, {precise} precise")
        return f"peer: {fig[5:]} (`warpfly bench --device cuda`)", text, []
    if fig == "cpu":
        by_n: dict[int, list] = {}
        for s in items:
            by_n.setdefault(s["n"], []).append(s)
        rt = {n: [s["realtime_butterflies_best"] for s in v] for n, v in by_n.items()}
        ratio = [s["fused_over_numpy"] for s in by_n.get(10_000, [])]
        ns = " / ".join(pow10(n) for n in sorted(rt))
        runs = len(items) // len(rt)
        text = (f"{per_n(rt, lambda v: span(v, '{:.0f}'))} butterflies in real time at N = {ns} "
                f"({runs} run{'s' if runs > 1 else ''}); fused kernel / NumPy at 1e4 {span(ratio, '{:.1f}')}x")
        return "CPU simulation (`warpfly bench`)", text, []
    if fig == "default_render":
        runs = items[0]["runs"]
        text = ", ".join(f"{r['variant']}{' (empty kernel cache)' if r['cold'] else ''} {r['wall_s']:.0f} s"
                         for r in runs)
        text += "; draw ms a frame (warm): " + ", ".join(f"{r['variant']} {r['ms_per_frame']['draw']:.0f}"
                                                         for r in runs if not r["cold"])
        return "the README's quick start, `warpfly render` (default_render.py)", text, [r["wall_s"] for r in runs
                                                                                        if r["variant"] == "default"]
    raise KeyError(fig)


ORDER = ("pipeline", "flight", "e2e_1e6", "look_1e5", "big", "tests", "peer:", "cpu", "default_render")


def order(key: tuple[str, str]) -> tuple:
    fig, machine = key
    return next(i for i, o in enumerate(ORDER) if fig.startswith(o)), fig, machine


def figures_table(found: dict) -> list[str]:
    rows = ["| figure | value | machine | date | result files |", "|---|---|---|---|---|"]
    for key in sorted((k for k in found if not k[0].startswith("sass")), key=order):
        e = found[key]
        what, text, _ = measured(key[0], e)
        files = ", ".join(f"`{rel(f)}`" for f in dict.fromkeys(f for f, _ in e["files"]))
        rows.append(f"| {what} | {text} | {key[1]} | {e['date']} | {files} |")
    return rows


def met(values: list[float], target: float, higher: bool = True) -> str:
    if not values:
        return "no result"
    short = [(target / v if higher else v / target) for v in values]
    ok = sum(s <= 1 for s in short)
    if ok == len(short):
        return "met"
    if ok == 0:
        return f"{span(short, '{:.2f}')}x short"
    return f"met in {ok} of {len(short)}"


# (figure, machine or None for each CPU machine, target text, target value, higher is better)
TARGETS = (("pipeline", TARGET_CARD, ">= 6e10 at 1e6-4e6 (issue 33)", 6e10, True),
           ("flight", TARGET_CARD, ">= 7e10 (issue 33)", 7e10, True),
           ("e2e_1e6", TARGET_CARD, ">= 60 fps (issue 33)", 60.0, True),
           ("look_1e5", TARGET_CARD, ">= 60 fps (issue 17)", 60.0, True),
           ("look_1e5", TARGET_CARD, ">= 120 fps (issue 33)", 120.0, True),
           ("big", TARGET_CARD, ">= 3e10 substeps/s and >= 10 fps at 1080p (issue 19)", 1.0, True),
           ("cpu", None, ">= 1000 butterflies in real time", 1000.0, True),
           ("cpu", None, "fused kernel >= 3x NumPy at 1e4", 3.0, True),
           ("default_render", None, "within 2 min (issue 17)", 120.0, False))


def target_values(fig: str, e: dict, target: str) -> tuple[str, str, list[float]]:
    """(what, the measured text, the values compared with the target)."""
    if fig == "cpu":
        items = [s for _, s in e["files"]]
        if "NumPy" in target:
            ratio = [s["fused_over_numpy"] for s in items if s["n"] == 10_000]
            return "fused kernel / NumPy at 1e4 (`warpfly bench`)", f"{span(ratio, '{:.1f}')}x", ratio
        rt = [s["realtime_butterflies_best"] for s in items]
        return "butterflies in real time at 1e3-1e4 (`warpfly bench`)", span(rt, "{:.0f}"), rt
    return measured(fig, e)


def targets_table(found: dict) -> list[str]:
    rows = ["| figure | machine | measured | target | met? |", "|---|---|---|---|---|"]
    for fig, machine, target, value, higher in TARGETS:
        keys = [(fig, machine)] if machine else sorted(k for k in found if k[0] == fig)
        for key in keys:
            if key not in found:
                rows.append(f"| {fig} | {key[1]} | (no result) | {target} | no result |")
                continue
            what, text, vals = target_values(fig, found[key], target)
            rows.append(f"| {what} | {key[1]}, {found[key]['date']} | {text} | {target} | {met(vals, value, higher)} |")
    return rows


def sass_table(found: dict) -> list[str]:
    e = found.get(("sass", SASS))
    if not e:
        return ["(no sass_sm90 result file)"]
    b = found.get(("sass_before", SASS))
    b = b if b and b["session"] == e["session"] else None  # the A/B's before, from the same session only
    was = {k[0]: k for _, ks in (b["files"] if b else []) for k in ks}
    rows = [f"The newest `benchmarks/sass_sm90.py` output ({e['date']}: "
            + ", ".join(f"`{rel(f)}`" for f, _ in e["files"])
            + (" against " + ", ".join(f"`{rel(f)}`" for f, _ in b["files"]) if b else "")
            + "); the substep loop is the largest inner loop:", "",
            "| kernel | registers | spills/stack (B) | SASS instructions | substep loop | LDL / STL |"
            + (" substep loop before |" if b else ""), "|---|---|---|---|---|---|" + ("---|" if b else "")]
    for f, kernels in e["files"]:
        rows += [f"| {k} | {r} | {st} | {n} | {loop} | {ldl} / {stl} |"
                 + (f" {was[k][4] if k in was else '-'} |" if b else "") for k, r, st, n, loop, ldl, stl in kernels]
        if not kernels:
            rows.append(f"| (no kernel read from `{rel(f)}`: not sass_sm90.py's output?) | | | | | |")
    return rows


def block() -> str:
    found = collect()
    return "\n".join(["### Targets", "", *targets_table(found), "", "### Every figure, the newest result per machine",
                      "", *figures_table(found), "", "### Static proxies (no GPU needed)", "", *sass_table(found)]) + "\n"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    g = ap.add_mutually_exclusive_group()
    g.add_argument("--check", action="store_true")
    g.add_argument("--print", action="store_true")
    args = ap.parse_args()
    if args.print:
        print(block(), end="")
        return
    text = DOC.read_text()
    if not MARK.search(text):
        raise SystemExit(f"{DOC}: no <!-- current-figures --> markers")
    new = MARK.sub(lambda m: m[1] + block() + m[3], text)
    if args.check:
        if new != text:
            print(f"{DOC}: the current figures are not what {RESULTS} says; run python benchmarks/current_figures.py")
            sys.exit(1)
        return
    DOC.write_text(new)


if __name__ == "__main__":
    main()
