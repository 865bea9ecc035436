"""Frame sinks: H.264 MP4 through imageio-ffmpeg (its bundled ffmpeg: no system ffmpeg needed), or a PNG
sequence. Both write under a temporary name beside the target and move into place only when complete, so an
interrupted or failed render never leaves a broken file under the requested name."""

from __future__ import annotations

import os
import queue
import shutil
import tempfile
import threading
from pathlib import Path

import numpy as np

from .errors import ConfigError
from .io import publish

VIDEO_SUFFIXES = (".mp4",)


def output_kind(path: Path) -> str:
    """'mp4' for .mp4, 'png' for a folder (a path ending in '/' or without a suffix)."""
    if path.suffix.lower() == ".mp4":
        return "mp4"
    if path.suffix == "" or str(path).endswith(os.sep):
        return "png"
    raise ConfigError(f"--out = {str(path)!r}: use a .mp4 file, or a folder (no extension) for a PNG sequence")


def check_output(path: Path) -> str:
    """Validates the output location before any work; returns its kind."""
    kind = output_kind(path)
    parent = path.parent
    if not parent.is_dir():
        raise ConfigError(f"--out = {str(path)!r}: the folder {str(parent)!r} does not exist")
    if not os.access(parent, os.W_OK | os.X_OK):
        raise ConfigError(f"--out = {str(path)!r}: the folder {str(parent)!r} is not writable")
    if kind == "mp4" and path.is_dir():
        raise ConfigError(f"--out = {str(path)!r}: is a folder")
    if kind == "png" and path.exists() and not path.is_dir():
        raise ConfigError(f"--out = {str(path)!r}: exists and is not a folder")
    return kind


class FrameSink:
    """Writes frames (H, W, 3) uint8; ``commit()`` moves the result into place, ``abort()`` removes it.

    Encoding runs on a thread of its own (a queue of ``depth`` frames), so the next frame is simulated and drawn
    while this one is encoded; ``write`` blocks only when the encoder falls ``depth`` frames behind. An encoder
    error is raised by the next ``write`` or by ``commit``.
    """

    def __init__(self, path: Path, width: int, height: int, fps: float, depth: int = 3, crf: int = 20,
                 preset: str = "veryfast"):
        self.path = Path(path)
        self.kind = check_output(self.path)
        self.width, self.height, self.fps = width, height, fps
        self.frames = 0
        parent = self.path.parent
        if self.kind == "mp4":
            import imageio_ffmpeg

            fd, tmp = tempfile.mkstemp(prefix=f".{self.path.stem}.", suffix=".partial.mp4", dir=parent)
            os.close(fd)
            self.tmp = Path(tmp)
            self._writer = imageio_ffmpeg.write_frames(
                str(self.tmp), (width, height), fps=fps, codec="libx264", pix_fmt_in="rgb24", pix_fmt_out="yuv420p",
                quality=None, bitrate=None, macro_block_size=2,
                output_params=["-crf", str(int(crf)), "-preset", preset, "-movflags", "+faststart"],
                ffmpeg_log_level="error",
            )
            self._writer.send(None)
        else:
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name or 'frames'}.", suffix=".partial", dir=parent))
            self._writer = None
        self._queue: queue.Queue = queue.Queue(maxsize=depth)
        self._error: BaseException | None = None
        self._thread = threading.Thread(target=self._encode, name="warpfly-encoder", daemon=True)
        self._thread.start()

    def _encode(self) -> None:
        k = 0
        while True:
            frame = self._queue.get()
            if frame is None:
                return
            if self._error is not None:
                continue  # drain after a failure; write/commit report it
            try:
                if self.kind == "mp4":
                    self._writer.send(frame)
                else:
                    from PIL import Image

                    Image.fromarray(frame).save(self.tmp / f"frame_{k:06d}.png", compress_level=1)
                k += 1
            except BaseException as err:  # noqa: BLE001 (handed to the caller's thread)
                self._error = err

    def _raise(self) -> None:
        if self._error is not None:
            raise RuntimeError(f"encoding {self.path} failed: {self._error}") from self._error

    def write(self, frame: np.ndarray) -> None:
        self._raise()
        self._queue.put(np.ascontiguousarray(frame[:, :, :3], dtype=np.uint8))
        self.frames += 1

    def _finish(self) -> None:
        if self._thread.is_alive():
            self._queue.put(None)
            self._thread.join()

    def commit(self) -> Path:
        self._finish()
        self._raise()
        if self.kind == "mp4":
            self._writer.close()
            self._writer = None
            publish(self.tmp, self.path)
        else:
            if self.path.exists():
                shutil.rmtree(self.path)
            publish(self.tmp, self.path)
        return self.path

    def abort(self) -> None:
        self._error = self._error or RuntimeError("aborted")  # the thread drops what is still queued
        self._finish()
        if self._writer is not None:
            try:
                self._writer.close()
            except Exception:  # noqa: BLE001 (the encoder may already be broken; we only clean up)
                pass
            self._writer = None
        if self.tmp.is_dir():
            shutil.rmtree(self.tmp, ignore_errors=True)
        elif self.tmp.exists():
            self.tmp.unlink()


def probe(path: Path) -> dict:
    """Decodes a video back: frame count, size, codec and pixel format (for tests and checks)."""
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    count = sum(1 for _ in gen)
    return {"frames": count, "size": tuple(meta["size"]), "codec": meta.get("codec"), "pix_fmt": meta.get("pix_fmt"),
            "fps": meta.get("fps")}
