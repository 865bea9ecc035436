"""The model: what does not change during a simulation (Newton's ``Model``).

The species table (Table 2 presets or the scene's own, packed into radians), which species each butterfly
flies, the lift/drag characteristic functions (kernels/aero.py) and the time step. Built once; the stepper and
the behaviours only read it.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence

import numpy as np
import warp as wp

from ..coefficients import CoefficientModel, get_coefficients
from ..errors import ConfigError
from ..kernels.types import DT, LiftDrag, PitchModel, SpeciesParams
from ..runtime import resolve_device
from ..species import Species


def _two_pi(f: float) -> float:
    return 2.0 * math.pi * f


def _or(default: float):
    return lambda v: v if v is not None else default


# Every field of kernels.types.SpeciesParams, declared once: the Species attribute(s) it comes from ("shape." for
# the beat shape) and the conversion into the kernels' units (degrees -> radians at this one place).
# pack_species is this table applied; tests/test_species.py checks that every struct field has one entry and
# every Species field reaches the kernels or is named in NOT_PACKED.
SPECIES_PARAMS: dict[str, tuple[tuple[str, ...], Callable]] = {
    "mass": (("mass_g",), float),
    "wing_area": (("wing_area_cm2",), float),
    "wing_length": (("wing_length_cm",), float),
    "k_p": (("k_p",), float),
    "pitch_up": (("pitch_up_deg",), math.radians),
    "pitch_down": (("pitch_down_deg",), math.radians),
    "k_offset": (("k_offset",), float),
    "turn_rate": (("turn_rate_deg_s",), math.radians),
    "phi_max": (("phi_max_deg",), math.radians),
    "flap_max_up": (("flap_max_up_deg",), math.radians),
    "flap_max_down": (("flap_max_down_deg",), math.radians),
    "flap_min_up": (("flap_min_up_deg",), math.radians),
    "flap_min_down": (("flap_min_down_deg",), math.radians),
    "feather_up": (("feather_up_deg",), math.radians),
    "feather_down": (("feather_down_deg",), math.radians),
    "freq_max": (("freq_max_hz",), float),
    "freq_min": (("freq_min_hz",), float),
    "can_glide": (("can_glide",), int),
    "glide_upper": (("glide_speed_upper_cm_s",), _or(0.0)),
    "glide_lower": (("glide_speed_lower_cm_s",), _or(0.0)),
    "can_dive": (("can_dive",), int),
    "psi_up": (("psi_up_deg",), math.radians),
    "psi_down": (("psi_down_deg",), math.radians),
    "psi_drop": (("psi_drop_deg",), lambda v: math.radians(v if v is not None else -90.0)),
    "downstroke_fraction": (("shape.downstroke_fraction",), float),
    "flap_cycloid": (("shape.flap_cycloid",), float),
    "feather_lead": (("shape.feather_lead",), float),
    "feather_sharpness": (("shape.feather_sharpness",), float),
    "pitch_lag": (("shape.pitch_lag",), float),
    "offset_rate": (("shape.offset_rate_deg_s",), math.radians),
    "pitch_dynamic": (("shape.pitch_model",), lambda m: int(PitchModel[m.upper()])),
    "pitch_stiffness": (("shape.pitch_frequency_hz",), lambda f: _two_pi(f) * _two_pi(f)),  # omega_n^2
    "pitch_damping_rate": (("shape.pitch_damping", "shape.pitch_frequency_hz"),
                           lambda zeta, f: 2.0 * zeta * _two_pi(f)),  # 2 zeta omega_n from the ratio zeta
    "pitch_arm": (("shape.pitch_arm_cm",), float),
    "pitch_inv_inertia": (("mass_g", "shape.pitch_gyration_cm"), lambda m, r: 1.0 / (m * r**2)),
}
# Species fields that do not reach the flight kernel: descriptions, and what the behaviours and the renderer read
NOT_PACKED = ("common_name", "flight_type", "cp_radius_cm", "shape")


def _source(sp: Species, path: str):
    v = sp
    for part in path.split("."):
        v = getattr(v, part)
    return v


def pack_species(sp: Species) -> SpeciesParams:
    """Table 2 fields in degrees -> the kernels' radians struct, by :data:`SPECIES_PARAMS`."""
    p = SpeciesParams()
    for field, (sources, convert) in SPECIES_PARAMS.items():
        setattr(p, field, convert(*(_source(sp, s) for s in sources)))
    return p


def pack_lift_drag(coefficients: CoefficientModel, device) -> LiftDrag:
    """A lift/drag model as the kernels take it: its kind, its C_l / C_d tables on alpha = 0..90 deg (float32)
    and the Wang 2004 form's numbers read back from them (2 C_l(45 deg), C_d(0), C_d(90 deg) - C_d(0); float32
    arithmetic, as the kernel would do it)."""
    cl = coefficients.cl_table.astype(np.float32)
    cd = coefficients.cd_table.astype(np.float32)
    ld = LiftDrag()
    ld.kind = int(coefficients.kind)
    ld.cl = wp.array(cl, dtype=float, device=device)
    ld.cd = wp.array(cd, dtype=float, device=device)
    ld.wang = wp.vec3(np.float32(2.0) * cl[45], cd[0], cd[-1] - cd[0])
    return ld


def per_butterfly(x, n: int, name: str, dtype=np.float64) -> np.ndarray:
    """A scalar or one value per butterfly -> shape (n,)."""
    a = np.asarray(x, dtype=dtype)
    if a.ndim == 0:
        a = np.full(n, a, dtype=dtype)
    if a.shape != (n,):
        raise ConfigError(f"{name}: expected {n} values, got shape {a.shape}")
    return a


class Model:
    """The species of a swarm and its lift/drag model, on one device.

    Args:
        species: the species table; butterfly i flies ``species[species_id[i]]``.
        species_id: index into ``species`` per butterfly, shape (N,).
        coefficients: lift/drag preset name or table (see :mod:`warpfly.coefficients`).
        device: 'cpu' or 'cuda[:N]'.

    Attributes:
        n: number of butterflies.
        species_params: wp.array(SpeciesParams), one per species (radians, CGS); ``packed`` their host copies.
        species_id: wp.array(int), shape (N,); ``species_id_np`` its host copy.
        lift_drag: the :class:`LiftDrag` the flight kernel evaluates (:func:`pack_lift_drag`).
        dt: the paper's time step [s].
        pitch_kind: the :class:`PitchModel` of every butterfly's species, None where the swarm has both.
    """

    def __init__(self, species: Sequence[Species], species_id, *, coefficients: str | dict | CoefficientModel | None = None,
                 device: str | None = "cpu", species_names: Sequence[str] | None = None):
        self.device = resolve_device(device)
        self.species = list(species)
        self.species_names = list(species_names) if species_names is not None else None  # e.g. the scene's
        sid = per_butterfly(species_id, np.asarray(species_id).size, "species_id", np.int32)
        self.n = int(sid.size)
        if self.n == 0:
            raise ConfigError("a swarm needs at least one butterfly")
        if sid.min() < 0 or sid.max() >= len(self.species):
            raise ConfigError(f"species_id: values must lie in 0..{len(self.species) - 1}")
        self.species_id_np = sid
        self.coefficients = get_coefficients(coefficients)
        self.dt = DT
        dev = self.device
        self.packed = [pack_species(s) for s in self.species]
        self.species_params = wp.array(self.packed, dtype=SpeciesParams, device=dev)
        self.species_id = wp.array(sid, dtype=int, device=dev)
        self.lift_drag = pack_lift_drag(self.coefficients, dev)
        used = {PitchModel[self.species[k].shape.pitch_model.upper()] for k in np.unique(sid)}
        self.pitch_kind: PitchModel | None = used.pop() if len(used) == 1 else None  # None: the swarm mixes both

    def column(self, f) -> np.ndarray:
        """``f(species)`` for every butterfly, float32, shape (N,)."""
        table = np.array([f(s) for s in self.species], dtype=np.float32)
        return table[self.species_id_np]

    def param(self, field: str) -> np.ndarray:
        """The kernels' value of a :class:`SpeciesParams` field (radians, CGS: :data:`SPECIES_PARAMS`) for every
        butterfly, float32, shape (N,)."""
        table = np.array([getattr(p, field) for p in self.packed], dtype=np.float32)
        return table[self.species_id_np]

    def species_name(self, k: int) -> str:
        """Species k's name: as given (a scene's name for it), else its common name, else 'species k'."""
        if self.species_names is not None:
            return self.species_names[k]
        return self.species[k].common_name or f"species {k}"
