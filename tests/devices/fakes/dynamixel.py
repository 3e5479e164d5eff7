"""A serial port that speaks Dynamixel protocol 2.0 and keeps an X-series control table, so
the real dynamixel-sdk and the real driver run against it.

Packets: FF FF FD 00 | id | length (2) | instruction | parameters | CRC-16 (poly 0x8005).
Supported: PING (0x01), READ (0x02), WRITE (0x03). EEPROM addresses (< 64) refuse writes
while torque is on, with the Access Error (0x07) a real servo returns.

Like real X-series firmware: the version sits at address 6; firmware before v42 ignores Drive
Mode's time-based-profile bit (it reads Profile Velocity as a velocity, and the fake horn then
jumps to the goal); `drive_mode_mask` keeps only some Drive Mode bits, as a servo model that
lacks a mode does; Max/Min Position Limit (48, 52) default to 4095/0.
"""

from __future__ import annotations

import struct
from dataclasses import dataclass, field

from devices.clock import NS_PER_S, Clock

HEADER = b"\xff\xff\xfd\x00"
PING, READ, WRITE, STATUS = 0x01, 0x02, 0x03, 0x55
ACCESS_ERROR, INSTRUCTION_ERROR = 0x07, 0x02
XL430_MODEL = 1060


def crc16(data: bytes) -> int:
    crc = 0
    for byte in data:
        crc ^= byte << 8
        for _ in range(8):
            crc = ((crc << 1) ^ 0x8005) if crc & 0x8000 else crc << 1
            crc &= 0xFFFF
    return crc


def packet(motor_id: int, instruction: int, params: bytes) -> bytes:
    body = (
        HEADER
        + bytes([motor_id])
        + struct.pack("<H", len(params) + 3)
        + bytes([instruction])
        + params
    )
    return body + struct.pack("<H", crc16(body))


def unstuff(params: bytes) -> bytes:
    return params.replace(b"\xff\xff\xfd\xfd", b"\xff\xff\xfd")


@dataclass
class FakeServo:
    clock: Clock
    motor_id: int = 1
    baud: int = 57600
    table: bytearray = field(default_factory=lambda: bytearray(256))
    writes: list[tuple[int, int]] = field(default_factory=list)
    firmware: int = 45
    drive_mode_mask: int = 0xFF
    _move: tuple[int, int, int, int, int] | None = None  # start ns, from, to, total ms, accel ms

    def __post_init__(self) -> None:
        self.table[0:2] = struct.pack("<H", XL430_MODEL)
        self.table[7] = self.motor_id
        self._set4(132, 2048)
        self._set4(116, 2048)
        self.set_limits(0, 4095)

    def set_limits(self, low: int, high: int) -> None:
        self._set4(48, high)
        self._set4(52, low)

    def _set4(self, address: int, value: int) -> None:
        self.table[address : address + 4] = struct.pack("<i", value)

    def get(self, address: int, size: int) -> int:
        return int.from_bytes(self.table[address : address + size], "little", signed=size == 4)

    def present(self) -> int:
        if self._move is None:
            return self.get(132, 4)
        start, frm, to, total, accel = self._move
        t = (self.clock.monotonic_ns() - start) / NS_PER_S
        total_s, ta = total / 1000, min(accel / 1000, total / 2000)
        if t >= total_s:
            share = 1.0
        elif ta == 0:
            share = t / total_s
        else:
            v = 1 / (total_s - ta)
            a = v / ta
            if t < ta:
                share = 0.5 * a * t * t
            elif t <= total_s - ta:
                share = 0.5 * a * ta * ta + v * (t - ta)
            else:
                share = 1 - 0.5 * a * (total_s - t) ** 2
        return round(frm + (to - frm) * share)

    def handle(self, instruction: int, params: bytes) -> tuple[int, bytes]:
        self.table[6] = self.firmware
        if instruction == PING:
            return 0, self.table[0:2] + bytes([self.firmware])
        if instruction == READ:
            address, length = struct.unpack("<HH", params[:4])
            self._set4(132, self.present())
            return 0, bytes(self.table[address : address + length])
        if instruction == WRITE:
            address, data = struct.unpack("<H", params[:2])[0], params[2:]
            if address < 64 and self.table[64]:
                return ACCESS_ERROR, b""
            if address == 116 and len(data) == 4:
                self._start_move(struct.unpack("<i", data)[0])
            if address == 10:
                data = bytes([data[0] & self.drive_mode_mask])
            self.table[address : address + len(data)] = data
            self.writes.append((address, int.from_bytes(data, "little")))
            return 0, b""
        return INSTRUCTION_ERROR, b""

    def _start_move(self, goal: int) -> None:
        here = self.present()
        self._set4(132, here)
        if not self.table[64]:
            return  # no torque: the horn does not move
        if self.table[10] & 0x04 and self.firmware >= 42:  # time-based: total ms, accel ms
            self._move = (self.clock.monotonic_ns(), here, goal, self.get(112, 4), self.get(108, 4))
        else:  # velocity-based profiles are not simulated: the servo jumps, which tests catch
            self._move = (self.clock.monotonic_ns(), here, goal, 0, 0)


class FakeDynamixelPort:
    """Stands in for `serial.Serial` as dynamixel-sdk's PortHandler opens it."""

    def __init__(self, servos: dict[int, FakeServo], port: str, baudrate: int, **_kw) -> None:
        self.servos, self.port, self.baudrate = servos, port, baudrate
        self._rx = bytearray()
        self.packets: list[bytes] = []
        self.is_open = True

    @property
    def in_waiting(self) -> int:
        return len(self._rx)

    def reset_input_buffer(self) -> None:
        self._rx.clear()

    def write(self, data) -> int:
        data = bytes(data)
        self.packets.append(data)
        assert data[:4] == HEADER, data
        motor_id, length = data[4], struct.unpack("<H", data[5:7])[0]
        body, crc = data[: 7 + length - 2], struct.unpack("<H", data[5 + length : 7 + length])[0]
        if crc16(body) != crc:
            return len(data)  # a corrupt packet gets no answer
        servo = self.servos.get(motor_id)
        if servo is not None and servo.baud == self.baudrate:
            error, params = servo.handle(data[7], unstuff(data[8 : 5 + length]))
            self._rx += packet(motor_id, STATUS, bytes([error]) + params)
        return len(data)

    def read(self, n: int = 1) -> bytes:
        out, self._rx = bytes(self._rx[:n]), self._rx[n:]
        return out

    def flush(self) -> None:
        pass

    def close(self) -> None:
        self.is_open = False
