"""Objective files of :mod:`warpfly.tune`: what a search flies (the base species, its settings, the parameter
ranges) and what it aims for (the targets), validated before any work starts.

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
from dataclasses import dataclass
from importlib import resources
from pathlib import Path
from typing import Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .coefficients import PRESETS as COEFFICIENT_PRESETS
from .coefficients import DEFAULT as DEFAULT_COEFFICIENTS
from .course import SAMPLE_HZ
from .errors import ConfigError
from .experiments import DEFAULT_PROTOCOL
from .species import PRESETS, Shape, Species, format_validation_error, parse_species

__all__ = ["ALONE_FLIGHTS", "TABLE1_FLIGHTS", "Objective", "Target", "harnesses", "load_objective", "set_params",
           "shipped_objectives", "with_search"]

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
        return per * len(harnesses(self.flights, self.search.table1_protocol))


SHAPE_FIELDS = tuple(Shape.model_fields)
NUMERIC_SPECIES_FIELDS = tuple(k for k, f in Species.model_fields.items() if f.annotation in (float, int))


def set_params(base: Species, params: dict[str, float]) -> Species:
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
                set_params(base, {k: v})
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



def harnesses(flights: list[str], protocol: str) -> dict[str, list[str]]:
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

