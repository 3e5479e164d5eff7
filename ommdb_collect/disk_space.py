"""Free disk space before and during a session (DESIGN.md 11).

Before: the space a session needs, from each sensor's rate and bytes per sample over the
session's length, plus a margin, against what the data folder's filesystem has free. During:
the recorder asks on every flush, and stops the session cleanly once free space falls below
the margin, before a write can fail."""

from __future__ import annotations

import shutil
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from devices.base import SensorDevice
from ommdb_collect.errors import SessionError

MB = 1_000_000
BYTES_PER_SAMPLE = 400  # a JSON reading with its MCAP record and index; cameras say their own
HEADROOM = 1.25  # on top of the estimate: compression varies with the picture
MARGIN_BYTES = 5 * MB  # what must stay free: the end record, the index, the summary


def free_bytes(path: Path) -> int:
    """Free space on the filesystem that holds `path`, or would hold it once created."""
    probe = Path(path).absolute()
    while not probe.exists():
        probe = probe.parent
    return shutil.disk_usage(probe).free


def needed_bytes(sensors: Sequence[SensorDevice], seconds: float) -> int:
    per_second = sum(
        d.nominal_rate_hz * getattr(d, "bytes_per_sample", BYTES_PER_SAMPLE) for d in sensors
    )
    return round(per_second * seconds * HEADROOM) + MARGIN_BYTES


def check_before(data_dir: Path, sensors: Sequence[SensorDevice], seconds: float) -> None:
    need, free = needed_bytes(sensors, seconds), free_bytes(data_dir)
    if free < need:
        raise SessionError(
            f"{data_dir}: {free / MB:.1f} MB free, a {seconds:.0f} s session needs about "
            f"{need / MB:.1f} MB; free some space or choose another --data"
        )


@dataclass(frozen=True)
class SpaceWatch:
    """What the recorder calls on every flush: None, or why the session must stop."""

    data_dir: Path
    margin_bytes: int = MARGIN_BYTES

    def __call__(self) -> str | None:
        free = free_bytes(self.data_dir)
        if free >= self.margin_bytes:
            return None
        return (
            f"disk almost full ({free / MB:.1f} MB free on {self.data_dir}, "
            f"below the {self.margin_bytes / MB:.0f} MB margin)"
        )
