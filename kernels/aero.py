"""Quasi-steady force on one wing (section 3.2.2, eq. 1-5).

A wing at the representative point p feels lift L (perpendicular to the relative airflow v_r, eq. 2) and drag D
(along v_r, eq. 3), F = L + D (eq. 1). v_r = -(v + v_w) (eq. 4), v_w the flapping velocity of p, of magnitude
l k_p omega (eq. 5). The aerodynamic angle of attack alpha is the angle between v_r and the wing plane,
positive when the air hits the lower surface; lift points to the wing's upper side for positive alpha
(C_l odd in alpha, C_d even).
"""

import functools

import warp as wp

from .types import MODULE_OPTIONS, RHO_AIR, Coefficients, LiftDrag

wp.set_module_options(MODULE_OPTIONS)

# Dickinson, Lehmann & Sane 1999: C_l = a + b sin(c alpha - d deg), C_d = a - b cos(c alpha - d deg) with (a, b, c, d)
# below; the one source of these numbers (this module's formula and polynomials, warpfly.coefficients' NumPy
# formula and its fit of the polynomials).
DICKINSON1999_CL = (0.225, 1.58, 2.13, 7.20)
DICKINSON1999_CD = (1.92, 1.55, 2.04, 9.82)
# The same functions of s = sin(alpha), the quantity the force computation has, without asin, sin or cos: with
# x = |s| <= 1/2 as polynomials H of x, above it as polynomials G of w = sqrt((1 - x) / 2) (|alpha| = pi/2 -
# 2 asin(w), analytic in w), all of degree 9 in x - 1/4 or w - 1/4 on [0, 1/2]. Power-basis coefficients, constant
# term first, from warpfly.coefficients.fit_dickinson1999(); tests/test_coefficients.py refits them and checks the
# float32 evaluation against the formula (as close as the formula evaluated in float32 with float32 sines).
DICKINSON1999_CL_H = (
    0.8584888713345468, 3.184164510573257, -1.1082839445653536, -2.297685697874476, -0.7131601550685549,
    -0.8133986403612803, -0.6085139187089772, -0.6697544025528255, -0.8004213143262577, -0.9187066221981647,
)
DICKINSON1999_CL_G = (
    1.5527097248870665, 3.768337110217864, -12.348089519456975, -14.780465712087217, 10.602220681168498,
    11.169848755987974, 3.6332898200350057, 3.4419485010569346, 3.212784302734583, 3.371778077901445,
)
DICKINSON1999_CD_H = (
    0.46084950890475823, 1.10160976052561, 3.3854948858163456, 0.28362512986432614, 0.04592662096095072,
    0.09035816531256724, 0.054725902472090075, 0.06994147079293493, 0.07799954447942015, 0.09356420396638268,
)
DICKINSON1999_CD_G = (
    2.5679827424842596, -5.933269669039658, -6.54394441833739, 14.758827427388404, 12.275702415287082,
    -1.4359924102446024, -0.8510495041812859, -0.6560153736806446, -0.7041978514484629, -0.7071320226028776,
)

DEG = wp.constant(57.2957795130823)  # degrees per radian
vec10 = wp.types.vector(length=10, dtype=float)
CL_0, CL_1, CL_K = (wp.constant(float(x)) for x in DICKINSON1999_CL[:3])
CL_OFFSET = wp.constant(DICKINSON1999_CL[3] / 57.2957795130823)  # [rad]
CD_0, CD_1, CD_K = (wp.constant(float(x)) for x in DICKINSON1999_CD[:3])
CD_OFFSET = wp.constant(DICKINSON1999_CD[3] / 57.2957795130823)  # [rad]
CL_H = wp.constant(vec10(*DICKINSON1999_CL_H))
CL_G = wp.constant(vec10(*DICKINSON1999_CL_G))
CD_H = wp.constant(vec10(*DICKINSON1999_CD_H))
CD_G = wp.constant(vec10(*DICKINSON1999_CD_G))
TABLE_SIZE = wp.constant(91)  # user tables are resampled onto alpha = 0, 1, ..., 90 degrees


@wp.func
def poly9(c: vec10, x: float):
    """c[0] + c[1] u + ... + c[9] u^9 at u = x - 1/4, by Estrin's scheme (5 dependent multiply-adds, not 9)."""
    u = x - 0.25
    u2 = u * u
    u4 = u2 * u2
    return ((c[0] + c[1] * u) + (c[2] + c[3] * u) * u2) + ((c[4] + c[5] * u) + (c[6] + c[7] * u) * u2) * u4 + (
        c[8] + c[9] * u) * (u4 * u4)


@wp.func
def dickinson1999(x: float):
    """Dickinson, Lehmann & Sane 1999 (C_l = 0.225 + 1.58 sin(2.13 a - 7.20 deg), C_d = 1.92 - 1.55 cos(2.04 a -
    9.82 deg)) at x = |sin alpha| in [0, 1], without asin, sin or cos: polynomials of x up to 1/2, of
    w = sqrt((1 - x) / 2) above (DICKINSON1999_*_H/_G: the formula to float32 rounding)."""
    cl = float(0.0)
    cd = float(0.0)
    if x <= 0.5:
        cl = poly9(CL_H, x)
        cd = poly9(CD_H, x)
    else:
        w = wp.sqrt(0.5 * (1.0 - x))
        cl = poly9(CL_G, w)
        cd = poly9(CD_G, w)
    return cl, cd


@wp.func
def dickinson1999_libm(x: float):
    """The same from the formula itself: asin, sin and cos (the fast-math CUDA kernel, where sin and cos are single
    hardware instructions)."""
    a = wp.asin(x)
    return CL_0 + CL_1 * wp.sin(CL_K * a - CL_OFFSET), CD_0 - CD_1 * wp.cos(CD_K * a - CD_OFFSET)


@wp.func
def wang2004_over_cos(s_alpha: float, ld: LiftDrag):
    """The Wang 2004 form at s_alpha = sin(alpha): C_l / cos(alpha) = 2 A sin(alpha) and C_d = D0 + (D90 - D0)
    sin^2(alpha) (C_l = A sin 2a), from ld.wang = (2 A, D0, D90 - D0), read from the preset's table (A = C_l(45 deg),
    D0 = C_d(0), D90 = C_d(90 deg); Wang 2004: 1.2, 0.4, 2.4)."""
    return ld.wang[0] * s_alpha, ld.wang[1] + ld.wang[2] * s_alpha * s_alpha


@functools.cache
def force_functions(polynomials: bool = True, model: int | None = None):
    """``coefficients``, ``lift_over_cos``, ``wing_gains`` and ``wing_force`` (below), with Dickinson 1999 from its
    polynomials (``polynomials=True``: the CPU and the precise CUDA kernel) or from asin, sin and cos (the fast-math
    CUDA kernel). ``model`` compiles one :class:`Coefficients` model in (the others' code left out); None: the
    :class:`LiftDrag`'s ``kind`` chooses at run time."""
    dickinson = dickinson1999 if polynomials else dickinson1999_libm
    any_model = model is None
    dickinson_only = model == int(Coefficients.DICKINSON1999)
    wang_only = model == int(Coefficients.WANG2004)

    @wp.func
    def coefficients(s_alpha: float, ld: LiftDrag):
        """C_l, C_d at the angle of attack alpha in [-pi/2, pi/2] given as s_alpha = sin(alpha); C_l odd and C_d even
        by construction. The Wang 2004 form is exact from s (sin 2a = 2 s cos a, sin^2 a = s^2); tables take asin."""
        x = wp.abs(s_alpha)
        sgn = wp.sign(s_alpha)
        cl = float(0.0)
        cd = float(0.0)
        if wp.static(dickinson_only) or (wp.static(any_model) and ld.kind == int(Coefficients.DICKINSON1999)):
            cl, cd = dickinson(x)
        elif wp.static(wang_only) or (wp.static(any_model) and ld.kind == int(Coefficients.WANG2004)):
            cl_cos, cd = wang2004_over_cos(x, ld)
            cl = cl_cos * wp.sqrt(wp.max(1.0 - x * x, 0.0))
        else:
            a = wp.min(wp.asin(x) * DEG, 90.0)
            i = wp.min(int(a), TABLE_SIZE - 2)
            w = a - float(i)
            cl = ld.cl[i] * (1.0 - w) + ld.cl[i + 1] * w
            cd = ld.cd[i] * (1.0 - w) + ld.cd[i + 1] * w
        return sgn * cl, cd

    @wp.func
    def lift_over_cos(s_alpha: float, ld: LiftDrag):
        """C_l / cos(alpha) and C_d at s_alpha = sin(alpha): the lift's factor in :func:`wing_gains` (0 where the air
        meets the wing head-on, cos(alpha) = 0). Wang's form needs no square root: C_l / cos = 2 A sin(alpha)."""
        if wp.static(wang_only) or (wp.static(any_model) and ld.kind == int(Coefficients.WANG2004)):
            return wang2004_over_cos(s_alpha, ld)
        cl, cd = coefficients(s_alpha, ld)
        cos_alpha2 = 1.0 - s_alpha * s_alpha
        inv_cos = float(0.0)
        if cos_alpha2 > 1.0e-12:
            inv_cos = 1.0 / wp.sqrt(cos_alpha2)
        return cl * inv_cos, cd

    @wp.func
    def wing_gains(speed2: float, vr_dot_n: float, area: float, ld: LiftDrag):
        """Lift + drag on one wing, eq. (1)-(3), as F = g_r v_r + g_n n: its two gains from |v_r|^2 and v_r . n
        (v_r the relative airflow, n the unit normal of the wing's upper surface; any frame).

        With q = rho |v_r|^2 S / 2 and the unit flow direction u = v_r / |v_r|: drag q C_d u (3), along v_r; lift
        q C_l (n - s u) / cos(alpha) (2), s = sin(alpha) = u . n, perpendicular to v_r towards the upper side
        (|n - s u| = cos(alpha), n and u unit vectors). Their sum, written in v_r and n (no unit vectors formed):
        g_r = k (C_d - s C_l / cos), g_n = k |v_r| C_l / cos, k = rho S |v_r| / 2 [dyn s/cm]."""
        s2 = speed2
        if wp.static(polynomials):
            if speed2 < 1.0e-12:
                return 0.0, 0.0
        else:  # fast math: no branch; below the floor the gains go to 0 with |v_r| (0 at rest)
            s2 = wp.max(speed2, 1.0e-12)
        inv_speed = 1.0 / wp.sqrt(s2)
        speed = speed2 * inv_speed
        s_alpha = wp.clamp(vr_dot_n * inv_speed, -1.0, 1.0)  # sin(alpha) > 0: air hits the lower surface
        cl_cos, cd = lift_over_cos(s_alpha, ld)
        k = 0.5 * RHO_AIR * area * speed
        return k * (cd - cl_cos * s_alpha), k * speed * cl_cos

    @wp.func
    def wing_force(v_body: wp.vec3, v_wing: wp.vec3, normal: wp.vec3, area: float, ld: LiftDrag):
        """Lift + drag on one wing [dyn], eq. (1)-(4), in whichever frame the vectors are given.

        Args:
            v_body: body velocity v [cm/s].
            v_wing: velocity of the representative point p from flapping, v_w [cm/s] (eq. 5).
            normal: unit normal of the wing's upper surface.
            area: wing area S [cm^2].
            ld: the lift/drag model.
        Returns:
            F = L + D [dyn].
        """
        vr = -(v_body + v_wing)  # (4)
        g_r, g_n = wing_gains(wp.dot(vr, vr), wp.dot(vr, normal), area, ld)
        return vr * g_r + normal * g_n  # (1) = (2) + (3)

    return coefficients, lift_over_cos, wing_gains, wing_force


@functools.cache
def wings_functions(polynomials: bool = True, model: int | None = None, pitch_rate: bool = True):
    """The force on both wings of a butterfly (the :func:`force_functions` of ``polynomials`` and ``model`` on each):
    ``wings_force`` (from the body axes) and ``wings_force_turned`` (fast math: from the pitch and heading);
    ``pitch_rate=False`` (a prescribed pitch: no rate) leaves the rate's terms out."""
    wing_gains = force_functions(polynomials, model)[2]

    @wp.func
    def wing_pair(v_fwd: float, v_left: float, v_up: float, phi: float, beta: float, lp: float, omega: float, q: float,
                  arm: float, area: float, ld: LiftDrag):
        """Eq. (1)-(5) on both wings in the body frame, v = (v_fwd, v_left, v_up) given in it. The representative
        point p lies lp = l k_p [cm] out along the span from a root ``arm`` [cm] ahead of the centre of mass; it moves
        at lp dphi/dt (flapping, eq. 5) and, while the body pitches at ``q`` [rad/s] (dynamic pitch; 0 when
        prescribed), at q x (its position). The two wings' airflows differ only in the sign of their flapping
        velocity's lateral part, so |v_r|^2 and v_r . n are a shared part plus or minus a wing's part (computed once
        each). Returns F_r + F_l in the body frame [dyn] and their head-up moment about the centre of mass [dyn cm]."""
        cphi = wp.cos(phi)
        sphi = wp.sin(phi)
        cb = wp.cos(beta)
        sb = wp.sin(beta)
        z_p = lp * sphi  # height of p above the root (the same for both wings)
        v_tip = lp * omega
        # v_r = -(v_b + v_w) (4, 5) of the wing on side s (+1 left, -1 right), body frame: (ex, ey + s a, ez)
        if wp.static(pitch_rate):
            ex = q * z_p - v_fwd
            ey = -v_left
            ez = -(v_up + q * arm) - cphi * v_tip
        else:  # x * -1 negates exactly and folds into the next operation (-x is 0 - x, an operation of its own)
            ex = v_fwd * -1.0
            ey = v_left * -1.0
            ez = v_up * -1.0 - cphi * v_tip
        a = sphi * v_tip
        # its upper-surface normal after feathering: (-sin beta, -s ny, nz)
        ny = sphi * cb
        nz = cphi * cb
        speed2 = ex * ex + ey * ey + ez * ez + a * a
        cross = 2.0 * ey * a
        dn = ez * nz - ex * sb - a * ny
        dn_side = -ey * ny
        gr_l, gn_l = wing_gains(speed2 + cross, dn + dn_side, area, ld)  # F = g_r v_r + g_n n (1)-(3)
        gr_r, gn_r = wing_gains(speed2 - cross, dn - dn_side, area, ld)
        gr = gr_l + gr_r
        gn = gn_l + gn_r
        f_b = wp.vec3(ex * gr - sb * gn, ey * gr + a * (gr_l - gr_r) - ny * (gn_l - gn_r), ez * gr + nz * gn)
        return f_b, arm * f_b[2] - z_p * f_b[0]

    @wp.func
    def wings_force(v: wp.vec3, fwd: wp.vec3, left: wp.vec3, upv: wp.vec3, phi: float, beta: float, lp: float,
                    omega: float, q: float, arm: float, area: float, ld: LiftDrag):
        """:func:`wing_pair` with v turned into the body frame (axes fwd, left, upv) once and the sum of the two
        wings' forces back once (the equations hold in any frame). Returns the force in the world frame [dyn] and
        the head-up moment [dyn cm]."""
        f_b, moment = wing_pair(wp.dot(v, fwd), wp.dot(v, left), wp.dot(v, upv), phi, beta, lp, omega, q, arm, area, ld)
        return fwd * f_b[0] + left * f_b[1] + upv * f_b[2], moment

    @wp.func
    def wings_force_turned(v: wp.vec3, theta: float, cy: float, sy: float, phi: float, beta: float, lp: float,
                           omega: float, q: float, arm: float, area: float, ld: LiftDrag):
        """The same (fast math: another rounding), v turned into the body frame by the heading and then the pitch
        ``theta`` and the force back in the reverse order (no axes formed: fewer operations)."""
        ct = wp.cos(theta)
        st = wp.sin(theta)
        v_h = v[0] * cy + v[1] * sy  # along the heading, horizontally
        f_b, moment = wing_pair(ct * v_h + st * v[2], v[1] * cy - v[0] * sy, ct * v[2] - st * v_h, phi, beta, lp,
                                omega, q, arm, area, ld)
        f_h = ct * f_b[0] - st * f_b[2]
        return wp.vec3(cy * f_h - sy * f_b[1], sy * f_h + cy * f_b[1], st * f_b[0] + ct * f_b[2]), moment

    return wings_force, wings_force_turned


coefficients, lift_over_cos, wing_gains, wing_force = force_functions(True)
