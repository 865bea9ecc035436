"""The README's GPU figures are the ones benchmarks/gpu_figures.sh's saved logs give (benchmarks/readme_figures.py):
a figure typed by hand, or logs replaced without regenerating the sentence, fail here."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_the_readme_gpu_sentence_is_generated_from_the_saved_logs():
    r = subprocess.run([sys.executable, str(ROOT / "benchmarks" / "readme_figures.py"), "--check"], capture_output=True,
                       text=True)
    assert r.returncode == 0, r.stdout + r.stderr
