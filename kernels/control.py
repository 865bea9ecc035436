"""Behaviour control (section 4.1, eq. 10-14): heading (turn / sharp turn) and altitude modes.

Evaluated inside the fused flight kernel (kernels/flight.py), so that turning rates and the one-downstroke sharp
turn are resolved at the model's 12 kHz, not at the video rate.
"""

import warp as wp

from .special import atan2
from .types import MODULE_OPTIONS, Mode, SpeciesParams, SwarmControl

wp.set_module_options(MODULE_OPTIONS)


@wp.func
def target_angles(p: wp.vec3, hx: float, hy: float, target: wp.vec3):
    """phi_h (signed horizontal angle from the heading (hx, hy) = (cos yaw, sin yaw) to the target) and psi_v
    (elevation of the target) [rad], by the polynomial atan2 of kernels/special.py."""
    d = target - p
    phi_h = atan2(hx * d[1] - hy * d[0], hx * d[0] + hy * d[1])
    psi_v = atan2(d[2], wp.sqrt(d[0] * d[0] + d[1] * d[1]))
    return phi_h, psi_v


@wp.func
def altitude_mode(sp: SpeciesParams, psi_v: float, speed: float, mode_prev: int):
    """Altitude mode for elevation psi_v [rad]; GLIDE with the upper/lower target speeds as hysteresis."""
    mode = int(Mode.CRUISE)
    if psi_v > sp.psi_up:
        mode = int(Mode.CLIMB)
    elif psi_v < sp.psi_down:
        mode = int(Mode.DESCEND)
        if sp.can_dive != 0 and psi_v < sp.psi_drop:
            mode = int(Mode.DIVE)
    if sp.can_glide != 0 and mode == int(Mode.CRUISE):
        if mode_prev == int(Mode.GLIDE):
            if speed >= sp.glide_lower:
                mode = int(Mode.GLIDE)
        elif speed > sp.glide_upper:
            mode = int(Mode.GLIDE)
    return mode


@wp.func
def mode_command(sp: SpeciesParams, mode: int, psi_v: float):
    """Flapping command of a mode: (up, down, freq, offset, hold, hold_angle), eq. (10)-(14)."""
    up = sp.flap_max_up
    down = sp.flap_max_down
    freq = sp.freq_max
    offset = sp.k_offset * sp.psi_up  # (13) climb
    hold = int(0)
    hold_angle = float(0.0)
    if mode == int(Mode.CRUISE) or mode == int(Mode.GLIDE):
        s = (psi_v - sp.psi_down) / (sp.psi_up - sp.psi_down)
        up = sp.flap_min_up + (sp.flap_max_up - sp.flap_min_up) * s  # (10)
        down = sp.flap_min_down + (sp.flap_max_down - sp.flap_min_down) * s  # (10)
        freq = sp.freq_min + (sp.freq_max - sp.freq_min) * s  # (11)
        offset = sp.k_offset * psi_v  # (12)
        if mode == int(Mode.GLIDE):
            hold = 1
            hold_angle = 0.0  # wings fixed horizontal
    elif mode == int(Mode.DESCEND) or mode == int(Mode.DIVE):
        up = sp.flap_min_up
        down = sp.flap_min_down
        freq = sp.freq_min
        offset = sp.k_offset * sp.psi_down  # (14), also in dive
        if mode == int(Mode.DIVE):
            hold = 1
            hold_angle = sp.flap_max_up  # wings raised to up_max and held
    return up, down, freq, offset, hold, hold_angle


@wp.func
def wrap_angle(y: float):
    """An angle [rad] brought back into (-pi, pi] after a small step."""
    if y > 3.14159265358979:
        return y - 6.28318530717959
    if y <= -3.14159265358979:
        return y + 6.28318530717959
    return y


@wp.struct
class Decision:
    """The controller's state the flight kernel carries through a launch's substeps: the target and the last
    decision, its fields written in place in the decision's branch (locals rebound in a branch are merged with a
    select after it, on every substep)."""

    c: wp.vec4  # the current control point (centre, radius), reloaded only when it changes
    cp_i: int
    passed: int
    phi_h: float  # the target's bearing at the last decision, minus the turns since [rad]
    mode: int
    cmd: wp.vec4  # (up, down, freq, offset)
    hold: int
    hold_angle: float


@wp.func
def inside(c: wp.vec4, p: wp.vec3):
    """Whether p is inside the control point's sphere (centre, radius ``c``)."""
    to_c = p - wp.vec3(c[0], c[1], c[2])
    return wp.dot(to_c, to_c) < c[3] * c[3]


@wp.func
def next_point(cp_i: int, passed: int, n_cp: int, loop: int, cp0: int, ctl: SwarmControl):
    """The next point of the sequence after point ``cp_i`` (after the last: the first again if it loops). Returns
    (point, index, passed + 1)."""
    i_next = cp_i
    if cp_i + 1 < n_cp:
        i_next = cp_i + 1
    elif loop != 0:
        i_next = 0
    return ctl.cp_points[cp0 + i_next], i_next, passed + 1
