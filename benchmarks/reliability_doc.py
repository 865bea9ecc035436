"""Writes the measured sections of docs/reliability.md (between <!-- name --> and <!-- /name --> markers) from the
results the scripts saved: the soak (benchmarks/soak.py) and the mutation runs (benchmarks/mutation.py).

    python benchmarks/reliability_doc.py          # rewrite the sections
    python benchmarks/reliability_doc.py --check  # exit 1 if the document is not what the results say

tests/test_reliability_doc.py runs the check, so the numbers in the document are the ones measured.
"""

from __future__ import annotations

import importlib.util
import json
import re
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "reliability.md"
RESULTS = ROOT / "benchmarks" / "results"


def _load(name: str):
    spec = importlib.util.spec_from_file_location(name, ROOT / "benchmarks" / f"{name}.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def planted_table(doc: dict) -> str:
    rows = ["| planted bug | module | result | first test to fail |", "|---|---|---|---|"]
    for r in doc["mutants"]:
        why = r.get("first_failure", "").replace("|", "/").removeprefix("FAILED ").split(" - ")[0]
        why = re.sub(r"^\S*?(?=tests/)", "", why)  # the staged copy's path (../../work/..., ../ws15-mut/...)
        rows.append(f"| {r['name']} | {r['module']} | {r['result']} | {why} |")
    killed = sum(r["result"] in ("killed", "timeout") for r in doc["mutants"])
    rows.append(f"| **{killed} of {len(doc['mutants'])} caught** | | | |")
    return "\n".join(rows)


def mutation_section(doc: dict) -> str:
    head = (f"Last run: `{doc['command'].replace('benchmarks/mutation.py', 'python benchmarks/mutation.py')}`, "
            f"{doc['date']}, this {doc['cpus']}-CPU machine (shared), {doc['wall_s'] / 3600:.1f} h"
            + (f"; {doc['note']}" if doc.get("note") else "") + ":")
    return head + "\n\n" + _load("mutation").table(doc["mutants"])


def rescored_table(doc: dict, name: str) -> str:
    """The run's table with its survivors' results after the tests written for them (``mutation.py rescore``)."""
    mut = _load("mutation")
    rs = doc.get("rescore")
    if not rs:
        return "(not rescored yet)"
    how = rs.get("how") or f"`python benchmarks/mutation.py rescore --run {name}`"
    return (f"Rescored: {how}, {rs['date']}, {rs['wall_s'] / 60:.0f} min:" "\n\n" + mut.table(mut.now_scores(doc)))


# the later random runs (mutation-random-N.json): each run's own table and its rescored one, in sections
# <!-- mutation-N --> and <!-- mutation-N-now -->
LATER_RUNS = (2, 3, 4, 5, 6, 7)
CLASSES = RESULTS / "mutation-classes.json"  # the survivors read by hand
TARGET = 85.0  # issue 28: every module at least this score, timeouts counted as survivors


def module_scores() -> list[dict]:
    """Per module, the mutants of the last run that drew it, each as it stands now (rescored), the survivors
    classed by hand (mutation-classes.json): killed (by the tests, or by a test planted by hand where a rescore
    could not draw it again), equivalent, CUDA only, a hang only the timeout caught, real and left, not read yet.
    The score leaves the equivalent ones out and counts every other survivor against the module; ``left`` holds
    the survivors still standing, each with its class entry."""
    mut = _load("mutation")
    classes = {}
    if CLASSES.exists():
        for c in json.loads(CLASSES.read_text())["survivors"]:
            classes.setdefault((c["run"], c["module"], c["line"], c["old"], c["new"]), []).append(c)
    latest = {}
    for name in ["random", *(f"random-{n}" for n in LATER_RUNS)]:
        f = RESULTS / f"mutation-{name}.json"
        if not f.exists():
            continue
        by = {}
        for r in mut.now_scores(json.loads(f.read_text())):
            by.setdefault(r["module"], []).append(r)
        latest |= {m: (name, rs) for m, rs in by.items()}
    rows = []
    for module, (name, rs) in sorted(latest.items()):
        row = {"module": module, "run": name, "mutants": len(rs), "killed": 0, "equivalent": 0, "cuda-only": 0,
               "hang": 0, "real": 0, "unread": 0, "left": []}
        for r in rs:
            if r["result"] == "killed":
                row["killed"] += 1
                continue
            entries = classes.get((name, module, r["line"], r["old"], r["new"]), [])
            c = entries.pop(0) if entries else {"class": "not read yet", "why": ""}
            kind = {"killed-by-hand": "killed", "not read yet": "unread"}.get(c["class"], c["class"])
            row[kind] += 1
            if kind != "killed":
                row["left"].append((r, c))
        counted = row["mutants"] - row["equivalent"]
        row["score"] = 100.0 * row["killed"] / counted if counted else None
        rows.append(row)
    return rows


def survivors_left() -> str:
    """Every mutant still standing in a module's last run (rescored), with its class and why (the classes file)."""
    rows = ["| mutant | run | class | why |", "|---|---|---|---|"]
    for r in module_scores():
        for m, c in r["left"]:
            tok = f"`{m['old']}` -> `{m['new']}`".replace("|", "/")
            rows.append(f"| {m['module']}:{m['line']} {tok} | {r['run']} | {c['class']} | {c['why'].replace('|', '/')} |")
    return "\n".join(rows)


def module_table() -> str:
    rows = module_scores()
    out = ["| module | run | mutants | killed | equivalent | CUDA only | hang | real, left | not read yet | score |",
           "|---|---|---|---|---|---|---|---|---|---|"]
    for r in rows:
        score = "-" if r["score"] is None else f"{r['score']:.0f} %"
        out.append(f"| {r['module']} | {r['run']} | {r['mutants']} | {r['killed']} | {r['equivalent']} | "
                   f"{r['cuda-only']} | {r['hang']} | {r['real']} | {r['unread']} | {score} |")
    low = [r["module"] for r in rows if r["score"] is not None and r["score"] < TARGET]
    total = sum(r["mutants"] for r in rows)
    out.append(f"\n{len(rows)} modules, {total} mutants; below {TARGET:.0f} %: "
               + (", ".join(low) if low else "none") + ".")
    return "\n".join(out)


def sections() -> dict[str, str]:
    out = {}
    if list(RESULTS.glob("soak-*x.json")):
        out["soak"] = _load("soak").report()
    for kind, render in (("random", mutation_section), ("planted", planted_table)):
        f = RESULTS / f"mutation-{kind}.json"
        if f.exists():
            out["mutation" if kind == "random" else "planted"] = render(json.loads(f.read_text()))
    for n in LATER_RUNS:
        f = RESULTS / f"mutation-random-{n}.json"
        if f.exists():
            doc = json.loads(f.read_text())
            out[f"mutation-{n}"] = mutation_section(doc)
            out[f"mutation-{n}-now"] = rescored_table(doc, f"random-{n}")
    out["mutation-modules"] = module_table()
    out["mutation-left"] = survivors_left()
    return out


def render(text: str) -> str:
    for name, body in sections().items():
        pattern = re.compile(rf"(<!-- {name} -->\n).*?(<!-- /{name} -->)", re.S)
        if not pattern.search(text):
            raise ValueError(f"docs/reliability.md has no <!-- {name} --> section")
        text = pattern.sub(lambda m: m.group(1) + body + "\n" + m.group(2), text)
    return text


def main() -> None:
    text = DOC.read_text()
    new = render(text)
    if "--check" in sys.argv:
        if new != text:
            print("docs/reliability.md is not what benchmarks/results/ say: run python benchmarks/reliability_doc.py",
                  file=sys.stderr)
            sys.exit(1)
        return
    DOC.write_text(new)


if __name__ == "__main__":
    main()
