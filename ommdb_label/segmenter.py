"""Pre-annotations that annotators correct instead of drawing every region, made from the belt's
own shape with the cue as a prior.

Copying the cue is already a fair guess: people follow the chimes, late by a personal lag and a
little early or late on each breath. The segmenter keeps the cue's order of phases and its
durations as the prior, and reads everything else from the belt:

1. the participant's lag: the shift of the cued slope (+1 inhale, -1 exhale, 0 hold) that best
   matches the belt's slope;
2. each boundary: moved to where a model of the force on the two phases beside it fits best.
   A moving phase is an eased transition (the volume curve of a half-sine flow) between two
   fitted levels, a hold a straight line (lungs leak at the top and creep at the bottom), so
   the curvature at a phase's start and end, not a slope threshold, places the boundary. The
   fit is penalised by the distance from the prior, so a cough or a bump on the belt cannot
   drag a boundary far.

bench/bench_segmenter.py measures it against the cue and the cue shifted by the best lag, on
the harder fake belt (docs/labeling-guide.md).
"""

from __future__ import annotations

import numpy as np

from ommdb_collect.log.signals import smooth
from ommdb_label.belt_series import BeltSeries
from ommdb_label.phases import PHASES4, UNLABELED, Region

MAX_LAG_S = 2.0  # later than this is not following the cue
SEARCH_S = 1.2  # a boundary moves at most this far from the cue's, shifted by the lag
PRIOR_S = 0.35  # how far people stray from their own lag, breath to breath
MIN_PHASE_S = 0.3
SLOPE_SMOOTHING_S = 0.5
FIT_SMOOTHING_S = 0.5
CORRELATED_SAMPLES = 5
PASSES = 2  # a boundary's fit depends on its neighbours: settle them twice
# the fit's unknowns: levels before, at and after the boundary; each hold's own slope
MODEL_COLUMNS = ("level before", "level at", "level after", "slope before", "slope after")
CUED_SLOPE = np.array([1.0, 0.0, -1.0, 0.0])  # by phase code: inhale, top hold, exhale, bottom
MOVING = {PHASES4.index("inhale"), PHASES4.index("exhale")}


def pre_annotate(series: BeltSeries) -> list[Region]:
    """The regions offered to annotators: from the first cue to the last."""
    return segment(series.t_s, series.force_n, series.cue)


def segment(t_s: np.ndarray, force_n: np.ndarray, cue: np.ndarray) -> list[Region]:
    """Phases over the cued part of a belt series (`cue`: phase code per sample)."""
    cued = np.flatnonzero(cue != UNLABELED)
    if len(cued) < 3:
        return []
    period = float(np.median(np.diff(t_s)))
    lag = cue_lag(t_s, force_n, cue)
    first, last = cued[0], cued[-1]
    codes = cue[first : last + 1]
    starts = np.concatenate([[0], np.flatnonzero(codes[1:] != codes[:-1]) + 1]) + first
    phases = [int(cue[i]) for i in starts]
    end = float(t_s[-1]) + period  # the last region ends with the recording at the latest
    prior = [float(t_s[i]) + lag for i in starts] + [min(float(t_s[last]) + period + lag, end)]
    fitted = smooth(force_n, _odd(FIT_SMOOTHING_S / period))
    bounds = _fit_bounds(t_s, fitted, _noise_variance(force_n), phases, prior)
    return [
        Region(bounds[i], bounds[i + 1], PHASES4[p])
        for i, p in enumerate(phases)
        if bounds[i + 1] > bounds[i]  # a phase the lag pushed past the end of the recording
    ]


def cue_lag(t_s: np.ndarray, force_n: np.ndarray, cue: np.ndarray) -> float:
    """Seconds the belt follows the cue by: the shift of the cued slope that best matches the
    belt's slope, on the sample grid."""
    period = float(np.median(np.diff(t_s)))
    slope = np.gradient(smooth(force_n, _odd(SLOPE_SMOOTHING_S / period)), t_s)
    expected = np.where(cue >= 0, CUED_SLOPE[np.clip(cue, 0, 3)], 0.0)
    n = len(slope)
    scores = [
        _centred_dot(slope[k:], expected[: n - k])
        for k in range(min(round(MAX_LAG_S / period), n - 3) + 1)  # 3 samples overlap at least
    ]
    if not scores:
        return 0.0
    return int(np.argmax(scores)) * period


def _noise_variance(force_n: np.ndarray) -> float:
    """Per-sample variance the fit is judged by: the belt's white noise, from the median step
    between samples (robust to breathing and bumps), times the samples a misfit spans, since
    sway and model error are not independent from sample to sample."""
    sd = float(np.median(np.abs(np.diff(force_n)))) / (0.6745 * np.sqrt(2))
    return CORRELATED_SAMPLES * sd * sd + 1e-12


def _fit_bounds(
    t_s: np.ndarray, force: np.ndarray, noise2: float, phases: list[int], prior: list[float]
) -> list[float]:
    period = float(np.median(np.diff(t_s)))
    bounds = list(prior)
    for _ in range(PASSES):
        for k in range(1, len(bounds) - 1):
            lo = max(bounds[k - 1] + MIN_PHASE_S, prior[k] - SEARCH_S)
            hi = min(bounds[k + 1] - MIN_PHASE_S, prior[k] + SEARCH_S)
            candidates = np.arange(lo, hi + 1e-9, period)
            window = (t_s >= bounds[k - 1]) & (t_s < bounds[k + 1])
            if len(candidates) == 0 or window.sum() < len(MODEL_COLUMNS):
                continue
            misfit = _misfits(
                t_s[window],
                force[window],
                (bounds[k - 1], bounds[k + 1]),
                candidates,
                (phases[k - 1], phases[k]),
            )
            scores = -misfit / (2 * noise2) - 0.5 * ((candidates - prior[k]) / PRIOR_S) ** 2
            bounds[k] = float(candidates[int(np.argmax(scores))])
    return bounds


def _misfits(
    t: np.ndarray,
    y: np.ndarray,
    span: tuple[float, float],
    candidates: np.ndarray,
    phases: tuple[int, int],
) -> np.ndarray:
    """Squared residual of the best fit on `span` of two phases meeting at each candidate:
    one least-squares problem per candidate, solved together (normal equations, a whisker of
    ridge for the columns a pair of phases leaves empty)."""
    x = candidates[:, None]
    before = t[None, :] < x
    columns = np.zeros((len(candidates), len(t), len(MODEL_COLUMNS)))
    for part, (a, b), phase, (level_from, level_to, slope) in (
        (before, (span[0], x), phases[0], (0, 1, 3)),
        (~before, (x, span[1]), phases[1], (1, 2, 4)),
    ):
        if phase in MOVING:
            u = np.clip((t[None, :] - a) / np.maximum(b - a, 1e-6), 0, 1)
            eased = 0.5 - 0.5 * np.cos(np.pi * u)
            columns[..., level_from] += np.where(part, 1 - eased, 0.0)
            columns[..., level_to] += np.where(part, eased, 0.0)
        else:
            columns[..., 1] += part
            columns[..., slope] += np.where(part, t[None, :] - x, 0.0)
    gram = np.einsum("cni,cnj->cij", columns, columns) + 1e-9 * np.eye(len(MODEL_COLUMNS))
    coefficients = np.linalg.solve(gram, np.einsum("cni,n->ci", columns, y)[..., None])[..., 0]
    residual = y[None, :] - np.einsum("cni,ci->cn", columns, coefficients)
    return np.einsum("cn,cn->c", residual, residual)


def _centred_dot(a: np.ndarray, b: np.ndarray) -> float:
    return float(np.dot(a - a.mean(), b - b.mean()))


def _odd(n: float) -> int:
    return max(1, round(n) | 1)
