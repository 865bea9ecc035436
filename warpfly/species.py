"""Species presets (the paper's Table 2) and user-defined species.

The one source of truth for every per-species parameter is ``warpfly/presets/species.toml``; this module
validates it (and user species from scene files, by the same fields) and turns it into the packed
:class:`warpfly.kernels.types.SpeciesParams` structs the kernels read, converting degrees to radians.
"""

from __future__ import annotations

import enum
import tomllib
from importlib import resources
from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, ValidationError, model_validator

from .errors import ConfigError


class FlightType(enum.IntEnum):
    """The paper's three flight types (section 2)."""

    FLUTTERING = 0
    GLIDING = 1
    DARTING = 2


class Shape(BaseModel):
    """Shape parameters of warpfly's wing-motion functions (see :mod:`warpfly.kernels.kinematics`).

    These are not in the paper (its Fig. 9 curves are missing); they are calibrated.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    downstroke_fraction: float = Field(0.5, gt=0.05, lt=0.95, description="share of the beat period spent in the downstroke [-]")
    flap_cycloid: float = Field(0.0, ge=0.0, le=1.0, description="flapping easing: 0 cosine, 1 cycloid [-]")
    feather_lead: float = Field(0.0, ge=-0.5, le=0.5, description="phase lead of feathering over the flapping velocity [periods]")
    feather_sharpness: float = Field(1.0, ge=0.2, le=3.0, description="exponent of the feathering curve: < 1 gives plateaus [-]")
    pitch_lag: float = Field(0.0, ge=-0.5, le=0.5, description="phase of the lowest body pitch after the top of the stroke [periods]")
    offset_rate_deg_s: float = Field(180.0, gt=0, le=36000, description="slew rate of the offset angle, so the body never snaps [deg/s]")
    pitch_model: Literal["prescribed", "dynamic"] = Field(
        "prescribed", description="body pitch: prescribed, the paper's (offset + pitching function, every force at the "
        "centre of mass), or dynamic, beyond the paper (driven by the wings' moment)")
    pitch_frequency_hz: float = Field(20.0, gt=0, le=500, description="dynamic pitch (beyond the paper): natural frequency of the drive [Hz]")
    pitch_damping: float = Field(1.0, ge=0, le=20, description="dynamic pitch (beyond the paper): damping ratio of the drive [-]")
    pitch_arm_cm: float = Field(0.0, ge=-5, le=5, description="dynamic pitch (beyond the paper): wings' force point ahead of the centre of mass [cm]")
    pitch_gyration_cm: float = Field(1.0, gt=0, le=10, description="dynamic pitch (beyond the paper): radius of gyration about the pitch axis [cm]")


class Species(BaseModel):
    """One species' parameters, Table 2 fields, degrees and CGS units as named."""

    model_config = ConfigDict(extra="forbid", frozen=True, strict=True, allow_inf_nan=False)

    common_name: str = ""
    flight_type: Literal["fluttering", "gliding", "darting"]
    mass_g: float = Field(gt=0, le=1000, description="body mass [g]")
    wing_area_cm2: float = Field(gt=0, le=10000, description="area of one wing [cm^2]")
    wing_length_cm: float = Field(gt=0, le=100, description="wing length, root to tip [cm]")
    k_p: float = Field(gt=0, le=2.0, description="wing shape coefficient: representative point at k_p * l [-]")
    pitch_up_deg: float = Field(ge=-90, le=90)
    pitch_down_deg: float = Field(ge=-90, le=90)
    k_offset: float = Field(ge=0, le=1, description="offset coefficient (eq. 12-14) [-]")
    turn_rate_deg_s: float = Field(gt=0, le=36000, description="turning rate [deg/s] (Table 2 prints 'rps')")
    phi_max_deg: float = Field(gt=0, le=180, description="turn / sharp-turn threshold [deg]")
    flap_max_up_deg: float = Field(ge=-90, le=90)
    flap_max_down_deg: float = Field(ge=-90, le=90)
    flap_min_up_deg: float = Field(ge=-90, le=90)
    flap_min_down_deg: float = Field(ge=-90, le=90)
    feather_up_deg: float = Field(ge=-90, le=90)
    feather_down_deg: float = Field(ge=-90, le=90)
    freq_max_hz: float = Field(gt=0, le=200)
    freq_min_hz: float = Field(gt=0, le=200)
    glide_speed_upper_cm_s: float | None = Field(None, gt=0, le=5000)
    glide_speed_lower_cm_s: float | None = Field(None, gt=0, le=5000)
    cp_radius_cm: float = Field(gt=0, le=10000, description="default control point radius [cm]")
    psi_up_deg: float = Field(ge=-90, le=90)
    psi_down_deg: float = Field(ge=-90, le=90)
    psi_drop_deg: float | None = Field(None, ge=-90, le=90)
    shape: Shape = Shape()

    @model_validator(mode="after")
    def _check_relations(self) -> "Species":
        def bad(field: str, value, why: str):
            raise ValueError(f"{field} = {value!r}: {why}")

        if self.freq_min_hz > self.freq_max_hz:
            bad("freq_min_hz", self.freq_min_hz, f"must not exceed freq_max_hz = {self.freq_max_hz}")
        for kind in ("max", "min"):
            up, down = getattr(self, f"flap_{kind}_up_deg"), getattr(self, f"flap_{kind}_down_deg")
            if down >= up:
                bad(f"flap_{kind}_down_deg", down, f"must be below flap_{kind}_up_deg = {up}")
        if self.flap_min_up_deg > self.flap_max_up_deg:
            bad("flap_min_up_deg", self.flap_min_up_deg, f"must not exceed flap_max_up_deg = {self.flap_max_up_deg}")
        if self.flap_min_down_deg < self.flap_max_down_deg:
            bad("flap_min_down_deg", self.flap_min_down_deg, f"must not be below flap_max_down_deg = {self.flap_max_down_deg}")
        if self.pitch_down_deg > self.pitch_up_deg:
            bad("pitch_down_deg", self.pitch_down_deg, f"must not exceed pitch_up_deg = {self.pitch_up_deg}")
        if self.psi_down_deg >= self.psi_up_deg:
            bad("psi_down_deg", self.psi_down_deg, f"must be below psi_up_deg = {self.psi_up_deg}")
        if self.psi_drop_deg is not None and self.psi_drop_deg >= self.psi_down_deg:
            bad("psi_drop_deg", self.psi_drop_deg, f"must be below psi_down_deg = {self.psi_down_deg}")
        gliding = self.flight_type == "gliding"
        hi, lo = self.glide_speed_upper_cm_s, self.glide_speed_lower_cm_s
        if gliding and (hi is None or lo is None):
            bad("glide_speed_upper_cm_s", hi, "a gliding species needs glide_speed_upper_cm_s and glide_speed_lower_cm_s")
        if not gliding and (hi is not None or lo is not None):
            bad("glide_speed_upper_cm_s", hi, f"only gliding species glide (flight_type = {self.flight_type!r})")
        if gliding and lo >= hi:
            bad("glide_speed_lower_cm_s", lo, f"must be below glide_speed_upper_cm_s = {hi}")
        return self

    @property
    def flight_type_id(self) -> FlightType:
        return FlightType[self.flight_type.upper()]

    @property
    def can_glide(self) -> bool:
        return self.flight_type == "gliding"

    @property
    def can_dive(self) -> bool:
        return self.psi_drop_deg is not None


def format_validation_error(err: ValidationError, where: str) -> str:
    """Turns a pydantic error into lines that name the file, the field path and the bad value."""
    lines = []
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"].removeprefix("Value error, ")
        if e["type"] == "extra_forbidden":
            msg = "unknown field"
        if e["type"] == "missing":
            lines.append(f"{where}: {loc}: missing field")
        elif e["type"] == "value_error":
            lines.append(f"{where}: {loc}: {msg}" if loc != "(top level)" else f"{where}: {msg}")
        else:
            lines.append(f"{where}: {loc} = {e.get('input')!r}: {msg}")
    return "\n".join(lines)


def parse_species(name: str, data: dict, where: str = "species") -> Species:
    """Validates one species table; raises :class:`ConfigError` naming ``where.name.field`` and the value."""
    try:
        return Species.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, f"{where}.{name}")) from None


def _load_presets() -> dict[str, Species]:
    text = resources.files("warpfly.presets").joinpath("species.toml").read_text(encoding="utf-8")
    table = tomllib.loads(text)["species"]
    return {name: parse_species(name, data, "presets/species.toml: species") for name, data in table.items()}


PRESETS: dict[str, Species] = _load_presets()
"""The paper's Table 2, by name: ``ageha``, ``monshiro``, ``ruri_tateha``, ``ichimonji_seseri``."""


def with_shape(sp: Species, **shape) -> Species:
    """A variant of ``sp`` with some shape parameters changed (validated)."""
    return sp.model_copy(update={"shape": Shape(**(sp.shape.model_dump() | shape))})


def with_angles(sp: Species, feather=None, pitch=None) -> Species:
    """A variant with other feathering / pitching angles (up, down) [deg]; (0, 0) = none (Table 1)."""
    upd = {}
    if feather is not None:
        upd |= {"feather_up_deg": feather[0], "feather_down_deg": feather[1]}
    if pitch is not None:
        upd |= {"pitch_up_deg": pitch[0], "pitch_down_deg": pitch[1]}
    return sp.model_copy(update=upd)


def get_species(name: str, custom: dict[str, Species] | None = None) -> Species:
    """Looks a species up by name among user species (first) and the presets."""
    if custom and name in custom:
        return custom[name]
    if name in PRESETS:
        return PRESETS[name]
    known = sorted(set(PRESETS) | set(custom or {}))
    raise ConfigError(f"unknown species {name!r}; known species: {', '.join(known)}")
