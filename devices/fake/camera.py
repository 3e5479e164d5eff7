"""The fake head camera: renders the simulated participant at 30 fps."""

from __future__ import annotations

import threading
from collections.abc import Callable

import numpy as np

from devices.base import DeviceInfo, NoticeBoard, Sample
from devices.camera import FPS, HEIGHT, WIDTH, Frame
from devices.clock import Clock, realtime_offset_ns
from devices.pacing import Ticker
from devices.simulation.scene import SyntheticScene

BUFFER_COUNT = 6  # picamera2's default for video configurations
DELIVERY_NS = 5_000_000  # from a frame's sensor timestamp to its arrival at the reader


class FakeCamera:
    """Renders the simulated participant at 30 fps into a ring of `buffer_count` frames;
    a reader that falls further behind loses frames, as with a real sensor, and the gap shows
    in the sensor timestamps. A rig on a faster clock gives it proportionally more buffers,
    so host scheduling hiccups do not become drops that the real camera would not have.
    `stall_s = (from, to)`, in seconds from the first frame, is a stretch in which the camera
    delivers nothing, as a starved or wedged camera pipeline does. `prewarm` lets the scene
    encode ahead at open what it can (a still view's poses), so rendering keeps up with real
    (or scaled) time; otherwise, and always on a simulated clock, which waits for the camera,
    each picture is encoded when first shown."""

    name = "camera"
    nominal_rate_hz = FPS

    def __init__(
        self,
        clock: Clock,
        scene: SyntheticScene,
        offsets_px: Callable[[int], tuple[float, float, float]],
        seed: int = 0,
        buffer_count: int = BUFFER_COUNT,
        interrupt: threading.Event | None = None,
        stall_s: tuple[float, float] | None = None,
        prewarm: bool = True,
    ) -> None:
        self.interrupt = interrupt
        self.prewarm = prewarm
        self.stall_s = stall_s
        self.clock = clock
        self.notices = NoticeBoard()
        self.scene = scene
        # the light picture compresses well; the real-weight one is as heavy as it is made
        self.bytes_per_sample = getattr(scene, "frame_bytes", 5_000)
        self.offsets_px = offsets_px
        self._ticker = Ticker(clock, FPS, buffer=buffer_count)
        self._rng = np.random.default_rng(seed)

    def open(self) -> DeviceInfo:
        if self.prewarm:
            self.scene.prewarm(self.interrupt)
        return DeviceInfo(
            "fake imx219", "FAKE-CAM-0", {"width": WIDTH, "height": HEIGHT, "fps": FPS}
        )

    def read(self, stop: threading.Event) -> Sample[Frame] | None:
        tick = self._ticker.wait(stop)
        while tick is not None and self._stalled(tick.monotonic_ns):
            tick = self._ticker.wait(stop)
        if tick is None:
            return None
        # A frame reaches its reader after its readout, with a real sensor's jitter of a few
        # microseconds around the nominal period.
        sensor_ns = tick.monotonic_ns - DELIVERY_NS + int(self._rng.normal(0, 20_000))
        taken_ns = sensor_ns + realtime_offset_ns(self.clock)
        jpeg = self.scene.render(*self.offsets_px(taken_ns))
        return Sample(taken_ns, Frame(jpeg, WIDTH, HEIGHT, sensor_ns))

    def _stalled(self, monotonic_ns: int) -> bool:
        if self.stall_s is None or self._ticker.start_ns is None:
            return False
        t = (monotonic_ns - self._ticker.start_ns) / 1e9
        return self.stall_s[0] <= t < self.stall_s[1]

    def close(self) -> None:
        pass
