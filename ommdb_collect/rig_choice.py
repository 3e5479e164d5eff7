"""Which clock and rig a command records on: `--rig fake`, a fake profile or a real one, at
`--speed` 1 (the host's clocks), N times faster (fake rigs), or `sim` (simulated time)."""

from __future__ import annotations

import math
import threading
import zlib
from pathlib import Path

from devices.clock import Clock, ScaledClock, SystemClock
from devices.simulated_time import SimulatedClock
from ommdb_collect.errors import UsageError
from ommdb_collect.fake_rig import FakeSettings, fake_rig
from ommdb_collect.rig import Rig
from ommdb_collect.rig_profile import fake_settings, load_rig
from protocols.conditions import Condition

SIM = "sim"
MAX_SPEED = 1000.0
Speed = float | str  # a factor on the host's clock, or SIM


def parse_speed(text: str) -> Speed:
    """`--speed`: a factor from above 0 to MAX_SPEED, or `sim`."""
    if text == SIM:
        return SIM
    try:
        value = float(text)
    except ValueError:
        value = math.nan
    if not (math.isfinite(value) and 0 < value <= MAX_SPEED):
        raise UsageError(
            f"--speed must be more than 0 and at most {MAX_SPEED:g} times real time, or "
            f"'sim' (simulated time), got {text}"
        )
    return value


def session_seed(session_id: str) -> int:
    """The fake rig's seed: one session id gives one simulated session wherever it runs."""
    return zlib.crc32(session_id.encode())


def fake_rig_settings(rig: str) -> FakeSettings | None:
    """The fake rig's settings for `fake` or a `[fake]` profile; None for a real rig."""
    if rig == "fake":
        return FakeSettings()
    path = Path(rig)
    if path.suffix != ".toml" and not path.exists():
        raise UsageError(
            f"unknown rig {rig!r}; use 'fake' or a rig profile (.toml), see docs/pi-setup.md"
        )
    return fake_settings(path)


def choose_clock(rig: str, speed: Speed, session_id: str) -> Clock:
    """The host's clock for a real rig; a scaled or simulated one only for a fake rig."""
    if speed != 1 and fake_rig_settings(rig) is None:
        raise UsageError(
            "--speed works only with a fake rig (--rig fake, or a profile with [fake])"
        )
    if speed == SIM:
        return SimulatedClock(session_seed(session_id))
    return ScaledClock(float(speed)) if speed != 1 else SystemClock()


def clock_for_check(rig: str) -> Clock:
    """`collect check`'s clock: simulated time on a fake rig, whose rates are then exactly
    the fakes' own whatever the host's load; the host's on a real one."""
    return choose_clock(rig, SIM if fake_rig_settings(rig) is not None else 1, "check")


def choose_rig(
    rig: str,
    clock: Clock,
    condition: Condition,
    participant: str,
    session_id: str,
    stop: threading.Event,
) -> Rig:
    """`fake`, a fake profile or a rig profile; one that cannot be used is a usage error."""
    settings = fake_rig_settings(rig)
    if settings is None:
        return load_rig(Path(rig), clock)
    return fake_rig(clock, condition, participant, session_seed(session_id), stop, settings)
