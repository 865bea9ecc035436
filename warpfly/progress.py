"""Progress of a long command, on stderr: tqdm's bar on a terminal; in a log (CI, ``nohup``, a pipe, a notebook)
a plain line every few seconds, ``warpfly render: frame 120/240 (50 %), 2.1 frame/s, about 57 s left``.

Either way the run's pace is measured on its first frames (after the first, which carries the start-up: the
kernels' loading or compiling, the GL set-up): a run that this pace says passes a minute says so once, how long
it will take in all and that the estimate comes from the measured speed, whatever warpfly.guard's estimate from
the project's benchmarks said before the run. ``WARPFLY_PROGRESS_S`` sets the seconds between plain lines
(default 5; 0: a line per update)."""

from __future__ import annotations

import os
import sys
import time

EVERY_S = 5.0  # seconds between plain lines in a log
ANNOUNCE_S = 60.0  # a run measured to take this long or longer says so
MEASURE_FRAMES = 3  # ... measured over this many updates after the first
MEASURE_S = 10.0  # ... or over this long, whichever comes first (and at least one update)


def clock(seconds: float) -> str:
    """'45 s', '3 min 05 s', '2 h 07 min'."""
    s = max(0, round(seconds))
    if s < 60:
        return f"{s} s"
    if s < 3600:
        return f"{s // 60} min {s % 60:02d} s"
    return f"{s // 3600} h {s % 3600 // 60:02d} min"


def speed(rate: float) -> str:
    """'1730', '21.5', '0.412'."""
    return f"{rate:.0f}" if rate >= 100 else f"{rate:.3g}"


def every_s() -> float:
    """Seconds between plain lines: ``WARPFLY_PROGRESS_S`` if it is a number >= 0, else :data:`EVERY_S`."""
    try:
        x = float(os.environ.get("WARPFLY_PROGRESS_S", ""))
    except ValueError:
        return EVERY_S
    return x if x >= 0 and x == x and x != float("inf") else EVERY_S


class Progress:
    """Counts ``total`` units (frames) from ``initial``; :meth:`update` after each, :meth:`close` at the end
    (or use it as a context manager). ``quiet``: says nothing. ``stream``: default stderr. ``started``: when the
    run began (``time.perf_counter()``; default: now), for the estimate of the whole run and the last line."""

    def __init__(self, total: int, *, desc: str, unit: str = "frame", initial: int = 0, quiet: bool = False,
                 stream=None, announce_s: float = ANNOUNCE_S, started: float | None = None):
        self.total, self.desc, self.unit, self.done = int(total), desc, unit, int(initial)
        self.initial, self.quiet, self.announce_s = int(initial), quiet, announce_s
        self.stream = stream if stream is not None else sys.stderr
        self.every_s = every_s()
        self.started = time.perf_counter() if started is None else started
        self.startup_s: float | None = None  # from ``started`` to the first update [s]
        self.first_at: float | None = None  # when the first update came (its frame carries the start-up)
        self.first_done = 0
        self.announced = False
        self.estimate_s: float | None = None  # the whole run, as measured on its first frames [s]
        self._last_line = self.started
        self._lines = 0
        self._bar = None
        tty = getattr(self.stream, "isatty", lambda: False)()
        if not quiet and tty:
            from tqdm import tqdm

            self._bar = tqdm(total=self.total, initial=self.initial, unit=unit, desc=desc, file=self.stream)

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close(complete=exc[0] is None)
        return False

    def _say(self, text: str) -> None:
        if self._bar is not None:
            self._bar.write(text, file=self.stream)
        else:
            print(text, file=self.stream, flush=True)

    def rate(self) -> float | None:
        """Units per second since the first update (the start-up left out), or None before two updates."""
        if self.first_at is None or self.done <= self.first_done:
            return None
        dt = time.perf_counter() - self.first_at
        return (self.done - self.first_done) / dt if dt > 0 else None

    def update(self, n: int = 1) -> None:
        now = time.perf_counter()
        self.done += n
        if self._bar is not None:
            self._bar.update(n)
        if self.first_at is None:
            self.first_at, self.first_done = now, self.done
            self.startup_s = now - self.started
        if self.quiet:
            return
        rate = self.rate()
        if not self.announced and rate and (self.done - self.first_done >= MEASURE_FRAMES
                                           or now - self.first_at >= MEASURE_S):
            self.announced = True
            left = max(self.total - self.done, 0) / rate
            self.estimate_s = now - self.started + left
            if self.estimate_s >= self.announce_s:
                self._say(f"{self.desc}: {self.total - self.initial} {self.unit}s at {speed(rate)} {self.unit}/s "
                          f"(measured on this machine over {self.unit}s {self.first_done + 1}-{self.done}) take about "
                          f"{clock(self.estimate_s)} in all, {clock(left)} from now")
        if self._bar is None and now - self._last_line >= self.every_s and self.done < self.total:
            self._last_line = now
            self._lines += 1
            pct = 100.0 * self.done / self.total if self.total else 100.0
            pace = f", {speed(rate)} {self.unit}/s, about {clock((self.total - self.done) / rate)} left" if rate else ""
            self._say(f"{self.desc}: {self.unit} {self.done}/{self.total} ({pct:.0f} %){pace}")

    def close(self, complete: bool = True) -> None:
        if self._bar is not None:
            self._bar.close()
            self._bar = None
            return
        if self.quiet or not complete or not self._lines:
            return
        self._lines = 0
        took = time.perf_counter() - self.started
        self._say(f"{self.desc}: {self.done - self.initial} {self.unit}s in {clock(took)}")
