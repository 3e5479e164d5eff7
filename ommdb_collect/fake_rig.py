"""The built-in fake robot: simulated devices around one simulated participant."""

from __future__ import annotations

import math
import threading
import zlib
from dataclasses import asdict, dataclass, field
from typing import Any

import numpy as np

from devices.base import SensorDevice
from devices.clock import Clock
from devices.fake.belt import FakeBelt
from devices.fake.camera import BUFFER_COUNT, FakeCamera
from devices.fake.imu import FakeImu
from devices.fake.motor import FakeBodyMotor
from devices.fake.shifted import Shifted
from devices.fake.speaker import FakeSpeaker
from devices.hardware import require
from devices.motor import MotorCalibration
from devices.simulated_time import SimulatedClock
from devices.simulation.belt_artefacts import BeltArtefacts
from devices.simulation.departures import STYLES
from devices.simulation.egomotion import LapMotion
from devices.simulation.participant import Instruction, ParticipantTraits, SimulatedParticipant
from devices.simulation.real_weight import FRAME_BYTES, scene_named
from devices.simulation.world import VIEW_PX_PER_MM, BeltFit, SimulatedWorld
from ommdb_collect.clock_sync import ChronyTracking, SimulatedTracking
from ommdb_collect.failures import Failure, chaos_plan
from ommdb_collect.fake_faults import ProcessFaults, arm
from ommdb_collect.rig import Rig
from protocols.cadence import Phase
from protocols.conditions import Condition, Placement
from protocols.schedule import PlannedPhase

# the most the body's rise moves the whole view: the motor's full travel, 4.2 px
BODY_VIEW_PX = math.ceil(MotorCalibration().max_travel_mm * VIEW_PX_PER_MM)
UNWORN_BELT_N = 0.3  # a belt off the chest reads its own slack
HARD_BELT_NOISE_N = 0.08  # strap creak and sensor noise; the default belt reads 0.02 N


class SimulatedParticipantLink:
    """The rig's side of the simulated participant: cue times in, true phases out. The
    simulator gets plain breathing instructions and knows nothing of cadences."""

    def __init__(self, participant: SimulatedParticipant) -> None:
        self.participant = participant

    def start_cadence(self, t0_ns: int, schedule: list[PlannedPhase]) -> None:
        self.participant.begin(t0_ns, breathing_instructions(schedule))

    def truth(self) -> list[dict[str, Any]]:
        return [asdict(p) for p in self.participant.true_phases()]


def breathing_instructions(schedule: list[PlannedPhase]) -> list[Instruction]:
    """What the schedule asks of a participant: full by the end of an inhale and a top hold,
    empty by the end of an exhale and a bottom hold."""
    full = (Phase.INHALE, Phase.TOP_HOLD)
    return [Instruction(p.start_s, p.duration_s, 1.0 if p.phase in full else 0.0) for p in schedule]


def participant_seed(participant: str) -> int:
    """One person's traits are the same in all their sessions."""
    return zlib.crc32(participant.encode())


@dataclass(frozen=True)
class FakeSettings:
    """What a fake rig profile (`[fake]`, docs/fake-rig.md) changes in the simulated robot,
    so every fault the toolkit must catch can be produced on demand."""

    camera_stall_s: tuple[float, float] | None = None  # from, to: s after recording starts
    participant_in_frame: bool = True  # False: the camera sees the room, not the person
    belt_worn: bool = True  # False: the belt lies on the table, flat
    clock_synchronised: bool = True  # the simulated chrony's state
    host_chrony: bool = False  # True: track and check this host's real chrony instead
    hard_belt: bool = False  # True: a noisy, drifting, bumped belt on an uneven breather
    shift_ms: dict[str, float] = field(default_factory=dict)  # device: its stamps this late
    follows_cue: float = 1.0  # the chance that the participant follows the cue
    off_cue_styles: tuple[str, ...] = STYLES  # how one who does not departs from it
    faults: ProcessFaults = field(default_factory=ProcessFaults)  # a signal or kill at a time
    scene: str = "light"  # "real-weight": noisy frames near frame_bytes, never the same twice
    frame_bytes: int = FRAME_BYTES
    drivers: str = "fake"  # "real": the IMU, motor and belt drivers on the vendor fakes
    failures: tuple[Failure, ...] = ()  # vendor failures at session times
    chaos: bool = False  # every kind of failure once, at times drawn from the session seed
    belt_drift_ppm: float = 0.0  # the belt's clock against the host's (real drivers)

    @property
    def real_drivers(self) -> bool:
        return self.drivers == "real" or self.chaos or bool(self.failures)


def fake_rig(
    clock: Clock,
    condition: Condition,
    participant: str,
    session_seed: int,
    interrupt: threading.Event | None = None,
    settings: FakeSettings | None = None,
) -> Rig:
    """The simulated robot; `interrupt` cuts short the camera's prewarm when set."""
    settings = settings or FakeSettings()
    person_seed = participant_seed(participant)
    rng = np.random.default_rng(person_seed)
    traits = ParticipantTraits.sample(rng, settings.follows_cue, settings.off_cue_styles)
    fit = BeltFit(
        baseline_n=float(rng.uniform(2.5, 6.0)),
        gain_n=float(rng.uniform(4.0, 9.0)),
        drift_n_per_min=float(rng.uniform(0.1, 0.5)),
    )
    if settings.hard_belt:
        traits = traits.harder(np.random.default_rng(person_seed + 1))
    person = SimulatedParticipant(traits, seed=session_seed)
    lap = LapMotion(session_seed + 2) if condition.placement is Placement.LAP else None
    artefacts = BeltArtefacts(session_seed + 7, lap is not None) if settings.hard_belt else None
    body = _Body(clock, settings, session_seed)
    world = SimulatedWorld(
        person,
        lap,
        body.position_mm,
        body.acceleration_mm_s2,
        fit,
        origin_ns=clock.realtime_ns(),
        belt_artefacts=artefacts,
    )
    view_px = world.most_shake_px() + (BODY_VIEW_PX if condition.robot_breathing else 0)
    scene = scene_named(
        settings.scene,
        settings.frame_bytes,
        seed=person_seed,
        max_view_px=view_px,
        person_visible=settings.participant_in_frame,
    )
    belt_force = world.belt_force_n if settings.belt_worn else (lambda _t: UNWORN_BELT_N)
    camera = FakeCamera(
        clock,
        scene,
        world.camera_offsets_px,
        session_seed + 3,
        buffer_count=round(BUFFER_COUNT * max(1.0, getattr(clock, "speed", 1.0))),
        interrupt=interrupt,
        stall_s=settings.camera_stall_s,
        prewarm=not isinstance(clock, SimulatedClock),
    )
    imu, motor, belt = body.devices(world.imu_motion, belt_force)
    sensors: list[SensorDevice] = [camera, imu, motor, belt]
    sensors = [
        Shifted(s, round(settings.shift_ms[s.name] * 1e6)) if s.name in settings.shift_ms else s
        for s in sensors
    ]
    simulated = None
    if settings.host_chrony:
        sensors.append(ChronyTracking(clock))
    else:
        simulated = SimulatedTracking(clock, session_seed + 6, settings.clock_synchronised)
        sensors.append(simulated)
    faults = settings.faults
    on_open = [lambda: arm(clock, faults, interrupt)] if faults.any and interrupt else []
    on_open += body.failures_on_open()
    return Rig(
        name="fake",
        on_open=on_open,
        on_close=body.failures_on_close(),
        sensors=sensors,
        speaker=FakeSpeaker(clock),
        body=motor,
        requires_sync=False,
        world=SimulatedParticipantLink(person),
        simulated_chrony=simulated,
        description={
            "rig": "fake",
            "participant_traits": asdict(traits),
            "off_cue_styles": list(traits.departures.styles),
            "belt_fit": fit.__dict__,
            "session_seed": session_seed,
            "fake": asdict(settings),
            "failures": [asdict(f) for f in body.failures],  # the chaos plan's, too
        },
    )


class _Body:
    """The rig's IMU, motor and belt: the fake devices, or (`drivers = "real"`) the real
    drivers on the vendor fakes, with the failures the settings ask for below them. The
    servo comes first, since the world feels the body it moves."""

    def __init__(self, clock: Clock, settings: FakeSettings, session_seed: int) -> None:
        self.clock, self.settings, self.seed = clock, settings, session_seed
        self.calibration = MotorCalibration()
        self.stop_failures = threading.Event()
        self.below = None
        # what `[fake]` lists, and the chaos plan drawn from the session seed
        self.failures: list[Failure] = list(settings.failures)
        if settings.chaos:
            self.failures += chaos_plan(session_seed + 8)
        if settings.real_drivers:
            require("dynamixel_sdk", "motor")  # the real drivers' libraries, in one line
            require("adafruit_bno055", "imu")
            from ommdb_collect import fake_drivers

            self.servo = fake_drivers.FakeServo(clock)  # first: the world feels the body
            self.position_mm = fake_drivers.body_position_mm(clock, self.servo, self.calibration)
            self.acceleration_mm_s2 = fake_drivers.body_acceleration_mm_s2(
                clock, self.servo, self.calibration
            )
        else:
            self.motor = FakeBodyMotor(clock, self.calibration, seed=session_seed + 1)
            self.position_mm = self.motor.position_mm_at_realtime
            self.acceleration_mm_s2 = self.motor.acceleration_mm_s2_at_realtime

    def devices(self, imu_motion, belt_force) -> tuple[SensorDevice, SensorDevice, SensorDevice]:
        s, seed = self.settings, self.seed
        noise = HARD_BELT_NOISE_N if s.hard_belt else 0.02
        if not s.real_drivers:
            imu = FakeImu(self.clock, imu_motion, seed + 4)
            return imu, self.motor, FakeBelt(self.clock, belt_force, seed + 5, noise)
        from ommdb_collect import fake_drivers

        real = fake_drivers.real_drivers(
            self.clock,
            self.servo,
            self.calibration,
            imu_motion,
            belt_force,
            seed + 5,
            s.belt_drift_ppm,
            noise,
        )
        self.below = real.below
        return real.imu, real.motor, real.belt

    def failures_on_open(self) -> list:
        failures = self.failures
        if not failures:
            return []
        from ommdb_collect.chaos import arm_failures

        return [lambda: arm_failures(self.clock, failures, self.below, self.stop_failures)]

    def failures_on_close(self) -> list:
        return [self.stop_failures.set] if self.below is not None else []
