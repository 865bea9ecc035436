"""warpfly/experiments.py's derived columns against independent computations from the run they were measured on."""

import numpy as np

from warpfly import experiments


def test_table1s_speed_spread_is_over_the_second_half_of_a_short_run(monkeypatch):
    """A 2 s table1's speed spread is the SD of the 0.2 s forward speeds whose windows end in the run's second half
    (after 10 s in a longer run, as the mean pitch and offset columns), computed here from the run's own samples
    (planted: the start at seconds * 2, past the run's end -> NaN, fails)."""
    seen = {}
    fly = experiments.fly_table1

    def keep(*a, **kw):
        seen["run"] = fly(*a, **kw)
        return seen["run"]

    monkeypatch.setattr(experiments, "fly_table1", keep)
    out = experiments.table1(2.0, protocol="fixed")
    run = seen["run"]
    assert out["mean_from_s"] == 1.0
    k = int(round(0.2 * (len(run.t) - 1) / (run.t[-1] - run.t[0])))
    ends = np.flatnonzero(run.t >= 1.0)
    ends = ends[ends >= k]
    speeds = (run.x[ends] - run.x[ends - k]) / (run.t[ends] - run.t[ends - k])[:, None]
    assert len(ends) > 100 and (np.ptp(speeds, axis=0)[1:] > 1).all()  # (row A stays still)
    np.testing.assert_allclose([r["speed_spread_cm_s"] for r in out["rows"]], speeds.std(axis=0), rtol=1e-5)  # (float32 samples)
