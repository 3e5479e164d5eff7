"""A participant's sessions in a counterbalanced order, and what is done of them.

The order is a balanced Latin square (Williams 1949) over the planned sessions: 12 by
default (4 conditions x 3 cadences), or the sessions of a subset of conditions. The study ran
in two phases, not-breathing first, 6 sessions each. Across as many participants as there
are sessions, each session takes every position once and follows every other session
directly once. An odd number of sessions needs twice as many participants: the square and its
mirror. Which session is which symbol comes from the study's seed (`DATA/study.toml`, made
once). The next participant of a condition set takes the next row. A plan is written to
`DATA/plans/` when first made, and from then on it is read, never remade: stable once
printed.
"""

from __future__ import annotations

import json
import secrets
import tomllib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ommdb_collect.errors import UsageError
from ommdb_collect.log.errors import LogError
from ommdb_collect.log.layout import SessionId, log_name, raw_dir
from ommdb_collect.log.private_files import create_private
from ommdb_collect.log.reader import SessionLog
from ommdb_collect.log.regular_files import read_regular
from protocols.cadence import CADENCE_NAMES
from protocols.conditions import CONDITIONS

STUDY_FILE = "study.toml"


def balanced_latin_square(n: int) -> list[list[int]]:
    """Rows of a Williams design over 0..n-1: n rows for even n, 2n for odd n."""
    first, low, high = [0], 1, n - 1
    while len(first) < n:
        first.append(low)
        low += 1
        if len(first) < n:
            first.append(high)
            high -= 1
    rows = [[(v + r) % n for v in first] for r in range(n)]
    return rows if n % 2 == 0 else rows + [row[::-1] for row in rows]


def study_seed(data_dir: Path) -> int:
    """The study's seed: read from DATA/study.toml, or made (at random) and written there."""
    path = data_dir / STUDY_FILE
    if path.exists():
        try:
            return int(tomllib.loads(path.read_text())["seed"])
        except (OSError, ValueError, KeyError, tomllib.TOMLDecodeError) as e:
            raise LogError(f"{path}: want `seed = <number>` ({e}); restore it from a backup") from e
    seed = secrets.randbelow(2**31)
    data_dir.mkdir(parents=True, exist_ok=True)
    with create_private(path) as f:
        f.write(
            f"# the study's seed: session orders follow from it; never change it\nseed = {seed}\n"
        )
    return seed


@dataclass(frozen=True)
class Plan:
    participant: str
    conditions: tuple[str, ...]
    row: int
    sessions: tuple[SessionId, ...]  # in the order to run them (take 1)


def parse_conditions(text: str | None) -> tuple[str, ...]:
    """`--conditions a,b` in the study's order; all four when not given."""
    if not text:
        return tuple(CONDITIONS)
    names = [c.strip() for c in text.split(",") if c.strip()]
    unknown = [c for c in names if c not in CONDITIONS]
    if unknown or not names:
        raise UsageError(
            f"unknown condition {unknown[0] if unknown else text!r} in --conditions; "
            f"valid: {', '.join(CONDITIONS)}"
        )
    return tuple(c for c in CONDITIONS if c in names)


def _set_name(conditions: tuple[str, ...]) -> str:
    return "all" if conditions == tuple(CONDITIONS) else "+".join(conditions)


PLAN_MAX_BYTES = 64 << 10


def read_plan(path: Path) -> tuple[int, tuple[SessionId, ...]]:
    """A saved plan's row of the square and its sessions, in order; one line if it is damaged."""
    try:
        saved = json.loads(read_regular(path, PLAN_MAX_BYTES))
        row, sessions = saved["row"], tuple(SessionId.parse(s) for s in saved["sessions"])
        if not isinstance(row, int):
            raise TypeError("row is not a number")
    except (OSError, ValueError, KeyError, TypeError, LogError) as e:
        reason = e.strerror if isinstance(e, OSError) else f"{type(e).__name__}: {e}"
        raise LogError(
            f"{path}: not a saved plan ({str(reason)[:200]}); restore it from a backup, or move "
            "it away to plan again"
        ) from e
    return row, sessions


def plan_for(data_dir: Path, participant: str, conditions: tuple[str, ...]) -> Plan:
    """The participant's plan for these conditions: read if it exists, else made and kept."""
    folder = data_dir / "plans"
    path = folder / f"{participant}.{_set_name(conditions)}.json"
    if path.exists():
        row, sessions = read_plan(path)
        return Plan(participant, conditions, row, sessions)
    planned = [SessionId(participant, c, k) for c in conditions for k in CADENCE_NAMES]
    rows = balanced_latin_square(len(planned))
    taken = len(list(folder.glob(f"*.{_set_name(conditions)}.json"))) if folder.exists() else 0
    row = taken % len(rows)
    rng = np.random.default_rng(
        [study_seed(data_dir), len(planned), *map(ord, _set_name(conditions))]
    )
    symbol = rng.permutation(len(planned))  # which session each symbol of the square is
    order = tuple(planned[symbol[v]] for v in rows[row])
    folder.mkdir(parents=True, exist_ok=True)
    text = json.dumps({"row": row, "sessions": [str(s) for s in order]}, indent=1) + "\n"
    with create_private(path) as f:
        f.write(text)
    return Plan(participant, conditions, row, order)


@dataclass(frozen=True)
class Take:
    path: Path
    completed: bool
    usable: bool | None  # the verdict, None when the log has none
    on_cue_share: float | None = None  # how much of it the participant followed the cue


@dataclass(frozen=True)
class PlannedSession:
    session: SessionId
    takes: tuple[Take, ...]

    @property
    def state(self) -> str:
        """pending, incomplete, done, retaken (done after more than one take), or retake
        advised (the last complete take's verdict)."""
        if not self.takes:
            return "pending"
        complete = [t for t in self.takes if t.completed]
        if not complete:
            return "incomplete"
        if complete[-1].usable is False:
            return "retake advised"
        return "retaken" if len(self.takes) > 1 else "done"

    @property
    def finished(self) -> bool:
        return self.state in ("done", "retaken")


def takes_of(data_dir: Path, session: SessionId) -> tuple[Take, ...]:
    """Every take of a session on this host, in order, with how it ended."""
    folder = raw_dir(data_dir, session.participant)
    takes = []
    take = 1
    while True:
        path = folder / log_name(
            SessionId(session.participant, session.condition, session.cadence, take)
        )
        if not path.exists():
            break
        try:
            with SessionLog(path) as log:
                meta = log.metadata
            completed = bool(meta and meta.completed)
            verdict = (meta.verdict if meta else None) or {}
            usable = verdict.get("usable")
            share = verdict.get("measures", {}).get("on_cue_share")
        except LogError:
            completed, usable, share = False, None, None  # cut off: `collect recover` it
        takes.append(Take(path, completed, usable, share))
        take += 1
    return tuple(takes)


def plan_status(data_dir: Path, plan: Plan) -> list[PlannedSession]:
    return [PlannedSession(s, takes_of(data_dir, s)) for s in plan.sessions]


def next_session(status: list[PlannedSession]) -> PlannedSession | None:
    """The first planned session not yet finished, in plan order; None when all are."""
    return next((p for p in status if not p.finished), None)
