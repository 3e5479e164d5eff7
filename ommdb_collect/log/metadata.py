"""The `session` metadata record: what a log is, where and how it was made, and how it ended.

MCAP metadata maps strings to strings; structured fields are stored as JSON text. A log gets a
`session` record when recording starts (marked incomplete) and a final one when it ends; the
last record in the file is the one that counts, so a crashed session still says what it was.
"""

from __future__ import annotations

import json
from dataclasses import asdict, dataclass, field, fields
from typing import Any

RECORD_NAME = "session"
# fake rig only: the simulated participant's true phases, JSON under the key "phases"
TRUTH_RECORD = "simulated-truth"
_JSON_FIELDS = (
    "protocol",
    "rig_profile",
    "devices",
    "drops",
    "stalls",
    "verdict",
    "estimator",
)


@dataclass
class SessionMetadata:
    session_id: str
    participant: str
    condition: str
    cadence: str
    planned_duration_s: float
    protocol: dict[str, Any]
    rig: str
    rig_profile: dict[str, Any]
    devices: dict[str, Any]
    host: str
    software_version: str
    started_ns: int
    ended_ns: int = 0
    completed: bool = False
    end_reason: str = "recording"
    speed: float = 1.0
    simulated_time: bool = False  # recorded on a SimulatedClock (`--speed sim`), not the host's
    clock_synchronised: bool = False
    drops: dict[str, int] = field(default_factory=dict)
    stalls: dict[str, dict[str, float]] = field(default_factory=dict)  # device: count, longest_s
    verdict: dict[str, Any] = field(default_factory=dict)  # usable, reasons, measures, not_judged
    # with `collect run --estimator`: the model (its export metadata) and what the estimate did
    estimator: dict[str, Any] = field(default_factory=dict)

    def to_record(self) -> dict[str, str]:
        out: dict[str, str] = {}
        for key, value in asdict(self).items():
            if key in _JSON_FIELDS:
                out[key] = json.dumps(value, sort_keys=True)
            elif isinstance(value, bool):
                out[key] = "true" if value else "false"
            else:
                out[key] = str(value)
        return out

    @classmethod
    def from_record(cls, record: dict[str, str]) -> SessionMetadata:
        values: dict[str, Any] = {}
        for f in fields(cls):
            if f.name not in record:
                continue
            raw = record[f.name]
            if f.name in _JSON_FIELDS:
                values[f.name] = json.loads(raw)
            elif f.type == "bool":
                values[f.name] = raw == "true"
            elif f.type == "int":
                values[f.name] = int(raw)
            elif f.type == "float":
                values[f.name] = float(raw)
            else:
                values[f.name] = raw
        return cls(**values)
