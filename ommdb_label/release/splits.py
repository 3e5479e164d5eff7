"""Cross-validation splits of the release (paper 4.4).

- `participant_folds`: 5 participant-disjoint folds, each with similar numbers of sessions of
  every condition (Table 1), by a greedy balance over participants in a seeded order.
- `condition_folds`: one fold per condition with all participants, each split into 70% train,
  10% validation and 20% test sessions."""

from __future__ import annotations

from collections import Counter, defaultdict
from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class SessionRow:
    session: str
    participant: str  # the pseudonym
    condition: str


def participant_folds(rows: list[SessionRow], k: int = 5, seed: int = 0) -> dict[str, int]:
    """participant -> fold (0..k-1); folds are disjoint by construction."""
    by_person: dict[str, Counter] = defaultdict(Counter)
    for r in rows:
        by_person[r.participant][r.condition] += 1
    people = sorted(by_person)
    order = np.random.default_rng(seed).permutation(len(people))
    conditions = sorted({r.condition for r in rows})
    load = np.zeros((k, len(conditions)))
    people_in = np.zeros(k)
    assignment: dict[str, int] = {}
    # most sessions first, so the large contributions are spread before the small ones
    for i in sorted(order, key=lambda i: -sum(by_person[people[i]].values())):
        person = people[i]
        counts = np.array([by_person[person][c] for c in conditions])
        cost = [
            np.ptp(load + np.eye(k)[f][:, None] * counts, axis=0).sum() + people_in[f] * 1e-3
            for f in range(k)
        ]
        fold = int(np.argmin(cost))
        assignment[person] = fold
        load[fold] += counts
        people_in[fold] += 1
    return assignment


def condition_folds(
    rows: list[SessionRow], seed: int = 0, shares: tuple[float, float] = (0.2, 0.1)
) -> dict[str, str]:
    """session -> 'train' | 'validation' | 'test' within its condition's fold."""
    test_share, val_share = shares
    out: dict[str, str] = {}
    rng = np.random.default_rng(seed)
    by_condition: dict[str, list[str]] = defaultdict(list)
    for r in rows:
        by_condition[r.condition].append(r.session)
    for condition in sorted(by_condition):
        sessions = sorted(by_condition[condition])
        shuffled = [sessions[i] for i in rng.permutation(len(sessions))]
        n_test = round(test_share * len(sessions))
        n_val = round(val_share * len(sessions))
        for j, s in enumerate(shuffled):
            out[s] = "test" if j < n_test else "validation" if j < n_test + n_val else "train"
    return out
