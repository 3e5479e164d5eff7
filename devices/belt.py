"""The Vernier Go Direct respiration belt: chest force in newtons at 20 Hz.

godirect hands out values without timestamps, so every driver stamps sample i at
start + i x period (DESIGN.md 4)."""

from __future__ import annotations

import threading
from dataclasses import dataclass

from devices.base import DeviceError, DeviceInfo, NoticeBoard, Sample
from devices.clock import Clock

PERIOD_MS = 50
RATE_HZ = 1000 / PERIOD_MS


@dataclass(frozen=True)
class BeltReading:
    force_n: float


FORCE_SENSOR = 1
LATE_AFTER_S = 0.2  # a packet this late is reported
MISSING_AFTER_S = 0.6  # past this, samples were lost, not late: the stamps are re-anchored
READ_TIMEOUT_MS = 1000
RECONNECT_EVERY_S = 2.0


class GoDirectBelt:
    """The Vernier Go Direct Respiration Belt (GDX-RB) through `godirect`, over USB or BLE.

    godirect's blocking `read()` appends each packet's values to the sensor's `values` list
    and gives no timestamps. The belt samples on its own clock every 50 ms from `start()`, so
    value i is stamped start + i x 50 ms. A packet that `read()` had to wait for, yet whose
    values are much older than their stamps say, means packets were lost: the count is moved
    forward so later stamps stay true, and the gap is logged. A backlog that piled up while
    this thread was slow is only late. A read that times out is a dropout (BLE range, a pulled
    cable): the driver reconnects, re-anchors the start and logs both.
    """

    name = "belt"
    nominal_rate_hz = RATE_HZ

    def __init__(
        self,
        clock: Clock,
        transport: str = "usb",
        device_name: str | None = None,
        library: object | None = None,
    ) -> None:
        if transport not in ("usb", "ble"):
            raise ValueError(f"belt transport must be usb or ble, got {transport!r}")
        self.clock = clock
        self.notices = NoticeBoard()
        self.transport, self.device_name = transport, device_name
        self._library = library
        self._godirect = self._device = self._sensor = None
        self._pending: list[float] = []
        self._start_ns = 0
        self._index = 0
        self.missing = self.late = self.reconnects = 0

    def open(self) -> DeviceInfo:
        from devices.hardware import require

        library = self._library if self._library is not None else require("godirect", "belt")
        self._godirect = library.GoDirect(
            use_ble=self.transport == "ble", use_usb=self.transport == "usb"
        )
        device = self._connect()
        return DeviceInfo(
            str(getattr(device, "name", "GDX-RB")),
            str(getattr(device, "serial_number", "") or getattr(device, "id", "")),
            {"transport": self.transport, "sensor": FORCE_SENSOR, "period_ms": PERIOD_MS},
        )

    def _find(self):
        if self.device_name is None:
            return self._godirect.get_device(threshold=-100)
        for device in self._godirect.list_devices():
            if str(getattr(device, "name", "")).startswith(self.device_name):
                return device
        return None

    def _connect(self):
        device = self._find()
        what = f"Go Direct belt {self.device_name or ''}".strip()
        if device is None:
            hint = (
                "plug it in and check the udev rule for USB vendor 08f7 (docs/pi-setup.md)"
                if self.transport == "usb"
                else "switch it on and bring it within a few metres"
            )
            raise DeviceError(f"belt: no {what} found over {self.transport.upper()}; {hint}")
        if not device.open(auto_start=False):
            raise DeviceError(f"belt: {device} did not open over {self.transport.upper()}")
        device.enable_sensors([FORCE_SENSOR])
        sensors = device.get_enabled_sensors()
        if not sensors or getattr(sensors[0], "sensor_units", "N") != "N":
            device.close()
            raise DeviceError(f"belt: {device} has no force sensor in newtons; is it a GDX-RB?")
        if not device.start(period=PERIOD_MS):
            device.close()
            raise DeviceError(f"belt: {device} refused to start measuring at {PERIOD_MS} ms")
        self._device, self._sensor = device, sensors[0]
        self._start_ns = self.clock.realtime_ns()
        self._index = 0
        self._pending = []
        return device

    def read(self, stop: threading.Event) -> Sample[BeltReading] | None:
        while not self._pending:
            if stop.is_set():
                return None
            asked = self.clock.monotonic_ns()
            if not self._device.read(timeout=READ_TIMEOUT_MS):
                if not self._reconnect(stop):
                    return None
                continue
            waited_s = (self.clock.monotonic_ns() - asked) / 1e9
            self._pending = list(self._sensor.values)
            self._sensor.clear()
            self._check_arrival(len(self._pending), fresh=waited_s >= PERIOD_MS / 2000)
        value = self._pending.pop(0)
        taken = self._start_ns + self._index * PERIOD_MS * 1_000_000
        self._index += 1
        return Sample(taken, BeltReading(round(float(value), 4)))

    def _check_arrival(self, count: int, fresh: bool) -> None:
        """`fresh`: the read blocked until this packet came, so it left the belt just now. A
        packet that was already waiting (this thread was slow) is late, not a sign of loss."""
        now = self.clock.realtime_ns()
        newest = self._start_ns + (self._index + count - 1) * PERIOD_MS * 1_000_000
        lag_s = (now - newest) / 1e9
        if lag_s > MISSING_AFTER_S and fresh:
            lost = int(lag_s * 1000 // PERIOD_MS)
            self._index += lost
            self.missing += lost
            self.notices.post(
                "missing", f"about {lost} samples lost in transit; stamps re-anchored", lost=lost
            )
        elif lag_s > LATE_AFTER_S:
            self.late += 1
            self.notices.post(
                "late", f"packet {lag_s * 1000:.0f} ms late", lag_ms=round(lag_s * 1000)
            )

    def _reconnect(self, stop: threading.Event) -> bool:
        self.notices.post("dropout", f"no data for {READ_TIMEOUT_MS} ms; reconnecting")
        self._safe_close()
        while not stop.is_set():
            try:
                self._connect()
            except DeviceError as e:
                wait = self.clock.monotonic_ns() + round(RECONNECT_EVERY_S * 1e9)
                if not self.clock.sleep_until(wait, stop):
                    return False
                self.notices.post("retry", str(e))
                continue
            self.reconnects += 1
            self.notices.post("reconnect", "reconnected; sample times re-anchored")
            return True
        return False

    def _safe_close(self) -> None:
        if self._device is None:
            return
        try:
            self._device.stop()
            self._device.close()
        except Exception as e:  # a vanished BLE device can fail in many ways while closing
            self.notices.post("warning", f"closing after a dropout: {e}")
        self._device = None

    def close(self) -> None:
        self._safe_close()
        if self._godirect is not None:
            self._godirect.quit()
