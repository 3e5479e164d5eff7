"""The vendor-library failures a fake rig with `drivers = "real"` can suffer: listed in
`[fake] failures`, or a seeded plan of all of them (`chaos = true`, `rigs/fake-chaos.toml`).
docs/fake-rig.md lists the kinds, docs/reliability.md what the toolkit does about each, and
`ommdb_collect.chaos` brings them on below the drivers.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any

import numpy as np

# kind: (device, what its size is, the range a chaos plan draws it from)
KINDS: dict[str, tuple[str, str, tuple[float, float]]] = {
    "belt-unplug": ("belt", "for_s", (2.0, 4.0)),  # the cable out: hidapi's OSError
    "belt-start-error": ("belt", "", (0, 0)),  # the next start() raises OSError
    "belt-garble": ("belt", "for_s", (0.3, 1.5)),  # packets cut short: struct.error
    "belt-lose": ("belt", "for_s", (0.3, 1.5)),  # packets lost (or DROPPED: godirect skips)
    "belt-blocking-close": ("belt", "", (0, 0)),  # every stop and close from then: 5 s each
    "motor-lost-status": ("motor", "count", (1, 4)),  # status packets lost in a row
    "motor-corrupt-status": ("motor", "count", (1, 2)),
    "motor-unplug": ("motor", "for_s", (1.0, 3.0)),  # the U2D2 out: SerialException
    "motor-overload": ("motor", "", (0, 0)),  # a hardware error: torque off until a reboot
    "imu-bus-failing": ("imu", "for_s", (0.5, 1.5)),  # every transfer EREMOTEIO
    "imu-bit-flips": ("imu", "for_s", (3.0, 8.0)),  # bit 7 of low bytes, every 5th read
    "chrony-step": ("clock", "step_s", (0.1, 0.3)),  # realtime steps against monotonic
}
CHAOS_WINDOW_S = (10.0, 80.0)  # of a 90 s session: after the countdown, before the end


@dataclass(frozen=True)
class Failure:
    kind: str
    at_s: float = 0.0  # session time
    for_s: float = 0.0  # how long, for the kinds that last
    count: int = 0  # how many, for the kinds counted in packets
    step_s: float = 0.0  # for chrony-step

    @property
    def device(self) -> str:
        return KINDS[self.kind][0]


def chaos_plan(seed: int, window_s: tuple[float, float] = CHAOS_WINDOW_S) -> list[Failure]:
    """Every kind once, at a time and of a size drawn from `seed`: the same plan for the same
    session id. The belt's start error comes with its unplug, so that a reconnect fails."""
    rng = np.random.default_rng(seed)
    plan = []
    for kind, (_device, size, (low, high)) in KINDS.items():
        at = float(np.round(rng.uniform(*window_s), 2))
        drawn = float(np.round(rng.uniform(low, high), 2))
        sizes = {size: round(drawn) if size == "count" else drawn} if size else {}
        if kind == "chrony-step" and rng.random() < 0.5:
            sizes["step_s"] = -drawn
        plan.append(Failure(kind, at, **sizes))
    unplug = next(f for f in plan if f.kind == "belt-unplug")
    return [Failure(f.kind, unplug.at_s) if f.kind == "belt-start-error" else f for f in plan]


def failure_list(key: str, value: Any) -> tuple[Failure, ...]:
    """`[fake] failures`: a list of tables, each a kind, a session time and its size."""
    if not isinstance(value, list):
        raise ValueError(f"{key} = {value!r}: want a list of {{kind = ..., at_s = ...}} tables")
    return tuple(_failure(key, i, item) for i, item in enumerate(value))


def _failure(key: str, i: int, item: Any) -> Failure:
    where = f"{key}[{i}]"
    if not isinstance(item, dict) or item.get("kind") not in KINDS:
        raise ValueError(f"{where} = {item!r}: want a table with kind one of {', '.join(KINDS)}")
    _device, size, _range = KINDS[item["kind"]]
    allowed = {"kind", "at_s", *([size] if size else [])}
    extra = sorted(set(item) - allowed)
    if extra:
        raise ValueError(f"{where}: {item['kind']} takes no {extra[0]!r}")
    for name in allowed - {"kind"}:
        value = item.get(name, 0)
        if isinstance(value, bool) or not isinstance(value, int | float) or abs(value) > 3600:
            raise ValueError(f"{where}: {name} = {value!r}: want a number of seconds or packets")
    if size == "count" and not isinstance(item.get("count", 1), int):
        raise ValueError(f"{where}: count = {item['count']!r}: want a whole number of packets")
    return Failure(**item)
