"""docs/model.md stays true to the code and the paper: every file and symbol it names exists, each of the paper's
equations (1)-(14) has its row naming the kernel and the float64 check, every extension is marked and says how to
switch it, and its Table 2 is the shipped presets'. Text only: no kernel is compiled, no flight is flown."""

import ast
import re
import tomllib
from functools import cache
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOC = ROOT / "docs" / "model.md"

PATH = r"(?:kernels|warpfly|tests|docs|benchmarks|scenes)/[\w./-]*"
SYMBOL = r"[A-Za-z_]\w*(?:\.[A-Za-z_]\w*)?"
PATH_RE = re.compile(rf"`({PATH})`")
# a backticked path followed by one or more backticked names (", "-separated): `kernels/aero.py` `wing_force`
PAIR_RE = re.compile(rf"`({PATH})`((?:,?\s+`{SYMBOL}`)+)")
NAME_RE = re.compile(rf"`({SYMBOL})`")


def doc() -> str:
    return DOC.read_text(encoding="utf-8")


def references(text: str) -> list[tuple[str, str]]:
    """(path, symbol) for every backticked symbol that follows a backticked path."""
    return [(m.group(1), name) for m in PAIR_RE.finditer(text) for name in NAME_RE.findall(m.group(2))]


def _bound_names(body) -> set[str]:
    """Names a module or class body binds: defs, classes, assignments (tuple targets too), annotated fields."""
    out = set()
    for node in body:
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            out.add(node.name)
        elif isinstance(node, (ast.Assign, ast.AnnAssign)):
            for target in node.targets if isinstance(node, ast.Assign) else [node.target]:
                for n in ast.walk(target):
                    if isinstance(n, ast.Name):
                        out.add(n.id)
    return out


@cache
def definitions(path: str) -> tuple[set[str], dict[str, set[str]]]:
    """A Python file's names (module level, plus every def and class at any depth, e.g. the kernels' nested
    ``@wp.func``s) and, per class, what its body binds."""
    tree = ast.parse((ROOT / path).read_text(encoding="utf-8"))
    names = _bound_names(tree.body)
    classes = {}
    for node in ast.walk(tree):
        if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef, ast.ClassDef)):
            names.add(node.name)
        if isinstance(node, ast.ClassDef):
            classes[node.name] = _bound_names(node.body)
    return names, classes


def defined(path: str, symbol: str) -> bool:
    if not path.endswith(".py"):  # a data or text file: the name occurs in it
        return symbol in (ROOT / path).read_text(encoding="utf-8")
    names, classes = definitions(path)
    if "." in symbol:
        cls, member = symbol.split(".")
        return member in classes.get(cls, set())
    return symbol in names


def test_every_path_it_names_exists():
    paths = set(PATH_RE.findall(doc()))
    assert len(paths) >= 25
    missing = sorted(p for p in paths if not (ROOT / p).exists())
    assert not missing, f"docs/model.md names files that do not exist: {missing}"


def test_every_symbol_it_names_is_defined_in_its_file():
    refs = references(doc())
    assert len(refs) >= 80
    missing = sorted({f"{p} {s}" for p, s in refs if (ROOT / p).is_file() and not defined(p, s)})
    assert not missing, f"docs/model.md names symbols that its files do not define: {missing}"


def test_the_reference_finder_sees_lists_and_dotted_names():
    text = "see `kernels/types.py` `DT`, `GRAVITY` and `warpfly/swarm.py` `Swarm.set_bounds`; `x` alone"
    assert references(text) == [("kernels/types.py", "DT"), ("kernels/types.py", "GRAVITY"),
                                ("warpfly/swarm.py", "Swarm.set_bounds")]
    assert not defined("kernels/types.py", "NO_SUCH_CONSTANT")
    assert not defined("warpfly/swarm.py", "Swarm.no_such_method")


def test_each_equation_has_a_row_with_its_kernel_and_float64_check():
    lines = doc().splitlines()
    for n in range(1, 15):
        rows = [line for line in lines if line.startswith(f"| ({n}) |")]
        assert len(rows) == 1, f"equation ({n}): expected one table row starting '| ({n}) |', found {len(rows)}"
        refs = references(rows[0])
        assert any(p.startswith("kernels/") for p, _ in refs), f"equation ({n}): no kernel named in {rows[0]!r}"
        assert any(p in ("warpfly/reference.py", "tests/oracle.py") for p, _ in refs), \
            f"equation ({n}): no float64 check (warpfly/reference.py or tests/oracle.py) in {rows[0]!r}"


def _sections(text: str, level: str) -> dict[str, str]:
    parts = re.split(rf"^{level} (.+)$", text, flags=re.M)
    return dict(zip(parts[1::2], parts[2::2]))


def test_every_extension_is_marked_and_says_how_to_switch_it():
    beyond = _sections(doc(), "##")["Beyond the paper"]
    subs = _sections(beyond, "###")
    assert len(subs) >= 6
    for heading, body in subs.items():
        assert heading.startswith("Beyond the paper: "), f"### {heading}: not marked 'Beyond the paper: '"
        assert re.search(r"^Switch: ", body, flags=re.M), f"### {heading}: no 'Switch: ' paragraph"
    headings = " ".join(subs).lower()
    for topic in ("dynamic", "contact", "speed control", "swarm", "flower", "danc", "separation", "obstacle",
                  "tuning", "fast-math"):
        assert topic in headings, f"no 'Beyond the paper' section about {topic!r}"


def test_the_dynamic_pitch_is_opt_in_and_the_presets_fly_the_paper_body():
    text = doc()
    assert "Switch: off for every shipped species" in _sections(text, "###")["Beyond the paper: dynamic body pitch"]
    presets = tomllib.loads((ROOT / "warpfly/presets/species.toml").read_text(encoding="utf-8"))["species"]
    dynamic = [name for name, sp in presets.items() if sp.get("shape", {}).get("pitch_model") == "dynamic"]
    assert not dynamic, f"docs/model.md says no shipped species has the dynamic pitch, but {dynamic} do"


# Table 2's rows on the page -> the presets' fields (one or two per row)
TABLE2_FIELDS = {
    "flight type": ("flight_type",), "mass": ("mass_g",), "wing area": ("wing_area_cm2",),
    "wing length": ("wing_length_cm",), "wing shape coefficient": ("k_p",),
    "pitching angle": ("pitch_up_deg", "pitch_down_deg"), "offset coefficient": ("k_offset",),
    "turning rate": ("turn_rate_deg_s",), "φ_max": ("phi_max_deg",),
    "max flapping angle": ("flap_max_up_deg", "flap_max_down_deg"),
    "min flapping angle": ("flap_min_up_deg", "flap_min_down_deg"),
    "feathering angle": ("feather_up_deg", "feather_down_deg"),
    "max, min beat frequency": ("freq_max_hz", "freq_min_hz"),
    "upper, lower target speed": ("glide_speed_upper_cm_s", "glide_speed_lower_cm_s"),
    "control point radius": ("cp_radius_cm",), "ψ_up": ("psi_up_deg",), "ψ_down": ("psi_down_deg",),
    "ψ_drop": ("psi_drop_deg",),
}
TABLE2_SPECIES = ("ageha", "monshiro", "ruri_tateha", "ichimonji_seseri")


def _cell(text: str, n: int):
    text = text.strip()
    if text == "–":
        return (None,) * n
    if n == 1 and not re.search(r"\d", text):
        return (text,)
    return tuple(float(v.replace("−", "-")) for v in text.split(","))


def test_its_table2_is_the_shipped_presets():
    presets = tomllib.loads((ROOT / "warpfly/presets/species.toml").read_text(encoding="utf-8"))["species"]
    table = _sections(doc(), "###")["Table 2: the parameters"]
    seen = set()
    for line in table.splitlines():
        cells = line.strip("|").split("|")
        if len(cells) != 5:
            continue
        label = cells[0].strip()
        key = next((k for k in TABLE2_FIELDS if label.startswith(k)), None)
        if key is None:
            continue
        seen.add(key)
        fields = TABLE2_FIELDS[key]
        for name, cell in zip(TABLE2_SPECIES, cells[1:]):
            want = tuple(presets[name].get(f) for f in fields)
            assert _cell(cell, len(fields)) == want, f"Table 2, {label}, {name}: page {cell.strip()!r}, presets {want}"
    assert seen == set(TABLE2_FIELDS), f"Table 2 rows missing from the page: {sorted(set(TABLE2_FIELDS) - seen)}"


def test_the_fixed_protocol_command_is_eq_10_11_at_level_flight():
    """The page's Table 1 command is Table 2's Ageha through eq. (10)(11) at psi_v = 0 (computed here from the
    presets, independently of warpfly.course.level_command)."""
    sp = tomllib.loads((ROOT / "warpfly/presets/species.toml").read_text(encoding="utf-8"))["species"]["ageha"]
    s = (0.0 - sp["psi_down_deg"]) / (sp["psi_up_deg"] - sp["psi_down_deg"])
    up = sp["flap_min_up_deg"] + (sp["flap_max_up_deg"] - sp["flap_min_up_deg"]) * s
    down = sp["flap_min_down_deg"] + (sp["flap_max_down_deg"] - sp["flap_min_down_deg"]) * s
    freq = sp["freq_min_hz"] + (sp["freq_max_hz"] - sp["freq_min_hz"]) * s
    stated = f"{up:+.1f}/{down:+.1f} deg at {freq:.2f} Hz".replace("-", "−")
    assert stated in doc(), f"docs/model.md should state the fixed protocol's command as {stated!r}"


PAPER_SPEEDS = {0, 10, 15, 200, 300, 350, 360, 400}  # Table 1, Table 2's target speeds, real Ageha (section 5)


def test_the_only_speeds_it_quotes_are_the_papers():
    """Measured numbers belong to docs/calibration.md, where they are generated; this page quotes the paper's."""
    quoted = re.findall(r"(\d+(?:\.\d+)?)(?:\s*[–-]\s*(\d+(?:\.\d+)?))?\s*cm/s(?![²^\d])", doc())  # not cm/s²
    numbers = {float(x) for pair in quoted for x in pair if x}
    assert numbers, "no speed found: the pattern is broken"
    assert numbers <= PAPER_SPEEDS, f"speeds not from the paper: {sorted(numbers - PAPER_SPEEDS)}"
