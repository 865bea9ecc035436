"""warpfly/options.py's FiniteFloat keeps every float option inside its bounds, closed or open (issue 28: mutants
the CLI tests let through)."""

import click
import pytest

from warpfly.options import FiniteFloat


@pytest.mark.parametrize("kw, ok, bad", [
    ({"min": 1.0}, ["1", "1.5", "1e9"], ["0.99", "-3"]),
    ({"min": 1.0, "min_open": True}, ["1.0001", "7"], ["1", "0.5"]),
    ({"max": 10.0}, ["10", "-1e9", "9.5"], ["10.01", "11", "1e9"]),
    ({"max": 10.0, "max_open": True}, ["9.999", "0"], ["10", "12"]),
    ({"min": 0.0, "max": 1.0}, ["0", "0.5", "1"], ["-0.1", "1.1"]),
])
def test_a_float_option_takes_exactly_its_range(kw, ok, bad):
    t = FiniteFloat(**kw)
    for v in ok:
        assert t.convert(v, None, None) == float(v)
    for v in bad:
        with pytest.raises(click.BadParameter, match=r"must be (above|at least|below|at most)"):
            t.convert(v, None, None)


@pytest.mark.parametrize("v", ["nan", "inf", "-inf", "x"])
def test_a_float_option_refuses_what_is_no_finite_number(v):
    with pytest.raises(click.BadParameter, match="number"):
        FiniteFloat().convert(v, None, None)
