"""`collect status`: the whole study at a glance, from the data folder alone. Per participant:
sessions recorded, usable, incomplete and retaken, and how many are labeled once or twice.
Totals per condition and cadence against the plans. And what would keep a session out of
the next release: no labels, no row in participants.tsv, an unsynchronised clock."""

from __future__ import annotations

from collections import Counter
from dataclasses import asdict, dataclass, field
from pathlib import Path

from ommdb_collect.log.errors import LogError
from ommdb_collect.log.layout import SessionId, list_sessions
from ommdb_collect.log.participants import PARTICIPANTS_FILE, read_participants
from ommdb_collect.log.reader import SessionLog, damage
from ommdb_collect.log.vocabulary import EXTENSION_CONDITIONS
from ommdb_collect.plan import Take, read_plan, takes_of


@dataclass
class ParticipantRow:
    participant: str
    recorded: int = 0  # sessions with a complete take
    usable: int = 0  # ... whose last complete take's verdict is usable (or has none)
    incomplete: int = 0  # sessions with takes but none complete
    retaken: int = 0  # sessions with more than one take
    labeled: int = 0
    double_labeled: int = 0
    on_cue_share: float | None = None  # mean over their usable sessions' verdicts


@dataclass
class StudyStatus:
    participants: list[ParticipantRow] = field(default_factory=list)
    per_condition_cadence: dict[str, dict[str, int]] = field(default_factory=dict)
    missing_from_release: list[str] = field(default_factory=list)
    extension_sessions: list[str] = field(default_factory=list)  # companion: not the study's

    def as_dict(self) -> dict:
        return asdict(self)


def _annotators(data_dir: Path, session: SessionId) -> int:
    folder = data_dir / "labels" / str(session)
    return len(list(folder.glob("*.json"))) if folder.is_dir() else 0


def study_status(data_dir: Path) -> StudyStatus:
    status = StudyStatus()
    consent = _participants(data_dir)
    base_sessions = sorted(
        {SessionId(s.participant, s.condition, s.cadence) for s in list_sessions(data_dir)},
        key=str,
    )
    rows: dict[str, ParticipantRow] = {}
    shares: dict[str, list[float]] = {}
    recorded: Counter[str] = Counter()
    for base in base_sessions:
        if base.condition in EXTENSION_CONDITIONS:
            status.extension_sessions.append(str(base))
            continue
        row = rows.setdefault(base.participant, ParticipantRow(base.participant))
        takes = takes_of(data_dir, base)
        complete = [t for t in takes if t.completed]
        row.retaken += len(takes) > 1
        if not complete:
            row.incomplete += 1
            continue
        if not _tally(data_dir, complete[-1], row, status.missing_from_release):
            continue
        recorded[f"{base.condition} {base.cadence}"] += 1
        if complete[-1].on_cue_share is not None:
            shares.setdefault(base.participant, []).append(complete[-1].on_cue_share)
    if consent is None and rows:
        status.missing_from_release.append(f"{data_dir / PARTICIPANTS_FILE}: missing")
    for participant in sorted(rows):
        if consent is not None and participant not in consent:
            status.missing_from_release.append(
                f"participant {participant}: no row in {PARTICIPANTS_FILE}"
            )
    for participant, values in shares.items():
        rows[participant].on_cue_share = round(sum(values) / len(values), 3)
    status.participants = [rows[p] for p in sorted(rows)]
    planned = _planned(data_dir)
    for key in sorted(set(planned) | set(recorded)):
        status.per_condition_cadence[key] = {"recorded": recorded[key], "planned": planned[key]}
    return status


def _tally(data_dir: Path, take: Take, row: ParticipantRow, missing: list[str]) -> bool:
    """Count the take a release would use into its participant's row, and say what would keep
    it out; False when its log is damaged, so it is not counted as recorded."""
    kept = SessionId.parse(take.path.stem)
    broken = damage(take.path)
    if broken is not None:
        row.incomplete += 1
        missing.append(f"{kept}: damaged log ({broken})")
        return False
    row.recorded += 1
    row.usable += take.usable is not False
    labels = _annotators(data_dir, kept)
    row.labeled += labels >= 1
    row.double_labeled += labels >= 2
    if labels == 0:
        missing.append(f"{kept}: no labels")
    if not _synchronised(take.path):
        missing.append(f"{kept}: recorded with an unsynchronised clock")
    return True


def _participants(data_dir: Path) -> set[str] | None:
    path = data_dir / PARTICIPANTS_FILE
    return set(read_participants(path)) if path.exists() else None


def _synchronised(path: Path) -> bool:
    try:
        with SessionLog(path) as log:
            meta = log.metadata
    except LogError:
        return False
    return bool(meta and meta.clock_synchronised)


def _planned(data_dir: Path) -> Counter[str]:
    planned: Counter[str] = Counter()
    for path in sorted((data_dir / "plans").glob("*.json")):
        for s in read_plan(path)[1]:
            planned[f"{s.condition} {s.cadence}"] += 1
    return planned
