"""How good pre-annotations are, on the fake rig where the participant's truth is known:
agreement with the truth beside the guesses that read no person (`baselines.py`): the cue as
it was played, the cue shifted by the lag fitted on the other participants (cue + lag), the
cue shifted by the lag that fits this session best (an oracle no segmenter has), and, where
the robot's body breathes, its motor's slope.

The off-cue frames are those where the truth differs from the cue shifted by the
participant's own lag (their simulated reaction time): where they breathed something else
than they were asked. A segmenter that only copies the cue scores nothing there, one that
reads the belt scores well (bench/bench_segmenter.py)."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from ommdb_collect.log.session import Session
from ommdb_label.agreement import discretise
from ommdb_label.baselines import agreement, cue_lag, motor_slope, shifted
from ommdb_label.belt_series import belt_series
from ommdb_label.phases import DEVIANCE
from ommdb_label.segmenter import pre_annotate
from ommdb_label.truth import true_regions

BASELINE_LAGS_S = (-0.5, 2.0)  # the lag search range of cue + lag and the oracle


@dataclass(frozen=True)
class SessionCodes:
    """One session's phase codes on its belt grid."""

    session: str
    participant: str
    condition: str
    cadence: str
    styles: tuple[str, ...]  # the simulated participant's departures from the cue
    period_s: float
    truth: np.ndarray
    cue: np.ndarray
    off_cue: np.ndarray  # bool per sample
    segmenter: np.ndarray
    motor: np.ndarray | None  # the motor-slope guess, where the body breathes


@dataclass(frozen=True)
class SegmenterScore:
    session: str
    cadence: str
    styles: tuple[str, ...]
    off_cue_share: float  # of the truthed samples
    cue: float  # share of samples agreeing with the truth
    cue_lag: float  # the cue later by the lag fitted on the other participants
    best_shifted_cue: float
    best_lag_s: float
    segmenter: float
    motor_slope: float  # nan where the body does not breathe
    segmenter_off: float  # on the off-cue samples alone
    cue_lag_off: float
    motor_slope_off: float


def session_codes(session: Session) -> SessionCodes:
    series = belt_series(session)
    truth = discretise(series.t_s, [r for r in true_regions(session) if r.label != DEVIANCE])
    traits = (session.metadata.rig_profile or {}).get("participant_traits", {})
    own_lag = round(float(traits.get("lag_s", 0.0)) / series.period_s)
    lagged = shifted(series.cue, own_lag)
    motor = None
    if session.id.condition.startswith("breathing-") and "motor" in session.streams:
        stream = session.stream("motor")
        position = np.interp(
            series.t_s, session.seconds(stream.times_ns), stream.column("position_mm")
        )
        motor = motor_slope(position, series.period_s)
    return SessionCodes(
        str(session.id),
        session.id.participant,
        session.id.condition,
        session.id.cadence,
        tuple((session.metadata.rig_profile or {}).get("off_cue_styles", ())),
        series.period_s,
        truth,
        series.cue,
        (truth >= 0) & (lagged >= 0) & (truth != lagged),
        discretise(series.t_s, pre_annotate(series)),
        motor,
    )


def score_study(sessions: Sequence[SessionCodes]) -> list[SegmenterScore]:
    """Each session scored, its cue + lag fitted on the other participants' sessions."""
    if not sessions:
        return []
    period = sessions[0].period_s
    lags = range(*(round(s / period) for s in BASELINE_LAGS_S))
    lagged = cue_lag([(s.truth, s.cue) for s in sessions], [s.participant for s in sessions], lags)
    return [_score(s, guess, lags) for s, guess in zip(sessions, lagged, strict=True)]


def score_session(session: Session) -> SegmenterScore:
    """One session on its own: its cue + lag is fitted on itself, as the oracle is."""
    return score_study([session_codes(session)])[0]


def _score(s: SessionCodes, cue_and_lag: np.ndarray, lags: range) -> SegmenterScore:
    by_lag = {k: agreement(s.truth, shifted(s.cue, k)) for k in lags}
    best = max(by_lag, key=lambda k: by_lag[k])
    off = np.where(s.off_cue, s.truth, -1)
    nan = float("nan")
    return SegmenterScore(
        s.session,
        s.cadence,
        s.styles,
        float(s.off_cue.sum() / max(1, np.sum(s.truth >= 0))),
        agreement(s.truth, s.cue),
        agreement(s.truth, cue_and_lag),
        by_lag[best],
        best * s.period_s,
        agreement(s.truth, s.segmenter),
        agreement(s.truth, s.motor) if s.motor is not None else nan,
        agreement(off, s.segmenter),
        agreement(off, cue_and_lag),
        agreement(off, s.motor) if s.motor is not None else nan,
    )
