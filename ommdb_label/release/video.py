"""The gated video tier: camera frames on the release's 10 Hz grid, as JPEG files with every
metadata segment removed (EXIF, XMP, ICC, comments), only for participants who consented."""

from __future__ import annotations

import struct

from ommdb_label.errors import JpegError

SOI, EOI, SOS = b"\xff\xd8", b"\xff\xd9", 0xDA
FRAME_HEADERS = set(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}  # SOF0..SOF15
KEEP = FRAME_HEADERS | {0xC4, 0xDB, 0xDD}  # + Huffman tables, quantisation tables, restart interval


def strip_metadata(jpeg: bytes) -> bytes:
    """The same compressed image without APPn (JFIF, EXIF, XMP, ICC) and COM segments.
    The scan data is copied untouched, so the picture is bit-for-bit the same."""
    if not jpeg.startswith(SOI):
        raise JpegError("not a JPEG (no SOI marker)")
    out = bytearray(SOI)
    i = 2
    while i < len(jpeg):
        if jpeg[i] != 0xFF:
            raise JpegError(f"bad marker at byte {i}")
        marker = jpeg[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        length = struct.unpack(">H", jpeg[i + 2 : i + 4])[0]
        segment = jpeg[i : i + 2 + length]
        if marker == SOS:
            out += jpeg[i:]  # scan data to EOI
            return bytes(out)
        if marker in KEEP:
            out += segment
        i += 2 + length
    raise JpegError("no image data (no SOS marker)")
