"""Survivors of a random mutation run planted again in the tree as it is now, found by their recorded line of code
and their token's column (the line numbers move as the tree changes), and run against their module's tests as
they are now.

    python benchmarks/replant.py rescore RUN [--timeout S]   # RUN's survivors (mutation-RUN.json), today's tree
    python benchmarks/replant.py cuda [--json OUT.json]      # the cuda-only survivors, their tests' CUDA cases

``rescore`` is benchmarks/mutation.py's rescore for a run whose modules changed since it was drawn (a new draw
would pick other mutants): the records go to the run's file under ``rescore``, with the commit they were planted
in; a survivor whose line is gone or changed is reported "not found" (read it by hand). ``cuda`` is for a
machine with a GPU: a killed mutant's entry in mutation-classes.json then becomes ``killed-by-hand``.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
import mutation  # noqa: E402

ROOT = mutation.ROOT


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


def run_one(m: dict, timeout: float, extra: tuple = ()) -> dict:
    mutant = plant((ROOT / m["module"]).read_text(), m)
    if mutant is None:
        return {**m, "result": "not found", "first_failure": "its line is gone or changed"}
    with tempfile.TemporaryDirectory(prefix="warpfly-replant-") as d:
        pkg = mutation.stage(ROOT, Path(d))
        mutation.staged_path(pkg, m["module"]).write_text(mutant)
        result, secs, why = mutation.run_tests(pkg, mutation.TESTS[m["module"]], timeout, extra)
    if extra and result == "killed" and not any(w in why.lower() for w in ("failed", "error")):
        result = "no CUDA tests ran"  # (pytest's exit 5: every test deselected, as on a machine without CUDA)
    return {**m, "result": result, "seconds": round(secs, 1), "first_failure": why}


def cuda_only() -> list[dict]:
    out = []
    for c in json.loads((mutation.RESULTS / "mutation-classes.json").read_text())["survivors"]:
        if c["class"] == "cuda-only":
            run = json.loads((mutation.RESULTS / f"mutation-{c['run']}.json").read_text())
            out += [{**c, "code": r["code"], "col": r["col"]} for r in run["mutants"]
                    if (r["module"], r["line"], r["old"], r["new"]) == (c["module"], c["line"], c["old"], c["new"])][:1]
    return out


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("what", choices=("rescore", "cuda"))
    ap.add_argument("run", nargs="?", help="rescore: the run (mutation-RUN.json)")
    ap.add_argument("--json", default=None, help="cuda: where the results go")
    ap.add_argument("--timeout", type=float, default=300)
    args = ap.parse_args()
    t0 = time.time()
    if args.what == "cuda":
        todo, extra = cuda_only(), ("-k", "cuda")
    else:
        path = mutation.RESULTS / f"mutation-{args.run}.json"
        run = json.loads(path.read_text())
        todo, extra = [r for r in run["mutants"] if r["result"] != "killed"], ()
    out = []
    for m in todo:
        rec = run_one(m, args.timeout, extra)
        rec.setdefault("first_result", m.get("result"))
        out.append(rec)
        print(f"{m['module']}:{m['line']} {m['old']!r}->{m['new']!r}: {rec['result']} "
              f"({rec.get('seconds', 0):.0f} s)  {rec['first_failure'][:120]}", flush=True)
        if args.what == "cuda" and args.json:
            Path(args.json).write_text(json.dumps(out, indent=1) + "\n")
    if args.what == "rescore":
        commit = subprocess.run(["git", "rev-parse", "--short", "HEAD"], cwd=ROOT, capture_output=True,
                                text=True).stdout.strip()
        if not commit:  # (a git archive of a commit, as the runs of 2026-12-25 were made from: its COMMIT file)
            commit = (ROOT / "COMMIT").read_text().strip() if (ROOT / "COMMIT").exists() else "an unknown commit"
        run["rescore"] = {"date": time.strftime("%Y-%m-%d %H:%M"), "wall_s": round(time.time() - t0),
                          "how": f"replanted in the tree at {commit} (benchmarks/replant.py)", "mutants": out,
                          "not_drawn_again": [f"{r['module']}:{r['line']}" for r in out if r["result"] == "not found"]}
        path.write_text(json.dumps(run, indent=1) + "\n")


if __name__ == "__main__":
    main()
