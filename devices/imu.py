"""The BNO055 IMU in the robot: linear acceleration (m/s^2, gravity removed by its NDOF
fusion) and angular velocity (rad/s), with its calibration status."""

from __future__ import annotations

import math
import struct
import threading
from dataclasses import dataclass
from pathlib import Path

from devices.base import DeviceError, DeviceInfo, NoticeBoard, Sample
from devices.clock import Clock, seconds_to_ns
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
OPEN_ATTEMPTS = 3  # a BNO055 still booting (650 ms after power-up) NACKs its first reads
OPEN_RETRY_S = 1.0
# One burst per sample, every fusion output from acceleration 0x08 to gravity 0x33, so that
# their redundancy can be checked: 44 bytes, 16-bit little-endian values.
BURST_START, BURST_LENGTH = 0x08, 0x34 - 0x08
ACCEL_AT, GYRO_AT, QUATERNION_AT = 0x08 - BURST_START, 0x14 - BURST_START, 0x20 - BURST_START
LINEAR_AT, GRAVITY_AT = 0x28 - BURST_START, 0x2E - BURST_START
GYRO_START, GYRO_LENGTH = 0x14, 6
# Once a second: calibration status 0x35 ... operation mode 0x3D (a reset sensor is in CONFIG).
STATUS_START, STATUS_LENGTH = 0x35, 0x3E - 0x35
CALIBRATION_AT, MODE_AT = 0, 0x3D - STATUS_START
NDOF = 0x0C
# Beyond these the BNO055 cannot measure in fusion modes: the accelerometer is fixed at 4 g
# and the gyro at 2000 degrees/s. A value past them is a corrupted byte.
MAX_LINEAR_MS2 = 4 * 9.80665
MAX_GYRO_RAD_S = math.radians(2000)
# The redundancy a corrupted byte breaks (docs/reliability.md): linear acceleration is
# acceleration less gravity, axis by axis, and the quaternion has norm 1. Bit 7 of a low byte
# is 1.28 m/s^2 or 0.0078 of a quaternion component; the sensor itself agrees to a few LSB.
LINEAR_AGREEMENT_MS2 = 0.3
QUATERNION_NORM_TOLERANCE = 0.003
QUATERNION_LSB = 1 / (1 << 14)
UART_BAUD = 115200  # the BNO055's fixed UART rate
I2C_SPEED_FILE = Path("/sys/class/i2c-adapter/i2c-1/of_node/clock-frequency")


class Bno055Imu:
    """The BNO055 through adafruit-circuitpython-bno055, on I2C or UART, in NDOF fusion mode.

    The library reads the mode register before every property, five bus transactions a
    sample. This driver sets the sensor up with the library, then reads each sample in one
    burst through the library's own bus device (with the library's scale factors) and the
    status once a second. The Pi's hardware I2C mishandles the BNO055's clock stretching
    (i2c-gpio and UART do not: docs/pi-setup.md): reads fail now and then with OSError
    (retried and counted), and sometimes return a corrupted byte without raising. A corrupted
    byte shows as a value the sensor cannot produce, or as fusion outputs that disagree with
    each other; the gyro, which nothing else in the burst repeats, is read a second time. Such
    a sample is read again, and counted as `implausible`. Over UART a reply can stop short or
    be an error reply: retried like a bus error.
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
        self._ticker = Ticker(clock, RATE_HZ, regrid=True)  # no burst after an outage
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
        self._sensor = self._open_sensor(bno055)
        structs = vars(bno055.BNO055_I2C)  # the library's own LSB sizes, for both transports
        self._scales = (structs["_linear_acceleration"].scale, structs["_gyro"].scale)
        speed = self.i2c_speed_hz() if self.transport == "i2c" else None
        gpio_delay_us = self.i2c_gpio_delay_us() if self.transport == "i2c" else None
        self._data_wire_ns = data_wire_ns(self.transport, speed)
        if gpio_delay_us is not None:  # bit-banged: its real speed is not known, only its delay
            bus_text = f"i2c-gpio, {gpio_delay_us} us delay"
        else:
            bus_text = f"I2C at {speed / 1000:g} kHz" if speed else self.transport.upper()
        if speed and i2c_wire_s_per_sample(speed) > 0.5 / RATE_HZ:
            self.notices.post(
                "warning",
                f"{bus_text} takes {i2c_wire_s_per_sample(speed) * 1000:.0f} ms of each "
                f"{1000 / RATE_HZ:.1f} ms sample; use i2c-gpio at 100 kHz or the UART "
                "(docs/pi-setup.md)",
            )
        return DeviceInfo(
            f"BNO055 ({bus_text})",
            self.where,
            {
                "mode": "NDOF",
                "transport": self.transport,
                "i2c_hz": speed,
                "i2c_gpio_delay_us": gpio_delay_us,
            },
        )

    @property
    def where(self) -> str:
        return f"I2C address {self.address:#04x}" if self.transport == "i2c" else self.uart_port

    def _open_sensor(self, bno055):
        """The library's set-up (chip id, reset, NDOF), tried again while the sensor boots."""
        where = self.where
        for attempt in range(1, OPEN_ATTEMPTS + 1):
            try:
                bus = self._bus if self._bus is not None else self._open_bus()
                self._owned_bus = bus if self._bus is None else None  # ours to close
                if self.transport == "i2c":
                    sensor = bno055.BNO055_I2C(bus, self.address)
                else:
                    sensor = bno055.BNO055_UART(bus)
                sensor.mode = bno055.NDOF_MODE
                return sensor
            except (OSError, RuntimeError, ValueError) as e:
                self._close_bus()
                if attempt == OPEN_ATTEMPTS:
                    raise DeviceError(
                        f"imu: no BNO055 at {where} after {OPEN_ATTEMPTS} attempts ({e}); check "
                        "the wiring and `i2cdetect -y 1` (docs/pi-setup.md)"
                    ) from e
                self.notices.post("retry", f"opening the BNO055 at {where} failed ({e})")
                self.clock.sleep_until(self.clock.monotonic_ns() + seconds_to_ns(OPEN_RETRY_S))
        raise AssertionError("unreachable")

    def i2c_gpio_delay_us(self) -> int | None:
        """The i2c-gpio overlay's half-period, if bus 1 is the bit-banged bus that honours the
        BNO055's clock stretching (docs/pi-setup.md)."""
        try:
            node = self.i2c_speed_file.with_name("i2c-gpio,delay-us")
            return int.from_bytes(node.read_bytes()[:4], "big")
        except OSError:
            return None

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
                if self._samples % round(RATE_HZ) == 0 or dropped:  # all zeros: a reset?
                    self._check_status()
                before = self.clock.realtime_ns()  # the sample's own bus transaction, timed
                burst = self._burst(BURST_START, BURST_LENGTH)
                taken = self._stamp(before, self.clock.realtime_ns())
                reading = self._decode(burst)
            except (OSError, RuntimeError) as e:
                self.retried += 1
                error = e
                continue
            if reading is None:
                dropped += 1
                error = RuntimeError("values the sensor cannot produce, or that disagree")
                continue
            self._samples += 1
            self._report(dropped)
            return Sample(taken, reading)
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
            self.notices.tally(
                "implausible",
                "{count} sample(s) dropped: values the BNO055 cannot produce, or fusion "
                "outputs that disagree (a corrupted byte on the bus?)",
                dropped,
            )

    def _burst(self, start: int, length: int) -> bytes:
        s = self._sensor
        if self.transport == "uart":
            data = bytes(s._read_register(start, length))
            if len(data) != length:  # the library hands out what came within its 0.1 s
                s._uart.reset_input_buffer()  # what is late must not begin the next reply
                raise OSError(f"UART reply cut short: {len(data)} of {length} bytes")
            return data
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
            self.notices.post("warning", f"found in mode {mode:#04x}; set back to NDOF")

    def _decode(self, data: bytes) -> ImuReading | None:
        if not fusion_agrees(data, self._scales[0]):
            return None  # before the gyro's second read: this burst is read again anyway
        gyro_bytes = self._confirmed_gyro(data[GYRO_AT : GYRO_AT + GYRO_LENGTH])
        if gyro_bytes is None:
            return None
        linear_scale, gyro_scale = self._scales
        linear = tuple(v * linear_scale for v in struct.unpack_from("<hhh", data, LINEAR_AT))
        gyro = tuple(v * gyro_scale for v in struct.unpack("<hhh", gyro_bytes))
        if max(map(abs, linear)) > MAX_LINEAR_MS2 or max(map(abs, gyro)) > MAX_GYRO_RAD_S:
            return None
        return ImuReading(linear, gyro, self._calibration)  # type: ignore[arg-type]

    def _confirmed_gyro(self, first: bytes) -> bytes | None:
        """The gyro bytes two reads agree on. The burst's are read again; if the two differ
        (a corrupted byte, or the sensor's 100 Hz update in between), a third read decides."""
        second = self._burst(GYRO_START, GYRO_LENGTH)
        if second == first:
            return first
        third = self._burst(GYRO_START, GYRO_LENGTH)
        return third if third in (first, second) else None

    def _close_bus(self) -> None:
        bus, self._owned_bus = self._owned_bus, None
        if bus is not None and hasattr(bus, "close"):  # the UART's serial port
            bus.close()

    def close(self) -> None:
        self._sensor = None
        self._close_bus()


def data_wire_ns(transport: str, i2c_hz: int | None) -> int | None:
    """How long a burst's data bytes take on the wire, where the bus speed is known."""
    if transport == "uart":  # a 2-byte response header, then the data, 10 bits each
        return round((BURST_LENGTH + 2) * 10 / UART_BAUD * 1e9)
    if i2c_hz:  # the read's address byte, then the data, 9 bits each
        return round((BURST_LENGTH + 1) * 9 / i2c_hz * 1e9)
    return None


def i2c_wire_s_per_sample(speed_hz: float) -> float:
    """The burst and the gyro's second read, each a register write (2 bytes) and a read (the
    address byte and the data), 9 bits a byte."""
    return (2 + 1 + BURST_LENGTH + 2 + 1 + GYRO_LENGTH) * 9 / speed_hz


def fusion_agrees(burst: bytes, linear_scale: float) -> bool:
    """Linear acceleration is acceleration less gravity on each axis, and the quaternion is a
    unit one: what a burst whose bytes all arrived intact shows."""
    accel = struct.unpack_from("<hhh", burst, ACCEL_AT)
    linear = struct.unpack_from("<hhh", burst, LINEAR_AT)
    gravity = struct.unpack_from("<hhh", burst, GRAVITY_AT)
    worst = max(abs(a - g - lin) for a, g, lin in zip(accel, gravity, linear, strict=True))
    if worst * linear_scale > LINEAR_AGREEMENT_MS2:
        return False
    quaternion = struct.unpack_from("<hhhh", burst, QUATERNION_AT)
    norm = math.sqrt(sum(v * v for v in quaternion)) * QUATERNION_LSB
    return abs(norm - 1) <= QUATERNION_NORM_TOLERANCE
