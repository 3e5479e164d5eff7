"""Timestamp fidelity: the real camera, IMU and motor drivers over fakes of the layer below
them that know each sample's true time, on the real clock, with the host's own scheduling
jitter and injected late reads (the recorder's reader woken up to 30 ms late, one read in
five). Prints each driver's `publish_time` error against the truth (median, p99, max) and
the alignment error between streams on the 10 Hz grid (the difference of the two samples'
errors at each grid time). The belt is bench/bench_belt_timing.py's.

- camera: picamera2 hands over SensorTimestamp, the end of the first row's exposure on the
  monotonic clock (per the Raspberry Pi maintainers); the truth is mid-exposure, which the
  fake records. The error is the driver's monotonic-to-realtime mapping.
- IMU: an I2C bus that takes the time a 26-byte burst takes at the bus speed (10 kHz on the
  Pi's hardware bus, docs/pi-setup.md; 100 kHz on the i2c-gpio bus), with up to 0.5 ms of
  clock stretching per transfer. The truth is the middle of the data bytes on the wire.
- motor: a serial line at the profile's baud with a 1 ms FTDI latency timer (docs/pi-setup.md)
  and the servo's 0.5 ms return delay; the truth is when the servo samples its position, as
  the request has arrived.

.venv/bin/python bench/bench_timestamps.py [--seconds 10]
"""

from __future__ import annotations

import argparse
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # the fakes in tests/

import dynamixel_sdk as sdk

from devices.camera import PiCamera
from devices.clock import SystemClock, realtime_offset_ns
from devices.fake.vendor.bno055 import Bno055Registers, FakeI2C
from devices.fake.vendor.dynamixel import FakeDynamixelPort, FakeServo
from devices.imu import Bno055Imu
from devices.motor import DynamixelBodyMotor
from tests.devices.fakes.picamera2 import FakeCameraSystem

CLOCK = SystemClock()
RNG = np.random.default_rng(7)
STOP = threading.Event()


def late_reads(device, seconds: float) -> list:
    """Read for `seconds`, now and then waking late, as a busy recorder thread would."""
    samples, end = [], time.monotonic() + seconds
    while time.monotonic() < end:
        if RNG.random() < 0.2:
            time.sleep(RNG.uniform(0, 0.03))
        samples.append(device.read(STOP))
    return samples


def camera_errors(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    system = FakeCameraSystem(CLOCK)
    with pytest.MonkeyPatch.context() as patch:
        system.install(patch)
        camera = PiCamera(CLOCK)
        camera.open()
        samples = late_reads(camera, seconds)
        camera.close()
    fake = system.instances[0]
    truth = dict(zip(fake.sent, fake.mid_exposure_ns, strict=True))
    offset = realtime_offset_ns(CLOCK)
    stamps = np.array([s.taken_ns for s in samples])
    true = np.array([truth[s.value.sensor_timestamp_ns] + offset for s in samples])
    return stamps, stamps - true


class WireI2C(FakeI2C):
    """I2C on the wire: 9 bit times per byte, up to `stretch_s` of clock stretching on each
    transfer; notes when the middle of each burst's data bytes was on the wire."""

    def __init__(self, registers: Bno055Registers, hz: float, stretch_s: float = 0.0005):
        super().__init__(registers)
        self.bit_s, self.stretch_s, self.data_middles = 1 / hz, stretch_s, []

    def writeto_then_readfrom(self, address, out, in_, **kw) -> None:
        address_phase = 2 * 9 * self.bit_s + RNG.uniform(0, self.stretch_s)
        data_phase = (1 + len(in_)) * 9 * self.bit_s + RNG.uniform(0, self.stretch_s)
        time.sleep(address_phase)
        middle = CLOCK.realtime_ns() + round(data_phase / 2 * 1e9)
        super().writeto_then_readfrom(address, out, in_, **kw)
        time.sleep(data_phase)
        if len(in_) > 20:  # the sample's burst, not the once-a-second status read
            self.data_middles.append(middle)


def imu_errors(seconds: float, hz: float) -> tuple[np.ndarray, np.ndarray]:
    bus = WireI2C(Bno055Registers(lambda: ((0.0, 0.0, 9.8), (0.0, 0.0, 0.0))), hz)
    speed = Path(tempfile.mkdtemp()) / "clock-frequency"  # as the Pi's device tree gives it
    speed.write_bytes(round(hz).to_bytes(4, "big"))
    imu = Bno055Imu(CLOCK, bus=bus, i2c_speed_file=speed)
    imu.open()
    bus.data_middles.clear()
    samples = late_reads(imu, seconds)
    stamps = np.array([s.taken_ns for s in samples])
    return stamps, stamps - np.array(bus.data_middles)


class WirePort(FakeDynamixelPort):
    """A serial line at the port's baud behind a USB adapter with a 1 ms latency timer."""

    RETURN_DELAY_S = 0.0005

    def __init__(self, *args, **kw) -> None:
        super().__init__(*args, **kw)
        self.byte_s = 10 / self.baudrate
        self.sampled: list[int] = []

    def write(self, data) -> int:
        time.sleep(len(data) * self.byte_s)  # the request on the wire
        time.sleep(self.RETURN_DELAY_S)
        self.sampled.append(CLOCK.realtime_ns())  # the servo reads its position now
        written = super().write(data)
        time.sleep(len(self._rx) * self.byte_s + RNG.uniform(0, 0.001))  # reply, latency timer
        return written


def motor_errors(seconds: float) -> tuple[np.ndarray, np.ndarray]:
    servos = {1: FakeServo(CLOCK, motor_id=1, baud=57600)}
    ports: list[WirePort] = []

    def open_serial(port, baudrate, **kw):
        ports.append(WirePort(servos, port, baudrate, **kw))
        return ports[-1]

    with pytest.MonkeyPatch.context() as patch:
        patch.setattr(sdk.port_handler.serial, "Serial", open_serial)
        motor = DynamixelBodyMotor(CLOCK)
        motor.open()
        port = ports[-1]
        before = len(port.sampled)
        samples = late_reads(motor, seconds)
        sampled = port.sampled[before:]
        reads = [i for i, p in enumerate(port.packets[-len(sampled) :]) if p[7] == 0x02]
        motor.close()
    stamps = np.array([s.taken_ns for s in samples])
    return stamps, stamps - np.array([sampled[i] for i in reads])


def summary(errors_ns: np.ndarray) -> str:
    ms = np.abs(errors_ns) / 1e6
    return (
        f"median {np.median(errors_ns) / 1e6:+7.3f} ms, p99 |e| {np.percentile(ms, 99):6.3f} ms, "
        f"max |e| {ms.max():6.3f} ms"
    )


def grid_alignment(a: tuple[np.ndarray, np.ndarray], b: tuple[np.ndarray, np.ndarray]) -> str:
    """The drivers ran one after another: each stream's times are taken from its own start,
    as if the runs had been side by side."""
    ta, tb = a[0] - a[0][0], b[0] - b[0][0]
    grid = np.arange(max(ta[0], tb[0]), min(ta[-1], tb[-1]), 100_000_000)
    ia = np.searchsorted(ta, grid, side="right") - 1
    ib = np.searchsorted(tb, grid, side="right") - 1
    diff = np.abs(a[1][ia] - b[1][ib]) / 1e6
    return (
        f"p99 {np.percentile(diff, 99):6.3f} ms, max {diff.max():6.3f} ms ({len(grid)} grid times)"
    )


def main() -> None:
    parser = argparse.ArgumentParser()
    parser.add_argument("--seconds", type=float, default=10.0)
    args = parser.parse_args()
    streams = {
        "camera": camera_errors(args.seconds),
        "imu, I2C at 10 kHz": imu_errors(args.seconds, 10_000),
        "imu, I2C at 100 kHz": imu_errors(args.seconds, 100_000),
        "motor, 57600 baud": motor_errors(args.seconds),
    }
    print(
        f"timestamps: {args.seconds:g} s per driver, real clock, one read in five up to 30 ms late"
    )
    for name, (stamps, errors) in streams.items():
        print(f"timestamps: {name:20s} {len(stamps):4d} samples: {summary(errors)}")
    names = list(streams)
    for i, a in enumerate(names):
        for b in names[i + 1 :]:
            if a.startswith("imu") and b.startswith("imu"):
                continue
            print(f"timestamps: grid alignment {a} / {b}: {grid_alignment(streams[a], streams[b])}")


if __name__ == "__main__":
    main()
