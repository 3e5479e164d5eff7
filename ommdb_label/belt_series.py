"""A session's belt curve on its own sample grid, with the cued phase beside it: what
annotators see in Label Studio and what labels are discretised on."""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ommdb_collect.log.merge import MergedSession, session_files
from ommdb_collect.log.metadata import SessionMetadata
from ommdb_collect.log.reader import LogError
from ommdb_collect.log.recover import is_recovered
from ommdb_collect.session import SESSION_RE, SessionId
from ommdb_label.phases import PHASES4, UNLABELED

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
    cues: list[dict] = field(default_factory=list)

    @property
    def period_s(self) -> float:
        return float(np.median(np.diff(self.t_s))) if len(self.t_s) > 1 else 0.05


def list_sessions(data_dir: Path) -> list[SessionId]:
    """Every session with at least one log under DATA/raw, in name order."""
    found = set()
    for path in (data_dir / "raw").glob("*/*.mcap"):
        stem = path.name.split(".")[0]
        if is_recovered(path) or not SESSION_RE.fullmatch(stem):
            continue
        found.add(SessionId.parse(stem))
    return sorted(found, key=str)


def smooth(values: np.ndarray, window: int) -> np.ndarray:
    """Centred moving average; the ends use the samples they have."""
    if window <= 1 or len(values) == 0:
        return values.astype(float)
    kernel = np.ones(window)
    total = np.convolve(values, kernel, mode="same")
    counts = np.convolve(np.ones(len(values)), kernel, mode="same")
    return total / counts


def load_belt_series(data_dir: Path, session: SessionId) -> BeltSeries:
    paths = session_files(data_dir, session)
    if not paths:
        raise LogError(f"{data_dir}: no log of session {session}")
    with MergedSession(paths) as merged:
        origin = merged.metadata[0].started_ns
        belts: dict[str, list[tuple[int, float]]] = {}
        cues: list[dict] = []
        for hm in merged.messages(["/belt/force", "/protocol/cue"]):
            m = hm.message
            if m.topic == "/protocol/cue":
                cues.append(m.data)
            else:
                belts.setdefault(hm.host, []).append((m.publish_time_ns, m.data["force_n"]))
        metadata = merged.metadata[0]
    if not belts:
        raise LogError(f"session {session}: no belt samples in {', '.join(p.name for p in paths)}")
    host = max(belts, key=lambda h: len(belts[h]))  # one belt: the host that recorded it
    stamps = np.array([s for s, _ in belts[host]], dtype=np.int64)
    force = np.array([f for _, f in belts[host]], dtype=float)
    t = (stamps - origin) / 1e9
    period = float(np.median(np.diff(t))) if len(t) > 1 else 0.05
    window = max(1, round(SMOOTHING_S / period) | 1)
    return BeltSeries(
        str(session),
        origin,
        t,
        force,
        smooth(force, window),
        cue_codes(t, cues, origin),
        metadata,
        cues,
    )


def cue_codes(t_s: np.ndarray, cues: list[dict], origin_ns: int) -> np.ndarray:
    """The phase cued at each time: the last cue heard at or before it, until the next cue (the
    last one for its planned duration)."""
    codes = np.full(len(t_s), UNLABELED, dtype=int)
    if not cues:
        return codes
    cues = sorted(cues, key=lambda c: c["actual_start_ns"])
    starts = np.array([(c["actual_start_ns"] - origin_ns) / 1e9 for c in cues])
    ends = np.append(starts[1:], starts[-1] + cues[-1]["planned_duration_s"])
    which = np.searchsorted(starts, t_s, side="right") - 1
    inside = (which >= 0) & (t_s < ends[np.clip(which, 0, None)])
    phase_codes = np.array([PHASES4.index(c["phase"]) for c in cues])
    codes[inside] = phase_codes[which[inside]]
    return codes
