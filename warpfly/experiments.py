"""The paper's experiments (section 5), reproduced: Table 1, Fig. 14 (species on a straight course) and
Fig. 15 (the eight-control-point course). Each returns a JSON-ready dict and writes a PNG plot."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from .coefficients import get_coefficients
from .course import CourseRun, fly_fixed, fly_straight, level_command, sample_flight
from .errors import ConfigError
from .kernels.types import Mode
from .species import PRESETS, Species, with_angles, with_shape
from .swarm import Swarm

SPECIES = ["ageha", "monshiro", "ruri_tateha", "ichimonji_seseri"]

# Table 1 of the paper: Ageha, speed [cm/s] after 1, 10 and 60 s
TABLE1 = [
    {"row": "A", "feathering": None, "pitching": None, "paper": [0, 0, 0]},
    {"row": "B", "feathering": None, "pitching": (10, -10), "paper": [10, 10, 15]},
    {"row": "C", "feathering": (20, -20), "pitching": None, "paper": [10, 360, 360]},
    {"row": "D", "feathering": (20, -20), "pitching": (10, -10), "paper": [10, 360, 400]},
]
TABLE1_ROWS = [row["row"] for row in TABLE1]

TABLE1_PROTOCOLS = {
    "fixed": "controller off: every row flaps at the same command, the controller's level-flight command for "
             "Table 2's Ageha (eq. 10-12 at psi_v = 0: +53.6/-45.0 deg at 11.57 Hz, offset 0), from rest, heading +x; "
             "only the wing motion differs between the rows",
    "controlled": "the paper's controller (section 4.1, eq. 10-14) on a straight level course (a control point kept "
                  "200 cm ahead at the start height): amplitude, frequency and offset are the controller's",
}
"""The two readings of Table 1's "Table 2's Ageha parameters" (docs/calibration.md, "Table 1 protocol")."""
DEFAULT_PROTOCOL = "fixed"
PITCH_MODELS = {
    "paper": "the paper's body: pitching prescribed about the offset (Fig. 9 c), every force at the centre of mass",
    "dynamic": "beyond the paper: a pitch state driven by the wings' moment about the centre of mass and a drive "
               "towards the prescribed curve (the shape's pitch_* dynamics parameters)",
}
"""Which body flies an experiment: the presets' own (the paper's, ``paper``) or the opt-in dynamic pitch."""

TABLE1_STARTS = {
    "rest": "at rest in the air at the course height, the wings at the top of the stroke, flapping at once",
    "takeoff": "standing on the ground (controlled: 100 cm below the course line), flapping at once",
    "ramp": "fixed protocol only: at rest in the air, the wings folded up; the stroke opens to its full amplitude "
            "over the first second",
}
"""Start conditions of Table 1's flights (docs/calibration.md, "The first second")."""
TAKEOFF_CM = 100.0  # controlled take-off: the course line this far above the ground [cm]
RAMP_S = 1.0  # the ramp start: the stroke reaches its full amplitude after this long [s]


def _plt():
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def _finish(plt, fig, ax, xlabel: str, ylabel: str, title: str, path: Path) -> None:
    ax.set_xlabel(xlabel)
    ax.set_ylabel(ylabel)
    ax.set_title(title)
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def _label(angles):
    return "none" if angles is None else f"{angles[0]:+g}, {angles[1]:+g}"


def table1_variants(base: Species, rows=TABLE1_ROWS) -> list[Species]:
    """``base`` with each Table 1 row's feathering and pitching angles ((0, 0) where the row has none)."""
    by_row = {row["row"]: row for row in TABLE1}
    return [with_angles(base, by_row[r]["feathering"] or (0, 0), by_row[r]["pitching"] or (0, 0)) for r in rows]


def fly_table1(variants: list[Species], seconds: float, protocol: str = DEFAULT_PROTOCOL, *, device: str = "cpu",
               coefficients=None, strict: bool = True, progress=None, start: str = "rest") -> CourseRun:
    """Flies species variants under a Table 1 protocol (:data:`TABLE1_PROTOCOLS`) from a start condition
    (:data:`TABLE1_STARTS`), all in one launch per sample."""
    if protocol not in TABLE1_PROTOCOLS:
        raise ConfigError(f"protocol = {protocol!r}: expected one of {', '.join(TABLE1_PROTOCOLS)}")
    if start not in TABLE1_STARTS:
        raise ConfigError(f"start = {start!r}: expected one of {', '.join(TABLE1_STARTS)}")
    n = len(variants)
    if protocol == "controlled":
        if start == "ramp":
            raise ConfigError("start = 'ramp': only with protocol 'fixed' (the controller sets the amplitude)")
        return fly_straight(variants, seconds, device=device, coefficients=coefficients, strict=strict,
                            phase=np.zeros(n), progress=progress, takeoff_cm=TAKEOFF_CM if start == "takeoff" else 0.0)
    command = np.array([level_command(v) for v in variants]).T
    return fly_fixed(variants, seconds, command, device=device, coefficients=coefficients, strict=strict,
                     progress=progress, takeoff=start == "takeoff", ramp_s=RAMP_S if start == "ramp" else 0.0)


def with_pitch_model(sp: Species, pitch_model: str) -> Species:
    """``sp`` flown with the body of :data:`PITCH_MODELS` (``paper``: prescribed pitch)."""
    if pitch_model not in PITCH_MODELS:
        raise ConfigError(f"pitch_model = {pitch_model!r}: expected one of {', '.join(PITCH_MODELS)}")
    return with_shape(sp, pitch_model="prescribed" if pitch_model == "paper" else "dynamic")


TABLE1_MEAN_FROM_S = 10.0  # the mean pitch and offset columns average from here (or half a shorter run) [s]


def table1(seconds: float = 60.0, *, protocol: str = DEFAULT_PROTOCOL, start: str = "rest", device: str = "cpu",
           plot: Path | None = None, coefficients=None, pitch_model: str = "paper") -> dict:
    """Table 1: the four feathering / pitching configurations of Ageha under ``protocol`` (:data:`TABLE1_PROTOCOLS`),
    with the body of ``pitch_model`` (:data:`PITCH_MODELS`), batched in one swarm (one launch per sample).
    ``speed_cm_s`` is the forward speed along the course (x), averaged over 0.2 s [cm/s]; negative is backwards.
    ``horizontal_speed_cm_s`` is the horizontal speed in any direction; ``height_change_cm`` the height at the end
    minus at the start, ``height_excursion_cm`` the largest distance from the start height; ``mean_pitch_deg`` the
    body pitch and ``mean_offset_deg`` the offset angle it pitches about, averaged after TABLE1_MEAN_FROM_S."""
    base = with_pitch_model(PRESETS["ageha"], pitch_model)
    run = fly_table1(table1_variants(base), seconds, protocol, device=device, coefficients=coefficients, start=start)
    times = [t for t in (1.0, 10.0, 60.0) if t <= seconds + 1e-9]
    excursion = run.height_excursion()
    reach = run.time_to_reach(10.0, window_s=0.1)
    spread = run.speed_spread(min(10.0, seconds / 2))
    mean_from = min(TABLE1_MEAN_FROM_S, seconds / 2)
    pitch, offset = run.mean_pitch(mean_from), run.mean_offset(mean_from)
    rows = []
    for k, row in enumerate(TABLE1):
        vel = [[float(c[k]) for c in run.velocity_at(t)] for t in times]
        rows.append({"row": row["row"], "feathering_deg": _label(row["feathering"]), "pitching_deg": _label(row["pitching"]),
                     "times_s": times, "speed_cm_s": [v[0] for v in vel],
                     "horizontal_speed_cm_s": [float(np.hypot(*v)) for v in vel],
                     "paper_cm_s": row["paper"][: len(times)], "height_change_cm": float(run.height_drift()[k]),
                     "height_excursion_cm": float(excursion[k]),
                     "mean_pitch_deg": float(pitch[k]), "mean_offset_deg": float(offset[k]),
                     "time_to_10_cm_s": None if np.isnan(reach[k]) else float(reach[k]),
                     "speed_spread_cm_s": float(spread[k])})
    if plot:
        _plot_table1(run, rows, protocol, pitch_model, plot)
    command = level_command(base)
    return {"experiment": "table1", "species": "ageha", "seconds": seconds, "protocol": protocol,
            "protocol_description": TABLE1_PROTOCOLS[protocol], "pitch_model": pitch_model,
            "pitch_model_description": PITCH_MODELS[pitch_model], "start": start,
            "start_description": TABLE1_STARTS[start], "coefficients": get_coefficients(coefficients).name,
            "command": None if protocol != "fixed" else
            {"up_deg": command[0], "down_deg": command[1], "freq_hz": command[2], "offset_deg": command[3]},
            "mean_from_s": mean_from, "rows": rows}


def _plot_table1(run: CourseRun, rows: list[dict], protocol: str, pitch_model: str, path: Path) -> None:
    """Forward speed per row: averaged over each 0.2 s as a line, the raw within-beat oscillation faint, the paper's
    values as markers; the legend outside the axes."""
    plt = _plt()
    fig, ax = plt.subplots(figsize=(9, 4))
    k = int(round(0.2 * (len(run.t) - 1) / max(run.t[-1], 1e-9)))
    for j, row in enumerate(rows):
        (line,) = ax.plot(run.t[k:], (run.x[k:, j] - run.x[:-k, j]) / (run.t[k:] - run.t[:-k]), lw=1.5,
                          label=f"{row['row']}: feathering {row['feathering_deg']}, pitching {row['pitching_deg']}")
        ax.plot(run.t, run.u[:, j], lw=0.3, alpha=0.25, color=line.get_color())
        ax.plot(row["times_s"], row["paper_cm_s"], "o", mfc="none", color=line.get_color())
    ax.plot([], [], "ko", mfc="none", label="paper (Table 1)")
    ax.set_xlabel("time [s]")
    ax.set_ylabel("forward speed [cm/s]")
    ax.set_title(f"Table 1: Ageha, feathering and pitching ({protocol}, {pitch_model} body)")
    ax.legend(fontsize=8, loc="upper left", bbox_to_anchor=(1.01, 1.0))
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def cruise(seconds: float = 60.0, *, device: str = "cpu", coefficients=None) -> dict:
    """The Table 2 species on the controlled straight course (course.fly_straight: the paper's controller, a
    control point kept 200 cm ahead at the start height), from rest: forward speed at 10 s and at the end
    (averaged over 0.2 s) [cm/s] and the largest height excursion after the first 2 s [cm]."""
    sps = [PRESETS[n] for n in SPECIES]
    run = fly_straight(sps, seconds, device=device, coefficients=coefficients, phase=np.zeros(len(sps)))
    times = [t for t in (10.0, seconds) if t <= seconds + 1e-9]
    exc = run.height_excursion(min(2.0, seconds / 2))
    rows = [{"species": n, "times_s": times, "speed_cm_s": [float(run.speed_at(t)[k]) for t in times],
             "height_excursion_cm": float(exc[k])} for k, n in enumerate(SPECIES)]
    return {"experiment": "cruise", "seconds": seconds, "coefficients": get_coefficients(coefficients).name,
            "rows": rows}


FEATHER_SCALES = (0.0, 0.5, 1.0, 1.5, 2.0, 3.0)
"""The claims' feathering scan: the species' Table 2 feathering angles times these (clipped to +-90 deg)."""
FREQ_STEPS = (0.0, 0.25, 0.5, 0.75, 1.0)
"""The claims' frequency scan: freq_min + (freq_max - freq_min) times these [-]."""
CLAIM_SLOW = 0.15  # "at most slow flight": pitching alone below this share of feathering alone's speed
CLAIM_STILL_CM_S = 5.0  # "no forward flight": flapping alone below this [cm/s]


def _scaled_feathering(sp: Species, k: float) -> tuple[float, float]:
    return (float(np.clip(k * sp.feather_up_deg, -90, 90)), float(np.clip(k * sp.feather_down_deg, -90, 90)))


def claims(seconds: float = 12.0, *, device: str = "cpu", coefficients=None, pitch_model: str = "paper",
           species_names=SPECIES) -> dict:
    """The paper's claims about the wing motions (section 5, Table 1), checked in every species, not only the
    calibrated Ageha: each species flies with the controller off at its own level-flight command (eq. 10-12 at
    psi_v = 0), offset 0, from rest, heading +x, as Table 1's ``fixed`` protocol, and

    - flapping alone (no feathering, no pitching) gives no forward flight;
    - pitching alone (Table 2's pitching angles, no feathering) at most slow flight (below CLAIM_SLOW of the
      speed of feathering alone);
    - feathering alone (Table 2's feathering, no pitching) is what propels;
    - the speed rises with the feathering amplitude (FEATHER_SCALES times Table 2's, no pitching) up to an optimum
      (``feather_optimum_scale``: where it lies) and falls beyond it;
    - the speed rises with the flapping frequency (FREQ_STEPS across Table 2's range, the whole motion).

    Speeds are forward speeds at the end averaged over 0.2 s [cm/s]; ``height_change_cm`` the height at the end
    minus at the start, per flight."""
    fleet, cmds, keys = [], [], []
    for name in species_names:
        sp = with_pitch_model(PRESETS[name], pitch_model)
        up, down, freq, offset = level_command(sp)
        flights = [("flapping", with_angles(sp, (0, 0), (0, 0)), freq), ("pitching", with_angles(sp, (0, 0), None), freq),
                   ("feathering", with_angles(sp, None, (0, 0)), freq), ("all", sp, freq)]
        flights += [(f"feather_x{k:g}", with_angles(sp, _scaled_feathering(sp, k), (0, 0)), freq) for k in FEATHER_SCALES]
        flights += [(f"freq_{f:g}", sp, sp.freq_min_hz + (sp.freq_max_hz - sp.freq_min_hz) * f) for f in FREQ_STEPS]
        for label, v, f in flights:
            fleet.append(v)
            cmds.append((up, down, f, offset))
            keys.append((name, label))
    run = fly_fixed(fleet, seconds, np.array(cmds).T, device=device, coefficients=coefficients)
    speed, dz = run.speed_at(seconds), run.height_drift()
    got = {k: (float(speed[i]), float(dz[i])) for i, k in enumerate(keys)}
    rows = []
    for name in species_names:
        sp = PRESETS[name]
        v = {label: got[(name, label)][0] for n, label in keys if n == name}
        h = {label: got[(name, label)][1] for n, label in keys if n == name}
        feather = [v[f"feather_x{k:g}"] for k in FEATHER_SCALES]
        freq = [v[f"freq_{f:g}"] for f in FREQ_STEPS]
        best = int(np.argmax(feather))
        rises = all(b > a for a, b in zip(feather[: best + 1], feather[1: best + 1]))
        falls = all(b <= a for a, b in zip(feather[best:], feather[best + 1:]))
        checks = {
            "flapping_alone_still": abs(v["flapping"]) <= CLAIM_STILL_CM_S,
            "pitching_alone_slow": abs(v["pitching"]) <= CLAIM_SLOW * abs(v["feathering"]),
            "feathering_propels": v["feathering"] > max(100.0, abs(v["flapping"]), abs(v["pitching"])),
            "feathering_amplitude_optimum": bool(rises and falls and best > 0),
            "frequency_raises_speed": all(b > a for a, b in zip(freq, freq[1:])),
        }
        up, down, f0, _ = level_command(sp)
        rows.append({"species": name, "command": {"up_deg": up, "down_deg": down, "freq_hz": f0},
                     "speed_cm_s": {k: v[k] for k in ("flapping", "pitching", "feathering", "all")},
                     "height_change_cm": {k: h[k] for k in ("flapping", "pitching", "feathering", "all")},
                     "feather_scales": list(FEATHER_SCALES), "feather_speed_cm_s": feather,
                     "feather_optimum_scale": FEATHER_SCALES[best],
                     "freq_hz": [sp.freq_min_hz + (sp.freq_max_hz - sp.freq_min_hz) * f for f in FREQ_STEPS],
                     "freq_speed_cm_s": freq, "checks": {k: bool(x) for k, x in checks.items()}})
    return {"experiment": "claims", "seconds": seconds, "pitch_model": pitch_model,
            "coefficients": get_coefficients(coefficients).name, "rows": rows}


FIG14_HEIGHT = 150.0  # [cm]
FIG14_SPACING = 300.0  # control points every this far along +x [cm]


def fly_fig14(sps: list[Species], seconds: float, *, device: str = "cpu", coefficients=None, strict: bool = True,
              progress=None) -> CourseRun:
    """Fig. 14's flight: each species on a straight course of control points (every FIG14_SPACING cm along +x at
    FIG14_HEIGHT, radius 2 cm or the species' Table 2 radius if larger: with Table 2's 1 cm our Monshiro can
    circle its first point for many seconds; this experiment is about the flight between points), from rest."""
    n = len(sps)
    pts = [[[FIG14_SPACING * (k + 1), 0.0, FIG14_HEIGHT, max(2.0, sps[i].cp_radius_cm)] for k in range(60)]
           for i in range(n)]
    swarm = Swarm(sps, np.arange(n), np.tile([0.0, 0.0, FIG14_HEIGHT], (n, 1)), yaw_deg=0.0, control_points=pts,
                  coefficients=coefficients, device=device)
    return sample_flight(swarm, seconds, strict=strict, progress=progress)


def fig14_start(seconds: float) -> float:
    """Fig. 14's measures skip the first 2 s (the start), or half of a shorter run [s]."""
    return min(2.0, seconds / 2)


def species(seconds: float = 20.0, *, device: str = "cpu", plot: Path | None = None, coefficients=None) -> dict:
    """Fig. 14 (:func:`fly_fig14`): bobbing (within the beat), glide share, dives, mean speed, and the correlation
    of the flapping angle with the height (< 0: the body moves opposite to the wings) of each species."""
    names = SPECIES
    sps = [PRESETS[n] for n in names]
    n = len(sps)
    run = fly_fig14(sps, seconds, device=device, coefficients=coefficients)
    start = fig14_start(seconds)
    bob = run.bobbing(start)
    corr = run.wing_body_correlation(start)
    rows = []
    for k, name in enumerate(names):
        rows.append({"species": name, "mean_speed_cm_s": float(run.mean_speed(start)[k]),
                     "vertical_oscillation_cm": float(bob[k]), "glide_share": float(run.share(Mode.GLIDE, start)[k]),
                     "dives": int(run.episodes(Mode.DIVE)[k]), "wing_body_correlation": float(corr[k]),
                     "height_range_cm": [float(run.z[:, k].min()), float(run.z[:, k].max())],
                     "height_range_after_start_cm": float(np.ptp(run.z[run.window(start), k])),
                     "points_passed": int(run.cp_passed[-1, k])})
    if plot:
        plt = _plt()
        fig, axes = plt.subplots(n, 1, figsize=(9, 2.0 * n), sharex=False)
        for k, ax in enumerate(axes):
            w = run.window(0.0, min(seconds, 4.0))
            ax.plot(run.x[w, k], run.z[w, k], lw=1)
            m = run.mode[w, k]
            for mode, c in ((Mode.GLIDE, "tab:green"), (Mode.DIVE, "tab:red")):
                sel = m == int(mode)
                if sel.any():
                    ax.scatter(run.x[w, k][sel], run.z[w, k][sel], s=2, c=c, label=mode.name.lower())
            ax.set_title(f"{names[k]}: side view, first {min(seconds, 4.0):g} s", fontsize=9)
            ax.set_ylabel("z [cm]")
            if ax.get_legend_handles_labels()[0]:
                ax.legend(fontsize=7, loc="upper right")
        axes[-1].set_xlabel("x [cm]")
        fig.tight_layout()
        fig.savefig(plot, dpi=110)
        plt.close(fig)
    return {"experiment": "species", "seconds": seconds, "coefficients": get_coefficients(coefficients).name,
            "rows": rows}


COURSE = [(300, 0, 150), (450, 250, 170), (300, 500, 150), (0, 600, 130), (-300, 500, 150), (-450, 250, 170),
          (-300, 0, 150), (0, -100, 140)]
"""Fig. 15's eight control points (the figure is missing: a closed loop of about 9 m, warpfly's own) [cm]."""


def retries(run: CourseRun, k: int, points: np.ndarray) -> int:
    """Approaches that missed, until the course is done: the butterfly comes near its current control point (within
    4 radii + 30 cm) and leaves that neighbourhood again (beyond 1.5 times it) without having reached the point.
    (After the last point the target stays there, and circling it is not a retry.)"""
    pos = np.column_stack([run.x[:, k], run.y[:, k], run.z[:, k]])
    idx = np.minimum(run.cp_index[:, k], len(points) - 1)
    d = np.linalg.norm(pos - points[idx, :3], axis=1)
    near_r = 4 * points[idx, 3] + 30.0
    done = np.flatnonzero(run.cp_passed[:, k] >= len(points))
    end = int(done[0]) if done.size else len(d)
    count, near = 0, False
    for t in range(1, end):
        if idx[t] != idx[t - 1]:  # reached: a new point, a new approach
            near = False
            continue
        if not near and d[t] < near_r[t]:
            near = True
        elif near and d[t] > 1.5 * near_r[t]:
            near = False
            count += 1
    return count


def fly_fig15(sps: list[Species], seconds: float, *, device: str = "cpu", coefficients=None, strict: bool = True,
              progress=None) -> tuple[CourseRun, np.ndarray]:
    """Fig. 15's flight: each species flies the eight-point course once (radius as in Table 2), from rest at
    (0, -100, 140) cm heading 45 deg. Returns the run and the points, shape (N, 8, 4) [cm]."""
    n = len(sps)
    pts = np.array([[[x, y, z, sps[i].cp_radius_cm] for x, y, z in COURSE] for i in range(n)], dtype=np.float64)
    swarm = Swarm(sps, np.arange(n), np.tile([0.0, -100.0, 140.0], (n, 1)), yaw_deg=45.0, control_points=list(pts),
                  loop=0, coefficients=coefficients, device=device)
    return sample_flight(swarm, seconds, strict=strict, progress=progress), pts


def completion_time(run: CourseRun, k: int, n_points: int) -> float | None:
    """When butterfly k had reached all n_points control points [s], or None."""
    done = np.flatnonzero(np.minimum(run.cp_passed[:, k], n_points) >= n_points)
    return float(run.t[done[0]]) if done.size else None


def course(seconds: float = 60.0, *, device: str = "cpu", plot: Path | None = None, coefficients=None) -> dict:
    """Fig. 15 (:func:`fly_fig15`): points passed, retries and the time taken per species."""
    names = SPECIES
    sps = [PRESETS[n] for n in names]
    run, pts = fly_fig15(sps, seconds, device=device, coefficients=coefficients)
    rows = []
    for k, name in enumerate(names):
        passed = np.minimum(run.cp_passed[:, k], len(COURSE))
        rows.append({"species": name, "points_passed": int(passed[-1]), "of": len(COURSE), "retries": retries(run, k, pts[k]),
                     "time_s": completion_time(run, k, len(COURSE)), "radius_cm": sps[k].cp_radius_cm})
    if plot:
        plt = _plt()
        fig, ax = plt.subplots(figsize=(7, 7))
        c = np.array(COURSE)
        for k, name in enumerate(names):
            done = np.flatnonzero(np.minimum(run.cp_passed[:, k], len(COURSE)) >= len(COURSE))
            end = done[0] + 1 if done.size else len(run.t)
            ax.plot(run.x[:end, k], run.y[:end, k], lw=1, label=name)
        ax.scatter(c[:, 0], c[:, 1], c="k", marker="x", zorder=5)
        for i, (x, y, _) in enumerate(COURSE):
            ax.annotate(str(i + 1), (x, y), textcoords="offset points", xytext=(5, 5))
        ax.set_aspect("equal")
        _finish(plt, fig, ax, "x [cm]", "y [cm]", "Fig. 15: the eight-point course, top view", plot)
    return {"experiment": "course", "seconds": seconds, "coefficients": get_coefficients(coefficients).name,
            "points_cm": [list(p) for p in COURSE], "rows": rows}


def format_table(result: dict) -> str:
    """The experiment's table as text."""
    rows = result["rows"]
    if result["experiment"] == "table1":
        head = f"{'row':>3} {'feathering':>10} {'pitching':>9} | " + " | ".join(
            f"{t:>3g} s: warpfly / paper" for t in rows[0]["times_s"])
        head += " | height change cm | mean pitch deg | mean offset deg"
        cmd = result.get("command")
        flap = "" if not cmd else (f"; flapping {cmd['up_deg']:+.1f}/{cmd['down_deg']:+.1f} deg at {cmd['freq_hz']:.2f} Hz, "
                                   f"offset {cmd['offset_deg']:g} deg")
        lines = [f"Table 1, protocol {result['protocol']} ({result['pitch_model']} body{flap}); lift/drag "
                 f"{result['coefficients']}; means after {result['mean_from_s']:g} s",
                 head, "-" * len(head)]
        for r in rows:
            cells = " | ".join(f"{v:>8.0f} / {p:<7.0f}  " for v, p in zip(r["speed_cm_s"], r["paper_cm_s"]))
            lines.append(f"{r['row']:>3} {r['feathering_deg']:>10} {r['pitching_deg']:>9} | {cells} | "
                         f"{r['height_change_cm']:>16.0f} | {r['mean_pitch_deg']:>14.1f} | {r['mean_offset_deg']:>15.1f}")
        return "\n".join(lines)
    if result["experiment"] == "claims":
        head = (f"{'species':<18} {'flapping':>9} {'pitching':>9} {'feathering':>10} {'all':>6} | "
                f"{'feathering x' + ','.join(f'{k:g}' for k in rows[0]['feather_scales']):>34} | {'frequency scan':>26} | claims")
        lines = [f"The paper's claims per species ({result['pitch_model']} body): controller off at each species' "
                 f"level-flight command, offset 0, speed [cm/s] at {result['seconds']:g} s", head, "-" * len(head)]
        for r in rows:
            sp = r["speed_cm_s"]
            scan = " ".join(f"{v:.0f}" for v in r["feather_speed_cm_s"])
            fq = " ".join(f"{v:.0f}" for v in r["freq_speed_cm_s"])
            bad = [k for k, ok in r["checks"].items() if not ok]
            lines.append(f"{r['species']:<18} {sp['flapping']:>9.0f} {sp['pitching']:>9.0f} {sp['feathering']:>10.0f} "
                         f"{sp['all']:>6.0f} | {scan:>34} | {fq:>26} | {'all hold' if not bad else 'FAIL: ' + ', '.join(bad)}")
        return "\n".join(lines)
    if result["experiment"] == "species":
        head = f"{'species':<18} {'speed cm/s':>10} {'bob cm':>7} {'glide':>6} {'dives':>5} {'wing-body r':>11} {'passed':>6}"
        lines = [head, "-" * len(head)]
        for r in rows:
            lines.append(f"{r['species']:<18} {r['mean_speed_cm_s']:>10.0f} {r['vertical_oscillation_cm']:>7.2f} "
                         f"{r['glide_share']:>6.2f} {r['dives']:>5d} {r['wing_body_correlation']:>11.2f} {r['points_passed']:>6d}")
        return "\n".join(lines)
    head = f"{'species':<18} {'radius':>6} {'passed':>8} {'retries':>7} {'time s':>7}"
    lines = [head, "-" * len(head)]
    for r in rows:
        t = "-" if r["time_s"] is None else f"{r['time_s']:.1f}"
        lines.append(f"{r['species']:<18} {r['radius_cm']:>6g} {r['points_passed']:>4d}/{r['of']:<3d} {r['retries']:>7d} {t:>7}")
    return "\n".join(lines)


__all__ = ["DEFAULT_PROTOCOL", "TABLE1_PROTOCOLS", "claims", "completion_time", "course", "cruise", "format_table",
           "fly_fig14", "fly_fig15", "fly_table1", "retries", "species", "table1", "table1_variants"]
