"""Wing and body motion (section 3.2.1): flapping, feathering and body pitching as functions of the beat phase.

The paper's Fig. 9 curves are missing from our copy, so warpfly designs its own (MODEL.md section 2):

Beat phase ``tau`` in [0, 1): 0 is the top of the stroke; the downstroke takes the first ``d`` of the period
(``downstroke_fraction``), the upstroke the rest (gliders: d < 0.5, upstroke slower).

Flapping (half-stroke easing).  Within a half stroke with local phase ``u`` in [0, 1]
(``u = tau / d`` in the downstroke, ``(tau - d) / (1 - d)`` in the upstroke) the flapping angle moves from the
half stroke's start angle ``a0`` to its end angle ``a1``::

    phi(u)  = a0 + (a1 - a0) * (1 - cos(pi u)) / 2
    dphi/dt = (a1 - a0) * pi/2 * sin(pi u) * f / d_half        (f: beat frequency, d_half: d or 1 - d)

so the angular velocity is zero at both turnarounds (no force spikes), and since each half stroke starts where
the last one ended, new amplitudes (applied at half-stroke boundaries) never make the angle jump.
``flap_cycloid`` = w blends this cosine easing with the cycloid ``u - sin(2 pi u) / (2 pi)`` (also at rest at
both ends, with a higher mid-stroke peak: 2x the mean angular velocity instead of pi/2 x)::

    phi(u) = a0 + (a1 - a0) * [(1 - w) (1 - cos(pi u)) / 2 + w (u - sin(2 pi u) / (2 pi))]

Feathering (rotation about the leading edge, + = leading edge up).  With the mid value
``m = (up + down) / 2`` and half range ``h = (up - down) / 2``, and ``u'`` the local phase of
``tau' = tau + feather_lead``::

    beta = m - h * sin(pi u')^k   in the downstroke  (leading edge down, extreme at mid-stroke)
    beta = m + h * sin(pi u')^k   in the upstroke    (leading edge up)

i.e. feathering follows the flapping *velocity* (a quarter period ahead of the flapping angle, as measured on
Idea leuconoe), shifted by ``feather_lead`` periods; ``k = feather_sharpness`` < 1 flattens the extremes into
plateaus (the wing stays near its extreme feathering longer, then rotates quickly at the turnarounds).

Body pitching (around the offset angle).  With ``lo``/``hi`` the species' lower/upper pitching angles::

    theta_pitch = lo + (hi - lo) * (1 - cos(2 pi (tau - pitch_lag))) / 2

lowest at ``tau = pitch_lag``, highest half a period later.  All shape parameters are data
(``[species.NAME.shape]`` in the presets), so calibration changes them without touching kernels.
"""

import functools

import warp as wp

from .special import cos_pi, sin_pi
from .types import MODULE_OPTIONS

wp.set_module_options(MODULE_OPTIONS)

PI = wp.constant(3.14159265358979)


@wp.func
def wrap_phase(tau: float):
    """Wraps a beat phase into [0, 1)."""
    f = float(int(tau))  # floor by a cast (no libm call on the CPU)
    if f > tau:
        f -= 1.0
    t = tau - f
    if t >= 1.0:
        t = 0.0
    return t


@wp.func
def half_stroke_phase(tau: float, d: float, inv_d: float, inv_up: float):
    """Local phase u in [0, 1] of the half stroke that ``tau`` lies in, and 1 / its share of the period
    (``inv_d`` = 1 / d and ``inv_up`` = 1 / (1 - d): the flight kernel computes them once per launch)."""
    if tau < d:
        return tau * inv_d, inv_d
    return (tau - d) * inv_up, inv_up


# sin/cos of pi times a phase, two ways (phase_functions chooses): polynomials on [-1/2, 1/2] (kernels/special.py;
# faster on the CPU) or wp.sin / wp.cos (single hardware instructions under CUDA fast math)
@wp.func
def cos_sin_pi_poly(u: float):
    """(cos(pi u), sin(pi u)) for u in [0, 1]."""
    return -sin_pi(u - 0.5), cos_pi(u - 0.5)


@wp.func
def cos_sin_pi_libm(u: float):
    return wp.cos(PI * u), wp.sin(PI * u)


@wp.func
def sin_pi_unit_poly(x: float):
    """sin(pi x) for x in [0, 1]."""
    return cos_pi(x - 0.5)


@wp.func
def sin_pi_unit_libm(x: float):
    return wp.sin(PI * x)


@wp.func
def half_versine_poly(y: float):
    """(1 - cos(2 pi y)) / 2 = sin(pi y)^2 for any y (wrapped into [-1/2, 1/2))."""
    s = sin_pi(wrap_phase(y + 0.5) - 0.5)
    return s * s


@wp.func
def half_versine_libm(y: float):
    return 0.5 * (1.0 - wp.cos(2.0 * PI * y))


@wp.struct
class BeatShape:
    """A species' shape parameters in the form the phase functions use them, derived once (:func:`beat_shape`),
    not per substep."""

    cycloid: float  # flap_cycloid w
    ease_cos: float  # (1 - w) / 2: the cosine easing's weight
    ease_cos_rate: float  # (1 - w) / 2 pi: its rate's
    feather_lead: float  # [periods]
    feather_sharpness: float
    feather_mid: float  # (up + down) / 2 [rad]
    feather_half: float  # (up - down) / 2 [rad]
    pitch_lag: float  # [periods]
    pitch_lo: float  # [rad]
    pitch_range: float  # hi - lo [rad]


@wp.func
def beat_shape(cycloid: float, lead: float, sharpness: float, feather_up: float, feather_down: float, lag: float,
               pitch_hi: float, pitch_lo: float):
    sh = BeatShape()
    sh.cycloid = cycloid
    sh.ease_cos = (1.0 - cycloid) * 0.5
    sh.ease_cos_rate = sh.ease_cos * PI
    sh.feather_lead = lead
    sh.feather_sharpness = sharpness
    sh.feather_mid = 0.5 * (feather_up + feather_down)
    sh.feather_half = 0.5 * (feather_up - feather_down)
    sh.pitch_lag = lag
    sh.pitch_lo = pitch_lo
    sh.pitch_range = pitch_hi - pitch_lo
    return sh


@functools.cache
def phase_functions(polynomials: bool = True):
    """The flapping, feathering and pitching functions (see module doc) of a :class:`BeatShape`, with the sines and
    cosines of the phase from the polynomials of kernels/special.py (``polynomials=True``: the CPU and the precise
    CUDA kernel) or from wp.sin / wp.cos (the fast-math CUDA kernel, where they are single hardware instructions)."""
    cos_sin_pi = cos_sin_pi_poly if polynomials else cos_sin_pi_libm
    sin_pi_unit = sin_pi_unit_poly if polynomials else sin_pi_unit_libm
    half_versine = half_versine_poly if polynomials else half_versine_libm

    @wp.func
    def flapping(a0: float, a1: float, u: float, f_over_dhalf: float, sh: BeatShape):
        """Flapping angle and angular velocity [rad, rad/s] within a half stroke from a0 to a1 (see module doc);
        w = flap_cycloid blends the cosine easing (w = 0) with the cycloid (w = 1)."""
        c, s = cos_sin_pi(u)
        s2 = 2.0 * s * c  # sin(2 pi u)
        w = sh.cycloid
        ease = sh.ease_cos * (1.0 - c) + w * (u - s2 / (2.0 * PI))
        rate = sh.ease_cos_rate * s + w * (2.0 * s * s)  # d ease / du; 1 - cos(2 pi u) = 2 sin^2(pi u)
        return a0 + (a1 - a0) * ease, (a1 - a0) * rate * f_over_dhalf

    @wp.func
    def feathering(tau: float, d: float, inv_d: float, inv_up: float, sh: BeatShape):
        """Feathering angle [rad], + = leading edge up (see module doc); inv_d = 1 / d, inv_up = 1 / (1 - d)."""
        t = wrap_phase(tau + sh.feather_lead)
        first_half = t < d  # one sine and one power for both half strokes (no divergent branches on the GPU)
        x = wp.where(first_half, t * inv_d, (t - d) * inv_up)
        half = wp.where(first_half, -sh.feather_half, sh.feather_half)
        return sh.feather_mid + half * wp.pow(wp.max(sin_pi_unit(x), 0.0), sh.feather_sharpness)

    @wp.func
    def pitching(tau: float, sh: BeatShape):
        """Body pitching about the offset angle [rad], + = head up (see module doc)."""
        return sh.pitch_lo + sh.pitch_range * half_versine(tau - sh.pitch_lag)

    return flapping, feathering, pitching


flapping, feathering, pitching = phase_functions(True)
