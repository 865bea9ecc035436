"""Quasi-steady force on one wing (section 3.2.2, eq. 1-5).

A wing at the representative point p feels lift L (perpendicular to the relative airflow v_r, eq. 2) and drag D
(along v_r, eq. 3), F = L + D (eq. 1). v_r = -(v + v_w) (eq. 4), v_w the flapping velocity of p, of magnitude
l k_p omega (eq. 5). The aerodynamic angle of attack alpha is the angle between v_r and the wing plane,
positive when the air hits the lower surface; lift points to the wing's upper side for positive alpha
(C_l odd in alpha, C_d even).
"""

import warp as wp

from warpfly.coefficients import DICKINSON1999_CD_POLY, DICKINSON1999_CL_POLY

wp.set_module_options({"enable_backward": False})

RHO_AIR = wp.constant(1.2e-3)  # air density [g/cm^3]
DEG = wp.constant(57.2957795130823)  # degrees per radian
QUARTER_PI = wp.constant(0.785398163397448)
CL_POLY = wp.constant(wp.types.vector(length=11, dtype=float)(*DICKINSON1999_CL_POLY))
CD_POLY = wp.constant(wp.types.vector(length=10, dtype=float)(*DICKINSON1999_CD_POLY))

COEFF_DICKINSON1999 = wp.constant(0)
COEFF_WANG2004 = wp.constant(1)
COEFF_TABLE = wp.constant(2)
TABLE_SIZE = wp.constant(91)  # user tables are resampled onto alpha = 0, 1, ..., 90 degrees


@wp.func
def dickinson1999(a: float):
    """Dickinson, Lehmann & Sane 1999 at |alpha| = a in [0, pi/2] [rad]: C_l = 0.225 + 1.58 sin(2.13 a - 7.20 deg),
    C_d = 1.92 - 1.55 cos(2.04 a - 9.82 deg), as polynomials of degree 10 and 9 in t = a - pi/4
    (warpfly.coefficients.DICKINSON1999_*_POLY: the formula to float32 rounding), evaluated by Estrin's scheme:
    5 dependent multiply-adds on the force chain instead of a sine or cosine each (BENCHMARKS.md, fifth pass)."""
    t = a - QUARTER_PI
    t2 = t * t
    t4 = t2 * t2
    t8 = t4 * t4
    l = CL_POLY
    cl = ((l[0] + l[1] * t) + (l[2] + l[3] * t) * t2) + ((l[4] + l[5] * t) + (l[6] + l[7] * t) * t2) * t4 + (
        (l[8] + l[9] * t) + l[10] * t2) * t8
    m = CD_POLY
    cd = ((m[0] + m[1] * t) + (m[2] + m[3] * t) * t2) + ((m[4] + m[5] * t) + (m[6] + m[7] * t) * t2) * t4 + (
        m[8] + m[9] * t) * t8
    return cl, cd


@wp.func
def coefficients(alpha: float, model: int, table_cl: wp.array(dtype=float), table_cd: wp.array(dtype=float)):
    """C_l(alpha), C_d(alpha) for alpha in [-pi/2, pi/2] [rad]; C_l odd and C_d even by construction."""
    a = wp.abs(alpha)
    sgn = wp.sign(alpha)
    cl = float(0.0)
    cd = float(0.0)
    if model == COEFF_DICKINSON1999:
        cl, cd = dickinson1999(a)
    elif model == COEFF_WANG2004:
        cl = 1.2 * wp.sin(2.0 * a)
        cd = 1.4 - wp.cos(2.0 * a)
    else:
        x = wp.min(a * DEG, 90.0)
        i = wp.min(int(x), TABLE_SIZE - 2)
        w = x - float(i)
        cl = table_cl[i] * (1.0 - w) + table_cl[i + 1] * w
        cd = table_cd[i] * (1.0 - w) + table_cd[i + 1] * w
    return sgn * cl, cd


@wp.func
def wing_force(
    v_body: wp.vec3,
    v_wing: wp.vec3,
    normal: wp.vec3,
    area: float,
    model: int,
    table_cl: wp.array(dtype=float),
    table_cd: wp.array(dtype=float),
):
    """Lift + drag on one wing [dyn], eq. (1)-(4), world frame.

    Args:
        v_body: body velocity v [cm/s].
        v_wing: velocity of the representative point p from flapping, v_w [cm/s] (eq. 5).
        normal: unit normal of the wing's upper surface.
        area: wing area S [cm^2].
    Returns:
        (force, alpha): F = L + D [dyn] and the angle of attack [rad].
    """
    vr = -(v_body + v_wing)  # (4)
    speed2 = wp.dot(vr, vr)
    if speed2 < 1.0e-12:
        return wp.vec3(0.0), 0.0
    inv_speed = 1.0 / wp.sqrt(speed2)
    vhat = vr * inv_speed
    s_alpha = wp.clamp(wp.dot(vhat, normal), -1.0, 1.0)  # > 0: air hits the lower surface
    alpha = wp.asin(s_alpha)
    cl, cd = coefficients(alpha, model, table_cl, table_cd)
    q = 0.5 * RHO_AIR * speed2 * area
    drag = vhat * (q * cd)  # (3), along v_r
    lift_dir = normal - vhat * s_alpha  # perpendicular to v_r, towards the upper side; length cos(alpha)
    cos_alpha2 = 1.0 - s_alpha * s_alpha  # = |lift_dir|^2 (normal and vhat are unit vectors)
    lift = wp.vec3(0.0)
    if cos_alpha2 > 1.0e-12:
        lift = lift_dir * (q * cl / wp.sqrt(cos_alpha2))  # (2)
    return lift + drag, alpha
