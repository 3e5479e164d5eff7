"""The gated video tier: camera frames on the release's 10 Hz grid, as JPEG files with every
metadata segment removed (EXIF, XMP, ICC, comments), only for participants who consented."""

from __future__ import annotations

import struct
from collections.abc import Iterator

from ommdb_label.errors import JpegError

SOI, EOI, SOS = b"\xff\xd8", b"\xff\xd9", 0xDA
FRAME_HEADERS = set(range(0xC0, 0xD0)) - {0xC4, 0xC8, 0xCC}  # SOF0..SOF15
KEEP = FRAME_HEADERS | {0xC4, 0xDB, 0xDD}  # + Huffman tables, quantisation tables, restart interval


def strip_metadata(jpeg: bytes) -> bytes:
    """The same compressed image without APPn (JFIF, EXIF, XMP, ICC) and COM segments.
    The scan data is copied untouched, so the picture is bit-for-bit the same."""
    out = bytearray(SOI)
    for marker, start, end in _segments(jpeg):
        if marker in KEEP or marker == SOS:
            out += jpeg[start:end]
    return bytes(out)


def clean_header(jpeg: bytes) -> bytes | None:
    """`jpeg` up to and with its SOS marker when no segment before it is one `strip_metadata`
    removes, else None. Read from the headers alone, with no copy of the picture. A camera's
    frames share their headers, so verify walks one frame per distinct header: a frame that
    starts with a clean header's bytes has the same segments."""
    for marker, start, _ in _segments(jpeg):
        if marker == SOS:
            return jpeg[: start + 2]
        if marker not in KEEP:
            return None
    return None  # unreachable: _segments ends with SOS or raises


def _segments(jpeg: bytes) -> Iterator[tuple[int, int, int]]:
    """(marker, start, end) of each segment up to the scan; the scan's runs to the end of the
    file. A JpegError if the bytes are not a whole JPEG header."""
    if not jpeg.startswith(SOI):
        raise JpegError("not a JPEG (no SOI marker)")
    i = 2
    while i + 1 < len(jpeg):
        if jpeg[i] != 0xFF:
            raise JpegError(f"bad marker at byte {i}")
        marker = jpeg[i + 1]
        if marker == 0xFF:  # fill byte
            i += 1
            continue
        if marker == SOS:
            yield marker, i, len(jpeg)
            return
        if i + 4 > len(jpeg):
            break
        end = i + 2 + struct.unpack(">H", jpeg[i + 2 : i + 4])[0]
        yield marker, i, end
        i = end
    raise JpegError("no image data (no SOS marker)")
