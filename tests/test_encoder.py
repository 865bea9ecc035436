"""The MP4 encoder option: libx264 (CPU) or h264_nvenc (an NVIDIA GPU's encoder through the bundled ffmpeg).
Where NVENC cannot open (no NVIDIA encoder, or a driver older than the bundled ffmpeg needs) asking for it is a
one-line error naming render.encoder, before any work, and nothing is written."""

import subprocess
import sys

import pytest

from warpfly.errors import ConfigError
from warpfly.video import check_encoder, encoder_options


def nvenc_opens() -> bool:
    try:
        check_encoder("h264_nvenc")
        return True
    except ConfigError:
        return False


def test_encoder_options_carry_quality_and_speed():
    assert encoder_options("libx264", 23, "medium") == ["-vcodec", "libx264", "-crf", "23", "-preset", "medium"]
    nv = encoder_options("h264_nvenc", 23, "medium")
    assert nv[:2] == ["-vcodec", "h264_nvenc"] and nv[nv.index("-cq") + 1] == "23" and nv[-1] == "p5"
    with pytest.raises(ConfigError, match="render.encoder = 'x265'"):
        encoder_options("x265", 20, "fast")


def test_nvenc_renders_where_it_opens_and_is_refused_before_any_work_elsewhere(tmp_path):
    out = tmp_path / "v.mp4"
    cmd = [sys.executable, "-m", "warpfly.cli", "render", "--encoder", "h264_nvenc", "--butterflies", "4",
           "--width", "160", "--height", "96", "--frames", "3", "-q", "--out", str(out)]
    r = subprocess.run(cmd, capture_output=True, text=True, timeout=600, cwd=tmp_path)
    if nvenc_opens():
        assert r.returncode == 0, r.stderr
        from warpfly.video import mp4_frames

        assert mp4_frames(out) == 3
    else:
        assert r.returncode == 2, r.stderr
        assert "render.encoder = 'h264_nvenc': this machine's ffmpeg cannot open it" in r.stderr
        assert "Traceback" not in r.stderr and len(r.stderr.strip().splitlines()) == 1
        assert sorted(p.name for p in tmp_path.iterdir()) == []  # no video, no sidecar, no temporary file


def test_scene_field_is_validated_naming_it(tmp_path):
    scene = tmp_path / "s.toml"
    scene.write_text('[render]\nencoder = "nvenc"\n')
    r = subprocess.run([sys.executable, "-m", "warpfly.cli", "render", str(scene), "--out", str(tmp_path / "v.mp4")],
                       capture_output=True, text=True, timeout=120)
    assert r.returncode == 2 and "render.encoder" in r.stderr and "Traceback" not in r.stderr
