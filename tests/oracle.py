"""The float64 oracle beyond manual flight: the paper's controller (section 4.1, eq. 10-14: control points, the
decision every CONTROL_INTERVAL substeps, turn and sharp turn, altitude modes with the glide hysteresis and the
dive, the speed-limit brake) and the ground and obstacle contacts, in NumPy from their specification, around
:func:`warpfly.reference.substep` (which does the wings, the forces, Euler and the phase latching).

One :func:`step` advances a :class:`State` (the kernel's whole state, float64) by one substep, so tests can start
it from the kernel's state every substep and compare the next one field by field (tests/test_oracle.py).
Test-only: it lives in tests/, not in the package.
Angles in radians, CGS units; arrays per butterfly.
"""

from __future__ import annotations

from dataclasses import dataclass, fields

import numpy as np

from warpfly import reference as ref

CONTROL_INTERVAL = 4  # kernels/types.py: the controller decides every 4th substep
BRAKE_GAIN = np.radians(45.0)  # kernels/types.py: head-up offset at twice the speed limit
CLIMB, CRUISE, DESCEND, DIVE, GLIDE, MANUAL = 0, 1, 2, 3, 4, 5  # kernels.types.Mode


@dataclass
class Species:
    """The controller's species parameters per butterfly (radians, CGS), float64."""

    psi_up: np.ndarray
    psi_down: np.ndarray
    psi_drop: np.ndarray
    can_dive: np.ndarray
    can_glide: np.ndarray
    glide_upper: np.ndarray
    glide_lower: np.ndarray
    k_offset: np.ndarray
    turn_rate: np.ndarray
    phi_max: np.ndarray
    flap_max_up: np.ndarray
    flap_max_down: np.ndarray
    flap_min_up: np.ndarray
    flap_min_down: np.ndarray
    freq_max: np.ndarray
    freq_min: np.ndarray

    @classmethod
    def from_species(cls, species, species_id) -> "Species":
        def col(f):
            return np.array([f(species[k]) for k in species_id], dtype=np.float64)

        r = np.radians
        return cls(psi_up=r(col(lambda s: s.psi_up_deg)), psi_down=r(col(lambda s: s.psi_down_deg)),
                   psi_drop=r(col(lambda s: s.psi_drop_deg if s.psi_drop_deg is not None else -90.0)),
                   can_dive=col(lambda s: s.psi_drop_deg is not None), can_glide=col(lambda s: s.flight_type == "gliding"),
                   glide_upper=col(lambda s: s.glide_speed_upper_cm_s or 0.0),
                   glide_lower=col(lambda s: s.glide_speed_lower_cm_s or 0.0), k_offset=col(lambda s: s.k_offset),
                   turn_rate=r(col(lambda s: s.turn_rate_deg_s)), phi_max=r(col(lambda s: s.phi_max_deg)),
                   flap_max_up=r(col(lambda s: s.flap_max_up_deg)), flap_max_down=r(col(lambda s: s.flap_max_down_deg)),
                   flap_min_up=r(col(lambda s: s.flap_min_up_deg)), flap_min_down=r(col(lambda s: s.flap_min_down_deg)),
                   freq_max=col(lambda s: s.freq_max_hz), freq_min=col(lambda s: s.freq_min_hz))


@dataclass
class State(ref.RefState):
    """The kernel's SwarmState (the fields a substep changes): the reference's state and the controller's."""

    mode: np.ndarray
    sharp: np.ndarray
    cp_index: np.ndarray
    cp_passed: np.ndarray
    cmd: np.ndarray  # (N, 4): up, down, freq, offset
    cmd_hold: np.ndarray
    cmd_hold_angle: np.ndarray
    bearing: np.ndarray
    edge: np.ndarray | None = None  # (the oracle's output) on an obstacle's surface to rounding: contact ambiguous

    def copy(self) -> "State":
        return State(**{f.name: None if getattr(self, f.name) is None else getattr(self, f.name).copy()
                        for f in fields(self)})


@dataclass
class World:
    """Control points (CSR as the kernel's SwarmControl), manual inputs, speed limits and the contacts."""

    cp_points: np.ndarray  # (M, 4)
    cp_start: np.ndarray
    cp_count: np.ndarray
    cp_loop: np.ndarray
    speed_limit: np.ndarray
    manual: dict  # up, down, freq, offset, yaw, hold, hold_angle (reference.substep's ctl)
    ground_z: float
    obstacles: np.ndarray  # (K, 4): centre, radius
    obstacle_height: np.ndarray  # (K,): cylinders' height, < 0 for spheres


def from_swarm(swarm) -> tuple[ref.RefParams, Species, State, World]:
    """The oracle's parameters, state and world (float64) copied from a :class:`warpfly.swarm.Swarm`."""
    s, c, b = swarm.state, swarm.control, swarm.bounds
    f = lambda a: a.numpy().astype(np.float64)  # noqa: E731
    i = lambda a: a.numpy().copy()  # noqa: E731
    P = ref.RefParams.from_species(swarm.species, swarm.species_id_np)
    S = Species.from_species(swarm.species, swarm.species_id_np)
    st = State(pos=f(s.pos), vel=f(s.vel), phase=f(s.phase), a0=f(s.stroke_from), a1=f(s.stroke_to),
               freq=f(s.stroke_freq), held=i(s.held), yaw=f(s.yaw), offset=f(s.offset), mode=i(s.mode),
               sharp=i(s.sharp), cp_index=i(s.cp_index), cp_passed=i(s.cp_passed), cmd=f(s.cmd), cmd_hold=i(s.cmd_hold),
               cmd_hold_angle=f(s.cmd_hold_angle), bearing=f(s.bearing), pitch=f(s.pitch), pitch_rate=f(s.pitch_rate))
    manual = {k: f(getattr(c, k)) for k in ("up", "down", "freq", "offset", "yaw", "hold_angle")}
    manual["hold"] = i(c.hold)
    w = World(cp_points=f(c.cp_points), cp_start=i(c.cp_start), cp_count=i(c.cp_count), cp_loop=i(c.cp_loop),
              speed_limit=f(c.speed_limit), manual=manual, ground_z=float(b.ground_z),
              obstacles=f(b.obstacles)[: b.n_obstacles], obstacle_height=f(b.obstacle_height)[: b.n_obstacles])
    return P, S, st, w


# ---------------------------------------------------------------------- the controller (section 4.1)
def target_angles(p, yaw, target):
    """phi_h: signed horizontal angle from the heading to the target, in (-pi, pi] (0 for a target straight
    above or below: no way to turn); psi_v: its elevation."""
    d = target - p
    phi_h = np.angle(np.exp(1j * (np.arctan2(d[:, 1], d[:, 0]) - yaw)))  # wrapped
    phi_h = np.where((d[:, 0] == 0) & (d[:, 1] == 0), 0.0, phi_h)
    psi_v = np.arctan2(d[:, 2], np.hypot(d[:, 0], d[:, 1]))
    return phi_h, psi_v


def altitude_mode(S: Species, psi_v, speed, prev):
    """Climb above psi_up, descend below psi_down (dive below psi_drop if the species dives), cruise between;
    a gliding species glides in cruise above its upper target speed and keeps gliding down to the lower one."""
    mode = np.where(psi_v > S.psi_up, CLIMB, np.where(psi_v < S.psi_down, DESCEND, CRUISE))
    mode = np.where((mode == DESCEND) & (S.can_dive != 0) & (psi_v < S.psi_drop), DIVE, mode)
    gliding = np.where(prev == GLIDE, speed >= S.glide_lower, speed > S.glide_upper)
    return np.where((S.can_glide != 0) & (mode == CRUISE) & gliding, GLIDE, mode)


def mode_command(S: Species, mode, psi_v):
    """Eq. (10)-(14): (up, down, freq, offset) (N, 4), hold, hold angle."""
    s = (psi_v - S.psi_down) / (S.psi_up - S.psi_down)
    cruise = (mode == CRUISE) | (mode == GLIDE)
    low = (mode == DESCEND) | (mode == DIVE)
    up = np.where(cruise, S.flap_min_up + (S.flap_max_up - S.flap_min_up) * s, np.where(low, S.flap_min_up, S.flap_max_up))
    down = np.where(cruise, S.flap_min_down + (S.flap_max_down - S.flap_min_down) * s,
                    np.where(low, S.flap_min_down, S.flap_max_down))
    freq = np.where(cruise, S.freq_min + (S.freq_max - S.freq_min) * s, np.where(low, S.freq_min, S.freq_max))
    offset = np.where(cruise, S.k_offset * psi_v, np.where(low, S.k_offset * S.psi_down, S.k_offset * S.psi_up))
    hold = ((mode == GLIDE) | (mode == DIVE)).astype(int)
    hold_angle = np.where(mode == DIVE, S.flap_max_up, 0.0)
    return np.stack([up, down, freq, offset], -1), hold, hold_angle


def turn(S: Species, yaw, phi_h, sharp, held, tau, d, f_cur, dt):
    """Turning towards phi_h at the turning rate, in a sharp turn fast enough to face the target by the end of
    this downstroke. Returns (yaw wrapped to (-pi, pi], phi_h after the turn)."""
    rate = S.turn_rate
    fast = (sharp != 0) & (held == 0) & (tau < d) & (f_cur > 0)
    remaining = np.maximum((d - tau) / np.where(f_cur > 0, f_cur, 1.0), dt)
    rate = np.where(fast, np.maximum(rate, np.abs(phi_h) / remaining), rate)
    step = np.clip(phi_h, -rate * dt, rate * dt)
    y = yaw + step
    y = np.where(y > np.pi, y - 2 * np.pi, np.where(y <= -np.pi, y + 2 * np.pi, y))
    return y, phi_h - step


# ---------------------------------------------------------------------- the contacts
def push_out(p, v, w: World):
    """Below the ground: onto it, and no velocity into it; inside a sphere or (between its base and top) a
    vertical cylinder: onto its surface along the way out, and no velocity into it. Also returns, per butterfly,
    whether it lay within float32 rounding of an obstacle's surface (inside or not is then the rounding's call:
    the kernel, in float32, may decide either way; the ground plane z = 0 is exact)."""
    q, u = p.copy(), v.copy()
    edge = np.zeros(len(q), bool)
    below = q[:, 2] < w.ground_z
    q[below, 2] = w.ground_z
    u[below & (u[:, 2] < 0), 2] = 0.0
    for ob, h in zip(w.obstacles, w.obstacle_height):
        c, r = ob[:3], ob[3]
        d = q - c
        margin = 8 * 2.0**-24 * (np.abs(c).max() + r + np.abs(q).max(axis=1))
        if h < 0:
            nrm_len = np.linalg.norm(d, axis=1)
            edge |= np.abs(nrm_len - r) < margin
            inside = (nrm_len < r) & (nrm_len > 1e-6)
            nrm = d / np.where(nrm_len > 0, nrm_len, 1.0)[:, None]
        else:
            nrm_len = np.hypot(d[:, 0], d[:, 1])
            edge |= (np.abs(nrm_len - r) < margin) & (d[:, 2] >= -margin) & (d[:, 2] <= h + margin)
            inside = (d[:, 2] >= 0) & (d[:, 2] <= h) & (nrm_len < r) & (nrm_len > 1e-6)
            nrm = np.column_stack([d[:, 0], d[:, 1], np.zeros(len(d))]) / np.where(nrm_len > 0, nrm_len, 1.0)[:, None]
        if h < 0:
            q = np.where(inside[:, None], c + nrm * r, q)
        else:
            q = np.where(inside[:, None], np.column_stack([c[0] + nrm[:, 0] * r, c[1] + nrm[:, 1] * r, q[:, 2]]), q)
        vn = np.sum(u * nrm, axis=1)
        u = np.where((inside & (vn < 0))[:, None], u - nrm * vn[:, None], u)
    return q, u, edge


# ---------------------------------------------------------------------- one substep
def step(P: ref.RefParams, S: Species, st: State, w: World, k: int, coeff, dt: float = 1.0 / 12000.0) -> State:
    """Substep number ``k`` (global: the decision falls on every CONTROL_INTERVAL-th) from state ``st``."""
    new = st.copy()
    n_cp = w.cp_count
    auto = n_cp > 0
    c = w.cp_points[np.where(auto, w.cp_start + st.cp_index, 0)]
    # the control point reached: the next one (after the last: the first again if the sequence loops)
    reached = auto & (np.sum((st.pos - c[:, :3]) ** 2, axis=1) < c[:, 3] ** 2)
    nxt = np.where(st.cp_index + 1 < n_cp, st.cp_index + 1, np.where(w.cp_loop != 0, 0, st.cp_index))
    new.cp_index = np.where(reached, nxt, st.cp_index)
    new.cp_passed = st.cp_passed + reached
    c = np.where(reached[:, None], w.cp_points[np.where(auto, w.cp_start + new.cp_index, 0)], c)
    # the decision (every CONTROL_INTERVAL substeps, before the first one, and when a point is reached)
    decide = auto & (reached | (k % CONTROL_INTERVAL == 0) | (st.cmd_hold < 0))
    speed = np.linalg.norm(st.vel, axis=1)
    phi_h, psi_v = target_angles(st.pos, st.yaw, c[:, :3])
    mode = altitude_mode(S, psi_v, speed, st.mode)
    cmd, hold, hold_angle = mode_command(S, mode, psi_v)
    limit = w.speed_limit
    over = np.where(limit > 0, speed / np.where(limit > 0, limit, 1.0) - 1.0, 0.0)
    cmd[:, 3] += np.where(limit > 0, BRAKE_GAIN * np.clip(over, 0.0, 1.0), 0.0)
    # the decision is kept in the state, float32 (the arrival at a hold angle compares stored angles exactly)
    cmd, hold_angle = cmd.astype(np.float32).astype(np.float64), hold_angle.astype(np.float32).astype(np.float64)
    new.mode = np.where(decide, mode, np.where(auto, st.mode, MANUAL))
    new.cmd = np.where(decide[:, None], cmd, st.cmd)
    new.cmd_hold = np.where(decide, hold, st.cmd_hold)
    new.cmd_hold_angle = np.where(decide, hold_angle, st.cmd_hold_angle)
    bearing = np.where(decide, phi_h, st.bearing)
    yaw, bearing_after = turn(S, st.yaw, bearing, st.sharp, st.held, st.phase, P.d, st.freq, dt)
    new.bearing = np.where(auto, bearing_after, st.bearing)
    m = w.manual
    ctl = {"up": np.where(auto, new.cmd[:, 0], m["up"]), "down": np.where(auto, new.cmd[:, 1], m["down"]),
           "freq": np.where(auto, new.cmd[:, 2], m["freq"]), "offset": np.where(auto, new.cmd[:, 3], m["offset"]),
           "yaw": np.where(auto, yaw, m["yaw"]), "hold": np.where(auto, new.cmd_hold, m["hold"]),
           "hold_angle": np.where(auto, new.cmd_hold_angle, m["hold_angle"])}
    # wings, forces, Euler (8)(9) and the phase latching: the reference's substep
    r = ref.substep(P, st, ctl, coeff, dt)
    new.pos, new.vel, new.edge = push_out(r.pos, r.vel, w)
    new.phase, new.a0, new.a1, new.freq, new.held, new.yaw, new.offset = r.phase, r.a0, r.a1, r.freq, r.held, r.yaw, r.offset
    new.pitch, new.pitch_rate = r.pitch, r.pitch_rate
    # a downstroke that starts with the target |phi_h| >= phi_max is a sharp turn; the upstroke ends it
    moving = st.held == 0
    tau = st.phase + st.freq * dt
    bottom = moving & (st.phase < P.d) & (tau >= P.d)
    top = moving & ~bottom & (tau >= 1.0)
    new.sharp = np.where(bottom, 0, np.where(top, (np.abs(new.bearing) >= S.phi_max) & auto, st.sharp)).astype(int)
    return new
