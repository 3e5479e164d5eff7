"""A fake `picamera2` package: Picamera2, encoders.MJPEGEncoder and outputs.Output with the
calls the camera driver makes. Frames come from a thread on an injected clock, each request
passes `pre_callback` with metadata, and the encoder gives outputs a timestamp in us since its
first frame, as picamera2's encoders do.

Faults: `drop` frame indexes never leave the sensor; `cameras=0` makes Picamera2() raise the
IndexError a Pi without a camera gives.
"""

from __future__ import annotations

import io
import sys
import threading
import types

from PIL import Image

from devices.clock import Clock


class Output:
    def __init__(self, pts=None):
        self.recording = False

    def start(self):
        self.recording = True

    def stop(self):
        self.recording = False

    def outputframe(self, frame, keyframe=True, timestamp=None, packet=None, audio=False):
        pass


class MJPEGEncoder:
    def __init__(self, bitrate=None):
        self.firsttimestamp = None
        self.output = None

    def encode(self, request, jpeg: bytes) -> None:
        ts = int(request.get_metadata()["SensorTimestamp"] / 1000)
        if self.firsttimestamp is None:
            self.firsttimestamp = ts
        self.output.outputframe(jpeg, True, ts - self.firsttimestamp)


class _Request:
    def __init__(self, metadata):
        self._metadata = metadata

    def get_metadata(self):
        return dict(self._metadata)


def _jpeg(width: int, height: int) -> bytes:
    out = io.BytesIO()
    Image.new("RGB", (width, height), (90, 120, 150)).save(out, "JPEG")
    return out.getvalue()


class FakeCameraSystem:
    def __init__(self, clock: Clock, cameras: int = 1, drop: set[int] | None = None):
        self.clock, self.cameras, self.drop = clock, cameras, drop or set()
        self.instances: list[Picamera2] = []

    def install(self, monkeypatch) -> None:
        system = self

        class BoundPicamera2(Picamera2):
            def __init__(self, camera_num=0):
                super().__init__(system, camera_num)

        package = types.ModuleType("picamera2")
        package.Picamera2 = BoundPicamera2
        package.encoders = types.ModuleType("picamera2.encoders")
        package.encoders.MJPEGEncoder = MJPEGEncoder
        package.outputs = types.ModuleType("picamera2.outputs")
        package.outputs.Output = Output
        for name, module in (
            ("picamera2", package),
            ("picamera2.encoders", package.encoders),
            ("picamera2.outputs", package.outputs),
        ):
            monkeypatch.setitem(sys.modules, name, module)


class Picamera2:
    def __init__(self, system: FakeCameraSystem, camera_num: int = 0):
        if camera_num >= system.cameras:
            raise IndexError("list index out of range")
        self.system = system
        self.camera_properties = {"Model": "imx219", "Location": 2}
        self.pre_callback = None
        self.config = None
        self.sent: list[int] = []  # sensor timestamps of the frames that left the sensor
        self.mid_exposure_ns: list[int] = []  # when each sent frame was exposed, on average
        self.closed = False
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        system.instances.append(self)

    def create_video_configuration(self, main=None, controls=None, **_kw):
        return {"use_case": "video", "main": dict(main or {}), "controls": dict(controls or {})}

    def configure(self, config):
        self.config = config

    def start_recording(self, encoder, output, pts=None, config=None, quality=None, name=None):
        encoder.output = output
        output.start()
        self._thread = threading.Thread(target=self._run, args=(encoder,), daemon=True)
        self._thread.start()

    def _run(self, encoder) -> None:
        clock = self.system.clock
        size = self.config["main"]["size"]
        frame_us = self.config["controls"]["FrameDurationLimits"][0]
        jpeg = _jpeg(*size)
        start = clock.monotonic_ns()
        index = 0
        while clock.sleep_until(start + index * frame_us * 1000, self._stop):
            sensor_ns = start + index * frame_us * 1000 + 1234  # readout starts just after
            exposure_us = 8000 + 1500 * (index % 7)  # auto exposure moves it frame by frame
            if index not in self.system.drop:
                request = _Request(
                    {
                        "SensorTimestamp": sensor_ns,
                        "FrameDuration": frame_us,
                        "ExposureTime": exposure_us,
                    }
                )
                if self.pre_callback is not None:
                    self.pre_callback(request)
                encoder.encode(request, jpeg)
                self.sent.append(sensor_ns)
                self.mid_exposure_ns.append(sensor_ns - exposure_us * 1000 // 2)
            index += 1

    def stop_recording(self):
        self._stop.set()
        if self._thread is not None:
            self._thread.join()

    def close(self):
        self.closed = True
