"""Automatic parameter tuning, the paper's future work (section 6): an objective file -> thousands of candidate
parameter sets flown as one batch -> the best written as a species TOML.

Each candidate is a variant of one species. Every flight an objective names (the straight course, the Table 1
rows, the claims' flights of the species alone at its level-flight command, Fig. 14's and Fig. 15's courses)
flies all candidates at once, one Warp launch per 1/600 s sample
(:mod:`warpfly.course`, :mod:`warpfly.experiments`), on the CPU or a GPU. Round 1 samples the parameter ranges
uniformly; each later round samples around the best of the rounds before (a cross-entropy search). The score of a
candidate is the sum over targets of ``weight * (miss / scale)^2``, ``miss`` the distance of the measured value
from the target's [min, max] range (0 inside it).

An objective file (TOML)::

    [search]
    species = "ageha"            # a Table 2 preset, or a species TOML file with one [species.NAME] table
    coefficients = "wang2004_re1000"  # the lift/drag preset the candidates fly with (warpfly.coefficients)
    candidates = 2000            # per round
    rounds = 2
    seconds = 20.0               # simulated time of every flight [s]
    seed = 0
    table1_protocol = "fixed"    # how the table1.* flights fly (warpfly.experiments.TABLE1_PROTOCOLS)

    [parameters]                 # name = [low, high]: shape parameters or numeric Table 2 fields
    downstroke_fraction = [0.3, 0.45]

    [[target]]                   # one table per requirement
    flight = "table1.C"          # straight | table1.A..D | alone.flapping | alone.pitching | alone.feathering |
                                 # alone.all | fig14 | fig15
    measure = "speed"            # see MEASURES
    at_s = 10.0                  # speed: when [s]; the other measures: from_s, the start of their window [s]
    min = 306.0                  # min and/or max
    max = 414.0
    weight = 1.0
    minus = "table1.C"           # optional: this flight's value minus the same measure of another flight

The shipped objective files (``warpfly/presets/objectives/``) produced the shipped shape parameters.
"""

from __future__ import annotations

import math
import tomllib
from dataclasses import dataclass, field
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .coefficients import PRESETS as COEFFICIENT_PRESETS
from .coefficients import DEFAULT as DEFAULT_COEFFICIENTS
from .course import SAMPLE_HZ, CourseRun
from .errors import ConfigError
from .experiments import DEFAULT_PROTOCOL
from .kernels.types import Mode
from .species import PRESETS, Shape, Species, format_validation_error, parse_species, with_angles, with_shape

__all__ = ["SHAPE_RANGES", "Objective", "TuneResult", "load_objective", "random_shapes", "run", "shipped_objectives",
           "species_toml", "with_angles", "with_shape"]

SHAPE_RANGES = {
    "downstroke_fraction": (0.25, 0.7),
    "flap_cycloid": (0.0, 1.0),
    "feather_lead": (-0.15, 0.25),
    "feather_sharpness": (0.3, 1.0),
    "pitch_lag": (-0.5, 0.5),
}
"""Ranges of the wing-motion shape parameters (kernels/kinematics.py) that random_shapes draws from."""

TABLE1_FLIGHTS = ("table1.A", "table1.B", "table1.C", "table1.D")
ALONE_FLIGHTS = ("alone.flapping", "alone.pitching", "alone.feathering", "alone.all")
"""The claims' flights (warpfly.experiments.claims): the species at its own level-flight command, controller off,
with only flapping, flapping + its Table 2 pitching, flapping + its Table 2 feathering, or all three."""
FLIGHTS = ("straight", *TABLE1_FLIGHTS, *ALONE_FLIGHTS, "fig14", "fig15")
MEASURES = {
    "speed": "forward speed along +x over the 0.2 s before at_s [cm/s]",
    "mean_speed": "mean forward speed from from_s to the end [cm/s]",
    "height_change": "height at the end minus at the start [cm]",
    "height_excursion": "largest distance from the start height after from_s [cm]",
    "mean_pitch": "body pitch averaged from from_s to the end [deg] (+ = head up)",
    "mean_offset": "offset angle (eq. 12-14) averaged from from_s to the end [deg]",
    "bobbing": "RMS vertical oscillation within the beat after from_s [cm]",
    "wing_body_correlation": "correlation of the flapping angle with the height after from_s (< 0: body opposite to wings)",
    "glide_share": "share of the time in glide mode after from_s [-]",
    "dives": "separate dives [-]",
    "points_passed": "control points reached [-]",
    "retries": "approaches to a control point that missed it (fig15) [-]",
    "completion_time": "time to reach all eight control points (fig15; not completed: twice the flight's seconds) [s]",
}
FIG15_ONLY = ("retries", "completion_time")


def random_shapes(n: int, seed: int, ranges=SHAPE_RANGES) -> list[dict]:
    """n parameter sets drawn uniformly from ``ranges`` (name -> (low, high))."""
    rng = np.random.default_rng(seed)
    return [{k: float(rng.uniform(*r)) for k, r in ranges.items()} for _ in range(n)]


# ---------------------------------------------------------------------- the objective file
class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class Search(_Strict):
    species: str = "ageha"
    coefficients: str = DEFAULT_COEFFICIENTS
    candidates: int = Field(1000, ge=2, le=1_000_000)
    rounds: int = Field(1, ge=1, le=20)
    elite: float = Field(0.05, gt=0, le=0.5, description="share of the best that the next round samples around")
    seconds: float = Field(20.0, gt=0, le=600)
    seed: int = 0
    table1_protocol: Literal["controlled", "fixed"] = DEFAULT_PROTOCOL


class Target(_Strict):
    flight: Literal[FLIGHTS]  # type: ignore[valid-type]
    measure: Literal[tuple(MEASURES)]  # type: ignore[valid-type]
    at_s: float | None = Field(None, gt=0)
    from_s: float = Field(0.0, ge=0)
    min: float | None = None
    max: float | None = None
    scale: float | None = Field(None, gt=0)
    weight: float = Field(1.0, ge=0)
    minus: Literal[FLIGHTS] | None = None  # type: ignore[valid-type]
    name: str = ""

    @model_validator(mode="after")
    def _check(self) -> "Target":
        for name in ("min", "max", "at_s", "from_s", "scale", "weight"):
            v = getattr(self, name)
            if v is not None and not math.isfinite(v):
                raise ValueError(f"{name} = {v}: not a finite number")
        if self.min is None and self.max is None:
            raise ValueError("a target needs min, max or both")
        if self.min is not None and self.max is not None and self.min > self.max:
            raise ValueError(f"min = {self.min} must not exceed max = {self.max}")
        if self.measure == "speed" and self.at_s is None:
            raise ValueError("measure 'speed' needs at_s, the time of the measurement [s]")
        if self.measure in FIG15_ONLY and self.flight != "fig15":
            raise ValueError(f"measure {self.measure!r} exists only for flight 'fig15', not {self.flight!r}")
        return self

    @property
    def label(self) -> str:
        if self.name:
            return self.name
        what = f"{self.flight} {self.measure}" + (f" @{self.at_s:g} s" if self.at_s is not None else "")
        return what + (f" - {self.minus}" if self.minus else "")

    def tolerance(self) -> float:
        """The miss that costs ``weight``: ``scale``, else half the range, else 10 % of the bound (at least 1)."""
        if self.scale is not None:
            return self.scale
        if self.min is not None and self.max is not None and self.max > self.min:
            return 0.5 * (self.max - self.min)
        bound = self.min if self.min is not None else self.max
        return max(0.1 * abs(bound), 1.0)

    def miss(self, value: np.ndarray) -> np.ndarray:
        lo = -np.inf if self.min is None else self.min
        hi = np.inf if self.max is None else self.max
        return np.where(value < lo, lo - value, np.where(value > hi, value - hi, 0.0))


class ObjectiveFile(_Strict):
    search: Search = Search()
    parameters: dict[str, tuple[float, float]]
    target: list[Target] = Field(min_length=1)


@dataclass
class Objective:
    """A validated objective: the base species, the search settings, the parameter ranges and the targets."""

    where: str
    base: Species
    name: str
    search: Search
    ranges: dict[str, tuple[float, float]]
    targets: list[Target]

    @property
    def flights(self) -> list[str]:
        used = {t.flight for t in self.targets} | {t.minus for t in self.targets if t.minus}
        return [f for f in FLIGHTS if f in used]

    def samples(self) -> int:
        """Samples (launches) of one round, for a progress bar."""
        per = int(round(self.search.seconds * SAMPLE_HZ))
        return per * len(_harnesses(self.flights, self.search.table1_protocol))


SHAPE_FIELDS = tuple(Shape.model_fields)
NUMERIC_SPECIES_FIELDS = tuple(k for k, f in Species.model_fields.items() if f.annotation in (float, int))


def _set_params(base: Species, params: dict[str, float]) -> Species:
    """``base`` with the named parameters set (shape parameters into its shape); raises ValidationError."""
    shape = {k: v for k, v in params.items() if k in SHAPE_FIELDS}
    top = {k: v for k, v in params.items() if k not in SHAPE_FIELDS}
    data = base.model_dump() | top
    data["shape"] = base.shape.model_dump() | shape
    return Species.model_validate(data)


def _load_base(spec: str, where: str, root: Path) -> tuple[str, Species]:
    if spec in PRESETS:
        return spec, PRESETS[spec]
    p = Path(spec)
    if not p.is_absolute():
        p = root / p
    if not p.is_file():
        raise ConfigError(f"{where}: search.species = {spec!r}: neither a preset ({', '.join(PRESETS)}) nor a file")
    try:
        table = tomllib.loads(p.read_text(encoding="utf-8")).get("species", {})
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: search.species = {spec!r}: not valid TOML: {err}") from None
    if len(table) != 1:
        raise ConfigError(f"{where}: search.species = {spec!r}: expected one [species.NAME] table, found {len(table)}")
    name, data = next(iter(table.items()))
    return name, parse_species(name, data, f"{p}: species")


def load_objective(path_or_name: str | Path) -> Objective:
    """Reads and validates an objective file (or a shipped objective by name) before any work starts; every error
    is a :class:`ConfigError` naming the file, the field and the value."""
    p = Path(path_or_name)
    shipped = resources.files("warpfly.presets").joinpath("objectives")
    if p.suffix != ".toml" and shipped.joinpath(f"{p.name}.toml").is_file():
        text, where, root = shipped.joinpath(f"{p.name}.toml").read_text(encoding="utf-8"), f"{p.name}.toml", Path(".")
    elif p.is_file():
        text, where, root = p.read_text(encoding="utf-8"), str(p), p.parent
    else:
        raise ConfigError(f"objective {str(path_or_name)!r}: no such file, and not a shipped objective "
                          f"({', '.join(shipped_objectives())})")
    try:
        data = tomllib.loads(text)
    except tomllib.TOMLDecodeError as err:
        raise ConfigError(f"{where}: not valid TOML: {err}") from None
    try:
        f = ObjectiveFile.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, where)) from None
    name, base = _load_base(f.search.species, where, root)
    if f.search.coefficients not in COEFFICIENT_PRESETS:
        raise ConfigError(f"{where}: search.coefficients = {f.search.coefficients!r}: unknown preset; known: "
                          f"{', '.join(sorted(COEFFICIENT_PRESETS))}")
    if not f.parameters:
        raise ConfigError(f"{where}: parameters: name at least one parameter to search")
    for k, (lo, hi) in f.parameters.items():
        if k not in SHAPE_FIELDS and k not in NUMERIC_SPECIES_FIELDS:
            raise ConfigError(f"{where}: parameters.{k}: unknown parameter; searchable: "
                              f"{', '.join(SHAPE_FIELDS + NUMERIC_SPECIES_FIELDS)}")
        if not (math.isfinite(lo) and math.isfinite(hi)) or lo >= hi:
            raise ConfigError(f"{where}: parameters.{k} = [{lo}, {hi}]: the range must be finite and increasing")
        if round(lo, 4) >= round(hi, 4):  # (candidates fly rounded to 4 decimals: warpfly.tune.run)
            raise ConfigError(f"{where}: parameters.{k} = [{lo}, {hi}]: narrower than the search's step of 0.0001 "
                              "(candidates are rounded to 4 decimals)")
        for v in (round(lo, 4), round(hi, 4)):
            try:
                _set_params(base, {k: v})
            except ValidationError as err:
                msg = format_validation_error(err, "").split(": ", 2)[-1]
                raise ConfigError(f"{where}: parameters.{k} = [{lo}, {hi}]: {v} is not allowed ({msg})") from None
    for i, t in enumerate(f.target):
        for s in (t.at_s, t.from_s):
            if s is not None and s > f.search.seconds:
                raise ConfigError(f"{where}: target.{i}: time {s} s lies beyond search.seconds = {f.search.seconds}")
    return Objective(where, base, name, f.search, dict(f.parameters), list(f.target))


def shipped_objectives() -> list[str]:
    d = resources.files("warpfly.presets").joinpath("objectives")
    return sorted(x.name.removesuffix(".toml") for x in d.iterdir() if x.name.endswith(".toml"))


# ---------------------------------------------------------------------- flying a batch
def _harnesses(flights: list[str], protocol: str) -> dict[str, list[str]]:
    """Which flights share one swarm: the controlled straight course (straight, and the Table 1 rows under the
    controlled protocol), the fixed-command flights (the Table 1 rows under the fixed protocol, the claims'),
    Fig. 14's course, Fig. 15's course."""
    table1 = [f for f in flights if f in TABLE1_FLIGHTS]
    alone = [f for f in flights if f in ALONE_FLIGHTS]
    out: dict[str, list[str]] = {}
    straight = (["straight"] if "straight" in flights else []) + (table1 if protocol == "controlled" else [])
    if straight:
        out["straight"] = straight
    fixed = (table1 if protocol == "fixed" else []) + alone
    if fixed:
        out["fixed"] = fixed
    for f in ("fig14", "fig15"):
        if f in flights:
            out[f] = [f]
    return out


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
    for harness, flights in _harnesses(objective.flights, s.table1_protocol).items():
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
        return _set_params(self.objective.base, self.params[self.best_index])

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
            variants.append(_set_params(objective.base, p))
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


def with_search(objective: Objective, **settings) -> Objective:
    """The objective with some search settings replaced (validated as in the file; e.g. from the command line)."""
    try:
        search = Search.model_validate(objective.search.model_dump() | settings)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, "options")) from None
    for t in objective.targets:
        for s in (t.at_s, t.from_s):
            if s is not None and s > search.seconds:
                raise ConfigError(f"--seconds = {search.seconds:g}: target {t.label!r} measures at {s:g} s")
    return Objective(objective.where, objective.base, objective.name, search, objective.ranges, objective.targets)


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
