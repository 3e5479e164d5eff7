"""Inter-annotator agreement on the belt's sample grid (DESIGN.md 7, paper 3.2.2): percent
matching and Cohen's kappa, for the 4 phases and the 3 classes (holds merged)."""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.session import Session, load_session
from ommdb_label.errors import LabelError
from ommdb_label.label_store import AnnotatorLabels, session_labels
from ommdb_label.phases import DEVIANCE, DEVIANT, PHASE3, PHASES3, PHASES4, UNLABELED, Region


def discretise(t_s: np.ndarray, regions: list[Region]) -> np.ndarray:
    """Phase code per sample (index into PHASES4); DEVIANT inside deviance, else UNLABELED.
    A sample belongs to the region whose [start, end) holds it; deviance wins over phases."""
    codes = np.full(len(t_s), UNLABELED, dtype=int)
    for r in sorted(regions, key=lambda r: r.label == DEVIANCE):
        inside = (t_s >= r.start_s) & (t_s < r.end_s)
        codes[inside] = DEVIANT if r.label == DEVIANCE else PHASES4.index(r.label)
    return codes


def to_three(codes: np.ndarray) -> np.ndarray:
    mapping = np.array([PHASES3.index(PHASE3[p]) for p in PHASES4])
    out = codes.copy()
    valid = codes >= 0
    out[valid] = mapping[codes[valid]]
    return out


def cohen_kappa(a: np.ndarray, b: np.ndarray, n_classes: int) -> float:
    """Kappa = (p_o - p_e) / (1 - p_e) from the confusion matrix of two raters."""
    m = confusion(a, b, n_classes).astype(float)
    n = m.sum()
    if n == 0:
        return float("nan")
    observed = np.trace(m) / n
    expected = float((m.sum(axis=1) @ m.sum(axis=0)) / (n * n))
    if expected == 1:  # both raters used one class only: kappa is undefined, as in scikit-learn
        return float("nan")
    return (observed - expected) / (1 - expected)


def confusion(a: np.ndarray, b: np.ndarray, n_classes: int) -> np.ndarray:
    m = np.zeros((n_classes, n_classes), dtype=int)
    np.add.at(m, (a, b), 1)
    return m


@dataclass
class PairAgreement:
    session: str
    annotators: tuple[str, str]
    samples: int  # compared: both labeled, neither deviance
    percent4: float
    kappa4: float
    percent3: float
    kappa3: float
    confusion4: list[list[int]]


def pair_agreement(
    session: str, names: tuple[str, str], t_s: np.ndarray, first: list[Region], second: list[Region]
) -> PairAgreement:
    a, b = discretise(t_s, first), discretise(t_s, second)
    both = (a >= 0) & (b >= 0)
    a4, b4 = a[both], b[both]
    a3, b3 = to_three(a4), to_three(b4)
    return PairAgreement(
        session,
        names,
        int(both.sum()),
        float(np.mean(a4 == b4)) if both.any() else float("nan"),
        cohen_kappa(a4, b4, 4),
        float(np.mean(a3 == b3)) if both.any() else float("nan"),
        cohen_kappa(a3, b3, 3),
        confusion(a4, b4, 4).tolist(),
    )


MEASURES = ("percent4", "kappa4", "percent3", "kappa3")


@dataclass
class StudyAgreement:
    pairs: list[PairAgreement]

    @property
    def mean(self) -> dict[str, float]:
        """Each measure averaged over sessions; sessions where it is undefined are skipped."""
        return {k: float(np.nanmean([getattr(p, k) for p in self.pairs])) for k in MEASURES}

    @property
    def confusion4(self) -> np.ndarray:
        return np.sum([p.confusion4 for p in self.pairs], axis=0)


def session_agreement(session: Session, labels: list[AnnotatorLabels]) -> PairAgreement:
    """The first two annotators of `labels` (in the order given), on the belt sample grid;
    samples either marked deviance are not compared."""
    first, second = labels[0], labels[1]
    t_s = session.seconds(session.stream("belt").times_ns)
    return pair_agreement(
        str(session.id),
        (first.annotator, second.annotator),
        t_s,
        [*first.regions, *first.deviance],
        [*second.regions, *second.deviance],
    )


def study_agreement(data_dir: Path) -> StudyAgreement:
    """Every double-labeled session of the data folder."""
    pairs = []
    for name, labels in sorted(session_labels(data_dir).items()):
        if len(labels) >= 2:
            session = load_session(data_dir, SessionId.parse(name))
            pairs.append(session_agreement(session, labels))
    if not pairs:
        raise LabelError(
            f"{data_dir}: no session has labels from two annotators; run `label import` first"
        )
    return StudyAgreement(pairs)
