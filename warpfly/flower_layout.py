"""Spacing for a procedural flower field: no two flower heads closer than their radii plus a gap, so that a stem
never passes through another flower's head and a perched butterfly's wings have room (issue 30)."""

from __future__ import annotations

import numpy as np

GAP_CM = 2.0  # the least distance between two heads' rims [cm]
ROUNDS = 64  # re-draws before a field too dense to space is left as it is
MAX_COVER = 0.35  # a field whose heads (and gaps) would cover more of its area than this is not spaced
CHUNK = 1 << 16  # flowers whose neighbours are looked up at once (bounds the candidate pairs held in memory)


def spaced(xy: np.ndarray, radii: np.ndarray, movable: int, half: tuple[float, float], rng: np.random.Generator,
           gap: float = GAP_CM) -> np.ndarray:
    """``xy`` (n, 2) with the first ``movable`` flowers re-drawn uniformly in [-half, half] until no two heads'
    centres are closer than r_i + r_j + ``gap`` [cm] (of a touching pair, the later movable flower moves; the
    flowers after ``movable``, a scene's explicit list, stay where they are). Deterministic for a given ``rng``.
    A field whose heads would cover more than MAX_COVER of its area is left as drawn (it cannot be spaced at
    random, and its candidate pairs would not fit in memory); one not spaced within ROUNDS keeps its last layout."""
    xy = np.array(xy, dtype=np.float64, copy=True)
    area = 4.0 * half[0] * half[1]
    if len(xy) < 2 or movable == 0 or area <= 0.0:
        return xy
    if float(np.sum(np.pi * (radii[:movable] + gap / 2) ** 2)) > MAX_COVER * area:
        return xy
    reach = 2.0 * float(radii.max()) + gap
    rows = np.arange(len(xy))  # after the first round only the flowers just moved can touch anew
    for _ in range(ROUNDS):
        i, j = touching(xy, radii, reach, gap, rows)
        if rows.size == len(xy):
            i, j = i[i < j], j[i < j]  # every pair came twice: once from each end
        later = np.maximum(i, j)
        move = np.unique(np.where(later < movable, later, np.minimum(i, j)))
        rows = move[move < movable]
        if rows.size == 0:
            break
        xy[rows] = np.column_stack([rng.uniform(-half[0], half[0], rows.size), rng.uniform(-half[1], half[1], rows.size)])
    return xy


def touching(xy: np.ndarray, radii: np.ndarray, reach: float, gap: float, rows: np.ndarray):
    """The pairs (i in ``rows``, j) whose heads' rims are closer than ``gap``, looked up CHUNK rows at a time."""
    grid = Grid(xy, reach)
    rows = rows[np.argsort(grid.key[rows], kind="stable")]  # sorted needles: searchsorted walks the keys in order
    pi, pj = [], []
    for k in range(0, rows.size, CHUNK):
        i, j = grid.pairs(rows[k:k + CHUNK])
        close = np.linalg.norm(xy[i] - xy[j], axis=1) < radii[i] + radii[j] + gap
        pi.append(i[close])
        pj.append(j[close])
    return np.concatenate(pi), np.concatenate(pj)


class Grid:
    """Points binned in square cells of side ``reach``, sorted by cell (NumPy only: scipy's import alone costs more
    than a scene's whole validation)."""

    def __init__(self, xy: np.ndarray, reach: float):
        cell = np.floor(xy / reach).astype(np.int64)
        cell -= cell.min(axis=0) - 1
        self.width = int(cell[:, 1].max()) + 2
        self.key = cell[:, 0] * self.width + cell[:, 1]
        self.order = np.argsort(self.key, kind="stable")
        self.sorted_key = self.key[self.order]

    def pairs(self, rows: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Candidate pairs (i in ``rows``, j != i) that include every pair closer than ``reach``: j in i's cell or
        one of the eight around it."""
        pi, pj = [], []
        for dx in (-1, 0, 1):
            for dy in (-1, 0, 1):
                target = self.key[rows] + dx * self.width + dy
                lo = np.searchsorted(self.sorted_key, target, "left")
                count = np.searchsorted(self.sorted_key, target, "right") - lo
                i = np.repeat(rows, count)
                j = self.order[np.arange(count.sum()) + np.repeat(lo - np.cumsum(count) + count, count)]
                pi.append(i[i != j])
                pj.append(j[i != j])
        return np.concatenate(pi), np.concatenate(pj)


def closest_rims(xy: np.ndarray, radii: np.ndarray) -> float:
    """The least distance between two heads' rims [cm] (inf for fewer than two flowers), by brute force."""
    if len(xy) < 2:
        return float("inf")
    d = np.linalg.norm(xy[:, None, :] - xy[None, :, :], axis=-1) - radii[:, None] - radii[None, :]
    np.fill_diagonal(d, np.inf)
    return float(d.min())
