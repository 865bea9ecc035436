"""Registers, spills and instruction counts of warpfly's CUDA kernels for sm_90 (H100/H200), without a GPU.

Warp compiles the modules ahead of time through NVRTC (bundled with warp-lang, no driver needed); cuobjdump reads
the cubins. cuobjdump comes from the CUDA toolkit or from PyPI: ``pip install nvidia-cuda-cuobjdump``.

    python benchmarks/sass_sm90.py [MODULE ...] [--cap N ...] [--variants] [--json FILE]

Default modules: warpfly.kernels.flight_fast, warpfly.kernels.flight, warpfly.kernels.behaviour. With ``--cap``,
the fast-math flight kernel is also compiled under each register cap. Useful before spending device time: the
register count, the spills ("STACK") and the size of the substep loop move with code changes; speed does not
follow them one to one (BENCHMARKS.md, fourth pass), so measure on the GPU before keeping a change. ``--json``
also writes the figures (one record a kernel: registers, stack bytes, instructions, the substep loop's, LDL, STL)
with the commit they were compiled from.
"""

import argparse
import json
import re
import shutil
import subprocess
import sys
import tempfile
import types
from pathlib import Path

import warp as wp


def cuda_tool(name: str) -> str:
    """A CUDA toolkit binary (cuobjdump, nvdisasm): on the PATH, or from its PyPI wheel (nvidia-cuda-NAME installs
    nvidia/cu*/bin/NAME)."""
    found = shutil.which(name)
    if found:
        return found
    try:
        import nvidia

        for root in nvidia.__path__:
            for p in sorted(Path(root).glob(f"cu*/bin/{name}")):
                return str(p)
    except ImportError:
        pass
    sys.exit(f"{name} not found: install the CUDA toolkit or `pip install nvidia-cuda-{name}`")


def cuobjdump() -> str:
    return cuda_tool("cuobjdump")


def loops(sass: str) -> int:
    """Instructions of the largest inner loop (a backward branch's body) other than the kernel's grid-stride loop."""
    ins = [(int(m.group(1), 16), m.group(2), m.group(3)) for m in
           re.finditer(r"/\*([0-9a-f]{4,})\*/\s+(?:@!?U?P\w+\s+)?([A-Z][A-Z0-9_.]*)\s*([^;]*);", sass)]
    spans = sorted((int(t.group(1), 16), a) for a, op, args in ins if op.startswith("BRA")
                   for t in [re.search(r"0x([0-9a-f]+)", args)] if t and int(t.group(1), 16) < a)
    sizes = sorted((sum(1 for x in ins if lo <= x[0] <= hi) for lo, hi in spans), reverse=True)
    return sizes[1] if len(sizes) > 1 else (sizes[0] if sizes else 0)


def report(module, tool: str, out: Path, variant: str = "") -> list[dict]:
    """Prints each kernel's figures in ``module`` compiled for sm_90 and returns them (``variant``: the name the
    stepper knows the kernel by)."""
    records = []
    for cubin in wp.compile_aot_module(module, arch=90, module_dir=str(out / str(module).replace(" ", "_")), use_ptx=False):
        res = subprocess.run([tool, "-res-usage", str(cubin)], capture_output=True, text=True).stdout
        sass = subprocess.run([tool, "-sass", str(cubin)], capture_output=True, text=True).stdout
        name = ""
        rec = {}
        for line in res.splitlines():
            if "Function" in line:
                name = line.split("Function")[1].strip(" :").split("_cuda_kernel")[0]
            elif "REG" in line and name:
                regs = re.search(r"REG:(\d+)", line).group(1)
                stack = re.search(r"STACK:(\d+)", line).group(1)
                print(f"{name:40s} registers {regs:>4s}  spills/stack {stack:>4s} B")
                rec = {"kernel": name, "registers": int(regs), "stack_bytes": int(stack)}
        print(f"{'':40s} SASS {sass.count(';')} instructions, largest inner loop {loops(sass)}; "
              f"LDL {sass.count('LDL')} STL {sass.count('STL')}")
        records.append({"variant": variant or rec.get("kernel", str(module)), **rec, "instructions": sass.count(";"),
                        "substep_loop": loops(sass), "ldl": sass.count("LDL"), "stl": sass.count("STL")})
    return records


def commit_of(module_name: str) -> str:
    """The git commit of the checkout the module comes from, with '+' if its kernels/ differ from it."""
    root = Path(sys.modules[module_name].__file__).resolve().parents[1]
    run = lambda *a: subprocess.run(["git", "-C", str(root), *a], capture_output=True, text=True).stdout.strip()  # noqa: E731
    head = run("rev-parse", "--short", "HEAD")
    return (head + ("+" if run("status", "--porcelain", "kernels") else "")) if head else "unknown"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("modules", nargs="*", default=["warpfly.kernels.flight_fast", "warpfly.kernels.flight",
                                                    "warpfly.kernels.behaviour"])
    ap.add_argument("--cap", type=int, action="append", default=[], help="register cap for the fast flight kernel")
    ap.add_argument("--variants", action="store_true",
                    help="also the flight variants the stepper launches on CUDA (warpfly.sim.stepper.cuda_variants)")
    ap.add_argument("--json", type=Path, help="also write the figures to this JSON file")
    args = ap.parse_args()
    wp.config.quiet = True
    wp.init()
    tool = cuobjdump()
    records = []
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.modules:
            __import__(name)
            records += report(name, tool, Path(tmp), name)
        if args.variants:
            from warpfly.sim.stepper import cuda_variants

            for k in cuda_variants():
                print(k.key)
                records += report(k.module, tool, Path(tmp), k.key)
        if args.cap:
            from warpfly.kernels import flight

            for cap in args.cap:
                name = f"sass_probe_flight_fast_r{cap}"
                sys.modules[name] = types.ModuleType(name)
                mod = wp.get_module(name)
                mod.options.update({"enable_backward": False, "fast_math": True})
                wp.Kernel(flight.advance_function(False, False), key=f"advance_fast_r{cap}", module=mod,
                          options={"cuda_max_registers": cap})
                records += report(mod, tool, Path(tmp), name)
    if args.json:
        import warpfly.kernels.flight

        doc = {"arch": "sm_90", "commit": commit_of("warpfly.kernels.flight"), "warp": wp.config.version,
               "command": " ".join(["python", "benchmarks/sass_sm90.py", *sys.argv[1:]]), "kernels": records}
        args.json.parent.mkdir(parents=True, exist_ok=True)
        args.json.write_text(json.dumps(doc, indent=1) + "\n")


if __name__ == "__main__":
    main()
