"""The body servo's bus failing as it does on a robot, under the real dynamixel-sdk and the
real driver: lost and corrupted status packets, a hardware error, an adapter pulled out."""

import itertools
import threading

import dynamixel_sdk as sdk
import pytest

from devices.base import DeviceError
from devices.clock import ManualClock
from devices.fake.vendor.dynamixel import OVERLOAD, BusTrouble, FakeDynamixelPort, FakeServo
from devices.motor import DynamixelBodyMotor

STOP = threading.Event()


@pytest.fixture
def bus(monkeypatch):
    clock = ManualClock()
    servo = FakeServo(clock, motor_id=1, baud=57600)
    trouble = BusTrouble()
    monkeypatch.setattr(
        sdk.port_handler.serial,
        "Serial",
        lambda port, baudrate, **kw: FakeDynamixelPort({1: servo}, port, baudrate, trouble, **kw),
    )
    return clock, servo, trouble


def opened(clock) -> DynamixelBodyMotor:
    motor = DynamixelBodyMotor(clock)
    motor.open()
    return motor


@pytest.mark.parametrize("kind", ["lose", "corrupt"])
def test_a_lost_or_corrupt_status_packet_is_sent_again(bus, kind):
    clock, servo, trouble = bus
    motor = opened(clock)
    setattr(trouble, kind, 2)  # two in a row: the third attempt gets through
    motor.move_to_mm(10.0, 2.0)
    assert servo.get(116, 4) == 2048 + 800
    retries = motor.notices.drain()
    assert [n.kind for n in retries] == ["retry", "retry"]
    expected = "There is no status packet" if kind == "lose" else "Incorrect status packet"
    assert expected in retries[0].message and "write of 500 to 108" in retries[0].message


def test_three_lost_status_packets_are_one_line_not_a_hang(bus):
    clock, _servo, trouble = bus
    motor = opened(clock)
    trouble.lose = 3
    with pytest.raises(DeviceError, match=r"^motor: read of 132 failed .*no status packet"):
        motor.read(STOP)
    assert motor.read(STOP).value.position_ticks == 2048  # the next poll is answered


def test_a_hardware_error_is_read_named_once_and_the_poll_goes_on(bus):
    clock, servo, _ = bus
    motor = opened(clock)
    motor.move_to_mm(10.0, 2.0)
    clock.advance(1.0)
    servo.fail(OVERLOAD)
    held = [motor.read(STOP).value.position_ticks for _ in range(30)]
    motor.move_to_mm(0.0, 2.0)  # the write is taken; the body, torque off, does not move
    assert len(set(held)) == 1 and 2048 < held[0] < 2848
    faults = [n for n in motor.notices.drain() if n.kind == "fault"]
    assert len(faults) == 1 and "hardware error (overload)" in faults[0].message
    assert faults[0].fields == {"hardware_error_status": OVERLOAD}
    assert motor.hardware_error == OVERLOAD


def test_a_hardware_error_left_from_before_is_cleared_by_a_reboot_at_open(bus):
    clock, servo, _ = bus
    servo.fail(OVERLOAD)
    motor = opened(clock)
    assert servo.reboots == 1 and servo.table[64] == 1  # torque on again
    notes = motor.notices.drain()
    assert [n.kind for n in notes] == ["reconnect"] and "overload" in notes[0].message


def test_a_hardware_error_a_reboot_does_not_clear_is_refused_in_one_line(bus, monkeypatch):
    clock, servo, _ = bus
    servo.fail(OVERLOAD)
    monkeypatch.setattr(servo, "_handle", _rebooting_into(servo, OVERLOAD))
    with pytest.raises(DeviceError, match=r"^motor: .*hardware error \(overload\) that a reboot"):
        DynamixelBodyMotor(clock).open()


def _rebooting_into(servo: FakeServo, error_bits: int):
    handle = servo._handle

    def reboot_then_fail_again(instruction, params):
        answer = handle(instruction, params)
        if instruction == 0x08:
            servo.fail(error_bits)
        return answer

    return reboot_then_fail_again


def test_a_pulled_adapter_is_a_dropout_then_the_port_is_reopened(bus):
    clock, servo, trouble = bus
    motor = opened(clock)
    trouble.unplugged = True
    with pytest.raises(DeviceError, match=r"^motor: read of 132 failed \(SerialException: "):
        motor.read(STOP)
    with pytest.raises(DeviceError, match=r"^motor: cannot reopen /dev/ttyUSB0 .*reconnecting"):
        motor.read(STOP)
    trouble.unplugged = False
    assert motor.read(STOP).value.position_ticks == 2048  # not COMM_PORT_BUSY for ever
    assert [n.kind for n in motor.notices.drain()] == ["reconnect"]
    motor.move_to_mm(5.0, 1.0)
    assert servo.get(116, 4) == 2448


def test_polls_missed_while_the_adapter_was_out_are_not_made_up_in_a_burst(bus):
    clock, _servo, trouble = bus
    motor = opened(clock)
    [motor.read(STOP) for _ in range(5)]
    trouble.unplugged = True
    with pytest.raises(DeviceError):
        motor.read(STOP)
    clock.advance(2.0)
    trouble.unplugged = False
    after = [motor.read(STOP) for _ in range(5)]
    gaps_ms = [(b.taken_ns - a.taken_ns) / 1e6 for a, b in itertools.pairwise(after)]
    assert min(gaps_ms) > 20.0  # on the 21 Hz grid, not 40 polls at one instant


def test_an_adapter_still_out_when_the_session_ends_is_a_warning_not_a_failed_close(bus):
    clock, _servo, trouble = bus
    motor = opened(clock)
    trouble.unplugged = True
    with pytest.raises(DeviceError):
        motor.read(STOP)
    motor.close()  # the body cannot go to rest: said, and the port released
    notes = [n.message for n in motor.notices.drain() if n.kind == "warning"]
    assert len(notes) == 1 and notes[0].startswith("left where it was: motor: cannot reopen")
    assert motor._port is None


def test_an_adapter_pulled_during_the_reboot_at_open_is_one_line(bus, monkeypatch):
    clock, servo, trouble = bus
    servo.fail(OVERLOAD)
    handle = servo._handle

    def pulled_at_reboot(instruction, params):
        if instruction == 0x08:
            trouble.unplugged = True
        return handle(instruction, params)

    monkeypatch.setattr(servo, "_handle", pulled_at_reboot)
    with pytest.raises(DeviceError, match=r"^motor: (reboot|read of 70) failed"):
        DynamixelBodyMotor(clock).open()
