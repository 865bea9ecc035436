"""warpfly/video.py: the MP4 box walk and the encoder probe (issue 28: mutants the encoder and safety tests let
through)."""

import struct

import pytest

from warpfly import mp4, video
from warpfly.errors import ConfigError


def box(kind: bytes, payload: bytes = b"") -> bytes:
    return struct.pack(">I4s", 8 + len(payload), kind) + payload


def test_boxes_tile_the_file_down_to_an_empty_box_at_its_end():
    data = box(b"ftyp", b"isom\0\0\2\0") + box(b"mdat", b"\1" * 5) + box(b"free")  # the last one header only
    assert [(k, a, b) for k, a, b in mp4._boxes(data, 0, len(data))] == [
        (b"ftyp", 8, 16), (b"mdat", 24, 29), (b"free", 37, 37)]
    with pytest.raises(ValueError, match="a truncated box header at byte 29"):
        list(mp4._boxes(data[:-1], 0, len(data) - 1))


@pytest.mark.parametrize("status, stderr, refused", [(0, "", None), (1, "Cannot load libcuda.so.1", "libcuda"),
                                                     (1, "", "ffmpeg exit status 1"), (2, "", "exit status 2")])
def test_an_encoder_is_taken_only_if_ffmpeg_opens_it(tmp_path, monkeypatch, status, stderr, refused):
    """The probe runs this machine's ffmpeg (here a stand-in program with the given exit status and message):
    exit 0 opens the encoder; any other is refused naming render.encoder and ffmpeg's first line."""
    exe = tmp_path / "ffmpeg"
    exe.write_text(f"#!/bin/sh\n[ -n '{stderr}' ] && echo '{stderr}' >&2\nexit {status}\n")
    exe.chmod(0o755)
    monkeypatch.setenv("IMAGEIO_FFMPEG_EXE", str(exe))
    monkeypatch.setattr(video, "_OPENS", {})
    if refused is None:
        video.check_encoder("h264_nvenc")
    else:
        with pytest.raises(ConfigError, match=rf"render.encoder = 'h264_nvenc': .*{refused}"):
            video.check_encoder("h264_nvenc")
