"""A rig: the devices of one recording host, opened and closed together."""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any, Protocol, Self

from devices.base import DeviceError, DeviceInfo, NoticeBoard, SensorDevice
from protocols.runner import Body, Speaker
from protocols.schedule import PlannedPhase


class RigSpeaker(Speaker, Protocol):
    name: str
    notices: NoticeBoard

    def open(self) -> str:
        """Ready the speaker; what it did to check, for `collect check`."""
        ...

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
    serves_time: bool = False  # this host is the lab's time server: no offset bound here
    simulated_chrony: SimulatedChrony | None = None  # the fake rig's, instead of the host's
    world: SimulatedParticipantLink | None = None  # the fake rig's simulated participant
    warnings: list[str] = field(default_factory=list)
    description: dict[str, Any] = field(default_factory=dict)
    on_open: list[Callable[[], None]] = field(default_factory=list)  # the fake rig's faults
    on_close: list[Callable[[], None]] = field(default_factory=list)  # ... and their end
    devices: dict[str, DeviceInfo] = field(default_factory=dict, init=False)
    _open: bool = field(default=False, init=False, repr=False)

    def __enter__(self) -> Self:
        """`with rig:` opens every device for the block and closes them after it, however it
        ends; `close()` inside the block closes them early, once."""
        self.devices = self.open()
        return self

    def __exit__(self, *_exc: object) -> None:
        self.close()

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
        self._open = True
        for started in self.on_open:
            started()
        return opened

    def close(self) -> None:
        """Close every device, even when one of them fails to close; a second call does
        nothing."""
        if not self._open:
            return
        self._open = False
        for ending in self.on_close:
            ending()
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
        if self.world is not None:
            self.world.start_cadence(t0_ns, schedule)

    def truth(self) -> list[dict[str, Any]] | None:
        """The simulated participant's true phases for the log, or None on a real rig."""
        return self.world.truth() if self.world is not None else None


class SimulatedChrony(Protocol):
    """A chrony the fake rig simulates, so fake sessions never depend on the host's."""

    def sample(self) -> Any: ...


class SimulatedParticipantLink(Protocol):
    """What a rig tells its simulated participant, and what it asks back."""

    def start_cadence(self, t0_ns: int, schedule: list[PlannedPhase]) -> None: ...

    def truth(self) -> list[dict[str, Any]]: ...
