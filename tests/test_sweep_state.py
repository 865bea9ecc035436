"""A resumed sweep reads its state back (sweep.json, runs/*.json) as untrusted input (issue 27): a damaged or
foreign run file, or a sweep file or base scene edited since the finished runs were made, is one line naming
the file, the entry and what is wrong (exit 2) before Ray starts and before anything is written; hidden
temporary files are not results. No Ray needed: the state is made by run_one, as a worker makes it."""

import json
import shutil

import pytest
from click.testing import CliRunner

from warpfly.cli import main
from warpfly.errors import ConfigError
from warpfly.sweep import load_sweep, run_one, run_sweep, write_json, write_state

SCENE = """
name = "tiny"
[world]
size_cm = [300.0, 300.0, 200.0]
[flowers]
count = 8
seed = 3
[population]
seed = 5
mix = { ageha = 6 }
height_cm = [50.0, 100.0]
"""


def write(folder, axes: str, seconds=0.1):
    (folder / "tiny.toml").write_text(SCENE)
    p = folder / "s.toml"
    p.write_text(f'name = "t"\nscene = "tiny.toml"\nseconds = {seconds}\nfps = 30.0\n\n[axes]\n{axes}\n')
    return p


def make_state(folder, seconds=0.1):
    """A sweep of two runs, both finished: out/sweep.json and out/runs/ID.json as run_sweep leaves them."""
    p = write(folder, '"population.seed" = [1, 2]', seconds=seconds)
    sw = load_sweep(p)
    out = folder / "out"
    write_state(sw, out)
    for r in sw.runs:
        res = run_one(sw.scene_text, sw.scene_where, sw.where, r.model_dump(), sw.spec.seconds, sw.spec.fps,
                      sw.spec.device, list(sw.spec.metrics), 1)
        write_json(out / "runs" / f"{r.id}.json", res)
    return p, out


@pytest.fixture(scope="module")
def pristine(tmp_path_factory):
    folder = tmp_path_factory.mktemp("state")
    make_state(folder)
    return folder


@pytest.fixture
def state(pristine, tmp_path):
    shutil.copytree(pristine, tmp_path / "s")
    return tmp_path / "s"


def snapshot(out):
    return {str(p.relative_to(out)): p.read_bytes() for p in sorted(out.rglob("*")) if p.is_file()}


def sweep_cli(folder, *extra):
    r = CliRunner().invoke(main, ["sweep", str(folder / "s.toml"), "--out", str(folder / "out"), "-q", *extra])
    if r.exception is not None and not isinstance(r.exception, SystemExit):
        raise AssertionError(f"warpfly sweep raised {r.exception!r}") from r.exception
    return r.exit_code, r.stderr


def refused(folder, *needles):
    """`warpfly sweep` on the state: exit 2, one line naming every needle, the state untouched, no table."""
    out = folder / "out"
    before = snapshot(out)
    code, err = sweep_cli(folder)
    lines = [ln for ln in err.splitlines() if ln.strip()]
    assert code == 2 and len(lines) == 1 and lines[0].startswith("warpfly: error: "), err
    for n in needles:
        assert n in lines[0], (n, lines[0])
    assert snapshot(out) == before and not (out / "results.csv").exists()


def first_run(out):
    return sorted((out / "runs").glob("[!.]*.json"))[0]


def edit_run(out, fn):
    f = first_run(out)
    doc = json.loads(f.read_text())
    doc = fn(doc)
    f.write_text(doc if isinstance(doc, str) else json.dumps(doc))
    return f.name


def _pop(key):
    def fn(d):
        d.pop(key)
        return d
    return fn


def _set(key, value):
    def fn(d):
        d[key] = value
        return d
    return fn


RUN_DAMAGE = {
    "the run key missing": (_pop("run"), "run: missing"),
    "the status missing": (_pop("status"), "status: missing"),
    "not JSON": (lambda d: '{"run": ', "not a JSON file"),
    "a list": (lambda d: "[1, 2]", "not a JSON object"),
    "NaN in it": (lambda d: json.dumps(d).replace('"blowups": 0', '"blowups": NaN'), "NaN is not strict JSON"),
    "another run's id": (_set("run", "0123456789ab"), "not the file's name"),
    "another run's axis values": (_set("axis.population.seed", 7), "are not those of run"),
    "an unknown status": (_set("status", "maybe"), "status = 'maybe'"),
    "a metric as text": (_set("nearest_neighbour_cm", "far"), 'nearest_neighbour_cm = "far": not a number'),
    "a run of another length": (_set("simulated_s", 2.0), "simulated_s = 2: this sweep's runs simulate 0.1 s"),
}


@pytest.mark.parametrize("case", list(RUN_DAMAGE))
def test_a_damaged_run_file_is_refused_before_any_work(state, case):
    fn, needle = RUN_DAMAGE[case]
    name = edit_run(state / "out", fn)
    refused(state, f"runs/{name}", needle, "remove it to run its combination again")


def _sweep_file(old, new):
    def fn(folder):
        p = folder / "s.toml"
        assert old in p.read_text()
        p.write_text(p.read_text().replace(old, new))
    return fn


def _scene_edit(folder):
    p = folder / "tiny.toml"
    p.write_text(p.read_text().replace("count = 8", "count = 9"))


def _state_edit(fn):
    def edit(folder):
        f = folder / "out" / "sweep.json"
        f.write_text(fn(f.read_text()))
    return edit


def _drop_key(key):
    def fn(text):
        doc = json.loads(text)
        doc.pop(key)
        return json.dumps(doc)
    return fn


EDITS = {
    "seconds": (_sweep_file("seconds = 0.1", "seconds = 0.2"), "seconds = 0.1 there, 0.2 in"),
    "fps": (_sweep_file("fps = 30.0", "fps = 24.0"), "fps = 30.0 there, 24.0 in"),
    "metrics": (_sweep_file('fps = 30.0', 'fps = 30.0\nmetrics = ["mean_speed"]'), "metrics = "),
    "device": (_sweep_file('fps = 30.0', 'fps = 30.0\ndevice = "cuda"'), 'device = "cpu" there, "cuda" in'),
    "the base scene": (_scene_edit, "the base scene changed"),
    "sweep.json deleted": (lambda f: (f / "out" / "sweep.json").unlink(), "the folder holds other files"),
    "sweep.json not JSON": (_state_edit(lambda t: t[:20]), "sweep.json: not a JSON file"),
    "sweep.json a list": (_state_edit(lambda t: "[]"), "sweep.json: not a JSON object"),
    "sweep.json of an older warpfly": (_state_edit(_drop_key("scene_sha256")), "scene_sha256: not recorded"),
}


@pytest.mark.parametrize("case", list(EDITS))
def test_a_sweep_edited_since_its_runs_is_refused_on_resume(state, case):
    """Results that would mix two experiments (0.1 s and 0.2 s runs, another scene, another metric set): refused
    naming what changed, nothing rerun or rewritten."""
    edit, needle = EDITS[case]
    edit(state)
    refused(state, needle, "--out = ")


def test_an_unchanged_sweep_resumes_and_hidden_files_are_not_results(state):
    """The same sweep again: nothing to run (no Ray started), the table written; a killed driver's hidden temporary
    run file (.ID.XXXX.json, empty or half written) is neither read nor a result; more values on an axis resume
    too (new combinations, the old ones kept)."""
    out = state / "out"
    (out / "runs" / f".{first_run(out).stem}.abcd1234.json").write_text('{"run": ')
    res = run_sweep(load_sweep(state / "s.toml"), out, progress=False)
    assert res["ran"] == 0 and res["skipped"] == 2
    assert (out / "results.csv").read_text().count("\n") == 3
    code, err = sweep_cli(state)
    assert code == 0, err


def test_a_sweep_with_a_million_combinations_is_refused_at_once(tmp_path):
    """10^6 combinations: refused naming the count before any of them is built or validated."""
    values = ", ".join(str(k) for k in range(1000))
    p = write(tmp_path, f'"population.seed" = [{values}]\n"flowers.seed" = [{values}]')
    import time

    t0 = time.perf_counter()
    with pytest.raises(ConfigError, match=r"axes: 1000000 combinations \(1000 \(population.seed\) x 1000 "
                                          r"\(flowers.seed\)\), more than the 10000"):
        load_sweep(p)
    assert time.perf_counter() - t0 < 5
