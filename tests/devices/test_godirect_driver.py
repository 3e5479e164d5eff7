"""The real belt driver over a fake godirect library."""

import threading

import pytest

from devices.base import DeviceError
from devices.belt import GoDirectBelt
from devices.clock import ManualClock
from devices.fake.vendor.godirect import FakeGdxRb, FakeGoDirectLibrary

STOP = threading.Event()
MS = 1_000_000


def belt_with(clock, **faults):
    device = FakeGdxRb(clock, **faults)
    library = FakeGoDirectLibrary([device])
    belt = GoDirectBelt(clock, transport="usb", library=library)
    return belt, device, library


def test_values_are_stamped_start_plus_i_periods():
    clock = ManualClock()
    belt, _device, library = belt_with(clock, batch=3)
    info = belt.open()
    assert library.made == [{"use_ble": False, "use_usb": True}]
    assert info.model == "GDX-RB 0K1012 (USB)" and info.serial == "0K1012"
    start = clock.realtime_ns()
    samples = [belt.read(STOP) for _ in range(60)]
    assert [s.taken_ns - start for s in samples] == [i * 50 * MS for i in range(60)]
    assert [s.value.force_n for s in samples] == pytest.approx([5.0 + 0.01 * i for i in range(60)])
    assert belt.late == belt.missing == 0 and belt.notices.drain() == []


def test_lost_packets_are_detected_and_later_stamps_stay_true():
    clock = ManualClock()
    belt, _device, _ = belt_with(clock, drop=set(range(20, 40)))  # 1 s of packets lost
    belt.open()
    start = clock.realtime_ns()
    samples = [belt.read(STOP) for _ in range(60)]
    forces = [s.value.force_n for s in samples]
    after = forces.index(pytest.approx(5.4))  # value 40 is the first after the gap
    assert after == 20
    assert samples[after].taken_ns - start == 40 * 50 * MS  # stamped as sample 40, not 20
    notices = belt.notices.drain()
    assert [n.kind for n in notices] == ["missing"] and notices[0].fields["lost"] == 20


def test_late_packets_are_reported_without_moving_stamps():
    clock = ManualClock()
    belt, _device, _ = belt_with(clock, late_s={10: 0.3})
    belt.open()
    start = clock.realtime_ns()
    samples = [belt.read(STOP) for _ in range(30)]
    assert [s.taken_ns - start for s in samples] == [i * 50 * MS for i in range(30)]
    # the late packet and the one queued behind it
    assert [n.kind for n in belt.notices.drain()] == ["late", "late"]


def test_a_dropout_reconnects_and_reanchors():
    clock = ManualClock()
    belt, device, _ = belt_with(clock, dead_after=10, dead_reads=1)
    belt.open()
    first = [belt.read(STOP) for _ in range(10)]
    resumed = belt.read(STOP)  # times out once, then the reopened belt answers
    assert device.opened == 2 and device.closed == 1 and belt.reconnects == 1
    assert [n.kind for n in belt.notices.drain()] == ["dropout", "reconnect"]
    assert resumed.taken_ns >= first[-1].taken_ns + 1000 * MS  # the 1 s timeout went by


def test_no_belt_fails_in_one_line_naming_the_udev_rule():
    belt = GoDirectBelt(ManualClock(), library=FakeGoDirectLibrary([]))
    with pytest.raises(DeviceError, match=r"belt: no Go Direct belt found over USB; .*08f7"):
        belt.open()


def test_close_stops_and_quits():
    clock = ManualClock()
    belt, device, library = belt_with(clock)
    belt.open()
    belt.read(STOP)
    belt.close()
    assert device.closed == 1 and library.quits == 1


def test_a_slow_reader_is_late_not_lossy():
    """The reading thread stalls 0.8 s: the backlog drains, no sample is lost, stamps stay."""
    clock = ManualClock()
    belt, _device, _ = belt_with(clock)
    belt.open()
    start = clock.realtime_ns()
    samples = [belt.read(STOP) for _ in range(10)]
    clock.advance(0.8)
    samples += [belt.read(STOP) for _ in range(40)]
    assert [s.taken_ns - start for s in samples] == [i * 50 * MS for i in range(50)]
    assert belt.missing == 0
    assert {n.kind for n in belt.notices.drain()} == {"late"}
