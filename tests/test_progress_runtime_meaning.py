"""warpfly/progress.py and warpfly/runtime.py against hand-computed expectations: the clock's unit boundaries, a
plain line exactly every ``WARPFLY_PROGRESS_S`` seconds, Warp held quiet from the first import, the CUDA driver's
note passed on whole, and a CUDA device index one past the last refused."""

import os
import subprocess
import sys

import pytest

from warpfly.progress import Progress, clock


@pytest.mark.parametrize("seconds,text", [(0, "0 s"), (59.4, "59 s"), (59.5, "1 min 00 s"), (60, "1 min 00 s"),
                                          (61, "1 min 01 s"), (3599, "59 min 59 s"), (3600, "1 h 00 min"),
                                          (7265, "2 h 01 min"), (-3, "0 s")])
def test_the_clock_changes_unit_at_a_minute_and_an_hour(seconds, text):
    assert clock(seconds) == text


def test_a_plain_line_comes_exactly_every_interval(monkeypatch):
    """Updates exactly 5 s apart with WARPFLY_PROGRESS_S=5: a line at every one of them (the interval is reached,
    not passed); 2.5 s apart: a line at every second one."""
    import io

    from warpfly import progress

    for step, every_nth in ((5.0, 1), (2.5, 2)):
        now = [100.0]
        monkeypatch.setattr(progress.time, "perf_counter", lambda: now[0])
        monkeypatch.setenv("WARPFLY_PROGRESS_S", "5")
        out = io.StringIO()
        with Progress(9, desc="d", stream=out) as bar:
            for _ in range(8):
                now[0] += step
                bar.update(1)
        frames = [ln for ln in out.getvalue().splitlines() if ln.startswith("d: frame ")]
        assert [ln.split(" (")[0] for ln in frames] == [f"d: frame {k}/9" for k in range(every_nth, 9, every_nth)]


def _fresh(code: str) -> subprocess.CompletedProcess:
    env = {k: v for k, v in os.environ.items() if k not in ("WARPFLY_VERBOSE", "WARP_LOG_LEVEL")}
    return subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=300, env=env)


def test_warp_is_held_at_warnings_from_the_first_import():
    """warpfly's Warp start-up (warpfly.runtime, which every command and the Swarm import) lowers Warp's messages to
    warnings and errors; verbose(True) gives Warp's own level back, verbose(False) lowers it again, and verbose()
    with no argument lets the messages through as its docstring says."""
    res = _fresh("import warp as wp, warpfly, warpfly.runtime\n"
                 "print(wp.config.log_level, wp.LOG_WARNING)\n"
                 "warpfly.verbose(True); print(wp.config.log_level, wp.LOG_INFO)\n"
                 "warpfly.verbose(False); print(wp.config.log_level)\n"
                 "warpfly.verbose(); print(wp.config.log_level)\n")
    assert res.returncode == 0, res.stderr
    (quiet, warning), (loud, info), (again,), (default,) = (ln.split() for ln in res.stdout.splitlines())
    assert quiet == warning and loud == info and again == warning and default == info


def test_the_cuda_drivers_note_is_passed_on_whole():
    """Where Warp finds no CUDA driver, its start-up line (held back) is quoted in the error for --device cuda, from
    its first word, without Warp's own prefix."""
    import warp as wp

    if wp.is_cuda_available():
        pytest.skip("a CUDA driver is present: Warp says nothing to pass on")
    res = _fresh("from warpfly.runtime import resolve_device\nfrom warpfly.errors import ConfigError\n"
                 "try:\n    resolve_device('cuda')\nexcept ConfigError as e:\n    print(e)\n")
    assert res.returncode == 0, res.stderr
    why = res.stdout.strip().partition("; Warp: ")[2]
    assert why.startswith("Could not find or load the NVIDIA CUDA driver"), res.stdout
    assert "Warp CUDA" not in why and res.stderr == ""


def test_a_cuda_index_one_past_the_last_device_is_refused(monkeypatch):
    """cuda:0 on a machine of one GPU is that GPU; cuda:1 names the one device there is (Warp's count stood in)."""
    import warp as wp

    from warpfly import runtime
    from warpfly.errors import ConfigError

    monkeypatch.setattr(wp, "is_cuda_available", lambda: True)
    monkeypatch.setattr(wp, "get_cuda_device_count", lambda: 1)
    monkeypatch.setattr(wp, "get_device", lambda d: d)
    assert runtime.resolve_device("cuda:0") == "cuda:0"
    with pytest.raises(ConfigError, match=r"device = 'cuda:1': this machine has 1 CUDA device"):
        runtime.resolve_device("cuda:1")
