"""Clock synchronisation checks with chrony (DESIGN.md 4): parse `chronyc -c tracking`,
decide whether a session may start, and log tracking samples while it runs."""

from __future__ import annotations

import shutil
import subprocess
import threading
from dataclasses import dataclass

import numpy as np

from devices.base import DeviceError, DeviceInfo, NoticeBoard, Sample
from devices.clock import Clock
from devices.pacing import Ticker
from ommdb_collect.errors import ClockError

DEFAULT_MAX_OFFSET_S = 1e-3
TRACKING_RATE_HZ = 0.2
NOT_SYNCHRONISED = "Not synchronised"


@dataclass(frozen=True)
class Tracking:
    source: str  # "chronyc" or "simulated"
    reference: str
    leap_status: str
    offset_s: float
    rms_offset_s: float
    root_delay_s: float
    root_dispersion_s: float
    frequency_ppm: float

    @property
    def synchronised(self) -> bool:
        return self.leap_status != NOT_SYNCHRONISED and self.reference not in ("", "00000000")


def parse_tracking(csv_line: str) -> Tracking:
    """One line of `chronyc -c tracking` (14 comma-separated fields)."""
    parts = csv_line.strip().split(",")
    if len(parts) != 14:
        raise ClockError(
            f"unexpected `chronyc -c tracking` output ({len(parts)} fields, want 14): {csv_line!r}"
        )
    ref_id, ref_name = parts[0], parts[1]
    try:
        return Tracking(
            source="chronyc",
            reference=ref_name or ref_id,
            leap_status=parts[13],
            offset_s=float(parts[4]),
            rms_offset_s=float(parts[6]),
            root_delay_s=float(parts[10]),
            root_dispersion_s=float(parts[11]),
            frequency_ppm=float(parts[7]),
        )
    except ValueError:
        raise ClockError(f"unreadable `chronyc -c tracking` output: {csv_line!r}") from None


def read_chrony(timeout_s: float = 2.0) -> Tracking:
    exe = shutil.which("chronyc")
    if exe is None:
        raise ClockError(
            "chronyc not found; install chrony (apt install chrony), see docs/pi-setup.md"
        )
    try:
        done = subprocess.run(
            [exe, "-c", "tracking"], capture_output=True, text=True, timeout=timeout_s, check=False
        )
    except subprocess.TimeoutExpired:
        raise ClockError("chronyc -c tracking did not answer; is chronyd running?") from None
    if done.returncode != 0:
        detail = (done.stderr or done.stdout).strip().splitlines()
        raise ClockError(
            f"chronyc -c tracking failed ({detail[0] if detail else done.returncode}); "
            "start chronyd (systemctl start chrony)"
        )
    return parse_tracking(done.stdout.strip().splitlines()[-1])


def check_tracking(t: Tracking, max_offset_s: float = DEFAULT_MAX_OFFSET_S) -> str | None:
    """None when the clock is good enough for a session, else the reason it is not."""
    if not t.synchronised:
        return f"clock not synchronised (chrony leap status {t.leap_status!r})"
    if abs(t.offset_s) > max_offset_s:
        return (
            f"clock offset {t.offset_s * 1e3:+.3f} ms exceeds {max_offset_s * 1e3:g} ms "
            f"(reference {t.reference})"
        )
    return None


class ChronyTracking:
    """Tracking samples every few seconds as a recorder source."""

    name = "tracking"
    nominal_rate_hz = TRACKING_RATE_HZ

    def __init__(self, clock: Clock) -> None:
        self.clock = clock
        self.notices = NoticeBoard()
        self._ticker = Ticker(clock, TRACKING_RATE_HZ)

    def open(self) -> DeviceInfo:
        try:
            t = read_chrony()
        except ClockError as e:
            raise DeviceError(f"tracking: {e}") from e
        return DeviceInfo("chrony", t.reference)

    def read(self, stop: threading.Event) -> Sample[Tracking] | None:
        if self._ticker.wait(stop) is None:
            return None
        before = self.clock.realtime_ns()
        try:
            tracking = read_chrony()
        except ClockError as e:
            raise DeviceError(str(e)) from e
        return Sample((before + self.clock.realtime_ns()) // 2, tracking)

    def close(self) -> None:
        pass


class SimulatedTracking:
    """The fake rig's chrony: well synchronised, or not at all when asked to be."""

    name = "tracking"
    nominal_rate_hz = TRACKING_RATE_HZ

    def __init__(self, clock: Clock, seed: int = 0, synchronised: bool = True) -> None:
        self.clock = clock
        self.notices = NoticeBoard()
        self.synchronised = synchronised
        self._ticker = Ticker(clock, TRACKING_RATE_HZ)
        self._rng = np.random.default_rng(seed)

    def open(self) -> DeviceInfo:
        return DeviceInfo("simulated chrony", "FAKE")

    def sample(self) -> Tracking:
        if not self.synchronised:
            return Tracking("simulated", "", NOT_SYNCHRONISED, 0.0, 0.0, 1.0, 1.0, 0.0)
        return Tracking(
            source="simulated",
            reference="fake-laptop.local",
            leap_status="Normal",
            offset_s=float(self._rng.normal(0, 4e-5)),
            rms_offset_s=5e-5,
            root_delay_s=3e-4,
            root_dispersion_s=2e-4,
            frequency_ppm=-3.2,
        )

    def read(self, stop: threading.Event) -> Sample[Tracking] | None:
        if self._ticker.wait(stop) is None:
            return None
        return Sample(self.clock.realtime_ns(), self.sample())

    def close(self) -> None:
        pass
