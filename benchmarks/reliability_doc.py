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
    return (f"Rescored: `python benchmarks/mutation.py rescore --run {name}`, {rs['date']}, {rs['wall_s'] / 60:.0f} min:"
            "\n\n" + mut.table(mut.now_scores(doc)))


# the later random runs (mutation-random-N.json): each run's own table and its rescored one, in sections
# <!-- mutation-N --> and <!-- mutation-N-now -->
LATER_RUNS = (2, 3, 4, 5)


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
