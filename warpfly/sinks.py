"""The one sink protocol every writer of an output follows (MP4 and PNG folders: warpfly.video.FrameSink;
trajectories: warpfly.trajectory_writer.TrajectoryWriter; USD: warpfly.export.usd.UsdSink; glTF binary:
warpfly.export.glb.GlbSink), made by warpfly.outputs' registry from the output's suffix.

A sink is made (the output path checked, nothing written yet), opened (its temporary file or folder beside the
target), written, and then either committed (checked, and moved into place: what was under the name is replaced
only now, in one move) or aborted (every temporary file removed; safe more than once, and after a commit). Used
as a context manager it is opened on entry and aborted when the block fails (a signal too), so a job holds no
clean-up of its own. A kind whose segments can be joined (MP4, PNG) also has :meth:`Sink.join`.
"""

from __future__ import annotations

import abc
from pathlib import Path

__all__ = ["Sink"]


class Sink(abc.ABC):
    """One output under construction: ``open`` / ``write`` / ``commit`` / ``abort`` (and ``join`` for segments)."""

    kind: str  # the registry's name of the kind (warpfly.outputs.KINDS)
    path: Path  # the output's name: nothing appears there before commit

    @abc.abstractmethod
    def open(self) -> Sink:
        """Makes the temporary output beside :attr:`path` (once; again is a no-op); returns the sink."""

    @abc.abstractmethod
    def write(self, *item) -> None:
        """Appends one item (a frame, a trajectory frame, a stage's time samples, a file's bytes)."""

    def finish(self) -> None:
        """Completes and checks the output without moving it into place (once; :meth:`commit` does it if not yet
        done): a job that times its encoder's tail, or puts the check's outcome into its sidecar, calls it first."""

    @abc.abstractmethod
    def commit(self, sidecar: str | None = None) -> Path:
        """Finishes and checks the output, then moves it (and a sidecar text, for kinds that have one) into
        place; on a failure the temporary output is removed. Returns :attr:`path`."""

    @abc.abstractmethod
    def abort(self) -> None:
        """Removes every temporary file or folder of the sink (never raises; safe to call more than once)."""

    def join(self, segments: list[Path], sidecar: str | None = None, poster: bytes | None = None) -> Path:
        """Segments of one output of this kind, in order, into :attr:`path` (with its sidecar and poster)."""
        raise NotImplementedError(f"{self.kind}: segments of this kind are not joined")

    def __enter__(self) -> Sink:
        return self.open()

    def __exit__(self, exc_type, exc, tb) -> bool:
        if exc_type is not None:
            self.abort()
        return False
