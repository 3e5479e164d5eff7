"""The robot's head camera: JPEG frames with the sensor's own timestamp."""

from __future__ import annotations

import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass

from devices.base import DeviceError, DeviceInfo, NoticeBoard, Sample
from devices.clock import NS_PER_S, Clock, realtime_offset_ns

WIDTH, HEIGHT, FPS = 640, 360, 30.0


@dataclass(frozen=True)
class Frame:
    jpeg: bytes
    width: int
    height: int
    sensor_timestamp_ns: int  # the sensor's monotonic clock, as picamera2's SensorTimestamp


OFFSET_EVERY_S = 5.0  # how often the monotonic -> realtime offset is sampled again
QUEUE_FRAMES = 30


class PiCamera:
    """The Pi Camera v2 through picamera2: 640x360 at 30 fps, JPEG from the Pi 4's hardware
    MJPEG encoder through an Output subclass.

    picamera2's encoder hands each frame to its outputs with a timestamp in microseconds since
    the first frame; a `pre_callback` sees every request's metadata with the absolute
    `SensorTimestamp` (monotonic ns, the start of readout), `FrameDuration` and
    `ExposureTime`, so each frame gets its exact sensor time back. A frame is stamped at
    mid-exposure, half its own exposure time before the readout starts, which is when the
    picture shows the participant. Gaps between sensor timestamps longer than 1.5 frame
    durations are drops.
    """

    name = "camera"
    nominal_rate_hz = FPS
    bytes_per_sample = 60_000  # a 640x360 MJPEG frame with room to spare, for the disk check

    def __init__(
        self,
        clock: Clock,
        width: int = WIDTH,
        height: int = HEIGHT,
        fps: float = FPS,
        camera_num: int = 0,
    ) -> None:
        self.clock = clock
        self.notices = NoticeBoard()
        self.width, self.height, self.fps, self.camera_num = width, height, fps, camera_num
        self.nominal_rate_hz = fps
        self._frames: queue.Queue[tuple[bytes, int, int | None, int]] = queue.Queue(QUEUE_FRAMES)
        self._metadata: dict[int, tuple[int, int | None, int]] = {}
        self._lock = threading.Lock()
        self._camera = self._encoder = None
        self._last_sensor_ns: int | None = None
        self._offset_ns = 0
        self._offset_at = 0
        self.dropped = 0
        self.overflowed = 0

    def open(self) -> DeviceInfo:
        from devices.hardware import require

        picamera2 = require("picamera2", "camera")
        encoders = require("picamera2.encoders", "camera")
        outputs = require("picamera2.outputs", "camera")
        try:
            camera = picamera2.Picamera2(self.camera_num)
        except (IndexError, RuntimeError) as e:
            raise DeviceError(
                f"camera: no camera {self.camera_num} ({e or type(e).__name__}); check the "
                "ribbon cable and `rpicam-hello --list-cameras` (docs/pi-setup.md)"
            ) from e
        try:
            self._start(camera, encoders, outputs)
        except Exception as e:  # libcamera raises many kinds; none may leave the camera open
            camera.close()
            raise DeviceError(f"camera: could not start recording ({type(e).__name__}: {e})") from e
        self._camera = camera
        props = camera.camera_properties
        return DeviceInfo(
            str(props.get("Model", "unknown")),
            f"camera {self.camera_num}",
            {"width": self.width, "height": self.height, "fps": self.fps, "encoder": "MJPEG"},
        )

    def _start(self, camera, encoders, outputs) -> None:
        """Configure 640x360 at the frame rate, hook the metadata, start the MJPEG encoder."""
        period_us = round(1e6 / self.fps)
        config = camera.create_video_configuration(
            main={"size": (self.width, self.height)},
            controls={"FrameDurationLimits": (period_us, period_us)},
        )
        camera.configure(config)
        camera.pre_callback = self._on_request
        self._encoder = encoders.MJPEGEncoder()
        self._offset_ns, self._offset_at = realtime_offset_ns(self.clock), self.clock.monotonic_ns()
        camera.start_recording(self._encoder, _frame_output(outputs.Output, self._on_frame))

    def _on_request(self, request) -> None:
        """picamera2's thread, before encoding: remember each frame's exact sensor time."""
        metadata = request.get_metadata()
        sensor_ns = metadata["SensorTimestamp"]
        exposure_us = int(metadata.get("ExposureTime", 0))
        with self._lock:
            self._metadata[sensor_ns // 1000] = (
                sensor_ns,
                metadata.get("FrameDuration"),
                exposure_us,
            )
            while len(self._metadata) > 2 * QUEUE_FRAMES:
                self._metadata.pop(next(iter(self._metadata)))

    def _on_frame(self, jpeg: bytes, timestamp_us: int) -> None:
        """The encoder's thread: a JPEG and its time in us since the first frame."""
        absolute_us = (self._encoder.firsttimestamp or 0) + timestamp_us
        with self._lock:
            sensor_ns, duration_us, exposure_us = self._metadata.pop(
                absolute_us, (absolute_us * 1000, None, 0)
            )
        try:
            self._frames.put_nowait((jpeg, sensor_ns, duration_us, exposure_us))
        except queue.Full:
            self.overflowed += 1

    def read(self, stop: threading.Event) -> Sample[Frame] | None:
        while not stop.is_set():
            try:
                jpeg, sensor_ns, duration_us, exposure_us = self._frames.get(timeout=0.1)
            except queue.Empty:
                continue
            self._check_gap(sensor_ns, duration_us)
            now = self.clock.monotonic_ns()
            if now - self._offset_at >= OFFSET_EVERY_S * NS_PER_S:
                self._offset_ns, self._offset_at = realtime_offset_ns(self.clock), now
            mid_exposure_ns = sensor_ns - exposure_us * 1000 // 2
            return Sample(
                mid_exposure_ns + self._offset_ns, Frame(jpeg, self.width, self.height, sensor_ns)
            )
        return None

    def _check_gap(self, sensor_ns: int, duration_us: int | None) -> None:
        last, self._last_sensor_ns = self._last_sensor_ns, sensor_ns
        if last is None:
            return
        period_ns = (duration_us or 1e6 / self.fps) * 1000
        gap = sensor_ns - last
        if gap > 1.5 * period_ns:
            lost = round(gap / period_ns) - 1
            self.dropped += lost
            self.notices.post(
                "drop", f"{lost} frames dropped ({gap / 1e6:.1f} ms between frames)", lost=lost
            )

    def close(self) -> None:
        if self._camera is None:
            return
        try:
            self._camera.stop_recording()
        finally:
            self._camera.close()
            self._camera = None


def _frame_output(base: type, on_frame: Callable[[bytes, int], None]):
    """An instance of a subclass of picamera2's `Output` (imported lazily, so made here)."""

    class FrameOutput(base):  # type: ignore[misc, valid-type]
        def outputframe(self, frame, keyframe=True, timestamp=None, packet=None, audio=False):
            if not audio and frame is not None:
                on_frame(bytes(frame), int(timestamp or 0))

    return FrameOutput()
