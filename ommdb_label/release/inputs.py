"""The release's inputs besides logs and labels (DESIGN.md 8): `participants.tsv` kept by the
operator (participant, age, gender, video_consent), `release.toml` (title, authors, license,
ethics approval, citation, contact) and the pseudonym key, which never enters the release."""

from __future__ import annotations

import csv
import os
import tomllib
from dataclasses import dataclass
from pathlib import Path

from ommdb_label.errors import InputError
from ommdb_label.release.pseudonyms import KEY_MIN_LENGTH

KEY_ENV = "OMMDB_PSEUDONYM_KEY"
REQUIRED = ("title", "version_note", "authors", "license", "ethics_approval", "citation", "contact")
TYPES: dict[str, type] = {key: str for key in REQUIRED} | {
    "authors": list,
    "primary_annotators": list,
    "license_text": str,
    "description": str,
}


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
        raise InputError(
            f"{path}: cannot read ({e.strerror}); the operator keeps it in the data folder"
        ) from e
    need = {"participant", "age", "gender", "video_consent"}
    if not rows or not need <= set(rows[0]):
        raise InputError(f"{path}: want tab-separated columns {', '.join(sorted(need))}")
    out = {}
    for i, row in enumerate(rows, start=2):
        if None in row or None in row.values():
            raise InputError(f"{path}:{i}: want {len(rows[0])} tab-separated values in each row")
        consent = row["video_consent"].strip().lower()
        if consent not in ("yes", "no", "true", "false"):
            raise InputError(f"{path}:{i}: video_consent {row['video_consent']!r}; use yes or no")
        age = row["age"].strip()
        if age and not age.isdigit():
            raise InputError(f"{path}:{i}: age {age!r} is not a whole number")
        pid = row["participant"].strip()
        if pid in out:
            raise InputError(f"{path}:{i}: participant {pid!r} is listed twice; keep one row")
        if not pid:
            raise InputError(f"{path}:{i}: no participant id")
        out[pid] = Participant(
            pid,
            int(age) if age else None,
            row["gender"].strip(),
            consent in ("yes", "true"),
        )
    return out


def read_release_toml(path: Path) -> dict:
    try:
        info = tomllib.loads(path.read_text())
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror}); see docs/dataset-format.md") from e
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML ({e})") from e
    missing = [k for k in REQUIRED if k not in info]
    if missing:
        raise InputError(f"{path}: missing {', '.join(missing)}")
    for key, want in TYPES.items():
        value = info.get(key)
        if value is None:
            continue
        ok = (
            isinstance(value, list) and all(isinstance(v, str) and v for v in value)
            if want is list
            else isinstance(value, str) and value.strip() != ""
        )
        if not ok:
            what = "a list of names" if want is list else "a non-empty string"
            raise InputError(f"{path}: {key} = {value!r}; want {what}")
    return info


def pseudonym_key() -> bytes:
    key = os.environ.get(KEY_ENV, "")
    if len(key) < KEY_MIN_LENGTH:
        raise InputError(
            f"set {KEY_ENV} to a secret of at least {KEY_MIN_LENGTH} characters "
            "(openssl rand -hex 32); "
            "keep it outside the release"
        )
    return key.encode()
