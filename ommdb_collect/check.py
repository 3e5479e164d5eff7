"""`collect check`: open each device of a rig, read for a few seconds, compare measured rates
with the expected ones, and check the clock."""

from __future__ import annotations

import math
import threading
from collections import Counter
from dataclasses import dataclass

from devices.base import DeviceError, SensorDevice
from devices.clock import Clock, seconds_to_ns
from ommdb_collect.clock_sync import ClockError, check_tracking, read_chrony
from ommdb_collect.log.rates import mean_rate_hz
from ommdb_collect.rig import Rig

RATE_TOLERANCE = 0.10


@dataclass
class CheckRow:
    device: str
    ok: bool
    detail: str
    model: str = ""
    serial: str = ""
    measured_hz: float | None = None
    expected_hz: float | None = None


def check_rig(clock: Clock, rig: Rig, seconds: float, max_offset_s: float) -> list[CheckRow]:
    rows = [_check_clock(rig, max_offset_s)]
    if rig.speaker is not None:
        try:
            rows.append(CheckRow("speaker", True, rig.speaker.open()))
        except DeviceError as e:
            rows.append(CheckRow("speaker", False, str(e)))
    results: dict[str, CheckRow] = {}
    threads = [
        clock.spawn(lambda d=d: _check_device(clock, d, seconds, results), f"check-{d.name}")
        for d in rig.sensors
    ]
    for t in threads:
        clock.join(t)
    return rows + [results[d.name] for d in rig.sensors]


def _check_clock(rig: Rig, max_offset_s: float) -> CheckRow:
    try:
        tracking = rig.simulated_chrony.sample() if rig.simulated_chrony else read_chrony()
    except ClockError as e:
        if rig.requires_sync:
            return CheckRow("clock", False, str(e))
        return CheckRow("clock", True, f"{e} (the fake rig simulates tracking)")
    problem = check_tracking(tracking, math.inf if rig.serves_time else max_offset_s)
    detail = problem or (
        f"synchronised to {tracking.reference}, offset {tracking.offset_s * 1e6:+.0f} us, "
        f"rms {tracking.rms_offset_s * 1e6:.0f} us"
    )
    return CheckRow("clock", problem is None, detail, "chrony", tracking.reference)


def _check_device(clock: Clock, device: SensorDevice, seconds: float, out: dict) -> None:
    try:
        info = device.open()
    except Exception as e:  # a driver bug is a failed check too, not a crashed thread
        out[device.name] = CheckRow(
            device.name, False, _reason(e), expected_hz=device.nominal_rate_hz
        )
        return
    stop = threading.Event()
    deadline = threading.Timer(seconds + 1.0, stop.set)  # a read that never returns ends here
    deadline.start()
    stamps: list[int] = []
    end = clock.monotonic_ns() + seconds_to_ns(seconds)
    try:
        while clock.monotonic_ns() < end:
            sample = device.read(stop)
            if sample is None:
                break
            stamps.append(sample.taken_ns)
    except Exception as e:
        row = CheckRow(device.name, False, _reason(e), info.model, info.serial)
        _add_notices(row, device, len(stamps))  # what it noticed before it failed
        out[device.name] = row
        return
    finally:
        deadline.cancel()
        try:
            device.close()
        except Exception as e:
            out.setdefault(device.name, CheckRow(device.name, False, _reason(e)))
    row = _rate_row(device, info.model, info.serial, stamps, seconds)
    _add_notices(row, device, len(stamps))
    out[device.name] = row


def _add_notices(row: CheckRow, device: SensorDevice, samples: int) -> None:
    """What the driver noticed while it was read: counts of retries, samples that failed the
    IMU's redundancy check, lost packets; warnings and hardware faults in full. A fault
    fails the check: the operator must see to it before a participant sits down."""
    counts: Counter[str] = Counter()
    sentences: list[str] = []
    board = getattr(device, "notices", None)  # a test's stand-in may have none
    for notice in board.drain() if board is not None else []:
        if notice.kind in ("warning", "fault") and notice.message not in sentences:
            sentences.append(notice.message)
        counts[notice.kind] += int(notice.fields.get("count", notice.fields.get("lost", 1)))
    if getattr(device, "implausible", None) is not None:
        failed = counts.pop("implausible", 0)
        sentences.insert(0, f"redundancy check: {samples} samples kept, {failed} read again")
    tally = [f"{n} {kind}" for kind, n in counts.items() if kind not in ("warning", "fault")]
    row.detail = "; ".join(filter(None, [row.detail, *tally, *sentences]))
    row.ok = row.ok and "fault" not in counts


def _reason(e: Exception) -> str:
    return str(e) if isinstance(e, DeviceError) else f"{type(e).__name__}: {e}"


def _rate_row(device: SensorDevice, model: str, serial: str, stamps: list[int], seconds: float):
    expected = device.nominal_rate_hz
    row = CheckRow(device.name, False, "", model, serial, expected_hz=expected)
    if not stamps:
        row.detail = f"no samples in {seconds:g} s"
        return row
    if expected * seconds < 5:  # too slow to measure a rate in a short check
        row.ok, row.detail = True, f"{len(stamps)} sample(s)"
        return row
    row.measured_hz = mean_rate_hz(len(stamps), stamps[0], stamps[-1])
    error = abs(row.measured_hz - expected) / expected
    row.ok = error <= RATE_TOLERANCE
    row.detail = f"{len(stamps)} samples" + ("" if row.ok else f", rate off by {error:.0%}")
    return row
