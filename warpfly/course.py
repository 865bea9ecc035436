"""Flights along +x, measured: the common harness of the experiments and the tuner.

Two ways to fly (Table 1's two readings, docs/calibration.md):

- :func:`fly_straight`: the paper's controller (section 4.1) on a straight level course: one control point kept
  ``lead`` cm ahead on the course line (kernels/targets.py), so the controller holds the height through the
  elevation angle psi_v (eq. 10-14);
- :func:`fly_fixed`: the controller off: the flapping held at a fixed command (amplitude, frequency, offset), the
  heading +x; nothing holds the height.

Both start from rest at the top of the stroke (or at given phases). Many butterflies (species variants,
candidate parameter sets) fly in one launch per sample.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import warp as wp

from .kernels.targets import lead_targets
from .kernels.types import SUBSTEPS_PER_SECOND, Mode
from .species import Species
from .swarm import Swarm

SAMPLE_HZ = 600  # sampling rate of the measured signals (well above every beat frequency in Table 2)


def _detrended(v: np.ndarray) -> np.ndarray:
    """``v`` (samples x butterflies) less its least-squares line per column."""
    s = np.linspace(-1.0, 1.0, v.shape[0])
    a = np.column_stack([np.ones_like(s), s])
    coef, *_ = np.linalg.lstsq(a, v, rcond=None)
    return v - a @ coef


@dataclass
class CourseRun:
    """Signals sampled at SAMPLE_HZ, shape (samples, N): time [s], x, z [cm], forward speed u = v_x,
    speed |v| [cm/s], flapping angle [deg], mode; body pitch and the offset angle it pitches about [deg]."""

    t: np.ndarray
    x: np.ndarray
    z: np.ndarray
    u: np.ndarray
    speed: np.ndarray
    flap: np.ndarray
    mode: np.ndarray
    ok: np.ndarray  # (N,) False where the butterfly blew up (its signals freeze there)
    y: np.ndarray | None = None
    cp_index: np.ndarray | None = None
    cp_passed: np.ndarray | None = None
    pitch: np.ndarray | None = None
    offset: np.ndarray | None = None

    def window(self, start: float, stop: float | None = None) -> slice:
        k0 = int(np.searchsorted(self.t, start))
        k1 = len(self.t) if stop is None else int(np.searchsorted(self.t, stop))
        return slice(k0, k1)

    # ---- derived measures, per butterfly
    def mean_speed(self, start: float) -> np.ndarray:
        w = self.window(start)
        return (self.x[w][-1] - self.x[w][0]) / (self.t[w][-1] - self.t[w][0])

    def bobbing(self, start: float, window_s: float = 0.2) -> np.ndarray:
        """Vertical oscillation of the centre of mass within the beat [cm]: RMS of z about its running mean over
        ``window_s`` (0.2 s spans at least two beats of every Table 2 species)."""
        w = self.window(start)
        z = self.z[w]
        k = max(2, int(window_s * SAMPLE_HZ))
        kernel = np.ones(k) / k
        trend = np.apply_along_axis(lambda c: np.convolve(c, kernel, mode="same"), 0, z)
        inner = slice(k, -k) if z.shape[0] > 3 * k else slice(None)
        return np.sqrt(np.mean((z - trend)[inner] ** 2, axis=0))

    def wing_body_correlation(self, start: float) -> np.ndarray:
        """Correlation of the flapping angle with the detrended height: < 0 when the body moves opposite to
        the wings (body low while the wings are up), the fluttering signature of section 2. Both are detrended
        by their least-squares line over the window (mean and drift removed together), so a climb or a
        descent does not dilute the beat's correlation."""
        w = self.window(start)
        z = _detrended(self.z[w])
        f = _detrended(self.flap[w])
        den = np.sqrt((z**2).sum(0) * (f**2).sum(0))
        return np.where(den > 0, (z * f).sum(0) / np.maximum(den, 1e-30), 0.0)

    def share(self, mode: Mode, start: float = 0.0) -> np.ndarray:
        return np.mean(self.mode[self.window(start)] == int(mode), axis=0)

    def episodes(self, mode: Mode) -> np.ndarray:
        """How many separate times each butterfly entered ``mode``."""
        m = self.mode == int(mode)
        return np.sum(m[1:] & ~m[:-1], axis=0) + m[0]

    def mean_pitch(self, start: float) -> np.ndarray:
        """The body pitch averaged from ``start`` to the end [deg] (+ = head up)."""
        return self.pitch[self.window(start)].mean(axis=0)

    def mean_offset(self, start: float) -> np.ndarray:
        """The offset angle (eq. 12-14, the pitching's centre) averaged from ``start`` to the end [deg]."""
        return self.offset[self.window(start)].mean(axis=0)

    def height_drift(self) -> np.ndarray:
        return self.z[-1] - self.z[0]

    def height_excursion(self, start: float = 0.0) -> np.ndarray:
        """The largest distance of the height from the start height after ``start`` [cm]."""
        return np.abs(self.z[self.window(start)] - self.z[0]).max(axis=0)

    def speed_at(self, t: float, window_s: float = 0.2) -> np.ndarray:
        """Forward speed along +x from the positions over the ``window_s`` before ``t`` (averages over the beat:
        0.2 s spans at least one beat of every Table 2 species) [cm/s]; negative is backwards."""
        return self.velocity_at(t, window_s)[0]

    def time_to_reach(self, speed: float, window_s: float = 0.2) -> np.ndarray:
        """The first time the forward speed averaged over ``window_s`` reaches ``speed`` [s] (NaN: never)."""
        k = int(round(window_s * SAMPLE_HZ))
        v = (self.x[k:] - self.x[:-k]) / window_s
        hit = v >= speed
        first = np.argmax(hit, axis=0)
        return np.where(hit.any(axis=0), self.t[k:][first], np.nan)

    def speed_spread(self, start: float = 0.0, window_s: float = 0.2) -> np.ndarray:
        """The standard deviation of the forward speed averaged over ``window_s`` (as :meth:`speed_at`), over the
        windows that end after ``start`` [cm/s]: how much the speed itself wanders."""
        k = int(round(window_s * SAMPLE_HZ))
        v = (self.x[k:] - self.x[:-k]) / window_s
        return v[self.t[k:] >= start].std(axis=0)

    def velocity_at(self, t: float, window_s: float = 0.2) -> tuple[np.ndarray, np.ndarray]:
        """Horizontal velocity (x, y) averaged over the ``window_s`` before ``t`` [cm/s]."""
        i1 = int(np.argmin(np.abs(self.t - t)))
        i0 = max(0, i1 - int(round(window_s * SAMPLE_HZ)))
        dt = self.t[i1] - self.t[i0]
        if dt <= 0:
            return np.zeros(self.x.shape[1]), np.zeros(self.x.shape[1])
        return (self.x[i1] - self.x[i0]) / dt, (self.y[i1] - self.y[i0]) / dt


def level_command(sp: Species) -> tuple[float, float, float, float]:
    """The controller's command for level flight, eq. (10)-(12) at psi_v = 0 (a target straight ahead): flapping
    up and down angles [deg], frequency [Hz] and offset [deg]. For a species whose cruise band excludes psi_v = 0
    it is clipped to the band's edge (as the climb / descend commands are)."""
    s = min(max((0.0 - sp.psi_down_deg) / (sp.psi_up_deg - sp.psi_down_deg), 0.0), 1.0)
    up = sp.flap_min_up_deg + (sp.flap_max_up_deg - sp.flap_min_up_deg) * s
    down = sp.flap_min_down_deg + (sp.flap_max_down_deg - sp.flap_min_down_deg) * s
    freq = sp.freq_min_hz + (sp.freq_max_hz - sp.freq_min_hz) * s
    return up, down, freq, sp.k_offset * 0.0


def fly_straight(
    species: list[Species],
    seconds: float,
    *,
    height: float = 1000.0,
    lead: float = 200.0,
    device: str = "cpu",
    seed: int = 0,
    strict: bool = True,
    coefficients=None,
    phase=None,
    progress=None,
    takeoff_cm: float = 0.0,
) -> CourseRun:
    """Flies one butterfly per entry of ``species`` along the course for ``seconds``, from rest; all in one launch
    each 1/SAMPLE_HZ s. ``phase``: the initial beat phases (default: random in [0, 0.05) from ``seed``).
    ``takeoff_cm`` > 0: start standing on the ground that far below the course (a take-off; the ground stays).
    ``strict``: raise on numerical blow-up (else mark it in ``ok``); ``progress(1)`` after each sample."""
    n = len(species)
    if phase is None:
        phase = np.random.default_rng(seed).uniform(0, 0.05, n)
    pos = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, height - takeoff_cm)])
    cps = [[[lead, 0.0, height, 1.0]] for _ in range(n)]
    swarm = Swarm(species, np.arange(n), pos, yaw_deg=0.0, phase=phase, control_points=cps,
                  coefficients=coefficients, device=device)
    if takeoff_cm > 0:
        swarm.set_bounds(ground_z=height - takeoff_cm)
    course = wp.array(np.tile([height, 0.0, lead, 1.0], (n, 1)).astype(np.float32), dtype=wp.vec4, device=swarm.device)

    def steer():
        s = swarm.state
        wp.launch(lead_targets, n, inputs=[s.pos, course, swarm.control.cp_start, swarm.control.cp_points],
                  device=swarm.device)

    return sample_flight(swarm, seconds, before=steer, strict=strict, progress=progress)


def fly_fixed(
    species: list[Species],
    seconds: float,
    command,
    *,
    height: float = 1000.0,
    device: str = "cpu",
    strict: bool = True,
    coefficients=None,
    phase=0.0,
    progress=None,
    takeoff: bool = False,
    ramp_s: float = 0.0,
) -> CourseRun:
    """Flies one butterfly per entry of ``species`` with the controller off, from rest at ``height``, heading +x:
    the flapping held at ``command`` = (up [deg], down [deg], frequency [Hz], offset [deg]), each a scalar or one
    value per butterfly (:meth:`warpfly.swarm.Swarm.set_manual`). Signals as :func:`fly_straight`'s.
    ``takeoff``: start standing on the ground (which stays). ``ramp_s`` > 0: the wings start folded up at the upper
    angle and the stroke opens linearly to the command's lower angle over ``ramp_s`` seconds."""
    n = len(species)
    up, down, freq, offset = (np.broadcast_to(np.asarray(c, dtype=np.float64), (n,)) for c in command)
    pos = np.column_stack([np.zeros(n), np.zeros(n), np.full(n, height)])
    swarm = Swarm(species, np.arange(n), pos, yaw_deg=0.0, phase=phase, coefficients=coefficients, device=device)
    if takeoff:
        swarm.set_bounds(ground_z=height)
    down0 = up if ramp_s > 0 else down
    swarm.set_manual(up_deg=up, down_deg=down0, freq_hz=freq, offset_deg=offset, yaw_deg=0.0)
    s = swarm.state  # the first half stroke at the command's amplitude and frequency, as every later one
    d = np.array([sp.shape.downstroke_fraction for sp in species])
    in_down = swarm.state.phase.numpy() < d
    s.stroke_from.assign(np.radians(np.where(in_down, up, down0)).astype(np.float32))
    s.stroke_to.assign(np.radians(np.where(in_down, down0, up)).astype(np.float32))
    s.stroke_freq.assign(freq.astype(np.float32))
    swarm.advance(0)

    def ramp():
        r = min(swarm.time / ramp_s, 1.0)
        swarm.set_manual(down_deg=up + (down - up) * r)

    return sample_flight(swarm, seconds, before=ramp if ramp_s > 0 else None, strict=strict, progress=progress)


def sample_flight(swarm: Swarm, seconds: float, *, before=None, strict: bool = True, progress=None) -> CourseRun:
    """Advances ``swarm`` for ``seconds``, sampling its signals at SAMPLE_HZ (``before()`` runs before each
    sample interval, e.g. to move targets; ``progress(k)`` after each sample)."""
    n = swarm.n
    per = SUBSTEPS_PER_SECOND // SAMPLE_HZ
    samples = int(round(seconds * SAMPLE_HZ))
    rec = {k: np.empty((samples + 1, n), dtype=np.float32)
           for k in ("x", "y", "z", "u", "speed", "flap", "pitch", "offset")}
    ints = {k: np.empty((samples + 1, n), dtype=np.int32) for k in ("mode", "cp_index", "cp_passed")}
    t = np.arange(samples + 1) / SAMPLE_HZ
    s = swarm.state

    def sample(k):
        p = s.pos.numpy()
        v = s.vel.numpy()
        rec["x"][k], rec["y"][k], rec["z"][k], rec["u"][k] = p[:, 0], p[:, 1], p[:, 2], v[:, 0]
        rec["speed"][k] = np.linalg.norm(v, axis=1)
        rec["flap"][k] = np.degrees(s.flap.numpy())
        rec["pitch"][k] = np.degrees(s.pitch.numpy())
        rec["offset"][k] = np.degrees(s.offset.numpy())
        ints["mode"][k] = s.mode.numpy()
        ints["cp_index"][k] = s.cp_index.numpy()
        ints["cp_passed"][k] = s.cp_passed.numpy()

    sample(0)
    for k in range(1, samples + 1):
        if before is not None:
            before()
        swarm.advance(per, check=False)
        sample(k)
        if progress is not None:
            progress(1)
    if strict:
        swarm.check()
    return CourseRun(t=t, ok=s.status.numpy() == 0, **rec, **ints)
