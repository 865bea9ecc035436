"""benchmarks/README.md is the toolbox's map: a row per script (the question, the result files, the section that
quotes its figures), and every path and section it names exists."""

import re
from glob import glob
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
README = ROOT / "benchmarks" / "README.md"


def rows() -> dict[str, list[str]]:
    """script -> its cells (question, result files, section), from the table."""
    out = {}
    for line in README.read_text().splitlines():
        m = re.match(r"^\| `([\w.-]+)` \|(.*)\|\s*$", line)
        if m:
            out[m[1]] = [c.strip() for c in m[2].split("|")]
    return out


def scripts() -> list[str]:
    return sorted(p.name for p in (ROOT / "benchmarks").iterdir() if p.suffix in (".py", ".sh"))


def headings(doc: str) -> list[str]:
    return [m[1] for m in re.finditer(r"^#+ (.*)$", (ROOT / doc).read_text(), re.M)]


def test_every_script_has_a_row_and_every_row_a_script():
    """A script added without a row (or a row left for a script removed) fails here; each row answers a question
    and names where its results go."""
    table = rows()
    assert len(scripts()) >= 20
    assert sorted(table) == scripts(), (sorted(set(scripts()) - set(table)), sorted(set(table) - set(scripts())))
    for name, cells in table.items():
        assert len(cells) == 3 and all(cells), (name, cells)


def test_the_paths_and_sections_it_names_exist():
    """Every `benchmarks/...` or `docs/...` path in the table exists (a result folder moved or renamed
    fails here), and every section is a heading of its document (its start), or "-" for a helper."""
    missing = []
    for name, (_, results, section) in rows().items():
        for path in re.findall(r"`((?:benchmarks|docs)/[^`]+)`", results):
            if not glob(str(ROOT / path)):
                missing.append(f"{name}: {path}")
        if section.startswith("-"):
            continue
        doc, _, title = section.partition(": ")
        if not (ROOT / doc).is_file() or not any(h.startswith(title) for h in headings(doc)):
            missing.append(f"{name}: section {section!r}")
    assert not missing, missing


# a path that leaves the repository: the shared folder beside a checkout, or an absolute /work path (not "../../work/",
# the relative staged paths reliability_doc.py strips from saved logs)
OUTSIDE = re.compile(r"\.\./shared\b|(?<![\w.~-])/work\b")


def outside_references(folder: Path) -> list[str]:
    """file:line of every reference to a path outside the repository in the files under ``folder``, but the records:
    results/ (saved logs, which hold the paths of the machine they ran on) and ARCHIVE.md (the journal of how
    earlier passes were run)."""
    found = []
    for p in sorted(folder.rglob("*")):
        rel = p.relative_to(folder)
        if not p.is_file() or rel.parts[0] == "results" or rel == Path("ARCHIVE.md") or "__pycache__" in p.parts:
            continue
        for i, line in enumerate(p.read_text(errors="replace").splitlines(), 1):
            if OUTSIDE.search(line):
                found.append(f"{folder.name}/{p.relative_to(folder)}:{i}: {line.strip()[:100]}")
    return found


def test_no_script_reaches_outside_the_repository(tmp_path):
    """The GPU scripts run from what benchmarks/gpu_pack.sh packs: a file under benchmarks/ naming ../shared or an
    absolute /work path fails here (the check itself is shown to find both)."""
    assert not outside_references(ROOT / "benchmarks")
    (tmp_path / "a.sh").write_text("ok=.device/part2\nsee ../shared/GPU.md\n")
    (tmp_path / "b.py").write_text('staged = "../../work/x"\nPATH = "/work/main/x"\n')
    (tmp_path / "results").mkdir()
    (tmp_path / "results" / "log.txt").write_text("/work/main/tests/x.py\n")
    assert [":".join(r.split(":")[:2]) for r in outside_references(tmp_path)] == [f"{tmp_path.name}/a.sh:2",
                                                                                  f"{tmp_path.name}/b.py:2"]
