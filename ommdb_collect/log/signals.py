"""Signals read from a session: breathing as the camera sees it, smoothing, and the lagged
correlation that says whether two streams show the same breathing.

`picture_motion` is how far the participant's upper body and the room behind them move up and
down: the verdict's signal (is breathing visible?) and the release's alignment check (camera
against belt, motor and IMU). Each frame is decoded in grey at a quarter of its size (JPEG's
own DCT scaling, cheap even on a Pi). The row profile (mean intensity per row, as a gradient)
of the picture's middle half, where a seated person's head and shoulders are, and of the outer
quarters of its upper half, where the room is, are each compared with the first frame's. The
vertical shift that best lines two up, refined below a pixel by a triangle through the peak,
is that part's displacement (in full-size pixels). A person moves the middle; a camera that
moves (the robot's body rising, the lap's shake) moves both.

simplejpeg decodes (picamera2 depends on it for its software JPEG encoder): the same
libjpeg-turbo as Pillow's draft mode, pixel for pixel, without Pillow's header parsing in
Python per frame. That was a third of the release build's alignment time
(docs/benchmarks.md)."""

from __future__ import annotations

import numpy as np
import simplejpeg

from ommdb_collect.log.errors import UnreadableFrameError

SCALE = 4  # decode at 1/4 size
MAX_SHIFT = 6  # rows at 1/4 size: 24 px at full size, more than a breath moves a body
# a first frame's profile (gradient norm, grey levels at 1/4 size) below this shows a plain
# wall: an empty room's middle read 1, a person or a shelf 52-60
FEATURELESS = 5.0


def _grey(index: int, jpeg: bytes) -> np.ndarray:
    """The frame in grey at 1/4 size."""
    try:
        height, width, *_ = simplejpeg.decode_jpeg_header(jpeg)
        return simplejpeg.decode_jpeg(
            jpeg,
            colorspace="GRAY",
            min_height=height // SCALE,
            min_width=width // SCALE,
            strict=False,  # as Pillow: a warning (a damaged entropy segment) still decodes
        )[:, :, 0]
    except ValueError as e:
        raise UnreadableFrameError(f"camera frame {index}: {e}") from e


def _rows(pixels: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean intensity per row of the picture's middle half (the upper body), and of the outer
    quarters of its upper half (the room behind: a seated person's head and shoulders stay in
    the middle there)."""
    height, width = pixels.shape
    middle = pixels[:, width // 4 : 3 * width // 4].mean(axis=1)
    upper = pixels[: height // 2]
    room = (upper[:, : width // 4].mean(axis=1) + upper[:, 3 * width // 4 :].mean(axis=1)) / 2
    return middle, room


def _profiles(rows: np.ndarray) -> np.ndarray:
    """Each row profile as a gradient less its mean: what moves, not how bright."""
    gradient = np.diff(rows, axis=-1)
    return gradient - gradient.mean(axis=-1, keepdims=True)


def _shifts(reference: np.ndarray, profiles: np.ndarray) -> np.ndarray:
    """Rows each of `profiles` lies below `reference`, sub-row by a triangle through the best
    match and its neighbours: the match of two profiles of sharp edges falls off linearly
    from its peak, and a parabola pulled the shifts toward whole rows (docs/dataset-format.md,
    "Alignment")."""
    n = len(reference)
    scores = np.column_stack(
        [
            profiles[:, max(0, k) : n - max(0, -k)] @ reference[max(0, -k) : n - max(0, k)]
            for k in range(-MAX_SHIFT, MAX_SHIFT + 1)
        ]
    )
    best = np.argmax(scores, axis=1)
    inner = np.clip(best, 1, 2 * MAX_SHIFT - 1)
    a, b, c = (scores[np.arange(len(best)), inner + d] for d in (-1, 0, 1))
    denominator = 2 * (b - np.minimum(a, c))
    refined = (best == inner) & (denominator > 0)
    offset = np.divide(c - a, denominator, out=np.zeros(len(best)), where=refined)
    return best - MAX_SHIFT + offset


def _rows_down(first: np.ndarray, rows: np.ndarray) -> np.ndarray | None:
    """Rows each of `rows` lies below `first`; None where `first` shows a plain wall."""
    reference = _profiles(first)
    if np.linalg.norm(reference) < FEATURELESS:
        return None
    return _shifts(reference, _profiles(rows))


def _part_motions(
    frames: list[bytes | None], every: int
) -> tuple[np.ndarray, np.ndarray | None, np.ndarray | None]:
    """(indices of the frames used, the middle's and the room's downward motion in rows at
    1/4 size, each None where that part is featureless)."""
    used = np.array([i for i in range(0, len(frames), every) if frames[i] is not None], int)
    if len(used) == 0:
        return used, np.empty(0), np.empty(0)
    middle, room = _rows(_grey(0, frames[0]))
    rows = [_rows(_grey(i, frames[i])) for i in used]
    middles, rooms = np.array([m for m, _ in rows]), np.array([r for _, r in rows])
    return used, _rows_down(middle, middles), _rows_down(room, rooms)


def picture_motion(
    frames: list[bytes | None], every: int = 3
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(indices of the frames used, the upper body's upward displacement against the room,
    the room's downward displacement), in px at full size, for every `every`-th frame (10 Hz
    from a 30 fps camera) that is there. The room moves when the camera does: with the
    robot's body rising, or its shake in the lap. A part that shows a plain wall (an empty
    room's middle) has no rows to match, so its motion reads 0, not a match's noise."""
    used, middle, room = _part_motions(frames, every)
    room = np.zeros(len(used)) if room is None else room
    person = np.zeros(len(used)) if middle is None else room - middle
    return used, person * SCALE, room * SCALE


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average; the ends use the samples they have. A window longer than
    the values is cut to them (numpy's "same" would return the window's length)."""
    window = min(window, len(values) - 1 + len(values) % 2)  # odd, at most len(values)
    if window <= 1 or len(values) == 0:
        return np.asarray(values, dtype=float)
    kernel = np.ones(window)
    total = np.convolve(values, kernel, mode="same")
    counts = np.convolve(np.ones(len(values)), kernel, mode="same")
    return total / counts


def residual(y: np.ndarray, *regressors: np.ndarray) -> np.ndarray:
    """`y` (or each row of it) less what a least-squares fit on the regressors (and a
    constant) explains."""
    design = np.column_stack([*regressors, np.ones(np.shape(y)[-1])])
    coefficients, *_ = np.linalg.lstsq(design, np.transpose(y), rcond=None)
    return y - np.transpose(design @ coefficients)


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson's r, 0 where either side does not vary or has under 3 samples."""
    if len(a) < 3:
        return 0.0
    return float(row_correlations(np.asarray(a, dtype=float)[np.newaxis], b)[0])


def row_correlations(rows: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Pearson's r of each row against `b`, 0 where either side does not vary."""
    rows = rows - rows.mean(axis=1, keepdims=True)
    b = b - b.mean()
    norms = np.linalg.norm(rows, axis=1) * np.linalg.norm(b)
    return np.divide(rows @ b, norms, out=np.zeros(len(rows)), where=norms > 0)


def lagged_correlations(a: np.ndarray, b: np.ndarray, max_lag: int) -> np.ndarray:
    """r of a[i + k] against b[i] for k = -max_lag .. max_lag (samples)."""
    n = len(a)
    return np.array(
        [
            correlation(a[max(0, k) : n + min(0, k)], b[max(0, -k) : n + min(0, -k)])
            for k in range(-max_lag, max_lag + 1)
        ]
    )
