"""warpfly.mp4's box walk against MP4 files laid out here by hand from ISO/IEC 14496-12 (the box header: a 32-bit
size and a type; size 1: a 64-bit size follows, as a video over 4 GiB has for its media data; size 0: to the end of
the file), not written by the encoder."""

import struct

import pytest

from warpfly.mp4 import mp4_frames


def box(kind: bytes, payload: bytes = b"", large: bool = False) -> bytes:
    if large:
        return struct.pack(">I4sQ", 1, kind, 16 + len(payload)) + payload
    return struct.pack(">I4s", 8 + len(payload), kind) + payload


def movie(samples: int, large_mdat: bool = False, mdat_last: bool = False) -> bytes:
    """ftyp, mdat and a moov whose one track is a video track (hdlr 'vide') of ``samples`` samples (stsz)."""
    hdlr = box(b"hdlr", b"\0" * 8 + b"vide" + b"\0" * 12)
    stsz = box(b"stsz", b"\0" * 4 + struct.pack(">II", 0, samples) + b"\0\0\0\x10" * samples)
    trak = box(b"trak", box(b"tkhd", b"\0" * 84) + box(b"mdia", box(b"mdhd", b"\0" * 24) + hdlr
                                                      + box(b"minf", box(b"stbl", box(b"stsd", b"\0" * 8) + stsz))))
    moov = box(b"moov", box(b"mvhd", b"\0" * 100) + trak)
    mdat = box(b"mdat", b"\x55" * 40, large=large_mdat)
    ftyp = box(b"ftyp", b"isom\0\0\2\0isomiso2")
    return ftyp + (moov + mdat if mdat_last else mdat + moov)


@pytest.mark.parametrize("large", [False, True], ids=["32-bit mdat", "64-bit mdat"])
def test_the_frames_of_a_hand_made_movie(tmp_path, large):
    """Its stsz count, and the same with an empty 64-bit free box (a header alone, 16 bytes) as the last box."""
    p = tmp_path / "m.mp4"
    p.write_bytes(movie(7, large_mdat=large))
    assert mp4_frames(p) == 7
    p.write_bytes(movie(7, large_mdat=large) + box(b"free", large=True))
    assert mp4_frames(p) == 7


def test_an_mdat_to_the_end_of_the_file(tmp_path):
    """Size 0: the media data runs to the end of the file (what a writer that could not seek back leaves)."""
    data = movie(5, mdat_last=True)
    mdat = data.rindex(b"mdat") - 4
    p = tmp_path / "m.mp4"
    p.write_bytes(data[:mdat] + struct.pack(">I", 0) + data[mdat + 4:])
    assert mp4_frames(p) == 5


@pytest.mark.parametrize("cut", [3, 12], ids=["a box header cut", "a 64-bit size cut"])
def test_a_cut_box_header_is_a_value_error(tmp_path, cut):
    """Bytes after the last whole box that cannot be a box header: ValueError naming the truncation, not a struct
    or index error."""
    tail = struct.pack(">I4sQ", 1, b"free", 64)[:cut]
    p = tmp_path / "m.mp4"
    p.write_bytes(movie(3, large_mdat=True) + tail)
    with pytest.raises(ValueError, match="truncated box header"):
        mp4_frames(p)
