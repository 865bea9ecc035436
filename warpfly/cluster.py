"""Ray for warpfly's distributed commands: ``warpfly sweep``, ``warpfly render --chunks`` and ``warpfly tune
--workers``. One way to join or start a cluster (:func:`ray_session`), one message when Ray is missing, and the
distributed tuning search: each round's candidates split into slices flown as Ray tasks (:func:`tune_on_ray`).
Ray is an optional dependency (``pip install "warpfly[cluster]"``)."""

from __future__ import annotations

import os
import re
import signal
import socket
import time
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from .errors import ConfigError

CPU_THREADS_ENV = "WARPFLY_CPU_THREADS"  # caps the flight kernel's CPU threads (warpfly.sim.stepper)
CONNECT_TIMEOUT_S = 15.0  # --ray ADDRESS must answer as a Ray (gRPC) server within this
ADDRESS = re.compile(r"(ray://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9_.-]+):([0-9]{1,5})")
# an HTTP/2 client's preface and an empty SETTINGS frame: a gRPC server (Ray's GCS, a Ray client server) answers
# with a SETTINGS frame of its own (type 4 on stream 0)
H2_PREFACE = b"PRI * HTTP/2.0\r\n\r\nSM\r\n\r\n" + b"\x00\x00\x00\x04\x00\x00\x00\x00\x00"


def cluster_missing(command: str) -> ConfigError:
    return ConfigError(f"{command} needs Ray, which is not installed: pip install \"warpfly[cluster]\"")


def import_ray(command: str):
    try:
        import ray
    except ImportError:
        raise cluster_missing(command) from None
    return ray


class RaySession:
    """Ray as :func:`ray_session` gives it: ``ray`` the module, ``started_here`` whether this command started it."""

    def __init__(self, ray, started_here: bool):
        self.ray, self.started_here = ray, started_here

    def cancel(self, refs) -> None:
        """Stops the tasks of ``refs`` still running (Ctrl-C, an error). A Ray started here goes down with its
        workers when the session ends, so nothing is cancelled one by one: force-cancelling a task that is just
        finishing trips a check in Ray's core ("Tried to complete task that was not pending") and aborts the
        process. On a cluster each task is cancelled (without force: the task gets a KeyboardInterrupt)."""
        if self.started_here:
            return
        for ref in refs:
            self.ray.cancel(ref)

    def as_completed(self, refs):
        """Yields (ref, result) for the tasks of ``refs`` in the order they finish; if waiting or a task fails (Ctrl-C,
        an error), or the caller stops early, the rest are cancelled (:meth:`cancel`) and the error goes on."""
        try:
            pending = list(refs)
            while pending:
                ready, pending = self.ray.wait(pending, num_returns=1)
                for ref in ready:
                    yield ref, self.ray.get(ref)
        except BaseException:
            self.cancel(refs)
            raise


def check_address(address: str | None, timeout: float = CONNECT_TIMEOUT_S) -> None:
    """Refuses, in one line, a ``--ray`` address that is not ``auto``, ``HOST:PORT`` or ``ray://HOST:PORT``, or
    whose server does not answer as a gRPC server within ``timeout`` seconds (Ray's own connect retries a port
    that accepts but is not Ray for over a minute)."""
    if address is None or address in ("auto", "local"):
        return
    m = ADDRESS.fullmatch(address)
    if m is None or not 1 <= int(m.group(3)) <= 65535:
        raise ConfigError(f"--ray = {address!r}: not a Ray address (HOST:PORT, ray://HOST:PORT or auto)")
    if os.environ.get("RAY_USE_TLS", "0").lower() in ("1", "true"):
        return  # (TLS: the plain preface below would not be answered)
    host, port = m.group(2).strip("[]"), int(m.group(3))
    t0 = time.monotonic()
    try:
        with socket.create_connection((host, port), timeout=timeout) as sock:
            sock.settimeout(max(0.1, timeout - (time.monotonic() - t0)))
            sock.sendall(H2_PREFACE)
            head = b""
            while len(head) < 9:
                more = sock.recv(9 - len(head))
                if not more:
                    break
                head += more
    except socket.timeout:
        raise ConfigError(f"--ray = {address!r}: no Ray cluster answered there within {timeout:g} s") from None
    except OSError as err:
        raise ConfigError(f"--ray = {address!r}: cannot connect: {err.strerror or err}") from None
    if len(head) < 9 or head[3] != 4:
        raise ConfigError(f"--ray = {address!r}: the server there is not a Ray cluster (it does not speak gRPC)")


@contextmanager
def _handlers_kept():
    """The process's signal handlers as they were, whatever ``ray.init`` sets: it installs a SIGTERM handler of its
    own (``sys.exit(15)``: no cleanup message, exit 15) and its core worker a C++ one that prints a stack dump;
    warpfly's (warpfly.signals) must stay the ones that run. A SIGTERM that Ray's handler took during its init
    comes out as warpfly's Terminated."""
    from . import signals

    sigs = [s for s in (signal.SIGINT, *signals.SIGNALS)]
    before = {s: signal.getsignal(s) for s in sigs}
    try:
        yield
    except SystemExit as err:
        if err.code == signal.SIGTERM and before.get(signal.SIGTERM) is signals.handler:
            signals.handler(signal.SIGTERM, None)
        raise
    finally:
        for sig, h in before.items():
            if h is not None:
                signal.signal(sig, h)


@contextmanager
def ray_session(command: str, address: str | None = None, workers: int | None = None) -> Iterator[RaySession]:
    """Ray, joined at ``address`` or started locally with ``workers`` CPUs (default: all), shut down on leaving
    if it was started here (an initialised Ray, e.g. a caller's, is used as it is); the commands check ``address``
    (:func:`check_address`) before any work, not here."""
    ray = import_ray(command)
    started_here = not ray.is_initialized()
    if started_here:
        try:
            with _handlers_kept():
                if address:
                    ray.init(address=address, log_to_driver=False)
                else:
                    ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False)
        except (ConnectionError, ValueError, RuntimeError) as err:
            with _handlers_kept():
                ray.shutdown()
            what = f"--ray = {address!r}" if address else command
            raise ConfigError(f"{what}: Ray did not start: {str(err).splitlines()[0] if str(err) else type(err).__name__}") from None
    try:
        yield RaySession(ray, started_here)
    finally:
        if started_here:
            with _handlers_kept():
                ray.shutdown()


def _evaluate_slice(objective, params: list[dict], device: str, threads: int):
    """One Ray task of :func:`tune_on_ray`: a slice of a round's candidates flown as one batch."""
    os.environ[CPU_THREADS_ENV] = str(threads)
    from . import tune
    from .runtime import quiet_warp, resolve_device

    quiet_warp()
    return tune.evaluate(objective, params, device=resolve_device(device))


def tune_on_ray(objective, *, address: str | None = None, workers: int | None = None, slices: int | None = None,
                gpus_per_task: float = 0.0, device: str = "cpu", max_retries: int = 2,
                progress: Callable[[int], None] | None = None):
    """:func:`warpfly.tune.run` with every round's candidates split into ``slices`` (default: the cluster's CPUs
    divided by the CPUs a task takes) contiguous slices, each flown as one batch by a Ray task (one CPU, or
    ``gpus_per_task`` of a GPU with ``device`` cuda). Candidates fly independently, so the scores, and the
    result, are those of one local batch (tests/test_tune.py)."""
    from . import tune

    check_address(address)
    with ray_session("warpfly tune --workers", address, workers) as session:
        ray = session.ray
        n_slices = slices or max(1, int(ray.cluster_resources().get("GPU" if gpus_per_task else "CPU", 1)
                                        / (gpus_per_task or 1)))
        task = ray.remote(num_cpus=1, num_gpus=gpus_per_task, max_retries=max_retries,
                          retry_exceptions=False)(_evaluate_slice)
        obj_ref = ray.put(objective)
        samples = objective.samples()

        def evaluate(obj, params, *, device=device, progress=progress):
            cuts = np.linspace(0, len(params), min(n_slices, len(params)) + 1).astype(int)
            refs = [task.remote(obj_ref, params[a:b], device, 1) for a, b in zip(cuts[:-1], cuts[1:])]
            order = {ref: k for k, ref in enumerate(refs)}
            done: dict[int, tuple] = {}
            reported = 0
            for ref, result in session.as_completed(refs):
                done[order[ref]] = result
                if progress is not None:  # the round's samples, in proportion to the candidates flown
                    flown = sum(int(cuts[k + 1] - cuts[k]) for k in done)
                    now = samples * flown // len(params)
                    progress(now - reported)
                    reported = now
            parts = [done[k] for k in range(len(refs))]
            scores = np.concatenate([p[0] for p in parts])
            values = {label: np.concatenate([p[1][label] for p in parts]) for label in parts[0][1]}
            return scores, values

        return tune.run(objective, device=device, progress=progress, evaluate_batch=evaluate)
