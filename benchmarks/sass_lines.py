"""Where a CUDA kernel's instructions go, by Python source line: SASS with line info, static or as executed.

    python benchmarks/sass_lines.py [CUBIN] [--ncu SOURCE.csv] [--loop] [--top N] [--control K] [--pitch P]

CUBIN: a cubin compiled with line info (``WARPFLY_LINEINFO=1``; benchmarks/gpu.sh ncu-src copies the one it
profiled into $OUT). Without it, the flight kernel's bench variant (fast math, the default lift/drag model,
``--control`` points (default) or manual, ``--pitch`` either (default), prescribed or dynamic) is compiled
here for sm_90 with line info. nvdisasm (CUDA toolkit, or
``pip install nvidia-cuda-nvdisasm``) gives each instruction's source line; an instruction inlined from Warp's
headers counts for the Python line that called it. ``--ncu``: Nsight Compute's source page of the same cubin
(``ncu -i REPORT --page source --csv --print-source sass``) weighs each instruction by how often warps executed
it; else every instruction counts once (static). ``--loop``: only the flight kernel's substep loop (the second
largest backward branch).
"""

import argparse
import collections
import csv
import re
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
from sass_sm90 import cuda_tool  # noqa: E402


def bench_variant_cubin(out: Path, control: str = "points", pitch: str = "either") -> Path:
    import warp as wp

    wp.config.quiet = True
    wp.config.lineinfo = True
    wp.init()
    from warpfly.coefficients import get_coefficients
    from warpfly.kernels import flight
    from warpfly.kernels.types import ControlKind, PitchModel

    p = None if pitch == "either" else int(PitchModel[pitch.upper()])
    k = flight.specialised(True, int(get_coefficients(None).kind), int(ControlKind[control.upper()]), p)
    return Path(wp.compile_aot_module(k.module, arch=90, module_dir=str(out), use_ptx=False)[0])


def parse(text: str):
    """(address, (file, line), opcode) per instruction, and the backward branches' spans (largest first)."""
    cur, rows, labels, pending = ("?", 0), [], {}, []
    for line in text.splitlines():
        m = re.search(r'//## File "([^"]+)", line (\d+)(?: inlined at "([^"]+)", line (\d+))?', line)
        if m:
            f, n, f2, n2 = m.groups()
            if f.endswith(".py"):
                cur = (Path(f).name, int(n))
            elif f2 and f2.endswith(".py"):
                cur = (Path(f2).name, int(n2))
            continue
        m = re.match(r"^\s*(\.L_x_\d+):", line)
        if m:
            pending.append(m.group(1))
            continue
        m = re.search(r"/\*([0-9a-f]{4,})\*/\s+(.*?)\s*;", line)
        if m:
            a = int(m.group(1), 16)
            for p in pending:
                labels[p] = a
            pending = []
            rows.append((a, cur, re.sub(r"^@!?U?P\w+\s+", "", m.group(2)).split()[0].split(".")[0], m.group(2)))
    spans = []
    for a, _, _, ins in rows:
        m = re.search(r"BRA\s+`\((\.L_x_\d+)\)", ins)
        if m and labels.get(m.group(1), 1 << 40) < a:
            spans.append((labels[m.group(1)], a))
    return rows, sorted(spans, key=lambda s: s[0] - s[1])


def executed(path: Path) -> dict[int, float]:
    rows = list(csv.DictReader(open(path, newline="")))
    if not rows:
        sys.exit(f"{path}: no rows")
    addr = next(k for k in rows[0] if k.strip().lower() in ("address", "# address"))
    count = next((k for k in rows[0] if "Warp" in k and "Executed" in k), None) or next(k for k in rows[0] if "Executed" in k)
    return {int(r[addr], 16): float(r[count].replace(",", "") or 0) for r in rows}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("cubin", nargs="?")
    ap.add_argument("--ncu", help="Nsight Compute's source page as CSV (executed counts)")
    ap.add_argument("--loop", action="store_true", help="only the substep loop")
    ap.add_argument("--top", type=int, default=30)
    ap.add_argument("--control", choices=("points", "manual"), default="points", help="the compiled variant's control")
    ap.add_argument("--pitch", choices=("either", "prescribed", "dynamic"), default="either",
                    help="the compiled variant's pitch model (prescribed: the presets', the pipeline's)")
    a = ap.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        cubin = Path(a.cubin) if a.cubin else bench_variant_cubin(Path(tmp), a.control, a.pitch)
        text = subprocess.run([cuda_tool("nvdisasm"), "-gi", "-c", str(cubin)], capture_output=True, text=True, check=True).stdout
    rows, spans = parse(text)
    lo, hi = spans[1] if a.loop and len(spans) > 1 else (0, 1 << 40)
    weight = executed(Path(a.ncu)) if a.ncu else None
    tot, ops = collections.Counter(), collections.defaultdict(collections.Counter)
    for addr, src, op, _ in rows:
        if lo <= addr <= hi:
            w = 1.0 if weight is None else weight.get(addr, 0.0)
            tot[src] += w
            ops[src][op] += w
    total = sum(tot.values()) or 1.0
    kernels = Path(__file__).resolve().parents[1] / "kernels"
    print(f"{'executed' if weight else 'static'} instructions{' in the substep loop' if a.loop else ''}: {total:.4g}")
    for (f, n), c in tot.most_common(a.top):
        p = kernels / f
        code = p.read_text().splitlines()[n - 1].strip()[:64] if p.exists() and n > 0 else ""
        mix = " ".join(f"{o}:{k:.3g}" for o, k in ops[(f, n)].most_common(4))
        print(f"{100 * c / total:5.1f}% {f}:{n:<4d} {code:64s} {mix}")


if __name__ == "__main__":
    main()
