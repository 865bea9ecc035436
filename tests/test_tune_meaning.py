"""The tuner against independent computations (issue 28): a toy objective with a closed-form optimum (scored
here with NumPy) is found and later rounds score better than the first; a real flight's target (the mean body
pitch of the claims' whole motion, which rises with Table 2's pitch_up_deg) is met where a dense scan of the
same flight puts it; the next round samples around the documented elite share of the best (5 % by default);
every score is the sum of weight * (miss / tolerance)^2 with Target.tolerance's documented rule, worked out
here from the measured values."""

import numpy as np
import pytest

from warpfly import tune
from warpfly.errors import ConfigError

TOY = """
[search]
species = "ageha"
candidates = {candidates}
rounds = {rounds}
seconds = 1.0
seed = 4
{extra}

[parameters]
downstroke_fraction = [0.25, 0.7]
flap_cycloid = [0.0, 1.0]

[[target]]
flight = "straight"
measure = "mean_speed"
min = 0.0
"""
OPTIMUM = np.array([0.4137, 0.7219])  # the toy's minimum, inside the ranges
WIDTH = np.array([0.45, 1.0])  # the ranges' widths


def toy_score(params) -> np.ndarray:
    x = np.array([[p["downstroke_fraction"], p["flap_cycloid"]] for p in params])
    return (((x - OPTIMUM) / WIDTH) ** 2).sum(axis=1)


def toy_objective(tmp_path, candidates=200, rounds=4, extra=""):
    p = tmp_path / "toy.toml"
    p.write_text(TOY.format(candidates=candidates, rounds=rounds, extra=extra))
    return tune.load_objective(p)


def toy_batch(calls):
    def evaluate(objective, params, *, device="cpu", progress=None):
        calls.append(params)
        s = toy_score(params)
        return s, {t.label: s.copy() for t in objective.targets}
    return evaluate


def by_round(result):
    r = np.array(result.rounds)
    return [result.scores[r == k] for k in range(1, r.max() + 1)]


def test_a_toy_objective_s_known_optimum_is_found_and_later_rounds_score_better(tmp_path):
    """4 rounds of 200 on a quadratic bowl: the best is within 1 % of each range from the optimum (round 1, uniform,
    is about 5 % off), every later round's median and best beat round 1's, and every candidate flown lies in the
    ranges at 4 decimals."""
    calls = []
    res = tune.run(toy_objective(tmp_path), evaluate_batch=toy_batch(calls))
    assert len(calls) == 4 and all(len(c) == 200 for c in calls)
    np.testing.assert_array_equal(res.scores, toy_score(res.params))
    best = np.array([res.params[res.best_index][k] for k in ("downstroke_fraction", "flap_cycloid")])
    assert (np.abs(best - OPTIMUM) / WIDTH < 0.01).all(), best
    rounds = by_round(res)
    for k, s in enumerate(rounds[1:], start=2):
        assert np.median(s) < 0.25 * np.median(rounds[0]), k
        assert s.min() <= rounds[0].min(), k
    assert rounds[-1].min() < rounds[0].min()
    for p in res.params:
        assert 0.25 <= p["downstroke_fraction"] <= 0.7 and 0.0 <= p["flap_cycloid"] <= 1.0
        assert all(round(v, 4) == v for v in p.values())


@pytest.mark.parametrize("elite", [None, 0.2])
def test_the_next_round_samples_around_the_elite_share(tmp_path, elite):
    """Round 2 of 2000 candidates is drawn around the best ``elite`` share of round 1 (5 % when the file does not
    say, as Search documents): its mean per parameter is the elite's mean and its spread the elite's standard
    deviation (at least 2 % of the range), the elite chosen here from round 1's toy scores. A 5 % and a 20 %
    elite differ in spread by a factor of about 2, so the share is told apart."""
    calls = []
    obj = toy_objective(tmp_path, candidates=2000, rounds=2, extra="" if elite is None else f"elite = {elite}")
    assert obj.search.elite == (0.05 if elite is None else elite)
    tune.run(obj, evaluate_batch=toy_batch(calls))
    first, second = calls
    share = 0.05 if elite is None else elite
    best = np.argsort(toy_score(first))[:round(share * len(first))]
    names = ("downstroke_fraction", "flap_cycloid")
    ex = np.array([[first[i][k] for k in names] for i in best])
    x2 = np.array([[p[k] for k in names] for p in second])
    spread = np.maximum(ex.std(axis=0), 0.02 * WIDTH)
    np.testing.assert_allclose(x2.mean(axis=0), ex.mean(axis=0), atol=0.1 * spread.max())
    np.testing.assert_allclose(x2.std(axis=0), spread, rtol=0.08)


PITCH = """
[search]
species = "ageha"
candidates = 16
rounds = 3
seconds = 1.0
seed = 2

[parameters]
pitch_up_deg = [5.0, 60.0]

[[target]]
flight = "alone.all"
measure = "mean_pitch"
from_s = 0.2
min = 12.0
max = 12.0
"""


def test_a_real_flight_s_target_is_met_where_a_scan_puts_it(tmp_path):
    """The claims' whole motion (alone.all) pitches the body between Table 2's pitch_down_deg (-20) and
    pitch_up_deg about an offset of 0, so its mean pitch rises by about half of pitch_up_deg's rise (0.45-0.55
    here) and meets 12 deg near pitch_up_deg = 44. A scan of 111 values in one batch puts the crossing where the
    search's best (3 rounds of 16) lies within 0.5 deg; the later rounds score better than the first."""
    p = tmp_path / "pitch.toml"
    p.write_text(PITCH)
    obj = tune.load_objective(p)
    res = tune.run(obj)
    grid = np.round(np.linspace(5.0, 60.0, 111), 4)
    _, values = tune.evaluate(obj, [{"pitch_up_deg": float(g)} for g in grid])
    pitch = values["alone.all mean_pitch"]
    slope = np.polyfit(grid, pitch, 1)[0]
    assert 0.45 < slope < 0.55, slope
    assert np.all(np.diff(pitch) > 0)
    crossing = float(np.interp(12.0, pitch, grid))
    assert abs(crossing - 44.0) < 3.0, crossing
    best = res.params[res.best_index]["pitch_up_deg"]
    assert abs(best - crossing) < 0.5, (best, crossing)
    rounds = by_round(res)
    assert all(np.median(s) < np.median(rounds[0]) for s in rounds[1:])
    assert rounds[-1].min() < rounds[0].min()


TARGETS = """
[search]
species = "ageha"
candidates = 3
seconds = 1.0
seed = 1

[parameters]
pitch_up_deg = [20.0, 40.0]

[[target]]
name = "scale"
flight = "alone.all"
measure = "mean_pitch"
from_s = 0.2
min = 50.0
max = 60.0
scale = 4.0
weight = 2.0
[[target]]
name = "half range"
flight = "alone.all"
measure = "mean_pitch"
from_s = 0.2
min = -30.0
max = -10.0
weight = 0.5
[[target]]
name = "min only"
flight = "alone.all"
measure = "mean_pitch"
from_s = 0.2
min = 40.0
[[target]]
name = "max only, small"
flight = "alone.all"
measure = "mean_pitch"
from_s = 0.2
max = -4.0
[[target]]
name = "a point"
flight = "alone.all"
measure = "mean_pitch"
from_s = 0.2
min = 30.0
max = 30.0
weight = 3.0
[[target]]
name = "met"
flight = "alone.all"
measure = "mean_pitch"
from_s = 0.2
min = -50.0
max = 50.0
weight = 7.0
"""
# name -> (min, max, tolerance by the rule in Target.tolerance, weight): scale; else half the range; else 10 % of
# the bound, at least 1
RULE = {"scale": (50.0, 60.0, 4.0, 2.0), "half range": (-30.0, -10.0, 10.0, 0.5), "min only": (40.0, None, 4.0, 1.0),
        "max only, small": (None, -4.0, 1.0, 1.0), "a point": (30.0, 30.0, 3.0, 3.0), "met": (-50.0, 50.0, 50.0, 7.0)}


def test_scores_follow_the_documented_tolerance_rule(tmp_path):
    """Six targets on one flight, one for each branch of the tolerance rule (a scale; half of [min, max]; 10 % of a
    lone min; at least 1 for a lone small max; 10 % of a point range), weights other than 1, one target met:
    each candidate's score is the sum of weight * (miss / tolerance)^2 computed here from its measured values."""
    p = tmp_path / "targets.toml"
    p.write_text(TARGETS)
    obj = tune.load_objective(p)
    assert {t.label: t.tolerance() for t in obj.targets} == {k: v[2] for k, v in RULE.items()}
    params = [{"pitch_up_deg": v} for v in (24.0, 30.0, 40.0)]
    scores, values = tune.evaluate(obj, params)
    want = np.zeros(3)
    for name, (lo, hi, tol, w) in RULE.items():
        v = values[name]
        np.testing.assert_array_equal(v, values["met"])  # one measure, six targets
        miss = np.maximum(0.0, (lo if lo is not None else -np.inf) - v) + np.maximum(
            0.0, v - (hi if hi is not None else np.inf))
        want += w * (miss / tol) ** 2
    assert np.all(values["met"] > 0) and np.all(values["met"] < 20)  # every other target missed, by each rule
    np.testing.assert_allclose(scores, want, rtol=1e-12)
    res = tune.TuneResult(obj, params, scores, values, [1, 1, 1])
    for row in res.report(0):
        lo, hi, tol, w = RULE[row["target"]]
        v = row["value"]
        miss = max(0.0, (lo if lo is not None else -np.inf) - v, v - (hi if hi is not None else np.inf))
        assert row["penalty"] == pytest.approx(w * (miss / tol) ** 2, rel=1e-12)


def test_points_passed_is_the_count_at_the_end_of_the_flight():
    """The points_passed measure is each candidate's control-point counter at the flight's last frame (fig14's
    straight course; fig15's capped at the course's eight points, inside the last one the counter keeps counting),
    worked out here on a hand-made counter history (frames x butterflies)."""
    from types import SimpleNamespace

    run = SimpleNamespace(cp_passed=np.array([[0, 0, 0], [1, 0, 2], [3, 1, 9]]))
    k = np.array([2, 0])
    fig14 = tune.Target(flight="fig14", measure="points_passed", min=0.0)
    assert tune.measure(tune._Flown(run, k, None), fig14, 1.0).tolist() == [9.0, 3.0]
    fig15 = tune.Target(flight="fig15", measure="points_passed", min=0.0)
    assert tune.measure(tune._Flown(run, k, np.zeros((3, 8, 4))), fig15, 1.0).tolist() == [8.0, 3.0]


def test_a_flight_that_never_completes_the_course_scores_twice_its_seconds(monkeypatch):
    """completion_time of a candidate that does not reach all eight points is twice the flight's seconds (the
    documented stand-in), a completed one its own time."""
    from types import SimpleNamespace

    from warpfly import experiments

    monkeypatch.setattr(experiments, "completion_time", lambda run, k, n: None if k == 1 else 3.25)
    t = tune.Target(flight="fig15", measure="completion_time", max=5.0)
    flown = tune._Flown(SimpleNamespace(), np.array([0, 1]), np.zeros((2, 8, 4)))
    assert tune.measure(flown, t, 4.0).tolist() == [3.25, 8.0]


def test_an_objective_is_a_shipped_name_or_any_file_and_nothing_else_is_found(tmp_path, monkeypatch):
    """A shipped objective by name; an objective file whatever its suffix; a name that is neither is one
    ConfigError listing the shipped objectives (not a missing-file traceback)."""
    monkeypatch.chdir(tmp_path)
    assert tune.load_objective("monshiro").targets
    (tmp_path / "toy.txt").write_text(TOY.format(candidates=8, rounds=1, extra=""))
    assert tune.load_objective("toy.txt").search.candidates == 8
    with pytest.raises(ConfigError, match=r"'no_such_objective': no such file, and not a shipped objective"):
        tune.load_objective("no_such_objective")
