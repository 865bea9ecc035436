"""The layout stays readable: no Python file of the package, the kernels, the tests or the benchmarks is longer
than LINES_MAX (a longer one is split along a real seam), and the scene schema imports neither the command line
nor the meshes."""

import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
LINES_MAX = 450
FOLDERS = ("warpfly", "kernels", "tests", "benchmarks")
# files allowed over LINES_MAX for now, each with its reason; the test fails once one is back under the limit
EXCEPTIONS: dict[str, str] = {}


def line_counts() -> dict[str, int]:
    """Lines of every .py file under FOLDERS (caches and virtual environments left out)."""
    out = {}
    for folder in FOLDERS:
        for p in (ROOT / folder).rglob("*.py"):
            if "__pycache__" in p.parts or ".venv" in p.parts:
                continue
            out[str(p.relative_to(ROOT))] = len(p.read_text(encoding="utf-8").splitlines())
    return out


def over(counts: dict[str, int], limit: int = LINES_MAX, exceptions=EXCEPTIONS) -> tuple[list[str], list[str]]:
    """(files over ``limit`` that are not exceptions, exceptions no longer over it)."""
    too_long = sorted(f"{f} ({n} lines)" for f, n in counts.items() if n > limit and f not in exceptions)
    stale = sorted(f for f in exceptions if counts.get(f, 0) <= limit)
    return too_long, stale


def test_no_python_file_is_over_the_line_limit():
    """Every .py file under warpfly/, kernels/, tests/ and benchmarks/ has at most LINES_MAX lines, but for the
    listed exceptions, each of which must still be over it (else its line here is removed)."""
    counts = line_counts()
    assert len(counts) > 100 and "warpfly/scene.py" in counts and "kernels/flight.py" in counts
    too_long, stale = over(counts)
    assert not too_long, f"over {LINES_MAX} lines (split along a seam): {too_long}"
    assert not stale, f"back under {LINES_MAX} lines: remove from EXCEPTIONS in tests/test_layout.py: {stale}"


def test_the_count_is_the_files_lines(tmp_path):
    """The count is a file's lines as an editor shows them (checked against wc -l on the largest file), and the
    limit bites at LINES_MAX + 1 and not at LINES_MAX."""
    counts = line_counts()
    largest = max(counts, key=counts.get)
    wc = int(subprocess.run(["wc", "-l", str(ROOT / largest)], capture_output=True, text=True).stdout.split()[0])
    assert counts[largest] == wc
    assert over({"a.py": LINES_MAX, "b.py": LINES_MAX + 1}, exceptions={}) == (["b.py (451 lines)"], [])
    assert over({"a.py": 10}, exceptions={"a.py": "why"}) == ([], ["a.py"])


def test_reading_a_scene_imports_neither_the_command_line_nor_the_meshes():
    """warpfly.scene (and its schema) import no click, no warpfly.options (the cycle options <-> scene is gone),
    no trimesh and no Warp: a scene's error comes before any of them loads."""
    code = ("import sys, warpfly.scene\n"
            "print(sorted(m for m in ('click', 'warpfly.options', 'warpfly.cli', 'trimesh', 'warp',"
            " 'warpfly.assets.flowers') if m in sys.modules))\n")
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    assert r.stdout.strip() == "[]", r.stdout
