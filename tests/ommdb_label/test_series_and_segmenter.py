"""The belt series read from logs, the fake participant's truth, and the segmenter measured
against it."""

import itertools

import numpy as np
import pytest

from ommdb_collect.log.layout import SessionId, list_sessions
from ommdb_collect.log.session import load_session
from ommdb_collect.log.signals import smooth
from ommdb_label.agreement import discretise
from ommdb_label.belt_series import belt_series
from ommdb_label.phases import DEVIANCE, PHASES4, UNLABELED
from ommdb_label.segmenter import segment
from ommdb_label.truth import true_regions
from tests.conftest import record_fake

CASES = [("breathing-lap", "4444"), ("not-breathing-table", "323"), ("breathing-table", "535")]


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    folder = tmp_path_factory.mktemp("series") / "data"
    for condition, cadence in CASES:
        record_fake(folder, "301", condition, cadence)
    return folder


def test_sessions_and_series(data):
    sessions = list_sessions(data)
    assert [str(s) for s in sessions] == sorted(f"301_{c}_{k}" for c, k in CASES)
    session = load_session(data, SessionId.parse("301_breathing-lap_4444"))
    s = belt_series(session)
    assert abs(len(s.t_s) - 95 * 20) < 40 and s.period_s == pytest.approx(0.05)
    assert np.all(np.diff(s.t_s) > 0)
    cued = s.cue[s.cue != UNLABELED]
    assert len(cued) == pytest.approx(90 * 20, abs=10)  # cues late by host scheduling at 50x
    first = s.t_s[s.cue != UNLABELED][0]
    assert first == pytest.approx((session.cues[0].actual_start_ns - s.origin_ns) / 1e9, abs=0.05)
    # 4444: four seconds of each phase in turn
    phases = [PHASES4[c] for c in cued[40::80][:8]]  # mid-phase samples
    assert phases == ["inhale", "top-hold", "exhale", "bottom-hold"] * 2


def test_smoothing_is_a_centred_average():
    values = np.array([0, 0, 3, 0, 0], dtype=float)
    assert list(smooth(values, 3)) == [0, 1, 1, 1, 0]


def test_truth_follows_the_cues_late_by_the_participants_lag(data):
    s = load_session(data, SessionId.parse("301_not-breathing-table_323"))
    truth = [r for r in true_regions(s) if r.label != DEVIANCE]
    assert len(truth) == 40
    assert all(abs(a.end_s - b.start_s) < 1e-9 for a, b in itertools.pairwise(truth))
    lag = truth[0].start_s - (s.cues[0].planned_start_ns - s.origin_ns) / 1e9
    assert 0.1 < lag < 1.2


@pytest.mark.parametrize(("condition", "cadence"), CASES)
def test_segmenter_agrees_with_the_truth(data, condition, cadence):
    session = load_session(data, SessionId.parse(f"301_{condition}_{cadence}"))
    s = belt_series(session)
    truth = discretise(s.t_s, [r for r in true_regions(session) if r.label != DEVIANCE])
    guess = discretise(s.t_s, segment(s.t_s, s.smoothed_n))
    both = (truth >= 0) & (guess >= 0)
    assert both.sum() > 0.9 * 90 * 20
    assert np.mean(truth[both] == guess[both]) > 0.75
