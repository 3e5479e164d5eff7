"""The belt's USB link failing as godirect over hidapi fails, under the real driver: a reader
held up past hidapi's 30-report queue, several belts on one host, a stop and a close that
block, and a close while a read is in flight."""

import threading

import numpy as np
import pytest

from devices.base import DeviceError
from devices.belt import GoDirectBelt
from devices.clock import NS_PER_S, ManualClock
from devices.fake.vendor.godirect import FakeGdxRb, FakeGoDirectLibrary
from devices.simulated_time import SimulatedClock

STOP = threading.Event()
MS = 1_000_000


def index_of(force_n: float) -> int:
    return round((force_n - 5.0) / 0.01)


@pytest.mark.parametrize("seed", range(5))
def test_a_reader_held_up_past_the_usb_queue_loses_the_oldest_and_places_the_rest(seed):
    """3 s without a read: 60 packets sent, hidapi keeps the newest 30. They are stamped at
    their own times (within the fit's error on a 1-40 ms link; before, 1.45 s early), and the
    ones the queue dropped are counted as missing, not closed up."""
    clock = ManualClock()
    rng = np.random.default_rng(seed)
    latency = rng.uniform(0.001, 0.040, 2000)
    device = FakeGdxRb(clock, latency_s=lambda j: latency[j])
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    samples = [belt.read(STOP) for _ in range(100)]  # 5 s: the timing is anchored
    clock.advance(3.0)
    samples += [belt.read(STOP) for _ in range(100)]
    indices = [index_of(s.value.force_n) for s in samples]
    assert device.overflowed >= 29 and indices[100] == 100 + device.overflowed  # the oldest
    truth = [device.true_realtime_ns(0, i) for i in indices]
    errors_ms = np.abs(np.array([s.taken_ns for s in samples]) - truth) / MS
    assert max(errors_ms[100:]) < 6.0 and np.median(errors_ms[100:]) < 3.0
    assert belt.missing == device.overflowed
    lost = [n for n in belt.notices.drain() if n.kind == "missing"]
    assert [n.fields["lost"] for n in lost] == [device.overflowed]
    assert "while the reader was held up (hidapi keeps the newest 30 reports)" in lost[0].message


def two_belts(clock):
    return [FakeGdxRb(clock), FakeGdxRb(clock, device_name="GDX-RB 0K2077", serial="0K2077")]


def test_the_serial_number_picks_the_belt_over_usb():
    """Over USB a device is only its HID product string until opened: each is opened in
    turn, and the ones that are not it are closed again."""
    clock = ManualClock()
    other, wanted = two_belts(clock)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([other, wanted]), serial="0K2077")
    info = belt.open()
    assert info.serial == "0K2077" and info.model == "GDX-RB 0K2077 (USB)"
    assert (other.opened, other.closed, wanted.opened, wanted.closed) == (1, 1, 1, 0)
    assert index_of(belt.read(STOP).value.force_n) == 0


def test_a_name_is_matched_once_the_device_is_open():
    clock = ManualClock()
    other, wanted = two_belts(clock)
    belt = GoDirectBelt(
        clock, device_name="GDX-RB 0K20", library=FakeGoDirectLibrary([other, wanted])
    )
    assert belt.open().serial == "0K2077"


def test_no_belt_with_the_serial_is_one_line_naming_those_found():
    clock = ManualClock()
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary(two_belts(clock)), serial="0K9999")
    with pytest.raises(DeviceError) as caught:
        belt.open()
    assert str(caught.value) == (
        "belt: no Go Direct belt with serial number 0K9999 over USB (found 0K1012, 0K2077); "
        "set [belt] serial in the rig profile to the one on the belt's label"
    )


def test_a_stop_and_a_close_that_block_hold_the_end_of_a_session_2_s_not_10():
    clock = SimulatedClock()
    device = FakeGdxRb(clock, stop_blocks_s=5.0, close_blocks_s=5.0)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    [belt.read(STOP) for _ in range(20)]
    began = clock.monotonic_ns()
    belt.close()
    assert clock.monotonic_ns() - began == 2 * NS_PER_S
    warnings = [n.message for n in belt.notices.drain() if n.kind == "warning"]
    assert warnings == [
        "godirect's stop and close still blocked after 2 s; left to finish on their own"
    ]
    clock.sleep_until(began + 11 * NS_PER_S)  # the close, left on its own thread, ends
    assert device.closed == 1


def test_a_close_waits_for_the_read_in_flight_instead_of_racing_it():
    """The session ends while the reader is inside godirect's read (a belt gone quiet, the
    read waiting out its 1 s timeout): the close waits for it to leave the HID handle."""
    clock = SimulatedClock()
    device = FakeGdxRb(clock, dead_after=20)
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    belt.open()
    stop = threading.Event()
    reader = clock.spawn(lambda: [None for _ in iter(lambda: belt.read(stop), None)], "reader")
    clock.sleep_until(clock.monotonic_ns() + round(1.5 * NS_PER_S))  # 0.5 s into a dead read
    stop.set()
    belt.close()
    assert clock.join(reader, 0.1)
    assert device.closed >= 1 and device.closed_mid_read == 0


def test_a_reconnect_still_opening_when_the_session_closes_closes_what_it_opened():
    """The wanted belt goes quiet; its reconnect opens the other belt first, whose close
    blocks 2 s, so it is still under way when the session closes. It must not leave the
    wanted belt open and measuring."""
    clock = SimulatedClock()
    other = FakeGdxRb(clock, stop_blocks_s=5.0)
    wanted = FakeGdxRb(
        clock, device_name="GDX-RB 0K2077", serial="0K2077", dead_after=20, dead_reads=1
    )
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([other, wanted]), serial="0K2077")
    belt.open()
    stop = threading.Event()
    reader = clock.spawn(lambda: [None for _ in iter(lambda: belt.read(stop), None)], "reader")
    clock.sleep_until(clock.monotonic_ns() + round(2.2 * NS_PER_S))
    stop.set()
    belt.close()
    assert clock.join(reader, 10)
    clock.sleep_until(clock.monotonic_ns() + 10 * NS_PER_S)  # the closes left on their own
    assert wanted.opened == wanted.closed == 2 and belt._device is None


def test_a_tallied_notice_keeps_braces_from_the_error_it_quotes():
    """A parser's message goes into the tallied text; a brace in it must not break the drain,
    which runs on the writer thread."""
    from devices.base import NoticeBoard

    board = NoticeBoard()
    for _ in range(3):
        board.tally("corrupt", "{count} packet(s) cut short (bad format {'<f'}); counted as lost")
    (notice,) = board.drain()
    assert notice.message == "3 packet(s) cut short (bad format {'<f'}); counted as lost"
    assert notice.fields == {"count": 3} and board.drain() == []
