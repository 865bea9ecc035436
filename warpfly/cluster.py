"""Ray for warpfly's distributed commands: ``warpfly sweep``, ``warpfly render --chunks`` and ``warpfly tune
--workers``. One way to join or start a cluster (:func:`ray_session`), one message when Ray is missing, and the
distributed tuning search: each round's candidates split into slices flown as Ray tasks (:func:`tune_on_ray`).
Ray is an optional dependency (``pip install "warpfly[cluster]"``)."""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator
from contextlib import contextmanager

import numpy as np

from .errors import ConfigError

CPU_THREADS_ENV = "WARPFLY_CPU_THREADS"  # caps the flight kernel's CPU threads (warpfly.sim.stepper)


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


@contextmanager
def ray_session(command: str, address: str | None = None, workers: int | None = None) -> Iterator[RaySession]:
    """Ray, joined at ``address`` or started locally with ``workers`` CPUs (default: all), shut down on leaving
    if it was started here (an initialised Ray, e.g. a caller's, is used as it is)."""
    ray = import_ray(command)
    started_here = not ray.is_initialized()
    if started_here:
        if address:
            ray.init(address=address, log_to_driver=False)
        else:
            ray.init(num_cpus=workers or os.cpu_count() or 1, include_dashboard=False, log_to_driver=False)
    try:
        yield RaySession(ray, started_here)
    finally:
        if started_here:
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
