"""warpfly bench's flight-alone swarm starts as a swarm in a scene does: headings and stroke phases spread over
their whole ranges (a swarm beating in lock-step would time a kernel that never diverges)."""

import numpy as np


def test_the_flight_benchmarks_swarm_starts_at_spread_headings_and_phases(monkeypatch):
    """(planted: the phases drawn from uniform(0, 0) -> all at the top of the stroke, fails)."""
    import warpfly.bench as bench

    class Seen(Exception):
        pass

    def swarm(*args, **kw):
        raise Seen(kw)

    monkeypatch.setattr(bench, "Swarm", swarm)
    n = 400
    try:
        bench.simulation(n, "cpu", frames=1, numpy_substeps=1)
    except Seen as err:
        kw = err.args[0]
    else:
        raise AssertionError("the flight benchmark made no Swarm")
    phase, yaw = np.asarray(kw["phase"]), np.asarray(kw["yaw_deg"])
    assert phase.shape == yaw.shape == (n,)
    assert phase.min() >= 0 and phase.max() < 1 and yaw.min() >= -180 and yaw.max() <= 180
    # each quarter of each range holds about a quarter of the swarm (binomial SD 8.7 of 100)
    for values, lo, hi in ((phase, 0.0, 1.0), (yaw, -180.0, 180.0)):
        counts = np.histogram(values, bins=4, range=(lo, hi))[0]
        assert counts.min() > 60, counts
