"""`collect check`, rig profiles and the real drivers' failures on this machine."""

import os
import re
import time
from pathlib import Path

import pytest

from devices.base import DeviceError
from devices.belt import GoDirectBelt
from devices.camera import PiCamera
from devices.clock import ManualClock
from devices.imu import Bno055Imu
from devices.motor import DynamixelBodyMotor
from devices.speaker import AplaySpeaker
from ommdb_collect.clock_sync import ChronyTracking
from ommdb_collect.rig_profile import ProfileError, load_rig
from protocols.cadence import Phase
from protocols.chimes import phase_chime
from tests.conftest import REPO_RIGS, UNSYNCED, collect, fake_chronyc

PROFILE = """
name = "ommie-pi"
[camera]
fps = 30
[imu]
transport = "i2c"
address = 0x29
[motor]
port = "/dev/ttyUSB1"
baud = 1000000
id = 3
rest_ticks = 1900
mm_per_tick = 0.02
reversed = true
[belt]
transport = "usb"
name = "GDX-RB 0K1"
[speaker]
device = "hw:1,0"
"""


def test_a_profile_builds_each_device_with_its_settings(tmp_path):
    path = tmp_path / "ommie.toml"
    path.write_text(PROFILE)
    rig = load_rig(path, ManualClock())
    kinds = [type(d) for d in rig.sensors]
    assert kinds == [PiCamera, Bno055Imu, DynamixelBodyMotor, GoDirectBelt, ChronyTracking]
    imu, motor, belt = rig.sensors[1], rig.sensors[2], rig.sensors[3]
    assert (imu.transport, imu.address) == ("i2c", 0x29)
    assert (motor.port_name, motor.baud, motor.motor_id) == ("/dev/ttyUSB1", 1_000_000, 3)
    assert motor.calibration.ticks(17.0) == 1900 + 850
    assert motor.reversed_mounting
    assert (belt.transport, belt.device_name) == ("usb", "GDX-RB 0K1")
    assert rig.speaker.device == "hw:1,0" and rig.body is motor and rig.requires_sync
    assert rig.name == "ommie-pi"


@pytest.mark.parametrize(
    ("text", "message"),
    [
        ("[camra]\n", "unknown section 'camra'; valid: camera, imu, motor, belt, speaker, name"),
        ("[imu]\naddres = 0x28\n", "[imu] has unknown setting 'addres'"),
        ("[imu]\ntransport = 'spi'\n", "[imu] transport = 'spi': want one of i2c, uart"),
        ("[motor]\nbaud = 'fast'\n", "[motor] baud = 'fast': want a whole number"),
        ("[motor]\nbaud = true\n", "[motor] baud = True: want a whole number"),
        ("[motor]\nbaud = inf\n", "[motor] baud = inf: want a whole number"),
        ("[motor]\nmm_per_tick = 0\n", "[motor] mm_per_tick = 0: want a number from 0.0001"),
        ("[motor]\nmax_travel_mm = 10\n", "[motor] max_travel_mm = 10: want a number from 17"),
        ("[camera]\nfps = 0\n", "[camera] fps = 0: want a number from 1"),
        ("name = 'x'\n", "names no devices"),
        ("[belt\n", "not valid TOML"),
        ("[belt]\ntransport = 'ble'\n", "[belt] belt: BLE is not supported: godirect 1.1.4"),
        ("[motor]\nreversed = 1\n", "[motor] reversed = 1: want true or false"),
    ],
)
def test_bad_profiles_name_the_file_and_the_key(tmp_path, text, message):
    path = tmp_path / "bad.toml"
    path.write_text(text)
    with pytest.raises(ProfileError, match=r"bad\.toml") as e:
        load_rig(path, ManualClock())
    assert message in str(e.value)


def test_check_fake_rig_passes(tmp_path):
    done = collect("check", "--rig", "fake", "--seconds", "1.5")
    assert done.returncode == 0, done.stderr
    for device in ("clock", "camera", "imu", "motor", "belt", "tracking", "speaker"):
        assert device in done.stdout
    assert "FAILED" not in done.stdout


def test_check_with_an_unsynchronised_chrony_fails_the_clock(tmp_path):
    env = fake_chronyc(tmp_path / "bin", UNSYNCED)
    rig = str(REPO_RIGS / "fake-host-chrony.toml")
    done = collect("check", "--rig", rig, "--seconds", "1", env=env)
    assert done.returncode == 1
    clock_row = next(line for line in done.stdout.splitlines() if "clock" in line)
    assert "FAILED" in clock_row and "clock not synchronised" in clock_row
    assert done.stderr.strip().splitlines() == ["error: check failed for clock"]


def fake_aplay(env: dict, log: Path) -> dict:
    """An `aplay` that saves its arguments and the PCM it is fed, beside the fake chronyc."""
    folder = Path(env["PATH"].split(os.pathsep)[0])
    script = folder / "aplay"
    script.write_text(f'#!/bin/sh\necho "$@" >> {log}.args\ncat >> {log}.pcm\n')
    script.chmod(0o755)
    return env


def test_aplay_speaker_plays_silence_at_open_then_feeds_each_chime_as_raw_pcm(
    tmp_path, synced_env, monkeypatch
):
    fake_aplay(synced_env, tmp_path / "played")
    monkeypatch.setenv("PATH", synced_env["PATH"])
    speaker = AplaySpeaker("plughw:CARD=Headphones,DEV=0")
    assert speaker.open() == "played 50 ms of silence on plughw:CARD=Headphones,DEV=0"
    silence = bytes(2 * 2400)  # 50 ms at 48 kHz, 16-bit: played before open returns
    pcm = tmp_path / "played.pcm"
    assert pcm.read_bytes() == silence
    chime = phase_chime(Phase.INHALE)
    speaker.play(chime)
    deadline = time.monotonic() + 5
    while pcm.stat().st_size < len(silence) + len(chime.pcm16()) and time.monotonic() < deadline:
        time.sleep(0.02)
    assert pcm.read_bytes() == silence + chime.pcm16()
    args = (tmp_path / "played.args").read_text().splitlines()
    device = "-q -D plughw:CARD=Headphones,DEV=0 -t raw -f S16_LE -r 48000 -c 1"
    assert args == [device, device]
    assert speaker.notices.drain() == []


def failing_aplay(env: dict) -> dict:
    """The aplay of a host whose card is gone: alsa-utils' own message, exit 1."""
    script = Path(env["PATH"].split(os.pathsep)[0]) / "aplay"
    script.write_text(
        "#!/bin/sh\ncat > /dev/null\n"
        "echo 'aplay: main:831: audio open error: No such file or directory' >&2\nexit 1\n"
    )
    script.chmod(0o755)
    return env


def test_a_speaker_that_cannot_play_fails_at_open_in_one_line(synced_env, monkeypatch):
    monkeypatch.setenv("PATH", failing_aplay(synced_env)["PATH"])
    with pytest.raises(DeviceError) as caught:
        AplaySpeaker("plughw:CARD=USB").open()
    assert str(caught.value) == (
        "speaker: plughw:CARD=USB cannot play (aplay: main:831: audio open error: No such "
        "file or directory); `aplay -L` lists the cards: set [speaker] device to "
        "plughw:CARD=<name>"
    )


def test_a_card_named_by_number_is_ready_with_advice(tmp_path, synced_env, monkeypatch):
    fake_aplay(synced_env, tmp_path / "played")
    monkeypatch.setenv("PATH", synced_env["PATH"])
    assert (
        AplaySpeaker("hw:1,0")
        .open()
        .endswith("; name the card (plughw:CARD=<name>): card numbers change with USB")
    )


def test_a_missing_aplay_fails_in_one_line(monkeypatch, tmp_path):
    monkeypatch.setenv("PATH", str(tmp_path))
    with pytest.raises(DeviceError, match="speaker: aplay not found; sudo apt install alsa-utils"):
        AplaySpeaker().open()


def test_a_real_camera_rig_fails_in_one_line_here(tmp_path, synced_env):
    fake_aplay(synced_env, tmp_path / "played")
    path = tmp_path / "camera.toml"
    path.write_text("[camera]\n[speaker]\n")
    done = collect(
        "run",
        "--rig",
        str(path),
        "--condition",
        "not-breathing-table",
        "--cadence",
        "4444",
        "--participant",
        "5",
        "--yes",
        "--data",
        str(tmp_path / "data"),
        env=synced_env,
    )
    assert done.returncode == 1
    errors = [line for line in done.stderr.splitlines() if line.startswith("error")]
    assert len(errors) == 1 and "Traceback" not in done.stderr
    assert "camera: cannot import picamera2" in errors[0] and "python3-picamera2" in errors[0]
    assert not (tmp_path / "data").exists()
    checked = collect("check", "--rig", str(path), "--seconds", "0.5", env=synced_env)
    assert checked.returncode == 1 and "Traceback" not in checked.stderr
    assert checked.stderr.strip().splitlines() == ["error: check failed for camera"]


def test_a_real_rig_refuses_an_unsynchronised_clock(tmp_path):
    path = tmp_path / "belt.toml"
    path.write_text("[belt]\n[speaker]\n")
    env = fake_chronyc(tmp_path / "bin", UNSYNCED)
    done = collect(
        "run",
        "--rig",
        str(path),
        "--condition",
        "not-breathing-table",
        "--cadence",
        "4444",
        "--participant",
        "5",
        "--yes",
        "--data",
        str(tmp_path / "data"),
        env=env,
    )
    assert done.returncode == 1
    assert done.stderr.strip().splitlines()[-1].startswith("error: clock not synchronised")
    assert "--allow-unsynced" in done.stderr
    assert not (tmp_path / "data").exists()


def test_unknown_rig_is_a_usage_error(tmp_path):
    done = collect(
        "run",
        "--rig",
        "robot",
        "--condition",
        "breathing-lap",
        "--cadence",
        "4444",
        "--participant",
        "5",
        "--yes",
    )
    assert done.returncode == 2
    assert "unknown rig 'robot'" in done.stderr


@pytest.mark.parametrize("name", ["ommie-pi.toml", "laptop-belt.toml"])
def test_the_shipped_profiles_load(name):
    path = Path(__file__).parents[2] / "rigs" / name
    rig = load_rig(path, ManualClock())
    assert rig.sensors and rig.requires_sync


class SilentDevice:
    """Opens fine, then never delivers a sample unless told to stop (a belt out of range)."""

    name = "belt"
    nominal_rate_hz = 20.0

    def __init__(self):
        self.notices = None
        self.closed = False

    def open(self):
        from devices.base import DeviceInfo

        return DeviceInfo("silent", "0")

    def read(self, stop):
        stop.wait()
        return None

    def close(self):
        self.closed = True


class BuggyDevice(SilentDevice):
    name = "imu"

    def read(self, stop):
        raise ZeroDivisionError("division by zero")


def test_check_gives_up_on_a_device_that_never_answers_and_reports_bugs():
    from devices.clock import SystemClock
    from ommdb_collect.check import check_rig
    from ommdb_collect.rig import Rig

    silent, buggy = SilentDevice(), BuggyDevice()
    rig = Rig("test", [silent, buggy], None, None, requires_sync=False)
    started = time.monotonic()
    rows = {r.device: r for r in check_rig(SystemClock(), rig, 0.5, 1e-3)}
    assert time.monotonic() - started < 3
    assert not rows["belt"].ok and "no samples" in rows["belt"].detail and silent.closed
    assert not rows["imu"].ok and rows["imu"].detail == "ZeroDivisionError: division by zero"


@pytest.mark.parametrize(("share", "ok"), [(0.88, False), (0.92, True), (1.12, False)])
def test_check_fails_a_device_off_its_rate_by_more_than_a_tenth(share, ok):
    """On a clock that moves only when the device sleeps: exact rates, no host timing."""
    from devices.clock import ManualClock
    from devices.fake.imu import RATE_HZ, FakeImu
    from ommdb_collect.check import check_rig
    from ommdb_collect.rig import Rig

    clock = ManualClock()
    imu = FakeImu(clock, lambda _t: ((0.0, 0.0, 0.0), (0.0, 0.0, 0.0)), rate_hz=RATE_HZ * share)
    (row,) = check_rig(clock, Rig("test", [imu], None, None, requires_sync=False), 3.0, 1e-3)[1:]
    assert row.ok is ok
    assert row.measured_hz == pytest.approx(RATE_HZ * share, rel=0.01)
    off = f"rate off by {abs(1 - share):.0%}"
    assert (off in row.detail) is not ok, row.detail


OFF_BY_5_MS = (
    "C0A80001,ntp.example,3,1765630000.123456789,-0.005000000,0.000010000,0.000051000,"
    "-12.345,0.001,0.050,0.000300000,0.000200000,64.2,Normal"
)


def test_the_host_that_serves_time_has_no_offset_bound(tmp_path, monkeypatch):
    """The laptop serves time to the robot: its own offset upstream is not the lab's."""
    from ommdb_collect.errors import SessionError
    from ommdb_collect.run import check_clock

    env = fake_chronyc(tmp_path / "bin", OFF_BY_5_MS)
    monkeypatch.setenv("PATH", env["PATH"])
    profile = tmp_path / "laptop.toml"
    profile.write_text('name = "laptop"\nserves_time = true\n[belt]\n')
    server = load_rig(profile, ManualClock())
    assert server.serves_time and check_clock(server, False, 1e-3) == (True, [])
    profile.write_text('name = "robot"\n[belt]\n')
    follower = load_rig(profile, ManualClock())
    with pytest.raises(SessionError, match=r"clock offset -5.000 ms exceeds 1 ms"):
        check_clock(follower, False, 1e-3)
    profile.write_text('serves_time = "yes"\n[belt]\n')
    with pytest.raises(ProfileError, match=r"serves_time = 'yes': want true or false"):
        load_rig(profile, ManualClock())


def test_check_reports_the_bus_the_redundancy_check_and_a_servo_fault(monkeypatch):
    """The real IMU and motor drivers over their fakes: what the operator reads before the
    participant arrives, and a servo in a hardware error fails the check."""
    import dynamixel_sdk as sdk

    from devices.clock import ManualClock
    from devices.fake.vendor.bno055 import LIA, Bno055Registers, FakeI2C
    from devices.fake.vendor.dynamixel import OVERLOAD, FakeDynamixelPort, FakeServo
    from devices.imu import Bno055Imu
    from devices.motor import DynamixelBodyMotor
    from ommdb_collect.check import check_rig
    from ommdb_collect.rig import Rig

    clock = ManualClock()
    bus = FakeI2C(Bno055Registers(lambda: ((0.1, 0.0, 0.2), (0.0, 0.01, 0.0))))
    bus.corrupt_every, bus.corrupt_bytes = 7, (LIA,)
    servo = FakeServo(clock)
    monkeypatch.setattr(
        sdk.port_handler.serial,
        "Serial",
        lambda port, baudrate, **kw: FakeDynamixelPort({1: servo}, port, baudrate, **kw),
    )
    motor = DynamixelBodyMotor(clock)
    original = motor.read

    def overloaded_after_a_second(stop):
        if clock.monotonic_ns() > 1e9 + started:
            servo.fail(OVERLOAD)
        return original(stop)

    motor.read = overloaded_after_a_second
    started = clock.monotonic_ns()
    rig = Rig("test", [Bno055Imu(clock, bus=bus), motor], None, None, requires_sync=False)
    rows = {r.device: r for r in check_rig(clock, rig, 3.0, 1e-3)}
    imu = rows["imu"]
    assert imu.ok and imu.model == "BNO055 (I2C)"
    kept, again = re.fullmatch(
        r"(\d+) samples; redundancy check: (\d+) samples kept, (\d+) read again", imu.detail
    ).group(1, 3)
    assert int(kept) == 73 and int(again) > 3  # 3 s at 24 Hz, both ends; every 7th flipped
    assert not rows["motor"].ok and rows["motor"].model == (
        "Dynamixel model 1060, firmware v45, 57600 baud"
    )
    assert "hardware error (overload)" in rows["motor"].detail
