"""A BNO055 register map behind fake I2C and UART objects, so the real adafruit driver runs.

Registers follow the BNO055 datasheet (page 0): chip id 0x00 = 0xA0, gyro data 0x14 (1/16
dps per LSB), linear acceleration 0x28 (1/100 m/s^2 per LSB), calibration 0x35, operation
mode 0x3D, power mode 0x3E, system trigger 0x3F, page id 0x07.
"""

from __future__ import annotations

import errno
import math
import struct
from collections.abc import Callable

CHIP_ID, GYRO, LIA, CALIB, MODE, PAGE, TRIGGER = 0x00, 0x14, 0x28, 0x35, 0x3D, 0x07, 0x3F
FUSION_MODES = {0x08, 0x09, 0x0A, 0x0B, 0x0C}

Motion = Callable[[], tuple[tuple[float, float, float], tuple[float, float, float]]]


class Bno055Registers:
    def __init__(self, motion: Motion, calibration=(3, 3, 3, 3)) -> None:
        self.motion = motion
        self.pages = [bytearray(128), bytearray(128)]
        self.calibration = calibration
        self.writes: list[tuple[int, int]] = []
        self._defaults()

    def _defaults(self) -> None:
        self.pages[0][:] = bytes(128)
        self.pages[0][CHIP_ID] = 0xA0
        self.pages[0][MODE] = 0x00

    @property
    def mode(self) -> int:
        return self.pages[0][MODE] & 0x0F

    def write(self, register: int, data: bytes) -> None:
        page = self.pages[0][PAGE] & 1
        for i, value in enumerate(data):
            self.writes.append((register + i, value))
            if page == 0 and register + i == TRIGGER and value & 0x20:
                self._defaults()  # reset
                continue
            if register + i == PAGE:  # PAGE_ID sits at 0x07 on both pages
                page = value & 1
                self.pages[0][PAGE] = value
                continue
            self.pages[page][register + i] = value

    def read(self, register: int, length: int) -> bytes:
        page = self.pages[0][PAGE] & 1
        if page == 0:
            self._refresh()
        return bytes(self.pages[page][register : register + length])

    def _refresh(self) -> None:
        regs = self.pages[0]
        linear, gyro = self.motion() if self.mode in FUSION_MODES else ((0, 0, 0), (0, 0, 0))
        regs[LIA : LIA + 6] = struct.pack("<hhh", *(round(v * 100) for v in linear))
        dps16 = (round(math.degrees(v) * 16) for v in gyro)
        regs[GYRO : GYRO + 6] = struct.pack("<hhh", *dps16)
        s, g, a, m = self.calibration
        regs[CALIB] = s << 6 | g << 4 | a << 2 | m


class FakeI2C:
    """busio.I2C's interface; `fail_every` N-th transfer raises EREMOTEIO like a Pi whose
    I2C controller lost a clock-stretched byte. `corrupt_every` N-th read returns with the
    top bit of a data byte flipped and raises nothing, the Pi's other clock-stretching fault:
    the high byte of the first axis read from the data registers, alternating in a long read
    between the gyro's and the linear acceleration's."""

    def __init__(self, registers: Bno055Registers, address: int = 0x28, fail_every: int = 0):
        self.registers, self.address, self.fail_every = registers, address, fail_every
        self.corrupt_every = 0
        self.failing = lambda: False  # while true, every transfer fails (a bus fault)
        self.transfers = 0
        self.failures = 0
        self.corrupted = 0
        self._locked = False

    def try_lock(self) -> bool:
        if self._locked:
            return False
        self._locked = True
        return True

    def unlock(self) -> None:
        self._locked = False

    def _check(self, address: int) -> None:
        if address != self.address:
            raise OSError(errno.EREMOTEIO, "Remote I/O error")
        self.transfers += 1
        if self.failing() or (self.fail_every and self.transfers % self.fail_every == 0):
            self.failures += 1
            raise OSError(errno.EREMOTEIO, "Remote I/O error")

    def writeto(self, address, buffer, *, start=0, end=None) -> None:
        self._check(address)
        data = bytes(buffer[start:end])
        if data:
            self.registers.write(data[0], data[1:])

    def readfrom_into(self, address, buffer, *, start=0, end=None) -> None:
        self._check(address)

    def writeto_then_readfrom(
        self, address, out, in_, *, out_start=0, out_end=None, in_start=0, in_end=None
    ) -> None:
        self._check(address)
        register = bytes(out[out_start:out_end])[0]
        end = len(in_) if in_end is None else in_end
        data = bytearray(self.registers.read(register, end - in_start))
        data_register = 0x08 <= register <= 0x33  # the sensor data block, not status
        if self.corrupt_every and data_register and self.transfers % self.corrupt_every == 0:
            self.corrupted += 1
            byte = 21 if len(data) > 21 and self.corrupted % 2 else 1  # LIA x or GYR x, high
            data[byte] ^= 0x80
        in_[in_start:end] = data


class FakeUart:
    """The BNO055's UART protocol: 0xAA 0x00 reg len data -> 0xEE 0x01; 0xAA 0x01 reg len ->
    0xBB len data."""

    def __init__(self, registers: Bno055Registers) -> None:
        self.registers = registers
        self.baudrate = 9600
        self._rx = bytearray()

    @property
    def in_waiting(self) -> int:
        return len(self._rx)

    def write(self, data: bytes) -> int:
        if data[0] != 0xAA:
            self._rx += bytes([0xEE, 0x03])
        elif data[1] == 0x00:
            self.registers.write(data[2], data[4 : 4 + data[3]])
            self._rx += bytes([0xEE, 0x01])
        else:
            payload = self.registers.read(data[2], data[3])
            self._rx += bytes([0xBB, len(payload)]) + payload
        return len(data)

    def read(self, n: int) -> bytes:
        out, self._rx = bytes(self._rx[:n]), self._rx[n:]
        return out
