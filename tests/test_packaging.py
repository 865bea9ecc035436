"""pyproject.toml ships every package of the source tree (a non-editable `pip install .`, as the README's quick
start and CI do, installs only the packages it lists)."""

import tomllib
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]


def test_every_package_is_listed():
    """Every folder under warpfly/ with an __init__.py is in [tool.setuptools] packages (a missing one installs
    a warpfly that fails on import), and kernels/ and scenes/ are mapped into the package."""
    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    listed = set(cfg["packages"])
    found = {"warpfly." + ".".join(p.parent.relative_to(ROOT / "warpfly").parts) if p.parent != ROOT / "warpfly"
             else "warpfly" for p in (ROOT / "warpfly").rglob("__init__.py")}
    assert found <= listed, f"not in pyproject.toml's packages: {sorted(found - listed)}"
    assert cfg["package-dir"] == {"warpfly.kernels": "kernels", "warpfly.scenes": "scenes"}
    assert {"warpfly.kernels", "warpfly.scenes"} <= listed
    data = cfg["package-data"]
    assert "*.toml" in data["warpfly.presets"] and "*.toml" in data["warpfly.scenes"]


def test_every_data_file_is_shipped():
    """Every file of the source tree that is not Python (presets, objectives, scenes, shaders) lies in a listed
    package whose own package-data matches it: a file no pattern matches is left out of the wheel, and a folder
    of data that is no listed package makes setuptools warn at length on every install."""
    from fnmatch import fnmatch

    cfg = tomllib.loads((ROOT / "pyproject.toml").read_text())["tool"]["setuptools"]
    roots = {"warpfly": ROOT / "warpfly"} | {pkg: ROOT / d for pkg, d in cfg["package-dir"].items()}
    unshipped = []
    for pkg_root, folder in roots.items():
        for f in folder.rglob("*"):
            if f.is_dir() or f.suffix in (".py", ".pyc") or "__pycache__" in f.parts:
                continue
            rel = f.parent.relative_to(folder).parts
            pkg = ".".join((pkg_root, *rel))
            if pkg not in cfg["packages"] or not any(fnmatch(f.name, g) for g in cfg["package-data"].get(pkg, [])):
                unshipped.append(str(f.relative_to(ROOT)))
    assert not unshipped, f"not shipped by pyproject.toml: {unshipped}"


def test_docs_name_files_that_exist():
    """docs/architecture.md and the README's layout name only files and folders that exist (a module moved
    or renamed fails here until the map is updated)."""
    import re

    missing = []
    for doc in ("docs/architecture.md", "README.md"):
        text = (ROOT / doc).read_text()
        for m in re.finditer(r"\b((?:warpfly|kernels|scenes|docs|benchmarks)/[\w/.-]*\w)", text):
            if not (ROOT / m.group(1)).exists():
                missing.append(f"{doc}: {m.group(1)}")
    names = re.findall(r"`(\w+\.py)`", (ROOT / "docs/architecture.md").read_text())
    for name in names:
        if not list(ROOT.glob(f"warpfly/**/{name}")) + list(ROOT.glob(f"kernels/{name}")):
            missing.append(f"docs/architecture.md: {name}")
    assert not missing, missing


def test_architecture_names_every_module():
    """docs/architecture.md's "Every module" table names each module of warpfly/ and kernels/ once, and nothing
    else (a module added without a line, or a line left for a module removed, fails here)."""
    import re

    text = (ROOT / "docs/architecture.md").read_text()
    table = text[text.index("## Every module"):]
    named = re.findall(r"^\| `((?:warpfly|kernels)/[\w/]+\.py)` \|", table, re.M)
    modules = sorted(str(p.relative_to(ROOT)) for d in ("warpfly", "kernels") for p in (ROOT / d).rglob("*.py"))
    assert len(named) == len(set(named)), [n for n in named if named.count(n) > 1]
    assert sorted(named) == modules, (sorted(set(modules) - set(named)), sorted(set(named) - set(modules)))
