"""warpfly bench's derived figures against their definitions: what a row reports per butterfly and per frame is
its own measured time divided out, in the units its name says."""

import pytest


def test_the_behaviour_cost_per_butterfly_is_its_total_over_the_swarm():
    from warpfly.bench import behaviour_cost

    n = 40
    row = behaviour_cost(n, "cpu", frames=1)
    assert row["n"] == n and row["total_ms"] > 0
    assert row["ns_per_butterfly"] == pytest.approx(row["total_ms"] * 1e6 / n, rel=1e-12)
    assert row["behaviour_ms"] == pytest.approx(row["total_ms"] - row["grid_ms"], rel=1e-12, abs=1e-12)
