"""How good pre-annotations are, on the fake rig where the participant's truth is known:
agreement with the truth beside the two guesses that need no belt, the cue as it was played
and the cue shifted by the lag that fits this session best (an oracle no segmenter has).
A segmenter earns its place only by beating the second (bench/bench_segmenter.py)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ommdb_collect.log.session import Session
from ommdb_label.agreement import discretise
from ommdb_label.belt_series import belt_series
from ommdb_label.phases import DEVIANCE, UNLABELED
from ommdb_label.segmenter import pre_annotate
from ommdb_label.truth import true_regions

BASELINE_LAGS_S = (-0.5, 2.0)  # the oracle's search range


@dataclass(frozen=True)
class SegmenterScore:
    session: str
    cadence: str
    cue: float  # share of samples agreeing with the truth
    best_shifted_cue: float
    best_lag_s: float
    segmenter: float


def agreement(truth: np.ndarray, guess: np.ndarray) -> float:
    """Share of the samples both label on which they agree (deviance left out of the truth)."""
    both = (truth != UNLABELED) & (guess != UNLABELED)
    return float(np.mean(truth[both] == guess[both])) if both.any() else float("nan")


def shifted(codes: np.ndarray, samples: int) -> np.ndarray:
    """`codes` later by `samples` (earlier if negative), unlabelled where nothing shifts in."""
    out = np.full_like(codes, UNLABELED)
    if samples >= 0:
        out[samples:] = codes[: len(codes) - samples]
    else:
        out[:samples] = codes[-samples:]
    return out


def score_session(session: Session) -> SegmenterScore:
    series = belt_series(session)
    truth = discretise(series.t_s, [r for r in true_regions(session) if r.label != DEVIANCE])
    lags = range(*(round(s / series.period_s) for s in BASELINE_LAGS_S))
    by_lag = {k: agreement(truth, shifted(series.cue, k)) for k in lags}
    best = max(by_lag, key=lambda k: by_lag[k])
    return SegmenterScore(
        str(session.id),
        session.id.cadence,
        agreement(truth, series.cue),
        by_lag[best],
        best * series.period_s,
        agreement(truth, discretise(series.t_s, pre_annotate(series))),
    )
