"""The release's inputs besides logs and labels (DESIGN.md 8): `release.toml` (title, authors,
license, ethics approval, citation, contact) and the pseudonym key, which never enters the
release. `participants.tsv` is read by `ommdb_collect.log.participants`, which the operator's
status view shares."""

from __future__ import annotations

import os
import tomllib
from dataclasses import MISSING, dataclass, fields
from pathlib import Path

from ommdb_label.errors import InputError
from ommdb_label.release.pseudonyms import KEY_MIN_LENGTH

KEY_ENV = "OMMDB_PSEUDONYM_KEY"


@dataclass(frozen=True)
class ReleaseInfo:
    """`release.toml`: who made the release and on what terms (docs/dataset-format.md)."""

    title: str
    version_note: str
    authors: tuple[str, ...]
    license: str
    ethics_approval: str
    citation: str
    contact: str
    primary_annotators: tuple[str, ...] = ()  # whose labels lead, in this order
    license_text: str | None = None  # the LICENSE file's text; else the license's name
    license_link: str = "LICENSE"
    description: str | None = None  # Croissant's; else the title
    purpose: str = "To classify deep-breathing phases from a social robot's own sensors."
    funding: str = "Funding: see the citation."
    url: str = "https://example.org/ommdb"
    date_published: str = "2026-01-01"


_FIELDS = {f.name: f for f in fields(ReleaseInfo)}
REQUIRED = tuple(n for n, f in _FIELDS.items() if f.default is MISSING)
_LISTS = ("authors", "primary_annotators")


def read_release_toml(path: Path) -> ReleaseInfo:
    """The file, each key checked for its type: one line naming the key that is wrong."""
    try:
        table = tomllib.loads(path.read_text())
    except OSError as e:
        raise InputError(f"{path}: cannot read ({e.strerror}); see docs/dataset-format.md") from e
    except tomllib.TOMLDecodeError as e:
        raise InputError(f"{path}: not valid TOML ({e})") from e
    missing = [k for k in REQUIRED if k not in table]
    if missing:
        raise InputError(f"{path}: missing {', '.join(missing)}")
    unknown = sorted(set(table) - set(_FIELDS))
    if unknown:
        raise InputError(
            f"{path}: unknown key {unknown[0]!r}; valid: {', '.join(_FIELDS)} "
            "(docs/dataset-format.md)"
        )
    return ReleaseInfo(**{key: _checked(path, key, value) for key, value in table.items()})


def _checked(path: Path, key: str, value: object) -> str | tuple[str, ...]:
    if key in _LISTS:
        if isinstance(value, list) and all(isinstance(v, str) and v.strip() for v in value):
            return tuple(value)
        raise InputError(f"{path}: {key} = {value!r}; want a list of names")
    if isinstance(value, str) and value.strip():
        return value
    raise InputError(f"{path}: {key} = {value!r}; want a non-empty string")


def pseudonym_key() -> bytes:
    key = os.environ.get(KEY_ENV, "")
    if len(key) < KEY_MIN_LENGTH:
        raise InputError(
            f"set {KEY_ENV} to a secret of at least {KEY_MIN_LENGTH} characters "
            "(openssl rand -hex 32); "
            "keep it outside the release"
        )
    return key.encode()
