"""Stream alignment measured from the data itself. Chrony bounds the hosts' clocks, but not the
path from each sensor to its timestamp: a camera time mapped wrongly from the sensor clock, or
a belt start guessed late, would shift a whole stream while every clock check stays green.
The participant's breathing and the robot's own motion show in several streams at once, so
their content says how far apart the stamps are.

- **camera against belt**: the upper body's motion in the picture (`signals.breathing_motion`,
  the verdict's signal) against the force, both with what else moves the picture (the robot
  body, the lap's tilt: `camera_motion`) regressed out: a partial correlation, which places
  a lag; the verdict, which must judge how well the camera sees, takes only their own parts
  out of the motion (verdict.py);
- **IMU against motor**, when the robot breathes: the body's vertical acceleration, as the IMU
  feels it and as the motor's measured positions give it;
- **IMU against camera**, in the lap: the picture's shake against the IMU's angular velocity.

Each lag is the shift of the second stream that best matches the first, searched in 5 ms
steps over +-0.5 s and refined by a parabola through the peak. It is positive when the first
stream's stamps are late. A peak below the pair's `MIN_PEAK_R` or at the edge of the search,
or under 60 s of overlap, is "not measurable": never a pass or a fail on its own.

The picture moves in steps of whole pixels on the fake rig, so the camera's timing lives in
when each step happens: 15 Hz of frames placed 34 unshifted table sessions at -4 to +16 ms
(mean +4). Camera against belt counts only at r >= 0.975. Where something else moves the
picture (the lap's sway, the robot breathing in step with the participant), its peaks
reached r 0.93-0.965 and sat up to 150 ms off on unshifted sessions: the regression cannot
part two signals that move together. In the lap, the IMU against the camera's shake, whose
fast motion places the lag within 5 ms at r >= 0.9, measures instead
(docs/dataset-format.md, "Alignment").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ommdb_collect.log.errors import UnreadableFrameError
from ommdb_collect.log.session import Session
from ommdb_collect.log.signals import breathing_motion, residual, row_correlations, smooth

SEARCH_S = 0.5
STEP_S = 0.005
# The weakest peak a pair's lag counts from: below it, peaks were too flat to place.
MIN_PEAK_R = {"camera-belt": 0.975, "imu-motor": 0.9, "imu-camera": 0.9}
MIN_SECONDS = 60.0  # a few breaths can line up at a wrong shift
BOUND_MS = 50.0  # a larger lag with a clear peak flags the session
FRAMES_EVERY = 2  # 15 Hz of a 30 fps camera: the picture's steps placed within a frame pair
PAIRS = ("camera-belt", "imu-motor", "imu-camera")
BLOCK_VALUES = 2_000_000  # interpolated values in one block of shifts: 16 MB


@dataclass(frozen=True)
class Lag:
    pair: str  # "camera-belt": the camera's stamps against the belt's
    lag_ms: float | None  # None: not measurable
    peak_r: float

    def state(self, bound_ms: float = BOUND_MS) -> str:
        if self.lag_ms is None:
            return "not measurable"
        return "flagged" if abs(self.lag_ms) > bound_ms else "ok"


def session_lags(session: Session) -> list[Lag]:
    """Every pair the session's condition can show; the session needs its frames loaded."""
    lags = []
    try:
        camera = camera_motion(session)
    except UnreadableFrameError:  # the camera's pairs are not measurable; the others are
        camera = None
    if camera is not None and "belt" in session.streams:
        t, motion, confounds = camera
        belt = session.stream("belt")
        lags.append(lag("camera-belt", t, motion, belt.times_ns, belt.column("force_n"), confounds))
    robot_breathes = session.id.condition.startswith("breathing-")  # vocabulary.CONDITIONS
    if robot_breathes and {"imu", "motor"} <= set(session.streams):
        imu, (t_m, acc_m) = session.stream("imu"), _motor_acceleration(session)
        lags.append(lag("imu-motor", imu.times_ns, imu.column("acc_z"), t_m, acc_m))
    if camera is not None and session.id.condition.endswith("lap") and "imu" in session.streams:
        t, motion, _ = camera
        imu = session.stream("imu")
        gyro = max((imu.column(c) for c in ("gyro_x", "gyro_y")), key=lambda g: np.std(g))
        # a third of a second's mean first: the 15 Hz signal's steps made the shake's peaks
        # r 0.76-0.86, where they reached 0.90-0.94 (the lap's tilt is slower than that)
        shake = np.gradient(smooth(motion, 5), t / 1e9)
        lags.append(lag("imu-camera", imu.times_ns, gyro, t, shake, either_sign=True))
    return lags


def lag(
    pair: str,
    t_a: np.ndarray,
    a: np.ndarray,
    t_b: np.ndarray,
    b: np.ndarray,
    confounds: list[np.ndarray] | None = None,
    either_sign: bool = False,
) -> Lag:
    """How late stream a's stamps are against stream b's: the shift tau for which a(t) best
    matches b(t - tau), b interpolated at the shifted times. With `confounds` (signals at a's
    times that move a too, on a's own clock), the match is their partial correlation: both
    sides with what the confounds explain removed."""
    t_a, t_b = np.asarray(t_a, dtype=np.int64), np.asarray(t_b, dtype=np.int64)
    margin = round(SEARCH_S * 1e9)
    inside = (t_a >= t_b[0] + margin) & (t_a <= t_b[-1] - margin) if len(t_b) else t_a < 0
    if inside.sum() < 20 or len(t_b) < 20 or np.ptp(t_a[inside]) < MIN_SECONDS * 1e9:
        return Lag(pair, None, 0.0)
    x = (t_a[inside] - t_a[inside][0]) / 1e9
    base = (t_b - t_a[inside][0]) / 1e9
    regressors = [x, *(c[inside] for c in confounds or [])]
    a_left = residual(a[inside], *regressors)
    taus = np.arange(-SEARCH_S, SEARCH_S + STEP_S / 2, STEP_S)
    rows = max(1, BLOCK_VALUES // len(x))  # shifts scored at once: memory flat in a long session
    scores = np.concatenate(
        [
            row_correlations(
                residual(np.interp(x - block[:, np.newaxis], base, b), *regressors), a_left
            )
            for block in np.array_split(taus, -(-len(taus) // rows))
        ]
    )
    scores = np.nan_to_num(scores, nan=-1.0)  # a flat stretch of a signal, not a peak
    if either_sign:
        scores = np.abs(scores)
    best = int(np.argmax(scores))
    if scores[best] < MIN_PEAK_R[pair] or best in (0, len(taus) - 1):
        return Lag(pair, None, float(scores[best]))
    y0, y1, y2 = scores[best - 1 : best + 2]
    curvature = y0 - 2 * y1 + y2
    offset = 0.5 * (y0 - y2) / curvature if curvature else 0.0
    return Lag(pair, float((taus[best] + offset * STEP_S) * 1e3), float(y1))


def camera_motion(
    session: Session, every: int = FRAMES_EVERY
) -> tuple[np.ndarray, np.ndarray, list[np.ndarray]] | None:
    """(times, upper-body motion in the picture, what else moves the picture on the robot's
    clock: the body's position, and in the lap the tilt the IMU integrates), from every
    `every`-th frame; the verdict uses it too."""
    if not session.frames or "camera" not in session.streams:
        return None
    used, motion = breathing_motion(session.frames, every)
    if len(used) < 20:
        return None
    t = session.stream("camera").times_ns[used]
    confounds = []
    if "motor" in session.streams:  # the camera rides on the breathing body
        motor = session.stream("motor")
        confounds.append(np.interp(t, motor.times_ns, motor.column("position_mm")))
    if session.id.condition.endswith("lap") and "imu" in session.streams:  # the lap's sway
        imu = session.stream("imu")
        seconds = (imu.times_ns - imu.times_ns[0]) / 1e9
        for axis in ("gyro_x", "gyro_y"):
            tilt = np.concatenate([[0.0], np.cumsum(np.diff(seconds) * imu.column(axis)[1:])])
            confounds.append(np.interp(t, imu.times_ns, tilt))
    return t, motion, confounds


def _motor_acceleration(session: Session) -> tuple[np.ndarray, np.ndarray]:
    """The body's vertical acceleration (m/s^2) from the servo's measured positions."""
    motor = session.stream("motor")
    t = motor.times_ns
    seconds = (t - t[0]) / 1e9
    position_m = smooth(motor.column("position_mm"), 3) / 1000
    return t, np.gradient(np.gradient(position_m, seconds), seconds)
