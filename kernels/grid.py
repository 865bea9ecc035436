"""Neighbour search for the behaviours: points bucketed into square columns of the ground plane.

Butterflies fly in a layer a few metres thick over a field hundreds of metres wide, and flowers stand on the
ground, so the grid is two-dimensional: column (cx, cy) holds every point with x, y in that square, at any height
(the queries test the 3D distance). Columns are numbered row by row (c = cy * nx + cx) and the points are sorted
by column, stably (by index within a column), so the columns cx0..cx1 of one row are *one contiguous range* of
the sorted ids: a query of radius r with columns of width >= r reads at most 3 ranges (2 loads each) and tests
the points in them (a 3D hash grid would visit 27 hashed cubes for the same query).

Points outside the grid's rectangle are clamped into its border columns, and queries clamp their column range
the same way, so no point is ever missed. Building (:meth:`ColumnGridBuilder.build`) is a key kernel, a stable
radix sort and a kernel writing each column's first index (per point on the CPU, per column on CUDA): no host
synchronisation, so it can be captured in a CUDA graph with the rest of the frame.
"""

import math

import warp as wp

from .types import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)


@wp.struct
class ColumnGrid:
    origin_x: float  # corner of the rectangle the columns tile [cm]
    origin_y: float
    inv_cell: float  # 1 / column width [1/cm]
    nx: int
    ny: int
    ids: wp.array(dtype=int)  # point indices sorted by column (2n long: the radix sort's scratch half behind)
    keys: wp.array(dtype=int)  # the column of ids[k] (sorted), same layout
    first: wp.array(dtype=int)  # first[c]: position in ids of column c's first point; first[nx * ny] = n


@wp.func
def column_of(g: ColumnGrid, x: float, y: float):
    cx = wp.clamp(int(wp.floor((x - g.origin_x) * g.inv_cell)), 0, g.nx - 1)
    cy = wp.clamp(int(wp.floor((y - g.origin_y) * g.inv_cell)), 0, g.ny - 1)
    return cx, cy


@wp.func
def query_columns(g: ColumnGrid, p: wp.vec3, radius: float):
    """The column rectangle cx0..cx1 x cy0..cy1 that covers the disc of ``radius`` around p (clamped)."""
    cx0, cy0 = column_of(g, p[0] - radius, p[1] - radius)
    cx1, cy1 = column_of(g, p[0] + radius, p[1] + radius)
    return cx0, cx1, cy0, cy1


@wp.func
def row_range(g: ColumnGrid, cy: int, cx0: int, cx1: int):
    """[begin, end) in g.ids of the points in columns cx0..cx1 of row cy."""
    row = cy * g.nx
    return g.first[row + cx0], g.first[row + cx1 + 1]


@wp.kernel
def column_keys(points: wp.array(dtype=wp.vec3), g: ColumnGrid):
    i = wp.tid()
    p = points[i]
    cx, cy = column_of(g, p[0], p[1])
    g.keys[i] = cy * g.nx + cx
    g.ids[i] = i


@wp.kernel
def column_starts_by_point(g: ColumnGrid, n: int):
    """first[] from the sorted keys, one thread per point (O(n + columns) work in all: the CPU's way).

    Thread k (0 <= k <= n) writes first[c] = k for the columns c after the previous point's and up to its own
    (k = n: up to the end), so every column gets the index of its first point, empty columns that of the next."""
    k = wp.tid()
    lo = int(0)
    if k > 0:
        lo = g.keys[k - 1] + 1
    hi = g.nx * g.ny
    if k < n:
        hi = g.keys[k]
    for c in range(lo, hi + 1):
        g.first[c] = k


@wp.kernel
def column_starts_by_column(g: ColumnGrid, n: int):
    """first[] from the sorted keys, one thread per column by binary search (the GPU's way: the per-point kernel
    would leave a long run of empty columns, e.g. the empty rows beyond the population, to one thread)."""
    c = wp.tid()
    lo = int(0)
    hi = n
    while lo < hi:
        mid = (lo + hi) // 2
        if g.keys[mid] < c:
            lo = mid + 1
        else:
            hi = mid
    g.first[c] = lo


class ColumnGridBuilder:
    """Builds a :class:`ColumnGrid` over ``n`` points (the host side of this module), arrays allocated once.

    Columns are at least ``min_cell`` wide (a query of that radius then reads at most 3 x 3 columns, as 3 row
    ranges); wider where the world would otherwise need more than ``max_columns`` of them (a sparse world's
    queries test more points per column instead of clearing and scanning empty ones).
    """

    def __init__(self, size_cm, n: int, min_cell: float, device: str, max_columns: int | None = None):
        sx, sy = float(size_cm[0]), float(size_cm[1])
        max_columns = max_columns or max(4 * n, 4096)
        cell = max(float(min_cell), math.sqrt(sx * sy / max_columns), 1.0e-3)
        g = self.grid = ColumnGrid()
        g.origin_x, g.origin_y = -0.5 * sx, -0.5 * sy
        g.inv_cell = 1.0 / cell
        g.nx, g.ny = max(1, math.ceil(sx / cell)), max(1, math.ceil(sy / cell))
        self.n = n
        g.ids = wp.zeros(2 * max(n, 1), dtype=int, device=device)
        g.keys = wp.zeros(2 * max(n, 1), dtype=int, device=device)
        g.first = wp.zeros(g.nx * g.ny + 1, dtype=int, device=device)
        self._bits = max(1, int(g.nx * g.ny).bit_length())  # the sort looks at these key bits only
        self.device = device
        self.by_column = wp.get_device(device).is_cuda  # how first[] is found (see the two kernels)

    def build(self, points: wp.array) -> None:
        """Sorts the points into their columns (no host synchronisation: capturable in a CUDA graph)."""
        g = self.grid
        wp.launch(column_keys, self.n, inputs=[points, g], device=self.device)
        wp.utils.radix_sort_pairs(g.keys, g.ids, self.n, end_bit=self._bits)
        if self.by_column:
            wp.launch(column_starts_by_column, g.nx * g.ny + 1, inputs=[g, self.n], device=self.device)
        else:
            wp.launch(column_starts_by_point, self.n + 1, inputs=[g, self.n], device=self.device)
