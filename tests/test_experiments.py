"""The paper's results, qualitatively, on short CPU runs (Table 1, Fig. 14, Fig. 15), and the commands."""

import json
import subprocess
import sys

import numpy as np
import pytest

from warpfly import experiments
from warpfly.course import fly_straight
from warpfly.kernels.types import Mode
from warpfly.species import PRESETS


@pytest.fixture(scope="module")
def table1():
    return experiments.table1(seconds=10.0)


def test_default_table1_protocol_is_the_fixed_wing_motion_comparison(table1):
    """The default reading compares the wing motions alone (controller off, the same command for every row), with
    the paper's body (prescribed pitch)."""
    assert experiments.DEFAULT_PROTOCOL == "fixed"
    assert table1["protocol"] == "fixed" and table1["pitch_model"] == "paper"


def test_no_forward_flight_without_feathering(table1):
    """Table 1 under the fixed protocol: without feathering or pitching the butterfly does not move along the course
    (row A, exactly 0 by symmetry), and pitching alone (row B) flies at most slowly: 0-25 cm/s (paper 10)."""
    a, b = table1["rows"][0], table1["rows"][1]
    assert a["speed_cm_s"] == [0.0, 0.0]
    assert 0.0 <= b["speed_cm_s"][-1] <= 25.0, b


def test_feathering_gives_forward_flight_and_pitching_adds_speed(table1):
    """Table 1: feathering gives the paper's 360 cm/s (within 15 %) at 10 s, feathering with pitching at least
    20 cm/s more (the paper: 360 and 400 at 60 s), both with the same flapping as rows A and B."""
    c, d = table1["rows"][2]["speed_cm_s"][-1], table1["rows"][3]["speed_cm_s"][-1]
    assert 306.0 <= c <= 414.0 and 306.0 <= d <= 414.0, (c, d)
    assert d - c >= 20.0, (c, d)


def test_fixed_protocol_flaps_every_row_at_ageha_level_flight_command():
    """The fixed protocol's command is the controller's for level flight (eq. 10-11 at psi_v = 0, worked out here
    from Table 2's Ageha: s = 80/140, up 5 + 85 s, down -5 - 70 s, 7 + 8 s Hz), the same for all four rows, and the
    offset stays 0 (eq. 12 at psi_v = 0)."""
    from warpfly.experiments import fly_table1, table1_variants

    s = 80.0 / 140.0
    up, down, freq = 5.0 + 85.0 * s, -5.0 - 70.0 * s, 7.0 + 8.0 * s
    run = fly_table1(table1_variants(PRESETS["ageha"]), 1.0, "fixed")
    assert np.all(run.mode[1:] == int(Mode.MANUAL))
    for k in range(4):
        flap = run.flap[:, k]
        assert flap.max() == pytest.approx(up, abs=0.3) and flap.min() == pytest.approx(down, abs=0.3)
        assert flap[: len(flap) // 6].min() == pytest.approx(down, abs=0.3)  # the first downstroke goes all the way
        tops = np.flatnonzero((flap[1:-1] > flap[:-2]) & (flap[1:-1] >= flap[2:]) & (flap[1:-1] > up - 1)) + 1
        assert np.diff(tops) == pytest.approx(600.0 / freq, abs=1.0)  # one beat at 11.57 Hz = 51.9 samples
    np.testing.assert_array_equal(run.offset, 0.0)


def test_table1_mean_pitch_and_offset_columns_mean_what_they_say():
    """With the paper's body the pitch is the offset plus the pitching curve, whose mean over whole beats is the
    middle of its two angles: rows without pitching (A, C) pitch exactly about their offset; under the controlled
    reading rows A and B, which cannot hold their height without feathering, are shown climbing head-up (a large
    offset) rather than looking still."""
    r = experiments.table1(seconds=6.0, protocol="controlled")
    rows = {x["row"]: x for x in r["rows"]}
    for k in ("A", "C"):
        assert rows[k]["mean_pitch_deg"] == pytest.approx(rows[k]["mean_offset_deg"], abs=0.5)
    for k in ("B", "D"):  # pitching +10/-10: its mean is 0, so the mean pitch is the mean offset, within the beat's share
        assert rows[k]["mean_pitch_deg"] == pytest.approx(rows[k]["mean_offset_deg"], abs=1.5)
    assert rows["A"]["mean_offset_deg"] > rows["C"]["mean_offset_deg"] + 10.0


@pytest.fixture(scope="module")
def claims():
    return experiments.claims(seconds=8.0)


def _claim_holds(row: dict, claim: str) -> bool:
    """The claim, judged here from the speeds themselves (not from the experiment's own ``checks``)."""
    v = row["speed_cm_s"]
    if claim == "flapping_alone_still":
        return abs(v["flapping"]) <= 5.0
    if claim == "pitching_alone_slow":
        return abs(v["pitching"]) <= 0.15 * v["feathering"]
    if claim == "feathering_propels":
        return v["feathering"] > max(100.0, abs(v["flapping"]), abs(v["pitching"]))
    if claim == "feathering_amplitude_optimum":
        scan = row["feather_speed_cm_s"]
        best = int(np.argmax(scan))
        return (0 < best and all(b > a for a, b in zip(scan[:best], scan[1:best + 1]))
                and all(b <= a for a, b in zip(scan[best:], scan[best + 1:])))
    f = row["freq_speed_cm_s"]
    return all(b > a for a, b in zip(f, f[1:]))


CLAIMS = ["flapping_alone_still", "pitching_alone_slow", "feathering_propels", "feathering_amplitude_optimum",
          "frequency_raises_speed"]
MISSES = {("ageha", "pitching_alone_slow"): "documented miss (docs/calibration.md, the misses): Table 2's pitching "
          "(+30/-20 deg) alone drifts the Ageha backwards at about a fifth of its feathering-alone speed"}


@pytest.mark.parametrize("name, claim", [
    pytest.param(n, c, marks=[pytest.mark.xfail(strict=True, reason=MISSES[n, c])] if (n, c) in MISSES else [])
    for n in experiments.SPECIES for c in CLAIMS])
def test_the_papers_claims_hold_in_every_species(claims, name, claim):
    """Section 5 / Table 1, in every species at its own level-flight command with the paper's body: flapping alone
    no forward flight, pitching alone at most slow flight (below 15 % of feathering alone), feathering propels,
    the speed rises with the feathering amplitude up to an optimum and falls beyond it, and rises with the
    flapping frequency. The experiment's own verdict agrees with this one."""
    row = next(r for r in claims["rows"] if r["species"] == name)
    assert row["checks"][claim] == _claim_holds(row, claim)
    assert _claim_holds(row, claim), row


def test_dynamic_pitch_is_opt_in_and_breaks_the_still_rows():
    """The shipped species fly the paper's body; the dynamic pitch, flown only when asked, rocks the body even in
    Table 1's row A and so drives it along the course: a thrust mechanism the paper does not have."""
    assert all(sp.shape.pitch_model == "prescribed" for sp in PRESETS.values())
    r = experiments.table1(seconds=10.0, pitch_model="dynamic")
    assert r["pitch_model"] == "dynamic" and abs(r["rows"][0]["speed_cm_s"][-1]) > 5.0, r["rows"][0]
    assert abs(r["rows"][0]["mean_pitch_deg"]) > 1.0  # the rocking body, not the offset (0), tilts the stroke force


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_species_sustains_flight_with_its_preset(name):
    """With its own Table 2 preset each species flies level along the course for 10 s: it keeps its height
    within a metre and moves forward."""
    run = fly_straight([PRESETS[name]], 10.0)
    assert abs(run.height_drift()[0]) < 100.0
    assert run.mean_speed(2.0)[0] > 100.0


@pytest.fixture(scope="module")
def fig14():
    return {r["species"]: r for r in experiments.species(seconds=12.0)["rows"]}


def test_fig14_flight_types(fig14):
    """Fig. 14: Monshiro bobs more than Ageha and dives; Ruri-tateha alternates flapping and gliding;
    Ichimonji-seseri flies with the least bobbing."""
    a, m, r, i = (fig14[k] for k in ("ageha", "monshiro", "ruri_tateha", "ichimonji_seseri"))
    assert m["vertical_oscillation_cm"] > a["vertical_oscillation_cm"]
    assert m["dives"] >= 1
    assert 0.05 < r["glide_share"] < 0.8
    assert i["vertical_oscillation_cm"] == min(x["vertical_oscillation_cm"] for x in fig14.values())


def test_fig14_ageha_body_moves_opposite_to_its_wings(fig14):
    """Fig. 14: Ageha's body moves opposite to its wings (the fluttering signature)."""
    assert fig14["ageha"]["wing_body_correlation"] < -0.1


@pytest.mark.xfail(strict=True, reason="documented miss (docs/calibration.md, Targets): Ichimonji-seseri's "
                   "whole-run height range on Fig. 14's course is over 5 cm (the start from rest; Fig. 14's table)")
def test_fig14_ichimonji_seseri_holds_its_height_within_5_cm(fig14):
    """Fig. 14: Ichimonji-seseri flies straight, its height within 5 cm."""
    i = fig14["ichimonji_seseri"]
    assert i["height_range_cm"][1] - i["height_range_cm"][0] < 5.0


def test_glider_alternates():
    """Ruri-tateha enters the glide repeatedly (flapping in between), not once."""
    run = fly_straight([PRESETS["ruri_tateha"]], 10.0)
    assert run.episodes(Mode.GLIDE)[0] >= 2
    assert 0.05 < run.share(Mode.GLIDE)[0] < 0.8


def test_fig15_course_slow_species_pass_every_point():
    """Fig. 15: Ageha and Monshiro pass all eight control points (1 cm spheres) of the course, without a miss."""
    rows = {r["species"]: r for r in experiments.course(seconds=40.0)["rows"]}
    for name in ("ageha", "monshiro"):
        assert rows[name]["points_passed"] == 8 and rows[name]["time_s"] is not None
        assert rows[name]["retries"] == 0, rows[name]  # the slow species do not miss a point and come back
    # (that the fast glider does, more than they, is test_fig15_the_fast_glider_misses_points_and_retries: a
    # documented miss with the retuned shapes)


@pytest.mark.xfail(strict=True, reason="documented miss (docs/calibration.md, Targets): with the retuned shapes "
                   "Ruri-tateha passes Fig. 15's points without a retry")
def test_fig15_the_fast_glider_misses_points_and_retries():
    """Fig. 15: the fast glider's wide turns miss points and come back (the paper); the slow species do not."""
    rows = {r["species"]: r for r in experiments.course(seconds=40.0)["rows"]}
    assert rows["ruri_tateha"]["retries"] >= 1
    assert max(rows["ageha"]["retries"], rows["monshiro"]["retries"]) < rows["ruri_tateha"]["retries"]


def test_experiment_command_json_matches_table(tmp_path):
    """`warpfly experiment table1 --json` prints both readings (fixed first) in one JSON document; the text
    output's rows are the JSON's rows; no file is written unless --plot asks for one."""
    cmd = [sys.executable, "-m", "warpfly.cli", "experiment", "table1", "--seconds", "2"]
    r = subprocess.run(cmd + ["--json"], capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert [t["protocol"] for t in doc["tables"]] == ["fixed", "controlled"]
    assert all(len(t["rows"]) == 4 for t in doc["tables"])
    t = subprocess.run(cmd, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert t.returncode == 0, t.stderr
    assert list(tmp_path.iterdir()) == []
    lines = [ln for ln in t.stdout.splitlines() if "|" in ln and ln.split("|")[0].split()[0] in "ABCD"]
    rows = [row for table in doc["tables"] for row in table["rows"]]
    assert len(lines) == len(rows) == 8
    for row, line in zip(rows, lines):  # row, feathering, pitching | speeds | height change | mean pitch | mean offset
        cells = [" ".join(part.split()) for part in line.split("|")]
        assert len(cells) == len(row["times_s"]) + 4, line
        speeds = [f"{v:.0f} / {p:g}" for v, p in zip(row["speed_cm_s"], row["paper_cm_s"])]
        assert cells[0] == f"{row['row']} {row['feathering_deg']} {row['pitching_deg']}", (line, row)
        assert cells[1:-3] == speeds, (line, speeds)
        assert cells[-3:] == [f"{row['height_change_cm']:.0f}", f"{row['mean_pitch_deg']:.1f}",
                              f"{row['mean_offset_deg']:.1f}"], line


def test_experiment_plot_only_when_asked(tmp_path):
    """--plot writes the PNG it names (and only then)."""
    plot = tmp_path / "t1.png"
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "experiment", "table1", "--seconds", "1",
                        "--protocol", "fixed", "--plot", str(plot)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    assert plot.stat().st_size > 1000 and sorted(tmp_path.iterdir()) == [plot]


def test_fixed_protocol_row_a_stays_exactly_still_with_the_paper_body():
    """Table 1, protocol fixed, the paper's prescribed pitch (the default): without feathering and pitching every
    wing force lies in the body's y-z plane and the body is level, so the butterfly never moves along the course
    (exactly 0, by symmetry); pitching alone (row B) breaks the symmetry."""
    from warpfly.experiments import fly_table1, table1_variants

    run = fly_table1(table1_variants(PRESETS["ageha"], ["A", "B"]), 1.0, "fixed")
    assert np.all(run.x[:, 0] == 0.0) and np.all(run.y[:, 0] == 0.0)
    assert np.abs(run.x[:, 1]).max() > 0.01


def test_controlled_protocol_flies_with_the_controller():
    """Protocol controlled: the paper's controller decides (cruise or climb modes, never manual)."""
    from warpfly.experiments import fly_table1, table1_variants

    run = fly_table1(table1_variants(PRESETS["ageha"], ["C"]), 0.5, "controlled")
    assert not np.any(run.mode == int(Mode.MANUAL))
    assert np.all(np.isin(run.mode[1:], [int(Mode.CRUISE), int(Mode.CLIMB), int(Mode.DESCEND)]))


def test_experiment_command_options(tmp_path):
    """`--protocol controlled` flies one reading and says so in its JSON; --help documents both and the pitch
    models; --protocol with another experiment is a one-line error, as is --pitch-model with Fig. 14's."""
    cmd = [sys.executable, "-m", "warpfly.cli", "experiment"]
    r = subprocess.run(cmd + ["table1", "--protocol", "controlled", "--seconds", "1", "--json"],
                       capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["protocol"] == "controlled" and "controller" in doc["protocol_description"]
    h = subprocess.run(cmd + ["--help"], capture_output=True, text=True, timeout=60)
    assert "fixed" in h.stdout and "controlled" in h.stdout and "level-flight command" in h.stdout
    assert "dynamic" in h.stdout and "beyond the paper" in h.stdout
    for bad, opt in ((["species", "--protocol", "fixed"], "--protocol"), (["course", "--pitch-model", "dynamic"],
                                                                           "--pitch-model")):
        e = subprocess.run(cmd + bad, capture_output=True, text=True, timeout=60)
        assert e.returncode == 2 and opt in e.stderr and "Traceback" not in e.stderr
