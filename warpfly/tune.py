"""Automatic parameter tuning, the paper's future work (section 6): an objective file -> thousands of candidate
parameter sets flown as one batch -> the best written as a species TOML.

Each candidate is a variant of one species. Every flight an objective names (the straight course, the Table 1
rows, the claims' flights of the species alone at its level-flight command, Fig. 14's and Fig. 15's courses)
flies all candidates at once, one Warp launch per 1/600 s sample
(:mod:`warpfly.course`, :mod:`warpfly.experiments`), on the CPU or a GPU. Round 1 samples the parameter ranges
uniformly; each later round samples around the best of the rounds before (a cross-entropy search). The score of a
candidate is the sum over targets of ``weight * (miss / scale)^2``, ``miss`` the distance of the measured value
from the target's [min, max] range (0 inside it).

The objective file and its validation are in :mod:`warpfly.objective`.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from pydantic import ValidationError

from .course import CourseRun
from .kernels.types import Mode
from .objective import (ALONE_FLIGHTS, TABLE1_FLIGHTS, Objective, Target, harnesses, load_objective, set_params,
                        with_search)
from .species import Species, with_angles

__all__ = ["SHAPE_RANGES", "Target", "TuneResult", "evaluate", "format_report", "load_objective", "measure",
           "random_shapes", "result_toml", "run", "species_toml", "with_search"]

SHAPE_RANGES = {
    "downstroke_fraction": (0.25, 0.7),
    "flap_cycloid": (0.0, 1.0),
    "feather_lead": (-0.15, 0.25),
    "feather_sharpness": (0.3, 1.0),
    "pitch_lag": (-0.5, 0.5),
}
"""Ranges of the wing-motion shape parameters (kernels/kinematics.py) that random_shapes draws from."""


def random_shapes(n: int, seed: int, ranges=SHAPE_RANGES) -> list[dict]:
    """n parameter sets drawn uniformly from ``ranges`` (name -> (low, high))."""
    rng = np.random.default_rng(seed)
    return [{k: float(rng.uniform(*r)) for k, r in ranges.items()} for _ in range(n)]



def _flight_species(variant: Species, flight: str) -> Species:
    from .experiments import table1_variants

    if flight in TABLE1_FLIGHTS:
        return table1_variants(variant, [flight.split(".")[1]])[0]
    if flight in ALONE_FLIGHTS:
        keep = flight.split(".")[1]
        return with_angles(variant, None if keep in ("feathering", "all") else (0, 0),
                           None if keep in ("pitching", "all") else (0, 0))
    return variant


@dataclass
class _Flown:
    run: CourseRun
    index: dict[str, np.ndarray]  # flight -> butterfly index of each candidate
    points: np.ndarray | None = None  # fig15's control points


def _fly(objective: Objective, variants: list[Species], device: str, progress) -> dict[str, _Flown]:
    """Flies every flight of the objective for all candidates, one swarm per harness."""
    from .course import fly_straight
    from .experiments import fly_fig14, fly_fig15, fly_table1

    s = objective.search
    n = len(variants)
    out: dict[str, _Flown] = {}
    for harness, flights in harnesses(objective.flights, s.table1_protocol).items():
        fleet = [_flight_species(v, f) for f in flights for v in variants]
        index = {f: np.arange(n) + j * n for j, f in enumerate(flights)}
        kw = {"device": device, "coefficients": s.coefficients, "strict": False, "progress": progress}
        points = None
        if harness == "straight":
            run = fly_straight(fleet, s.seconds, phase=np.zeros(len(fleet)), **kw)
        elif harness == "fixed":
            run = fly_table1(fleet, s.seconds, "fixed", **kw)
        elif harness == "fig14":
            run = fly_fig14(fleet, s.seconds, **kw)
        else:
            run, points = fly_fig15(fleet, s.seconds, **kw)
        for f in flights:
            out[f] = _Flown(run, index[f], points)
    return out


def measure(flown: _Flown, t: Target, seconds: float) -> np.ndarray:
    """The target's measure of every candidate in one flight, shape (candidates,)."""
    from .experiments import completion_time, retries

    run, k = flown.run, flown.index
    m = t.measure
    if m == "speed":
        v = run.speed_at(t.at_s)
    elif m == "mean_speed":
        v = run.mean_speed(t.from_s)
    elif m == "height_change":
        v = run.height_drift()
    elif m == "height_excursion":
        v = run.height_excursion(t.from_s)
    elif m == "mean_pitch":
        v = run.mean_pitch(t.from_s)
    elif m == "mean_offset":
        v = run.mean_offset(t.from_s)
    elif m == "bobbing":
        v = run.bobbing(t.from_s)
    elif m == "wing_body_correlation":
        v = run.wing_body_correlation(t.from_s)
    elif m == "glide_share":
        v = run.share(Mode.GLIDE, t.from_s)
    elif m == "dives":
        v = run.episodes(Mode.DIVE)
    elif m == "points_passed":  # fig15: the course's points (inside the last one the counter keeps counting)
        v = run.cp_passed[-1] if flown.points is None else np.minimum(run.cp_passed[-1], flown.points.shape[1])
    elif m == "retries":
        return np.array([retries(run, int(i), flown.points[i]) for i in k], dtype=np.float64)
    else:
        n_pts = flown.points.shape[1]
        times = [completion_time(run, int(i), n_pts) for i in k]
        return np.array([2 * seconds if x is None else x for x in times], dtype=np.float64)
    return np.asarray(v, dtype=np.float64)[k]


@dataclass
class TuneResult:
    """All candidates of all rounds: their parameters, scores (lower is better; inf where a flight blew up or
    the parameters were invalid) and each target's measured value."""

    objective: Objective
    params: list[dict[str, float]]
    scores: np.ndarray
    values: dict[str, np.ndarray]  # target label -> value per candidate
    rounds: list[int] = field(default_factory=list)

    @property
    def best_index(self) -> int:
        return int(np.argmin(self.scores))

    @property
    def best(self) -> Species:
        return set_params(self.objective.base, self.params[self.best_index])

    def report(self, k: int | None = None) -> list[dict]:
        """Candidate k's (default: the best's) targets: label, value, range, weighted penalty."""
        k = self.best_index if k is None else k
        out = []
        for t in self.objective.targets:
            v = float(self.values[t.label][k])
            pen = float(t.weight * (t.miss(np.array([v]))[0] / t.tolerance()) ** 2)
            out.append({"target": t.label, "value": v, "min": t.min, "max": t.max, "penalty": pen})
        return out


def evaluate(objective: Objective, params: list[dict[str, float]], *, device: str = "cpu", progress=None):
    """Flies the candidates ``params`` (one dict of parameter values each) and scores them. Returns (scores,
    values per target label)."""
    variants, valid = [], np.ones(len(params), dtype=bool)
    for i, p in enumerate(params):
        try:
            variants.append(set_params(objective.base, p))
        except ValidationError:  # a combination the species' relations forbid: flown as the base, scored inf
            variants.append(objective.base)
            valid[i] = False
    flown = _fly(objective, variants, device, progress)
    seconds = objective.search.seconds
    scores = np.zeros(len(params))
    values = {}
    ok = valid.copy()
    for f in flown.values():
        ok &= f.run.ok[f.index]
    for t in objective.targets:
        v = measure(flown[t.flight], t, seconds)
        if t.minus:
            v = v - measure(flown[t.minus], t, seconds)
        values[t.label] = v
        scores += t.weight * (t.miss(v) / t.tolerance()) ** 2
    scores = np.where(ok & np.isfinite(scores), scores, np.inf)
    return scores, values


def _round4(params: list[dict[str, float]]) -> list[dict[str, float]]:
    return [{k: round(float(v), 4) for k, v in p.items()} for p in params]


def run(objective: Objective, *, device: str = "cpu", progress=None, evaluate_batch=None) -> TuneResult:
    """The search: ``rounds`` batches of ``candidates``; round 1 uniform in the ranges, each later round normal
    around the elite of all candidates so far (their mean and spread per parameter, clipped to the ranges).
    Parameter values are rounded to 4 decimals before they fly, so the written result is what was flown.
    ``evaluate_batch`` flies a round in place of :func:`evaluate` (same signature; warpfly.cluster: on Ray)."""
    s = objective.search
    rng = np.random.default_rng(s.seed)
    names = list(objective.ranges)
    lo = np.array([objective.ranges[k][0] for k in names])
    hi = np.array([objective.ranges[k][1] for k in names])
    all_params: list[dict[str, float]] = []
    all_scores = np.zeros(0)
    all_values: dict[str, list[np.ndarray]] = {t.label: [] for t in objective.targets}
    rounds: list[int] = []
    for r in range(s.rounds):
        if r == 0:
            x = rng.uniform(lo, hi, (s.candidates, len(names)))
        else:
            finite = np.flatnonzero(np.isfinite(all_scores))
            pool = finite if finite.size else np.arange(all_scores.size)
            n_elite = max(2, int(round(s.elite * all_scores.size)))
            elite = pool[np.argsort(all_scores[pool])[:n_elite]]
            ex = np.array([[all_params[i][k] for k in names] for i in elite])
            spread = np.maximum(ex.std(axis=0), 0.02 * (hi - lo))
            x = np.clip(rng.normal(ex.mean(axis=0), spread, (s.candidates, len(names))), lo, hi)
        params = _round4([dict(zip(names, row)) for row in x])
        scores, values = (evaluate_batch or evaluate)(objective, params, device=device, progress=progress)
        all_params += params
        all_scores = np.concatenate([all_scores, scores])
        for k, v in values.items():
            all_values[k].append(v)
        rounds += [r + 1] * len(params)
    return TuneResult(objective, all_params, all_scores, {k: np.concatenate(v) for k, v in all_values.items()}, rounds)


# ---------------------------------------------------------------------- the result as a species TOML
def _toml_value(v) -> str:
    """A species field as TOML (warpfly.scenedoc's writer), floats to 6 decimals."""
    from .scenedoc import _toml_value as toml_value

    return toml_value(round(v, 6) if isinstance(v, float) else v)


def species_toml(name: str, sp: Species, header: list[str] = ()) -> str:
    """``sp`` as a species table a scene file or warpfly/presets/species.toml takes: [species.NAME] and
    [species.NAME.shape], with ``header`` lines as comments above."""
    data = sp.model_dump(exclude_none=True)
    shape = data.pop("shape")
    lines = [f"# {h}" if h else "#" for h in header]
    lines.append(f"[species.{name}]")
    lines += [f"{k} = {_toml_value(v)}" for k, v in data.items()]
    lines += ["", f"[species.{name}.shape]"]
    lines += [f"{k} = {_toml_value(v)}" for k, v in shape.items()]
    return "\n".join(lines) + "\n"


def result_toml(result: TuneResult, name: str | None = None) -> str:
    """The best candidate as a species TOML, with the objective, the score and each target's value in comments."""
    obj = result.objective
    k = result.best_index
    s = obj.search
    header = [f"Written by `warpfly tune {obj.where}`: the best of {len(result.params)} candidates "
              f"({s.rounds} round(s) of {s.candidates}, {s.seconds:g} s each, {s.coefficients}, seed {s.seed}), "
              f"score {result.scores[k]:.4g}.",
              "Searched: " + ", ".join(f"{p} in [{a:g}, {b:g}]" for p, (a, b) in obj.ranges.items()) + "."]
    for r in result.report(k):
        lo, hi = ("" if r[b] is None else f"{r[b]:g}" for b in ("min", "max"))
        rng = f"[{lo}, {hi}]"
        header.append(f"  {r['target']}: {r['value']:.4g} (target {rng}, penalty {r['penalty']:.3g})")
    return species_toml(name or obj.name, result.best, header)



def format_report(result: TuneResult) -> str:
    """The best candidate: its parameters and each target's value, range and penalty, as text."""
    k = result.best_index
    lines = [f"best of {len(result.params)} candidates: score {result.scores[k]:.4g}"]
    lines += [f"  {p} = {v:g}" for p, v in result.params[k].items()]
    head = f"  {'target':<40} {'value':>9} {'min':>8} {'max':>8} {'penalty':>8}"
    lines += [head, "  " + "-" * (len(head) - 2)]
    for r in result.report(k):
        lo, hi = ("-" if r[b] is None else f"{r[b]:g}" for b in ("min", "max"))
        lines.append(f"  {r['target']:<40} {r['value']:>9.4g} {lo:>8} {hi:>8} {r['penalty']:>8.3g}")
    return "\n".join(lines)
