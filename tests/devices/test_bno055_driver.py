"""The real BNO055 driver over the real adafruit library, on a fake register map."""

import itertools
import math
import threading

import pytest

from devices.base import DeviceError
from devices.clock import NS_PER_S, ManualClock
from devices.fake.vendor.bno055 import MODE, Bno055Registers, FakeI2C, FakeUart
from devices.imu import BURST_START, Bno055Imu

STOP = threading.Event()
MOTION = ((0.12, -0.34, 9.0), (0.5, -0.25, 0.015))


def registers():
    return Bno055Registers(lambda: MOTION, calibration=(3, 2, 1, 0))


@pytest.mark.parametrize("transport", ["i2c", "uart"])
def test_reads_linear_acceleration_and_gyro_in_si_units(transport):
    regs = registers()
    bus = FakeI2C(regs) if transport == "i2c" else FakeUart(regs)
    imu = Bno055Imu(ManualClock(), transport=transport, bus=bus)
    info = imu.open()
    assert info.model == f"BNO055 ({transport.upper()})"  # no I2C speed file here
    assert regs.mode == 0x0C  # NDOF
    assert (MODE, 0x0C) in regs.writes
    sample = imu.read(STOP)
    lin, gyro = sample.value.linear_acceleration, sample.value.angular_velocity
    assert lin == pytest.approx(MOTION[0], abs=0.005)  # 1/100 m/s^2 resolution
    assert gyro == pytest.approx(MOTION[1], abs=math.radians(1 / 16))  # rad/s, not dps
    c = sample.value.calibration
    assert (c.system, c.gyro, c.accel, c.mag) == (3, 2, 1, 0)


def test_reads_are_paced_and_stamped_at_their_midpoint():
    clock = ManualClock()
    imu = Bno055Imu(clock, bus=FakeI2C(registers()))
    imu.open()
    samples = [imu.read(STOP) for _ in range(48)]
    gaps = {b.taken_ns - a.taken_ns for a, b in itertools.pairwise(samples)}
    assert gaps == {round(NS_PER_S / 24)}


def test_transient_bus_errors_are_retried_and_counted():
    bus = FakeI2C(registers())
    imu = Bno055Imu(ManualClock(), bus=bus)
    imu.open()
    bus.fail_every = 7
    samples = [imu.read(STOP) for _ in range(50)]
    assert all(s.value.linear_acceleration == pytest.approx(MOTION[0], abs=0.005) for s in samples)
    assert bus.failures > 5 and imu.retried == bus.failures


def test_a_dead_bus_fails_in_one_line():
    bus = FakeI2C(registers())
    imu = Bno055Imu(ManualClock(), bus=bus)
    imu.open()
    bus.fail_every = 1
    with pytest.raises(DeviceError, match=r"imu: 4 reads in a row failed"):
        imu.read(STOP)


def test_wrong_address_fails_before_the_session_in_one_line():
    imu = Bno055Imu(ManualClock(), address=0x29, bus=FakeI2C(registers()))
    with pytest.raises(DeviceError, match=r"imu: no BNO055 at I2C address 0x29 .*i2cdetect"):
        imu.open()


def test_the_i2c_bus_speed_is_reported_and_a_reset_sensor_is_set_back_to_ndof(tmp_path):
    speed = tmp_path / "clock-frequency"
    speed.write_bytes((10_000).to_bytes(4, "big"))  # dtparam=i2c_arm_baudrate=10000
    regs = registers()
    imu = Bno055Imu(ManualClock(), bus=FakeI2C(regs), i2c_speed_file=speed)
    assert imu.open().model == "BNO055 (I2C at 10 kHz)"
    imu.read(STOP)
    regs.pages[0][MODE] = 0x00  # a brown-out: back in CONFIG mode, all outputs zero
    samples = [imu.read(STOP) for _ in range(24)]
    assert regs.mode == 0x0C
    assert all(s.value.linear_acceleration[2] > 8 for s in samples)  # no zeros recorded
    notes = [n.message for n in imu.notices.drain()]
    assert notes[1:] == [
        "found in mode 0x00; set back to NDOF",
        "1 sample(s) dropped: values the BNO055 cannot produce, or fusion outputs that "
        "disagree (a corrupted byte on the bus?)",
    ]  # after the warning that 10 kHz is too slow


class SlowI2C(FakeI2C):
    """A bus on which every transaction takes 10 ms of the manual clock."""

    def __init__(self, registers, clock):
        super().__init__(registers)
        self.clock = clock

    def writeto_then_readfrom(self, *args, **kwargs):
        self.clock.advance(0.010)
        super().writeto_then_readfrom(*args, **kwargs)


def test_a_sample_is_stamped_at_the_midpoint_of_its_own_read():
    clock = ManualClock()
    bus = SlowI2C(registers(), clock)
    imu = Bno055Imu(clock, bus=bus)
    imu.open()
    starts = []
    original = bus.writeto_then_readfrom

    def noting(address, out, in_, **kw):
        if bytes(out)[0] == BURST_START:  # the sample's burst, not the status or gyro read
            starts.append(clock.realtime_ns())
        original(address, out, in_, **kw)

    bus.writeto_then_readfrom = noting
    samples = [imu.read(STOP) for _ in range(30)]
    assert len(starts) == 30
    assert [s.taken_ns - t for s, t in zip(samples, starts, strict=True)] == [5_000_000] * 30


class WireI2C(FakeI2C):
    """A 10 kHz bus on the manual clock: the register address (2 bytes, 1.8 ms), then the
    read's address byte and the data (9 bits a byte); notes when the middle data byte passed."""

    def __init__(self, registers, clock):
        super().__init__(registers)
        self.clock, self.middles = clock, []

    def writeto_then_readfrom(self, address, out, in_, **kwargs):
        self.clock.advance(2 * 9 / 10_000)
        data_s = (1 + len(in_)) * 9 / 10_000
        if len(in_) > 20:  # the sample's burst, not the once-a-second status read
            self.middles.append(self.clock.realtime_ns() + round(data_s / 2 * 1e9))
        super().writeto_then_readfrom(address, out, in_, **kwargs)
        self.clock.advance(data_s)


def test_on_a_known_bus_speed_the_stamp_is_the_middle_of_the_data_bytes(tmp_path):
    """At 10 kHz a burst takes 40 ms; the midpoint would be 0.9 ms early (the address goes out
    first). With the bus speed known, the stamp is when the middle data byte passed."""
    speed = tmp_path / "clock-frequency"
    speed.write_bytes((10_000).to_bytes(4, "big"))
    clock = ManualClock()
    bus = WireI2C(registers(), clock)
    imu = Bno055Imu(clock, bus=bus, i2c_speed_file=speed)
    imu.open()
    bus.middles.clear()
    samples = [imu.read(STOP) for _ in range(30)]
    errors = [s.taken_ns - m for s, m in zip(samples, bus.middles, strict=True)]
    assert max(abs(e) for e in errors) <= 1_000  # within a microsecond (integer rounding)
