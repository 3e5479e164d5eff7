"""Rigs: the devices of one recording host. `fake` is the built-in simulated robot."""

from __future__ import annotations

import threading
import zlib
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from devices.base import DeviceError, DeviceInfo, NoticeBoard, SensorDevice
from devices.belt import FakeBelt
from devices.camera import BUFFER_COUNT, FakeCamera
from devices.clock import Clock
from devices.imu import FakeImu
from devices.motor import FakeBodyMotor
from devices.simulation.egomotion import LapMotion
from devices.simulation.participant import ParticipantTraits, SimulatedParticipant
from devices.simulation.scene import SyntheticScene
from devices.simulation.world import BeltFit, SimulatedWorld
from devices.speaker import FakeSpeaker
from ommdb_collect.clock_sync import ChronyTracking, ClockError, SimulatedTracking, read_chrony
from protocols.conditions import Condition, Placement
from protocols.runner import Body, Speaker
from protocols.schedule import PlannedPhase, breathing_instructions

LAP_SHAKE_PX = 3


class RigSpeaker(Speaker, Protocol):
    name: str
    notices: NoticeBoard

    def open(self) -> None: ...

    def close(self) -> None: ...


@dataclass
class Rig:
    """The devices of one recording host. `speaker` and `body` are what the protocol runner
    needs; a host that only records (the belt on a laptop) has neither."""

    name: str
    sensors: list[SensorDevice]
    speaker: RigSpeaker | None
    body: Body | None
    requires_sync: bool
    participant: SimulatedParticipant | None = None
    warnings: list[str] = field(default_factory=list)
    description: dict[str, Any] = field(default_factory=dict)

    def open(self) -> dict[str, DeviceInfo]:
        """Open every device, or none: one that fails closes those opened before it."""
        opened: dict[str, DeviceInfo] = {}
        try:
            if self.speaker is not None:
                self.speaker.open()
            for d in self.sensors:
                opened[d.name] = d.open()
        except BaseException:
            for d in self.sensors:
                if d.name in opened:
                    d.close()
            raise
        return opened

    def close(self) -> None:
        """Close every device, even when one of them fails to close."""
        errors = []
        for d in [*self.sensors, *([self.speaker] if self.speaker else [])]:
            try:
                d.close()
            except Exception as e:
                errors.append(str(e) if isinstance(e, DeviceError) else f"{d.name}: {e}")
        if errors:
            raise DeviceError("closing devices failed: " + "; ".join(errors))

    def start_cadence(self, t0_ns: int, schedule: list[PlannedPhase]) -> None:
        """Tell the simulated participant, if any, that the cues begin at `t0_ns`."""
        if self.participant is not None:
            self.participant.begin(t0_ns, breathing_instructions(schedule))


def participant_seed(participant: str) -> int:
    """One person's traits are the same in all their sessions."""
    return zlib.crc32(participant.encode())


def fake_rig(
    clock: Clock,
    condition: Condition,
    participant: str,
    session_seed: int,
    interrupt: threading.Event | None = None,
) -> Rig:
    """The simulated robot; `interrupt` cuts short the camera's prewarm when set."""
    person_seed = participant_seed(participant)
    rng = np.random.default_rng(person_seed)
    traits = ParticipantTraits.sample(rng)
    fit = BeltFit(
        baseline_n=float(rng.uniform(2.5, 6.0)),
        gain_n=float(rng.uniform(4.0, 9.0)),
        drift_n_per_min=float(rng.uniform(0.1, 0.5)),
    )
    person = SimulatedParticipant(traits, seed=session_seed)
    motor = FakeBodyMotor(clock, seed=session_seed + 1)
    lap = LapMotion(session_seed + 2) if condition.placement is Placement.LAP else None
    world = SimulatedWorld(
        person,
        lap,
        motor.position_mm_at_realtime,
        motor.acceleration_mm_s2_at_realtime,
        fit,
        origin_ns=clock.realtime_ns(),
    )
    shake = LAP_SHAKE_PX if lap is not None else 0
    scene = SyntheticScene(seed=person_seed, max_shake_px=shake)
    sensors: list[SensorDevice] = [
        FakeCamera(
            clock,
            scene,
            world.camera_offsets_px,
            session_seed + 3,
            buffer_count=round(BUFFER_COUNT * max(1.0, getattr(clock, "speed", 1.0))),
            interrupt=interrupt,
        ),
        FakeImu(clock, world.imu_motion, session_seed + 4),
        motor,
        FakeBelt(clock, world.belt_force_n, session_seed + 5),
    ]
    warnings = []
    try:
        read_chrony()
        sensors.append(ChronyTracking(clock))
    except ClockError as e:
        sensors.append(SimulatedTracking(clock, session_seed + 6))
        warnings.append(f"{e}: clock sync not checked, tracking is simulated")
    return Rig(
        name="fake",
        sensors=sensors,
        speaker=FakeSpeaker(clock),
        body=motor,
        requires_sync=False,
        participant=person,
        warnings=warnings,
        description={
            "rig": "fake",
            "participant_traits": traits.__dict__,
            "belt_fit": fit.__dict__,
            "session_seed": session_seed,
        },
    )
