"""Signals read from a session: breathing as the camera sees it, smoothing, and the lagged
correlation that says whether two streams show the same breathing.

`breathing_motion` is how far the participant's upper body moves up and down: one signal,
used by the post-session verdict (is breathing visible?) and by the release's alignment check
(camera against belt). Each frame is decoded at a quarter of its size (JPEG's own DCT
scaling, cheap even on a Pi). The row profile of the picture's middle half (mean intensity
per row, as a gradient) is compared with the first frame's. The vertical shift that best
lines the two up, refined below a pixel by a parabola through the peak, is the upper body's
displacement (up is positive, in full-size pixels). A still background does not move the
profile; a person does."""

from __future__ import annotations

import io

import numpy as np
from PIL import Image

SCALE = 4  # decode at 1/4 size
MAX_SHIFT = 6  # rows at 1/4 size: 24 px at full size, more than a breath moves a body


def _profile(jpeg: bytes) -> np.ndarray:
    image = Image.open(io.BytesIO(jpeg))
    image.draft("L", (image.width // SCALE, image.height // SCALE))
    pixels = np.asarray(image.convert("L"), dtype=float)
    width = pixels.shape[1]
    rows = pixels[:, width // 4 : 3 * width // 4].mean(axis=1)
    gradient = np.diff(rows)
    return gradient - gradient.mean()


def _shift(reference: np.ndarray, profile: np.ndarray) -> float:
    """Rows `profile` lies below `reference`, sub-row by a parabola through the best match."""
    n = len(reference)
    scores = np.array(
        [
            np.dot(reference[max(0, -k) : n - max(0, k)], profile[max(0, k) : n - max(0, -k)])
            for k in range(-MAX_SHIFT, MAX_SHIFT + 1)
        ]
    )
    best = int(np.argmax(scores))
    offset = 0.0
    if 0 < best < len(scores) - 1:
        a, b, c = scores[best - 1 : best + 2]
        denominator = a - 2 * b + c
        offset = 0.5 * (a - c) / denominator if denominator else 0.0
    return best - MAX_SHIFT + offset


def breathing_motion(frames: list[bytes | None], every: int = 3) -> tuple[np.ndarray, np.ndarray]:
    """(indices of the frames used, upward displacement in px at full size) for every
    `every`-th frame (10 Hz from a 30 fps camera) that is there."""
    used = np.array([i for i in range(0, len(frames), every) if frames[i] is not None], int)
    if len(used) == 0:
        return used, np.empty(0)
    reference = _profile(frames[0])
    shifts = np.array([_shift(reference, _profile(frames[i])) for i in used])
    return used, -shifts * SCALE


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average; the ends use the samples they have."""
    if window <= 1 or len(values) == 0:
        return np.asarray(values, dtype=float)
    kernel = np.ones(window)
    total = np.convolve(values, kernel, mode="same")
    counts = np.convolve(np.ones(len(values)), kernel, mode="same")
    return total / counts


def residual(y: np.ndarray, *regressors: np.ndarray) -> np.ndarray:
    """`y` less what a least-squares fit on the regressors (and a constant) explains."""
    design = np.column_stack([*regressors, np.ones(len(y))])
    coefficients, *_ = np.linalg.lstsq(design, y, rcond=None)
    return y - design @ coefficients


def correlation(a: np.ndarray, b: np.ndarray) -> float:
    """Pearson's r, 0 where either side does not vary."""
    if len(a) < 3 or np.std(a) == 0 or np.std(b) == 0:
        return 0.0
    return float(np.corrcoef(a, b)[0, 1])


def lagged_correlations(a: np.ndarray, b: np.ndarray, max_lag: int) -> np.ndarray:
    """r of a[i + k] against b[i] for k = -max_lag .. max_lag (samples)."""
    n = len(a)
    return np.array(
        [
            correlation(a[max(0, k) : n + min(0, k)], b[max(0, -k) : n + min(0, -k)])
            for k in range(-max_lag, max_lag + 1)
        ]
    )
