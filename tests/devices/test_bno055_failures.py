"""The BNO055's buses failing as they do on a Pi, under the real adafruit library and the
real driver: a flipped bit the range check cannot see, UART replies cut short or refused, a
sensor still booting when it is opened, and a bus too slow for the rate."""

import itertools
import threading

import pytest

from devices.base import DeviceError
from devices.clock import ManualClock
from devices.fake.vendor.bno055 import (
    ACC,
    GRV,
    GYRO,
    LIA,
    QUA,
    Bno055Registers,
    FakeI2C,
    FakeUart,
)
from devices.imu import BURST_START, Bno055Imu

STOP = threading.Event()
MOTION = ((0.12, -0.34, 0.9), (0.05, -0.025, 0.015))


def opened(bus, clock=None, **kw) -> Bno055Imu:
    imu = Bno055Imu(clock or ManualClock(), bus=bus, **kw)
    imu.open()
    return imu


def assert_exact(samples):
    for s in samples:
        assert s.value.linear_acceleration == pytest.approx(MOTION[0], abs=0.005)
        assert s.value.angular_velocity == pytest.approx(MOTION[1], abs=0.002)


@pytest.mark.parametrize(
    "byte",
    [LIA, LIA + 3, ACC + 2, GRV + 4, QUA, GYRO, GYRO + 1, LIA + 1],
    ids=[
        "lia-x-low",
        "lia-y-high",
        "acc-y-low",
        "grv-z-low",
        "qua-w-low",
        "gyr-x-low",
        "gyr-x-high",
        "lia-x-high",
    ],
)
def test_a_flipped_bit_is_caught_and_the_sample_read_again(byte):
    """Bit 7 of a low byte is +1.28 m/s^2 or +8 dps, within range: only the fusion outputs'
    agreement, or the gyro's second read, can tell."""
    bus = FakeI2C(Bno055Registers(lambda: MOTION))
    imu = opened(bus)
    bus.corrupt_every, bus.corrupt_bytes = 5, (byte,)
    assert_exact([imu.read(STOP) for _ in range(60)])
    in_bursts = sum(start == BURST_START for start, _ in bus.flips)
    assert in_bursts > 10
    in_gyro = GYRO <= byte < GYRO + 6  # settled by the gyro's reads, no sample lost
    assert imu.implausible == (0 if in_gyro else in_bursts)


def test_a_uart_reply_cut_short_is_retried_not_a_struct_error():
    uart = FakeUart(Bno055Registers(lambda: MOTION))
    imu = opened(uart, transport="uart")
    uart.short_every = 5
    samples = [imu.read(STOP) for _ in range(30)]
    assert_exact(samples)
    assert uart.shorts > 5 and imu.retried == uart.shorts


def test_uart_error_replies_are_retried_then_one_line_and_reading_resumes():
    uart = FakeUart(Bno055Registers(lambda: MOTION))
    imu = opened(uart, transport="uart")
    uart.error_every = 1  # every reply 0xEE 0x07: the library's 3 tries, then ours
    with pytest.raises(DeviceError, match=r"^imu: 4 reads in a row failed \(UART read error: 7\)"):
        imu.read(STOP)
    uart.error_every = 0
    assert_exact([imu.read(STOP)])


def test_a_sensor_still_booting_is_opened_on_a_later_attempt():
    bus = FakeI2C(Bno055Registers(lambda: MOTION))
    bus.failing = lambda: bus.failures < 2  # its first two transfers are NACKed
    imu = opened(bus)
    notes = imu.notices.drain()
    assert [n.message for n in notes] == [
        "opening the BNO055 at I2C address 0x28 failed (No I2C device at address: 0x28)"
    ]
    assert_exact([imu.read(STOP)])


def test_a_sensor_that_never_answers_is_one_line_naming_the_attempts():
    bus = FakeI2C(Bno055Registers(lambda: MOTION))
    bus.failing = lambda: True
    with pytest.raises(DeviceError, match=r"^imu: no BNO055 at I2C address 0x28 after 3 attempts"):
        opened(bus)


@pytest.mark.parametrize(("hz", "warned"), [(10_000, True), (100_000, False)])
def test_an_i2c_bus_too_slow_for_the_rate_is_a_warning_at_open(tmp_path, hz, warned):
    speed = tmp_path / "clock-frequency"
    speed.write_bytes(hz.to_bytes(4, "big"))
    imu = opened(FakeI2C(Bno055Registers(lambda: MOTION)), i2c_speed_file=speed)
    notes = [n.message for n in imu.notices.drain() if n.kind == "warning"]
    assert notes == (
        [
            "I2C at 10 kHz takes 50 ms of each 41.7 ms sample; use i2c-gpio at "
            "100 kHz or the UART (docs/pi-setup.md)"
        ]
        if warned
        else []
    )


def test_the_i2c_gpio_bus_is_recognised_and_named(tmp_path):
    (tmp_path / "i2c-gpio,delay-us").write_bytes((2).to_bytes(4, "big"))  # as the overlay sets
    imu = Bno055Imu(
        ManualClock(),
        bus=FakeI2C(Bno055Registers(lambda: MOTION)),
        i2c_speed_file=tmp_path / "clock-frequency",
    )
    info = imu.open()
    assert info.model == "BNO055 (i2c-gpio, 2 us delay)"
    assert info.details["i2c_gpio_delay_us"] == 2 and info.details["i2c_hz"] is None


def test_polls_missed_in_an_outage_are_not_made_up_in_a_burst():
    """After a second without reads the next poll comes at once and the rest on the 24 Hz
    grid; catching up would stamp 24 samples within the same instant."""
    clock = ManualClock()
    imu = opened(FakeI2C(Bno055Registers(lambda: MOTION)), clock=clock)
    before = [imu.read(STOP) for _ in range(10)]
    clock.advance(1.0)
    after = [imu.read(STOP) for _ in range(5)]
    gaps_ms = [(b.taken_ns - a.taken_ns) / 1e6 for a, b in itertools.pairwise(after)]
    assert after[0].taken_ns - before[-1].taken_ns > 900e6
    assert min(gaps_ms) > 20.0
