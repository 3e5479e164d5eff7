import io

import numpy as np
import pytest
from PIL import Image

from ommdb_label.release.video import JpegError, strip_metadata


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
