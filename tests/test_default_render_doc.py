"""The README's and docs/rendering.md's figures for the default render are the ones benchmarks/default_render.py
measured and saved (benchmarks/results/default_render.json)."""

import importlib.util
import json
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def _script():
    spec = importlib.util.spec_from_file_location("default_render", ROOT / "benchmarks" / "default_render.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


def test_documents_say_what_was_measured():
    mod = _script()
    doc = json.loads(mod.RESULTS.read_text())
    assert doc["runs"] and doc["runs"][0]["cold"]
    problems = mod.stale(doc)
    assert not problems, f"{problems}: run python benchmarks/default_render.py --doc"
