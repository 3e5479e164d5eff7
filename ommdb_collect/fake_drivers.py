"""The real IMU, motor and belt drivers on the fakes of the layer below them, fed by the
simulated world: the fake rig with `drivers = "real"` (docs/fake-rig.md).

The drivers' own code runs as on the robot, through the vendor libraries (dynamixel-sdk and
adafruit-circuitpython-bno055 are imported for real, so this module needs the `motor` and
`imu` extras and the fake rig imports it only when asked; godirect is the fake library), so a
failure injected below them (`ommdb_collect.chaos`) meets the driver's handling of it, not a
fake's idea of it. The camera stays the fake rig's: no camera failure is simulated here.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from devices.belt import GoDirectBelt
from devices.clock import Clock, realtime_offset_ns
from devices.fake.vendor.bno055 import Bno055Registers, FakeI2C
from devices.fake.vendor.dynamixel import BusTrouble, FakeServo, fake_port_handler
from devices.fake.vendor.godirect import FakeGdxRb, FakeGoDirectLibrary
from devices.imu import Bno055Imu
from devices.motor import DynamixelBodyMotor, MotorCalibration

Motion = Callable[[int], tuple[tuple[float, ...], tuple[float, ...]]]
USB_LATENCY_S = (0.001, 0.004)  # a belt's packets on a quiet USB bus
IMU_NOISE = (0.015, 0.002)  # m/s^2, rad/s: as the fake IMU's (docs/fake-rig.md)


@dataclass
class VendorFakes:
    """What lies below each driver, for failures to act on."""

    servo: FakeServo
    motor_bus: BusTrouble
    i2c: FakeI2C
    belt: FakeGdxRb


@dataclass
class RealDrivers:
    imu: Bno055Imu
    motor: DynamixelBodyMotor
    belt: GoDirectBelt
    below: VendorFakes


def body_position_mm(clock: Clock, servo: FakeServo, calibration: MotorCalibration):
    def at(realtime_ns: int) -> float:
        return calibration.mm(servo.position_ticks_at(realtime_ns - realtime_offset_ns(clock)))

    return at


def body_acceleration_mm_s2(clock: Clock, servo: FakeServo, calibration: MotorCalibration):
    def at(realtime_ns: int) -> float:
        ticks = servo.acceleration_ticks_at(realtime_ns - realtime_offset_ns(clock))
        return ticks * calibration.mm_per_tick

    return at


def real_drivers(
    clock: Clock,
    servo: FakeServo,
    calibration: MotorCalibration,
    imu_motion: Motion,
    belt_force: Callable[[int], float],
    seed: int,
    belt_drift_ppm: float = 0.0,
    belt_noise_n: float = 0.02,
) -> RealDrivers:
    """The drivers, and below them the fakes the world feeds: the sensor noise of the fake
    devices is added where a real sensor would add it, in the register map and the belt."""
    rng = np.random.default_rng(seed)
    motor_bus = BusTrouble()
    motor = DynamixelBodyMotor(
        clock,
        port="/dev/fake-dynamixel",
        calibration=calibration,
        port_handler=fake_port_handler({1: servo}, motor_bus),
    )

    def sensed() -> tuple[tuple[float, ...], tuple[float, ...]]:
        linear, gyro = imu_motion(clock.realtime_ns())
        return (
            tuple(rng.normal(linear, IMU_NOISE[0])),
            tuple(rng.normal(gyro, IMU_NOISE[1])),
        )

    i2c = FakeI2C(Bno055Registers(sensed, clock=clock))
    latency = rng.uniform(*USB_LATENCY_S, 1 << 16)
    device = FakeGdxRb(
        clock, latency_s=lambda j: float(latency[j % len(latency)]), drift_ppm=belt_drift_ppm
    )

    def force(i: int) -> float:
        taken = device.true_realtime_ns(len(device.starts_ns) - 1, i)
        return belt_force(taken) + float(rng.normal(0, belt_noise_n))

    device.force = force
    belt = GoDirectBelt(clock, library=FakeGoDirectLibrary([device]))
    imu = Bno055Imu(clock, bus=i2c)
    return RealDrivers(imu, motor, belt, VendorFakes(servo, motor_bus, i2c, device))
