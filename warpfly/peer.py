"""A peer for warpfly's flight kernel: the same flight substep written as array code the way a user would write it
without warpfly, run by NumPy or PyTorch (eager or ``torch.compile``), and checked against warpfly's float64
reference (warpfly/reference.py) so that the peer is the same model. ``warpfly bench --device cuda`` times it beside
the fused kernel (:func:`torch_peer`); benchmarks/peer_torch.py runs every variant.

The model is reference.substep's: manual control, explicit Euler, either pitch model, the half-stroke latching;
the lift/drag model of Wang's form (the default preset, wang2004_re1000). Written as a user who knows the model
would: one array per state component (x, y, z apart), the wing geometry in closed form (the body axes from yaw
and pitch, the wing normal, the flapping velocity) instead of the reference's rotation matrices, C_l and C_d from
sin(alpha) = v_hat . n without an arcsin. Nothing of warpfly's kernels is used.
"""

from __future__ import annotations

import math
import time
from dataclasses import fields

import numpy as np

from . import reference as ref
from .coefficients import Coefficients, get_coefficients
from .errors import ConfigError

CHECK_N = 4096
CHECK_SUBSTEPS = 240  # 20 ms: a beat or more of every species
RHO, G = ref.RHO, ref.G


class NumpyOps:
    """The few array operations the substep needs, for NumPy (the port checked without a GPU)."""

    sin, cos, sqrt, where = staticmethod(np.sin), staticmethod(np.cos), staticmethod(np.sqrt), staticmethod(np.where)
    tiny = 1e-300

    @staticmethod
    def clamp(x, lo, hi):
        return np.clip(x, lo, hi)

    @staticmethod
    def relu(x):
        return np.maximum(x, 0.0)

    @staticmethod
    def floor_at(x, v):
        return np.maximum(x, v)

    @staticmethod
    def frac(x):
        return np.mod(x, 1.0)


def torch_ops(torch, dtype):
    class TorchOps:
        sin, cos, sqrt, where = torch.sin, torch.cos, torch.sqrt, torch.where
        tiny = 1e-300 if dtype == torch.float64 else 1e-30

        @staticmethod
        def clamp(x, lo, hi):
            return torch.clamp(x, lo, hi)

        @staticmethod
        def relu(x):
            return torch.clamp(x, min=0.0)

        @staticmethod
        def floor_at(x, v):
            return torch.clamp(x, min=v)

        @staticmethod
        def frac(x):
            return torch.remainder(x, 1.0)

    return TorchOps


def angles(o, P, phase, held, a0, a1, freq):
    """Flapping angle, its rate, feathering and the prescribed pitching at ``phase`` (reference.wing_angles)."""
    pi = math.pi
    d = P["d"]
    down = phase < d
    dur = o.where(down, d, 1.0 - d)
    u = o.where(down, phase / d, (phase - d) / (1.0 - d))
    w = P["flap_cycloid"]
    ease = (1 - w) * 0.5 * (1.0 - o.cos(pi * u)) + w * (u - o.sin(2 * pi * u) / (2 * pi))
    rate = (1 - w) * 0.5 * pi * o.sin(pi * u) + w * (1.0 - o.cos(2 * pi * u))
    h = held != 0
    phi = o.where(h, a1, a0 + (a1 - a0) * ease)
    dphi = o.where(h, 0.0 * a1, (a1 - a0) * rate * freq / dur)
    t = o.frac(phase + P["feather_lead"])
    mid, half = 0.5 * (P["feather_up"] + P["feather_down"]), 0.5 * (P["feather_up"] - P["feather_down"])
    k = P["feather_sharpness"]
    beta = o.where(t < d, mid - half * o.relu(o.sin(pi * t / d)) ** k,
                   mid + half * o.relu(o.sin(pi * (t - d) / (1.0 - d))) ** k)
    return phi, dphi, beta, pitching(o, P, phase)


def pitching(o, P, phase):
    return P["pitch_down"] + (P["pitch_up"] - P["pitch_down"]) * 0.5 * (1.0 - o.cos(2 * math.pi * (phase - P["pitch_lag"])))


def forces(o, P, C, vel, yaw, theta, rate, phi, dphi, beta):
    """Both wings' force summed [dyn, world frame] and their head-up moment about the centre of mass [dyn cm]
    (reference.wing_forces in closed form)."""
    cy, sy, ct, st_ = o.cos(yaw), o.sin(yaw), o.cos(theta), o.sin(theta)
    xb = (cy * ct, sy * ct, st_)  # body forward
    yb = (-sy, cy, 0.0 * cy)  # body left
    zb = (-cy * st_, -sy * st_, ct)  # body up
    cp, sp, cb, sb = o.cos(phi), o.sin(phi), o.cos(beta), o.sin(beta)
    kl = P["k_p"] * P["length"]
    arm = P["pitch_arm"]
    fx = fy = fz = 0.0
    moment = 0.0
    for s in (1.0, -1.0):  # left, right
        n = [-sb * xb[i] + cb * (-s * sp * yb[i] + cp * zb[i]) for i in range(3)]  # upper-surface normal
        # flapping about the body x axis and the body's own pitch rotation, at the representative point
        vw = [dphi * kl * (cp * zb[i] - s * sp * yb[i]) + rate * (arm * zb[i] - kl * sp * xb[i]) for i in range(3)]
        vr = [-(vel[i] + vw[i]) for i in range(3)]
        speed2 = vr[0] * vr[0] + vr[1] * vr[1] + vr[2] * vr[2]
        speed = o.sqrt(speed2)
        inv = 1.0 / o.floor_at(speed, o.tiny)
        vh = [vr[i] * inv for i in range(3)]
        sa = o.clamp(vh[0] * n[0] + vh[1] * n[1] + vh[2] * n[2], -1.0, 1.0)  # sin(alpha)
        ca = o.sqrt(1.0 - sa * sa)
        cl = C["cl_max"] * 2.0 * sa * ca  # Wang's form: cl_max sin(2 alpha), cd_0 + (cd_90 - cd_0) sin^2 alpha
        cd = C["cd_0"] + (C["cd_90"] - C["cd_0"]) * sa * sa
        q = 0.5 * RHO * speed2 * P["area"]
        ld = [n[i] - vh[i] * sa for i in range(3)]
        norm = o.sqrt(ld[0] * ld[0] + ld[1] * ld[1] + ld[2] * ld[2])
        lift = q * cl * o.where(norm > 1e-6, 1.0 / o.floor_at(norm, o.tiny), 0.0 * norm)
        on = speed > 1e-6
        f = [o.where(on, lift * ld[i] + q * cd * vh[i], 0.0 * speed) for i in range(3)]
        fx, fy, fz = fx + f[0], fy + f[1], fz + f[2]
        lever = [kl * sp * xb[i] - arm * zb[i] for i in range(3)]  # y_b x (root + r_p)
        moment = moment - (f[0] * lever[0] + f[1] * lever[1] + f[2] * lever[2])
    return fx, fy, fz, moment


def substep(o, P, C, st: dict, ctl: dict, dt: float) -> dict:
    """One substep of reference.substep (manual control), every array of shape (N,)."""
    new = dict(st)
    new["yaw"] = ctl["yaw"]
    step = P["offset_rate"] * dt
    new["offset"] = st["offset"] + o.clamp(ctl["offset"] - st["offset"], -step, step)
    phi, dphi, beta, pitch = angles(o, P, st["phase"], st["held"], st["a0"], st["a1"], st["freq"])
    dyn = P["pitch_dynamic"]
    drive = new["offset"] + pitch
    theta = o.where(dyn, st["pitch"], drive)
    rate = o.where(dyn, st["pitch_rate"], 0.0 * drive)
    vel = (st["vx"], st["vy"], st["vz"])
    fx, fy, fz, moment = forces(o, P, C, vel, new["yaw"], theta, rate, phi, dphi, beta)
    m = P["mass"]
    new["px"], new["py"], new["pz"] = st["px"] + st["vx"] * dt, st["py"] + st["vy"] * dt, st["pz"] + st["vz"] * dt
    new["vx"], new["vy"], new["vz"] = st["vx"] + fx / m * dt, st["vy"] + fy / m * dt, st["vz"] + (fz / m - G) * dt
    w = P["pitch_omega"]
    acc = w * w * (drive - st["pitch"]) - 2.0 * P["pitch_zeta"] * w * st["pitch_rate"] + moment / P["pitch_inertia"]
    new_rate = st["pitch_rate"] + acc * dt
    new["pitch_rate"] = o.where(dyn, new_rate, 0.0 * new_rate)
    new_pitch = o.where(dyn, st["pitch"] + new_rate * dt, drive)

    # phase and half-stroke latching (reference.substep)
    hold = ctl["hold"] != 0
    held = st["held"] != 0
    d = P["d"]
    phase = st["phase"]
    release = held & ~hold
    held_v = o.where(release, 0.0 * st["held"], st["held"])
    a0 = o.where(release, st["a1"], st["a0"])
    a1 = o.where(release, o.where(phase < d, ctl["down"], ctl["up"]), st["a1"])
    freq = o.where(release, ctl["freq"], st["freq"])
    moving = ~held
    tau = phase + st["freq"] * dt
    bottom = moving & (phase < d) & (tau >= d)
    top = moving & ~bottom & (tau >= 1.0)
    tau = o.where(bottom, o.where(tau > d, tau, d), tau)
    tau = o.where(top, tau - 1.0, tau)
    tau = o.where(top & (tau >= d), 0.0 * tau, tau)
    boundary = bottom | top
    a0_n = o.where(boundary, st["a1"], a0)
    a1_n = o.where(bottom, ctl["up"], o.where(top, ctl["down"], a1))
    a1_n = o.where(boundary & hold, ctl["hold_angle"], a1_n)
    arrive = boundary & hold & (a0_n == ctl["hold_angle"])
    a1_n = o.where(arrive, a0_n, a1_n)
    tau = o.where(arrive, o.where(tau < d, 0.0 * tau, d + 0.0 * tau), tau)
    new["held"] = o.where(arrive, 1.0 + 0.0 * held_v, held_v)
    new["freq"] = o.where(boundary & ~hold, ctl["freq"], freq)
    new["a0"], new["a1"] = a0_n, a1_n
    new["phase"] = o.where(moving, tau, phase)
    new["pitch"] = o.where(dyn, new_pitch, new["offset"] + pitching(o, P, new["phase"]))
    return new


def arrays(P: ref.RefParams, st: ref.RefState, ctl: dict, coeff, convert):
    """The reference's parameters, state and control as dicts of (N,) arrays through ``convert``."""
    m = get_coefficients(coeff)
    if m.kind != Coefficients.WANG2004:
        raise ConfigError(f"peer: only Wang's lift/drag form is written here, not {m.name}")
    C = {"cl_max": float(m.cl_table[45]), "cd_0": float(m.cd_table[0]), "cd_90": float(m.cd_table[90])}
    Pd = {f.name: convert(getattr(P, f.name)) for f in fields(P)}
    s = {"px": st.pos[:, 0], "py": st.pos[:, 1], "pz": st.pos[:, 2], "vx": st.vel[:, 0], "vy": st.vel[:, 1],
         "vz": st.vel[:, 2], "held": st.held.astype(np.float64)}
    s |= {k: getattr(st, k) for k in ("phase", "a0", "a1", "freq", "yaw", "offset", "pitch", "pitch_rate")}
    c = {k: v.astype(np.float64) for k, v in ctl.items()}
    return Pd, C, {k: convert(np.ascontiguousarray(v)) for k, v in s.items()}, {k: convert(v) for k, v in c.items()}


def subset(obj, n):
    return type(obj)(**{f.name: getattr(obj, f.name)[:n].copy() for f in fields(obj)})


def difference(state: dict, out: ref.RefState, n: int) -> dict:
    """Largest differences of a peer's (or the kernel's) state from the reference's [cm, cm/s, -]."""
    g = lambda k: np.asarray(state[k], dtype=np.float64)[:n]  # noqa: E731
    pos = np.stack([g("px"), g("py"), g("pz")], -1)
    vel = np.stack([g("vx"), g("vy"), g("vz")], -1)
    return {"pos_cm": float(np.abs(pos - out.pos).max()), "vel_cm_s": float(np.abs(vel - out.vel).max()),
            "phase": float(np.abs(g("phase") - out.phase).max()), "max_abs_vel": float(np.abs(out.vel).max())}


def state_of(swarm) -> dict:
    """A warpfly swarm's state as the peer's arrays (float64, on the host)."""
    s = swarm.state
    pos, vel = s.pos.numpy(), s.vel.numpy()
    return {"px": pos[:, 0], "py": pos[:, 1], "pz": pos[:, 2], "vx": vel[:, 0], "vy": vel[:, 1], "vz": vel[:, 2],
            "phase": s.phase.numpy()}


def run_numpy(P: ref.RefParams, st: ref.RefState, ctl: dict, n: int, dt: float = 1.0 / 12000.0) -> dict:
    """``n`` substeps of the peer in NumPy float64 from the reference's starting point."""
    Pd, C, s, c = arrays(P, st, ctl, None, lambda a: a)
    for _ in range(n):
        s = substep(NumpyOps, Pd, C, s, c, dt)
    return s


def torch_peer(swarm, substeps: int, *, dtype: str = "float32", compile: bool = False, reps: int = 1,
               dt: float = 1.0 / 12000.0) -> dict:
    """Times the peer in PyTorch on the swarm's device, from the swarm's state (manual control): butterfly-substeps
    per second over ``reps`` runs of ``substeps``, after a checked run of CHECK_SUBSTEPS substeps whose first
    CHECK_N butterflies are compared with the float64 reference ("err"). Raises ImportError without PyTorch."""
    import torch

    dev = str(swarm.device) if str(swarm.device) != "cuda" else "cuda:0"
    tdtype = getattr(torch, dtype)
    P, st, ctl = ref.from_swarm(swarm)
    n = len(st.phase)
    nc = min(CHECK_N, n)
    out = ref.run(subset(P, nc), subset(st, nc), {k: v[:nc].copy() for k, v in ctl.items()}, n=CHECK_SUBSTEPS, dt=dt)
    o = torch_ops(torch, tdtype)
    conv = lambda x: torch.as_tensor(np.asarray(x), device=dev).to(tdtype)  # noqa: E731
    Pd, C, s0, c = arrays(P, st, ctl, None, conv)
    Pd["pitch_dynamic"] = torch.as_tensor(np.asarray(P.pitch_dynamic), device=dev)
    fn = lambda Pd, C, s, c: substep(o, Pd, C, s, c, dt)  # noqa: E731
    if compile:
        fn = torch.compile(fn, dynamic=False)
    sync = torch.cuda.synchronize if dev.startswith("cuda") else (lambda: None)
    t0 = time.perf_counter()
    s = s0
    for _ in range(CHECK_SUBSTEPS):  # the checked run, also the warm-up (and torch.compile's compile)
        s = fn(Pd, C, s, c)
    sync()
    first = time.perf_counter() - t0
    err = difference({k: v.cpu().numpy() for k, v in s.items()}, out, nc)
    t0 = time.perf_counter()
    for _ in range(reps):
        s = s0
        for _ in range(substeps):
            s = fn(Pd, C, s, c)
    sync()
    rate = n * substeps * reps / (time.perf_counter() - t0)
    name = f"PyTorch {torch.__version__} {'torch.compile' if compile else 'eager'}, {dtype}"
    return {"name": name, "n": n, "substeps_per_s": rate, "err": err, "check_run_s": first,
            "check_n": nc, "check_substeps": CHECK_SUBSTEPS}


def random_manual_inputs(species: list, sid: np.ndarray, rng: np.random.Generator, yaw_deg: np.ndarray,
                         hold: np.ndarray | None = None) -> dict:
    """Manual inputs (Swarm.set_manual's keywords) drawn uniformly within each butterfly's species ranges (Table 2's
    flapping angles and frequency), offsets within +-20 deg; with ``hold``, those wings held at a random angle."""
    n = len(sid)
    col = lambda f: np.array([f(s) for s in species])[sid]  # noqa: E731
    u = lambda lo, hi: lo + (hi - lo) * rng.uniform(0, 1, n)  # noqa: E731
    out = {"up_deg": u(col(lambda s: s.flap_min_up_deg), col(lambda s: s.flap_max_up_deg)),
           "down_deg": u(col(lambda s: s.flap_max_down_deg), col(lambda s: s.flap_min_down_deg)),
           "freq_hz": u(col(lambda s: s.freq_min_hz), col(lambda s: s.freq_max_hz)),
           "offset_deg": rng.uniform(-20, 20, n), "yaw_deg": yaw_deg}
    if hold is not None:
        out |= {"hold": hold, "hold_angle_deg": rng.uniform(-30, 30, n)}
    return out


def random_manual_swarm(n: int, device: str = "cpu", *, fast_math: bool | None = None, seed: int = 0,
                        species: list | None = None, held: float | None = None):
    """n butterflies of ``species`` in turn (default: the shipped presets, the paper's body), random positions,
    velocities, headings and phases, and random manual inputs (:func:`random_manual_inputs`); with ``held``, that
    fraction of them holding their wings. Returns (swarm, rng): the generator for further draws."""
    from .species import PRESETS
    from .swarm import Swarm

    species = list(PRESETS.values()) if species is None else species
    rng = np.random.default_rng(seed)
    sid = np.arange(n) % len(species)
    yaw = rng.uniform(-180, 180, n)
    sw = Swarm(species, sid, rng.uniform(-100, 100, (n, 3)), vel=rng.uniform(-150, 150, (n, 3)), yaw_deg=yaw,
               phase=rng.uniform(0, 1, n), device=device, fast_math=fast_math)
    hold = None if held is None else rng.uniform(0, 1, n) < held
    sw.set_manual(**random_manual_inputs(species, sid, rng, yaw, hold))
    return sw, rng
