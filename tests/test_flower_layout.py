"""A procedural flower field is spaced by head size (warpfly.flower_layout): no stem through another flower's head,
room for a perched butterfly's wings; checked by brute force, independently of the grid the layout uses."""

import numpy as np

from warpfly.flower_layout import GAP_CM, Grid, closest_rims, spaced
from warpfly.scene import load_scene


def test_the_default_meadow_keeps_heads_apart():
    f = load_scene("meadow").flowers
    assert len(f["xy"]) == 300
    assert closest_rims(f["xy"], f["head_radius"]) >= GAP_CM
    area = 350.0  # the meadow's flower area is 700 cm square: spacing keeps every flower inside it
    assert np.abs(f["xy"]).max() <= area
    again = load_scene("meadow").flowers
    np.testing.assert_array_equal(f["xy"], again["xy"])  # the same seed, the same field


def test_explicit_flowers_stay_and_procedural_ones_make_room():
    over = {"flowers": {"count": 8, "area_cm": [80.0, 80.0], "seed": 3, "kinds": ["sunflower"],
                        "explicit": [{"position_cm": [0.0, 0.0], "kind": "sunflower", "height_cm": 40.0},
                                     {"position_cm": [5.0, 0.0], "kind": "daisy", "height_cm": 30.0}]}}
    f = load_scene("meadow", overrides=over).flowers
    np.testing.assert_array_equal(f["xy"][-2:], [[0.0, 0.0], [5.0, 0.0]])  # explicit ones overlap: as written
    procedural = np.arange(8)
    d = np.linalg.norm(f["xy"][:, None] - f["xy"][None], axis=-1) - f["head_radius"][:, None] - f["head_radius"][None]
    np.fill_diagonal(d, np.inf)
    assert d[procedural].min() >= GAP_CM


def test_a_field_too_dense_to_space_keeps_its_count():
    rng = np.random.default_rng(0)
    xy = rng.uniform(-5, 5, (30, 2))
    out = spaced(xy, np.full(30, 3.0), 30, (5.0, 5.0), np.random.default_rng(1))
    assert out.shape == (30, 2) and np.all(np.abs(out) <= 5.0)


def test_the_grid_finds_every_close_pair():
    rng = np.random.default_rng(4)
    xy = rng.uniform(-100, 100, (1500, 2))
    reach = 7.0
    d = np.linalg.norm(xy[:, None] - xy[None], axis=-1)
    want = {(a, b) for a, b in zip(*np.nonzero(np.triu(d < reach, 1)))}
    grid = Grid(xy, reach)
    i, j = grid.pairs(np.arange(len(xy)))
    assert len(set(zip(i, j))) == len(i) and not np.any(i == j)  # each ordered pair once
    assert {(a, b) for a, b in zip(i, j) if a < b and d[a, b] < reach} == want
    some = np.array([5, 77, 901])
    i, j = grid.pairs(some)
    assert {(min(a, b), max(a, b)) for a, b in zip(i, j) if d[a, b] < reach} == {p for p in want if set(p) & set(some)}
