"""The Vernier Go Direct respiration belt: chest force in newtons at 20 Hz.

godirect hands out values without timestamps; the real driver stamps them from their
packets' arrival times, the fake one at start + i x period (DESIGN.md 4)."""

from __future__ import annotations

import struct
import threading
from dataclasses import dataclass

from devices.arrival_clock import ArrivalClock
from devices.base import DeviceError, DeviceInfo, NoticeBoard, Sample
from devices.clock import Clock, realtime_offset_ns

PERIOD_MS = 50
RATE_HZ = 1000 / PERIOD_MS


@dataclass(frozen=True)
class BeltReading:
    force_n: float


FORCE_SENSOR = 1
LATE_AFTER_S = 0.2  # a packet this late is reported
READ_TIMEOUT_MS = 1000
RECONNECT_EVERY_S = 2.0
CLOSE_WITHIN_S = 2.0  # the recorder waits 3 s for a reader; godirect's stop can take 5 s
PERIOD_NS = PERIOD_MS * 1_000_000
BEHIND_NS = PERIOD_NS // 5  # a packet this soon after the one before was queued behind it
HOLD_AT_MOST = 40  # packets of backlog held for a fresh one to time them (2 s)
HID_QUEUE = 30  # reports hidapi's libusb backend keeps for a reader held up; older are dropped
CUT_SHORT_RUN = 20  # packets cut short in a row (1 s) that make a dropout
BLE_REFUSED = (
    "belt: BLE is not supported: godirect 1.1.4 imports bleak.discover, which current bleak no "
    "longer has, and runs asyncio.get_event_loop() in the calling thread, which fails in the "
    "recorder's worker threads; use USB (docs/decisions.md)"
)


class GoDirectBelt:
    """The Vernier Go Direct Respiration Belt (GDX-RB) through `godirect`, over USB.

    godirect's blocking `read()` appends each packet's values to the sensor's `values` list
    and gives no timestamps. The belt samples on its own clock every 50 ms, so value i is
    stamped from the packets' arrival times (`ArrivalClock`): a line fitted below
    arrival - i x period, with the belt clock's drift as its slope, which a late packet
    cannot move and a lost one moves the index past. Arrivals are taken on the monotonic
    clock, so a chrony step cannot look like a late or lost packet; a stamp becomes realtime
    as it is handed out.
    A read that times out, or that raises OSError as cython-hidapi does when the cable is
    pulled, is a dropout: the driver reopens the belt (an open can fail with OSError while
    udev applies the permissions, and is retried), starts the timing afresh and logs both.
    """

    name = "belt"
    nominal_rate_hz = RATE_HZ

    def __init__(
        self,
        clock: Clock,
        transport: str = "usb",
        device_name: str | None = None,
        library: object | None = None,
        serial: str | None = None,
    ) -> None:
        if transport == "ble":
            raise DeviceError(BLE_REFUSED)
        if transport != "usb":
            raise DeviceError(f"belt: transport must be usb, got {transport!r}")
        self.clock = clock
        self.notices = NoticeBoard()
        self.transport, self.device_name, self.serial = transport, device_name, serial
        self._library = library
        self._godirect = self._device = self._sensor = None
        self._ready: list[tuple[int, float]] = []  # (monotonic stamp ns, value), to hand out
        self._suspect: tuple[int, list[float]] | None = None  # a packet that came too late
        self._held: list[tuple[int, list[float]]] = []  # backlog waiting for a fresh packet
        self._timing = ArrivalClock(PERIOD_NS)
        self._index = 0
        self.missing = self.late = self.reconnects = self.corrupt = 0
        self._cut_run = 0  # packets cut short in a row
        self._returned_ns = 0  # when the last read returned a packet
        self._idle = threading.Event()  # set while no read is using the device
        self._idle.set()
        self._closing = False  # set by close(): a reconnect must not open the belt again
        self._queue_may_overflow = False  # the reader was away long enough for hidapi to drop

    def open(self) -> DeviceInfo:
        from devices.hardware import require

        library = self._library if self._library is not None else require("godirect", "belt")
        self._godirect = library.GoDirect(use_ble=False, use_usb=True)
        try:
            device = self._connect()
        except DeviceError:
            device = self._connect()  # udev may still be applying the permissions: once more
        return DeviceInfo(
            f"{getattr(device, 'name', 'GDX-RB')} ({self.transport.upper()})",
            str(getattr(device, "serial_number", "") or getattr(device, "id", "")),
            {"transport": self.transport, "sensor": FORCE_SENSOR, "period_ms": PERIOD_MS},
        )

    @property
    def _wanted(self) -> str:
        if self.serial is not None:
            return f"with serial number {self.serial}"
        return f"named {self.device_name}*" if self.device_name is not None else ""

    def _matches(self, device) -> bool:
        """Over USB godirect knows a device's name and serial number only once it is open
        (before, `name` is the HID product string), so a device is matched after opening."""
        if self.serial is not None:
            return str(getattr(device, "serial_number", "")) == self.serial
        if self.device_name is not None:
            return str(getattr(device, "name", "")).startswith(self.device_name)
        return True

    def _connect(self):
        try:
            found = self._godirect.list_devices()
        except OSError as e:  # hid enumeration on a bus that is changing
            raise DeviceError(f"belt: cannot list USB devices ({e})") from e
        if not found:
            raise DeviceError(
                "belt: no Go Direct belt found over USB; plug it in and check the udev rule "
                "for USB vendor 08f7 (docs/pi-setup.md)"
            )
        seen, failed = [], None
        for device in found:
            try:
                self._open_device(device)
            except DeviceError as e:
                failed = e
                continue
            if self._matches(device):
                self._start_device(device)
                return device
            seen.append(str(getattr(device, "serial_number", "") or device))
            self._device = device
            self._safe_close()
        if failed is not None:
            raise failed
        raise DeviceError(
            f"belt: no Go Direct belt {self._wanted} over USB (found {', '.join(seen)}); set "
            "[belt] serial in the rig profile to the one on the belt's label"
        )

    def _open_device(self, device) -> None:
        try:
            opened = device.open(auto_start=False)
        except OSError as e:  # hidapi's open_path before udev has applied the permissions
            raise DeviceError(
                f"belt: {device} did not open ({e}); check the udev rule for 08f7"
            ) from e
        if not opened:  # godirect may have opened the HID handle before a command failed
            self._device = device
            self._safe_close()
            raise DeviceError(f"belt: {device} did not open over USB")

    def _start_device(self, device) -> None:
        """Start the opened device; one that fails to start is closed (bounded) again."""
        try:
            sensor = self._start(device)
        except (OSError, struct.error, DeviceError) as e:  # hidapi gone, a reply cut short
            self._device = device
            self._safe_close()
            if isinstance(e, DeviceError):
                raise
            raise DeviceError(
                f"belt: {device} failed while starting ({type(e).__name__}: {e})"
            ) from e
        self._device, self._sensor = device, sensor
        self._timing.reset()
        self._index = 0
        self._held = []

    def _start(self, device):
        """The force sensor, measuring every period; godirect's own calls, which raise OSError
        (cython-hidapi) or struct.error (a reply shorter than its parser expects)."""
        device.enable_sensors([FORCE_SENSOR])
        sensors = device.get_enabled_sensors()
        if not sensors or getattr(sensors[0], "sensor_units", "N") != "N":
            raise DeviceError(f"belt: {device} has no force sensor in newtons; is it a GDX-RB?")
        if not device.start(period=PERIOD_MS):
            raise DeviceError(f"belt: {device} refused to start measuring at {PERIOD_MS} ms")
        return sensors[0]

    def read(self, stop: threading.Event) -> Sample[BeltReading] | None:
        self._idle.clear()
        try:
            return self._read(stop)
        finally:
            self._idle.set()

    def _read(self, stop: threading.Event) -> Sample[BeltReading] | None:
        while not self._ready:
            if stop.is_set():
                self._flush()  # the last packets: no next one will say more of them
                if not self._ready:
                    return None
                break
            packet = self._receive(stop)
            if packet is None:
                return None
            self._place(*packet)
        taken_ns, value = self._ready.pop(0)
        realtime_ns = taken_ns + realtime_offset_ns(self.clock)
        return Sample(realtime_ns, BeltReading(round(float(value), 4)))

    def _receive(self, stop: threading.Event) -> tuple[int, list[float], bool] | None:
        """The next packet: (arrival, values, fresh); None once stopped. `fresh`: the read
        blocked until the packet came, so it left the belt just now; a packet that was
        already waiting (this thread was slow) says nothing of when it was sent."""
        while True:
            asked = self.clock.monotonic_ns()
            if asked - self._returned_ns >= (HID_QUEUE - 1) * PERIOD_NS:  # away long enough
                self._queue_may_overflow = True  # for hidapi to have dropped reports
            try:
                got = self._device.read(timeout=READ_TIMEOUT_MS)
                why = f"no data for {READ_TIMEOUT_MS} ms"
            except OSError as e:  # cython-hidapi: the device is gone (a pulled cable)
                got, why = False, f"USB read failed ({e})"
            except struct.error as e:  # godirect's parser, on a packet cut short
                if stop.is_set():
                    return None
                if self._cut_short(e):
                    continue  # the next packet's time tells how many samples were lost
                got, why = False, f"{CUT_SHORT_RUN} packets in a row cut short"
            if not got:
                self._flush()  # stamped on the old timing, before the reconnect resets it
                if not self._reconnect(stop, why):
                    return None
                if self._ready:
                    return self.clock.monotonic_ns(), [], False
                continue
            self._cut_run = 0
            arrival = self._returned_ns = self.clock.monotonic_ns()
            fresh = self.clock.monotonic_ns() - asked >= PERIOD_NS // 2
            values = list(self._sensor.values)
            self._sensor.clear()
            return arrival, values, fresh

    def _cut_short(self, e: struct.error) -> bool:
        """Count a packet cut short; False once `CUT_SHORT_RUN` have come in a row (a link
        that garbles every packet is a dropout)."""
        self._sensor.clear()  # what godirect unpacked before the cut: of unknown indices
        self.corrupt += 1
        self._cut_run += 1
        self.notices.tally("corrupt", f"{{count}} packet(s) cut short ({e}); counted as lost")
        return self._cut_run < CUT_SHORT_RUN

    def _place(self, arrival_ns: int, values: list[float], fresh: bool) -> None:
        """Give a packet's values their sample indices. A fresh packet a period or more later
        than predicted waits for the next one: if that one comes right behind it (within
        `BEHIND_NS`, so it was queued), the first was only late; if it comes about a period
        later, samples were lost in between. Latency jitter under a period less `BEHIND_NS`
        (40 ms at 20 Hz) keeps the two apart.
        A backlog (packets already waiting when read) is held for the next fresh packet to
        time it: before the timing is anchored, and after this thread was away long enough
        for hidapi to have dropped the oldest reports, so that the loss falls before the
        backlog, where hidapi made it, not after it."""
        if self._suspect is not None:  # queued behind it means it was only late
            self._settle(lost=arrival_ns - self._suspect[0] >= BEHIND_NS)
        if not values:
            return
        backlog = not self._timing.anchored or self._queue_may_overflow
        if not fresh and backlog and len(self._held) < HOLD_AT_MOST:
            self._held.append((arrival_ns, values))  # a backlog says nothing of send times
            return
        if fresh:
            self._queue_may_overflow = False
        last = self._next_index + len(values) - 1
        if fresh and self._timing.anchored and self._timing.lag_ns(arrival_ns, last) >= PERIOD_NS:
            self._suspect = (arrival_ns, values)
            return
        self._accept(arrival_ns, values)

    @property
    def _next_index(self) -> int:
        """The index the next packet's first value gets: after the backlog held for it."""
        return self._index + sum(len(vs) for _, vs in self._held)

    def _flush(self) -> None:
        """Stamp what is still held or suspect, when no next packet will come to judge it:
        a suspect is taken as late (nothing is known to be lost), a backlog is timed by its
        own last packet."""
        if self._suspect is not None:
            self._settle(lost=False)
        if self._held:
            arrival_ns, values = self._held.pop()
            self._accept(arrival_ns, values)

    def _settle(self, lost: bool) -> None:
        arrival_ns, values = self._suspect
        self._suspect = None
        lag_ns = self._timing.lag_ns(arrival_ns, self._next_index + len(values) - 1)
        if lost:
            missed = lag_ns // PERIOD_NS
            self._index += missed  # before the backlog: hidapi drops a full queue's oldest
            self.missing += missed
            where = (
                f"while the reader was held up (hidapi keeps the newest {HID_QUEUE} reports)"
                if self._held
                else "in transit"
            )
            self.notices.post(
                "missing", f"{missed} samples lost {where}; stamps re-anchored", lost=missed
            )
        self._accept(arrival_ns, values)

    def _accept(self, arrival_ns: int, values: list[float]) -> None:
        """Index and stamp a packet's values (and the backlog held before it) now, on the
        timing as it stands: a later reconnect resets the timing, never these stamps."""
        held = [v for _, vs in self._held for v in vs]  # the backlog comes first
        self._held = []
        first = self._index
        self._index += len(held)
        last = self._index + len(values) - 1
        lag_ns = self._timing.lag_ns(arrival_ns, last) if self._timing.anchored else 0
        if lag_ns > LATE_AFTER_S * 1e9:
            self.late += 1
            self.notices.post("late", f"packet {lag_ns / 1e6:.0f} ms late", lag_ms=lag_ns // 10**6)
        self._timing.observe(arrival_ns, last)
        self._ready += [(self._timing.stamp(first + k), v) for k, v in enumerate([*held, *values])]
        self._index += len(values)

    def _reconnect(self, stop: threading.Event, why: str) -> bool:
        self.notices.post("dropout", f"{why}; reconnecting")
        self._safe_close()
        while not stop.is_set() and not self._closing:
            try:
                self._connect()
            except DeviceError as e:
                wait = self.clock.monotonic_ns() + round(RECONNECT_EVERY_S * 1e9)
                if not self.clock.sleep_until(wait, stop):
                    return False
                self.notices.post("retry", str(e).removeprefix(f"{self.name}: "))
                continue
            if self._closing:  # the session ended while this reconnect was opening it
                self._safe_close()
                return False
            self.reconnects += 1
            self.notices.post("reconnect", "reconnected; sample times re-anchored")
            return True
        return False

    def _safe_close(self) -> None:
        """Stop and close the device, for at most `CLOSE_WITHIN_S`: godirect waits 5 s for
        each answer a vanished device never sends. What is still blocked then is left to end
        on its own thread; the handle is released when it does, or with the process."""
        device, self._device = self._device, None
        if device is None:
            return

        def shut() -> None:
            for step in (device.stop, device.close):  # close even if stop fails
                try:
                    step()
                except Exception as e:  # a vanished device can fail in many ways
                    self.notices.post("warning", f"closing: {type(e).__name__}: {e}")

        closing = self.clock.spawn(shut, "belt-close")
        if not self.clock.join(closing, CLOSE_WITHIN_S):
            self.notices.post(
                "warning",
                f"godirect's stop and close still blocked after {CLOSE_WITHIN_S:g} s; "
                "left to finish on their own",
            )

    def close(self) -> None:
        """Wait for a read in progress to leave the device (its timeout bounds it), so that
        the close cannot race it on the same HID handle, then close. A read that is
        reconnecting when the wait ends closes whatever it opens itself."""
        self._closing = True  # a reconnect in progress gives up, and closes what it opened
        if not self._idle.is_set():
            waited = self.clock.monotonic_ns() + READ_TIMEOUT_MS * 1_000_000 * 3 // 2
            self.clock.sleep_until(waited, self._idle)
            if not self._idle.is_set():
                self.notices.post("warning", "a read was still in progress when the belt closed")
        self._safe_close()
        if self._godirect is not None:
            self._godirect.quit()
