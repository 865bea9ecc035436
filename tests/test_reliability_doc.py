"""docs/reliability.md: every test it names exists, and its measured numbers are the ones the scripts saved."""

import ast
import importlib.util
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "reliability.md"


def test_every_test_the_promises_name_exists():
    named = set(re.findall(r"`(tests/test_\w+\.py)::(\w+)`", DOC.read_text()))
    assert len(named) >= 30
    for path, name in sorted(named):
        tree = ast.parse((ROOT / path).read_text())
        assert name in {n.name for n in tree.body if isinstance(n, ast.FunctionDef)}, f"{path}::{name} does not exist"


def test_measured_sections_are_what_the_results_say():
    spec = importlib.util.spec_from_file_location("reliability_doc", ROOT / "benchmarks" / "reliability_doc.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    text = DOC.read_text()
    assert mod.render(text) == text, "run python benchmarks/reliability_doc.py"
    later = {f"mutation-{n}{now}" for n in mod.LATER_RUNS for now in ("", "-now")}
    # every measurement is in the repository
    assert set(mod.sections()) == {"soak", "mutation", "planted", "mutation-modules", "mutation-left"} | later


def test_the_input_table_names_only_cases_that_exist():
    """Every quoted case in the table of input files x damages is a case of the test named beside it."""
    import test_untrusted as tu

    text = DOC.read_text()
    section = text[text.index("## Inputs read back"):text.index("## Exit codes")]
    quoted = set(re.findall(r'"([^"]+)"', "\n".join(ln for ln in section.splitlines() if ln.startswith("|"))))
    cases = set(tu.SCENE_CASES) | set(tu.SPECIES_CASES) | set(tu.ZARR_CASES) | set(tu.NPZ_CASES) | {
        "truncated", "bytes flipped", "empty"}
    assert len(quoted) >= 40
    assert quoted <= cases, sorted(quoted - cases)
