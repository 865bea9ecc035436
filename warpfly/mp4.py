"""An MP4's structure read back (ISO-BMFF boxes): the frames of its video track, from its sample table, so a
finished encode or join is checked before it replaces anything (warpfly.video)."""

from __future__ import annotations

import struct
from pathlib import Path

__all__ = ["mp4_frames"]


def _boxes(data: bytes, start: int, end: int):
    """(type, payload start, box end) of the ISO-BMFF boxes tiling data[start:end]; ValueError if they do not."""
    i = start
    while i < end:
        if end - i < 8:
            raise ValueError(f"a truncated box header at byte {i}")
        size, kind = struct.unpack(">I4s", data[i:i + 8])
        head = 8
        if size == 1:
            if end - i < 16:
                raise ValueError(f"a truncated box header at byte {i}")
            size = struct.unpack(">Q", data[i + 8:i + 16])[0]
            head = 16
        elif size == 0:
            size = end - i
        if size < head or i + size > end:
            raise ValueError(f"box {kind!r} at byte {i} runs past the end of the file")
        yield kind, i + head, i + size
        i += size


def _child(data: bytes, start: int, end: int, kind: bytes):
    for k, a, b in _boxes(data, start, end):
        if k == kind:
            return a, b
    return None


def mp4_frames(path: Path) -> int:
    """Frames of the video track of a finished MP4, read from its sample table; ValueError when the file is
    incomplete (no moov atom, a box cut off, no mdat, no video track)."""
    data = Path(path).read_bytes()
    top = {k: (a, b) for k, a, b in _boxes(data, 0, len(data))}
    if b"moov" not in top or b"mdat" not in top:
        raise ValueError("no moov atom" if b"moov" not in top else "no media data")
    a, b = top[b"moov"]
    for kind, t0, t1 in _boxes(data, a, b):
        if kind != b"trak":
            continue
        mdia = _child(data, t0, t1, b"mdia")
        hdlr = mdia and _child(data, *mdia, b"hdlr")
        if not hdlr or data[hdlr[0] + 8:hdlr[0] + 12] != b"vide":
            continue
        minf = _child(data, *mdia, b"minf")
        stbl = minf and _child(data, *minf, b"stbl")
        stsz = stbl and _child(data, *stbl, b"stsz")
        if not stsz:
            raise ValueError("no sample table")
        return struct.unpack(">I", data[stsz[0] + 8:stsz[0] + 12])[0]
    raise ValueError("no video track")
