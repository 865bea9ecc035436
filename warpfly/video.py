"""Frame sinks: H.264 MP4 through imageio-ffmpeg (its bundled ffmpeg: no system ffmpeg needed), or a PNG
sequence. Both write under a temporary name beside the target and move into place only when complete, so an
interrupted or failed render never leaves a broken file under the requested name."""

from __future__ import annotations

import os
import shutil
import tempfile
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
    """Writes frames (H, W, 3) uint8; ``commit()`` moves the result into place, ``abort()`` removes it."""

    def __init__(self, path: Path, width: int, height: int, fps: float):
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
                output_params=["-crf", "20", "-preset", "veryfast", "-movflags", "+faststart"],
                ffmpeg_log_level="error",
            )
            self._writer.send(None)
        else:
            self.tmp = Path(tempfile.mkdtemp(prefix=f".{self.path.name or 'frames'}.", suffix=".partial", dir=parent))
            self._writer = None

    def write(self, frame: np.ndarray) -> None:
        frame = np.ascontiguousarray(frame[:, :, :3], dtype=np.uint8)
        if self.kind == "mp4":
            self._writer.send(frame)
        else:
            from PIL import Image

            Image.fromarray(frame).save(self.tmp / f"frame_{self.frames:06d}.png", compress_level=1)
        self.frames += 1

    def commit(self) -> Path:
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
