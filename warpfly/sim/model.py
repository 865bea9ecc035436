"""The model: what does not change during a simulation (Newton's ``Model``).

The species table (Table 2 presets or the scene's own, packed into radians), which species each butterfly
flies, the lift/drag characteristic functions (kernels/aero.py) and the time step. Built once; the stepper and
the behaviours only read it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import warp as wp

from ..coefficients import CoefficientModel, get_coefficients
from ..errors import ConfigError
from ..kernels.types import DT, LiftDrag, PitchModel, SpeciesParams
from ..runtime import resolve_device
from ..species import Species


def pack_species(sp: Species) -> SpeciesParams:
    """Table 2 fields in degrees -> the kernels' radians struct."""
    r = math.radians
    p = SpeciesParams()
    p.mass = sp.mass_g
    p.wing_area = sp.wing_area_cm2
    p.wing_length = sp.wing_length_cm
    p.k_p = sp.k_p
    p.pitch_up = r(sp.pitch_up_deg)
    p.pitch_down = r(sp.pitch_down_deg)
    p.k_offset = sp.k_offset
    p.turn_rate = r(sp.turn_rate_deg_s)
    p.phi_max = r(sp.phi_max_deg)
    p.flap_max_up = r(sp.flap_max_up_deg)
    p.flap_max_down = r(sp.flap_max_down_deg)
    p.flap_min_up = r(sp.flap_min_up_deg)
    p.flap_min_down = r(sp.flap_min_down_deg)
    p.feather_up = r(sp.feather_up_deg)
    p.feather_down = r(sp.feather_down_deg)
    p.freq_max = sp.freq_max_hz
    p.freq_min = sp.freq_min_hz
    p.can_glide = int(sp.can_glide)
    p.glide_upper = sp.glide_speed_upper_cm_s or 0.0
    p.glide_lower = sp.glide_speed_lower_cm_s or 0.0
    p.can_dive = int(sp.can_dive)
    p.psi_up = r(sp.psi_up_deg)
    p.psi_down = r(sp.psi_down_deg)
    p.psi_drop = r(sp.psi_drop_deg if sp.psi_drop_deg is not None else -90.0)
    p.downstroke_fraction = sp.shape.downstroke_fraction
    p.flap_cycloid = sp.shape.flap_cycloid
    p.feather_lead = sp.shape.feather_lead
    p.feather_sharpness = sp.shape.feather_sharpness
    p.pitch_lag = sp.shape.pitch_lag
    p.offset_rate = r(sp.shape.offset_rate_deg_s)
    sh = sp.shape
    w_n = 2.0 * math.pi * sh.pitch_frequency_hz
    p.pitch_dynamic = int(PitchModel[sh.pitch_model.upper()])
    p.pitch_stiffness = w_n * w_n
    p.pitch_damping = 2.0 * sh.pitch_damping * w_n
    p.pitch_arm = sh.pitch_arm_cm
    p.pitch_inv_inertia = 1.0 / (sp.mass_g * sh.pitch_gyration_cm**2)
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
        species_params: wp.array(SpeciesParams), one per species (radians, CGS).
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
        self.species_params = wp.array([pack_species(s) for s in self.species], dtype=SpeciesParams, device=dev)
        self.species_id = wp.array(sid, dtype=int, device=dev)
        self.lift_drag = pack_lift_drag(self.coefficients, dev)
        used = {PitchModel[self.species[k].shape.pitch_model.upper()] for k in np.unique(sid)}
        self.pitch_kind: PitchModel | None = used.pop() if len(used) == 1 else None  # None: the swarm mixes both

    def column(self, f) -> np.ndarray:
        """``f(species)`` for every butterfly, float32, shape (N,)."""
        table = np.array([f(s) for s in self.species], dtype=np.float32)
        return table[self.species_id_np]

    def species_name(self, k: int) -> str:
        """Species k's name: as given (a scene's name for it), else its common name, else 'species k'."""
        if self.species_names is not None:
            return self.species_names[k]
        return self.species[k].common_name or f"species {k}"
