"""The BNO055 IMU in the robot: linear acceleration (m/s^2, gravity removed by its NDOF
fusion) and angular velocity (rad/s), with its calibration status."""

from __future__ import annotations

import math
import struct
import threading
from dataclasses import dataclass
from pathlib import Path

from devices.base import DeviceError, DeviceInfo, NoticeBoard, Sample
from devices.clock import Clock
from devices.pacing import Ticker

RATE_HZ = 24.0
Vector = tuple[float, float, float]


@dataclass(frozen=True)
class Calibration:
    """BNO055 calibration levels, 0 (none) to 3 (fully calibrated)."""

    system: int
    gyro: int
    accel: int
    mag: int


@dataclass(frozen=True)
class ImuReading:
    linear_acceleration: Vector
    angular_velocity: Vector
    calibration: Calibration


BNO055_ADDRESS = 0x28
RETRIES = 3
# One burst per sample: gyro 0x14, Euler 0x1A, quaternion 0x20, linear acceleration 0x28-0x2D.
BURST_START, BURST_LENGTH = 0x14, 0x2E - 0x14
GYRO_AT, LINEAR_AT = 0x14 - BURST_START, 0x28 - BURST_START
# Once a second: calibration status 0x35 ... operation mode 0x3D (a reset sensor is in CONFIG).
STATUS_START, STATUS_LENGTH = 0x35, 0x3E - 0x35
CALIBRATION_AT, MODE_AT = 0, 0x3D - STATUS_START
NDOF = 0x0C
# Beyond these the BNO055 cannot measure in fusion modes: the accelerometer is fixed at 4 g
# and the gyro at 2000 degrees/s. A value past them is a corrupted byte.
MAX_LINEAR_MS2 = 4 * 9.80665
MAX_GYRO_RAD_S = math.radians(2000)
UART_BAUD = 115200  # the BNO055's fixed UART rate
I2C_SPEED_FILE = Path("/sys/class/i2c-adapter/i2c-1/of_node/clock-frequency")


class Bno055Imu:
    """The BNO055 through adafruit-circuitpython-bno055, on I2C or UART, in NDOF fusion mode.

    The library reads the mode register before every property, five bus transactions a
    sample. This driver sets the sensor up with the library, then reads each sample in one
    burst through the library's own bus device (with the library's scale factors) and the
    status once a second. The Pi's I2C controller mishandles the BNO055's clock stretching:
    reads fail now and then with OSError (retried and counted), and sometimes return a
    corrupted byte without raising, which shows as a value the sensor cannot produce: such a
    sample is read again, and counted as `implausible`.
    """

    name = "imu"
    nominal_rate_hz = RATE_HZ

    def __init__(
        self,
        clock: Clock,
        transport: str = "i2c",
        address: int = BNO055_ADDRESS,
        uart_port: str = "/dev/serial0",
        bus: object | None = None,
        retries: int = RETRIES,
        i2c_speed_file: Path = I2C_SPEED_FILE,
    ) -> None:
        if transport not in ("i2c", "uart"):
            raise ValueError(f"imu transport must be i2c or uart, got {transport!r}")
        self.clock = clock
        self.notices = NoticeBoard()
        self.transport, self.address, self.uart_port = transport, address, uart_port
        self._bus = bus
        self.retries = retries
        self.i2c_speed_file = i2c_speed_file
        self.retried = 0
        self.implausible = 0
        self._ticker = Ticker(clock, RATE_HZ)
        self._sensor = None
        self._owned_bus = None  # a serial port this driver opened, closed with it
        self._scales = (0.01, math.radians(1 / 16))
        self._calibration = Calibration(0, 0, 0, 0)
        self._samples = 0
        self._data_wire_ns: int | None = None  # a burst's data bytes on the wire, if known

    def _open_bus(self):
        from devices.hardware import require

        if self.transport == "i2c":
            return require("board", "imu").I2C()
        serial = require("serial", "imu")
        return serial.Serial(self.uart_port, UART_BAUD, timeout=0.1)

    def open(self) -> DeviceInfo:
        from devices.hardware import require

        bno055 = require("adafruit_bno055", "imu")
        where = f"I2C address {self.address:#04x}" if self.transport == "i2c" else self.uart_port
        try:
            bus = self._bus if self._bus is not None else self._open_bus()
            self._owned_bus = bus if self._bus is None else None  # ours to close
            if self.transport == "i2c":
                sensor = bno055.BNO055_I2C(bus, self.address)
            else:
                sensor = bno055.BNO055_UART(bus)
            sensor.mode = bno055.NDOF_MODE
        except (OSError, RuntimeError, ValueError) as e:
            self._close_bus()
            raise DeviceError(
                f"imu: no BNO055 at {where} ({e}); check the wiring and `i2cdetect -y 1` "
                "(docs/pi-setup.md)"
            ) from e
        self._sensor = sensor
        structs = vars(bno055.BNO055_I2C)  # the library's own LSB sizes, for both transports
        self._scales = (structs["_linear_acceleration"].scale, structs["_gyro"].scale)
        speed = self.i2c_speed_hz() if self.transport == "i2c" else None
        if self.transport == "uart":  # a 2-byte response header, then the data, 10 bits each
            self._data_wire_ns = round((BURST_LENGTH + 2) * 10 / UART_BAUD * 1e9)
        elif speed:  # the read's address byte, then the data, 9 bits each
            self._data_wire_ns = round((BURST_LENGTH + 1) * 9 / speed * 1e9)
        bus_text = f"I2C at {speed / 1000:g} kHz" if speed else self.transport.upper()
        return DeviceInfo(
            f"BNO055 ({bus_text})",
            where,
            {"mode": "NDOF", "transport": self.transport, "i2c_hz": speed},
        )

    def i2c_speed_hz(self) -> int | None:
        """The I2C bus clock the device tree set (dtparam=i2c_arm_baudrate), if it says."""
        try:
            return int.from_bytes(self.i2c_speed_file.read_bytes()[:4], "big")
        except OSError:
            return None

    def read(self, stop: threading.Event) -> Sample[ImuReading] | None:
        if self._ticker.wait(stop) is None:
            return None
        error: Exception | None = None
        dropped = 0
        for _ in range(self.retries + 1):
            try:
                if self._samples % round(RATE_HZ) == 0:
                    self._check_status()
                before = self.clock.realtime_ns()  # the sample's own bus transaction, timed
                reading = self._read_once()
            except (OSError, RuntimeError) as e:
                self.retried += 1
                error = e
                continue
            if reading is None:
                dropped += 1
                error = RuntimeError("implausible values")
                continue
            self._samples += 1
            self._report(dropped)
            return Sample(self._stamp(before, self.clock.realtime_ns()), reading)
        self._report(dropped)
        raise DeviceError(f"imu: {self.retries + 1} reads in a row failed ({error})")

    def _stamp(self, before: int, after: int) -> int:
        """When the burst's middle data byte left the sensor: the transaction's end less half
        the data's wire time, where the bus speed is known. The register address goes out
        first, so the plain midpoint is early by half of that: 0.9 ms on a 10 kHz bus."""
        midpoint = (before + after) // 2
        if self._data_wire_ns is None:
            return midpoint
        return max(midpoint, after - self._data_wire_ns // 2)

    def _report(self, dropped: int) -> None:
        if dropped:
            self.implausible += dropped
            self.notices.post(
                "implausible",
                f"{dropped} sample(s) with values the BNO055 cannot produce dropped "
                "(a corrupted I2C byte?)",
                count=dropped,
            )

    def _burst(self, start: int, length: int) -> bytes:
        s = self._sensor
        if self.transport == "uart":
            return bytes(s._read_register(start, length))
        data = bytearray(length)
        with s.i2c_device as i2c:
            i2c.write_then_readinto(bytes([start]), data)
        return bytes(data)

    def _check_status(self) -> None:
        status = self._burst(STATUS_START, STATUS_LENGTH)
        c = status[CALIBRATION_AT]
        self._calibration = Calibration((c >> 6) & 3, (c >> 4) & 3, (c >> 2) & 3, c & 3)
        mode = status[MODE_AT] & 0x0F
        if mode != NDOF:  # a brown-out resets the sensor into CONFIG mode
            self._sensor.mode = NDOF
            self.notices.post("warning", f"imu: found in mode {mode:#04x}; set back to NDOF")

    def _read_once(self) -> ImuReading | None:
        data = self._burst(BURST_START, BURST_LENGTH)
        linear_scale, gyro_scale = self._scales
        linear = tuple(v * linear_scale for v in struct.unpack_from("<hhh", data, LINEAR_AT))
        gyro = tuple(v * gyro_scale for v in struct.unpack_from("<hhh", data, GYRO_AT))
        if max(map(abs, linear)) > MAX_LINEAR_MS2 or max(map(abs, gyro)) > MAX_GYRO_RAD_S:
            return None
        return ImuReading(linear, gyro, self._calibration)  # type: ignore[arg-type]

    def _close_bus(self) -> None:
        bus, self._owned_bus = self._owned_bus, None
        if bus is not None and hasattr(bus, "close"):  # the UART's serial port
            bus.close()

    def close(self) -> None:
        self._sensor = None
        self._close_bus()
