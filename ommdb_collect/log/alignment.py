"""Stream alignment measured from the data itself. Chrony bounds the hosts' clocks, but not the
path from each sensor to its timestamp: a camera time mapped wrongly from the sensor clock, or
a belt start guessed late, would shift a whole stream while every clock check stays green.
The participant's breathing and the robot's own motion show in several streams at once, so
their content says how far apart the stamps are.

- **camera against belt**, when the robot rests: the upper body's motion against the room
  behind it (`signals.picture_motion`, the verdict's signal) against the force, both with
  what else moves the person in the picture (the lap's tilt: `CameraMotion.confounds`)
  regressed out: a partial correlation, which places a lag; the verdict, which must judge how
  well the camera sees, takes only their own parts out of the motion (verdict.py);
- **IMU against motor**, when the robot breathes: the body's vertical acceleration, as the IMU
  feels it and as the motor's measured positions give it;
- **camera against motor**, when the robot breathes at the table: the camera rides on the
  body, so the room drops in the picture as the body rises (0.21 px per mm at 2.5 m);
- **IMU against camera**, in the lap: the room's shake (its motion less what the body's rise
  explains) against the IMU's angular velocity.

Each lag is the shift of the second stream that best matches the first, searched in 5 ms
steps over +-0.5 s and refined by a parabola through the peak. It is positive when the first
stream's stamps are late. A peak below the pair's `MIN_PEAK_R` or at the edge of the search,
or under 60 s of overlap, is "not measurable": never a pass or a fail on its own.

Where the robot breathes, the participant breathes with it, and the person's motion in the
picture and the body's move together: regressing the body out cannot part them, and camera
against belt peaked at r >= 0.975 up to 76 ms off on unshifted sessions. The motor (at the
table) and the shake (in the lap) place the camera there instead. In the lap, camera against
motor peaked 47-110 ms off on an unshifted session, the gyro's integrated tilt unable to take
out the shake, whole pixels on the fake rig until round 36 (docs/dataset-format.md,
"Alignment").
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ommdb_collect.log.errors import UnreadableFrameError
from ommdb_collect.log.session import Session, Stream
from ommdb_collect.log.signals import picture_motion, residual, row_correlations, smooth

SEARCH_S = 0.5
STEP_S = 0.005
# The weakest peak a pair's lag counts from: below it, peaks were too flat to place.
MIN_PEAK_R = {"camera-belt": 0.975, "imu-motor": 0.9, "camera-motor": 0.9, "imu-camera": 0.9}
MIN_SECONDS = 60.0  # a few breaths can line up at a wrong shift
BOUND_MS = 50.0  # a larger lag with a clear peak flags the session
FRAMES_EVERY = 2  # 15 Hz of a 30 fps camera: a lag placed within a frame pair
PAIRS = ("camera-belt", "imu-motor", "camera-motor", "imu-camera")
CAMERA_PAIRS = ("camera-belt", "camera-motor", "imu-camera")  # the pairs that place the camera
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


def places_camera(lags: list[Lag]) -> bool:
    """Whether a measured pair ties the camera's stamps to another stream's."""
    return any(g.pair in CAMERA_PAIRS and g.lag_ms is not None for g in lags)


def session_lags(session: Session) -> list[Lag]:
    """Every pair the session's condition can show; the session needs its frames loaded."""
    lags = []
    try:
        camera = camera_motion(session)
    except UnreadableFrameError:  # the camera's pairs are not measurable; the others are
        camera = None
    condition = session.id.condition  # vocabulary.CONDITIONS and the companion extensions
    robot_breathes = not condition.startswith("not-breathing-")
    at_table = condition.endswith("table")
    if camera is not None and not robot_breathes and "belt" in session.streams:
        belt = session.stream("belt")
        force = belt.column("force_n")
        lags.append(
            lag("camera-belt", camera.t, camera.person, belt.times_ns, force, camera.confounds)
        )
    if robot_breathes and {"imu", "motor"} <= set(session.streams):
        imu, (t_m, acc_m) = session.stream("imu"), _motor_acceleration(session)
        lags.append(lag("imu-motor", imu.times_ns, imu.column("acc_z"), t_m, acc_m))
    if camera is not None and robot_breathes and at_table and "motor" in session.streams:
        motor = session.stream("motor")
        position = motor.column("position_mm")
        lags.append(lag("camera-motor", camera.t, camera.room, motor.times_ns, position))
    if camera is not None and not at_table and "imu" in session.streams:
        lags.append(_imu_against_shake(session.stream("imu"), camera))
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


@dataclass(frozen=True)
class CameraMotion:
    """What the picture shows moving, at the frames used, and what else moves it."""

    t: np.ndarray  # the frames' stamps
    person: np.ndarray  # the upper body's upward motion against the room, px
    room: np.ndarray  # the room's downward motion in the picture: the camera's own, px
    body: np.ndarray | None  # the robot body's position (mm), when a motor is logged
    tilt: list[np.ndarray]  # in the lap, the tilt the IMU integrates about x and y (rad)

    @property
    def shake(self) -> np.ndarray:
        """The room's motion less what the body's rise explains: the lap's shake."""
        if self.body is None or np.ptp(self.body) == 0:
            return self.room
        return residual(self.room, self.body)

    @property
    def confounds(self) -> list[np.ndarray]:
        """What else moves the person in the picture: the body the camera rides on (the
        participant, nearer than the room, drops further as it rises), and the lap's tilt.
        The verdict takes their own parts out of the motion."""
        return ([] if self.body is None else [self.body]) + self.tilt


def camera_motion(session: Session, every: int = FRAMES_EVERY) -> CameraMotion | None:
    """The picture's motion from every `every`-th frame; the verdict uses it too."""
    if not session.frames or "camera" not in session.streams:
        return None
    used, person, room = picture_motion(session.frames, every)
    if len(used) < 20:
        return None
    t = session.stream("camera").times_ns[used]
    body = None
    if "motor" in session.streams:  # the camera rides on the breathing body
        motor = session.stream("motor")
        body = np.interp(t, motor.times_ns, motor.column("position_mm"))
    tilt = []
    if session.id.condition.endswith("lap") and "imu" in session.streams:  # the lap's sway
        imu = session.stream("imu")
        seconds = (imu.times_ns - imu.times_ns[0]) / 1e9
        for axis in ("gyro_x", "gyro_y"):
            angle = np.concatenate([[0.0], np.cumsum(np.diff(seconds) * imu.column(axis)[1:])])
            tilt.append(np.interp(t, imu.times_ns, angle))
    return CameraMotion(t, person, room, body, tilt)


def _imu_against_shake(imu: Stream, camera: CameraMotion) -> Lag:
    """The IMU's angular velocity about the axis that best matches the room's shake rate."""
    # a third of a second's mean first, against the flow's noise from frame to frame (kept
    # from the fake rig's whole-pixel shake, until round 36; the smooth shake is not tried bare)
    shake = np.gradient(smooth(camera.shake, 5), camera.t / 1e9)
    found = [
        lag("imu-camera", imu.times_ns, imu.column(axis), camera.t, shake, either_sign=True)
        for axis in ("gyro_x", "gyro_y")
    ]
    return max(found, key=lambda g: g.peak_r)


def _motor_acceleration(session: Session) -> tuple[np.ndarray, np.ndarray]:
    """The body's vertical acceleration (m/s^2) from the servo's measured positions."""
    motor = session.stream("motor")
    t = motor.times_ns
    seconds = (t - t[0]) / 1e9
    position_m = smooth(motor.column("position_mm"), 3) / 1000
    return t, np.gradient(np.gradient(position_m, seconds), seconds)
