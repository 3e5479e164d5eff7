"""An automatic phase segmenter of the belt force, for pre-annotations that annotators correct
instead of drawing every region: rising force is an inhale, a high plateau a top hold, falling
force an exhale, a low plateau a bottom hold.

The slope of the smoothed force is compared with a threshold relative to the session's own
breath depth, so it works across participants and belt fits.
"""

from __future__ import annotations

import numpy as np

from ommdb_label.phases import Region

SLOPE_SHARE = 0.12  # of (depth per second) that counts as moving
MIN_REGION_S = 0.4


def segment(t_s: np.ndarray, smoothed_n: np.ndarray) -> list[Region]:
    if len(t_s) < 3:
        return []
    low, high = np.percentile(smoothed_n, [5, 95])
    depth = max(high - low, 1e-6)
    slope = np.gradient(smoothed_n, t_s)
    moving = SLOPE_SHARE * depth
    middle = (low + high) / 2
    labels = np.where(
        slope > moving,
        "inhale",
        np.where(
            slope < -moving, "exhale", np.where(smoothed_n >= middle, "top-hold", "bottom-hold")
        ),
    )
    return _merge_short(_runs(t_s, labels))


def _runs(t_s: np.ndarray, labels: np.ndarray) -> list[Region]:
    change = np.flatnonzero(labels[1:] != labels[:-1]) + 1
    starts = np.concatenate([[0], change])
    ends = np.concatenate([change, [len(labels)]])
    step = float(np.median(np.diff(t_s)))
    return [
        Region(float(t_s[a]), float(t_s[b - 1] + step), str(labels[a]))
        for a, b in zip(starts, ends, strict=True)
    ]


def _merge_short(regions: list[Region]) -> list[Region]:
    """Fold regions shorter than MIN_REGION_S into the previous one (noise on a slope)."""
    out: list[Region] = []
    for r in regions:
        if out and (r.duration_s < MIN_REGION_S or r.label == out[-1].label):
            out[-1] = Region(out[-1].start_s, r.end_s, out[-1].label)
        else:
            out.append(r)
    return out
