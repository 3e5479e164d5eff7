"""Vendor-library failures (`ommdb_collect.failures`) brought on at their session times,
below the real drivers of a fake rig with `drivers = "real"`.

Session time counts from the moment the rig's devices are open, as for
`ommdb_collect.fake_faults`.
"""

from __future__ import annotations

import threading
from collections.abc import Callable

from devices.clock import Clock, seconds_to_ns
from devices.fake.vendor.bno055 import LIA, QUA
from devices.fake.vendor.dynamixel import OVERLOAD
from ommdb_collect.failures import Failure
from ommdb_collect.fake_drivers import VendorFakes

FLIP_EVERY = 5  # of the IMU's transfers, while flipping


def arm_failures(
    clock: Clock, failures: list[Failure], below: VendorFakes, stop: threading.Event
) -> None:
    """Start the thread that brings on each failure at its session time from now (and ends
    the lasting ones the fakes do not end themselves), until `stop`."""
    opened = clock.monotonic_ns()
    steps = sorted(
        (at, i, act) for i, f in enumerate(failures) for at, act in _actions(clock, f, below)
    )

    def bring_on() -> None:
        for at, _i, act in steps:
            if not clock.sleep_until(opened + seconds_to_ns(at), stop):
                return
            act()

    clock.spawn(bring_on, "fake-chaos")


def _actions(
    clock: Clock, f: Failure, below: VendorFakes
) -> list[tuple[float, Callable[[], None]]]:
    """(session time, what to do then) for one failure."""
    belt, bus, i2c = below.belt, below.motor_bus, below.i2c
    end = f.at_s + f.for_s
    match f.kind:
        case "belt-unplug":
            return [(f.at_s, lambda: belt.unplug(f.for_s))]
        case "belt-start-error":
            return [(f.at_s, lambda: setattr(belt, "start_errors", belt.start_errors + 1))]
        case "belt-garble":
            return [(f.at_s, lambda: belt.garble(f.for_s))]
        case "belt-lose":
            return [(f.at_s, lambda: belt.lose(f.for_s))]
        case "belt-blocking-close":
            return [(f.at_s, lambda: _block_close(belt))]
        case "motor-lost-status":
            return [(f.at_s, lambda: setattr(bus, "lose", bus.lose + f.count))]
        case "motor-corrupt-status":
            return [(f.at_s, lambda: setattr(bus, "corrupt", bus.corrupt + f.count))]
        case "motor-unplug":
            return [
                (f.at_s, lambda: setattr(bus, "unplugged", True)),
                (end, lambda: setattr(bus, "unplugged", False)),
            ]
        case "motor-overload":
            return [(f.at_s, lambda: below.servo.fail(OVERLOAD))]
        case "imu-bus-failing":
            return [
                (f.at_s, lambda: setattr(i2c, "failing", lambda: True)),
                (end, lambda: setattr(i2c, "failing", lambda: False)),
            ]
        case "imu-bit-flips":
            return [
                (f.at_s, lambda: _flip(i2c, FLIP_EVERY)),
                (end, lambda: _flip(i2c, 0)),
            ]
        case "chrony-step":
            return [(f.at_s, lambda: clock.step_realtime(f.step_s))]
    raise ValueError(f"unknown failure kind {f.kind!r}")


def _block_close(belt) -> None:
    belt.stop_blocks_s = belt.close_blocks_s = 5.0  # godirect's wait for an answer


def _flip(i2c, every: int) -> None:
    i2c.corrupt_every, i2c.corrupt_bytes = every, (LIA, LIA + 2, QUA)
