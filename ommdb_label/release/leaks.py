"""What must never be in a public release's text, whatever the lab's data folder holds: an
e-mail address (but the maintainers' contact the card names), a phone number, and in
participants.tsv any value that is not one the build writes (docs/dataset-format.md)."""

from __future__ import annotations

import re

from ommdb_collect.log.participants import AGES, GENDERS
from ommdb_label.release.pseudonyms import age_band

EMAIL = re.compile(r"[A-Za-z0-9._%+-]+@[A-Za-z0-9-]+(?:\.[A-Za-z0-9-]+)*\.[A-Za-z]{2,}")
# A phone number as people write one: international (+44 20 7946 0958, +4915112345678), with
# an area code in brackets ((415) 555-0199), one separator used throughout (415-555-0199,
# 415.555.0199), or a national trunk prefix (07700 900123). Not space-separated numbers
# (grant numbers, "2021 2022 2023"), dates or counts.
PHONE = re.compile(
    r"(?<![\w+])(?:"
    r"\+\d{1,3}(?:[ .-]?\d{1,4}){2,6}"
    r"|\(\d{2,5}\) ?\d{3,4}[ .-]?\d{4}"
    r"|\d{3}([.-])\d{3}\1\d{4}"
    r"|0\d{3,4} \d{6}"
    r")(?![\w-])"
)
CONTACT = re.compile(r"Contact: ([^\n]*)")
PSEUDONYM = re.compile(r"P[0-9a-f]{8}")
PARTICIPANTS_HEADER = "participant\tage_band\tgender"
AGE_BANDS = {age_band(a) for a in AGES} | {"unknown"}


def contact_emails(card: str) -> set[str]:
    """The addresses the card publishes on purpose: its `Contact:` line."""
    return {e for line in CONTACT.findall(card) for e in EMAIL.findall(line)}


def leaks(text: str, allowed_emails: set[str]) -> list[str]:
    """What in `text` reads as a person's contact: 'an e-mail address', 'a phone number'."""
    found = []
    if any(e not in allowed_emails for e in EMAIL.findall(text)):
        found.append("an e-mail address")
    if any(sum(c.isdigit() for c in m.group(0)) >= 9 for m in PHONE.finditer(text)):
        found.append("a phone number")
    return found


def participants_problems(text: str) -> list[str]:
    """participants.tsv holds only pseudonyms, age bands and vocabulary words."""
    lines = text.splitlines()
    if not lines or lines[0] != PARTICIPANTS_HEADER:
        return [f"participants.tsv: the header is not {PARTICIPANTS_HEADER!r}"]
    for number, line in enumerate(lines[1:], start=2):
        values = line.split("\t")
        if (
            len(values) != 3
            or not PSEUDONYM.fullmatch(values[0])
            or values[1] not in AGE_BANDS
            or values[2] not in GENDERS
        ):
            return [
                f"participants.tsv:{number}: a value that is not a pseudonym, an age band or "
                f"one of {', '.join(GENDERS)}"
            ]
    return []
