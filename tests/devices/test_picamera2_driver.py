"""The real camera driver over a fake picamera2 package (picamera2 needs libcamera and a Pi)."""

import io
import itertools
import threading

import pytest
from PIL import Image

from devices.base import DeviceError
from devices.camera import PiCamera
from devices.clock import ScaledClock
from tests.devices.fakes.picamera2 import FakeCameraSystem

STOP = threading.Event()
PERIOD_NS = round(1e9 / 30 / 1000) * 1000  # FrameDurationLimits are whole microseconds


class SlewableClock(ScaledClock):
    """A faster clock whose realtime chrony can step, as a test of the offset re-sampling."""

    def __init__(self, speed):
        super().__init__(speed)
        self.step_ns = 0

    def realtime_ns(self):
        return super().realtime_ns() + self.step_ns


def open_camera(monkeypatch, clock, **faults):
    system = FakeCameraSystem(clock, **faults)
    system.install(monkeypatch)
    camera = PiCamera(clock)
    return camera, camera.open(), system


def test_configures_640x360_at_30_fps_and_stamps_sensor_time(monkeypatch):
    clock = ScaledClock(speed=10)
    camera, info, system = open_camera(monkeypatch, clock)
    cam = system.instances[0]
    assert info.model == "imx219"
    assert cam.config["main"]["size"] == (640, 360)
    assert cam.config["controls"]["FrameDurationLimits"] == (33333, 33333)
    assert cam.pre_callback is not None
    frames = [camera.read(STOP) for _ in range(60)]
    camera.close()
    assert cam.closed
    sensor = [f.value.sensor_timestamp_ns for f in frames]
    assert {b - a for a, b in itertools.pairwise(sensor)} == {PERIOD_NS}
    assert sensor == cam.sent[:60]  # exact ns from SensorTimestamp, not the encoder's us stamp
    offset = clock.realtime_ns() - clock.monotonic_ns()
    for f, mid in zip(frames, cam.mid_exposure_ns, strict=False):
        assert abs(f.taken_ns - (mid + offset)) < 2_000_000  # stamped at mid-exposure
        assert Image.open(io.BytesIO(f.value.jpeg)).size == (640, 360)
    assert camera.notices.drain() == [] and camera.dropped == 0


def test_drops_are_detected_from_sensor_timestamps(monkeypatch):
    clock = ScaledClock(speed=10)
    camera, _info, _system = open_camera(monkeypatch, clock, drop={10, 11, 12, 40})
    frames = [camera.read(STOP) for _ in range(50)]
    camera.close()
    assert camera.dropped == 4
    notices = camera.notices.drain()
    assert [n.fields["lost"] for n in notices] == [3, 1]
    assert (
        frames[10].value.sensor_timestamp_ns - frames[9].value.sensor_timestamp_ns == 4 * PERIOD_NS
    )


def test_offset_is_resampled_when_chrony_steps_the_clock(monkeypatch):
    clock = SlewableClock(speed=20)
    camera, _info, _system = open_camera(monkeypatch, clock)
    before = camera.read(STOP)
    clock.step_ns = 250_000_000  # chrony stepped realtime by 250 ms
    frames = [camera.read(STOP) for _ in range(7 * 30)]  # 7 s of frames: past one resample
    camera.close()
    offsets = [f.taken_ns - f.value.sensor_timestamp_ns for f in (before, *frames)]
    assert offsets[-1] - offsets[0] == pytest.approx(250_000_000, abs=3_000_000)


def test_no_camera_fails_in_one_line(monkeypatch):
    with pytest.raises(DeviceError, match=r"camera: no camera 0 .*rpicam-hello"):
        open_camera(monkeypatch, ScaledClock(speed=10), cameras=0)


def test_missing_picamera2_names_the_os_package():
    with pytest.raises(DeviceError, match=r"camera: cannot import picamera2 .*python3-picamera2"):
        PiCamera(ScaledClock(speed=1)).open()


def test_a_failing_start_closes_the_camera_and_is_one_line(monkeypatch):
    clock = ScaledClock(speed=10)
    system = FakeCameraSystem(clock)
    system.install(monkeypatch)
    import sys

    def broken(self, config):
        raise RuntimeError("Failed to configure: Invalid argument")

    monkeypatch.setattr(sys.modules["picamera2"].Picamera2, "configure", broken)
    with pytest.raises(
        DeviceError, match=r"camera: could not start recording \(RuntimeError: Failed to configure"
    ):
        PiCamera(clock).open()
    assert system.instances[0].closed
