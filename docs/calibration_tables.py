"""The paper-vs-warpfly tables of docs/calibration.md, generated from the experiments' JSON (never typed in).

    python docs/calibration_tables.py            # run the experiments (CPU, ~1 min), write docs/calibration.json
                                                 # and rewrite the generated tables in docs/calibration.md
    python docs/calibration_tables.py --render   # only re-render the tables from the committed JSON
    python docs/calibration_tables.py --check    # exit 1 if the tables differ from the committed JSON's rendering

Each generated table sits between ``<!-- generated:NAME -->`` and ``<!-- /generated:NAME -->``;
tests/test_calibration_docs.py checks that the tables match the JSON and that a fresh (shorter) run matches it.
"""

from __future__ import annotations

import argparse
import json
import re
import sys
from pathlib import Path

DOCS = Path(__file__).resolve().parent
MARKDOWN = DOCS / "calibration.md"
RESULTS = DOCS / "calibration.json"


def run_experiments(device: str = "cpu") -> dict:
    """Every experiment the tables show, with the commands' defaults: Table 1 under both protocols (the default
    first), Fig. 14 and Fig. 15."""
    from warpfly import experiments as ex

    other = [p for p in ex.TABLE1_PROTOCOLS if p != ex.DEFAULT_PROTOCOL][0]
    return {
        "table1": ex.table1(device=device),
        "table1_other": ex.table1(protocol=other, device=device),
        "species": ex.species(device=device),
        "course": ex.course(device=device),
    }


def _num(v: float | None, fmt: str = ".0f") -> str:
    return "–" if v is None else format(v, fmt)


def table1_markdown(r: dict) -> str:
    times = r["rows"][0]["times_s"]
    head = "| feathering | pitching | " + " | ".join(f"{t:g} s warpfly / paper" for t in times)
    head += " | height change over the run [cm] | largest height excursion [cm] |"
    lines = [f"Protocol `{r['protocol']}` ({r['protocol_description']}); lift/drag `{r['coefficients']}`; "
             f"{r['seconds']:g} s; forward speed [cm/s] averaged over 0.2 s.", "", head,
             "|" + "---|" * (4 + len(times))]
    for row in r["rows"]:
        cells = " | ".join(f"{v:.0f} / {p:g}" for v, p in zip(row["speed_cm_s"], row["paper_cm_s"]))
        lines.append(f"| {row['feathering_deg']} | {row['pitching_deg']} | {cells} | {row['height_change_cm']:.0f} | "
                     f"{row['height_excursion_cm']:.0f} |")
    return "\n".join(lines)


def species_markdown(r: dict) -> str:
    lines = [f"Lift/drag `{r['coefficients']}`; {r['seconds']:g} s; measures after the first 2 s.", "",
             "| species | mean speed [cm/s] | bobbing within the beat [cm RMS] | glide share | dives | "
             "wing/height correlation | control points passed |", "|---|---|---|---|---|---|---|"]
    for row in r["rows"]:
        lines.append(f"| {row['species']} | {row['mean_speed_cm_s']:.0f} | {row['vertical_oscillation_cm']:.2f} | "
                     f"{row['glide_share']:.2f} | {row['dives']} | {row['wing_body_correlation']:.2f} | "
                     f"{row['points_passed']} |")
    return "\n".join(lines)


def course_markdown(r: dict) -> str:
    lines = [f"Lift/drag `{r['coefficients']}`; at most {r['seconds']:g} s.", "",
             "| species | radius [cm] | points passed | retries | time [s] |", "|---|---|---|---|---|"]
    for row in r["rows"]:
        lines.append(f"| {row['species']} | {row['radius_cm']:g} | {row['points_passed']}/{row['of']} | "
                     f"{row['retries']} | {_num(row['time_s'], '.1f')} |")
    return "\n".join(lines)


def render(results: dict) -> dict[str, str]:
    """The generated blocks' text, by block name."""
    return {"table1": table1_markdown(results["table1"]), "table1-other": table1_markdown(results["table1_other"]),
            "fig14": species_markdown(results["species"]), "fig15": course_markdown(results["course"])}


def blocks(markdown: str) -> dict[str, str]:
    """The generated blocks found in ``markdown``, by name."""
    pat = re.compile(r"<!-- generated:(?P<name>[\w-]+) -->\n(?P<body>.*?)\n<!-- /generated:(?P=name) -->", re.S)
    return {m["name"]: m["body"] for m in pat.finditer(markdown)}


def update(markdown: str, rendered: dict[str, str]) -> str:
    """``markdown`` with every generated block replaced by its rendering (a missing block is an error)."""
    missing = set(rendered) - set(blocks(markdown))
    if missing:
        raise SystemExit(f"{MARKDOWN}: no generated block(s) {sorted(missing)}")
    for name, body in rendered.items():
        pat = re.compile(rf"(<!-- generated:{name} -->\n).*?(\n<!-- /generated:{name} -->)", re.S)
        markdown = pat.sub(lambda m, body=body: m[1] + body + m[2], markdown)
    return markdown


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--render", action="store_true", help="re-render the tables from the committed JSON only")
    ap.add_argument("--check", action="store_true", help="exit 1 if the tables differ from the JSON's rendering")
    ap.add_argument("--device", default="cpu")
    a = ap.parse_args(argv)
    if a.check or a.render:
        results = json.loads(RESULTS.read_text(encoding="utf-8"))
    else:
        results = run_experiments(a.device)
        RESULTS.write_text(json.dumps(results, indent=1) + "\n", encoding="utf-8")
    text = MARKDOWN.read_text(encoding="utf-8")
    new = update(text, render(results))
    if a.check:
        if new != text:
            print(f"{MARKDOWN} is stale: run python docs/calibration_tables.py --render", file=sys.stderr)
            return 1
        return 0
    MARKDOWN.write_text(new, encoding="utf-8")
    return 0


if __name__ == "__main__":
    sys.exit(main())
