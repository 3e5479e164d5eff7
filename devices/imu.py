"""The BNO055 IMU in the robot: linear acceleration (m/s^2, gravity removed by its NDOF
fusion) and angular velocity (rad/s), with its calibration status."""

from __future__ import annotations

import threading
from dataclasses import dataclass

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


class Bno055Imu:
    """The BNO055 through adafruit-circuitpython-bno055, on I2C or UART, in NDOF fusion mode.

    The Pi's I2C controller does not support the clock stretching the BNO055 uses, so reads
    fail now and then with OSError or RuntimeError: each read is retried a few times, and the
    retries are counted rather than ending the session.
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
    ) -> None:
        if transport not in ("i2c", "uart"):
            raise ValueError(f"imu transport must be i2c or uart, got {transport!r}")
        self.clock = clock
        self.notices = NoticeBoard()
        self.transport, self.address, self.uart_port = transport, address, uart_port
        self._bus = bus
        self.retries = retries
        self.retried = 0
        self._ticker = Ticker(clock, RATE_HZ)
        self._sensor = None

    def _open_bus(self):
        from devices.hardware import require

        if self.transport == "i2c":
            return require("board", "imu").I2C()
        serial = require("serial", "imu")
        return serial.Serial(self.uart_port, 115200, timeout=0.1)

    def open(self) -> DeviceInfo:
        from devices.hardware import require

        bno055 = require("adafruit_bno055", "imu")
        where = f"I2C address {self.address:#04x}" if self.transport == "i2c" else self.uart_port
        try:
            bus = self._bus if self._bus is not None else self._open_bus()
            if self.transport == "i2c":
                sensor = bno055.BNO055_I2C(bus, self.address)
            else:
                sensor = bno055.BNO055_UART(bus)
            sensor.mode = bno055.NDOF_MODE
        except (OSError, RuntimeError, ValueError) as e:
            raise DeviceError(
                f"imu: no BNO055 at {where} ({e}); check the wiring and `i2cdetect -y 1` "
                "(docs/pi-setup.md)"
            ) from e
        self._sensor = sensor
        return DeviceInfo("BNO055", where, {"mode": "NDOF", "transport": self.transport})

    def read(self, stop: threading.Event) -> Sample[ImuReading] | None:
        if self._ticker.wait(stop) is None:
            return None
        error: Exception | None = None
        for _ in range(self.retries + 1):
            before = self.clock.realtime_ns()
            try:
                reading = self._read_once()
            except (OSError, RuntimeError) as e:
                self.retried += 1
                error = e
                continue
            return Sample((before + self.clock.realtime_ns()) // 2, reading)
        raise DeviceError(f"imu: {self.retries + 1} reads in a row failed ({error})")

    def _read_once(self) -> ImuReading:
        s = self._sensor
        linear, gyro = s.linear_acceleration, s.gyro
        if None in linear or None in gyro:
            raise RuntimeError("BNO055 is not in a fusion mode")
        return ImuReading(
            tuple(float(v) for v in linear),  # type: ignore[arg-type]
            tuple(float(v) for v in gyro),  # type: ignore[arg-type]
            Calibration(*s.calibration_status),
        )

    def close(self) -> None:
        self._sensor = None
