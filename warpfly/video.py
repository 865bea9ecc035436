"""Frame sinks: H.264 MP4 through the ffmpeg that imageio-ffmpeg ships (no system ffmpeg needed), or a PNG
sequence. Both write under a temporary name beside the target and move into place only when complete and
checked (ffmpeg's exit status, and the finished file read back: every frame in it), so an interrupted or failed
render never leaves a broken file under the requested name, nor replaces what was there."""

from __future__ import annotations

import contextlib
import os
import queue
import re
import subprocess
import tempfile
import threading
from fractions import Fraction
from pathlib import Path

import numpy as np

from . import outputs
from .errors import ConfigError, OutputError
from .io import PNG_FRAME, PNG_SIDECAR, atomic_output, publish, remove, temp_file, temp_folder, write_error
from .mp4 import mp4_frames
from .sinks import Sink

__all__ = ["FrameSink", "check_encoder", "check_output", "concat_mp4", "encoder_options", "join_segments", "mp4_frames",
           "probe"]


def check_output(path: Path) -> str:
    """Validates a render's output location before any work (warpfly.outputs); returns its kind, mp4 or png."""
    outputs.check(path, "render")
    return outputs.kind_of(path, "render").name


def sidecar_path(path: Path, kind: str) -> Path:
    """Where the JSON sidecar of an output goes: beside an MP4 (same stem), inside a PNG folder."""
    return path.with_suffix(".json") if kind == "mp4" else path / PNG_SIDECAR


ENCODERS = ("libx264", "h264_nvenc")
# libx264's speed presets -> NVENC's (p1 fastest .. p7 best)
NVENC_PRESETS = {"ultrafast": "p1", "superfast": "p2", "veryfast": "p3", "faster": "p4", "fast": "p4",
                 "medium": "p5", "slow": "p6", "slower": "p7", "veryslow": "p7"}


def encoder_options(encoder: str, crf: int, preset: str) -> list[str]:
    """ffmpeg's output options for ``encoder`` at quality ``crf`` (libx264's constant rate factor; NVENC's
    constant quality, variable bit rate) and speed ``preset`` (libx264's names)."""
    if encoder == "libx264":
        return ["-vcodec", "libx264", "-crf", str(int(crf)), "-preset", preset]
    if encoder == "h264_nvenc":
        return ["-vcodec", "h264_nvenc", "-rc", "vbr", "-cq", str(int(crf)), "-b:v", "0", "-preset",
                NVENC_PRESETS[preset]]
    raise ConfigError(f"render.encoder = {encoder!r}: use one of {', '.join(ENCODERS)}")


def ffmpeg_command(path: Path, width: int, height: int, fps: float, crf: int, preset: str,
                   encoder: str = "libx264") -> list[str]:
    """The encoder's command: raw RGB frames on stdin -> H.264 yuv420p MP4 (faststart) at ``path``."""
    import imageio_ffmpeg

    return [imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-hide_banner", "-loglevel", "error",
            "-f", "rawvideo", "-vcodec", "rawvideo", "-s", f"{width}x{height}", "-pix_fmt", "rgb24",
            "-r", str(Fraction(fps).limit_denominator()), "-i", "-", "-an",
            *encoder_options(encoder, crf, preset), "-pix_fmt", "yuv420p", "-movflags", "+faststart", str(path)]


_OPENS: dict[str, str] = {}  # encoder -> "" (it opens) or why not, asked once per process


def check_encoder(encoder: str) -> None:
    """Raises :class:`ConfigError` (naming ``render.encoder``) unless this machine's ffmpeg can open
    ``encoder``: a 16-frame test encode to nowhere, before any work (NVENC needs the GPU's encoder and a driver
    new enough for the bundled ffmpeg)."""
    encoder_options(encoder, 20, "veryfast")  # an unknown name
    if encoder == "libx264":
        return
    if encoder not in _OPENS:
        import imageio_ffmpeg

        cmd = [imageio_ffmpeg.get_ffmpeg_exe(), "-hide_banner", "-loglevel", "error", "-f", "lavfi", "-i",
               "testsrc=size=256x256:rate=30", "-frames:v", "16", *encoder_options(encoder, 20, "veryfast"),
               "-pix_fmt", "yuv420p", "-f", "null", "-"]
        try:
            r = subprocess.run(cmd, capture_output=True, text=True, timeout=60)
            lines = [ln.strip() for ln in r.stderr.splitlines() if ln.strip()]
            _OPENS[encoder] = "" if r.returncode == 0 else (lines[0] if lines else f"ffmpeg exit status {r.returncode}")
        except (OSError, subprocess.TimeoutExpired) as err:
            _OPENS[encoder] = str(err)
    if _OPENS[encoder]:
        raise ConfigError(f"render.encoder = {encoder!r}: this machine's ffmpeg cannot open it ({_OPENS[encoder]}); "
                          f"use render.encoder = \"libx264\"")


class FrameSink(Sink):
    """Writes frames (H, W, 3) uint8 to an MP4 or a PNG folder (warpfly.sinks' protocol): ``open()`` starts the
    encoder (``write`` opens it too), ``commit()`` checks and moves the result into place, ``abort()`` removes it.

    Encoding runs on a thread of its own (a queue of ``depth`` frames), so the next frame is simulated and drawn
    while this one is encoded; ``write`` blocks only when the encoder falls ``depth`` frames behind. An encoder
    error is raised (as :class:`OutputError`) by the next ``write`` or by ``commit``. The path and the encoder
    are checked when the sink is made, before any work.
    """

    def __init__(self, path: Path, width: int | None = None, height: int | None = None, fps: float | None = None,
                 depth: int = 3, crf: int = 20, preset: str = "veryfast", encoder: str = "libx264"):
        self.path = Path(path)
        self.kind = check_output(self.path)
        if self.kind == "mp4":
            check_encoder(encoder)
        self.width, self.height, self.fps = width, height, fps
        self.poster = self.path.with_suffix(".png") if self.kind == "mp4" else None  # the poster frame's PNG
        self.frames = 0
        self._proc: subprocess.Popen | None = None
        self._log = None
        self._side: Path | None = None
        self.tmp: Path | None = None
        self.encoder, self._crf, self._preset, self._depth = encoder, crf, preset, depth
        self._opened = self._finished = self._done = False

    def open(self) -> FrameSink:
        if self._opened:
            return self
        self._opened = True
        try:
            self._start(self._crf, self._preset, self._depth)
        except BaseException:  # (a signal too): nothing of a half-started sink stays
            self.abort()
            raise
        return self

    def _start(self, crf: int, preset: str, depth: int) -> None:
        if self.kind == "mp4":
            self.tmp = temp_file(self.path, ".partial.mp4")
            self._log = tempfile.TemporaryFile()  # ffmpeg's messages, for the error (never on our stderr)
            try:
                self._proc = subprocess.Popen(ffmpeg_command(self.tmp, self.width, self.height, self.fps, crf, preset,
                                                             self.encoder),
                                              stdin=subprocess.PIPE, stdout=subprocess.DEVNULL, stderr=self._log,
                                              start_new_session=True)
            except OSError as err:
                raise OutputError(f"encoding {str(self.path)!r}: cannot start ffmpeg: {err.strerror or err}") from None
        else:
            self.tmp = temp_folder(self.path)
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
                    self._proc.stdin.write(frame.tobytes())
                else:
                    from PIL import Image

                    Image.fromarray(frame).save(self.tmp / f"frame_{k:06d}.png", compress_level=1)
                k += 1
            except BaseException as err:  # noqa: BLE001 (handed to the caller's thread)
                self._error = err

    def _ffmpeg_says(self) -> str:
        """ffmpeg's last message line (why it stopped)."""
        if self._log is None:
            return ""
        self._log.seek(0)
        lines = [ln.strip() for ln in self._log.read().decode(errors="replace").splitlines() if ln.strip()]
        return lines[-1] if lines else ""

    def _raise(self) -> None:
        if self._error is None:
            return
        err = self._error
        if self.kind == "mp4" and isinstance(err, OSError):  # a broken pipe: ffmpeg stopped; say why
            self._stop_encoder()
            why = self._ffmpeg_says() or err.strerror or str(err)
            raise OutputError(f"encoding {str(self.path)!r} failed: ffmpeg: {why}; nothing was written under that "
                              "name") from None
        if isinstance(err, OSError):
            raise write_error(self.path, err) from None
        raise OutputError(f"encoding {str(self.path)!r} failed: {err}") from err

    def write(self, frame: np.ndarray) -> None:
        from . import signals

        self.open()
        signals.check()  # a signal whose Terminated a finalizer swallowed (warpfly.signals.check)
        self._raise()
        self._queue.put(np.ascontiguousarray(frame[:, :, :3], dtype=np.uint8))
        self.frames += 1

    def _finish(self) -> None:
        # the end marker again each second while the thread lives: a Blender render's SIGTERM once left the
        # encoder waiting on an empty queue while this join waited for it (both seen with py-spy; the marker lost)
        while self._thread.is_alive():
            self._queue.put(None)
            self._thread.join(timeout=1.0)

    def _stop_encoder(self) -> int | None:
        """Closes ffmpeg's input and waits for it; its exit status."""
        if self._proc is None:
            return None
        try:
            self._proc.stdin.close()
        except OSError:
            pass
        return self._proc.wait()

    def finish(self) -> None:
        """Every frame encoded, the encoder gone and the file checked: ffmpeg's exit status, then the finished
        MP4 read back (its sample table holds every frame), or the PNG folder's files counted (once)."""
        if self._finished:
            return
        self._finish()
        self._raise()
        if self.kind == "mp4":
            status = self._stop_encoder()
            if status != 0:
                raise OutputError(f"encoding {str(self.path)!r} failed: ffmpeg exited with status {status}: "
                                  f"{self._ffmpeg_says() or 'no message'}; nothing was written under that name")
        try:
            n = self.frames_in(self.tmp)
        except (ValueError, OSError) as err:
            raise OutputError(f"encoding {str(self.path)!r} failed: the encoded file is incomplete ({err}); "
                              "nothing was written under that name") from None
        if n != self.frames:
            raise OutputError(f"encoding {str(self.path)!r} failed: {n} of {self.frames} frames were written; nothing "
                              "was written under that name")
        self._close_log()
        self._finished = True

    def _close_log(self) -> None:
        if self._log is not None:
            self._log.close()
            self._log = None

    def publish(self, sidecar: str | None = None, poster=None) -> Path:
        """Moves the finished output (and its JSON ``sidecar`` text, and for an MP4 its ``poster``: an image or
        PNG bytes, if given) into place; what was under those names is replaced only now."""
        side = sidecar_path(self.path, self.kind)
        try:
            if self.kind == "png":
                if sidecar is not None:
                    (self.tmp / PNG_SIDECAR).write_text(sidecar, encoding="utf-8")
                publish(self.tmp, self.path)
                self._done = True
                return self.path
            if sidecar is not None:
                self._side = temp_file(side, ".json")
                self._side.write_text(sidecar, encoding="utf-8")
        except OSError as err:
            raise write_error(side if sidecar is not None else self.path, err) from None
        publish(self.tmp, self.path)
        self._done = True
        if self._side is not None:
            publish(self._side, side)
        if poster is not None:
            write_poster(self.poster, poster)
        return self.path

    def commit(self, sidecar: str | None = None, poster=None) -> Path:
        """:meth:`finish`, then :meth:`publish`; on any failure the temporary files are removed."""
        try:
            self.open()
            self.finish()
            return self.publish(sidecar, poster)
        except BaseException:
            self.abort()
            raise

    def join(self, segments: list[Path], sidecar: str | None = None, poster=None) -> Path:
        """Segments of one render (MP4s or PNG folders of this kind), in order, into :attr:`path` by
        :func:`join_segments`, then the ``poster`` (MP4) and the ``sidecar`` text, each moved into place."""
        join_segments(segments, self.path, self.kind)
        if poster is not None and self.poster is not None:
            write_poster(self.poster, poster)
        if sidecar is not None:
            with atomic_output(sidecar_path(self.path, self.kind)) as tmp:
                tmp.write_text(sidecar)
        return self.path

    def frames_in(self, segment: Path) -> int:
        """Frames a finished segment of this kind holds (an MP4's sample table, a PNG folder's frames)."""
        if self.kind == "mp4":
            return mp4_frames(segment)
        return sum(1 for x in os.listdir(segment) if PNG_FRAME.fullmatch(x))

    def abort(self) -> None:
        """Stops the encoder and removes every temporary file (safe to call more than once, and after a commit)."""
        if self._done:
            return
        self._error = getattr(self, "_error", None) or RuntimeError("aborted")  # the thread drops what is queued
        if self._proc is not None and self._proc.poll() is None:
            self._proc.kill()
        if hasattr(self, "_thread"):
            self._finish()
        if self._proc is not None:
            try:
                self._proc.stdin.close()
            except OSError:
                pass
            self._proc.wait()
        self._close_log()
        remove(self.tmp)
        remove(self._side)


def write_poster(path: Path, image) -> None:
    """A poster frame (an (H, W, 3) image, or PNG bytes) written to ``path`` atomically."""
    with atomic_output(path) as tmp:
        if isinstance(image, (bytes, bytearray)):
            tmp.write_bytes(image)
        else:
            from PIL import Image

            Image.fromarray(image).save(tmp, format="PNG")


def concat_mp4(segments: list[Path], out: Path) -> None:
    """Joins MP4 files of the same encoding into ``out`` (stream copy, no re-encoding), atomically."""
    import imageio_ffmpeg

    folder = {p.parent for p in segments}
    if len(folder) != 1 or not all(re.fullmatch(r"[A-Za-z0-9_.-]+", p.name) for p in segments):
        raise ValueError(f"concat_mp4: segments of warpfly's naming in one folder, not {segments}")
    with atomic_output(out) as tmp:
        # the list beside the segments, naming them alone: ffmpeg reads its entries relative to the list, so no
        # path of the user's (a quote, a newline) is ever written into it
        listing = folder.pop() / "segments.txt"
        listing.write_text("".join(f"file '{p.name}'\n" for p in segments))
        try:
            r = subprocess.run([imageio_ffmpeg.get_ffmpeg_exe(), "-y", "-loglevel", "error", "-f", "concat", "-safe",
                                "0", "-i", str(listing), "-c", "copy", "-movflags", "+faststart", str(tmp)],
                               capture_output=True, text=True)
        finally:
            listing.unlink(missing_ok=True)
        if r.returncode != 0:
            raise OutputError(f"joining the segments of {str(out)!r} failed: ffmpeg exited with status "
                              f"{r.returncode}: {' '.join(r.stderr.split())[-300:] or 'no message'}; nothing was "
                              "written under that name")
        # the joined file read back before it replaces anything: every segment's frames in its sample table
        want = sum(mp4_frames(p) for p in segments)
        try:
            got = mp4_frames(tmp)
        except (ValueError, OSError) as err:
            raise OutputError(f"joining the segments of {str(out)!r} failed: the joined file is incomplete ({err}); "
                              "nothing was written under that name") from None
        if got != want:
            raise OutputError(f"joining the segments of {str(out)!r} failed: {got} of {want} frames; nothing was "
                              "written under that name")


def join_segments(segments: list[Path], out: Path, kind: str) -> None:
    """Segment outputs of one render, in order, into ``out`` (the one joiner of warpfly.chunked and
    warpfly.render.resumable): MP4 files by :func:`concat_mp4`; PNG folders' frames renumbered into a new hidden
    folder beside ``out``, published in one move (only over a missing, empty or earlier warpfly PNG folder); on a
    failure the segments keep their frames."""
    if kind == "mp4":
        concat_mp4(segments, out)
        return
    tmp = temp_folder(out)
    moved = []
    try:
        for seg in segments:
            for name in sorted(n for n in os.listdir(seg) if PNG_FRAME.fullmatch(n)):
                moved.append((seg / name, tmp / f"frame_{len(moved):06d}.png"))
                os.replace(*moved[-1])
        publish(tmp, out)
    except BaseException:  # (a signal too): the frames go back to their segments, which a resume joins again
        for src, dst in moved:
            with contextlib.suppress(OSError):
                os.replace(dst, src)
        raise
    finally:
        remove(tmp)


def probe(path: Path) -> dict:
    """Decodes a video back: frame count, size, codec and pixel format (for tests and checks)."""
    import imageio_ffmpeg

    gen = imageio_ffmpeg.read_frames(str(path))
    meta = next(gen)
    count = sum(1 for _ in gen)
    return {"frames": count, "size": tuple(meta["size"]), "codec": meta.get("codec"), "pix_fmt": meta.get("pix_fmt"),
            "fps": meta.get("fps")}
