"""The wing beat on film (docs/rendering.md, "Wing motion at 24, 30 and 60 fps"): for each species' fastest beat
(Table 2's freq_max_hz) and each frame rate, the beats between two frames; the beat a viewer sees without motion
blur (sampling aliases it to |f - k fps| for the nearest whole k; at exactly half a beat per frame the wings
flip between two poses); and how much of that aliased beat a shutter of 180, 270 or 360 degrees leaves: an
exposure of T seconds averages the wing's motion over T, which scales a beat of frequency f by
|sin(pi f T) / (pi f T)| (1: as sharp as without blur; 0: every frame shows the same fan of the whole stroke).

    python benchmarks/beat_table.py        (prints the Markdown table; tests/test_render_look.py checks the docs)
"""

from __future__ import annotations

import math

from warpfly.species import PRESETS

FPS = (24, 30, 60)
SHUTTERS_DEG = (180.0, 270.0, 360.0)


def left(f: float, exposure_s: float) -> float:
    """The share of a beat of f [Hz] an exposure of ``exposure_s`` leaves (a box filter's gain)."""
    x = math.pi * f * exposure_s
    return abs(math.sin(x) / x) if x else 1.0


def table() -> str:
    head = " / ".join(f"{s:.0f}°" for s in SHUTTERS_DEG)
    lines = [f"| species (fastest beat) | fps | beats per frame | seen without blur | beat left at {head} |",
             "|---|---|---|---|---|"]
    for name, sp in PRESETS.items():
        f = sp.freq_max_hz
        for fps in FPS:
            per_frame = f / fps
            seen = abs(f - round(per_frame) * fps)
            if abs(per_frame % 1 - 0.5) < 1e-9:
                look = "flips between 2 poses"
            else:
                look = f"{seen:.0f} Hz" + (" (reversed)" if per_frame % 1 > 0.5 else "")
            gains = " / ".join(f"{left(f, s / 360.0 / fps):.2f}" for s in SHUTTERS_DEG)
            lines.append(f"| {name} ({f:g} Hz) | {fps} | {per_frame:.2f} | {look} | {gains} |")
    return "\n".join(lines)


if __name__ == "__main__":
    print(table())
