"""`DATA/participants.tsv`, kept by the operator (DESIGN.md 8): participant, age, gender,
video_consent. Read by the release build and by `collect status` (who has no consent row).

Age and gender reach the public release, so neither is free text: an age is a whole number of
years from 18 to 120, and a gender is one word of a closed vocabulary (docs/dataset-format.md);
anything else is refused with the row and the fix."""

from __future__ import annotations

import csv
import re
from dataclasses import dataclass
from pathlib import Path

from ommdb_collect.log.errors import LogError
from ommdb_collect.log.regular_files import read_regular

PARTICIPANTS_FILE = "participants.tsv"
MAX_BYTES = 1 << 20  # a few thousand participants take some 50 KB
AGES = range(18, 121)  # adults only: the study recruited 18-28 year olds (paper 3.3)
GENDERS = ("female", "male", "non-binary", "other", "undisclosed")
# what an operator may also type, and the vocabulary word it stands for
GENDER_ALIASES = {
    "f": "female",
    "woman": "female",
    "m": "male",
    "man": "male",
    "nonbinary": "non-binary",
    "nb": "non-binary",
    "": "undisclosed",
    "prefer not to say": "undisclosed",
}


class ParticipantsError(LogError):
    """A participants.tsv that cannot be used; one line naming the file, row and fix."""


@dataclass(frozen=True)
class Participant:
    participant: str
    age: int | None
    gender: str
    video_consent: bool


def read_participants(path: Path) -> dict[str, Participant]:
    rows, columns = _rows(path)
    out = {}
    for i, row in enumerate(rows, start=2):
        if None in row or None in row.values():
            raise ParticipantsError(f"{path}:{i}: want {columns} tab-separated values in each row")
        pid = row["participant"].strip()
        if pid in out:
            raise ParticipantsError(
                f"{path}:{i}: participant {pid!r} is listed twice; keep one row"
            )
        if not pid:
            raise ParticipantsError(f"{path}:{i}: no participant id")
        out[pid] = Participant(
            pid, _age(path, i, row["age"]), _gender(path, i, row["gender"]), _consent(path, i, row)
        )
    return out


def _rows(path: Path) -> tuple[list[dict[str, str]], int]:
    try:
        text = read_regular(path, MAX_BYTES).decode("utf-8-sig")
    except OSError as e:
        raise ParticipantsError(
            f"{path}: cannot read ({e.strerror}); the operator keeps it in the data folder"
        ) from e
    except UnicodeDecodeError as e:
        raise ParticipantsError(f"{path}: not UTF-8 text (byte {e.start}); save it as UTF-8") from e
    reader = csv.DictReader(text.splitlines(), delimiter="\t")
    rows = list(reader)
    need = {"participant", "age", "gender", "video_consent"}
    if not rows or not need <= set(reader.fieldnames or ()):
        raise ParticipantsError(f"{path}: want tab-separated columns {', '.join(sorted(need))}")
    return rows, len(reader.fieldnames or ())


def _age(path: Path, row: int, text: str) -> int | None:
    age = text.strip()
    if not age:
        return None
    if not re.fullmatch(r"[0-9]{1,3}", age) or int(age) not in AGES:
        raise ParticipantsError(
            f"{path}:{row}: age {age[:20]!r}; want whole years from {AGES[0]} to {AGES[-1]}, "
            "or leave it empty"
        )
    return int(age)


def _gender(path: Path, row: int, text: str) -> str:
    word = " ".join(text.split()).lower()
    word = GENDER_ALIASES.get(word, word)
    if word not in GENDERS:
        raise ParticipantsError(
            f"{path}:{row}: gender {text[:40]!r} is not in the vocabulary; use one of "
            f"{', '.join(GENDERS)} (docs/dataset-format.md)"
        )
    return word


def _consent(path: Path, row: int, values: dict[str, str]) -> bool:
    consent = values["video_consent"].strip().lower()
    if consent not in ("yes", "no", "true", "false"):
        raise ParticipantsError(
            f"{path}:{row}: video_consent {values['video_consent'][:20]!r}; use yes or no"
        )
    return consent in ("yes", "true")
