"""Pre-annotations that annotators correct instead of drawing every region, made from the belt's
own shape with the cue as a prior.

Copying the cue is a fair guess for people who follow the chimes, late by a personal lag and a
little early or late on each breath. It is wrong wherever they do not: a hold skipped, a
breath stopped half way, a stretch breathed at their own pace after losing the count. So the
segmenter reads from the belt which phases were breathed, and only then where each begins:

1. the participant's lag: the shift of the cued slope (+1 inhale, -1 exhale, 0 hold) that best
   matches the belt's slope, from 1 s early (people who know the rhythm move before the
   chime) to 2 s late;
2. the phases: the likeliest sequence (`decode`, a Viterbi path) given the belt's slope at
   each sample, the breathing cycle's order (a hold may be skipped), a minimum length per
   phase, and the lagged cue as a prior per sample: where the belt is ambiguous the phases
   follow the cue, where it is clear they follow the person;
3. each boundary: started from the lagged cue's boundary between the same two phases (or the
   decoder's, where the cue has none like it), then moved to where a model of the force on
   the two phases beside it fits best. A moving phase is an eased transition (the volume
   curve of a half-sine flow) between two fitted levels, a hold a straight line (lungs leak at
   the top and creep at the bottom), so the curvature at a phase's start and end, not a slope
   threshold, places the boundary. The fit is penalised by the distance from its start, so a
   cough or a bump on the belt cannot drag a boundary far.

bench/bench_segmenter.py measures it against the guesses that read no person
(`baselines.py`), on the harder fake belt, for participants who follow the cue and for
participants who depart from it (docs/labeling-guide.md).
"""

from __future__ import annotations

import numpy as np

from ommdb_collect.log.signals import smooth
from ommdb_label.baselines import shifted
from ommdb_label.belt_series import BeltSeries
from ommdb_label.phases import PHASES4, UNLABELED, Region

MAX_LAG_S = 2.0  # later than this is not following the cue
MAX_EARLY_S = 1.0  # people who know the rhythm move before the chime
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
# the decoder: slope (over its 90th percentile) expected in each phase, and its spread
EXPECTED_SLOPE = (0.55, 0.0, -0.55, 0.0)
SLOPE_SD = (0.35, 0.25, 0.35, 0.25)
CUE_PRIOR = 1.25  # log-odds per sample for the cued phase
SWITCH_PER_SAMPLE = 0.005  # per sample past a phase's minimum, before any evidence
SKIP_SHARE = 0.3  # of switches out of a move, those that skip the hold after it
MIN_DECODED_S = (1.0, 0.3, 1.0, 0.3)  # no breath is drawn or let out faster
START_OTHER = -10.0  # log-odds of starting in another phase than the first cued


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
    end = float(t_s[-1]) + period  # the last region ends with the recording at the latest
    span_end = min(float(t_s[last]) + period + lag, end)
    span = (t_s >= float(t_s[first]) + lag) & (t_s < span_end)
    if span.sum() < 3:
        return []
    lagged = shifted(cue, round(lag / period))
    slope = np.gradient(smooth(force_n, _odd(SLOPE_SMOOTHING_S / period)), t_s)
    path = decode(slope[span], lagged[span], period)
    times = t_s[span]
    starts = np.concatenate([[0], np.flatnonzero(path[1:] != path[:-1]) + 1])
    phases = [int(path[i]) for i in starts]
    prior = [float(times[i]) for i in starts] + [span_end]
    prior = _snapped(prior, phases, times, lagged[span])
    fitted = smooth(force_n, _odd(FIT_SMOOTHING_S / period))
    bounds = _fit_bounds(t_s, fitted, _noise_variance(force_n), phases, prior)
    return [
        Region(bounds[i], bounds[i + 1], PHASES4[p])
        for i, p in enumerate(phases)
        if bounds[i + 1] > bounds[i]
    ]


def decode(slope: np.ndarray, cue: np.ndarray, period_s: float) -> np.ndarray:
    """The likeliest phase at each sample (Viterbi): phases follow each other in the
    breathing cycle, a hold may be skipped, each lasts at least its `MIN_DECODED_S`, and each
    sample's slope says rising, still or falling. The cue (already shifted by the lag) is a
    prior worth `CUE_PRIOR` per sample, so where the belt is ambiguous the phases follow the
    cue, and where it is clear they follow the participant."""
    scale = max(float(np.percentile(np.abs(slope), 90)), 1e-9)
    z = slope / scale
    emission = np.column_stack(
        [
            _log_t((z - mean) / sd) - np.log(sd)
            for mean, sd in zip(EXPECTED_SLOPE, SLOPE_SD, strict=True)
        ]
    )
    cued = cue >= 0
    emission[cued, np.clip(cue[cued], 0, 3)] += CUE_PRIOR
    phase_of, transitions = _chain(period_s)
    emission = emission[:, phase_of]  # each phase's emission for each of its states
    n, k = emission.shape
    # the session starts in a phase's first state, the cued one unless the belt insists
    start = np.where(np.isin(np.arange(k), _entries(phase_of)), START_OTHER, -np.inf)
    start[_entries(phase_of)[cue[0]] if cue[0] >= 0 else _entries(phase_of)] = 0.0
    score = emission[0] + start
    back = np.zeros((n, k), dtype=np.int32)
    for i in range(1, n):
        options = score[:, None] + transitions  # from, to
        back[i] = np.argmax(options, axis=0)
        score = options[back[i], np.arange(k)] + emission[i]
    state = int(np.argmax(score))
    path = np.zeros(n, dtype=int)
    for i in range(n - 1, -1, -1):
        path[i] = phase_of[state]
        state = back[i, state]
    return path


def _entries(phase_of: np.ndarray) -> np.ndarray:
    """The first state of each phase's chain."""
    return np.flatnonzero(np.concatenate([[True], phase_of[1:] != phase_of[:-1]]))


def _chain(period_s: float) -> tuple[np.ndarray, np.ndarray]:
    """States and log transition probabilities: each phase a chain of states, one per
    sample of its minimum duration, the last of which may stay or move on."""
    lengths = [max(1, round(MIN_DECODED_S[p] / period_s)) for p in range(4)]
    phase_of = np.repeat(np.arange(4), lengths)
    entry = _entries(phase_of)
    last = entry + np.array(lengths) - 1
    out = np.full((len(phase_of), len(phase_of)), -np.inf)
    for p in range(4):
        for s in range(entry[p], last[p]):
            out[s, s + 1] = 0.0
        out[last[p], last[p]] = np.log1p(-SWITCH_PER_SAMPLE)
        out[last[p], entry[(p + 1) % 4]] = np.log(SWITCH_PER_SAMPLE)
    inhale, exhale = PHASES4.index("inhale"), PHASES4.index("exhale")
    skip = np.log(SWITCH_PER_SAMPLE * SKIP_SHARE)
    out[last[inhale], entry[exhale]] = out[last[exhale], entry[inhale]] = skip
    return phase_of, out


def _snapped(
    bounds: list[float], phases: list[int], times: np.ndarray, cue: np.ndarray
) -> list[float]:
    """Each decoded boundary moved to the lagged cue's boundary between the same two phases,
    where there is one within `SEARCH_S`: the decoder finds which phases were breathed, but
    it places a boundary where the slope changes, which for a move is late; the cue, shifted
    by the lag, is the better first guess of when, and the fit refines it. A boundary the cue
    has none like (a skipped hold, a lost count) keeps the decoder's time."""
    changes = np.flatnonzero(cue[1:] != cue[:-1]) + 1
    cue_bounds = [(float(times[i]), int(cue[i - 1]), int(cue[i])) for i in changes]
    out = list(bounds)
    for k in range(1, len(phases)):
        near = [
            t
            for t, a, b in cue_bounds
            if (a, b) == (phases[k - 1], phases[k]) and abs(t - bounds[k]) <= SEARCH_S
        ]
        if near:
            out[k] = min(near, key=lambda t: abs(t - bounds[k]))
    return sorted(out)


def _log_t(x: np.ndarray) -> np.ndarray:
    """Student's t with 3 degrees of freedom, unnormalised: a bump on the belt is unlikely
    under any phase, not impossible under all but one."""
    return -2.0 * np.log1p(x * x / 3.0)


def cue_lag(t_s: np.ndarray, force_n: np.ndarray, cue: np.ndarray) -> float:
    """Seconds the belt follows the cue by: the shift of the cued slope that best matches the
    belt's slope, on the sample grid."""
    period = float(np.median(np.diff(t_s)))
    slope = np.gradient(smooth(force_n, _odd(SLOPE_SMOOTHING_S / period)), t_s)
    expected = np.where(cue >= 0, CUED_SLOPE[np.clip(cue, 0, 3)], 0.0)
    n = len(slope)
    lags = range(
        -min(round(MAX_EARLY_S / period), n - 3), min(round(MAX_LAG_S / period), n - 3) + 1
    )
    scores = [  # slope[i + k] against expected[i], 3 samples overlapping at least
        _centred_dot(slope[max(k, 0) : n + min(k, 0)], expected[max(-k, 0) : n - max(k, 0)])
        for k in lags
    ]
    if not scores:
        return 0.0
    return lags[int(np.argmax(scores))] * period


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
