"""The real Dynamixel driver over the real dynamixel-sdk, on a fake protocol 2.0 serial port."""

import itertools
import threading

import dynamixel_sdk as sdk
import pytest

from devices.base import DeviceError
from devices.clock import NS_PER_S, ManualClock
from devices.fake.vendor.dynamixel import FakeDynamixelPort, FakeServo, crc16
from devices.motor import DynamixelBodyMotor, MotorCalibration

STOP = threading.Event()


@pytest.fixture
def bus(monkeypatch):
    clock = ManualClock()
    servos = {1: FakeServo(clock, motor_id=1, baud=57600)}
    ports = []

    def open_serial(port, baudrate, **kw):
        if port != "/dev/ttyUSB0":
            raise OSError(2, f"could not open port {port}: No such file or directory")
        ports.append(FakeDynamixelPort(servos, port, baudrate, **kw))
        return ports[-1]

    monkeypatch.setattr(sdk.port_handler.serial, "Serial", open_serial)
    return clock, servos[1], ports


def test_crc_matches_the_sdk():
    data = bytes([0xFF, 0xFF, 0xFD, 0x00, 0x01, 0x07, 0x00, 0x02, 0x84, 0x00, 0x04, 0x00])
    assert crc16(data) == sdk.PacketHandler(2.0).updateCRC(0, list(data), len(data))


def test_open_sets_time_based_position_mode_with_torque_off_first(bus):
    clock, servo, _ports = bus
    motor = DynamixelBodyMotor(clock)
    info = motor.open()
    assert info.model == "Dynamixel model 1060, firmware v45, 57600 baud"
    assert servo.writes[:4] == [(64, 0), (10, 0x04), (11, 3), (64, 1)]
    assert servo.table[10] & 0x04 and servo.table[64] == 1


def test_a_breath_writes_the_profile_and_the_position_follows_it(bus):
    clock, servo, _ = bus
    cal = MotorCalibration(rest_ticks=2048, mm_per_tick=0.0125)
    motor = DynamixelBodyMotor(clock, calibration=cal)
    motor.open()
    motor.move_to_mm(17.0, 4.0)
    assert servo.writes[-3:] == [(108, 1000), (112, 4000), (116, 3408)]
    samples = [motor.read(STOP) for _ in range(int(4.2 * 21))]
    ticks = [s.value.position_ticks for s in samples]
    halfway = samples[42].value  # 2 s into a 4 s move
    assert halfway.position_ticks == pytest.approx((2048 + 3408) / 2, abs=10)
    assert ticks[-1] == 3408 and samples[-1].value.position_mm == pytest.approx(17.0)
    assert all(b >= a for a, b in itertools.pairwise(ticks))
    assert {s.value.goal_ticks for s in samples} == {3408}
    gaps = {b.taken_ns - a.taken_ns for a, b in itertools.pairwise(samples)}
    assert gaps == {round(NS_PER_S / 21)}


def test_close_returns_to_rest_and_restores_torque(bus):
    clock, servo, ports = bus
    motor = DynamixelBodyMotor(clock, rest_move_s=1.5)
    motor.open()
    motor.move_to_mm(17.0, 1.0)
    clock.advance(1.0)
    motor.close()
    assert servo.present() == 2048
    assert (116, 2048) in servo.writes and servo.writes[-1] == (64, 0)  # torque as found
    assert not ports[-1].is_open


def test_wrong_id_baud_or_port_fail_in_one_line(bus):
    clock, _servo, _ = bus
    with pytest.raises(DeviceError, match=r"motor: no Dynamixel with id 3 on /dev/ttyUSB0"):
        DynamixelBodyMotor(clock, motor_id=3).open()
    with pytest.raises(DeviceError, match=r"at 1000000 baud"):
        DynamixelBodyMotor(clock, baud=1_000_000).open()
    with pytest.raises(DeviceError, match=r"motor: cannot open /dev/ttyACM7 .*udev"):
        DynamixelBodyMotor(clock, port="/dev/ttyACM7").open()


def test_eeprom_write_with_torque_on_is_reported(bus):
    clock, _servo, _ = bus
    motor = DynamixelBodyMotor(clock)
    motor.open()
    with pytest.raises(DeviceError, match="refused"):
        motor._write((10, 1), 0)
