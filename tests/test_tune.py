"""`warpfly tune`: objective files are validated before any work, the batch search finds what its targets ask
for, and its result is a species TOML that a scene loads."""

import subprocess
import sys
import tomllib

import numpy as np
import pytest

from warpfly import tune
from warpfly.errors import ConfigError
from warpfly.scene import load_scene
from warpfly.species import PRESETS, parse_species, with_shape

SMALL = """
[search]
species = "ageha"
coefficients = "wang2004_re1000"
candidates = 24
rounds = 3
seconds = 1.5
seed = 3
table1_protocol = "fixed"

[parameters]
pitch_lag = [-0.5, 0.5]

[[target]]
flight = "table1.B"
measure = "speed"
at_s = 1.5
min = -10.0
max = 10.0
"""


def write(tmp_path, text, name="objective.toml"):
    p = tmp_path / name
    p.write_text(text)
    return p


@pytest.mark.parametrize("edit, expected", [
    (("pitch_lag = [-0.5, 0.5]", "pitch_lag = [0.4, -0.4]"), r"parameters.pitch_lag = \[0.4, -0.4\]: the range must be"),
    (("pitch_lag = [-0.5, 0.5]", "pitch_lagg = [0.1, 0.2]"), r"parameters.pitch_lagg: unknown parameter; searchable:"),
    (("pitch_lag = [-0.5, 0.5]", "pitch_lag = [-0.5, 0.9]"), r"parameters.pitch_lag = \[-0.5, 0.9\]: 0.9 is not allowed"),
    (("pitch_lag = [-0.5, 0.5]", "downstroke_fraction = [0.01, 0.5]"), r"downstroke_fraction = \[0.01, 0.5\]: 0.01"),
    (('flight = "table1.B"', 'flight = "table1.E"'), r"target.0.flight = 'table1.E'"),
    (('measure = "speed"', 'measure = "sped"'), r"target.0.measure = 'sped'"),
    (("at_s = 1.5", "at_s = 9.0"), r"target.0: time 9.0 s lies beyond search.seconds = 1.5"),
    (("min = -10.0\nmax = 10.0", "min = 10.0\nmax = -10.0"), r"target.0: min = 10.0 must not exceed max = -10.0"),
    (("candidates = 24", "candidates = -3"), r"search.candidates = -3"),
    (('coefficients = "wang2004_re1000"', 'coefficients = "wang"'), r"search.coefficients = 'wang': unknown preset"),
    (('species = "ageha"', 'species = "agehaa"'), r"search.species = 'agehaa': neither a preset"),
    (("[[target]]", "[[target]\n"), r"not valid TOML"),
    (("min = -10.0", "min = nan"), r"target.0: min = nan: not a finite number"),
    (("max = 10.0", "max = inf"), r"target.0: max = inf: not a finite number"),
    # (candidates fly rounded to 4 decimals: a mass range of 1e-9 g to 1e-8 g flew at 0 g and failed at the end)
    (("pitch_lag = [-0.5, 0.5]", "mass_g = [1e-9, 1e-8]"), r"mass_g = \[1e-09, 1e-08\]: narrower than the search's step"),
    # (a range inside one step of 0.0001: every candidate would fly its one rounded value)
    (("pitch_lag = [-0.5, 0.5]", "pitch_lag = [0.30001, 0.30004]"), r"pitch_lag = \[0.30001, 0.30004\]: narrower than"),
    (("pitch_lag = [-0.5, 0.5]", "pitch_lag = [0.29996, 0.29999]"), r"pitch_lag = \[0.29996, 0.29999\]: narrower than"),
    (("pitch_lag = [-0.5, 0.5]", "mass_g = [0.00004, 0.4]"), r"mass_g = \[4e-05, 0.4\]: 0.0 is not allowed"),
])
def test_bad_objective_files_are_refused_naming_the_field(tmp_path, edit, expected):
    """Every mistake in an objective file is one ConfigError naming the file, the field and the value."""
    text = SMALL.replace(*edit)
    assert text != SMALL
    with pytest.raises(ConfigError, match=expected) as err:
        tune.load_objective(write(tmp_path, text))
    assert str(tmp_path) in str(err.value) and "\n" not in str(err.value)


def test_cli_refuses_bad_input_before_any_work_and_writes_nothing(tmp_path):
    """A bad objective, or an output folder that does not exist, is one line on stderr, exit 2, no traceback, no
    file."""
    bad = write(tmp_path, SMALL.replace("pitch_lag = [-0.5, 0.5]", "pitch_lag = [0.5, 0.5]"))
    for args in ([str(bad)], [str(write(tmp_path, SMALL, "ok.toml")), "--out", str(tmp_path / "no" / "x.toml")],
                 [str(write(tmp_path, SMALL, "ok.toml")), "--out", str(tmp_path / "x.txt")],
                 [str(write(tmp_path, SMALL, "ok.toml")), "--out", "ok.toml"]):  # (it overwrote the objective)
        r = subprocess.run([sys.executable, "-m", "warpfly.cli", "tune", *args, "-q"], capture_output=True, text=True,
                           cwd=tmp_path, timeout=120)
        assert r.returncode == 2, r.stderr
        assert r.stderr.count("\n") == 1 and r.stderr.startswith("warpfly: error:") and "Traceback" not in r.stderr
    assert sorted(p.name for p in tmp_path.iterdir()) == ["objective.toml", "ok.toml"]


def test_penalty_is_weight_times_squared_miss_over_scale():
    """A target's penalty: 0 inside [min, max], weight * (distance / scale)^2 outside it."""
    t = tune.Target(flight="straight", measure="speed", at_s=1.0, min=300.0, max=400.0, scale=50.0, weight=2.0)
    v = np.array([350.0, 250.0, 500.0])
    np.testing.assert_allclose(t.weight * (t.miss(v) / t.tolerance()) ** 2, [0.0, 2.0, 8.0])
    assert tune.Target(flight="straight", measure="mean_speed", min=200.0).tolerance() == 20.0


@pytest.fixture(scope="module")
def small_result(tmp_path_factory):
    """The SMALL search on the Ageha with the paper's prescribed pitch (a species file beside the objective)."""
    d = tmp_path_factory.mktemp("obj")
    write(d, tune.species_toml("ageha", with_shape(PRESETS["ageha"], pitch_model="prescribed")), "ageha.toml")
    return tune.run(tune.load_objective(write(d, SMALL.replace('species = "ageha"', 'species = "ageha.toml"'))))


def test_search_finds_the_pitch_phase_its_target_asks_for(small_result):
    """With the prescribed pitch, Table 1 row B (no feathering, pitching +-10, fixed protocol) has a pitch phase
    without thrust: asked for |speed| < 10 cm/s, the search finds one (the later rounds close in on it), although most phases drive the butterfly forward or
    backward at 100-300 cm/s."""
    r = small_result
    speeds = r.values["table1.B speed @1.5 s"]
    assert abs(speeds[r.best_index]) < 10.0
    assert np.median(np.abs(speeds[np.array(r.rounds) == 1])) > 100.0
    assert r.scores[r.best_index] == r.scores.min() == 0.0
    assert len(r.params) == 72 and r.rounds.count(3) == 24


def test_result_is_a_species_toml_a_scene_loads(small_result, tmp_path):
    """The written TOML holds the base's Table 2 values unchanged, the best parameters, and loads in a scene."""
    text = tune.result_toml(small_result, "tuned_ageha")
    table = tomllib.loads(text)["species"]["tuned_ageha"]
    sp = parse_species("tuned_ageha", table)
    assert sp.shape.pitch_lag == small_result.params[small_result.best_index]["pitch_lag"]
    assert sp.model_dump(exclude={"shape"}) == PRESETS["ageha"].model_dump(exclude={"shape"})
    assert sp.shape.pitch_model == "prescribed"
    scene = write(tmp_path, "[population]\nmix = { tuned_ageha = 3 }\n\n" + text, "scene.toml")
    loaded = load_scene(scene)
    assert loaded.species[0] == sp


ALONE = """
[search]
species = "ageha"
candidates = 3
rounds = 1
seconds = 1.5
seed = 1

[parameters]
pitch_lag = [0.3, 0.5]

[[target]]
flight = "alone.flapping"
measure = "speed"
at_s = 1.5
max = 1.0
[[target]]
flight = "alone.pitching"
measure = "speed"
at_s = 1.5
max = 1.0
[[target]]
flight = "alone.all"
measure = "mean_pitch"
from_s = 0.5
max = 1.0
[[target]]
flight = "alone.all"
measure = "mean_offset"
from_s = 0.5
max = 1.0
"""


def test_claims_flights_and_pitch_measures_mean_what_they_say(tmp_path):
    """The alone.* flights fly the species at its level-flight command (eq. 10-11 at psi_v = 0, worked out here for
    Table 2's Ageha) with the controller off: flapping alone does not move it along the course (0 by symmetry),
    pitching alone is what an independent fixed flight with Table 2's pitching and no feathering gives, and the
    mean pitch of the whole motion is the middle of Table 2's pitching angles about an offset of 0."""
    from warpfly.course import fly_fixed
    from warpfly.species import with_angles

    obj = tune.load_objective(write(tmp_path, ALONE))
    params = [{"pitch_lag": 0.35}, {"pitch_lag": 0.45}]
    scores, values = tune.evaluate(obj, params)
    np.testing.assert_array_equal(values["alone.flapping speed @1.5 s"], 0.0)
    np.testing.assert_array_equal(values["alone.all mean_offset"], 0.0)
    np.testing.assert_allclose(values["alone.all mean_pitch"], (30.0 - 20.0) / 2, atol=1.0)
    s = 80.0 / 140.0
    fleet = [with_angles(with_shape(PRESETS["ageha"], **p), (0, 0), None) for p in params]
    run = fly_fixed(fleet, 1.5, (5.0 + 85.0 * s, -5.0 - 70.0 * s, 7.0 + 8.0 * s, 0.0))
    np.testing.assert_allclose(values["alone.pitching speed @1.5 s"], run.speed_at(1.5), atol=1e-3)
    assert abs(values["alone.pitching speed @1.5 s"][0] - values["alone.pitching speed @1.5 s"][1]) > 5.0


@pytest.mark.parametrize("name", list(PRESETS))
def test_every_species_has_the_objective_that_produced_its_shape(name):
    """Each shipped species has a shipped objective: it flies the paper's body (no dynamic-pitch parameter is
    searched), its ranges hold the shipped shape's values, and it bounds a height (no target met by sinking or
    climbing) and the straight course's body pitch where it flies that course (no target met by hanging nose-up)."""
    obj = tune.load_objective(name)
    sp = PRESETS[name]
    assert obj.name == name and obj.base.model_dump(exclude={"shape"}) == sp.model_dump(exclude={"shape"})
    assert sp.shape.pitch_model == "prescribed"
    assert not any(k.startswith("pitch_") and k != "pitch_lag" for k in obj.ranges)
    for k, (lo, hi) in obj.ranges.items():
        assert lo <= getattr(sp.shape, k) <= hi, (k, getattr(sp.shape, k), lo, hi)
    heights = {t.flight for t in obj.targets if t.measure in ("height_change", "height_excursion")}
    assert heights, "no height target"
    if "straight" in obj.flights:
        assert any(t.flight == "straight" and t.measure == "mean_pitch" for t in obj.targets)
    for row in ("table1.A", "table1.B", "table1.C", "table1.D"):  # every Table 1 row flown has its height bounded
        assert row not in obj.flights or row in heights, row
