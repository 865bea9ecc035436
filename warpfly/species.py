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


VALUE_CHARS = 60  # an error line quotes at most this much of a value (never a whole table)


def did_you_mean(word, choices, quote: bool = False) -> str:
    """' (did you mean behaviour?)' for the choice closest to ``word`` (difflib; case aside), or ''."""
    import difflib

    names = [str(c) for c in choices]
    if not isinstance(word, str) or not names:
        return ""
    lower = {n.lower(): n for n in names}
    best = lower.get(word.lower()) or next(iter(difflib.get_close_matches(word.lower(), list(lower), n=1,
                                                                           cutoff=0.6)), None)
    if best is None:
        return ""
    best = lower.get(best, best)
    return f" (did you mean {best!r}?)" if quote else f" (did you mean {best}?)"


def short_value(value) -> str:
    """A value for an error line: a table is 'a table', anything else its repr cut to VALUE_CHARS characters."""
    if isinstance(value, dict):
        return "a table"
    text = repr(value)
    return text if len(text) <= VALUE_CHARS else text[:VALUE_CHARS - 3] + "..."


def _unwrap(kind):
    """The type inside Annotated[...] and Optional[...] (X | None)."""
    import types
    import typing

    while True:
        origin = typing.get_origin(kind)
        if origin is typing.Annotated:
            kind = typing.get_args(kind)[0]
        elif origin in (typing.Union, types.UnionType):
            args = [a for a in typing.get_args(kind) if a is not type(None)]
            if len(args) != 1:
                return kind
            kind = args[0]
        else:
            return kind


def type_at(model, loc) -> object | None:
    """The annotation of the field at pydantic's error location ``loc`` under ``model`` (a BaseModel class):
    through nested models, list items and dict values; None where it cannot tell."""
    import typing

    kind = model
    for key in loc:
        kind = _unwrap(kind)
        origin = typing.get_origin(kind)
        if isinstance(kind, type) and issubclass(kind, BaseModel):
            info = kind.model_fields.get(key) if isinstance(key, str) else None
            if info is None:
                return None
            kind = info.annotation
        elif origin is list and isinstance(key, int):
            kind = typing.get_args(kind)[0]
        elif origin is dict:
            kind = typing.get_args(kind)[1]
        else:
            return None
    return _unwrap(kind)


def _fields_of(kind) -> list[str]:
    return list(kind.model_fields) if isinstance(kind, type) and issubclass(kind, BaseModel) else []


def home_of(name: str, model, path: str = "") -> str | None:
    """The dotted path of the table under ``model`` that has a field ``name`` (the first, breadth first), or
    None: where a field put in the wrong table belongs."""
    queue = [(model, path)]
    while queue:
        kind, at = queue.pop(0)
        for key, info in _unwrap(kind).model_fields.items():
            if key == name and at:
                return at
            sub = _unwrap(info.annotation)
            if isinstance(sub, type) and issubclass(sub, BaseModel):
                queue.append((sub, f"{at}.{key}" if at else key))
    return None


def format_validation_error(err: ValidationError, where: str, model=None) -> str:
    """Turns a pydantic error into lines that name the file, the field path and the bad value (at most
    VALUE_CHARS of it, a table never), with a "did you mean" for an unknown field or table and for a value not
    among a field's choices. ``model``: the BaseModel class validated (for the names an unknown field could have
    meant, and the table a field put in the wrong one belongs in); without it only a choice's suggestion is
    made. Unknown fields come first; the missing fields of a table are one line (not those an unknown field's
    suggestion names: the typo is the error)."""
    import re
    import typing

    first, lines, missing, meant = [], [], {}, set()
    for e in err.errors():
        loc = ".".join(str(p) for p in e["loc"]) or "(top level)"
        msg = e["msg"].removeprefix("Value error, ")
        value = e.get("input")
        ctx = e.get("ctx") or {}
        if e["type"] == "missing":
            missing.setdefault(tuple(e["loc"][:-1]), []).append(str(e["loc"][-1]))
        elif e["type"] == "extra_forbidden":
            parent = type_at(model, e["loc"][:-1]) if model is not None else None
            key = str(e["loc"][-1])
            hint = did_you_mean(key, _fields_of(parent))
            if hint:
                meant.add((tuple(e["loc"][:-1]), hint.removeprefix(" (did you mean ").removesuffix("?)")))
            elif model is not None:
                home = home_of(key, model)
                if home is not None:
                    hint = f" (it belongs in [{home}])"
            if isinstance(value, dict):
                hint = re.sub(r"did you mean (\S+)\?", r"did you mean [\1]?", hint)
                first.append(f"{where}: [{loc}]: unknown table{hint}")
            else:
                first.append(f"{where}: {loc} = {short_value(value)}: unknown field{hint}")
        elif e["type"] == "value_error":
            lines.append(f"{where}: {loc}: {msg}" if loc != "(top level)" else f"{where}: {msg}")
        elif e["type"] in ("literal_error", "enum"):
            kind = type_at(model, e["loc"]) if model is not None else None
            if typing.get_origin(kind) is typing.Literal:
                choices = list(typing.get_args(kind))
            else:
                choices = re.findall(r"'([^']*)'", ctx.get("expected", ""))
            expected = ctx.get("expected") or ", ".join(map(repr, choices))
            lines.append(f"{where}: {loc} = {short_value(value)}: must be one of {expected}"
                         f"{did_you_mean(value, choices, quote=True)}")
        elif e["type"] in ("model_type", "dict_type", "model_attributes_type"):
            lines.append(f"{where}: {loc} = {short_value(value)}: must be a table ([{loc}] or {loc} = {{ ... }})")
        elif e["type"] == "list_type" and isinstance(value, dict):
            lines.append(f"{where}: {loc} = a table: must be a list (of tables: [[{loc}]])")
        else:
            lines.append(f"{where}: {loc} = {short_value(value)}: {msg}")
    for parent, names in missing.items():
        names = [n for n in names if (parent, n) not in meant]
        if not names:
            continue
        at = ".".join(map(str, parent + (names[0],)))
        rest = names[1:]
        more = "" if not rest else (f" (also missing: {', '.join(rest[:3])}"
                                    + (f" and {len(rest) - 3} more)" if len(rest) > 3 else ")"))
        lines.append(f"{where}: {at}: missing field{more}")
    return "\n".join(first + lines)


def parse_species(name: str, data: dict, where: str = "species") -> Species:
    """Validates one species table; raises :class:`ConfigError` naming ``where.name.field`` and the value."""
    try:
        return Species.model_validate(data)
    except ValidationError as err:
        raise ConfigError(format_validation_error(err, f"{where}.{name}", Species)) from None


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
