"""warpfly/flower_layout.py's brute-force measure, which tests/test_flower_layout.py trusts, by hand."""

import math

import numpy as np

from warpfly.flower_layout import closest_rims


def test_closest_rims_by_hand():
    assert closest_rims(np.array([[0.0, 0.0], [10.0, 0.0]]), np.array([2.0, 3.0])) == 5.0  # two flowers
    xy = np.array([[0.0, 0.0], [10.0, 0.0], [0.0, 7.0]])
    assert closest_rims(xy, np.array([2.0, 3.0, 1.0])) == 4.0  # the pair (0, 2): 7 - 2 - 1
    assert closest_rims(xy[:1], np.array([2.0])) == math.inf
