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
    first) and with the dynamic pitch (beyond the paper), the claims per species, Fig. 14 and Fig. 15."""
    from warpfly import experiments as ex

    other = [p for p in ex.TABLE1_PROTOCOLS if p != ex.DEFAULT_PROTOCOL][0]
    starts = [ex.table1(FIRST_SECOND_S, protocol=p, start=st, device=device)
              for p in ex.TABLE1_PROTOCOLS for st in ex.TABLE1_STARTS if not (st == "ramp" and p == "controlled")]
    return {
        "table1": ex.table1(device=device),
        "table1_other": ex.table1(protocol=other, device=device),
        "table1_dynamic": ex.table1(device=device, pitch_model="dynamic"),
        "shapes": shapes(),
        "claims": ex.claims(device=device),
        "cruise": ex.cruise(device=device),
        "species": ex.species(device=device),
        "course": ex.course(device=device),
        "first_second": starts,
    }


def shapes() -> dict:
    """The presets' shape parameters, by species (what the experiments flew)."""
    from warpfly.species import PRESETS

    return {name: sp.shape.model_dump() for name, sp in PRESETS.items()}


def shapes_markdown(shape: dict) -> str:
    keys = ["pitch_model", "downstroke_fraction", "flap_cycloid", "feather_lead", "feather_sharpness", "pitch_lag"]
    lines = ["| species | " + " | ".join(f"`{k}`" for k in keys) + " |", "|---|" + "---|" * len(keys)]
    for name, sh in shape.items():
        lines.append(f"| {name} | " + " | ".join(str(sh[k]) if isinstance(sh[k], str) else f"{sh[k]:g}" for k in keys)
                     + " |")
    return "\n".join(lines)


FIRST_SECOND_S = 10.0  # the start-condition runs: long enough for the 10 s column


def _num(v: float | None, fmt: str = ".0f") -> str:
    return "–" if v is None else format(v, fmt)


def table1_markdown(r: dict) -> str:
    times = r["rows"][0]["times_s"]
    head = "| row | feathering | pitching | " + " | ".join(f"{t:g} s warpfly / paper" for t in times)
    head += (f" | height change over the run [cm] | mean body pitch after {r['mean_from_s']:g} s [deg] | mean offset "
             f"after {r['mean_from_s']:g} s [deg] | spread of the speed after {min(10.0, r['seconds'] / 2):g} s "
             "[cm/s, SD] |")
    cmd = r.get("command")
    flap = "" if not cmd else (f" Every row flaps at {cmd['up_deg']:+.1f}/{cmd['down_deg']:+.1f} deg, "
                               f"{cmd['freq_hz']:.2f} Hz, offset {cmd['offset_deg']:g} deg.")
    lines = [f"Protocol `{r['protocol']}` ({r['protocol_description']}); body `{r['pitch_model']}` "
             f"({r['pitch_model_description']}); lift/drag `{r['coefficients']}`; {r['seconds']:g} s; forward speed "
             f"[cm/s] averaged over 0.2 s.{flap}", "", head, "|" + "---|" * (7 + len(times))]
    for row in r["rows"]:
        cells = " | ".join(f"{v:.0f} / {p:g}" for v, p in zip(row["speed_cm_s"], row["paper_cm_s"]))
        lines.append(f"| {row['row']} | {row['feathering_deg']} | {row['pitching_deg']} | {cells} | "
                     f"{row['height_change_cm']:.0f} | {row['mean_pitch_deg']:.1f} | {row['mean_offset_deg']:.1f} | "
                     f"{row['speed_spread_cm_s']:.1f} |")
    return "\n".join(lines)


CLAIM_NAMES = {
    "flapping_alone_still": "flapping alone: no forward flight",
    "pitching_alone_slow": "pitching alone: at most slow flight",
    "feathering_propels": "feathering propels",
    "feathering_amplitude_optimum": "speed rises with the feathering amplitude up to an optimum",
    "frequency_raises_speed": "speed rises with the flapping frequency",
}


def claims_markdown(r: dict) -> str:
    lines = [f"Body `{r['pitch_model']}`; lift/drag `{r['coefficients']}`; the controller off, each species at its own "
             f"level-flight command (eq. 10-12 at psi_v = 0), offset 0, from rest; forward speed at "
             f"{r['seconds']:g} s [cm/s] (height change over the run [cm]).", ""]
    scales = r["rows"][0]["feather_scales"]
    lines += ["| species | command | flapping alone | + Table 2 pitching | + Table 2 feathering | all three | "
              f"feathering x {', '.join(f'{k:g}' for k in scales)} (no pitching) | frequency scan [Hz: cm/s] | "
              "claims that fail |", "|---|---|---|---|---|---|---|---|---|"]
    for row in r["rows"]:
        c, v, h = row["command"], row["speed_cm_s"], row["height_change_cm"]
        cell = {k: f"{v[k]:.0f} ({h[k]:+.0f})" for k in v}
        scan = ", ".join(f"{x:.0f}" for x in row["feather_speed_cm_s"])
        freq = ", ".join(f"{f:.1f}: {x:.0f}" for f, x in zip(row["freq_hz"], row["freq_speed_cm_s"]))
        bad = [CLAIM_NAMES[k] for k, ok in row["checks"].items() if not ok]
        lines.append(f"| {row['species']} | {c['up_deg']:+.1f}/{c['down_deg']:+.1f} deg, {c['freq_hz']:.2f} Hz | "
                     f"{cell['flapping']} | {cell['pitching']} | {cell['feathering']} | {cell['all']} | {scan} "
                     f"(optimum x{row['feather_optimum_scale']:g}) | {freq} | {'; '.join(bad) or 'none'} |")
    return "\n".join(lines)


def species_markdown(r: dict) -> str:
    lines = [f"Lift/drag `{r['coefficients']}`; {r['seconds']:g} s; measures after the first 2 s.", "",
             "| species | mean speed [cm/s] | bobbing within the beat [cm RMS] | glide share | dives | "
             "wing/height correlation | height range [cm]: whole run / after 2 s | control points passed |",
             "|---|---|---|---|---|---|---|---|"]
    for row in r["rows"]:
        lines.append(f"| {row['species']} | {row['mean_speed_cm_s']:.0f} | {row['vertical_oscillation_cm']:.2f} | "
                     f"{row['glide_share']:.2f} | {row['dives']} | {row['wing_body_correlation']:.2f} | "
                     f"{row['height_range_cm'][1] - row['height_range_cm'][0]:.1f} / "
                     f"{row['height_range_after_start_cm']:.1f} | {row['points_passed']} |")
    return "\n".join(lines)


def course_markdown(r: dict) -> str:
    lines = [f"Lift/drag `{r['coefficients']}`; at most {r['seconds']:g} s.", "",
             "| species | radius [cm] | points passed | retries | time [s] |", "|---|---|---|---|---|"]
    for row in r["rows"]:
        lines.append(f"| {row['species']} | {row['radius_cm']:g} | {row['points_passed']}/{row['of']} | "
                     f"{row['retries']} | {_num(row['time_s'], '.1f')} |")
    return "\n".join(lines)


def cruise_markdown(r: dict) -> str:
    times = r["rows"][0]["times_s"]
    lines = [f"Lift/drag `{r['coefficients']}`; the paper's controller, a control point kept 200 cm ahead at the "
             f"start height; from rest.", "",
             "| species | " + " | ".join(f"speed at {t:g} s [cm/s]" for t in times) + " | largest height excursion "
             "after 2 s [cm] |", "|---|" + "---|" * (len(times) + 1)]
    for row in r["rows"]:
        lines.append(f"| {row['species']} | " + " | ".join(f"{v:.0f}" for v in row["speed_cm_s"]) +
                     f" | {row['height_excursion_cm']:.0f} |")
    return "\n".join(lines)


def first_second_markdown(runs: list[dict]) -> str:
    lines = ["| protocol | start | B, C, D at 1 s [cm/s] (paper 10, 10, 10) | at 10 s (paper 10, 360, 360) | "
             "C's speed (0.1 s mean) first reaches 10 cm/s at [s] | C's mean forward acceleration over the first second "
             "[g] |", "|---|---|---|---|---|---|"]
    for r in runs:
        b, c, d = r["rows"][1:]
        lines.append(f"| {r['protocol']} | {r['start']}: {r['start_description']} | "
                     f"{b['speed_cm_s'][0]:.0f}, {c['speed_cm_s'][0]:.0f}, {d['speed_cm_s'][0]:.0f} | "
                     f"{b['speed_cm_s'][1]:.0f}, {c['speed_cm_s'][1]:.0f}, {d['speed_cm_s'][1]:.0f} | "
                     f"{_num(c['time_to_10_cm_s'], '.2f')} | {c['speed_cm_s'][0] / (980.0 * c['times_s'][0]):.2f} |")
    return "\n".join(lines)


def _row(result: dict, name: str, key: str = "row") -> dict:
    return next(r for r in result["rows"] if r[key] == name)


def targets(results: dict) -> list[tuple[str, str, bool]]:
    """The issue's targets, each (what, measured, met), from the results."""
    t1 = results["table1"]
    out = []
    band = {"A": (0.0, 0.0), "B": (0.0, 25.0)}  # the paper's 0 and 10-15 cm/s: A exactly still, B slow
    for row in t1["rows"]:
        for t, v, p in zip(row["times_s"], row["speed_cm_s"], row["paper_cm_s"]):
            if t < 10.0:
                continue
            if row["row"] in band:
                lo, hi = band[row["row"]]
                what = "exactly 0" if hi == 0 else f"{lo:g}–{hi:g} cm/s (paper {p:g})"
                out.append((f"Table 1 {row['row']} at {t:g} s: {what}", f"{v:.0f} cm/s", lo <= v <= hi))
            else:
                out.append((f"Table 1 {row['row']} at {t:g} s within 15 % of {p:g} cm/s", f"{v:.0f} cm/s "
                            f"({100 * (v / p - 1):+.0f} %, {v - p:+.0f} cm/s)", abs(v / p - 1) <= 0.15))
    c, d = (_row(t1, k)["speed_cm_s"] for k in "CD")
    for k, t in enumerate(_row(t1, "C")["times_s"]):
        if t >= 10.0:
            out.append((f"feathering + pitching at least 20 cm/s faster than feathering alone at {t:g} s (D − C)",
                        f"{d[k] - c[k]:+.0f} cm/s", d[k] - c[k] >= 20.0))
    for row in results["claims"]["rows"]:
        bad = [CLAIM_NAMES[k] for k, ok in row["checks"].items() if not ok]
        out.append((f"the paper's claims in {row['species']} (claims table)", "; ".join(bad) + " fail" if bad else
                    "all hold", not bad))
    for k, row in enumerate(t1["rows"][1:]):
        v = row["speed_cm_s"][0]
        out.append((f"Table 1 {row['row']} at 1 s within 15 % of 10 cm/s", f"{v:.0f} cm/s", abs(v / 10 - 1) <= 0.15))
    cr = _row(results["cruise"], "ageha", "species")
    v = cr["speed_cm_s"][-1]
    out.append((f"Table 2 Ageha on the controlled straight course: 300–400 cm/s at {results['cruise']['seconds']:g} s",
                f"{v:.0f} cm/s" + ("" if 300 <= v <= 400 else f" ({v - min(max(v, 300), 400):+.0f} cm/s)"),
                300 <= v <= 400))
    sp = {r["species"]: r for r in results["species"]["rows"]}
    a, m, r_, i = (sp[k] for k in ("ageha", "monshiro", "ruri_tateha", "ichimonji_seseri"))
    out.append(("Fig. 14 Ageha: body opposite to the wings (correlation < −0.1)", f"{a['wing_body_correlation']:.2f}",
                a["wing_body_correlation"] < -0.1))
    out.append(("Fig. 14 Monshiro bobs more than Ageha and dives", f"{m['vertical_oscillation_cm']:.2f} vs "
                f"{a['vertical_oscillation_cm']:.2f} cm, {m['dives']} dives",
                m["vertical_oscillation_cm"] > a["vertical_oscillation_cm"] and m["dives"] >= 1))
    out.append(("Fig. 14 Ruri-tateha alternates flapping and gliding (glide share 0.05–0.8)",
                f"{r_['glide_share']:.2f}", 0.05 < r_["glide_share"] < 0.8))
    least = min(x["vertical_oscillation_cm"] for x in sp.values())
    rng = i["height_range_cm"][1] - i["height_range_cm"][0]
    out.append(("Fig. 14 Ichimonji-seseri straight, least bobbing, height range < 5 cm (whole run)",
                f"{i['vertical_oscillation_cm']:.2f} cm, range {rng:.1f} cm ({i['height_range_after_start_cm']:.1f} "
                f"cm after the first 2 s)",
                i["vertical_oscillation_cm"] == least and rng < 5.0))
    fast = [r for r in results["course"]["rows"] if r["species"] in ("ruri_tateha", "ichimonji_seseri")]
    out.append(("Fig. 15 the fast species (Ruri-tateha, Ichimonji-seseri) sometimes miss a point and retry",
                ", ".join(f"{r['species']} {r['retries']}" for r in fast) + " retries",
                any(r["retries"] >= 1 for r in fast)))
    for row in results["course"]["rows"]:
        out.append((f"Fig. 15 {row['species']} passes all {row['of']} control points",
                    f"{row['points_passed']}/{row['of']}, {row['retries']} retries", row["points_passed"] == row["of"]))
    return out


def targets_markdown(results: dict) -> str:
    lines = ["| target | measured | met |", "|---|---|---|"]
    lines += [f"| {what} | {value} | {'yes' if ok else '**no**'} |" for what, value, ok in targets(results)]
    return "\n".join(lines)


def render(results: dict) -> dict[str, str]:
    """The generated blocks' text, by block name."""
    return {"table1": table1_markdown(results["table1"]), "table1-other": table1_markdown(results["table1_other"]),
            "table1-dynamic": table1_markdown(results["table1_dynamic"]), "claims": claims_markdown(results["claims"]),
            "shapes": shapes_markdown(results["shapes"]),
            "cruise": cruise_markdown(results["cruise"]),
            "fig14": species_markdown(results["species"]), "fig15": course_markdown(results["course"]),
            "first-second": first_second_markdown(results["first_second"]), "targets": targets_markdown(results)}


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
