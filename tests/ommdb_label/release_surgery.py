"""Changing a built release as a builder with a bug would: its SHA256SUMS kept in step, so a
test's planted fault reaches verify's content checks."""

from __future__ import annotations

import hashlib


def resum(root, also: tuple[str, ...] = ()) -> None:
    """SHA256SUMS brought up to date with the files it lists, as a builder with a bug would
    write it, so the planted fault reaches the content checks (which read only files whose
    checksum is right); a listed file that is gone is dropped from it, and the files `also`
    names are added."""
    sums = root / "SHA256SUMS"
    names = [line.split("  ", 1)[1] for line in sums.read_text().splitlines()] + list(also)
    sums.write_text(
        "".join(
            f"{hashlib.sha256((root / n).read_bytes()).hexdigest()}  {n}\n"
            for n in names
            if (root / n).is_file()
        )
    )
