"""The mutants only CUDA runs can see (``cuda-only`` in benchmarks/results/mutation-classes.json), planted in the
tree as it is now and run against their module's tests on a machine with a GPU (`-k cuda`: the CUDA cases).

    python benchmarks/mutants_cuda.py [--json OUT.json] [--timeout S]

Each mutant is found by its recorded line of code (the line numbers move as the tree changes) and its token's
column; one that cannot be found is reported, not guessed. The results join the classes file by hand: a killed
mutant's entry becomes ``killed-by-hand``, naming the test.
"""

from __future__ import annotations

import argparse
import json
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mutation  # noqa: E402

ROOT = mutation.ROOT


def cuda_only() -> list[dict]:
    classes = json.loads((mutation.RESULTS / "mutation-classes.json").read_text())["survivors"]
    out = []
    for c in classes:
        if c["class"] != "cuda-only":
            continue
        run = json.loads((mutation.RESULTS / f"mutation-{c['run']}.json").read_text())
        recs = [r for r in run["mutants"] if (r["module"], r["line"], r["old"], r["new"]) ==
                (c["module"], c["line"], c["old"], c["new"])]
        out += [{**c, "code": r["code"], "col": r["col"]} for r in recs[:1]]
    return out


def plant(source: str, m: dict) -> str | None:
    """The source with ``m``'s token replaced on the one line that starts with its recorded code, or None."""
    lines = source.splitlines(keepends=True)
    hits = [i for i, ln in enumerate(lines) if ln.strip().startswith(m["code"])]
    if len(hits) != 1:
        return None
    ln = lines[hits[0]]
    if ln[m["col"]:m["col"] + len(m["old"])] != m["old"]:
        return None
    lines[hits[0]] = ln[:m["col"]] + m["new"] + ln[m["col"] + len(m["old"]):]
    return "".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--json", default=None)
    ap.add_argument("--timeout", type=float, default=300)
    args = ap.parse_args()
    results = []
    for m in cuda_only():
        source = (ROOT / m["module"]).read_text()
        mutant = plant(source, m)
        if mutant is None:
            results.append({**m, "result": "not found"})
        else:
            with tempfile.TemporaryDirectory(prefix="warpfly-cuda-mutant-") as d:
                pkg = mutation.stage(ROOT, Path(d))
                mutation.staged_path(pkg, m["module"]).write_text(mutant)
                result, secs, why = mutation.run_tests(pkg, mutation.TESTS[m["module"]], args.timeout, ("-k", "cuda"))
            if result == "killed" and not any(w in why.lower() for w in ("failed", "error")):
                result = "no CUDA tests ran"  # (pytest's exit 5: every test deselected, as on a machine without CUDA)
            results.append({**m, "result": result, "seconds": round(secs, 1), "first_failure": why})
        r = results[-1]
        print(f"{m['run']} {m['module']}:{m['line']} {m['old']!r}->{m['new']!r}: {r['result']} "
              f"{r.get('first_failure', '')[:160]}", flush=True)
        if args.json:
            Path(args.json).write_text(json.dumps(results, indent=1) + "\n")


if __name__ == "__main__":
    main()
