"""The post-session verdict (DESIGN.md 11): `usable`, or `retake advised` with the reasons,
printed when a session ends and stored in its end record, while the participant is still in
the chair and a retake costs two minutes.

The checks:
- every stream has at least 98% of its nominal rate over the recording (`delivering_window`);
- no stream stalled for more than 1 s (every stall, however short, is listed as an outage);
- the robot made every body move the protocol asked for, and no device reported a hardware
  fault (a servo that switched its torque off);
- the clock was synchronised;
- the belt shows breathing: power in the breathing band, whatever the participant breathed.
  How much of the session they followed the cue is measured and reported, never a reason:
  a participant who breathes off the cue gives data, not a fault (docs/study-day.md);
- the camera sees breathing: the upper body's vertical motion (`log.signals`) correlates with
  the belt within 1 s of lag, once the robot's own body motion, which moves the camera, is
  taken out (paper 6.1: some participants' chests did not move visibly in the frame).
With `--estimator`, the live estimate is measured against the belt: the share of its
frames whose phase is the belt's (rising inhale, falling exhale, still hold), never a reason.
An estimator that stopped is an outage; in a companion condition, whose body follows the
estimate, it is a reason too.
Where the evidence cannot settle a check (too few frames, no breathing on the belt to compare
the camera with), the verdict says `not judged` instead of advising a retake.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass, field

import numpy as np

from ommdb_collect.log.alignment import camera_motion
from ommdb_collect.log.records import time_ns
from ommdb_collect.log.session import Session
from ommdb_collect.log.signals import lagged_correlations, smooth
from ommdb_collect.log.vocabulary import EXTENSION_CONDITIONS, PHASES, PHASES3

RATE_SHARE = 0.98
MAX_TRIM_SHARE = 0.05  # of the window, at each end, where no stream delivered
STALL_S = 1.0
BREATHING_SWING_N = 0.15  # the belt's breathing-band sd below which it shows no breathing
CAMERA_R = 0.25  # upper-body motion against the belt
MIN_CAMERA_S = 20.0  # fewer seconds of frames than this: the camera is not judged
ON_CUE_SLOPE = 0.35  # a cued move's mean slope (over the belt's 90th percentile) to follow it
RATED = ("camera", "imu", "motor", "belt")
DIRECTION = {"inhale": 1.0, "top-hold": 0.0, "exhale": -1.0, "bottom-hold": 0.0}


@dataclass
class Verdict:
    usable: bool
    reasons: list[str] = field(default_factory=list)
    measures: dict[str, float] = field(default_factory=dict)
    not_judged: list[str] = field(default_factory=list)  # checks the evidence could not settle
    outages: list[str] = field(default_factory=list)  # every stream's gaps, however short

    @property
    def line(self) -> str:
        outages = [f"outages: {', '.join(self.outages)}"] if self.outages else []
        if not self.usable:
            return "retake advised: " + "; ".join([*self.reasons, *outages])
        notes = []
        if "on_cue_share" in self.measures:
            notes.append(f"on the cue for {self.measures['on_cue_share']:.0%} of the session")
        if "estimate_belt_agreement" in self.measures:
            share = self.measures["estimate_belt_agreement"]
            notes.append(f"live estimate agrees with the belt on {share:.0%} of its frames")
        notes += [f"not judged: {n}" for n in self.not_judged] + outages
        return "usable" + (f" ({'; '.join(notes)})" if notes else "")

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
    verdict = Verdict(True)
    _judge_rates(verdict, session, nominal_hz, window_ns)
    for e in session.events:
        if e.event.kind != "stall":
            continue
        device, duration_s = e.event.fields["device"], e.event.fields.get("duration_s", 0)
        began_s = (time_ns(e.event.fields["start"]) - window_ns[0]) / 1e9
        verdict.outages.append(f"{device} {duration_s:.2f} s at {began_s:.1f} s")
        if duration_s > STALL_S:
            verdict.reasons.append(f"{device} stalled for {duration_s:.1f} s")
    _judge_outages(verdict, session)
    _judge_estimate(verdict, session)
    if not synchronised:
        verdict.reasons.append("clock not synchronised")
    breathing = "belt" in session.streams and _judge_belt(verdict, session)
    if session.frames:
        _judge_camera(verdict, session, breathing)
    verdict.usable = not verdict.reasons
    return verdict


def _judge_outages(verdict: Verdict, session: Session) -> None:
    """What the streams' rates cannot show: a robot that stopped breathing with the cue."""
    events = [e.event for e in session.events]
    missed = [e for e in events if e.kind == "dropout" and e.fields.get("missed") == "move"]
    if missed:
        verdict.reasons.append(f"robot missed {len(missed)} body move(s) ({missed[0].message})")
    verdict.reasons += [e.message for e in events if e.kind == "fault"]


def _judge_estimate(verdict: Verdict, session: Session) -> None:
    """The live estimate against the belt, and its outage, if any."""
    for e in session.events:
        if e.event.kind == "dropout" and e.event.fields.get("device") == "estimator":
            verdict.outages.append(e.event.message)
            if session.id.condition in EXTENSION_CONDITIONS:
                verdict.reasons.append(f"the body stopped following the person ({e.event.message})")
    estimate = session.streams.get("estimate")
    if estimate is None or not len(estimate) or "belt" not in session.streams:
        return
    shown = belt_phases(session, estimate.times_ns)
    agree = shown == estimate.column("class").astype(int)
    verdict.measures["estimate_belt_agreement"] = round(float(agree.mean()), 3)


def belt_phases(session: Session, times_ns: np.ndarray) -> np.ndarray:
    """The phase the belt shows at `times_ns`, as indices into PHASES3: an inhale where the
    force rises, an exhale where it falls, a hold where it stays (the slope's threshold is
    the cue-following check's)."""
    t, z = belt_slope_z(session)
    z = np.interp(times_ns, t, z)
    codes = np.full(len(z), PHASES3.index("hold"))
    codes[z >= ON_CUE_SLOPE] = PHASES3.index("inhale")
    codes[z <= -ON_CUE_SLOPE] = PHASES3.index("exhale")
    return codes


def _judge_rates(
    verdict: Verdict, session: Session, nominal_hz: Mapping[str, float], window_ns: tuple[int, int]
) -> None:
    rated = [session.streams[n].times_ns for n in RATED if len(session.streams.get(n) or ())]
    start, end = delivering_window(window_ns, rated)
    seconds = (end - start) / 1e9
    for name in RATED:
        if name not in nominal_hz:
            continue
        stream = session.streams.get(name)
        share = (len(stream) if stream else 0) / max(nominal_hz[name] * seconds, 1e-9)
        verdict.measures[f"{name}_rate_share"] = round(share, 4)
        if share < RATE_SHARE:
            verdict.reasons.append(f"{name} at {share:.1%} of its {nominal_hz[name]:g} Hz")


def _judge_belt(verdict: Verdict, session: Session) -> bool:
    """Does the belt show breathing? A belt that does is the participant's record, however
    well they followed the cue: how well is a measure, not a reason to retake."""
    swing = breathing_swing(session)
    verdict.measures["belt_breathing_n"] = round(swing, 3)
    if swing < BREATHING_SWING_N:
        verdict.reasons.append(
            f"belt shows no breathing (sd {swing:.2f} N in the breathing band): check the belt "
            "is worn, snug and switched on"
        )
        return False
    if session.cues:
        r, lag_s = cue_following(session)
        verdict.measures["belt_cue_r"] = round(r, 3)
        verdict.measures["on_cue_share"] = round(on_cue_share(session, lag_s), 3)
    return True


def _judge_camera(verdict: Verdict, session: Session, belt_breathing: bool) -> None:
    """The camera is judged against the belt, never the cue, so that a participant who
    breathes off the cue is judged as well as one who follows it."""
    frames = session.frames or []
    used = [i for i in range(0, len(frames), 3) if frames[i] is not None]  # as the motion's
    times = session.streams["camera"].times_ns if "camera" in session.streams else []
    seconds = (int(times[used[-1]]) - int(times[used[0]])) / 1e9 if len(used) > 1 else 0.0
    if not belt_breathing:
        verdict.not_judged.append("camera (no breathing on the belt to compare it with)")
        return
    if seconds < MIN_CAMERA_S:
        verdict.not_judged.append(f"camera ({seconds:.0f} s of frames, under {MIN_CAMERA_S:g})")
        return
    r = camera_sees_breathing(session)
    verdict.measures["camera_belt_r"] = round(r, 3)
    if r < CAMERA_R:
        verdict.reasons.append(
            f"camera does not see breathing motion (r = {r:.2f}): reposition the robot or "
            "the participant"
        )


def breathing_swing(session: Session) -> float:
    """The sd of the belt force in the breathing band: smoothed over 0.5 s, less its 15 s
    trend (a strap settling, a belt's drift)."""
    belt = session.stream("belt")
    period_s = _period_s(belt.times_ns)
    force = belt.column("force_n")
    band = smooth(force, _odd(0.5 / period_s)) - smooth(force, _odd(15.0 / period_s))
    return float(np.std(band)) if len(band) > 1 else 0.0


def cue_following(session: Session, max_lag_s: float = 1.5) -> tuple[float, float]:
    """The best r of the belt's slope against the cued direction, and the lag (s) it is at,
    the belt moving from 1 s before the cue to `max_lag_s` after it."""
    belt = session.stream("belt")
    t = belt.times_ns
    period_s = _period_s(t)
    slope = _slope(belt.column("force_n"), t, period_s)
    codes = session.cue_timeline().at(t)
    cued = codes >= 0
    if cued.sum() < 10:
        return 0.0, 0.0
    direction = np.array([DIRECTION[PHASES[c]] if c >= 0 else 0.0 for c in codes])
    early, late = round(1.0 / period_s), round(max_lag_s / period_s)
    lags = max(early, late)
    # r of slope[i + k] against direction[i]: the belt moves k samples after the cue
    r = lagged_correlations(slope[cued], direction[cued], lags)[lags - early :]
    best = int(np.argmax(r))
    return float(r[best]), (best - early) * period_s


def belt_slope_z(session: Session) -> tuple[np.ndarray, np.ndarray]:
    """(belt times, the force's slope over its 90th percentile): the scale on which a rise,
    a fall or a hold is told apart, the same for the cue check and the live estimate's."""
    belt = session.stream("belt")
    t = belt.times_ns
    slope = _slope(belt.column("force_n"), t, _period_s(t))
    return t, slope / max(float(np.percentile(np.abs(slope), 90)), 1e-12)


def on_cue_share(session: Session, lag_s: float) -> float:
    """The share of the cued time whose phase the belt shows, at the participant's lag: a
    cued inhale (exhale) where the force rises (falls) on average, a hold where it stays."""
    t, z = belt_slope_z(session)
    timeline = session.cue_timeline()
    followed = total = 0.0
    lag_ns = round(lag_s * 1e9)
    for start, end, code in zip(timeline.starts_ns, timeline.ends_ns, timeline.codes, strict=True):
        inside = (t >= start + lag_ns) & (t < end + lag_ns)
        if not inside.any():
            continue
        direction = DIRECTION[PHASES[code]]
        mean = float(z[inside].mean())
        ok = mean * direction >= ON_CUE_SLOPE if direction else abs(mean) < ON_CUE_SLOPE
        followed += float(end - start) * ok
        total += float(end - start)
    return followed / total if total else 0.0


def camera_sees_breathing(session: Session, max_lag_s: float = 1.0) -> float:
    """The best r of the upper body's motion against the belt force within `max_lag_s`,
    once what else moves the picture is taken out: the camera's own motion, read from the
    room behind the participant, then the robot's body (on which the camera rides, and which
    moves the nearer participant further than the room) and in the lap the tilt the IMU
    measures (`alignment.camera_motion`). An empty room's plain middle reads no motion.

    In a breathing condition the participant breathes with the robot, so the body's motion
    and the force move together. Regressing the body out of both sides (as this once did)
    took the shared breathing with it: clean breathing-lap sessions read r = 0.23-0.53. So
    the motion is fitted on the force and those confounds together, and only the confounds'
    own parts are taken out of it: what is left is the participant, seen by the camera,
    against the belt. Without the tilt, the lap's sway alone read r = 0.2 against the belt of
    a participant out of frame."""
    camera = camera_motion(session, every=3)
    if camera is None:
        return 0.0
    at, motion, confounds = camera.t, camera.person, camera.confounds
    belt = session.stream("belt")
    force = np.interp(at, belt.times_ns, belt.column("force_n"))
    motion = motion - _own_part(motion, force, confounds)
    step_s = float(np.median(np.diff(at))) / 1e9
    r = lagged_correlations(motion, force, round(max_lag_s / step_s))
    return float(r.max())


def _own_part(y: np.ndarray, x: np.ndarray, confounds: list[np.ndarray]) -> np.ndarray:
    """What `confounds` explain of `y` in a least-squares fit on `x` and them together."""
    moving = [c - c.mean() for c in confounds if np.ptp(c) > 0]
    if not moving:
        return np.zeros_like(y)
    design = np.column_stack([x, *moving, np.ones(len(y))])
    coefficients, *_ = np.linalg.lstsq(design, y, rcond=None)
    return np.column_stack(moving) @ coefficients[1 : 1 + len(moving)]


def _slope(force: np.ndarray, t_ns: np.ndarray, period_s: float) -> np.ndarray:
    return np.gradient(smooth(force, _odd(0.5 / period_s)), t_ns / 1e9)


def _period_s(t_ns: np.ndarray) -> float:
    return float(np.median(np.diff(t_ns))) / 1e9 if len(t_ns) > 1 else 0.05


def _odd(n: float) -> int:
    return max(1, round(n) | 1)
