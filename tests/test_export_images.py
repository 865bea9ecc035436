"""The images an export writes beside a USD stage (the wing textures, the sky's 16-bit lat-long image) are PNGs
as a standard decoder reads them: Pillow, not the export's own code, decodes them to the pixels written."""

import struct

import numpy as np
from PIL import Image

from warpfly.export.look import write_png


def test_written_pngs_decode_to_their_pixels(tmp_path):
    """A 16-bit RGB image of odd size decodes (Pillow reads 16-bit colour as its high bytes) to its high bytes, an
    8-bit RGBA one to itself: a header field off (compression, filter or interlace method) breaks either."""
    rng = np.random.default_rng(3)
    deep = rng.integers(0, 65536, (7, 5, 3)).astype(np.uint16)
    write_png(tmp_path / "deep.png", deep)
    # IHDR as the PNG specification allows (libpng refuses another compression method; Pillow ignores it)
    width, height, depth, colour, compression, filtering, interlace = struct.unpack(
        ">IIBBBBB", (tmp_path / "deep.png").read_bytes()[16:29])
    assert (width, height, depth, colour) == (5, 7, 16, 2)
    assert compression == 0 and filtering == 0 and interlace in (0, 1)
    with Image.open(tmp_path / "deep.png") as im:
        assert im.mode == "RGB" and im.size == (5, 7)
        np.testing.assert_array_equal(np.asarray(im), (deep >> 8).astype(np.uint8))
    flat = rng.integers(0, 256, (6, 9, 4)).astype(np.uint8)
    write_png(tmp_path / "flat.png", flat)
    with Image.open(tmp_path / "flat.png") as im:
        np.testing.assert_array_equal(np.asarray(im), flat)
