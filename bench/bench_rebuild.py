"""The incremental build at study scale, as a lab uses it: 280 sessions built once with the
cache (empty at first), one session's labels fixed, the release rebuilt from the cache, and a
clean build (`--no-cache`) of the same data beside it, whose bytes the rebuild must equal.
Each build is `label build --jobs 2` in a fresh process, and so is a `label verify` of the
clean release, which hashes every file. Then that release against the Hugging Face Hub's
limits (its repository recommendations): files, entries per folder, the largest file, and
the total size.

Sessions are made as `bench_build.py` makes them. `--rigs fake,rigs/fake-real-weight.toml`
runs the light scene and frames as heavy as the Pi camera's (issue 26), one after the other.

.venv/bin/python bench/bench_rebuild.py [--sessions 280] [--rigs R,R]
"""

from __future__ import annotations

import argparse
import hashlib
import os
import tempfile
import time
from collections import Counter
from pathlib import Path

from bench_build import (  # beside this script
    BASE_HELP,
    base_folder,
    label,
    label_build,
    prepare,
    record_base,
)

from ommdb_label.cleaning import Cleaned
from ommdb_label.label_store import session_labels, write_labels

HUB_FILES = 100_000  # per repository, recommended
HUB_FOLDER_ENTRIES = 10_000  # per folder, recommended
HUB_FILE_BYTES = 20e9  # per file, recommended (50 GB is the hard limit)
ISSUE_FILES = 2_000  # issue 26's own bound on a release's files


def timed(data: Path, out: Path, *options: str) -> tuple[float, str]:
    start = time.perf_counter()
    line = label_build(data, out, 2, *options)
    return time.perf_counter() - start, line


def timed_verify(root: Path, data: Path) -> float:
    start = time.perf_counter()
    label("verify", str(root), "--data", str(data))
    return time.perf_counter() - start


def fix_one_label(data: Path) -> str:
    """Drop the last labeled region of the first session's first annotator: a label fixed."""
    session, [labels, *_] = sorted(session_labels(data).items())[0]
    shorter = Cleaned(list(labels.regions[:-1]))
    write_labels(data, session, labels.annotator, labels.task, shorter)
    return session


def digests(root: Path) -> dict[str, str]:
    """Every file's SHA-256, read here, not taken from the release's SHA256SUMS."""
    found = {}
    for path in sorted(p for p in root.rglob("*") if p.is_file()):
        digest = hashlib.sha256()
        with path.open("rb") as f:
            for block in iter(lambda f=f: f.read(1 << 22), b""):
                digest.update(block)
        found[path.relative_to(root).as_posix()] = digest.hexdigest()
    return found


def hub_figures(root: Path) -> None:
    files = [p for p in root.rglob("*") if p.is_file()]
    sizes = [p.stat().st_size for p in files]
    per_folder = Counter(p.parent for p in root.rglob("*"))
    largest = max(files, key=lambda p: p.stat().st_size)
    print(
        f"release: {len(files)} files (issue: under {ISSUE_FILES:,}; Hub: under {HUB_FILES:,}), "
        f"at most {max(per_folder.values())} entries in a folder (Hub: under "
        f"{HUB_FOLDER_ENTRIES:,}), largest {largest.relative_to(root)} "
        f"{largest.stat().st_size / 1e6:.1f} MB (Hub: under {HUB_FILE_BYTES / 1e9:.0f} GB), "
        f"total {sum(sizes) / 1e9:.2f} GB"
    )
    for folder in ("data", "video"):
        inside = [s for p, s in zip(files, sizes, strict=True) if p.parent.name == folder]
        if inside:
            print(f"release: {folder}/: {len(inside)} files, {sum(inside) / 1e9:.2f} GB")


def one_rig(rig: str, sessions: int, root: Path, shared: Path | None) -> None:
    base = base_folder(shared, root, rig)
    record_base(base, rig)
    data, cache = root / "data", root / "cache"
    prepare(base, data, sessions)
    print(f"rig: {rig}; {sessions} sessions; label build --jobs 2, fresh processes")
    seconds, line = timed(data, root / "first", "--cache", str(cache))
    print(f"rebuild: first build, empty cache: {seconds:6.1f} s ({line})")
    session = fix_one_label(data)
    seconds, line = timed(data, root / "again", "--cache", str(cache))
    print(f"rebuild: after fixing the labels of {session}: {seconds:6.1f} s ({line})")
    clean_s, line = timed(data, root / "clean", "--no-cache")
    print(f"rebuild: clean build of the same data (baseline): {clean_s:6.1f} s ({line})")
    print(f"rebuild: {clean_s / seconds:.1f}x faster than the clean build")
    verify_s = timed_verify(root / "clean" / "ommdb-1.0.0", data)
    print(f"verify: label verify of the clean release, every file hashed: {verify_s:.1f} s")
    same = digests(root / "again" / "ommdb-1.0.0") == digests(root / "clean" / "ommdb-1.0.0")
    print(f"rebuild: the same bytes as the clean build: {'yes' if same else 'NO'}")
    hub_figures(root / "clean" / "ommdb-1.0.0")


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--sessions", type=int, default=280)
    parser.add_argument("--rigs", default="fake", help="the rigs whose scenes are recorded")
    parser.add_argument("--base", type=Path, help=BASE_HELP)
    args = parser.parse_args()
    for rig in args.rigs.split(","):
        with tempfile.TemporaryDirectory() as tmp:
            one_rig(rig, args.sessions, Path(tmp), args.base)
    print(f"machine: {os.cpu_count()} cores")


if __name__ == "__main__":
    main()
