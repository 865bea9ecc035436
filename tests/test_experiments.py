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


def test_no_forward_flight_without_feathering(table1):
    """Table 1: without feathering there is no forward flight (the wings alone push no air backwards)."""
    none = table1["rows"][0]
    assert none["speed_cm_s"][-1] < 20.0


def test_feathering_gives_forward_flight_and_pitching_adds_speed(table1):
    """Table 1: feathering gives hundreds of cm/s; feathering with pitching is faster still, in Ageha's real
    300-400 cm/s."""
    f, fp = table1["rows"][2]["speed_cm_s"][-1], table1["rows"][3]["speed_cm_s"][-1]
    assert f > 200.0
    assert fp > f
    assert 300.0 <= fp <= 400.0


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


@pytest.mark.xfail(strict=True, reason="documented miss (docs/calibration.md, Targets): with the dynamic pitch "
                   "Ageha's wing/height correlation is about -0.02")
def test_fig14_ageha_body_moves_opposite_to_its_wings(fig14):
    """Fig. 14: Ageha's body moves opposite to its wings (the fluttering signature)."""
    assert fig14["ageha"]["wing_body_correlation"] < -0.1


@pytest.mark.xfail(strict=True, reason="documented miss (docs/calibration.md, Targets): Ichimonji-seseri's "
                   "height range on Fig. 14's course is about 7-8 cm")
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
    """`warpfly experiment table1 --json` prints one JSON document with the table's numbers and writes the plot."""
    plot = tmp_path / "t1.png"
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "experiment", "table1", "--seconds", "2", "--json",
                        "--plot", str(plot)], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["experiment"] == "table1" and len(doc["rows"]) == 4
    assert plot.stat().st_size > 1000
    t = subprocess.run([sys.executable, "-m", "warpfly.cli", "experiment", "table1", "--seconds", "2", "--plot", str(plot)],
                       capture_output=True, text=True, timeout=300)
    lines = [ln for ln in t.stdout.splitlines() if "|" in ln][1:]  # the table's rows, after its header
    assert len(lines) == len(doc["rows"])
    for row, line in zip(doc["rows"], lines):  # each row of the table is that row of the JSON, in the same order
        # columns: feathering pitching | one "warpfly / paper" speed per time | the height change
        cells = [" ".join(part.split()) for part in line.split("|")]
        assert len(cells) == len(row["times_s"]) + 2, line
        speeds = [f"{v:.0f} / {p:g}" for v, p in zip(row["speed_cm_s"], row["paper_cm_s"])]
        assert cells[0] == f"{row['feathering_deg']} {row['pitching_deg']}", (line, row)
        assert cells[1:-1] == speeds and cells[-1] == f"{row['height_change_cm']:.0f}", (line, speeds)
        assert all(np.isfinite(row["speed_cm_s"])) and np.isfinite(row["height_change_cm"])


def test_fixed_protocol_row_a_stays_exactly_still_with_the_prescribed_pitch():
    """Table 1, protocol fixed, the paper's prescribed pitch: without feathering and pitching every wing force lies in
    the body's y-z plane and the body is level, so the butterfly never moves along the course (exactly 0, by
    symmetry); pitching alone (row B) breaks the symmetry. With the (default) dynamic pitch the wings' moment rocks
    the body even in row A, and the body's own pitch tilts the stroke force forward (docs/calibration.md)."""
    from warpfly.experiments import fly_table1, table1_variants
    from warpfly.species import with_shape

    base = with_shape(PRESETS["ageha"], pitch_model="prescribed")
    run = fly_table1(table1_variants(base, ["A", "B"]), 1.0, "fixed")
    assert np.all(run.x[:, 0] == 0.0) and np.all(run.y[:, 0] == 0.0)
    assert np.abs(run.x[:, 1]).max() > 0.1
    dyn = fly_table1(table1_variants(PRESETS["ageha"], ["A"]), 1.0, "fixed")
    assert np.abs(dyn.x[:, 0]).max() > 0.1


def test_fixed_protocol_holds_table2_maximum_flapping_from_the_first_beat():
    """Protocol fixed: the controller is off (manual mode), and from the first stroke the wings beat between
    Table 2's maximum angles (Ageha +90 / -75 deg) at its maximum frequency (15 Hz: the top every 40 samples)."""
    from warpfly.experiments import fly_table1, table1_variants

    run = fly_table1(table1_variants(PRESETS["ageha"], ["C"]), 0.25, "fixed")
    flap = run.flap[:, 0]
    assert np.all(run.mode[1:] == int(Mode.MANUAL))
    assert flap.max() == pytest.approx(90.0, abs=0.5) and flap.min() == pytest.approx(-75.0, abs=0.5)
    assert flap[: len(flap) // 3].min() == pytest.approx(-75.0, abs=0.5)  # the first downstroke goes all the way
    tops = np.flatnonzero((flap[1:-1] > flap[:-2]) & (flap[1:-1] >= flap[2:]) & (flap[1:-1] > 80))
    np.testing.assert_array_equal(tops + 1, [40, 80, 120])


def test_controlled_protocol_flies_with_the_controller():
    """Protocol controlled: the paper's controller decides (cruise or climb modes, never manual)."""
    from warpfly.experiments import fly_table1, table1_variants

    run = fly_table1(table1_variants(PRESETS["ageha"], ["C"]), 0.5, "controlled")
    assert not np.any(run.mode == int(Mode.MANUAL))
    assert np.all(np.isin(run.mode[1:], [int(Mode.CRUISE), int(Mode.CLIMB), int(Mode.DESCEND)]))


def test_experiment_command_offers_both_table1_protocols(tmp_path):
    """`warpfly experiment table1 --protocol controlled` flies the other reading and says so in its JSON; --help
    documents both; --protocol with another experiment is a one-line error."""
    cmd = [sys.executable, "-m", "warpfly.cli", "experiment"]
    r = subprocess.run(cmd + ["table1", "--protocol", "controlled", "--seconds", "1", "--json", "--plot",
                              str(tmp_path / "p.png")], capture_output=True, text=True, timeout=300)
    assert r.returncode == 0, r.stderr
    doc = json.loads(r.stdout)
    assert doc["protocol"] == "controlled" and "controller" in doc["protocol_description"]
    h = subprocess.run(cmd + ["--help"], capture_output=True, text=True, timeout=60)
    assert "fixed" in h.stdout and "controlled" in h.stdout and "Table 2's maximum" in h.stdout
    e = subprocess.run(cmd + ["species", "--protocol", "fixed"], capture_output=True, text=True, timeout=60)
    assert e.returncode == 2 and "--protocol" in e.stderr and "Traceback" not in e.stderr
