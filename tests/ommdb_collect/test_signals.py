"""The camera's breathing signal on pictures whose motion is known: a textured band moved by
whole pixels, encoded by Pillow (an encoder independent of the decoder under test)."""

from __future__ import annotations

import io

import numpy as np
import pytest
from PIL import Image

from ommdb_collect.log.errors import UnreadableFrameError
from ommdb_collect.log.signals import picture_motion

HEIGHT, WIDTH = 360, 640


def picture(up_px: int) -> bytes:
    """A band of horizontal stripes in the middle half, raised by `up_px` full-size pixels,
    before a plain grey room (which reads no motion: the camera is still)."""
    rows = np.arange(HEIGHT)[:, None] + up_px
    band = (rows > 120) & (rows < 260)
    person = np.where(band, 128 + 60 * np.sin(rows / 7.0), 40)
    pixels = np.full((HEIGHT, WIDTH), 40.0)
    pixels[:, WIDTH // 4 : 3 * WIDTH // 4] = person
    out = io.BytesIO()
    Image.fromarray(pixels.astype(np.uint8)).save(out, "JPEG", quality=90)
    return out.getvalue()


def upper_body(frames: list[bytes | None], every: int) -> tuple[np.ndarray, np.ndarray]:
    used, person, room = picture_motion(frames, every)
    assert not room.any()  # a plain room: the camera's own motion reads 0
    return used, person


def test_the_motion_is_how_far_the_picture_moved_up():
    moves = [0, 2, 4, 8, 12, 4, -4, -8]
    used, motion = upper_body([picture(m) for m in moves], every=1)
    assert used.tolist() == list(range(len(moves)))
    assert motion == pytest.approx(moves, abs=1.0)
    assert np.corrcoef(motion, moves)[0, 1] > 0.99


def test_missing_frames_are_skipped_and_every_nth_taken():
    frames = [picture(0), picture(2), None, picture(6), picture(8), picture(10), picture(4)]
    used, motion = upper_body(frames, every=2)
    assert used.tolist() == [0, 4, 6]  # 2 is missing; 1, 3 and 5 are not taken
    assert motion == pytest.approx([0, 8, 4], abs=1.0)


def scene(person_up_px: int, room_down_px: int) -> bytes:
    """A person (a striped band, middle half) in front of a room (stripes in the outer
    quarters of the upper half); the room moves when the camera does, the person also when
    they breathe."""
    rows = np.arange(HEIGHT)[:, None]
    person_rows = rows + person_up_px - room_down_px  # the person moves with the view too
    band = (person_rows > 120) & (person_rows < 260)
    person = np.where(band, 128 + 60 * np.sin(person_rows / 7.0), 40)
    room = 120 + 50 * np.sin((rows - room_down_px) / 5.0)
    pixels = np.repeat(room, WIDTH, axis=1)
    pixels[HEIGHT // 2 :, :] = 40  # below, the room is out of sight
    pixels[:, WIDTH // 4 : 3 * WIDTH // 4] = person
    out = io.BytesIO()
    Image.fromarray(pixels.astype(np.uint8)).save(out, "JPEG", quality=90)
    return out.getvalue()


def test_the_room_moves_with_the_camera_and_the_person_against_the_room():
    poses = [(0, 0), (4, 0), (4, 4), (0, 8), (-4, -4), (8, 12)]
    used, person, room = picture_motion([scene(*p) for p in poses], every=1)
    assert used.tolist() == list(range(len(poses)))
    assert room == pytest.approx([r for _, r in poses], abs=1.0)
    assert person == pytest.approx([up for up, _ in poses], abs=1.0)  # against the room
    in_picture = person - room  # the upper body's own motion in the picture, up positive
    assert in_picture == pytest.approx([up - down for up, down in poses], abs=1.0)


def test_a_plain_wall_reads_no_motion_rather_than_noise():
    """With the person out of frame, an empty room's middle has no rows to match: the best
    of a featureless match is noise (12 px sd on a fake session), so it reads 0."""
    plain = np.full((HEIGHT, WIDTH), 150, np.uint8)
    rng = np.random.default_rng(0)
    frames = []
    for _ in range(6):
        out = io.BytesIO()
        noisy = np.clip(plain + rng.normal(0, 2, plain.shape), 0, 255).astype(np.uint8)
        Image.fromarray(noisy).save(out, "JPEG", quality=90)
        frames.append(out.getvalue())
    used, person, room = picture_motion(frames, every=1)
    assert len(used) == 6 and not person.any() and not room.any()


def test_a_damaged_frame_still_decodes_as_pillow_would():
    """Cut short in its image data: libjpeg warns and fills the rest, it does not refuse."""
    used, motion = upper_body([picture(0), picture(4), picture(8)[:5000]], every=1)
    assert used.tolist() == [0, 1, 2] and motion[1] == pytest.approx(4, abs=1.0)


def test_a_frame_the_decoder_refuses_is_named():
    frames = [picture(0), picture(2), picture(4)[:300]]  # its headers, and no image
    with pytest.raises(UnreadableFrameError, match="camera frame 2: "):
        picture_motion(frames, every=1)


def test_correlations_agree_with_numpy_and_are_0_where_a_side_is_flat():
    from ommdb_collect.log.signals import correlation, row_correlations

    rng = np.random.default_rng(3)
    rows, b = rng.normal(size=(5, 200)), rng.normal(size=200)
    rows[1] += 2 * b
    expected = [np.corrcoef(row, b)[0, 1] for row in rows]
    assert row_correlations(rows, b) == pytest.approx(expected, abs=1e-12)
    assert correlation(rows[1], b) == pytest.approx(expected[1], abs=1e-12)
    flat = np.vstack([rows[0], np.full(200, 7.0)])
    assert row_correlations(flat, b)[1] == 0.0 and correlation(b, np.ones(200)) == 0.0
    assert correlation(b[:2], b[:2]) == 0.0  # under 3 samples


def test_a_smoothing_window_longer_than_the_values_gives_as_many_values():
    from ommdb_collect.log.signals import smooth

    values = np.arange(6, dtype=float)
    assert len(smooth(values, 301)) == 6
    assert np.allclose(smooth(values, 301), smooth(values, 5))
    assert list(smooth(np.array([2.0]), 301)) == [2.0]
