"""BENCHMARKS.md's current figures are what benchmarks/current_figures.py makes of the result files now: the newest
session of each figure and machine, a target's "met?" from the measured values."""

import importlib.util
import json
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture()
def cf():
    spec = importlib.util.spec_from_file_location("current_figures", ROOT / "benchmarks" / "current_figures.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_benchmarks_md_is_what_the_results_say(cf):
    text = cf.DOC.read_text()
    m = cf.MARK.search(text)
    assert m, "BENCHMARKS.md has no <!-- current-figures --> block"
    assert m[2] == cf.block(), "run python benchmarks/current_figures.py"


PIPE = """        N  frame ms  substeps/s  flight ms   flight/s  behave+grid ms  grid ms
  1000000      4.18    {a}       3.30   {b}            1.04     0.13  advance_fast_math_100_r128
  1000000      5.46    3.00e+10       4.55    4.4e+10                           advance_fast_math (generic)
"""
SASS = """advance_fast_math_10x_r128
advance_fast_math_10x_r128_3d62e61c      registers  {r}  spills/stack   {s} B
                                         SASS 1440 instructions, largest inner loop {loop}; LDL 13 STL 12
"""


def session(root: Path, name: str, gpu: str = "", **files: str) -> None:
    d = root / name
    d.mkdir(parents=True)
    if gpu:
        (d / "gpu.txt").write_text(gpu)
    for f, text in files.items():
        (d / f.replace("__", ".")).write_text(text)


def test_the_newest_session_of_each_figure_and_machine_is_quoted(cf, tmp_path, monkeypatch):
    """Known values in made-up sessions: the later date wins, on one date the later time in gpu.txt, each card
    apart; the newest SASS file is read, an older commit's (sass_sm90_<hash>.txt) beside it is not."""
    h100 = "NVIDIA H100 80GB HBM3, 580.178.04, 81559 MiB, 1980 MHz\n"
    h200 = "NVIDIA H200, 580.178.04, 143771 MiB, 1980 MHz\n"
    session(tmp_path, "2026-12-30-h100-b", "2026-12-30T08:00:00Z\n" + h100,
            pipeline__txt=PIPE.format(a="5.10e+10", b="6.50e+10"))
    session(tmp_path, "2026-12-30-h100-a", "2026-12-30T09:00:00Z\n" + h100,
            pipeline__txt=PIPE.format(a="6.20e+10", b="6.90e+10"))
    session(tmp_path, "2026-12-31-h200", h200, pipeline__txt=PIPE.format(a="4.00e+10", b="5.00e+10"))
    session(tmp_path, "2027-01-02-cpu-x", sass_sm90__txt=SASS.format(r=96, s=0, loop=401),
            sass_sm90_0123abc__txt=SASS.format(r=128, s=88, loop=767))
    session(tmp_path, "2027-01-01-cpu-y", sass_sm90__txt=SASS.format(r=111, s=8, loop=500))
    monkeypatch.setattr(cf, "RESULTS", tmp_path)
    monkeypatch.setattr(cf, "ROOT", tmp_path)
    found = cf.collect()
    assert found[("pipeline", "NVIDIA H100 80GB HBM3")]["session"].name == "2026-12-30-h100-a"
    assert found[("pipeline", "NVIDIA H200")]["session"].name == "2026-12-31-h200"
    what, text, values = cf.measured("pipeline", found[("pipeline", "NVIDIA H100 80GB HBM3")])
    assert values == [6.2e10] and text.startswith("6.2e10 at 1e6 (generic 3e10)")
    assert cf.measured("flight", found[("flight", "NVIDIA H200")])[2] == [5.0e10]
    sass = found[("sass", cf.SASS)]
    assert [f.name for f, _ in sass["files"]] == ["sass_sm90.txt"] and sass["date"] == "2027-01-02"
    assert sass["files"][0][1] == [("advance_fast_math_10x_r128", 96, 0, 1440, 401, 13, 12)]
    rows = cf.targets_table(found)
    assert any("6.2e10" in r and "| met |" in r for r in rows)  # 6.2e10 >= 6e10
    assert any("6.9e10" in r and "1.01x short" in r for r in rows)  # 7e10 / 6.9e10


def test_met_says_how_far_short(cf):
    """Against ratios worked out by hand."""
    assert cf.met([4.79e10, 4.93e10], 6e10) == "1.22-1.25x short"  # 6 / 4.93 = 1.217, 6 / 4.79 = 1.253
    assert cf.met([58.7, 63.7], 60.0) == "met in 1 of 2"
    assert cf.met([104.0, 80.0], 120.0, higher=False) == "met"
    assert cf.met([130.0], 120.0, higher=False) == "1.08x short"
    assert cf.met([], 1.0) == "no result"


def test_default_render_row_quotes_the_saved_runs(cf):
    doc = json.loads((ROOT / "benchmarks" / "results" / "default_render.json").read_text())
    what, text, values = cf.measured("default_render", {"files": [(None, doc)]})
    assert values == [r["wall_s"] for r in doc["runs"] if r["variant"] == "default"]
    assert f"{doc['runs'][0]['wall_s']:.0f} s" in text


def test_a_sass_before_file_is_the_column_beside_the_newer_one(cf, tmp_path, monkeypatch):
    """A session's sass_sm90_before.txt (an A/B's before) is not quoted as rows of its own: its substep loops stand
    in a column beside the newer file's kernels."""
    session(tmp_path, "2027-01-03-sm90", sass_sm90_after__txt=SASS.format(r=96, s=0, loop=401),
            sass_sm90_before__txt=SASS.format(r=128, s=88, loop=767))
    monkeypatch.setattr(cf, "RESULTS", tmp_path)
    monkeypatch.setattr(cf, "ROOT", tmp_path)
    rows = cf.sass_table(cf.collect())
    kernels = [r for r in rows if r.startswith("| advance_")]
    assert kernels == ["| advance_fast_math_10x_r128 | 96 | 0 | 1440 | 401 | 13 / 12 | 767 |"], rows
    assert "sass_sm90_after.txt` against `" in rows[0] and rows[0].count("sass_sm90_before.txt") == 1
