import io

import numpy as np
import pytest
from PIL import Image

from ommdb_label.release.video import JpegError, clean_header, strip_metadata


def jpeg_with_metadata() -> bytes:
    image = Image.fromarray((np.random.default_rng(0).random((36, 64, 3)) * 255).astype(np.uint8))
    exif = Image.Exif()
    exif[0x010F] = "LabCamera"  # Make
    exif[0x9003] = "2026:12:13 10:00:00"  # DateTimeOriginal
    out = io.BytesIO()
    image.save(out, "JPEG", exif=exif.tobytes(), comment=b"participant 101")
    return out.getvalue()


def test_metadata_is_gone_and_the_picture_is_the_same():
    original = jpeg_with_metadata()
    assert b"LabCamera" in original and b"participant 101" in original
    stripped = strip_metadata(original)
    assert (
        b"LabCamera" not in stripped
        and b"participant 101" not in stripped
        and b"Exif" not in stripped
    )
    a = np.asarray(Image.open(io.BytesIO(original)))
    b = np.asarray(Image.open(io.BytesIO(stripped)))
    assert np.array_equal(a, b)
    assert not Image.open(io.BytesIO(stripped)).getexif()


def test_not_a_jpeg():
    with pytest.raises(JpegError):
        strip_metadata(b"PNG....")


def test_clean_header_reads_the_headers_as_strip_metadata_does():
    original = jpeg_with_metadata()
    stripped = strip_metadata(original)
    assert clean_header(original) is None
    header = clean_header(stripped)
    assert stripped.startswith(header) and header.endswith(b"\xff\xda")
    assert len(header) < len(stripped)  # the headers only, not the scan
    plain = io.BytesIO()
    Image.new("RGB", (16, 16), (10, 20, 30)).save(plain, "JPEG")  # Pillow writes a JFIF APP0
    assert clean_header(plain.getvalue()) is None
    assert clean_header(strip_metadata(plain.getvalue())) is not None


@pytest.mark.parametrize("cut", [3, 5, 21])
def test_a_header_cut_short_is_a_jpeg_error_not_a_struct_error(cut):
    """A frame cut inside its headers: one JpegError, which verify turns into one line."""
    with pytest.raises(JpegError):
        clean_header(strip_metadata(jpeg_with_metadata())[:cut])
    with pytest.raises(JpegError):
        strip_metadata(jpeg_with_metadata()[:cut])
