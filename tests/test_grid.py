"""The behaviours' column grid (kernels/grid.py): a query finds exactly the points a brute-force search finds."""

import numpy as np
import pytest
import warp as wp

from warpfly.kernels.grid import ColumnGridBuilder
from warpfly.kernels.grid import ColumnGrid, query_columns, row_range


@wp.kernel
def count_near(points: wp.array(dtype=wp.vec3), queries: wp.array(dtype=wp.vec3), radius: float, g: ColumnGrid,
               count: wp.array(dtype=int), id_sum: wp.array(dtype=int), visited: wp.array(dtype=int)):
    q = wp.tid()
    p = queries[q]
    cx0, cx1, cy0, cy1 = query_columns(g, p, radius)
    for cy in range(cy0, cy1 + 1):
        k0, k1 = row_range(g, cy, cx0, cx1)
        for k in range(k0, k1):
            j = g.ids[k]
            visited[q] += 1
            if wp.length(points[j] - p) < radius:
                count[q] += 1
                id_sum[q] += j


SEARCH = """
import numpy as np, warp as wp
from warpfly.kernels.grid import ColumnGridBuilder
wp.config.quiet = True
rng = np.random.default_rng(3)
pts = np.column_stack([rng.uniform(-200, 200, 700), rng.uniform(-150, 150, 700), np.zeros(700)]).astype(np.float32)
g = ColumnGridBuilder((400.0, 300.0), 700, 30.0, "cpu")
g.by_column = True
g.build(wp.array(pts, dtype=wp.vec3, device="cpu"))
print(int(g.grid.first.numpy()[-1]))
"""


def test_the_column_search_ends():
    """The by-column binary search (kernels/grid.py column_starts_by_column) finishes, in a child process watched
    for 120 s (first here: a search that never ends would otherwise hang the tests below instead of failing)."""
    import subprocess
    import sys

    try:
        r = subprocess.run([sys.executable, "-c", SEARCH], capture_output=True, text=True, timeout=120)
    except subprocess.TimeoutExpired:
        pytest.fail("the column grid's binary search did not end in 120 s")
    assert r.returncode == 0 and r.stdout.split()[-1] == "700", r.stderr[-500:]


@pytest.mark.parametrize("by_column", [False, True])
@pytest.mark.parametrize("n", [0, 1, 700])
def test_queries_match_brute_force(device, n, by_column):
    rng = np.random.default_rng(n)
    size = (400.0, 300.0, 100.0)
    # a tenth of the points outside the grid's rectangle (clamped into its border columns) and some on one spot
    pts = np.column_stack([rng.uniform(-240, 240, n), rng.uniform(-180, 180, n), rng.uniform(0, 100, n)])
    pts[: n // 20] = [10.0, 10.0, 50.0]
    pts = pts.astype(np.float32)
    queries = np.vstack([pts[: min(n, 300)], rng.uniform(-260, 260, (100, 3)) * [1, 0.75, 0.2]]).astype(np.float32)
    radius = 30.0
    grids = ColumnGridBuilder(size, n, radius, device)
    grids.by_column = by_column  # both ways of finding each column's first point, on every device
    points = wp.array(pts if n else np.zeros((1, 3), np.float32), dtype=wp.vec3, device=device)
    grids.build(points)
    first = grids.grid.first.numpy()
    assert first[0] == 0 and first[-1] == n and np.all(np.diff(first) >= 0)
    assert sorted(grids.grid.ids.numpy()[:n].tolist()) == list(range(n))  # each point in exactly one column
    m = len(queries)
    count, id_sum, visited = (wp.zeros(m, dtype=int, device=device) for _ in range(3))
    wp.launch(count_near, m, inputs=[points, wp.array(queries, dtype=wp.vec3, device=device), radius, grids.grid,
                                     count, id_sum, visited], device=device)
    d = np.linalg.norm(queries[:, None, :].astype(np.float64) - pts[None, :, :], axis=2) if n else np.zeros((m, 0))
    near = d < radius
    np.testing.assert_array_equal(count.numpy(), near.sum(axis=1))
    np.testing.assert_array_equal(id_sum.numpy(), (near * np.arange(n)).sum(axis=1))
    if n == 700:  # and it reads only a neighbourhood, not everything
        assert visited.numpy().mean() < 0.2 * n


def test_sorted_stably_by_column(device):
    """Within a column the points stay in index order (a deterministic iteration order for the behaviours)."""
    pts = np.array([[5, 5, 0], [-150, 0, 0], [6, 6, 0], [7, 4, 50], [-151, 1, 0]], np.float32)
    grids = ColumnGridBuilder((400.0, 400.0), len(pts), 40.0, device)
    grids.build(wp.array(pts, dtype=wp.vec3, device=device))
    ids = grids.grid.ids.numpy()[: len(pts)].tolist()
    keys = grids.grid.keys.numpy()[: len(pts)]
    assert np.all(np.diff(keys) >= 0)
    assert ids.index(0) < ids.index(2) < ids.index(3) and ids.index(1) < ids.index(4)
