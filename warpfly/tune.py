"""Automatic parameter tuning by batch search: thousands of candidate parameter sets fly as one swarm.

Used to calibrate warpfly's own wing-motion shape parameters (the paper's Fig. 9 is missing) so that the paper's
Table 2 values reproduce its reported results (MODEL.md section 8); the paper names automatic tuning as future
work (section 6). Each candidate is a species variant; :func:`warpfly.course.fly_straight` flies all of them in
one launch per sample, and an objective scores them.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from .course import CourseRun, fly_straight
from .species import Shape, Species

SHAPE_RANGES = {
    "downstroke_fraction": (0.35, 0.7),
    "flap_cycloid": (0.0, 1.0),
    "feather_lead": (-0.15, 0.25),
    "feather_sharpness": (0.3, 1.0),
    "pitch_lag": (-0.5, 0.5),
}


def with_shape(sp: Species, **shape) -> Species:
    return sp.model_copy(update={"shape": Shape(**(sp.shape.model_dump() | shape))})


def with_angles(sp: Species, feather=None, pitch=None) -> Species:
    """A variant with other feathering / pitching angles (up, down) [deg]; (0, 0) = none (Table 1)."""
    upd = {}
    if feather is not None:
        upd |= {"feather_up_deg": feather[0], "feather_down_deg": feather[1]}
    if pitch is not None:
        upd |= {"pitch_up_deg": pitch[0], "pitch_down_deg": pitch[1]}
    return sp.model_copy(update=upd)


def random_shapes(n: int, seed: int, ranges=SHAPE_RANGES) -> list[dict]:
    rng = np.random.default_rng(seed)
    return [{k: float(rng.uniform(*r)) for k, r in ranges.items()} for _ in range(n)]


@dataclass
class SearchResult:
    shapes: list[dict]
    scores: np.ndarray  # lower is better
    runs: CourseRun

    def best(self, k: int = 5) -> list[tuple[float, dict]]:
        order = np.argsort(self.scores)[:k]
        return [(float(self.scores[i]), self.shapes[i]) for i in order]


def search(
    base: Species,
    configs: Callable[[Species], list[Species]],
    objective: Callable[[CourseRun, int], np.ndarray],
    *,
    candidates: int,
    seconds: float,
    seed: int = 0,
    device: str = "cpu",
    shapes: list[dict] | None = None,
) -> SearchResult:
    """Random search over SHAPE_RANGES: candidate c flies ``configs(variant_c)`` (m butterflies each) and
    ``objective(run, m)`` returns one score per candidate (shape (candidates,))."""
    shapes = shapes if shapes is not None else random_shapes(candidates, seed)
    fleet = []
    m = None
    for sh in shapes:
        group = configs(with_shape(base, **sh))
        m = m or len(group)
        fleet.extend(group)
    run = fly_straight(fleet, seconds, device=device, strict=False)
    scores = objective(run, m)
    return SearchResult(shapes, np.where(np.isfinite(scores), scores, np.inf), run)
