"""What a notebook shows: a render's Clip is the MP4 itself (inline base64, byte for byte the file), its poster
above the size limit, a PNG folder's last frame; a world is the frame it is at, drawn by its scene's camera."""

import base64
import io
import re

import numpy as np
from PIL import Image
from small_world import small_scene

from warpfly.render import job
from warpfly.render.job import render_job
from warpfly.world import World


def small(tmp_path):
    return small_scene(tmp_path, {"render": {"width": 96, "height": 64, "samples": 0}})


def payload(html: str, kind: str) -> bytes:
    m = re.search(rf'src="data:{kind};base64,([A-Za-z0-9+/=]+)"', html)
    assert m, html[:200]
    return base64.b64decode(m.group(1))


def test_a_clip_shows_its_video_its_poster_or_its_last_frame(tmp_path, monkeypatch):
    """The inline video is the file's bytes; over INLINE_MAX_BYTES the poster PNG's bytes; a PNG folder's clip
    shows the folder's last frame."""
    loaded = small(tmp_path)
    clip = render_job(loaded, tmp_path / "c.mp4", frames=4, quiet=True)
    assert isinstance(clip, dict) and clip["frames"] == 4  # (still the sidecar)
    html = clip._repr_html_()
    assert html.startswith("<video") and payload(html, "video/mp4") == (tmp_path / "c.mp4").read_bytes()
    monkeypatch.setattr(job, "INLINE_MAX_BYTES", 100)
    still = clip._repr_html_()
    assert still.startswith("<img") and payload(still, "image/png") == (tmp_path / "c.png").read_bytes()
    folder = render_job(loaded, tmp_path / "frames", frames=3, quiet=True)
    last = sorted((tmp_path / "frames").glob("frame_*.png"))[-1]
    assert payload(folder._repr_html_(), "image/png") == last.read_bytes()


def test_a_world_shows_the_frame_it_is_at(tmp_path):
    """A world's PNG is the frame a render draws at that frame (a one-frame PNG render from the same state),
    at the size asked, with the scene's sky above and its ground below."""
    loaded = small(tmp_path)
    world = World(loaded)
    world.advance_to(2)
    img = np.asarray(Image.open(io.BytesIO(world.frame_png(96, 64))).convert("RGB")).astype(int)
    assert img.shape == (64, 96, 3)
    drawn = render_job(loaded, tmp_path / "f", frames=1, start_frame=2, quiet=True)
    ref = np.asarray(Image.open(sorted((tmp_path / "f").glob("frame_*.png"))[0]).convert("RGB")).astype(int)
    assert drawn["frames"] == 1 and np.abs(img - ref).max() <= 2
    sky, ground = img[:4].reshape(-1, 3).mean(axis=0), img[-4:].reshape(-1, 3).mean(axis=0)
    assert sky[2] > sky[0] and ground[1] > ground[2], (sky, ground)
    assert world._repr_png_()[:8] == b"\x89PNG\r\n\x1a\n"
