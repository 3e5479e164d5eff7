"""The simulated clock: time moves only when every actor waits, to the earliest deadline; one
actor runs at a time, in an order fixed by the actors' own waits, whatever the host does."""

from __future__ import annotations

import threading
import time
from datetime import UTC, datetime

import pytest

from devices.clock import NS_PER_S
from devices.simulated_time import SimulatedClock, realtime_origin_ns

S = NS_PER_S


def ticking(clock: SimulatedClock, name: str, period_s: float, count: int, seen: list):
    """An actor that wakes every `period_s` and notes (time, name); it burns host time too."""

    def loop() -> None:
        start = clock.monotonic_ns()
        for i in range(1, count + 1):
            clock.sleep_until(start + round(i * period_s * S))
            seen.append((clock.monotonic_ns() - start, name))
            sum(range(2000))  # work on the host, which must not move simulated time

    return clock.spawn(loop, name)


def test_time_jumps_to_each_deadline_and_actors_interleave_in_time_order():
    clock = SimulatedClock()
    seen: list = []
    began = clock.monotonic_ns()
    fast, slow = ticking(clock, "fast", 0.25, 8, seen), ticking(clock, "slow", 1.0, 2, seen)
    assert clock.join(fast) and clock.join(slow)
    assert clock.monotonic_ns() - began == 2 * S
    times = [t for t, _ in seen]
    assert times == sorted(times)
    # equal deadlines: the first to begin waiting goes first (slow at 0 s, fast at 0.75 s)
    assert seen[3:5] == [(S, "slow"), (S, "fast")]
    assert [n for _, n in seen].count("fast") == 8


def test_the_same_actors_give_the_same_order_every_run_even_on_a_busy_host():
    def one_run(hog: bool) -> list:
        clock = SimulatedClock()
        seen: list = []
        stop = threading.Event()
        spinner = threading.Thread(
            target=lambda: [sum(range(10_000)) for _ in iter(stop.is_set, True)]
        )
        if hog:  # a host thread outside the simulation takes the GIL at random moments
            spinner.start()
        actors = [ticking(clock, f"a{k}", p, 20, seen) for k, p in enumerate((0.1, 0.05, 0.3))]
        for a in actors:
            clock.join(a)
        stop.set()
        if hog:
            spinner.join()
        return seen

    assert one_run(False) == one_run(True) == one_run(False)


def test_host_time_spent_computing_does_not_move_simulated_time():
    clock = SimulatedClock()
    before = clock.monotonic_ns()
    time.sleep(0.05)
    assert clock.monotonic_ns() == before
    assert clock.sleep_until(before + 30 * S)  # and a long wait costs no host time
    assert clock.monotonic_ns() == before + 30 * S


def waiting_for(clock: SimulatedClock, stop: threading.Event) -> tuple[threading.Thread, list]:
    """An actor that waits 100 s or for `stop`; notes (its wait's result, when it woke)."""
    woke: list = []

    def waiter() -> None:
        woke.append((clock.sleep_until(clock.monotonic_ns() + 100 * S, stop), clock.monotonic_ns()))

    return clock.spawn(waiter, "waiter"), woke


def test_an_event_set_by_an_actor_wakes_its_waiter_at_that_instant():
    clock = SimulatedClock()
    stop = threading.Event()
    start = clock.monotonic_ns()
    t, woke = waiting_for(clock, stop)
    clock.sleep_until(start + 3 * S)
    stop.set()
    clock.join(t)
    assert woke == [(False, start + 3 * S)]


def test_an_event_set_outside_the_simulation_is_seen_at_the_next_hand_over():
    clock = SimulatedClock()
    stop = threading.Event()
    start = clock.monotonic_ns()
    t, woke = waiting_for(clock, stop)
    threading.Timer(0.05, stop.set).start()  # as a signal handler or the operator would
    assert stop.wait(5)  # the main actor keeps its turn meanwhile: simulated time stands
    clock.sleep_until(start + 200 * S)
    clock.join(t)
    assert woke == [(False, start)]


def test_join_with_a_timeout_gives_up_in_simulated_time():
    clock = SimulatedClock()
    release = threading.Event()
    hung = clock.spawn(lambda: clock.sleep_until(clock.monotonic_ns() + 60 * S, release), "hung")
    start = clock.monotonic_ns()
    assert clock.join(hung, timeout_s=3.0) is False
    assert clock.monotonic_ns() - start == 3 * S
    release.set()
    assert clock.join(hung) is True
    assert clock.monotonic_ns() - start == 3 * S


def test_a_thread_the_clock_did_not_start_may_read_it_but_not_wait_on_it():
    clock = SimulatedClock()
    errors: list = []

    def stranger() -> None:
        clock.realtime_ns()
        try:
            clock.sleep_until(clock.monotonic_ns() + S)
        except RuntimeError as e:
            errors.append(str(e))

    t = threading.Thread(target=stranger, name="stranger")
    t.start()
    t.join()
    assert errors == [
        "thread 'stranger' waits on a simulated clock that did not start it; start it with "
        "clock.spawn"
    ]


def test_realtime_starts_at_an_instant_of_2030_derived_from_the_seed():
    assert realtime_origin_ns(5) == realtime_origin_ns(5) != realtime_origin_ns(6)
    for seed in (0, 1, 2**32 - 1, 123456789):
        when = datetime.fromtimestamp(realtime_origin_ns(seed) / S, UTC)
        assert when.year == 2030
    assert datetime.fromtimestamp(realtime_origin_ns(86_400 + 3600) / S, UTC) == datetime(
        2030, 1, 2, 1, tzinfo=UTC
    )
    clock = SimulatedClock(seed=86_400)
    assert clock.realtime_ns() == realtime_origin_ns(86_400)
    clock.sleep_until(clock.monotonic_ns() + 5 * S)
    assert clock.realtime_ns() == realtime_origin_ns(86_400) + 5 * S


@pytest.mark.parametrize("waits", [0, 1])
def test_an_actor_that_ends_hands_over_to_the_next(waits):
    clock = SimulatedClock()
    order: list = []

    def short() -> None:
        for _ in range(waits):
            clock.sleep_until(clock.monotonic_ns())
        order.append("short")

    t = clock.spawn(short, "short")
    clock.sleep_until(clock.monotonic_ns() + S)
    order.append("main")
    assert clock.join(t)
    assert order == ["short", "main"]


def test_a_scaled_clock_waits_for_a_thread_in_its_own_seconds():
    """At 10x, joining for 1 clock second gives up after 0.1 host seconds; a wait of 2 s
    for a blocked close must not hold a session 20 s."""
    from devices.clock import ScaledClock

    clock = ScaledClock(10.0)
    busy = threading.Event()
    worker = clock.spawn(lambda: busy.wait(5), "worker")
    started = time.monotonic()
    assert not clock.join(worker, 1.0)
    assert time.monotonic() - started < 0.5
    busy.set()
    assert clock.join(worker, 10.0)
