"""Ablations that name the model's evidence (the paper's 5.3, and issue 22). A model that
reads the person must lose when its picture is taken away, is another session's, or comes
late; one that has learned the cue's rhythm from the robot's own motion does not.

- Test time, paired (the same saved model and test sessions): the flow `shifted_flow` rows
  late, or `swapped_flow`, each session given the flow of another of its condition.
- Training time: `without`, the camera or the IMU and motor taken out of every session the
  fold trains, validates and tests on (zeros: no motion seen, the sensor still).
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from ommdb_model.errors import ModelInputError
from ommdb_model.features import Inputs

PARTS = {"camera": ("flow",), "imu-motor": ("imu", "motor")}


def without(session: Inputs, part: str) -> Inputs:
    """The session with `part` (a key of PARTS) zeroed."""
    return replace(session, **{name: np.zeros_like(getattr(session, name)) for name in PARTS[part]})


def shifted_flow(session: Inputs, rows: int) -> Inputs:
    """The session with its camera `rows` rows late: row i sees the flow of row i - rows, the
    first rows no motion."""
    flow = np.zeros_like(session.flow)
    if rows < len(flow):  # a shift past the session's end leaves no motion at all
        flow[rows:] = session.flow[: len(flow) - rows]
    return replace(session, flow=flow)


def swapped_flow(sessions: list[Inputs], pool: list[Inputs]) -> list[Inputs]:
    """Each session with the flow of the next session of its condition in `pool` (in name
    order, another participant's where there is one), cut to its length or padded with no
    motion. A session with no other of its condition in `pool` is refused."""
    by_name = sorted(pool, key=lambda s: s.session)
    out = []
    for s in sessions:
        same = [o for o in by_name if o.condition == s.condition and o.session != s.session]
        if not same:
            raise ModelInputError(
                f"{s.session}: the release has no other {s.condition} session to swap its "
                "camera with; give a release with two"
            )
        others = [o for o in same if participant(o) != participant(s)] or same
        partner = next((o for o in others if o.session > s.session), others[0])
        flow = np.zeros_like(s.flow)
        n = min(len(flow), len(partner.flow))
        flow[:n] = partner.flow[:n]
        out.append(replace(s, flow=flow))
    return out


def participant(session: Inputs) -> str:
    """The pseudonym that starts a release's session name (DESIGN.md 3)."""
    return session.session.split("_", 1)[0]
