"""The belt series read from logs, the fake participant's truth, and the segmenter measured
against it and against the cue-only guesses, on the default and on the harder fake belt."""

import itertools

import numpy as np
import pytest

from ommdb_collect.log.layout import SessionId, list_sessions
from ommdb_collect.log.session import load_session
from ommdb_collect.log.signals import smooth
from ommdb_label.agreement import discretise
from ommdb_label.baselines import agreement, shifted
from ommdb_label.belt_series import belt_series
from ommdb_label.phases import DEVIANCE, PHASES4, UNLABELED, Region
from ommdb_label.segmenter import cue_lag, pre_annotate, segment
from ommdb_label.segmenter_score import score_session, score_study, session_codes
from ommdb_label.truth import true_regions
from tests.conftest import REPO_RIGS, record_fake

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
    # simulated time: 95 s recorded at 20 Hz, the cues exactly on the belt's samples
    assert len(s.t_s) == 95 * 20 and s.period_s == pytest.approx(0.05)
    assert np.all(np.diff(s.t_s) > 0)
    cued = s.cue[s.cue != UNLABELED]
    assert len(cued) == 90 * 20
    first = s.t_s[s.cue != UNLABELED][0]
    assert first == pytest.approx((session.cues[0].actual_start_ns - s.origin_ns) / 1e9, abs=1e-9)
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


HARD = [("302", "breathing-lap", "4444"), ("302", "not-breathing-table", "323")]
HARD += [("303", "breathing-table", "535"), ("303", "not-breathing-lap", "4444")]
HARD += [("304", "breathing-lap", "323"), ("304", "not-breathing-table", "535")]


@pytest.fixture(scope="module")
def hard(tmp_path_factory):
    folder = tmp_path_factory.mktemp("hard") / "data"
    for participant, condition, cadence in HARD:
        record_fake(
            folder, participant, condition, cadence, "--rig", str(REPO_RIGS / "fake-hard-belt.toml")
        )
    return [score_session(load_session(folder, s)) for s in list_sessions(folder)]


@pytest.mark.parametrize(("condition", "cadence"), CASES)
def test_segmenter_agrees_with_the_truth(data, condition, cadence):
    session = load_session(data, SessionId.parse(f"301_{condition}_{cadence}"))
    s = belt_series(session)
    truth = discretise(s.t_s, [r for r in true_regions(session) if r.label != DEVIANCE])
    guess = discretise(s.t_s, pre_annotate(s))
    both = (truth >= 0) & (guess >= 0)
    assert both.sum() > 0.9 * 90 * 20
    assert agreement(truth, guess) > 0.95


def test_segmenter_beats_the_best_shifted_cue_on_a_hard_belt(hard):
    """Copying the cue, even shifted by the lag that fits the session best, must not do as well
    as reading the belt: by 2.5 points over these six sessions (the bench measures 3 per
    cadence over 48, docs/labeling-guide.md), ahead on each cadence, and no session notably
    behind. Bounds below the bench's, since CI's load plays cues late at 50x."""
    assert len(hard) == len(HARD)
    margins = {s.session: s.segmenter - s.best_shifted_cue for s in hard}
    assert np.mean(list(margins.values())) >= 0.025, margins
    for cadence in {s.cadence for s in hard}:
        assert np.mean([margins[s.session] for s in hard if s.cadence == cadence]) > 0.01, margins
    assert min(margins.values()) > -0.01, margins
    assert all(s.best_shifted_cue > s.cue for s in hard)  # the participants follow late


def breathing(t: np.ndarray, edges: list[float]) -> np.ndarray:
    """Eased inhales and exhales between flat holds, phase k from edges[k] to edges[k + 1]."""
    levels = [(1, 6), (6, 6), (6, 1), (1, 1)] * len(edges)
    force = np.ones_like(t)
    for k in range(len(edges) - 1):
        a, b = edges[k], edges[k + 1]
        inside = (t >= a) & (t < b)
        lo, hi = levels[k]
        force[inside] = lo + (hi - lo) * (0.5 - 0.5 * np.cos(np.pi * (t[inside] - a) / (b - a)))
    return force + np.random.default_rng(0).normal(0, 0.05, len(t))


def test_the_cue_lag_is_read_from_the_belt():
    t = np.arange(0, 64, 0.05)
    cue = (t // 4 % 4).astype(int)  # 4444
    force = breathing(t, [0.6 + 4 * k for k in range(16)])  # every phase 0.6 s late
    assert cue_lag(t, force, cue) == pytest.approx(0.6, abs=0.051)


def test_boundaries_follow_the_belt_not_the_cue():
    """A participant 0.3 s early on one inhale and 0.5 s late ending it: the segmenter finds
    both within two samples, where the cue is off by the whole error."""
    t = np.arange(0, 40, 0.05)
    cue = (t // 4 % 4).astype(int)
    force = breathing(t, [0.0, 4.0, 8.0, 12.0, 15.7, 20.5, 24.0, 28.0, 32.0, 36.0, 40.0])
    inhales = [r for r in segment(t, force, cue) if r.label == "inhale" and 14 < r.start_s < 18]
    assert len(inhales) == 1
    assert inhales[0].start_s == pytest.approx(15.7, abs=0.1)
    assert inhales[0].end_s == pytest.approx(20.5, abs=0.1)


def test_a_belt_series_of_a_second_or_two_gives_regions_not_an_error():
    t = np.arange(0, 1.5, 0.05)
    cue = np.zeros(len(t), dtype=int)
    regions = segment(t, 5 + t, cue)
    assert [r.label for r in regions] == ["inhale"] and regions[0].end_s <= t[-1] + 0.05 + 1e-9


def test_shifting_codes():
    codes = np.array([0, 1, 2, 3])
    assert list(shifted(codes, 1)) == [-1, 0, 1, 2]
    assert list(shifted(codes, -2)) == [2, 3, -1, -1]


OFF_CUE = [("811", "breathing-lap", "4444"), ("812", "not-breathing-table", "323")]
OFF_CUE += [("813", "breathing-table", "535"), ("814", "not-breathing-lap", "4444")]


@pytest.fixture(scope="module")
def off_cue(tmp_path_factory):
    """Participants who depart from the cue, on the harder belt; cue + lag is fitted on the
    other participants' sessions, as the bench does."""
    folder = tmp_path_factory.mktemp("off-cue")
    rig = folder / "hard-off-cue.toml"
    styles = '["lost-count", "skipped-holds"]'  # the departures that change the phases breathed
    rig.write_text(f"[fake]\nhard_belt = true\nfollows_cue = 0.0\noff_cue_styles = {styles}\n")
    data = folder / "data"
    for participant, condition, cadence in OFF_CUE:
        record_fake(data, participant, condition, cadence, "--rig", str(rig))
    return score_study([session_codes(load_session(data, s)) for s in list_sessions(data)])


def test_pre_annotations_follow_the_belt_where_the_participant_leaves_the_cue(off_cue):
    """On the samples where the truth is not the cue at the participant's own lag, the
    segmenter agrees with the truth by far more than cue + lag: the goal is 10 points, four
    runs here measured 45-50, and copying the cue's phases (the decoder's prior planted at 30)
    20. Over whole sessions it is ahead of the oracle on average."""
    assert all(s.styles for s in off_cue) and all(s.off_cue_share > 0.1 for s in off_cue)
    margin = np.mean([s.segmenter_off - s.cue_lag_off for s in off_cue])
    assert margin >= 0.35, [(s.session, s.segmenter_off, s.cue_lag_off) for s in off_cue]
    ahead = [s.segmenter - s.best_shifted_cue for s in off_cue]
    # a session of mild departures can fall a point behind the oracle (given the truth): CI
    # once measured -1.3 for one of four, with the mean +8
    assert np.mean(ahead) > 0.05 and min(ahead) > -0.03, ahead


def test_a_stretch_of_own_breathing_is_read_from_the_belt():
    """The cue asks 4-4-4-4 throughout; from 16 s to 32 s the person has lost the count and
    breathes in and out every 4 s with no holds. The segmenter labels that stretch inhale,
    exhale, inhale, ... (a turn may show as a hold of a few samples) where the cue, at any
    lag, says otherwise."""
    t = np.arange(0, 80, 0.05)
    cue = (t // 4 % 4).astype(int)
    cycle = ["inhale", "top-hold", "exhale", "bottom-hold"]
    edges = (
        [0.0, 4.0, 8.0, 12.0] + [16.0 + 2 * k for k in range(8)] + [32.0 + 4 * k for k in range(13)]
    )
    phases = cycle + ["inhale", "exhale"] * 4 + (cycle * 4)[:12]
    level = {"inhale": (1, 6), "top-hold": (6, 6), "exhale": (6, 1), "bottom-hold": (1, 1)}
    force = np.ones_like(t)
    for (a, b), phase in zip(itertools.pairwise(edges), phases, strict=False):
        inside = (t >= a) & (t < b)
        lo, hi = level[phase]
        force[inside] = lo + (hi - lo) * (0.5 - 0.5 * np.cos(np.pi * (t[inside] - a) / (b - a)))
    force += np.random.default_rng(1).normal(0, 0.05, len(t))
    regions = segment(t, force, cue)
    stretch = [r.label for r in regions if r.end_s > 16.5 and r.start_s < 31.5]
    moves = [label for label in stretch if label in ("inhale", "exhale")]
    assert moves == ["inhale", "exhale"] * 4, [(r.label, round(r.start_s, 2)) for r in regions]
    assert all(
        r.duration_s < 0.5 for r in regions if r.label.endswith("hold") and 17 < r.start_s < 31
    )
    truth = discretise(
        t, [Region(a, b, p) for (a, b), p in zip(itertools.pairwise(edges), phases, strict=False)]
    )
    mine = agreement(truth, discretise(t, regions))
    best_cue = max(agreement(truth, shifted(cue, k)) for k in range(-20, 41))
    assert mine > 0.93 and mine > best_cue + 0.08, (mine, best_cue)
