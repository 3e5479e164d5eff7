"""A session's belt curve on its own sample grid, with the cued phase beside it: what
annotators see in Label Studio and what labels are discretised on."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ommdb_collect.log.metadata import SessionMetadata
from ommdb_collect.log.session import Session
from ommdb_collect.log.signals import smooth

SMOOTHING_S = 0.5


@dataclass
class BeltSeries:
    session: str
    origin_ns: int  # realtime of t = 0: the start of recording on the robot
    t_s: np.ndarray
    force_n: np.ndarray
    smoothed_n: np.ndarray
    cue: np.ndarray  # phase code (index into PHASES4) cued at each sample, UNLABELED outside
    metadata: SessionMetadata

    @property
    def period_s(self) -> float:
        return float(np.median(np.diff(self.t_s))) if len(self.t_s) > 1 else 0.05


def belt_series(session: Session) -> BeltSeries:
    belt = session.stream("belt")
    t = session.seconds(belt.times_ns)
    force = belt.column("force_n")
    period = float(np.median(np.diff(t))) if len(t) > 1 else 0.05
    window = max(1, round(SMOOTHING_S / period) | 1)
    return BeltSeries(
        str(session.id),
        session.origin_ns,
        t,
        force,
        smooth(force, window),
        session.cue_timeline().at(belt.times_ns),
        session.metadata,
    )
