import itertools
import threading

import pytest

from devices.clock import NS_PER_S, ManualClock
from devices.fake.motor import FakeBodyMotor
from devices.motor import MotorCalibration, TimedMove, profile_times_ms


def brute_force_position(move: TimedMove, t_s: float, steps: int = 20000) -> float:
    """Integrate the trapezoidal velocity numerically, independent of the closed form."""
    total, ta = move.total_ms / 1000, move.accel_ms / 1000
    v = 1 / (total - ta)
    dt = t_s / steps
    covered = 0.0
    for i in range(steps):
        t = (i + 0.5) * dt
        speed = v * min(1.0, t / ta, max(0.0, (total - t) / ta))
        covered += speed * dt
    return move.from_ticks + (move.to_ticks - move.from_ticks) * covered


@pytest.mark.parametrize("t_s", [0.3, 1.0, 2.0, 3.1, 3.9])
def test_time_based_profile_matches_integrated_velocity(t_s):
    total, accel = profile_times_ms(4.0)
    assert (total, accel) == (4000, 1000)
    move = TimedMove(0, 2048, 3408, total, accel)
    assert move.position(round(t_s * NS_PER_S)) == pytest.approx(
        brute_force_position(move, t_s), abs=0.5
    )


def test_a_move_lasts_exactly_its_duration():
    move = TimedMove(0, 2048, 3408, *profile_times_ms(3.0))
    assert move.position(0) == 2048
    assert move.position(round(1.5 * NS_PER_S)) == pytest.approx((2048 + 3408) / 2)
    assert move.position(round(2.999 * NS_PER_S)) < 3408
    assert move.position(3 * NS_PER_S) == 3408
    assert move.acceleration(round(0.5 * NS_PER_S)) > 0 > move.acceleration(round(2.5 * NS_PER_S))


def test_calibration_maps_millimetres_to_ticks():
    cal = MotorCalibration(rest_ticks=2000, mm_per_tick=0.0125)
    assert cal.ticks(0) == 2000 and cal.ticks(17.0) == 3360
    assert cal.mm(3360) == pytest.approx(17.0)
    with pytest.raises(ValueError, match="outside"):
        cal.ticks(40)


def test_fake_motor_reports_position_along_the_profile():
    clock = ManualClock()
    motor = FakeBodyMotor(clock)
    motor.move_to_mm(17.0, 4.0)
    stop = threading.Event()
    readings = [motor.read(stop) for _ in range(int(4.5 * 21))]
    ticks = [s.value.position_ticks for s in readings]
    assert ticks[0] == pytest.approx(2048, abs=3)
    assert ticks[-1] == pytest.approx(2048 + 1360, abs=3)
    assert all(b >= a - 3 for a, b in itertools.pairwise(ticks))  # monotonic up to noise
    assert {s.value.goal_ticks for s in readings} == {3408}
    gaps = {b.taken_ns - a.taken_ns for a, b in itertools.pairwise(readings)}
    assert gaps == {round(NS_PER_S / 21)}
