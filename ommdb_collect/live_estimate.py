"""The live phase estimate while a session records (`collect run --estimator`): camera frames
taken at 10 Hz, as the model was trained (paper 4.2), go with the IMU and motor readings of
their instant to the estimator's process, and each estimate is logged on `/estimate/phase`.

The camera's reader only offers a frame: a deque bounded at `QUEUE_SIZE` takes it, dropping
the oldest when full and counting the drop, so the recorder never waits for the estimator.
A feeder thread hands the frames over one at a time. When the estimator's process ends or
hangs, a `dropout` event names it and the time, and the session records on without it.

The IMU and motor readings that go with a frame are the last taken at or before its stamp.
The 10 Hz frames are the first at or after each 100 ms step from the first frame, within
half a 30 Hz frame; the release takes the last at or before each step (DESIGN.md 8). The
live one is up to one camera frame (33 ms) later, and never waits for the next frame.
"""

from __future__ import annotations

import threading
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass, field, replace

from devices.base import Sample
from devices.clock import Clock, seconds_to_ns
from ommdb_collect.estimator_process import Answer, EstimatorGone, EstimatorProcess, FrameInput
from ommdb_collect.log.records import EstimateRecord
from ommdb_collect.recorder import HISTORY_S, Recorder

ESTIMATE_HZ = 10.0
PERIOD_NS = seconds_to_ns(1 / ESTIMATE_HZ)
EARLY_NS = seconds_to_ns(1 / 60)  # half a 30 Hz frame: a frame this early still counts
GAP_NS = PERIOD_NS * 3 // 2  # frames further apart than this: the flow starts again
QUEUE_SIZE = 8  # frames waiting for the estimator: 0.8 s at 10 Hz
IDLE_S = 1.0
OnEstimate = Callable[[EstimateRecord], None]


@dataclass
class EstimateStats:
    """What the live view and the log's end record say of the estimate."""

    offered: int = 0  # frames taken for it at 10 Hz
    dropped: int = 0  # the oldest waiting, dropped for a newer one
    estimates: int = 0
    skipped: int = 0  # frames it could not decode
    gaps: int = 0  # frames estimated after a gap (camera, queue drop, skip): motion restarted
    outage: str | None = None
    last: EstimateRecord | None = None
    history: deque[tuple[int, str]] = field(
        default_factory=lambda: deque(maxlen=round(HISTORY_S * ESTIMATE_HZ))
    )

    def as_dict(self) -> dict:
        return {
            "offered": self.offered,
            "dropped": self.dropped,
            "estimates": self.estimates,
            "skipped": self.skipped,
            "gaps": self.gaps,
            "outage": self.outage,
        }


class LiveEstimate:
    def __init__(
        self,
        clock: Clock,
        recorder: Recorder,
        process: EstimatorProcess,
        queue_size: int = QUEUE_SIZE,
    ) -> None:
        self.clock, self.recorder, self.process = clock, recorder, process
        self._listeners: list[OnEstimate] = []
        self.stats = EstimateStats()
        self._queue: deque[FrameInput] = deque(maxlen=queue_size)
        self._next_ns: int | None = None
        self._last_ns: int | None = None  # the stamp of the frame estimated last
        self._wake = threading.Event()
        self._stopping = False
        self._feeder: threading.Thread | None = None
        recorder.tap("camera", self.offer)

    def listen(self, on_estimate: OnEstimate) -> None:
        """`on_estimate` gets each estimate, on the feeder's thread (the companion body)."""
        self._listeners.append(on_estimate)

    def start(self) -> None:
        self._feeder = self.clock.spawn(self._feed, "estimator-feed")

    def stop(self) -> None:
        """Estimate what is queued, then stop the process; before the recorder stops, so
        the last estimates are logged."""
        self._stopping = True
        self._wake.set()
        if self._feeder is not None:
            self.clock.join(self._feeder)
        self.process.close()

    def offer(self, sample: Sample) -> None:
        """On the camera's reader thread: take the frame if it is the next at 10 Hz."""
        taken = sample.taken_ns
        if self._stopping or self.stats.outage:
            return
        if self._next_ns is None:
            self._next_ns = taken
        if taken < self._next_ns - EARLY_NS:
            return
        self._next_ns += PERIOD_NS
        if self._next_ns <= taken - EARLY_NS:  # after a gap in the frames: step on from here
            self._next_ns = taken + PERIOD_NS
        if len(self._queue) == self._queue.maxlen:
            self.stats.dropped += 1  # the deque drops its oldest on append
        self._queue.append(FrameInput(taken, sample.value.jpeg, *self._readings(taken)))
        self.stats.offered += 1
        self._wake.set()

    def _readings(self, stamp_ns: int) -> tuple[tuple[float, ...], float]:
        """The IMU's and the motor's readings as of the frame's stamp: the last taken at or
        before it, as the release's grid takes them (DESIGN.md 8); still and at rest before
        the first."""
        imu, motor = self._as_of("imu", stamp_ns), self._as_of("motor", stamp_ns)
        vector = (0.0,) * 6
        if imu is not None:
            vector = (*imu.linear_acceleration, *imu.angular_velocity)
        return vector, motor.position_mm if motor is not None else 0.0

    def _as_of(self, device: str, stamp_ns: int):
        stats = self.recorder.stats.get(device)
        history = list(stats.history) if stats is not None else []
        return next((value for taken, value in reversed(history) if taken <= stamp_ns), None)

    def _feed(self) -> None:
        try:
            while True:
                self._wake.clear()
                if self._queue:
                    if not self._estimate(self._queue.popleft()):
                        return
                    continue
                if self._stopping:
                    return
                wake_at = self.clock.monotonic_ns() + seconds_to_ns(IDLE_S)
                self.clock.sleep_until(wake_at, self._wake)
        except Exception as e:  # a listener's or the log's: the estimate stops, and says so
            self._outage(f"the live estimate failed ({type(e).__name__}: {e})")

    def _estimate(self, frame: FrameInput) -> bool:
        last, self._last_ns = self._last_ns, frame.stamp_ns
        after_gap = last is not None and frame.stamp_ns - last > GAP_NS
        self.stats.gaps += after_gap
        try:
            answer = self.process.ask(replace(frame, after_gap=after_gap))
        except EstimatorGone as e:
            self._outage(str(e))
            return False
        if answer.phase is None:
            self.stats.skipped += 1
            self._last_ns = 0  # its flow kept the frame before this one: the next is after a gap
            self.recorder.event("warning", f"estimator: frame skipped ({answer.skipped})")
            return True
        self._publish(answer)
        return True

    def _publish(self, answer: Answer) -> None:
        latency_ms = (self.clock.realtime_ns() - answer.stamp_ns) / 1e6
        record = EstimateRecord(
            answer.phase,
            answer.probabilities,
            round(answer.compute_ms, 3),
            round(latency_ms, 3),
        )
        self.recorder.publish(record, answer.stamp_ns)
        self.stats.estimates += 1
        self.stats.last = record
        self.stats.history.append((answer.stamp_ns, answer.phase))
        for listener in self._listeners:
            listener(record)

    def _outage(self, why: str) -> None:
        at_s = (self.clock.realtime_ns() - self.recorder.started_ns) / 1e9
        self.stats.outage = f"{why} at {at_s:.1f} s"
        self._queue.clear()
        self.recorder.event(
            "dropout",
            f"estimator: {why}; no live estimate from {at_s:.1f} s on",
            device="estimator",
            at_s=round(at_s, 3),
        )
