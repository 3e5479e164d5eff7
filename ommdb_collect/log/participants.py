"""`DATA/participants.tsv`, kept by the operator (DESIGN.md 8): participant, age, gender,
video_consent. Read by the release build and by `collect status` (who has no consent row)."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

from ommdb_collect.log.errors import LogError

PARTICIPANTS_FILE = "participants.tsv"


class ParticipantsError(LogError):
    """A participants.tsv that cannot be used; one line naming the file, row and fix."""


@dataclass(frozen=True)
class Participant:
    participant: str
    age: int | None
    gender: str
    video_consent: bool


def read_participants(path: Path) -> dict[str, Participant]:
    try:
        rows = list(csv.DictReader(path.read_text().splitlines(), delimiter="\t"))
    except OSError as e:
        raise ParticipantsError(
            f"{path}: cannot read ({e.strerror}); the operator keeps it in the data folder"
        ) from e
    need = {"participant", "age", "gender", "video_consent"}
    if not rows or not need <= set(rows[0]):
        raise ParticipantsError(f"{path}: want tab-separated columns {', '.join(sorted(need))}")
    out = {}
    for i, row in enumerate(rows, start=2):
        if None in row or None in row.values():
            raise ParticipantsError(
                f"{path}:{i}: want {len(rows[0])} tab-separated values in each row"
            )
        consent = row["video_consent"].strip().lower()
        if consent not in ("yes", "no", "true", "false"):
            raise ParticipantsError(
                f"{path}:{i}: video_consent {row['video_consent']!r}; use yes or no"
            )
        age = row["age"].strip()
        if age and not age.isdigit():
            raise ParticipantsError(f"{path}:{i}: age {age!r} is not a whole number")
        pid = row["participant"].strip()
        if pid in out:
            raise ParticipantsError(
                f"{path}:{i}: participant {pid!r} is listed twice; keep one row"
            )
        if not pid:
            raise ParticipantsError(f"{path}:{i}: no participant id")
        out[pid] = Participant(
            pid,
            int(age) if age else None,
            row["gender"].strip(),
            consent in ("yes", "true"),
        )
    return out
