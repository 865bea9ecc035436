"""The fused flight substep kernel: section 3.2.3, eq. (6)-(9), with the controller of section 4.1.

One thread per butterfly; each launch advances ``n_substeps`` explicit-Euler steps of dt = 1/12000 s with the
whole state in registers, and writes it back once. Per substep:

1. behaviour control (kernels/control.py): control points, turn / sharp turn, altitude mode, eq. (10)-(14);
   butterflies without control points take amplitude, frequency, offset and yaw from the ``ctl_*`` inputs;
2. wing kinematics at the beat phase (kernels/kinematics.py), body orientation prescribed:
   yaw from the controller, pitch = offset + pitching function;
3. lift and drag on the right and left wing at the representative point (kernels/aero.py, eq. 1-5);
4. f = F_r + F_l + M g (7), then explicit Euler exactly as (8)(9):
   v(t+dt) = v(t) + f(t)/M dt,  p(t+dt) = p(t) + v(t) dt;
5. the beat phase advances by the current frequency and wraps; new amplitudes and frequency are latched at
   half-stroke boundaries, so no angle ever jumps.

Frames: world z up. Body frame x forward, y left, z up; R_body = R_z(yaw) R_y(-pitch) (pitch + = head up).
A wing of side s (+1 left, -1 right) flapped by phi has span (0, s cos phi, sin phi); its upper-surface normal
before feathering is n0 = (0, -s sin phi, cos phi); feathering beta (+ = leading edge up) about the leading edge
gives the normal n = cos(beta) n0 - sin(beta) x and the flapping velocity of p is v_w = l k_p dphi/dt n0 (eq. 5).
"""

import warp as wp

from warpfly.modes import Mode

from .aero import force_functions
from .control import SpeciesParams, altitude_mode, mode_command, target_angles, wrap_angle
from .kinematics import half_stroke_phase, phase_functions

wp.set_module_options({"enable_backward": False})

GRAVITY = wp.constant(980.0)  # [cm/s^2]
MAX_SPEED = wp.constant(5000.0)  # [cm/s]: faster than this is numerical blow-up, not flight
# The controller's decision (target angles, altitude mode, eq. 10-14) is re-evaluated every CONTROL_INTERVAL
# substeps (3 kHz; the paper does not say at which rate its controller runs), and at once when a control point
# is reached. The reach test, the turn (at the turning rate) and the physics run every substep.
CONTROL_INTERVAL = wp.constant(4)


@wp.struct
class SwarmState:
    """What changes, one entry per butterfly (structure of arrays)."""

    pos: wp.array(dtype=wp.vec3)  # centre of mass [cm]
    vel: wp.array(dtype=wp.vec3)  # [cm/s]
    phase: wp.array(dtype=float)  # beat phase tau in [0, 1), 0 = top of the stroke
    stroke_from: wp.array(dtype=float)  # flapping angle at the start of the current half stroke [rad]
    stroke_to: wp.array(dtype=float)  # flapping angle at its end [rad]
    stroke_freq: wp.array(dtype=float)  # beat frequency of the current half stroke [Hz]
    held: wp.array(dtype=int)  # 1: wings held still (phase frozen at a half-stroke boundary)
    yaw: wp.array(dtype=float)  # heading [rad], 0 = +x, counter-clockwise seen from above
    offset: wp.array(dtype=float)  # offset angle of the body pitch [rad]
    mode: wp.array(dtype=int)  # warpfly.modes.Mode
    sharp: wp.array(dtype=int)  # 1: sharp turn in progress (this downstroke)
    cp_index: wp.array(dtype=int)  # index of the current control point in the butterfly's sequence
    cp_passed: wp.array(dtype=int)  # control points reached so far
    cmd: wp.array(dtype=wp.vec4)  # the controller's last decision: up, down [rad], frequency [Hz], offset [rad]
    cmd_hold: wp.array(dtype=int)  # ... wings held (dive, glide): 1, and -1 before the first decision
    cmd_hold_angle: wp.array(dtype=float)  # ... [rad]
    bearing: wp.array(dtype=float)  # phi_h at the last decision, minus the turns since [rad]
    # outputs of the last substep (for trajectories and rendering)
    flap: wp.array(dtype=float)  # flapping angle [rad]
    feather: wp.array(dtype=float)  # feathering angle [rad]
    pitch: wp.array(dtype=float)  # body pitch, offset + pitching [rad]
    status: wp.array(dtype=int)  # 0 ok, 1 blown up (NaN or speed above MAX_SPEED)


@wp.struct
class SwarmControl:
    """What steers: control-point sequences (CSR) and the manual inputs, one entry per butterfly."""

    cp_points: wp.array(dtype=wp.vec4)  # all sequences back to back: centre [cm], radius [cm]
    cp_start: wp.array(dtype=int)  # first point of butterfly i's sequence in cp_points
    cp_count: wp.array(dtype=int)  # number of points (0: manual control)
    cp_loop: wp.array(dtype=int)  # 1: after the last point, start again at the first
    up: wp.array(dtype=float)  # manual: upper flapping angle [rad]
    down: wp.array(dtype=float)  # manual: lower flapping angle [rad]
    freq: wp.array(dtype=float)  # manual: beat frequency [Hz]
    offset: wp.array(dtype=float)  # manual: offset angle [rad]
    yaw: wp.array(dtype=float)  # manual: heading [rad]
    hold: wp.array(dtype=int)  # manual: 1 = hold the wings still at hold_angle
    hold_angle: wp.array(dtype=float)  # manual, and perched: wing angle [rad]
    speed_limit: wp.array(dtype=float)  # [cm/s]; above it the controller raises the head to brake (<= 0: none)
    perch: wp.array(dtype=int)  # 1: standing (on a flower): no flight; the wings follow hold_angle


@wp.struct
class WorldBounds:
    """Hard constraints of the world: the ground and solid obstacles (spheres and vertical cylinders)."""

    ground_z: float  # [cm]
    obstacles: wp.array(dtype=wp.vec4)  # centre [cm] (cylinders: centre of the base), radius [cm]
    obstacle_height: wp.array(dtype=float)  # cylinders: height above the base [cm]; spheres: < 0
    n_obstacles: int


BRAKE_GAIN = wp.constant(0.7853981)  # head-up offset at twice the speed limit [rad] (45 deg)


@wp.func
def push_out(p: wp.vec3, v: wp.vec3, bounds: WorldBounds):
    """Keeps a butterfly out of the ground and the obstacles: projects p onto the surface it entered and
    removes the velocity component into it (an inelastic contact; the paper's free flight has no contact)."""
    q = p
    u = v
    if q[2] < bounds.ground_z:
        q = wp.vec3(q[0], q[1], bounds.ground_z)
        if u[2] < 0.0:
            u = wp.vec3(u[0], u[1], 0.0)
    for k in range(bounds.n_obstacles):
        ob = bounds.obstacles[k]
        c = wp.vec3(ob[0], ob[1], ob[2])
        h = bounds.obstacle_height[k]
        d = q - c
        if h < 0.0:  # sphere
            dist = wp.length(d)
            if dist < ob[3] and dist > 1.0e-6:
                nrm = d / dist
                q = c + nrm * ob[3]
                vn = wp.dot(u, nrm)
                if vn < 0.0:
                    u = u - nrm * vn
        elif d[2] >= 0.0 and d[2] <= h:  # vertical cylinder
            dist = wp.sqrt(d[0] * d[0] + d[1] * d[1])
            if dist < ob[3] and dist > 1.0e-6:
                nrm = wp.vec3(d[0] / dist, d[1] / dist, 0.0)
                q = wp.vec3(c[0] + nrm[0] * ob[3], c[1] + nrm[1] * ob[3], q[2])
                vn = wp.dot(u, nrm)
                if vn < 0.0:
                    u = u - nrm * vn
    return q, u


@wp.func
def body_to_world(fwd: wp.vec3, left: wp.vec3, up: wp.vec3, b: wp.vec3):
    return fwd * b[0] + left * b[1] + up * b[2]


def advance_function(phase_polynomials: bool = True, force_polynomials: bool = True):
    """The Python function of the fused kernel, with the phase functions' sines and cosines and Dickinson's
    coefficients from polynomials (kernels/special.py, kernels/aero.py) or from libm / the hardware's functions:
    one source for :data:`advance` (polynomials: faster on the CPU, BENCHMARKS.md, fifth pass) and the fast-math
    CUDA kernel of kernels/flight_fast.py (hardware sine and cosine)."""
    flapping, feathering, pitching = phase_functions(phase_polynomials)
    _, wing_force = force_functions(force_polynomials)

    def advance(
        # Model:
        species: wp.array(dtype=SpeciesParams),
        species_id: wp.array(dtype=int),
        coeff_model: int,
        table_cl: wp.array(dtype=float),
        table_cd: wp.array(dtype=float),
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
        sid = species_id[i]
        sp = species[sid]
        d = sp.downstroke_fraction
        inv_d = 1.0 / d  # divisions hoisted out of the substep loop
        inv_up = 1.0 / (1.0 - d)
        dt_over_m = dt / sp.mass
        weight = -sp.mass * GRAVITY
        max_offset_step = sp.offset_rate * dt
        lp = sp.wing_length * sp.k_p  # distance of the representative point p from the root [cm]

        p = state.pos[i]
        v = state.vel[i]
        tau = state.phase[i]
        a0 = state.stroke_from[i]
        a1 = state.stroke_to[i]
        f_cur = state.stroke_freq[i]
        held = state.held[i]
        yaw = state.yaw[i]
        offset = state.offset[i]
        mode = state.mode[i]
        sharp = state.sharp[i]
        cp_i = state.cp_index[i]
        passed = state.cp_passed[i]

        if ctl.perch[i] != 0:  # standing: no flight; wings held at the angle the behaviour animates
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
            state.offset[i] = 0.0
            state.sharp[i] = 0
            return

        n_cp = ctl.cp_count[i]
        speed_limit = ctl.speed_limit[i]
        cp0 = ctl.cp_start[i]
        loop = ctl.cp_loop[i]

        blown = int(0)

        cy = wp.cos(yaw)  # the heading's cosine and sine, recomputed when it turns
        sy = wp.sin(yaw)

        # the controller's last decision (re-evaluated every CONTROL_INTERVAL substeps and whenever a point is reached)
        cmd = state.cmd[i]
        c_up = cmd[0]
        c_down = cmd[1]
        c_freq = cmd[2]
        c_offset = cmd[3]
        c_hold = state.cmd_hold[i]
        c_hold_angle = state.cmd_hold_angle[i]
        phi_h = state.bearing[i]
        c = wp.vec4(0.0)  # the current control point, reloaded only when it changes
        if n_cp > 0:
            c = ctl.cp_points[cp0 + cp_i]

        for k in range(n_substeps):
            # ---- 1. behaviour control (section 4.1)
            up = c_up
            down = c_down
            freq = c_freq
            offset_target = c_offset
            hold = c_hold
            hold_angle = c_hold_angle
            if n_cp > 0:
                centre = wp.vec3(c[0], c[1], c[2])
                to_c = p - centre
                refresh = (step0 + k) % CONTROL_INTERVAL == 0 or c_hold < 0
                if wp.dot(to_c, to_c) < c[3] * c[3]:  # inside the control point's sphere: next one
                    passed += 1
                    if cp_i + 1 < n_cp:
                        cp_i += 1
                    elif loop != 0:
                        cp_i = 0
                    c = ctl.cp_points[cp0 + cp_i]
                    centre = wp.vec3(c[0], c[1], c[2])
                    refresh = True
                if refresh:
                    speed = wp.length(v)
                    psi_v = float(0.0)
                    phi_h, psi_v = target_angles(p, cy, sy, centre)
                    spr = species[sid]  # loaded here, not kept in registers through the substeps
                    mode = altitude_mode(spr, psi_v, speed, mode)
                    c_up, c_down, c_freq, c_offset, c_hold, c_hold_angle = mode_command(spr, mode, psi_v)
                    if speed_limit > 0.0:  # speed control near targets (the paper's future work): head up to brake
                        over = speed / speed_limit - 1.0
                        c_offset += BRAKE_GAIN * wp.clamp(over, 0.0, 1.0)
                up = c_up
                down = c_down
                freq = c_freq
                offset_target = c_offset
                hold = c_hold
                hold_angle = c_hold_angle
                rate = sp.turn_rate
                if sharp != 0 and held == 0 and tau < d and f_cur > 0.0:
                    # sharp turn: face the target by the end of this downstroke (section 2, observation 2)
                    remaining = wp.max((d - tau) / f_cur, dt)
                    rate = wp.max(rate, wp.abs(phi_h) / remaining)
                step = wp.clamp(phi_h, -rate * dt, rate * dt)
                yaw = wrap_angle(yaw + step)
                cy = wp.cos(yaw)
                sy = wp.sin(yaw)
                phi_h -= step  # the target's bearing after this turn (refreshed with the decision)
            else:  # manual inputs, read where they are used (not held in registers through the substeps)
                up = ctl.up[i]
                down = ctl.down[i]
                freq = ctl.freq[i]
                offset_target = ctl.offset[i]
                hold = ctl.hold[i]
                hold_angle = ctl.hold_angle[i]
                mode = int(Mode.MANUAL)
                yaw_in = ctl.yaw[i]
                if yaw_in != yaw:  # a manual heading is set per launch: its cosine and sine are kept while it holds
                    yaw = yaw_in
                    cy = wp.cos(yaw)
                    sy = wp.sin(yaw)
            offset += wp.clamp(offset_target - offset, -max_offset_step, max_offset_step)

            # ---- 2. wing and body kinematics (section 3.2.1)
            u, inv_half = half_stroke_phase(tau, d, inv_d, inv_up)
            omega = float(0.0)
            if held != 0:
                phi = a1
            else:
                phi, omega = flapping(a0, a1, u, f_cur * inv_half, sp.flap_cycloid)
            beta = feathering(tau, d, inv_d, inv_up, sp.feather_lead, sp.feather_sharpness, sp.feather_up, sp.feather_down)
            theta = offset + pitching(tau, sp.pitch_lag, sp.pitch_up, sp.pitch_down)

            ct = wp.cos(theta)
            st = wp.sin(theta)
            fwd = wp.vec3(ct * cy, ct * sy, st)
            left = wp.vec3(-sy, cy, 0.0)
            upv = wp.vec3(-st * cy, -st * sy, ct)

            # ---- 3. forces on both wings (section 3.2.2), in the body frame: v is turned into it once and the sum
            # of the two wings' forces back once (eq. 1-5 hold in any frame; this saves two frame changes per wing)
            cphi = wp.cos(phi)
            sphi = wp.sin(phi)
            cb = wp.cos(beta)
            sb = wp.sin(beta)
            v_b = wp.vec3(wp.dot(v, fwd), wp.dot(v, left), wp.dot(v, upv))
            f_b = wp.vec3(0.0)
            for side in range(2):
                s = 1.0 - 2.0 * float(side)  # +1 left, -1 right
                n0 = wp.vec3(0.0, -s * sphi, cphi)
                n_b = n0 * cb - wp.vec3(sb, 0.0, 0.0)
                force = wing_force(v_b, n0 * (lp * omega), n_b, sp.wing_area, coeff_model, table_cl, table_cd)  # (5)
                f_b += force
            f = body_to_world(fwd, left, upv, f_b) + wp.vec3(0.0, 0.0, weight)  # (7): F_r + F_l + M g

            # ---- 4. explicit Euler (8)(9)
            p = p + v * dt  # (9) uses v(t)
            v = v + f * dt_over_m  # (8)
            p, v = push_out(p, v, bounds)

            # ---- 5. beat phase and half-stroke latching
            if held != 0:
                if hold == 0:  # release: start the next half stroke from the held angle
                    held = 0
                    a0 = a1
                    f_cur = freq
                    if tau < d:
                        a1 = down
                    else:
                        a1 = up
            else:
                tau_new = tau + f_cur * dt
                boundary = int(0)
                if tau < d and tau_new >= d:  # bottom: the upstroke begins
                    boundary = 1
                    tau_new = wp.max(tau_new, d)
                    a0 = a1
                    a1 = up
                    sharp = 0
                elif tau_new >= 1.0:  # top: the next downstroke begins
                    boundary = 1
                    tau_new = tau_new - 1.0
                    if tau_new >= d:
                        tau_new = 0.0
                    a0 = a1
                    a1 = down
                    sharp = int(wp.abs(phi_h) >= sp.phi_max and n_cp > 0)
                if boundary != 0:
                    if hold != 0:
                        a1 = hold_angle
                        if a0 == hold_angle:  # arrived: freeze at this boundary
                            held = 1
                            a1 = a0
                            tau_new = wp.where(tau_new < d, 0.0, d)
                    else:
                        f_cur = freq
                tau = tau_new

            if not (wp.dot(v, v) < MAX_SPEED * MAX_SPEED):  # also catches NaN
                blown = 1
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
        state.mode[i] = mode
        state.sharp[i] = sharp
        state.cp_index[i] = cp_i
        state.cp_passed[i] = passed
        state.cmd[i] = wp.vec4(c_up, c_down, c_freq, c_offset)
        state.cmd_hold[i] = c_hold
        state.cmd_hold_angle[i] = c_hold_angle
        state.bearing[i] = phi_h
        # the angles of the state as it now is (also for n_substeps = 0, which initialises them)
        u_end, inv_end = half_stroke_phase(tau, d, inv_d, inv_up)
        phi_end, omega_end = flapping(a0, a1, u_end, 0.0, sp.flap_cycloid)
        if held != 0:
            phi_end = a1
        state.flap[i] = phi_end
        state.feather[i] = feathering(tau, d, inv_d, inv_up, sp.feather_lead, sp.feather_sharpness, sp.feather_up,
                                      sp.feather_down)
        state.pitch[i] = offset + pitching(tau, sp.pitch_lag, sp.pitch_up, sp.pitch_down)
        if blown != 0:
            state.status[i] = 1
            wp.atomic_add(blowup_count, 0, 1)

    return advance


# sm_90: 194 -> 128 registers, 1.25e10 -> 1.78e10 substeps/s (flight alone, 1e6, H100; BENCHMARKS.md)
advance = wp.kernel(advance_function(True, True), name="advance", cuda_max_registers=128)
