"""A float64 NumPy implementation of one flight substep, written from the paper independently of the kernels.

It is the tests' oracle for :mod:`warpfly.kernels.flight` and the vectorised NumPy baseline of ``warpfly bench``.
Where the kernel uses closed forms, this builds the wing orientation from explicit rotation matrices
(body R_z(yaw) R_y(-pitch), flapping R_x(s phi), feathering R_y(-beta)) and the flapping velocity as
omega x r at the representative point, so the two derivations check each other. Manual control only
(the behaviour controller is checked by its own rule tests).

Shapes: every array is per butterfly, (N,) or (N, 3). Angles in radians, CGS units.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import numpy as np

from .coefficients import CoefficientModel, get_coefficients
from .species import Species

RHO = 1.2e-3  # air density [g/cm^3]
G = 980.0  # gravity [cm/s^2]


@dataclass
class RefParams:
    """Per-butterfly species parameters in radians (float64, shape (N,))."""

    mass: np.ndarray
    area: np.ndarray
    length: np.ndarray
    k_p: np.ndarray
    pitch_up: np.ndarray
    pitch_down: np.ndarray
    feather_up: np.ndarray
    feather_down: np.ndarray
    d: np.ndarray
    flap_cycloid: np.ndarray
    feather_lead: np.ndarray
    feather_sharpness: np.ndarray
    pitch_lag: np.ndarray
    offset_rate: np.ndarray
    pitch_dynamic: np.ndarray  # bool: the body pitch is a state (warpfly.species.Shape.pitch_model)
    pitch_omega: np.ndarray  # natural frequency of the pitch drive [rad/s]
    pitch_zeta: np.ndarray  # its damping ratio [-]
    pitch_arm: np.ndarray  # wing root ahead of the centre of mass [cm]
    pitch_inertia: np.ndarray  # moment of inertia about the pitch axis [g cm^2]

    @classmethod
    def from_species(cls, species: list[Species], species_id: np.ndarray) -> "RefParams":
        def col(f):
            return np.array([f(species[k]) for k in species_id], dtype=np.float64)

        r = math.radians
        return cls(
            mass=col(lambda s: s.mass_g),
            area=col(lambda s: s.wing_area_cm2),
            length=col(lambda s: s.wing_length_cm),
            k_p=col(lambda s: s.k_p),
            pitch_up=col(lambda s: r(s.pitch_up_deg)),
            pitch_down=col(lambda s: r(s.pitch_down_deg)),
            feather_up=col(lambda s: r(s.feather_up_deg)),
            feather_down=col(lambda s: r(s.feather_down_deg)),
            d=col(lambda s: s.shape.downstroke_fraction),
            flap_cycloid=col(lambda s: s.shape.flap_cycloid),
            feather_lead=col(lambda s: s.shape.feather_lead),
            feather_sharpness=col(lambda s: s.shape.feather_sharpness),
            pitch_lag=col(lambda s: s.shape.pitch_lag),
            offset_rate=col(lambda s: r(s.shape.offset_rate_deg_s)),
            pitch_dynamic=col(lambda s: s.shape.pitch_model == "dynamic").astype(bool),
            pitch_omega=col(lambda s: 2 * math.pi * s.shape.pitch_frequency_hz),
            pitch_zeta=col(lambda s: s.shape.pitch_damping),
            pitch_arm=col(lambda s: s.shape.pitch_arm_cm),
            pitch_inertia=col(lambda s: s.mass_g * s.shape.pitch_gyration_cm**2),
        )


@dataclass
class RefState:
    """Per-butterfly state (float64), the same quantities as :class:`warpfly.kernels.types.SwarmState`."""

    pos: np.ndarray
    vel: np.ndarray
    phase: np.ndarray
    a0: np.ndarray
    a1: np.ndarray
    freq: np.ndarray
    held: np.ndarray
    yaw: np.ndarray
    offset: np.ndarray
    pitch: np.ndarray  # body pitch [rad] (a state where P.pitch_dynamic)
    pitch_rate: np.ndarray  # [rad/s]

    def copy(self) -> "RefState":
        return RefState(**{f.name: getattr(self, f.name).copy() for f in fields(self)})


def rot_x(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([o, z, z], -1), np.stack([z, c, -s], -1), np.stack([z, s, c], -1)], -2)


def rot_y(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, z, s], -1), np.stack([z, o, z], -1), np.stack([-s, z, c], -1)], -2)


def rot_z(a):
    c, s = np.cos(a), np.sin(a)
    o, z = np.ones_like(a), np.zeros_like(a)
    return np.stack([np.stack([c, -s, z], -1), np.stack([s, c, z], -1), np.stack([z, z, o], -1)], -2)


def wing_angles(P: RefParams, st: RefState):
    """Flapping angle, its rate, feathering and pitching [rad, rad/s] at the current phase (MODEL.md section 2)."""
    tau, d = st.phase, P.d
    down = tau < d
    dur = np.where(down, d, 1.0 - d)
    u = np.where(down, tau / d, (tau - d) / (1.0 - d))
    w = P.flap_cycloid
    ease = (1 - w) * 0.5 * (1.0 - np.cos(np.pi * u)) + w * (u - np.sin(2 * np.pi * u) / (2 * np.pi))
    rate = (1 - w) * 0.5 * np.pi * np.sin(np.pi * u) + w * (1.0 - np.cos(2 * np.pi * u))
    phi = np.where(st.held != 0, st.a1, st.a0 + (st.a1 - st.a0) * ease)
    dphi = np.where(st.held != 0, 0.0, (st.a1 - st.a0) * rate * st.freq / dur)
    t = np.mod(tau + P.feather_lead, 1.0)
    mid, half = 0.5 * (P.feather_up + P.feather_down), 0.5 * (P.feather_up - P.feather_down)
    k = P.feather_sharpness
    beta = np.where(
        t < d,
        mid - half * np.maximum(np.sin(np.pi * t / d), 0.0) ** k,
        mid + half * np.maximum(np.sin(np.pi * (t - d) / (1.0 - d)), 0.0) ** k,
    )
    pitch = P.pitch_down + (P.pitch_up - P.pitch_down) * 0.5 * (1.0 - np.cos(2 * np.pi * (tau - P.pitch_lag)))
    return phi, dphi, beta, pitch


def wing_forces(P: RefParams, st: RefState, coeff: CoefficientModel, phi, dphi, beta, theta, pitch_rate=None):
    """(F_left, F_right) [dyn] in the world frame, eq. (1)-(5), from explicit rotation matrices, and the head-up
    moment of both about the centre of mass [dyn cm]. With ``pitch_rate`` (the dynamic pitch) the body turns about
    its centre of mass, which the wing root lies P.pitch_arm ahead of, and its rotation moves the point p too."""
    R_body = rot_z(st.yaw) @ rot_y(-theta)
    left_axis = R_body[..., :, 1]
    w_body = -left_axis * (0.0 if pitch_rate is None else pitch_rate)[..., None]  # head up = about -left
    root = R_body[..., :, 0] * P.pitch_arm[:, None]
    out = []
    moment = np.zeros_like(P.mass)
    for s in (1.0, -1.0):  # left, right
        R_wing = R_body @ rot_x(s * phi) @ rot_y(-beta)
        normal = R_wing[..., :, 2]  # the wing's upper-surface normal (rest frame z)
        r_p = (R_body @ rot_x(s * phi))[..., :, 1] * (s * P.k_p * P.length)[:, None]  # point p, from the root
        omega = (R_body[..., :, 0]) * (s * dphi)[:, None]  # flapping about the body x axis
        v_w = np.cross(omega, r_p) + np.cross(w_body, root + r_p)  # (5): |v_w| = l k_p |omega|; body rotation
        v_r = -(st.vel + v_w)  # (4)
        speed = np.linalg.norm(v_r, axis=-1)
        vhat = v_r / np.maximum(speed, 1e-300)[:, None]
        alpha = np.arcsin(np.clip(np.sum(vhat * normal, -1), -1.0, 1.0))
        cl, cd = coeff(np.degrees(alpha))
        q = 0.5 * RHO * speed**2 * P.area
        lift_dir = normal - vhat * np.sin(alpha)[:, None]
        norm = np.linalg.norm(lift_dir, axis=-1)
        lift_dir = np.where(norm[:, None] > 1e-6, lift_dir / np.maximum(norm, 1e-300)[:, None], 0.0)
        F = (q * cl)[:, None] * lift_dir + (q * cd)[:, None] * vhat  # (1)-(3)
        F = np.where(speed[:, None] > 1e-6, F, 0.0)
        out.append(F)
        moment -= np.sum(np.cross(root + r_p, F) * left_axis, -1)
    return out[0], out[1], moment


def substep(P: RefParams, st: RefState, ctl: dict, coeff: CoefficientModel, dt: float) -> RefState:
    """One explicit-Euler substep (8)(9) under manual control ``ctl`` (up, down, freq, offset, yaw, hold,
    hold_angle: arrays (N,), radians and Hz). Returns the new state and leaves ``st`` untouched."""
    new = st.copy()
    new.yaw = ctl["yaw"].astype(np.float64).copy()
    step = P.offset_rate * dt
    new.offset = st.offset + np.clip(ctl["offset"] - st.offset, -step, step)
    tmp = st.copy()
    tmp.yaw, tmp.offset = new.yaw, new.offset
    phi, dphi, beta, pitch = wing_angles(P, tmp)
    drive = new.offset + pitch
    theta = np.where(P.pitch_dynamic, st.pitch, drive)
    rate = np.where(P.pitch_dynamic, st.pitch_rate, 0.0)
    F_l, F_r, moment = wing_forces(P, tmp, coeff, phi, dphi, beta, theta, rate)
    f = F_l + F_r + np.stack([np.zeros_like(P.mass), np.zeros_like(P.mass), -P.mass * G], -1)  # (7)
    new.pos = st.pos + st.vel * dt  # (9)
    new.vel = st.vel + f / P.mass[:, None] * dt  # (8)
    # dynamic pitch: I theta'' = M + I w^2 (drive - theta) - 2 zeta w I theta', semi-implicit Euler
    w = P.pitch_omega
    acc = w * w * (drive - st.pitch) - 2.0 * P.pitch_zeta * w * st.pitch_rate + moment / P.pitch_inertia
    new_rate = st.pitch_rate + acc * dt
    new.pitch_rate = np.where(P.pitch_dynamic, new_rate, 0.0)
    new.pitch = np.where(P.pitch_dynamic, st.pitch + new_rate * dt, drive)

    # phase and half-stroke latching (see kernels/flight.py step 5)
    hold = ctl["hold"] != 0
    held = st.held != 0
    d = P.d
    release = held & ~hold
    new.held = np.where(release, 0, st.held)
    new.a0 = np.where(release, st.a1, st.a0)
    new.a1 = np.where(release, np.where(st.phase < d, ctl["down"], ctl["up"]), st.a1)
    new.freq = np.where(release, ctl["freq"], st.freq)

    moving = ~held
    tau_new = st.phase + st.freq * dt
    bottom = moving & (st.phase < d) & (tau_new >= d)
    top = moving & ~bottom & (tau_new >= 1.0)
    tau_new = np.where(bottom, np.maximum(tau_new, d), tau_new)
    tau_new = np.where(top, tau_new - 1.0, tau_new)
    tau_new = np.where(top & (tau_new >= d), 0.0, tau_new)
    boundary = bottom | top
    a0 = np.where(boundary, st.a1, new.a0)
    a1 = np.where(bottom, ctl["up"], np.where(top, ctl["down"], new.a1))
    a1 = np.where(boundary & hold, ctl["hold_angle"], a1)
    arrive = boundary & hold & (a0 == ctl["hold_angle"])
    a1 = np.where(arrive, a0, a1)
    tau_new = np.where(arrive, np.where(tau_new < d, 0.0, d), tau_new)
    new.held = np.where(arrive, 1, new.held)
    new.freq = np.where(boundary & ~hold, ctl["freq"], new.freq)
    new.a0, new.a1 = a0, a1
    new.phase = np.where(moving, tau_new, st.phase)
    # a prescribed pitch is reported at the new phase, like the kernel's stored angles (the state as it now is)
    pitch_end = wing_angles(P, new)[3]
    new.pitch = np.where(P.pitch_dynamic, new.pitch, new.offset + pitch_end)
    return new


def from_swarm(swarm) -> tuple[RefParams, RefState, dict]:
    """The reference's parameters, state and manual control (float64) copied from a :class:`warpfly.swarm.Swarm`."""
    s, c = swarm.state, swarm.control
    f64 = lambda a: a.numpy().astype(np.float64)  # noqa: E731
    P = RefParams.from_species(swarm.species, swarm.species_id_np)
    st = RefState(pos=f64(s.pos), vel=f64(s.vel), phase=f64(s.phase), a0=f64(s.stroke_from), a1=f64(s.stroke_to),
                  freq=f64(s.stroke_freq), held=s.held.numpy().copy(), yaw=f64(s.yaw), offset=f64(s.offset),
                  pitch=f64(s.pitch), pitch_rate=f64(s.pitch_rate))
    ctl = {k: f64(getattr(c, k)) for k in ("up", "down", "freq", "offset", "yaw", "hold_angle")}
    ctl["hold"] = c.hold.numpy().copy()
    return P, st, ctl


def run(P: RefParams, st: RefState, ctl: dict, coeff=None, dt: float = 1.0 / 12000.0, n: int = 1) -> RefState:
    """``n`` substeps of :func:`substep`."""
    coeff = get_coefficients(coeff)
    for _ in range(n):
        st = substep(P, st, ctl, coeff, dt)
    return st
