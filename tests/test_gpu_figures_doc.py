"""The README's "How fast" lines (GPU and CPU) are the ones the newest saved results give (benchmarks/readme_figures.py
through benchmarks/current_figures.py): a figure typed by hand, or results added without regenerating the lines,
fail here."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_how_fast_lines_are_generated_from_the_saved_results():
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "readme_figures.py"), "--check"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stdout + r.stderr
