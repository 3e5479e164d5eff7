"""The double-labeled share of sessions (paper 3.2.2: 10%), stratified by condition and
cadence, repeatable from a seed."""

from __future__ import annotations

import math
from collections import defaultdict

import numpy as np

from ommdb_collect.log.layout import SessionId


def pick_overlap(sessions: list[SessionId], share: float, seed: int) -> list[str]:
    """About `share` of the sessions, at least one when share > 0; each (condition, cadence)
    stratum gives its proportional part, largest remainders first, ties drawn by the seed."""
    if not sessions or share <= 0:
        return []
    strata: dict[tuple[str, str], list[str]] = defaultdict(list)
    for s in sorted(sessions, key=str):
        strata[(s.condition, s.cadence)].append(str(s))
    total = max(1, round(share * len(sessions)))
    quotas = {k: share * len(v) for k, v in strata.items()}
    counts = {k: math.floor(q) for k, q in quotas.items()}
    rng = np.random.default_rng(seed)
    keys = sorted(strata)
    tie_break = dict(zip(keys, rng.permutation(len(keys)), strict=True))  # ties drawn by seed
    by_remainder = sorted(keys, key=lambda k: (-(quotas[k] - counts[k]), tie_break[k]))
    for k in by_remainder[: max(0, total - sum(counts.values()))]:
        counts[k] += 1
    chosen = []
    for key in sorted(strata):
        members = strata[key]
        picks = rng.choice(len(members), size=min(counts[key], len(members)), replace=False)
        chosen += [members[i] for i in sorted(picks)]
    return sorted(chosen)
