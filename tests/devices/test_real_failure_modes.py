"""How the real vendor libraries fail, and what the drivers do about it (issue: ready for the
real robot). Each fake fails the way its library's source shows the real one failing:
cython-hidapi's OSError under godirect, a servo firmware that ignores a Drive Mode bit, an I2C
controller that corrupts a clock-stretched byte without raising, picamera2's readout stamps."""

from __future__ import annotations

import itertools
import sys
import threading

import dynamixel_sdk as sdk
import numpy as np
import pytest

from devices.base import DeviceError
from devices.belt import GoDirectBelt
from devices.camera import PiCamera
from devices.clock import ManualClock, ScaledClock
from devices.fake.vendor.bno055 import Bno055Registers, FakeI2C
from devices.fake.vendor.dynamixel import FakeDynamixelPort, FakeServo
from devices.fake.vendor.godirect import FakeGdxRb, FakeGoDirectLibrary
from devices.imu import Bno055Imu
from devices.motor import DynamixelBodyMotor
from tests.devices.fakes.picamera2 import FakeCameraSystem

STOP = threading.Event()
MS = 1_000_000


def value_index(force_n: float) -> int:
    """The fake belt's value i is 5.0 + 0.01 i: which sample a value is."""
    return round((force_n - 5.0) / 0.01)


# -- 2. the belt's USB cable pulled -----------------------------------------------------------


def test_a_pulled_usb_cable_reconnects_and_the_session_goes_on():
    clock = ManualClock()
    device = FakeGdxRb(clock, unplug_at=(40, 3.0))  # 2 s in, out for 3 s
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    samples = [belt.read(STOP) for _ in range(80)]
    assert all(s is not None for s in samples)
    kinds = [n.kind for n in belt.notices.drain()]
    assert kinds[0] == "dropout" and kinds[-1] == "reconnect" and belt.reconnects == 1
    assert device.open_failures == 1 and device.opened == 2  # udev's first refusal was retried
    gap = max(b.taken_ns - a.taken_ns for a, b in itertools.pairwise(samples))
    assert gap >= 3000 * MS  # the 3 s without a cable show as a gap, not as shifted stamps
    after = samples[41]
    assert abs(after.taken_ns - device.true_realtime_ns(1, value_index(after.value.force_n))) < (
        5 * MS
    )


def test_an_open_that_fails_while_udev_applies_permissions_is_retried_at_open():
    clock = ManualClock()
    device = FakeGdxRb(clock)
    device._needs_udev = True  # plugged in a moment ago
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    info = belt.open()
    assert info.model == "GDX-RB 0K1012 (USB)" and device.open_failures == 1


# -- 3. BLE -----------------------------------------------------------------------------------


def test_ble_is_refused_in_one_line_naming_the_reason():
    with pytest.raises(DeviceError, match=r"belt: BLE is not supported: .*bleak.*; use USB"):
        GoDirectBelt(ManualClock(), transport="ble", library=FakeGoDirectLibrary([]))


# -- 4. belt sample times from arrivals -------------------------------------------------------


def belt_stamp_errors_ms(seed: int) -> np.ndarray:
    """Stamp errors after the first 2 s, on a link with 1-40 ms latency, a start delay and a
    0.3 s loss."""
    rng = np.random.default_rng(seed)
    latency = rng.uniform(0.001, 0.040, 2000)
    clock = ManualClock()
    device = FakeGdxRb(
        clock, latency_s=lambda j: latency[j], first_sample_s=0.05, drop=set(range(300, 306))
    )
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    samples = [belt.read(STOP) for _ in range(800)]
    truth = np.array([device.true_realtime_ns(0, value_index(s.value.force_n)) for s in samples])
    stamps = np.array([s.taken_ns for s in samples])
    later = truth >= truth[0] + 2000 * MS
    return np.abs(stamps - truth)[later] / MS


@pytest.mark.parametrize("seed", range(3))
def test_belt_stamps_from_arrivals_stay_within_5_ms(seed):
    errors = belt_stamp_errors_ms(seed)
    assert len(errors) > 700 and errors.max() < 5.0


def drifting_belt(seed: int, drift_ppm: float) -> tuple[ManualClock, FakeGdxRb, GoDirectBelt]:
    """Issue 23's link: 1-40 ms of latency, 5% of packets lost at random, a belt clock off
    by `drift_ppm`."""
    rng = np.random.default_rng(seed)
    latency = rng.uniform(0.001, 0.040, 3000)
    lost = {int(i) for i in np.flatnonzero(rng.random(3000) < 0.05) if i > 0}
    clock = ManualClock()
    device = FakeGdxRb(
        clock, latency_s=lambda j: latency[j], first_sample_s=0.05, drop=lost, drift_ppm=drift_ppm
    )
    return clock, device, GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))


def test_belt_stamps_follow_a_drifting_belt_clock_within_5_ms():
    """A crystal 2000 ppm off gains 20 ms in 10 s: the driver's line fits that drift, so the
    stamps stay within 5 ms at p99 after 2 s, over four links of 80 s at +/-2000 ppm, and no
    loss is reported that did not happen (the offset alone, the previous round's, was off by
    20 ms at p99 and reported false losses: bench/bench_belt_timing.py)."""
    errors = []
    for seed, drift_ppm in [(0, 2000.0), (1, -2000.0), (2, 2000.0), (3, -2000.0)]:
        _, device, belt = drifting_belt(seed, drift_ppm)
        belt.open()
        samples = [belt.read(STOP) for _ in range(1600)]  # 80 s
        indices = [value_index(s.value.force_n) for s in samples]
        truth = np.array([device.true_realtime_ns(0, i) for i in indices])
        later = truth >= truth[0] + 2000 * MS
        errors += list(np.abs(np.array([s.taken_ns for s in samples]) - truth)[later] / MS)
        assert belt.missing == indices[-1] + 1 - len(indices)  # exactly the samples lost
    assert len(errors) > 6000 and np.percentile(errors, 99) < 5.0


def test_a_chrony_step_moves_belt_stamps_with_the_clock_and_loses_nothing():
    """Realtime stepped 1 s ahead mid-session, as chrony's makestep does: arrivals are on the
    monotonic clock, so the step is not a 1 s late packet (20 samples 'lost'); stamps
    after it follow the stepped realtime clock, as every other stream's do."""
    clock = ManualClock()
    device = FakeGdxRb(clock)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    before = [belt.read(STOP) for _ in range(100)]
    clock.step_realtime(1.0)
    after = [belt.read(STOP) for _ in range(100)]
    indices = [value_index(s.value.force_n) for s in before + after]
    assert indices == list(range(200)) and belt.missing == 0
    assert [n.kind for n in belt.notices.drain()] == []
    steps = np.diff([s.taken_ns for s in before + after])
    assert set(steps[:99]) == {50 * MS} and steps[99] == 1050 * MS
    assert after[-1].taken_ns == device.true_realtime_ns(0, 199)


# -- 5. the body servo ------------------------------------------------------------------------


@pytest.fixture
def servo_bus(monkeypatch):
    clock = ManualClock()
    servos = {1: FakeServo(clock, motor_id=1, baud=57600)}
    monkeypatch.setattr(
        sdk.port_handler.serial,
        "Serial",
        lambda port, baudrate, **kw: FakeDynamixelPort(servos, port, baudrate, **kw),
    )
    return clock, servos[1]


def test_old_servo_firmware_is_refused_in_one_line(servo_bus):
    clock, servo = servo_bus
    servo.firmware = 41  # before v42 the time-based profile bit is ignored
    with pytest.raises(DeviceError, match=r"motor: firmware v41 .* time-based profile.*v42"):
        DynamixelBodyMotor(clock).open()
    assert servo.table[64] == 0  # torque left off, the body never moved


def test_drive_mode_is_read_back_and_a_reversed_mounting_is_set(servo_bus):
    clock, servo = servo_bus
    info = DynamixelBodyMotor(clock, reversed_mounting=True).open()
    assert servo.table[10] & 0x05 == 0x05  # time-based profile and reverse mode
    assert info.details["firmware"] == 45 and "firmware v45" in info.model


def test_a_drive_mode_that_does_not_stick_is_refused(servo_bus):
    clock, servo = servo_bus
    servo.drive_mode_mask = 0x01  # a servo that keeps only bit 0
    with pytest.raises(DeviceError, match=r"motor: Drive Mode reads back 0x00, want 0x04"):
        DynamixelBodyMotor(clock).open()


def test_goals_outside_the_position_limits_and_long_profiles_are_refused(servo_bus):
    clock, servo = servo_bus
    servo.set_limits(1000, 3000)
    motor = DynamixelBodyMotor(clock)
    motor.open()
    with pytest.raises(DeviceError, match=r"motor: goal 3408 ticks .* limits 1000-3000"):
        motor.move_to_mm(17.0, 4.0)
    with pytest.raises(DeviceError, match=r"motor: a 40.0 s move .* \(32.737 s\)"):
        motor.move_to_mm(5.0, 40.0)
    assert all(address != 116 for address, _ in servo.writes[-3:])  # no goal was sent


def test_a_baud_rate_the_sdk_cannot_set_is_refused_in_one_line(servo_bus):
    clock, _servo = servo_bus
    with pytest.raises(DeviceError, match=r"motor: 4500000 baud .* dynamixel-sdk supports"):
        DynamixelBodyMotor(clock, baud=4_500_000).open()


# -- 6. the IMU on a Pi's I2C -----------------------------------------------------------------


MOTION = ((0.12, -0.34, 0.9), (0.05, -0.025, 0.015))


def test_the_imu_reads_each_sample_in_one_burst_and_its_gyro_once_more():
    bus = FakeI2C(Bno055Registers(lambda: MOTION))
    imu = Bno055Imu(ManualClock(), bus=bus)
    imu.open()
    before = bus.transfers
    samples = [imu.read(STOP) for _ in range(24)]
    assert bus.transfers - before == 2 * 24 + 1  # burst and gyro a sample, status once a second
    assert samples[-1].value.linear_acceleration == pytest.approx(MOTION[0], abs=0.005)
    assert samples[-1].value.angular_velocity == pytest.approx(MOTION[1], abs=0.002)


def test_corrupted_bytes_that_raise_nothing_are_dropped_and_counted():
    bus = FakeI2C(Bno055Registers(lambda: MOTION))
    imu = Bno055Imu(ManualClock(), bus=bus)
    imu.open()
    bus.corrupt_every = 5  # the MSB of a byte lost to clock stretching, no error raised
    bus.corrupt_bytes = (0x29,)  # linear acceleration x's high byte (the gyro's: its own test)
    samples = [imu.read(STOP) for _ in range(50)]
    for s in samples:
        assert s.value.linear_acceleration == pytest.approx(MOTION[0], abs=0.005)
        assert s.value.angular_velocity == pytest.approx(MOTION[1], abs=0.002)
    assert imu.implausible == len(bus.flips) > 5
    notices = imu.notices.drain()
    assert {n.kind for n in notices} == {"implausible"}
    assert sum(n.fields["count"] for n in notices) == imu.implausible


# -- 7. camera stamps at mid-exposure ---------------------------------------------------------


def test_camera_frames_are_stamped_at_mid_exposure(monkeypatch):
    clock = ScaledClock(speed=10)
    system = FakeCameraSystem(clock)
    system.install(monkeypatch)
    camera = PiCamera(clock)
    camera.open()
    frames = [camera.read(STOP) for _ in range(30)]
    camera.close()
    cam = system.instances[0]
    offset = clock.realtime_ns() - clock.monotonic_ns()
    for frame, mid in zip(frames, cam.mid_exposure_ns, strict=False):
        assert abs(frame.taken_ns - (mid + offset)) < 2 * MS
    exposures = {s - m for s, m in zip(cam.sent, cam.mid_exposure_ns, strict=False)}
    assert len(exposures) > 3  # per-frame exposure, read from each frame's metadata


# -- 1. picamera2 on Bookworm with the wrong numpy --------------------------------------------


@pytest.mark.parametrize(
    "raised",
    [
        'ValueError("numpy.dtype size changed, may indicate binary incompatibility. '
        'Expected 96 from C header, got 88 from PyObject")',
        'ImportError("numpy.core.multiarray failed to import")',  # the old C API's import_array
    ],
    ids=["dtype size", "multiarray"],
)
def test_a_numpy_abi_mismatch_names_the_cause_and_the_fix(monkeypatch, tmp_path, raised):
    (tmp_path / "picamera2").mkdir()
    (tmp_path / "picamera2" / "__init__.py").write_text(f"raise {raised}\n")
    monkeypatch.syspath_prepend(str(tmp_path))
    monkeypatch.delitem(sys.modules, "picamera2", raising=False)
    with pytest.raises(DeviceError) as caught:
        PiCamera(ManualClock()).open()
    message = str(caught.value)
    assert "numpy" in message and "pip install 'numpy<2'" in message
    assert "apt install python3-picamera2" not in message


def test_a_backlog_before_the_first_fresh_packet_is_timed_by_it():
    """The belt starts at open; the recorder's first read comes 2 s later (other devices
    were opening), so 40 packets wait in the buffer and arrive at once. They are stamped
    from the first packet the reader had to wait for, not at their arrival."""
    clock = ManualClock()
    device = FakeGdxRb(clock, latency_s=lambda _j: 0.002)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    clock.advance(2.0)
    samples = [belt.read(STOP) for _ in range(60)]
    truth = [device.true_realtime_ns(0, value_index(s.value.force_n)) for s in samples]
    errors_ms = [abs(s.taken_ns - t) / MS for s, t in zip(samples, truth, strict=True)]
    assert max(errors_ms) < 3.0


def test_a_dropout_right_after_a_late_packet_keeps_the_session_going():
    """A packet late enough to wait for the next one, then a timeout: the held values are
    stamped on the old timing before the reconnect resets it (this once raised IndexError)."""
    clock = ManualClock()
    device = FakeGdxRb(clock, late_s={10: 0.1}, dead_after=11, dead_reads=1)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    samples = [belt.read(STOP) for _ in range(30)]
    assert all(s is not None for s in samples)
    stamps = [s.taken_ns for s in samples]
    assert stamps == sorted(stamps) and belt.reconnects == 1 and belt.missing == 0


def test_an_oserror_while_restarting_the_belt_is_retried_not_fatal():
    """godirect's `start()` writes a command through cython-hidapi, which raises OSError when
    the device goes mid-command: after a dropout, that is one failed reconnect (retried in
    2 s), not the end of the session."""
    clock = ManualClock()
    device = FakeGdxRb(clock, dead_after=10, dead_reads=1)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    device.start_errors = 1  # the first start after the dropout
    samples = [belt.read(STOP) for _ in range(20)]
    assert [value_index(s.value.force_n) for s in samples] == [*range(10), *range(10)]
    kinds = [n.kind for n in belt.notices.drain()]
    assert kinds == ["dropout", "retry", "reconnect"] and belt.reconnects == 1
    assert device.closed == 2  # after the dropout, and after the failed start


def test_an_oserror_while_opening_the_belt_is_one_line_after_a_retry():
    clock = ManualClock()
    device = FakeGdxRb(clock, start_errors=2)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    with pytest.raises(DeviceError, match=r"^belt: GDX-RB 0K1012 failed while starting \(OSError"):
        belt.open()
    assert device.closed == 2


def test_a_packet_cut_short_is_counted_and_its_sample_lost_not_misplaced():
    """godirect's parser raises struct.error on a packet shorter than its value count: the
    driver counts it, and the next packet's time says a sample is missing, so every later
    sample keeps its own index and time."""
    clock = ManualClock()
    device = FakeGdxRb(clock, cut_short={10: 0})
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    samples = [belt.read(STOP) for _ in range(40)]
    indices = [value_index(s.value.force_n) for s in samples]
    assert indices == [*range(10), *range(11, 41)]
    assert [s.taken_ns for s in samples] == [device.true_realtime_ns(0, i) for i in indices]
    assert belt.corrupt == 1 and belt.missing == 1
    assert [n.kind for n in belt.notices.drain()] == ["missing", "corrupt"]  # tallies last


def test_a_run_of_packets_cut_short_is_a_dropout_and_the_belt_reconnects():
    """A link that garbles every packet would otherwise keep `read()` in a loop of struct
    errors: 20 in a row (1 s) are a dropout, and the belt is opened again."""
    clock = ManualClock()
    device = FakeGdxRb(clock, cut_short={i: 0 for i in range(10, 10_000)})
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    samples = [belt.read(STOP) for _ in range(20)]
    assert [value_index(s.value.force_n) for s in samples] == [*range(10), *range(10)]
    notices = belt.notices.drain()
    assert [n.kind for n in notices] == ["dropout", "reconnect", "corrupt"]  # tallied: one
    assert notices[-1].fields == {"count": 20} and notices[-1].message.startswith("20 packet(s)")
    assert belt.corrupt == 20 and belt.reconnects == 1


def test_a_stop_that_fails_still_closes_the_belt():
    """godirect's `stop()` writes a command, which fails on a vanished device: the handle is
    closed all the same, so hidapi does not keep it."""
    clock = ManualClock()
    device = FakeGdxRb(clock)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()

    def refuse() -> bool:
        raise OSError("write error")

    device.stop = refuse
    belt.close()
    assert device.closed == 1
    assert [n.kind for n in belt.notices.drain()] == ["warning"]
