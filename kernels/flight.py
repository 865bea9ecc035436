"""The fused flight substep kernel: section 3.2.3, eq. (6)-(9), with the controller of section 4.1.

One thread per butterfly; each launch advances ``n_substeps`` explicit-Euler steps of dt = 1/12000 s with the
whole state in registers, and writes it back once. Per substep, each stage a ``@wp.func`` below:

1. behaviour control (:func:`reach_next`, :func:`decide`, :func:`turn`; kernels/control.py): control points,
   turn / sharp turn, altitude mode, eq. (10)-(14); butterflies without control points take amplitude,
   frequency, offset and yaw from the manual inputs (:func:`manual_command`);
2. wing kinematics at the beat phase (kernels/kinematics.py), body orientation: yaw from the controller, pitch
   = offset + pitching function (the paper), or with the species' dynamic pitch a state driven towards it;
3. lift and drag on the right and left wing at the representative point (kernels/aero.py, eq. 1-5), and their
   moment about the centre of mass;
4. f = F_r + F_l + M g (7), then explicit Euler exactly as (8)(9) (:func:`explicit_euler`), then the ground
   and obstacle contacts (kernels/contacts.py :func:`push_out`); a dynamic pitch advances by :func:`pitch_dynamics`;
5. the beat phase advances by the current frequency and wraps; new amplitudes and frequency are latched at
   half-stroke boundaries (:func:`next_phase`), so no angle ever jumps.

Frames: world z up. Body frame x forward, y left, z up; R_body = R_z(yaw) R_y(-pitch) (pitch + = head up).
A wing of side s (+1 left, -1 right) flapped by phi has span (0, s cos phi, sin phi); its upper-surface normal
before feathering is n0 = (0, -s sin phi, cos phi); feathering beta (+ = leading edge up) about the leading edge
gives the normal n = cos(beta) n0 - sin(beta) x and the flapping velocity of p is v_w = l k_p dphi/dt n0 (eq. 5).
"""

import functools

import warp as wp

from .aero import wings_functions
from .contacts import push_out
from .control import Decision, altitude_mode, inside, mode_command, next_point, target_angles, wrap_angle
from .kinematics import BeatShape, beat_shape, half_stroke_phase, phase_functions
from .types import (BRAKE_GAIN, CONTROL_INTERVAL, GRAVITY, MAX_SPEED, MODULE_OPTIONS, ControlKind, LiftDrag, Mode,
                    SpeciesParams, SwarmControl, SwarmState, WorldBounds)

wp.set_module_options(MODULE_OPTIONS)


@wp.func
def perch(state: SwarmState, ctl: SwarmControl, i: int):
    """A butterfly standing on a flower: no flight; its wings held at the angle the behaviour animates."""
    state.vel[i] = wp.vec3(0.0)
    a = ctl.hold_angle[i]
    state.stroke_from[i] = a
    state.stroke_to[i] = a
    state.held[i] = 1
    state.phase[i] = 0.0
    state.mode[i] = int(Mode.PERCHED)
    state.flap[i] = a
    state.feather[i] = 0.0
    state.pitch[i] = 0.0
    state.pitch_rate[i] = 0.0
    state.offset[i] = 0.0
    state.sharp[i] = 0


@wp.func
def reach_next(c: wp.vec4, p: wp.vec3, cp_i: int, passed: int, n_cp: int, loop: int, cp0: int, ctl: SwarmControl):
    """Section 4.1: inside the current control point's sphere (centre, radius ``c``) the target moves to the next
    point of the sequence (:func:`next_point`). Returns (point, index, passed, reached)."""
    if inside(c, p):
        c_next, i_next, passed_next = next_point(cp_i, passed, n_cp, loop, cp0, ctl)
        return c_next, i_next, passed_next, True
    return c, cp_i, passed, False


@wp.func
def in_loop_zero(k: int):
    """0 for substep k < 2^30, which the compiler cannot prove: an index offset that keeps a load at its place in
    the substep loop (else it is hoisted out of the loop, and its values occupy registers through every substep)."""
    return k >> 30


@wp.func
def decide(species: wp.array(dtype=SpeciesParams), sid: int, p: wp.vec3, v: wp.vec3, cy: float, sy: float, c: wp.vec4,
           mode: int, speed_limit: float, k: int):
    """The controller's decision at substep ``k`` (0: the species row may stay in registers: the precise kernels,
    whose code keeps the CPU's shape) towards control point ``c`` (section 4.1): the target's bearing
    phi_h, the altitude mode and its flapping command, eq. (10)-(14), with the head raised to brake above
    ``speed_limit`` (speed control near targets, the paper's future work). Returns (phi_h, mode,
    (up, down, freq, offset), hold, hold_angle)."""
    speed = wp.length(v)
    psi_v = float(0.0)
    phi_h, psi_v = target_angles(p, cy, sy, wp.vec3(c[0], c[1], c[2]))
    spr = species[sid + in_loop_zero(k)]  # read at each decision, not held in registers through the substeps
    mode_new = altitude_mode(spr, psi_v, speed, mode)
    up, down, freq, offset, hold, hold_angle = mode_command(spr, mode_new, psi_v)
    if speed_limit > 0.0:
        over = speed / speed_limit - 1.0
        offset += BRAKE_GAIN * wp.clamp(over, 0.0, 1.0)
    return phi_h, mode_new, wp.vec4(up, down, freq, offset), hold, hold_angle


@wp.func
def turn(yaw: float, phi_h: float, rate: float, sharp: int, held: int, tau: float, d: float, f_cur: float, dt: float):
    """One substep of turning towards the target's bearing phi_h at the turning ``rate`` [rad/s]; in a sharp turn
    fast enough to face it by the end of this downstroke (section 2, observation 2). Returns (yaw, phi_h after the
    turn)."""
    r = rate
    if sharp != 0 and held == 0 and tau < d and f_cur > 0.0:
        remaining = wp.max((d - tau) / f_cur, dt)
        r = wp.max(r, wp.abs(phi_h) / remaining)
    r_dt = r * dt
    step = wp.clamp(phi_h, r_dt * -1.0, r_dt)  # x * -1: an exact negation, folded into the clamp (-x is 0 - x)
    return wrap_angle(yaw + step), phi_h - step


@wp.func
def manual_command(ctl: SwarmControl, i: int):
    """A butterfly without control points: its command ((up, down, freq, offset), hold, hold_angle) and heading
    from the manual inputs, read where they are used (not held in registers through the substeps)."""
    goal = wp.vec4(ctl.up[i], ctl.down[i], ctl.freq[i], ctl.offset[i])
    return goal, ctl.hold[i], ctl.hold_angle[i], ctl.yaw[i]


@wp.func
def body_axes(theta: float, cy: float, sy: float):
    """The body frame's forward, left and up axes in the world for pitch ``theta`` and heading (cos, sin) = (cy, sy)."""
    ct = wp.cos(theta)
    st = wp.sin(theta)
    return wp.vec3(ct * cy, ct * sy, st), wp.vec3(-sy, cy, 0.0), wp.vec3(-st * cy, -st * sy, ct)


@wp.func
def explicit_euler(p: wp.vec3, v: wp.vec3, f: wp.vec3, dt: float, dt_over_m: float):
    """Eq. (8)(9): p(t + dt) = p(t) + v(t) dt, v(t + dt) = v(t) + f(t) / M dt."""
    return p + v * dt, v + f * dt_over_m


@wp.func
def pitch_dynamics(theta: float, q: float, theta_drive: float, moment: float, sp: SpeciesParams, dt: float):
    """The dynamic body pitch (not in the paper, which prescribes it; docs/calibration.md, "Body pitch"):
    I d2theta/dt2 = M_wings + I omega_n^2 (theta_drive - theta) - I 2 zeta omega_n dtheta/dt, theta_drive = offset +
    pitching (the prescribed curve, now the target of the thorax-abdomen drive), M_wings the head-up moment of the
    wing forces about the centre of mass [dyn cm]; semi-implicit Euler. Returns (theta, dtheta/dt) [rad, rad/s]."""
    acc = sp.pitch_stiffness * (theta_drive - theta) - sp.pitch_damping_rate * q + sp.pitch_inv_inertia * moment
    q_new = q + acc * dt
    return theta + q_new * dt, q_new


@wp.func
def next_phase(tau: float, a0: float, a1: float, f_cur: float, held: int, sharp: int, goal: wp.vec4, hold: int,
               hold_angle: float, d: float, dt: float, phi_h: float, phi_max: float, n_cp: int):
    """The beat phase after one substep, with the half-stroke latching: at a half-stroke boundary the next half
    stroke starts from the angle reached and takes the command's amplitude (``goal`` = (up, down, freq, offset))
    and frequency, or heads for ``hold_angle`` and freezes there (``hold``); held wings start again from where they
    are when the hold is released. A downstroke that starts with the target's bearing |phi_h| >= phi_max is a
    sharp turn (section 4.1; butterflies with control points). Returns (tau, a0, a1, f_cur, held, sharp)."""
    if held != 0:
        if hold == 0:  # release: start the next half stroke from the held angle
            a_next = goal[1]
            if tau >= d:
                a_next = goal[0]
            return tau, a1, a_next, goal[2], 0, sharp
        return tau, a0, a1, f_cur, held, sharp
    tau_new = tau + f_cur * dt
    bottom = tau < d and tau_new >= d
    if not bottom and tau_new < 1.0:  # within a half stroke (most substeps)
        return tau_new, a0, a1, f_cur, held, sharp
    boundary = int(0)
    b0 = a0
    b1 = a1
    s = sharp
    if bottom:  # bottom: the upstroke begins
        boundary = 1
        tau_new = wp.max(tau_new, d)
        b0 = a1
        b1 = goal[0]
        s = 0
    elif tau_new >= 1.0:  # top: the next downstroke begins
        boundary = 1
        tau_new = tau_new - 1.0
        if tau_new >= d:
            tau_new = 0.0
        b0 = a1
        b1 = goal[1]
        s = int(wp.abs(phi_h) >= phi_max and n_cp > 0)
    f_new = f_cur
    h = held
    if boundary != 0:
        if hold != 0:
            b1 = hold_angle
            if b0 == hold_angle:  # arrived: freeze at this boundary
                h = 1
                b1 = b0
                tau_new = wp.where(tau_new < d, 0.0, d)
        else:
            f_new = goal[2]
    return tau_new, b0, b1, f_new, h, s


@functools.cache
def stage_functions(phase_polynomials: bool = True, force_polynomials: bool = True, coefficients: int | None = None,
                    pitch_rate: bool = True):
    """The stages that differ between the kernel's variants (see :func:`advance_function`):
    ``wing_angles`` and ``wings_force`` (kernels/aero.py; fast math: ``wings_force_turned``, which takes the pitch
    and heading instead of the body axes); ``pitch_rate=False``: a prescribed pitch, the rate's terms left out."""
    flapping, feathering, pitching = phase_functions(phase_polynomials)
    exact = phase_polynomials or force_polynomials  # fast math (neither) may reorder the arithmetic
    wings_force = wings_functions(force_polynomials, coefficients, pitch_rate)[0 if exact else 1]

    @wp.func
    def wing_angles(sh: BeatShape, tau: float, a0: float, a1: float, f_cur: float, held: int, offset: float,
                    d: float, inv_d: float, inv_up: float, moving: int):
        """Section 3.2.1: the flapping angle and its rate (0 unless ``moving``: the end-of-launch output), the
        feathering angle and the prescribed body pitch (offset + pitching; the dynamic pitch's drive) at beat
        phase tau [rad, rad/s]."""
        u, inv_half = half_stroke_phase(tau, d, inv_d, inv_up)
        omega = float(0.0)
        phi = a1
        if wp.static(exact):
            if held == 0:
                phi, omega = flapping(a0, a1, u, f_cur * inv_half * float(moving), sh)
        else:  # no branch: held wings have a0 = a1 (next_phase and perch freeze them so), hence a1 and no rate
            phi, omega = flapping(a0, a1, u, f_cur * inv_half * float(moving), sh)
        beta = feathering(tau, d, inv_d, inv_up, sh)
        theta = offset + pitching(tau, sh)
        return phi, omega, beta, theta

    return wing_angles, wings_force


def advance_function(phase_polynomials: bool = True, force_polynomials: bool = True, coefficients: int | None = None,
                     control: int | None = None, pitch: int | None = None):
    """The Python function of the fused kernel, with the phase functions' sines and cosines and Dickinson's
    coefficients from polynomials (kernels/special.py, kernels/aero.py) or from libm / the hardware's functions:
    one source for :data:`advance` (polynomials: the CPU and the precise CUDA kernel) and the fast-math CUDA
    kernel of kernels/flight_fast.py (hardware sine and cosine).

    The other three arguments specialise the kernel at compile time, leaving out the code a swarm does not use
    (:func:`specialised`): ``coefficients`` one :class:`Coefficients` model (the ``lift_drag`` argument's kind is then
    ignored), ``control`` one :class:`ControlKind` (POINTS or MANUAL) for every butterfly, ``pitch`` one :class:`PitchModel` for every
    species. None: chosen per launch, per butterfly and per species at run time (the generic kernel)."""
    pitch_fixed = -1 if pitch is None else int(pitch)
    wing_angles, wings_force = stage_functions(phase_polynomials, force_polynomials, coefficients, pitch_fixed != 0)
    exact = phase_polynomials or force_polynomials  # fast math (neither) may reorder the arithmetic
    points_only = control == int(ControlKind.POINTS)
    manual_only = control == int(ControlKind.MANUAL)

    def advance(
        # Model:
        species: wp.array(dtype=SpeciesParams),
        species_id: wp.array(dtype=int),
        lift_drag: LiftDrag,
        dt: float,
        n_substeps: int,
        first: int,  # this launch covers butterflies first .. first + dim - 1 (CPU threads split the swarm)
        step0: int,  # global index of this launch's first substep (modulo CONTROL_INTERVAL)
        # Control in:
        ctl: SwarmControl,
        bounds: WorldBounds,
        # State in/out:
        state: SwarmState,
        # Out:
        blowup_count: wp.array(dtype=int),
    ):
        i = wp.tid() + first
        if state.status[i] != 0:
            return
        if ctl.perch[i] != 0:
            perch(state, ctl, i)
            return
        sid = species_id[i]
        sp = species[sid]
        d = sp.downstroke_fraction
        inv_d = 1.0 / d  # divisions hoisted out of the substep loop
        inv_up = 1.0 / (1.0 - d)
        if wp.static(not exact):  # one division for both: kept hoisted, where 1 / d alone is redone at each use
            r = 1.0 / (d * (1.0 - d))
            inv_d = (1.0 - d) * r
            inv_up = d * r
        dt_over_m = dt / sp.mass
        weight = -sp.mass * GRAVITY  # precise: in f (7)
        fall = GRAVITY * dt  # fast math: the weight's part of (9) on its own, so that the loop needs no mass
        max_offset_step = sp.offset_rate * dt
        lp = sp.wing_length * sp.k_p  # distance of the representative point p from the root [cm]
        sh = beat_shape(sp.flap_cycloid, sp.feather_lead, sp.feather_sharpness, sp.feather_up, sp.feather_down,
                        sp.pitch_lag, sp.pitch_up, sp.pitch_down)

        p = state.pos[i]
        v = state.vel[i]
        tau = state.phase[i]
        a0 = state.stroke_from[i]
        a1 = state.stroke_to[i]
        f_cur = state.stroke_freq[i]
        held = state.held[i]
        yaw = state.yaw[i]
        offset = state.offset[i]
        sharp = state.sharp[i]
        # the controller's last decision (re-evaluated every CONTROL_INTERVAL substeps and whenever a point is reached)
        dec = Decision()
        dec.mode = state.mode[i]
        dec.cp_i = state.cp_index[i]
        dec.passed = state.cp_passed[i]
        dec.cmd = state.cmd[i]
        dec.hold = state.cmd_hold[i]
        dec.hold_angle = state.cmd_hold_angle[i]
        dec.phi_h = state.bearing[i]

        n_cp = ctl.cp_count[i]
        speed_limit = ctl.speed_limit[i]
        cp0 = ctl.cp_start[i]
        loop = ctl.cp_loop[i]
        if n_cp > 0:
            dec.c = ctl.cp_points[cp0 + dec.cp_i]
        cy = wp.cos(yaw)  # the heading's cosine and sine, recomputed when it turns
        sy = wp.sin(yaw)
        blown = int(0)
        dynamic = sp.pitch_dynamic
        if wp.static(pitch_fixed >= 0):
            dynamic = wp.static(pitch_fixed)
        theta = state.pitch[i]  # the body pitch and its rate (a state only when dynamic)
        q = state.pitch_rate[i]
        if wp.static(pitch_fixed == 0):  # prescribed for every species: no rate (its terms in the forces left out)
            q = float(0.0)

        for k in range(n_substeps):
            # ---- 1. behaviour control (section 4.1)
            goal = dec.cmd
            hold = dec.hold
            hold_angle = dec.hold_angle
            if wp.static(points_only) or (not wp.static(manual_only) and n_cp > 0):
                refresh = (step0 + k) % CONTROL_INTERVAL == 0 or dec.hold < 0
                reached = False
                if wp.static(exact):
                    c_next, i_next, passed_next, reached = reach_next(dec.c, p, dec.cp_i, dec.passed, n_cp, loop, cp0,
                                                                      ctl)
                    dec.c = c_next
                    dec.cp_i = i_next
                    dec.passed = passed_next
                else:  # the next point found in the decision's branch: most substeps take neither
                    reached = inside(dec.c, p)
                if reached or refresh:
                    if wp.static(not exact):
                        if reached:
                            c_next, i_next, passed_next = next_point(dec.cp_i, dec.passed, n_cp, loop, cp0, ctl)
                            dec.c = c_next
                            dec.cp_i = i_next
                            dec.passed = passed_next
                    phi_new, mode_new, cmd_new, hold_new, angle_new = decide(
                        species, sid, p, v, cy, sy, dec.c, dec.mode, speed_limit, wp.static(0 if exact else 1) * k)
                    dec.phi_h = phi_new
                    dec.mode = mode_new
                    dec.cmd = cmd_new
                    dec.hold = hold_new
                    dec.hold_angle = angle_new
                goal = dec.cmd
                hold = dec.hold
                hold_angle = dec.hold_angle
                yaw, phi_turned = turn(yaw, dec.phi_h, sp.turn_rate, sharp, held, tau, d, f_cur, dt)
                dec.phi_h = phi_turned
                cy = wp.cos(yaw)
                sy = wp.sin(yaw)
            else:
                yaw_in = float(0.0)
                goal, hold, hold_angle, yaw_in = manual_command(ctl, i)
                dec.mode = int(Mode.MANUAL)
                if yaw_in != yaw:  # a manual heading is set per launch: its cosine and sine are kept while it holds
                    yaw = yaw_in
                    cy = wp.cos(yaw)
                    sy = wp.sin(yaw)
            offset += wp.clamp(goal[3] - offset, max_offset_step * -1.0, max_offset_step)

            # ---- 2. wing and body kinematics (section 3.2.1)
            phi, omega, beta, theta_drive = wing_angles(sh, tau, a0, a1, f_cur, held, offset, d, inv_d, inv_up, 1)
            if dynamic == 0:
                theta = theta_drive

            # ---- 3. forces on both wings (section 3.2.2), (7): F_r + F_l + M g
            if wp.static(exact):
                fwd, left, upv = body_axes(theta, cy, sy)
                f, moment = wings_force(v, fwd, left, upv, phi, beta, lp, omega, q, sp.pitch_arm, sp.wing_area,
                                        lift_drag)
                f = f + wp.vec3(0.0, 0.0, weight)
            else:
                f, moment = wings_force(v, theta, cy, sy, phi, beta, lp, omega, q, sp.pitch_arm, sp.wing_area,
                                        lift_drag)

            # ---- 4. explicit Euler (8)(9) and the contacts; the dynamic pitch
            p, v = explicit_euler(p, v, f, dt, dt_over_m)
            if wp.static(not exact):
                v = wp.vec3(v[0], v[1], v[2] - fall)
            p, v = push_out(p, v, bounds)
            if dynamic != 0:
                theta, q = pitch_dynamics(theta, q, theta_drive, moment, sp, dt)

            # ---- 5. beat phase and half-stroke latching
            tau, a0, a1, f_cur, held, sharp = next_phase(tau, a0, a1, f_cur, held, sharp, goal, hold, hold_angle, d,
                                                         dt, dec.phi_h, sp.phi_max, n_cp)

            lim = bounds.limit  # a NaN fails every comparison: caught too
            if not (wp.dot(v, v) < MAX_SPEED * MAX_SPEED and wp.abs(p[0]) <= lim and wp.abs(p[1]) <= lim
                    and wp.abs(p[2]) <= lim):
                blown = k + 1
                break

        state.pos[i] = p
        state.vel[i] = v
        state.phase[i] = tau
        state.stroke_from[i] = a0
        state.stroke_to[i] = a1
        state.stroke_freq[i] = f_cur
        state.held[i] = held
        state.yaw[i] = yaw
        state.offset[i] = offset
        state.mode[i] = dec.mode
        state.sharp[i] = sharp
        state.cp_index[i] = dec.cp_i
        state.cp_passed[i] = dec.passed
        state.cmd[i] = dec.cmd
        state.cmd_hold[i] = dec.hold
        state.cmd_hold_angle[i] = dec.hold_angle
        state.bearing[i] = dec.phi_h
        # the angles of the state as it now is (also for n_substeps = 0, which initialises them)
        phi_end, omega_end, beta_end, theta_end = wing_angles(sh, tau, a0, a1, f_cur, held, offset, d, inv_d, inv_up, 0)
        state.flap[i] = phi_end
        state.feather[i] = beta_end
        if dynamic == 0:
            theta = theta_end
        state.pitch[i] = theta
        state.pitch_rate[i] = q
        if blown != 0:
            state.status[i] = 1
            state.blowup_substep[i] = blown
            wp.atomic_add(blowup_count, 0, 1)

    return advance


advance = wp.kernel(advance_function(True, True), name="advance", cuda_max_registers=128)


@functools.cache
def specialised(fast_math: bool, coefficients: int | None = None, control: int | None = None,
                pitch: int | None = None, max_registers: int = 128, grid_stride: bool | None = None) -> wp.Kernel:
    """The flight kernel compiled for one swarm's configuration (see :func:`advance_function`), fast math (hardware
    sines, kernels/flight_fast.py) or precise, in a module of its own so that each variant compiles only when a
    swarm first needs it. Every variant computes what the generic kernel computes (tests/test_flight.py)."""
    tag = "".join("x" if v is None else str(int(v)) for v in (coefficients, control, pitch))
    return wp.kernel(advance_function(not fast_math, not fast_math, coefficients, control, pitch),
                     name=f"advance_{'fast_math' if fast_math else 'precise'}_{tag}_r{max_registers}",
                     cuda_max_registers=max_registers or None, grid_stride=grid_stride, module="unique",
                     module_options={**MODULE_OPTIONS, "fast_math": fast_math})

