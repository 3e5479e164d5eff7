"""The one rate formula: samples per second between the first and the last stamp."""

from __future__ import annotations

from ommdb_collect.log.vocabulary import NS_PER_S


def mean_rate_hz(count: int, first_ns: int | None, last_ns: int | None) -> float:
    """(count - 1) intervals over the span; 0 with fewer than two samples or no span."""
    if count < 2 or first_ns is None or last_ns is None or last_ns <= first_ns:
        return 0.0
    return (count - 1) * NS_PER_S / (last_ns - first_ns)
