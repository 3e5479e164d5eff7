"""The body motor that makes the robot 'breathe': a Dynamixel X-series servo in
position mode with a time-based profile, so each move lasts exactly the phase it belongs to.

Dynamixel's time-based profile (drive mode bit 2) reads Profile Velocity (112) as the move's
total time and Profile Acceleration (108) as its acceleration time, both in ms; the servo then
follows a trapezoidal velocity profile. `TimedMove` is that profile.

The bus fails in three ways a session must outlive (docs/reliability.md): a status packet lost
or corrupted (every instruction here is idempotent, so it is sent again); a hardware error,
which the servo flags with the Alert bit of every status packet and explains in Hardware Error
Status; and an adapter pulled out, after which pyserial raises and the SDK's port is left
marked busy.
"""

from __future__ import annotations

import contextlib
import threading
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

from devices.base import DeviceError, DeviceInfo, DeviceRefused, NoticeBoard, Sample
from devices.clock import NS_PER_S, Clock, seconds_to_ns
from devices.pacing import Ticker

RATE_HZ = 21.0
ACCELERATION_SHARE = 0.25  # of each move spent accelerating (and as much decelerating)


@dataclass(frozen=True)
class MotorCalibration:
    """Maps body travel (mm, 0 = rest) to servo ticks for one robot."""

    rest_ticks: int = 2048
    mm_per_tick: float = 0.0125
    max_travel_mm: float = 20.0

    def ticks(self, mm: float) -> int:
        if not -0.5 <= mm <= self.max_travel_mm + 0.5:
            raise ValueError(f"body position {mm} mm is outside 0..{self.max_travel_mm} mm")
        return self.rest_ticks + round(mm / self.mm_per_tick)

    def mm(self, ticks: float) -> float:
        return (ticks - self.rest_ticks) * self.mm_per_tick


@dataclass(frozen=True)
class MotorReading:
    position_ticks: int
    position_mm: float
    goal_ticks: int
    goal_mm: float


def profile_times_ms(duration_s: float) -> tuple[int, int]:
    """(profile velocity, profile acceleration) registers for a move of `duration_s`."""
    total = max(1, round(duration_s * 1000))
    return total, max(0, round(total * ACCELERATION_SHARE))


@dataclass(frozen=True)
class TimedMove:
    start_ns: int  # monotonic
    from_ticks: float
    to_ticks: float
    total_ms: int
    accel_ms: int

    def _shape(self, t_s: float) -> tuple[float, float]:
        """(fraction of the distance covered, acceleration in fractions per s^2) at `t_s`."""
        total, ta = self.total_ms / 1000, min(self.accel_ms / 1000, self.total_ms / 2000)
        if t_s <= 0:
            return 0.0, 0.0
        if t_s >= total:
            return 1.0, 0.0
        if ta == 0:
            return t_s / total, 0.0
        v = 1.0 / (total - ta)  # peak speed so the trapezoid covers the whole distance
        a = v / ta
        if t_s < ta:
            return 0.5 * a * t_s * t_s, a
        if t_s <= total - ta:
            return 0.5 * a * ta * ta + v * (t_s - ta), 0.0
        left = total - t_s
        return 1.0 - 0.5 * a * left * left, -a

    def position(self, monotonic_ns: int) -> float:
        share, _ = self._shape((monotonic_ns - self.start_ns) / NS_PER_S)
        return self.from_ticks + (self.to_ticks - self.from_ticks) * share

    def acceleration(self, monotonic_ns: int) -> float:
        """Ticks per s^2."""
        _, acc = self._shape((monotonic_ns - self.start_ns) / NS_PER_S)
        return (self.to_ticks - self.from_ticks) * acc


# X-series control table (protocol 2.0): address, size in bytes
FIRMWARE_VERSION = (6, 1)
DRIVE_MODE = (10, 1)
MAX_POSITION_LIMIT = (48, 4)
MIN_POSITION_LIMIT = (52, 4)
OPERATING_MODE = (11, 1)
TORQUE_ENABLE = (64, 1)
PROFILE_ACCELERATION = (108, 4)
PROFILE_VELOCITY = (112, 4)
GOAL_POSITION = (116, 4)
PRESENT_POSITION = (132, 4)
HARDWARE_ERROR_STATUS = (70, 1)
TIME_BASED_PROFILE = 0x04  # drive mode bit 2
REVERSE_MODE = 0x01  # drive mode bit 0: positive goals turn the other way
POSITION_CONTROL = 3
FIRST_TIME_BASED_FIRMWARE = 42  # older firmware ignores TIME_BASED_PROFILE
MAX_PROFILE_MS = 32737  # Profile Velocity's range in time-based mode
REBOOT_S = 0.5  # a rebooting X-series answers again after a few hundred ms
TICKS_RANGE = (0, 4095)  # one turn in position control mode

# dynamixel-sdk's results (robotis_def) for a status packet that never came or came damaged
COMM_RX_TIMEOUT, COMM_RX_CORRUPT = -3001, -3002
TRANSFER_ATTEMPTS = 3
ALERT = 0x80  # of a status packet's error byte: read Hardware Error Status
HARDWARE_ERRORS = {  # Hardware Error Status bits, X-series e-Manual
    0x01: "input voltage",
    0x04: "overheating",
    0x08: "motor encoder",
    0x10: "electrical shock",
    0x20: "overload",
}


def hardware_error_names(status: int) -> str:
    names = [name for bit, name in HARDWARE_ERRORS.items() if status & bit]
    return ", ".join(names) or f"status {status:#04x}"


class DynamixelBodyMotor:
    """The body servo through dynamixel-sdk (protocol 2.0), e.g. an XL430 on a U2D2 adapter.

    The runner's moves and the 21 Hz position poll come from different threads; one lock keeps
    their packets from interleaving on the bus. On every exit the body goes back to rest and the
    torque is left as it was found.
    """

    name = "motor"
    nominal_rate_hz = RATE_HZ

    def __init__(
        self,
        clock: Clock,
        port: str = "/dev/ttyUSB0",
        baud: int = 57600,
        motor_id: int = 1,
        calibration: MotorCalibration | None = None,
        rest_move_s: float = 1.5,
        reversed_mounting: bool = False,
        port_handler: Callable[[str], Any] | None = None,
    ) -> None:
        self.clock = clock
        self.notices = NoticeBoard()
        self.port_name, self.baud, self.motor_id = port, baud, motor_id
        self.calibration = calibration or MotorCalibration()
        self.rest_move_s = rest_move_s
        self.reversed_mounting = reversed_mounting
        self._port_handler = port_handler  # the SDK's PortHandler, or the fake rig's subclass
        self.firmware = 0
        self.limits = TICKS_RANGE
        self._ticker = Ticker(clock, RATE_HZ, regrid=True)  # no burst after an outage
        self._lock = threading.RLock()  # held across the Alert's status read, a transfer too
        self._port = self._packet = None
        self._port_lost = False
        self._torque_found = 0
        self._goal = self.calibration.rest_ticks
        self.hardware_error = 0  # the last Hardware Error Status read, 0 once cleared

    def open(self) -> DeviceInfo:
        from devices.hardware import require

        sdk = require("dynamixel_sdk", "motor")
        where = self.where
        port = (self._port_handler or sdk.PortHandler)(self.port_name)
        if port.getCFlagBaud(self.baud) == -1:
            raise DeviceError(
                f"motor: {self.baud} baud is not a rate dynamixel-sdk supports; use one the "
                "servo is set to, e.g. 57600 or 1000000 (Dynamixel Wizard shows it)"
            )
        try:
            if not port.openPort() or not port.setBaudRate(self.baud):
                raise OSError("cannot open the port")
        except Exception as e:  # pyserial raises SerialException (an OSError) or ValueError
            raise DeviceError(
                f"motor: cannot open {where} ({e}); check the USB adapter and its udev rule "
                "(docs/pi-setup.md)"
            ) from e
        self._port, self._packet = port, sdk.PacketHandler(2.0)
        try:
            model, result, _error = self._packet.ping(port, self.motor_id)
        except Exception as e:  # pyserial on an adapter pulled out after it opened
            port.closePort()
            self._port = None
            raise DeviceError(f"motor: {where} failed while pinging the servo ({e})") from e
        if result != sdk.COMM_SUCCESS:
            port.closePort()
            self._port = None
            raise DeviceError(
                f"motor: no Dynamixel with id {self.motor_id} on {where} "
                f"({self._packet.getTxRxResult(result)}); check the id, baud rate and power"
            )
        try:
            self._clear_old_hardware_error()
            self._configure()
        except DeviceError:
            port.closePort()
            self._port = None
            raise
        return DeviceInfo(
            f"Dynamixel model {model}, firmware v{self.firmware}, {self.baud} baud",
            f"id {self.motor_id}",
            {
                "port": self.port_name,
                "baud": self.baud,
                "protocol": 2.0,
                "firmware": self.firmware,
                "reversed": self.reversed_mounting,
                "limits_ticks": list(self.limits),
            },
        )

    def _clear_old_hardware_error(self) -> None:
        """A hardware error outlives the session that had it: the servo keeps its torque off
        until rebooted. Reboot it once, before anyone relies on the body moving."""
        status = self._read(HARDWARE_ERROR_STATUS, alerts=False)
        if not status:
            return
        what = hardware_error_names(status)
        self._transfer("reboot", lambda: self._packet.reboot(self._port, self.motor_id), False)
        self.clock.sleep_until(self.clock.monotonic_ns() + seconds_to_ns(REBOOT_S))
        if self._read(HARDWARE_ERROR_STATUS, alerts=False):
            raise DeviceError(
                f"motor: the servo reports a hardware error ({what}) that a reboot did not "
                "clear; power it off, check the body moves freely and the supply, then retry"
            )
        self.notices.post("reconnect", f"rebooted the servo to clear a hardware error ({what})")
        self.hardware_error = 0

    def _configure(self) -> None:
        """Time-based position mode, checked by reading it back; torque off while the EEPROM
        modes are written, and on only once everything is as it must be."""
        self.firmware = self._read(FIRMWARE_VERSION)
        if self.firmware < FIRST_TIME_BASED_FIRMWARE:
            raise DeviceError(
                f"motor: firmware v{self.firmware} ignores the time-based profile the body's "
                f"breathing needs; update the servo to v{FIRST_TIME_BASED_FIRMWARE} or later "
                "with Dynamixel Wizard 2.0"
            )
        self._torque_found = self._read(TORQUE_ENABLE)
        self._write(TORQUE_ENABLE, 0)  # drive and operating modes are EEPROM: torque off
        want = TIME_BASED_PROFILE | (REVERSE_MODE if self.reversed_mounting else 0)
        mode = (self._read(DRIVE_MODE) & ~(TIME_BASED_PROFILE | REVERSE_MODE)) | want
        self._write(DRIVE_MODE, mode)
        found = self._read(DRIVE_MODE)
        if found & (TIME_BASED_PROFILE | REVERSE_MODE) != want:
            raise DeviceError(
                f"motor: Drive Mode reads back {found:#04x}, want {want:#04x}; this servo does "
                "not keep a time-based profile"
            )
        self._write(OPERATING_MODE, POSITION_CONTROL)
        low = max(TICKS_RANGE[0], self._read(MIN_POSITION_LIMIT))
        high = min(TICKS_RANGE[1], self._read(MAX_POSITION_LIMIT))
        self.limits = (low, high)
        self._write(TORQUE_ENABLE, 1)

    def _transfer(self, what: str, call, alerts: bool = True):
        """One instruction and its status packet, sent again if the status was lost. With
        `alerts`, an Alert bit in the status reads Hardware Error Status (`_alerted`); the
        reads of that register, and the reboot that clears it, carry the bit themselves."""
        for attempt in range(1, TRANSFER_ATTEMPTS + 1):
            with self._lock:
                if self._port is None:
                    raise DeviceError(f"motor: {what} after the motor was closed")
                self._reopen_if_lost()
                try:
                    *value, result, error = call()
                except Exception as e:  # pyserial's SerialException: the adapter is gone
                    self._lose_port()
                    raise DeviceError(
                        f"motor: {what} failed ({type(e).__name__}: {e}); reconnecting"
                    ) from e
            if result not in (COMM_RX_TIMEOUT, COMM_RX_CORRUPT) or attempt == TRANSFER_ATTEMPTS:
                break
            self.notices.post("retry", f"{what}: {self._packet.getTxRxResult(result)}, sent again")
        if result != 0:  # COMM_SUCCESS
            raise DeviceError(f"motor: {what} failed ({self._packet.getTxRxResult(result)})")
        if error & ALERT and alerts:
            self._alerted()
        if error & ~ALERT:
            raise DeviceError(f"motor: {what} refused ({self._packet.getRxPacketError(error)})")
        return value[0] if value else None

    def _alerted(self) -> None:
        """The servo has a hardware error and has switched its torque off: say which, once."""
        with self._lock:  # the poll and a move can both meet the Alert bit: one reads 70
            if self.hardware_error:
                return
            status = self._read(HARDWARE_ERROR_STATUS, alerts=False)
            self.hardware_error = status
        if status:
            self.notices.post(
                "fault",
                f"hardware error ({hardware_error_names(status)}): the servo has switched its "
                "torque off and the body stays still until it is rebooted",
                hardware_error_status=status,
            )

    def _lose_port(self) -> None:
        """pyserial raised inside the SDK, which leaves the port marked busy for good."""
        if self._port is None:
            return
        self._port.is_using = False
        self._port_lost = True
        with contextlib.suppress(Exception):  # the port is gone already; reopening will tell
            self._port.closePort()

    @property
    def where(self) -> str:
        return f"{self.port_name} at {self.baud} baud"

    def _reopen_if_lost(self) -> None:
        if not self._port_lost:
            return
        where = self.where
        try:
            opened = self._port.openPort()
        except Exception as e:  # SerialException while the adapter is still out
            raise DeviceError(f"motor: cannot reopen {where} ({e}); reconnecting") from e
        if not opened:
            raise DeviceError(f"motor: cannot reopen {where}; reconnecting")
        self._port_lost = False
        self.notices.post("reconnect", f"reopened {where}")

    def _read(self, register: tuple[int, int], alerts: bool = True) -> int:
        address, size = register
        reader = {1: self._packet.read1ByteTxRx, 4: self._packet.read4ByteTxRx}[size]
        value = self._transfer(
            f"read of {address}", lambda: reader(self._port, self.motor_id, address), alerts
        )
        return value - (1 << 32) if size == 4 and value >= 1 << 31 else value

    def _write(self, register: tuple[int, int], value: int) -> None:
        address, size = register
        writer = {1: self._packet.write1ByteTxRx, 4: self._packet.write4ByteTxRx}[size]
        raw = value & 0xFFFFFFFF
        self._transfer(
            f"write of {value} to {address}",
            lambda: writer(self._port, self.motor_id, address, raw),
        )

    def move_to_mm(self, position_mm: float, duration_s: float) -> None:
        goal = self.calibration.ticks(position_mm)
        low, high = self.limits
        if not low <= goal <= high:
            raise DeviceRefused(
                f"motor: goal {goal} ticks ({position_mm:g} mm) is outside the servo's position "
                f"limits {low}-{high}; check rest_ticks and mm_per_tick in the rig profile"
            )
        total_ms, accel_ms = profile_times_ms(duration_s)
        if total_ms > MAX_PROFILE_MS:
            raise DeviceRefused(
                f"motor: a {duration_s:.1f} s move is longer than a time-based profile allows "
                f"({MAX_PROFILE_MS / 1000:.3f} s)"
            )
        self._write(PROFILE_ACCELERATION, accel_ms)
        self._write(PROFILE_VELOCITY, total_ms)
        self._write(GOAL_POSITION, goal)
        self._goal = goal

    def read(self, stop: threading.Event) -> Sample[MotorReading] | None:
        if self._ticker.wait(stop) is None:
            return None
        before = self.clock.realtime_ns()
        present = self._read(PRESENT_POSITION)
        taken = (before + self.clock.realtime_ns()) // 2
        cal, goal = self.calibration, self._goal
        return Sample(
            taken, MotorReading(present, round(cal.mm(present), 3), goal, round(cal.mm(goal), 3))
        )

    def close(self) -> None:
        """Back to rest, torque as found, port released. With the adapter still out, the body
        cannot be moved: that is a warning, since the session's log is already whole."""
        if self._port is None:
            return
        try:
            self.move_to_mm(0.0, self.rest_move_s)
            self.clock.sleep_until(self.clock.monotonic_ns() + seconds_to_ns(self.rest_move_s))
            self._write(TORQUE_ENABLE, self._torque_found)
        except DeviceError as e:
            if not self._port_lost:
                raise
            self.notices.post("warning", f"left where it was: {e}")
        finally:
            with self._lock:
                with contextlib.suppress(Exception):  # a port that is gone is closed already
                    self._port.closePort()
                self._port = None
