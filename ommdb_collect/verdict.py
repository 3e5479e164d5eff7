"""The post-session verdict (DESIGN.md 11): `usable`, or `retake advised` with the reasons,
printed when a session ends and stored in its end record, while the participant is still in
the chair and a retake costs two minutes.

The checks:
- every stream has at least 98% of its nominal rate over the recording (`delivering_window`);
- no stream stalled for more than 1 s;
- the clock was synchronised;
- the belt follows the cues: its slope correlates with the cued direction (+1 inhale,
  -1 exhale, 0 holds), at the participant's lag (0-1.5 s);
- the camera sees breathing: the upper body's vertical motion (`log.signals`) correlates with
  the belt within 1 s of lag, once the robot's own body motion, which moves the camera, is
  regressed out (paper 6.1: some participants' chests did not move visibly in the frame).
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from ommdb_collect.log.session import Session
from ommdb_collect.log.signals import (
    breathing_motion,
    lagged_correlations,
    residual,
    smooth,
)
from ommdb_collect.log.vocabulary import PHASES

RATE_SHARE = 0.98
MAX_TRIM_SHARE = 0.05  # of the window, at each end, where no stream delivered
STALL_S = 1.0
CUE_R = 0.3  # belt slope against the cued direction
CAMERA_R = 0.25  # upper-body motion against the belt
RATED = ("camera", "imu", "motor", "belt")
DIRECTION = {"inhale": 1.0, "top-hold": 0.0, "exhale": -1.0, "bottom-hold": 0.0}


@dataclass
class Verdict:
    usable: bool
    reasons: list[str] = field(default_factory=list)
    measures: dict[str, float] = field(default_factory=dict)

    @property
    def line(self) -> str:
        return "usable" if self.usable else "retake advised: " + "; ".join(self.reasons)

    def as_dict(self) -> dict:
        return asdict(self)


def delivering_window(window_ns: tuple[int, int], streams: list) -> tuple[int, int]:
    """The recording window, from the first sample any stream delivered to the last, trimmed
    by at most `MAX_TRIM_SHARE` of it at each end. The readers' start and stop take host
    time, which a fake rig at 50x multiplies into seconds no stream could fill (all four
    streams read 97-98% once). A stream late or dead still shows against the others, and a
    rig that stops delivering altogether still shows against the cap."""
    if not streams:
        return window_ns
    start, end = window_ns
    most = round((end - start) * MAX_TRIM_SHARE)
    first = min(int(t[0]) for t in streams)
    last = max(int(t[-1]) for t in streams)
    return min(max(start, first), start + most), max(min(end, last), end - most)


def judge(
    session: Session,
    nominal_hz: Mapping[str, float],
    window_ns: tuple[int, int],
    synchronised: bool,
) -> Verdict:
    reasons: list[str] = []
    measures: dict[str, float] = {}
    rated = [session.streams[n].times_ns for n in RATED if len(session.streams.get(n) or ())]
    start, end = delivering_window(window_ns, rated)
    seconds = (end - start) / 1e9
    for name in RATED:
        if name not in nominal_hz:
            continue
        stream = session.streams.get(name)
        share = (len(stream) if stream else 0) / max(nominal_hz[name] * seconds, 1e-9)
        measures[f"{name}_rate_share"] = round(share, 4)
        if share < RATE_SHARE:
            reasons.append(f"{name} at {share:.1%} of its {nominal_hz[name]:g} Hz")
    for e in session.events:
        if e.event.kind == "stall" and e.event.fields.get("duration_s", 0) > STALL_S:
            reasons.append(
                f"{e.event.fields['device']} stalled for {e.event.fields['duration_s']:.1f} s"
            )
    if not synchronised:
        reasons.append("clock not synchronised")
    belt_ok = "belt" in session.streams
    if belt_ok and session.cues:
        r = cue_following(session)
        measures["belt_cue_r"] = round(r, 3)
        if r < CUE_R:
            belt_ok = False  # then the belt is no reference for the camera either
            reasons.append(
                f"belt not following the cues (r = {r:.2f}): check the belt is worn and snug "
                "and the participant hears the chimes"
            )
    if session.frames and belt_ok:
        r = camera_sees_breathing(session)
        measures["camera_belt_r"] = round(r, 3)
        if r < CAMERA_R:
            reasons.append(
                f"camera does not see breathing motion (r = {r:.2f}): reposition the robot or "
                "the participant"
            )
    return Verdict(not reasons, reasons, measures)


def cue_following(session: Session, max_lag_s: float = 1.5) -> float:
    """The best r of the belt's slope against the cued direction, the belt lagging 0-1.5 s."""
    belt = session.stream("belt")
    t = belt.times_ns
    period_s = float(np.median(np.diff(t))) / 1e9 if len(t) > 1 else 0.05
    force = smooth(belt.column("force_n"), max(1, round(0.5 / period_s) | 1))
    slope = np.gradient(force, t / 1e9)
    codes = session.cue_timeline().at(t)
    cued = codes >= 0
    if cued.sum() < 10:
        return 0.0
    direction = np.array([DIRECTION[PHASES[c]] if c >= 0 else 0.0 for c in codes])
    lags = round(max_lag_s / period_s)
    # r of slope[i + k] against direction[i]: the belt moves k samples after the cue
    r = lagged_correlations(slope[cued], direction[cued], lags)
    return float(r[lags:].max())


def camera_sees_breathing(session: Session, max_lag_s: float = 1.0) -> float:
    """The best |r| of the upper body's motion against the belt force within `max_lag_s`."""
    camera, belt = session.stream("camera"), session.stream("belt")
    used, motion = breathing_motion(session.frames or [])
    if len(used) < 20:
        return 0.0
    at = camera.times_ns[used]
    force = np.interp(at, belt.times_ns, belt.column("force_n"))
    regressors = []
    if "motor" in session.streams:  # the camera rides on the breathing body
        motor = session.streams["motor"]
        regressors.append(np.interp(at, motor.times_ns, motor.column("position_mm")))
    if regressors:
        motion, force = residual(motion, *regressors), residual(force, *regressors)
    step_s = float(np.median(np.diff(at))) / 1e9
    r = lagged_correlations(motion, force, round(max_lag_s / step_s))
    return float(np.abs(r).max())
