"""Lift/drag characteristic functions: published check values, in NumPy and in the kernel."""

import numpy as np
import pytest
import warp as wp
from warpfly.kernels.aero import coefficients, lift_over_cos
from warpfly.kernels.types import LiftDrag
from warpfly.sim.model import pack_lift_drag

import warpfly.coefficients as coefficients_module
from warpfly.coefficients import (
    PRESETS,
    dickinson1999,
    fit_dickinson1999,
    get_coefficients,
)
from warpfly.errors import ConfigError


@wp.kernel
def _eval(s_alpha: wp.array(dtype=float), ld: LiftDrag, cl: wp.array(dtype=float), cd: wp.array(dtype=float),
          cl_cos: wp.array(dtype=float), cd2: wp.array(dtype=float)):
    i = wp.tid()
    a, b = coefficients(s_alpha[i], ld)
    cl[i] = a
    cd[i] = b
    a, b = lift_over_cos(s_alpha[i], ld)
    cl_cos[i] = a
    cd2[i] = b


def kernel_coefficients(model, alpha_deg, device, over_cos=False):
    """The kernel's C_l, C_d at angles of attack [deg] (it takes sin(alpha), rounded to float32 here); with
    ``over_cos`` also what the flight kernel takes, C_l / cos(alpha) and C_d (kernels.aero.lift_over_cos)."""
    a = wp.array(np.sin(np.radians(alpha_deg)).astype(np.float32), dtype=float, device=device)
    out = [wp.zeros(len(alpha_deg), dtype=float, device=device) for _ in range(4)]
    wp.launch(_eval, len(alpha_deg), inputs=[a, pack_lift_drag(model, device), *out], device=device)
    cl, cd, cl_cos, cd2 = (x.numpy() for x in out)
    return (cl, cd, cl_cos, cd2) if over_cos else (cl, cd)


@pytest.mark.parametrize("name", sorted(PRESETS))
def test_lift_over_cos_is_lift_divided_by_cos(name, device):
    """The flight kernel's C_l / cos(alpha) (Wang's form without square roots: 2 A sin(alpha)) times cos(alpha) is
    the kernel's C_l, and its C_d is the same, for every preset (planted: Wang's 2 A halved in lift_over_cos)."""
    m = PRESETS[name]
    alpha = np.concatenate([-np.arange(1.0, 89.0, 3.7), np.arange(0.0, 89.5, 3.7)])
    cl, cd, cl_cos, cd2 = kernel_coefficients(m, alpha, device, over_cos=True)
    s = np.sin(np.radians(alpha)).astype(np.float32).astype(np.float64)  # the kernel's sin(alpha)
    np.testing.assert_allclose(cl_cos * np.sqrt(1.0 - s * s), cl, rtol=2e-5, atol=2e-6)
    np.testing.assert_allclose(cd2, cd, rtol=1e-6, atol=1e-7)


def test_dickinson_check_values(device):
    """Dickinson 1999 gives C_L(45)=1.805, C_D(0)=0.393, C_D(90)=3.461 (degrees, not radians, in the offsets)."""
    m = PRESETS["dickinson1999"]
    cl, cd = m(np.array([45.0, 0.0, 90.0]))
    np.testing.assert_allclose([cl[0], cd[1], cd[2]], [1.805, 0.393, 3.461], atol=1.5e-3)
    kcl, kcd = kernel_coefficients(m, np.array([45.0, 0.0, 90.0]), device)
    np.testing.assert_allclose([kcl[0], kcd[1], kcd[2]], [1.805, 0.393, 3.461], atol=1.5e-3)


def test_dickinson_polynomials_are_the_formula_to_float32(device):
    """The kernel evaluates Dickinson 1999 from sin(alpha) by polynomials (kernels/aero.py): on a dense grid of
    sin(alpha) over -1..1 they agree with the float64 formula at asin(s) to 5e-7 (the formula itself evaluated in
    float32, with float32 sines, is off by up to 3.9e-7 in C_l and 4.7e-7 in C_d: the rounding of 2.04 alpha near
    3.2), keep C_l odd and C_d even, and their coefficients are what fit_dickinson1999 gives (refit them when the
    formula changes; the fit's last digits vary with the machine's LAPACK, a changed formula moves them far more)."""
    for key, fitted in fit_dickinson1999().items():
        np.testing.assert_allclose(getattr(coefficients_module, f"DICKINSON1999_{key}"), fitted, rtol=1e-5, atol=1e-8)
    m = PRESETS["dickinson1999"]
    s = np.linspace(-1.0, 1.0, 4000).astype(np.float32)  # no 0: C_l jumps there (the odd extension of C_l(0) > 0)
    alpha = np.degrees(np.arcsin(s.astype(np.float64)))
    kcl, kcd = kernel_coefficients(m, alpha, device)
    cl, cd = dickinson1999(alpha)
    np.testing.assert_allclose(kcl, np.sign(alpha) * cl, rtol=0, atol=5e-7)
    np.testing.assert_allclose(kcd, cd, rtol=0, atol=5e-7)
    np.testing.assert_array_equal(kcl[::-1], -kcl)
    np.testing.assert_array_equal(kcd[::-1], kcd)


def test_wang_check_values_and_symmetry(device):
    """Wang-Birch-Dickinson 2004: C_L(45)=1.2, C_D(0)=0.4, C_D(90)=2.4; C_l odd, C_d even."""
    m = PRESETS["wang2004"]
    alpha = np.array([45.0, 0.0, 90.0, -45.0, -30.0, 30.0])
    for cl, cd in (m(alpha), kernel_coefficients(m, alpha, device)):
        np.testing.assert_allclose(cl[[0, 3]], [1.2, -1.2], atol=1e-5)
        np.testing.assert_allclose(cd[[1, 2]], [0.4, 2.4], atol=1e-5)
        np.testing.assert_allclose(cl[4], -cl[5], atol=1e-6)
        np.testing.assert_allclose(cd[4], cd[5], atol=1e-6)


def test_user_table_interpolates_in_kernel(device):
    """A user table is interpolated linearly, the same in NumPy and in the kernel."""
    m = get_coefficients({"alpha_deg": [0, 45, 90], "cl": [0.0, 1.5, 0.0], "cd": [0.1, 1.0, 2.0]})
    alpha = np.array([0.0, 22.5, 45.0, 67.5, 90.0, -22.5])
    cl, cd = kernel_coefficients(m, alpha, device)
    np.testing.assert_allclose(cl, [0.0, 0.75, 1.5, 0.75, 0.0, -0.75], atol=1e-5)
    np.testing.assert_allclose(cd, [0.1, 0.55, 1.0, 1.5, 2.0, 0.55], atol=1e-5)
    np.testing.assert_allclose(m(alpha)[0], cl, atol=1e-5)


@pytest.mark.parametrize(
    "table, text",
    [
        ({"alpha_deg": [0, 90], "cl": [0, 1, 2], "cd": [0, 1]}, "as many entries"),
        ({"alpha_deg": [10, 90], "cl": [0, 1], "cd": [0, 1]}, "from 0 to 90"),
        ({"alpha_deg": [0, 90], "cl": [0, 1], "cd": [-1, 1]}, "cannot be negative"),
        ({"alpha_deg": [0, 90], "cl": [0, 1]}, "missing field"),
        ({"alpha_deg": [0, 90], "cl": [0, 1], "cd": [0, 1], "cm": [0, 0]}, "unknown field"),
        # one non-finite list is enough (each on its own)
        ({"alpha_deg": [0, 90], "cl": [0, float("nan")], "cd": [0, 1]}, "must be finite"),
        ({"alpha_deg": [0, 90], "cl": [0, 1], "cd": [0, float("inf")]}, "must be finite"),
        ({"alpha_deg": [0, float("nan"), 90], "cl": [0, 1, 1], "cd": [0, 1, 1]}, "must be finite"),
    ],
)
def test_bad_tables_are_rejected(table, text):
    """Malformed user tables give an error naming what is wrong."""
    with pytest.raises(ConfigError, match=text):
        get_coefficients(table)


def test_a_preset_cannot_be_changed_in_place():
    """Presets are shared by every run in the process: assigning to one is refused, not a silent change of the
    next run's aerodynamics."""
    import dataclasses

    m = PRESETS["wang2004_re1000"]
    before = m.cl_table.copy()
    with pytest.raises(dataclasses.FrozenInstanceError):
        m.cl_table = np.zeros(91)
    np.testing.assert_array_equal(get_coefficients("wang2004_re1000").cl_table, before)


def test_unknown_preset():
    with pytest.raises(ConfigError, match="unknown coefficient preset 'nope'"):
        get_coefficients("nope")
