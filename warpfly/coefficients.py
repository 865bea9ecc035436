"""Lift and drag characteristic functions C_l(alpha), C_d(alpha) (the paper's Fig. 5; MODEL.md section 3).

Presets live in ``warpfly/presets/coefficients.toml``; a user table (alpha in degrees over 0..90, C_l, C_d) is
validated and resampled onto the kernels' 1-degree grid. Python-side evaluation (NumPy, float64) is here too,
for the reference model, tests and plots.
"""

from __future__ import annotations

import tomllib
from dataclasses import dataclass
from importlib import resources

import numpy as np

from .errors import ConfigError
from .kernels.aero import (  # noqa: F401  (the fit data, re-exported with its formula)
    DICKINSON1999_CD,
    DICKINSON1999_CD_G,
    DICKINSON1999_CD_H,
    DICKINSON1999_CL,
    DICKINSON1999_CL_G,
    DICKINSON1999_CL_H,
)
from .kernels.types import Coefficients

GRID_DEG = np.arange(91, dtype=np.float64)  # the kernels' table grid: 0, 1, ..., 90 degrees




def dickinson1999(alpha_deg):
    """Dickinson, Lehmann & Sane 1999 at |alpha| [deg] (float64): C_l = 0.225 + 1.58 sin(2.13 a - 7.20 deg),
    C_d = 1.92 - 1.55 cos(2.04 a - 9.82 deg)."""
    a = np.abs(np.asarray(alpha_deg, dtype=np.float64))
    (l0, l1, lk, ld), (d0, d1, dk, dd) = DICKINSON1999_CL, DICKINSON1999_CD
    return l0 + l1 * np.sin(np.radians(lk * a - ld)), d0 - d1 * np.cos(np.radians(dk * a - dd))


def fit_dickinson1999(deg: int = 9, samples: int = 20001) -> dict[str, np.ndarray]:
    """Least-squares Chebyshev fits of dickinson1999 as functions of x = |sin alpha| on [0, 1/2] (H) and of
    w = sqrt((1 - x) / 2) on [0, 1/2] (G), as power series in x - 1/4 and w - 1/4; keys "CL_H", "CL_G", "CD_H", "CD_G"."""
    from numpy.polynomial import chebyshev

    x = np.linspace(0.0, 0.5, samples)
    out = {}
    for idx, q in ((0, "CL"), (1, "CD")):
        for part, alpha in (("H", np.arcsin(x)), ("G", np.pi / 2 - 2 * np.arcsin(x))):
            y = dickinson1999(np.degrees(alpha))[idx]
            out[f"{q}_{part}"] = chebyshev.cheb2poly(chebyshev.chebfit((x - 0.25) / 0.25, y, deg)) / 0.25 ** np.arange(deg + 1)
    return out


@dataclass(frozen=True)
class CoefficientModel:
    """A characteristic-function model: analytic (Dickinson 1999, Wang 2004) or a table on GRID_DEG."""

    name: str
    kind: Coefficients
    cl_table: np.ndarray  # C_l on GRID_DEG (also filled for analytic models, for plots)
    cd_table: np.ndarray
    description: str = ""

    def __call__(self, alpha_deg):
        """(C_l, C_d) at alpha [deg], any shape, float64; C_l odd and C_d even in alpha."""
        a = np.abs(np.asarray(alpha_deg, dtype=np.float64))
        sgn = np.sign(np.asarray(alpha_deg, dtype=np.float64))
        if self.kind == Coefficients.DICKINSON1999:
            cl, cd = dickinson1999(a)
        elif self.kind == Coefficients.WANG2004:
            cl_max, cd_0, cd_90 = self.cl_table[45], self.cd_table[0], self.cd_table[90]
            cl = cl_max * np.sin(np.radians(2.0 * a))
            cd = cd_0 + (cd_90 - cd_0) * np.sin(np.radians(a)) ** 2
        else:
            x = np.minimum(a, 90.0)
            cl = np.interp(x, GRID_DEG, self.cl_table)
            cd = np.interp(x, GRID_DEG, self.cd_table)
        return sgn * cl, cd


def table_model(name: str, alpha_deg, cl, cd, where: str = "coefficients") -> CoefficientModel:
    """Validates a user table and resamples it onto the 1-degree grid the kernels use."""
    try:
        a = np.asarray(alpha_deg, dtype=np.float64)
        l_ = np.asarray(cl, dtype=np.float64)
        d_ = np.asarray(cd, dtype=np.float64)
    except (TypeError, ValueError):
        raise ConfigError(f"{where}.{name}: alpha_deg, cl and cd must be lists of numbers") from None
    if a.ndim != 1 or a.size < 2:
        raise ConfigError(f"{where}.{name}.alpha_deg = {alpha_deg!r}: needs at least two angles")
    if l_.shape != a.shape or d_.shape != a.shape:
        raise ConfigError(f"{where}.{name}: cl ({l_.size}) and cd ({d_.size}) must have as many entries as alpha_deg ({a.size})")
    if not np.all(np.isfinite(a)) or not np.all(np.isfinite(l_)) or not np.all(np.isfinite(d_)):
        raise ConfigError(f"{where}.{name}: alpha_deg, cl and cd must be finite numbers")
    if a[0] != 0.0 or a[-1] != 90.0 or np.any(np.diff(a) <= 0):
        raise ConfigError(f"{where}.{name}.alpha_deg = {alpha_deg!r}: must increase strictly from 0 to 90")
    if np.any(d_ < 0):
        raise ConfigError(f"{where}.{name}.cd = {cd!r}: drag coefficients cannot be negative")
    return CoefficientModel(name, Coefficients.TABLE, np.interp(GRID_DEG, a, l_), np.interp(GRID_DEG, a, d_))


def _load_presets() -> dict[str, CoefficientModel]:
    text = resources.files("warpfly.presets").joinpath("coefficients.toml").read_text(encoding="utf-8")
    out = {}
    for name, entry in tomllib.loads(text).items():
        kind = entry["kind"]
        if kind == "table":
            m = table_model(name, entry["alpha_deg"], entry["cl"], entry["cd"], "presets/coefficients.toml")
            out[name] = CoefficientModel(name, m.kind, m.cl_table, m.cd_table, entry.get("description", ""))
        elif kind == "wang2004":
            out[name] = wang_form(name, entry.get("cl_max", 1.2), entry.get("cd_0", 0.4), entry.get("cd_90", 2.4),
                                  entry.get("description", ""))
        else:
            k = Coefficients[kind.upper()]
            probe = CoefficientModel(name, k, np.zeros(91), np.zeros(91))
            cl, cd = probe(GRID_DEG)
            out[name] = CoefficientModel(name, k, cl, cd, entry.get("description", ""))
    return out


def wang_form(name: str, cl_max: float, cd_0: float, cd_90: float, description: str = "") -> CoefficientModel:
    """The form of Wang, Birch & Dickinson 2004: C_l = cl_max sin(2 alpha), C_d = cd_0 + (cd_90 - cd_0) sin^2(alpha)
    (Wang 2004 itself: 1.2, 0.4, 2.4, i.e. C_d = 1.4 - cos(2 alpha)). Its chordwise force C_d cos - C_l sin =
    cos(alpha) (cd_0 + (cd_90 - cd_0 - 2 cl_max) sin^2 alpha) is a drag at every alpha when cd_0 >= 0 and
    cd_90 >= 2 cl_max. The kernel reads the three numbers back from the tables (C_l(45), C_d(0), C_d(90))."""
    r = np.radians(GRID_DEG)
    return CoefficientModel(name, Coefficients.WANG2004, cl_max * np.sin(2 * r), cd_0 + (cd_90 - cd_0) * np.sin(r) ** 2,
                            description)


PRESETS: dict[str, CoefficientModel] = _load_presets()
DEFAULT = "wang2004_re1000"


def get_coefficients(spec: str | dict | CoefficientModel | None = None) -> CoefficientModel:
    """A preset by name, a user table ``{"alpha_deg": [...], "cl": [...], "cd": [...]}``, or a model."""
    if spec is None:
        spec = DEFAULT
    if isinstance(spec, CoefficientModel):
        return spec
    if isinstance(spec, dict):
        unknown = set(spec) - {"alpha_deg", "cl", "cd", "name"}
        if unknown:
            raise ConfigError(f"coefficients: unknown field(s) {sorted(unknown)}; a table has alpha_deg, cl, cd")
        missing = {"alpha_deg", "cl", "cd"} - set(spec)
        if missing:
            raise ConfigError(f"coefficients: missing field(s) {sorted(missing)}")
        return table_model(spec.get("name", "user"), spec["alpha_deg"], spec["cl"], spec["cd"])
    if spec not in PRESETS:
        raise ConfigError(f"unknown coefficient preset {spec!r}; known: {', '.join(sorted(PRESETS))}")
    return PRESETS[spec]
