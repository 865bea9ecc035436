"""docs/calibration.md cannot go stale: its tables are the rendering of docs/calibration.json, and that JSON is
what the experiments give today (recomputed here over shorter horizons where the columns allow)."""

import importlib.util
import json
from pathlib import Path

import numpy as np
import pytest

from warpfly import experiments as ex
from warpfly.coefficients import DEFAULT

ROOT = Path(__file__).resolve().parents[1]
_spec = importlib.util.spec_from_file_location("calibration_tables", ROOT / "docs" / "calibration_tables.py")
gen = importlib.util.module_from_spec(_spec)
_spec.loader.exec_module(gen)


@pytest.fixture(scope="module")
def committed():
    return json.loads(gen.RESULTS.read_text(encoding="utf-8"))


def test_tables_are_the_rendering_of_the_committed_json(committed):
    """Every generated table in docs/calibration.md is exactly what the script renders from the committed JSON."""
    md = gen.MARKDOWN.read_text(encoding="utf-8")
    rendered = gen.render(committed)
    assert set(rendered) <= set(gen.blocks(md))
    assert gen.update(md, rendered) == md


def test_committed_json_used_todays_defaults(committed):
    """The JSON was made with the defaults the commands use now (lift/drag preset, Table 1 protocol)."""
    assert committed["table1"]["protocol"] == ex.DEFAULT_PROTOCOL
    assert committed["table1"]["pitch_model"] == committed["claims"]["pitch_model"] == "paper"
    assert committed["table1_dynamic"]["pitch_model"] == "dynamic"
    for key in ("table1", "table1_other", "table1_dynamic", "claims", "cruise", "species", "course"):
        assert committed[key]["coefficients"] == DEFAULT
    assert committed["shapes"] == gen.shapes()  # the shapes the tables were flown with are the presets' today


def close(a, b, tol):
    assert a == pytest.approx(b, abs=tol), (a, b)


def test_table1_first_ten_seconds_match_a_fresh_run(committed):
    """Table 1's 1 s and 10 s columns (both protocols), the cruise table's 10 s column and a start-condition row
    recomputed over 10 s: the same trajectories as the committed 60 s runs' first 10 s (CPU runs are
    deterministic), to 0.5 cm/s."""
    for key in ("table1", "table1_other", "table1_dynamic"):
        c = committed[key]
        fresh = ex.table1(10.0, protocol=c["protocol"], pitch_model=c["pitch_model"])
        for f, c in zip(fresh["rows"], committed[key]["rows"]):
            for k in range(2):
                close(f["speed_cm_s"][k], c["speed_cm_s"][k], 0.5)
    fresh = ex.cruise(10.0)
    for f, c in zip(fresh["rows"], committed["cruise"]["rows"]):
        close(f["speed_cm_s"][0], c["speed_cm_s"][0], 0.5)
    first = committed["first_second"]
    fresh = ex.table1(gen.FIRST_SECOND_S, protocol=first[-1]["protocol"], start=first[-1]["start"])
    for f, c in zip(fresh["rows"], first[-1]["rows"]):
        np.testing.assert_allclose(f["speed_cm_s"], c["speed_cm_s"], atol=0.5)


def test_claims_match_a_fresh_run(committed):
    """The claims table recomputed in full (12 s, every species) agrees with the committed JSON."""
    fresh = ex.claims(committed["claims"]["seconds"])
    for f, c in zip(fresh["rows"], committed["claims"]["rows"]):
        for k, v in c["speed_cm_s"].items():
            close(f["speed_cm_s"][k], v, 0.5)
        np.testing.assert_allclose(f["feather_speed_cm_s"], c["feather_speed_cm_s"], atol=0.5)
        np.testing.assert_allclose(f["freq_speed_cm_s"], c["freq_speed_cm_s"], atol=0.5)
        assert f["checks"] == c["checks"]


def test_fig14_and_fig15_match_fresh_runs(committed):
    """Fig. 14's and Fig. 15's rows recomputed in full agree with the committed JSON."""
    fresh = ex.species(committed["species"]["seconds"])
    for f, c in zip(fresh["rows"], committed["species"]["rows"]):
        close(f["mean_speed_cm_s"], c["mean_speed_cm_s"], 0.5)
        close(f["vertical_oscillation_cm"], c["vertical_oscillation_cm"], 0.01)
        close(f["glide_share"], c["glide_share"], 0.01)
        close(f["wing_body_correlation"], c["wing_body_correlation"], 0.01)
        assert f["dives"] == c["dives"] and f["points_passed"] == c["points_passed"]
    fresh = ex.course(committed["course"]["seconds"])
    for f, c in zip(fresh["rows"], committed["course"]["rows"]):
        assert (f["points_passed"], f["retries"]) == (c["points_passed"], c["retries"])
        assert (f["time_s"] is None) == (c["time_s"] is None)
        if f["time_s"] is not None:
            close(f["time_s"], c["time_s"], 0.05)
