"""The release's inputs besides logs and labels (DESIGN.md 8): `release.toml` (title, authors,
license, ethics approval, citation, contact) and the pseudonym key, which never enters the
release. `participants.tsv` is read by `ommdb_collect.log.participants`, which the operator's
status view shares."""

from __future__ import annotations

import os
import tomllib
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
