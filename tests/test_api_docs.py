"""docs/api.md: every Python block of the notebook path runs, in order, in one namespace; and every name it uses
is fenced in its module's ``__all__``, which also holds what the package's own modules import from it."""

import ast
import re
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
DOC = ROOT / "docs" / "api.md"


def test_every_snippet_of_the_api_doc_runs(tmp_path, monkeypatch):
    """Loading a scene, stepping a world, drawing, a video, a trajectory, replay, a checkpoint, USD export."""
    blocks = re.findall(r"```python\n(.*?)```", DOC.read_text(), flags=re.S)
    assert len(blocks) >= 7
    monkeypatch.chdir(tmp_path)
    namespace: dict = {}
    for k, code in enumerate(blocks):
        exec(compile(code, f"{DOC.name} block {k + 1}", "exec"), namespace)  # noqa: S102 (the doc's own code)
    for name in ("clip.mp4", "window.mp4", "run.zarr", "replay.mp4", "ck.npz", "swarm.usd", "frame.glb"):
        assert (tmp_path / name).exists(), name


# ---------------------------------------------------------------------- the public API, fenced
def module_file(module: str) -> Path | None:
    """The source file of ``warpfly.X.Y`` (kernels/ is installed as warpfly.kernels), or None."""
    parts = module.split(".")[1:]
    base = ROOT / "kernels" if parts[:1] == ["kernels"] else ROOT / "warpfly"
    rest = parts[1:] if parts[:1] == ["kernels"] else parts
    for p in (base.joinpath(*rest).with_suffix(".py") if rest else None, base.joinpath(*rest, "__init__.py")):
        if p is not None and p.is_file():
            return p
    return None


def module_name(path: Path) -> str:
    rel = path.relative_to(ROOT).with_suffix("")
    parts = ["warpfly", "kernels", *rel.parts[1:]] if rel.parts[0] == "kernels" else list(rel.parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def declared_all(path: Path) -> list[str] | None:
    for node in ast.parse(path.read_text()).body:
        if isinstance(node, ast.Assign) and any(isinstance(t, ast.Name) and t.id == "__all__" for t in node.targets):
            return [e.value for e in node.value.elts]
    return None


def names_used(code: str, here: str = "") -> dict[str, set[str]]:
    """module -> the names a piece of code takes from it: ``from M import x``, and ``M.x`` where M is a module
    imported as a name (``import warpfly``, ``from warpfly import tune``, ``import warpfly.tune as tn``).
    ``here``: the importing module (for relative imports), or "" for a script."""
    tree = ast.parse(code)
    package = here.split(".") if here.endswith(".__init__") else here.split(".")[:-1]
    modules: dict[str, str] = {}
    out: dict[str, set[str]] = {}
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            base = ".".join(package[:len(package) - node.level + 1] + ([node.module] if node.module else [])) \
                if node.level else (node.module or "")
            base = base.removesuffix(".__init__")
            if not base.startswith("warpfly"):
                continue
            for a in node.names:
                if module_file(f"{base}.{a.name}") is not None:  # a module imported by name
                    modules[a.asname or a.name] = f"{base}.{a.name}"
                else:
                    out.setdefault(base, set()).add(a.name)
        elif isinstance(node, ast.Import):
            for a in node.names:
                if a.name.startswith("warpfly") and (a.asname or a.name == "warpfly"):
                    modules[a.asname or a.name] = a.name
    for node in ast.walk(tree):
        if isinstance(node, ast.Attribute) and isinstance(node.value, ast.Name) and node.value.id in modules:
            out.setdefault(modules[node.value.id], set()).add(node.attr)
    return out


def doc_names() -> dict[str, set[str]]:
    """What docs/api.md takes from each module: its code blocks, and ``warpfly.x`` named in its prose."""
    text = DOC.read_text()
    out: dict[str, set[str]] = {}
    for code in re.findall(r"```python\n(.*?)```", text, flags=re.S):
        for module, names in names_used(code).items():
            out.setdefault(module, set()).update(names)
    for name in re.findall(r"`warpfly\.([a-z_]\w*)\(", text):
        out.setdefault("warpfly", set()).add(name)
    return out


def test_every_name_the_api_doc_uses_is_in_its_modules_all():
    """Each module docs/api.md imports from declares ``__all__``, holding every name the doc takes from it (a
    name dropped from a module's ``__all__``, or a module without one, fails here)."""
    used = {m: names for m, names in doc_names().items() if m.startswith("warpfly")}
    assert {"warpfly", "warpfly.scene", "warpfly.world", "warpfly.render", "warpfly.record"} <= set(used)
    assert {"load_scene"} <= used["warpfly.scene"] and {"open_trajectory", "verbose"} <= used["warpfly"]
    missing = []
    for module, names in sorted(used.items()):
        declared = declared_all(module_file(module))
        if declared is None:
            missing.append(f"{module}: no __all__")
            continue
        missing += [f"{module}.{n}" for n in sorted(names - set(declared))]
    assert not missing, f"docs/api.md uses what no __all__ fences: {missing}"


def test_from_warpfly_import_star_gives_what_the_doc_says():
    """``from warpfly import *`` gives exactly the names docs/api.md uses as ``warpfly.x`` (in a fresh process:
    the lazy ``open_trajectory`` resolves), and nothing beyond them."""
    code = "from warpfly import *\nprint(sorted(k for k in dir() if not k.startswith('_')))\n"
    r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT, timeout=120)
    assert r.returncode == 0, r.stderr
    got = set(ast.literal_eval(r.stdout.strip()))
    assert got == doc_names()["warpfly"], got


def test_what_the_package_imports_from_a_fenced_module_is_in_its_all():
    """Every public name a module of warpfly/ takes from another module that declares ``__all__`` (the CLI
    from the scene, the tuner from the experiments, ...) is in that ``__all__``: the fence is the API the
    package itself uses, never narrower."""
    missing = []
    checked = 0
    for path in sorted((ROOT / "warpfly").rglob("*.py")):
        here = module_name(path) + (".__init__" if path.name == "__init__.py" else "")
        for module, names in names_used(path.read_text(), here).items():
            target = module_file(module)
            declared = declared_all(target) if target is not None and target != path else None
            if declared is None:
                continue
            checked += 1
            missing += [f"{module}.{n} (taken by {path.relative_to(ROOT)})" for n in sorted(names)
                        if not n.startswith("_") and n not in declared]
    assert checked > 20
    assert not missing, f"not in the module's __all__: {missing}"


def test_the_render_and_export_fences_hold_nothing_beyond_what_is_used():
    """warpfly.render's and warpfly.export's ``__all__`` are exactly what docs/api.md and the package's own
    modules take from them (a name nobody uses, left in the fence, fails here)."""
    for module in ("warpfly.render", "warpfly.export"):
        used = set(doc_names().get(module, set()))
        for path in sorted((ROOT / "warpfly").rglob("*.py")):
            if module_file(module).parent in path.parents or path == module_file(module):
                continue  # (the package itself)
            here = module_name(path) + (".__init__" if path.name == "__init__.py" else "")
            used |= {n for n in names_used(path.read_text(), here).get(module, set()) if not n.startswith("_")}
        assert sorted(declared_all(module_file(module))) == sorted(used), module
