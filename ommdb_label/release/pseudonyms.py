"""Pseudonymous participant ids and age bands for the release (DESIGN.md 8).

A participant's pseudonym is an HMAC-SHA256 of their id under a secret key that the lab keeps
outside the release: the same key gives the same pseudonyms in every release version, and
without the key nobody can go back from a pseudonym to the id."""

from __future__ import annotations

import hashlib
import hmac
import math

from ommdb_label.errors import InputError

KEY_MIN_LENGTH = 32  # characters of OMMDB_PSEUDONYM_KEY, e.g. `openssl rand -hex 32`
PREFIX = "P"
HEX_CHARS = 8
AGE_BAND_YEARS = 3  # the study recruited 18-28 year olds (paper 3.3)


def pseudonym(participant: str, key: bytes) -> str:
    if len(key) < KEY_MIN_LENGTH:
        raise InputError(
            f"the pseudonym key must be at least {KEY_MIN_LENGTH} characters; "
            "make one with `openssl rand -hex 32`"
        )
    digest = hmac.new(key, participant.encode(), hashlib.sha256).hexdigest()
    return f"{PREFIX}{digest[:HEX_CHARS]}"


def age_band(age: int | float | None, width: int = AGE_BAND_YEARS, floor: int = 18) -> str:
    """'18-20', '21-23', ...; 'unknown' when not given."""
    if age is None or (isinstance(age, float) and math.isnan(age)):
        return "unknown"
    if age < floor:
        raise ValueError(f"age {age} is below the study's minimum of {floor}")
    low = floor + (int(age) - floor) // width * width
    return f"{low}-{low + width - 1}"
