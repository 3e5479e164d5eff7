import io
import itertools
import math
import threading

import numpy as np
import pytest
from PIL import Image

from devices.clock import NS_PER_S, ManualClock, ScaledClock
from devices.fake.belt import FakeBelt
from devices.fake.camera import FakeCamera
from devices.fake.imu import FakeImu
from devices.pacing import Ticker
from devices.simulation.egomotion import LapMotion
from devices.simulation.participant import Instruction, ParticipantTraits, SimulatedParticipant
from devices.simulation.scene import STEPS_PER_PX, VIEWS_KEPT, SyntheticScene
from devices.simulation.world import FOCAL_PX, SimulatedWorld

STOP = threading.Event()


def box_instructions(cycles=4):
    levels = [1.0, 1.0, 0.0, 0.0]
    return [Instruction(4.0 * i, 4.0, levels[i % 4]) for i in range(4 * cycles)]


def test_participant_follows_with_lag_depth_and_deviance_marks():
    traits = ParticipantTraits(lag_s=0.5, depth=0.9, jitter_s=0.0, deviance_rate=0.0)
    p = SimulatedParticipant(traits, seed=1)
    p.begin(0, box_instructions())
    seg = p.segments
    assert seg[0].start_s == pytest.approx(0.5) and seg[1].start_s == pytest.approx(4.5)
    at = lambda s: p.chest(round(s * NS_PER_S))  # noqa: E731
    assert at(6.5) > 0.8  # holding at the top
    assert at(14.5) < 0.15  # holding at the bottom
    assert at(2.5) == pytest.approx((0.25 + seg[0].level_to) / 2, abs=0.05)  # mid-inhale
    assert not any(s.deviant for s in seg)
    restless = SimulatedParticipant(ParticipantTraits(deviance_rate=1.0), seed=1)
    restless.begin(0, box_instructions())
    assert all(s.deviant for s in restless.segments[:-1])


def test_belt_is_stamped_start_plus_i_periods_and_follows_the_chest():
    clock = ManualClock()
    person = SimulatedParticipant(ParticipantTraits(jitter_s=0, deviance_rate=0), seed=2)
    world = SimulatedWorld(person, None, origin_ns=clock.realtime_ns())
    person.begin(clock.realtime_ns(), box_instructions())
    belt = FakeBelt(clock, world.belt_force_n)
    samples = [belt.read(STOP) for _ in range(320)]  # 16 s
    start = samples[0].taken_ns
    assert [s.taken_ns - start for s in samples] == [i * 50_000_000 for i in range(320)]
    force = np.array([s.value.force_n for s in samples])
    top, bottom = force[120:150].mean(), force[280:310].mean()  # 6-7.5 s and 14-15.5 s
    assert top - bottom > 4 * 0.8  # gain x depth newtons between full and empty


def test_imu_feels_the_lap_but_not_the_table():
    def run(lap):
        clock = ManualClock()
        person = SimulatedParticipant(ParticipantTraits(), seed=3)
        world = SimulatedWorld(person, lap, origin_ns=clock.realtime_ns())
        imu = FakeImu(clock, world.imu_motion)
        imu.open()
        readings = [imu.read(STOP) for _ in range(24 * 20)]
        gaps = {b.taken_ns - a.taken_ns for a, b in itertools.pairwise(readings)}
        assert gaps == {round(NS_PER_S / 24)}
        acc = np.array([r.value.linear_acceleration for r in readings])
        gyro = np.array([r.value.angular_velocity for r in readings])
        return acc.std(), gyro.std(), readings[-1].value.calibration

    table_acc, table_gyro, calibration = run(None)
    lap_acc, lap_gyro, _ = run(LapMotion(seed=4))
    assert table_acc < 0.03 and table_gyro < 0.004
    assert lap_acc > 2 * table_acc and lap_gyro > 2 * table_gyro
    assert (calibration.system, calibration.gyro) == (3, 3)


def test_the_lap_moves_the_view_smoothly_as_the_gyro_turns():
    """The view turns with the robot on the lap by the focal length times the tilt, below a
    pixel as a real sensor sees it: each 10 Hz frame's move is what the gyro turned in that
    tenth of a second. Rounded to whole pixels (until round 36), each axis stood still on
    half or more of the frames and jumped a pixel on the others: 0.3 px a frame from the
    gyro's account, about twice the chest's own move (7 px over a 4 s inhale)."""
    person = SimulatedParticipant(ParticipantTraits(), seed=3)
    world = SimulatedWorld(person, LapMotion(seed=4))
    view = np.array([world.camera_offsets_px(i * NS_PER_S // 10)[1:] for i in range(101)])
    gyro = np.array([world.imu_motion(i * NS_PER_S // 1000)[1] for i in range(10_001)])
    angle = np.vstack([np.zeros(3), np.cumsum((gyro[1:] + gyro[:-1]) / 2 * 1e-3, axis=0)])
    turned = FOCAL_PX * np.diff(angle[::100], axis=0)  # per frame, (wx, wy, wz) -> px
    moved = np.diff(view, axis=0)
    assert np.abs(moved).mean() > 0.1  # it does shake
    assert np.abs(moved - turned[:, [1, 0]]).max() < 1e-3  # dx from the turn about y
    assert np.all(moved != 0)


def decode(jpeg: bytes) -> np.ndarray:
    image = Image.open(io.BytesIO(jpeg))
    assert image.format == "JPEG" and image.size == (640, 360)
    return np.asarray(image.convert("L"), dtype=float)


def test_scene_person_rises_and_view_shakes():
    scene = SyntheticScene(seed=5, max_view_px=3)
    rest, raised = decode(scene.render(0, 0, 0)), decode(scene.render(-6, 0, 0))
    shaken = decode(scene.render(0, 2, 0))

    def best_shift(a, b, axis):
        errors = {
            k: np.abs(np.roll(a, k, axis=axis) - b)[30:-30, 30:-30].mean() for k in range(-8, 9)
        }
        return min(errors, key=errors.get)

    centre = slice(200, 440)
    assert best_shift(rest[:, centre], raised[:, centre], axis=0) == -6
    assert best_shift(rest, shaken, axis=1) == 2  # the content moves right
    assert scene.render(0, 9, 0) == scene.render(0, 3, 0)  # clamped to the declared range


def test_offsets_below_a_pixel_are_drawn_area_weighted():
    """A pose below a pixel lies between the whole-pixel ones either side, weighted by how
    near each is: the picture moves smoothly, not in steps."""
    scene = SyntheticScene(seed=5, max_view_px=3)
    for offsets, moved in (
        ((0.125, 0, 0), (1, 0, 0)),
        ((0.25, 0, 0), (1, 0, 0)),
        ((0, 0, 0.5), (0, 0, 1)),
        ((0, 0.75, 0), (0, 1, 0)),
    ):
        weight = max(offsets)
        at_rest, whole = decode(scene.render(0, 0, 0)), decode(scene.render(*moved))
        between = decode(scene.render(*offsets))
        expected = (1 - weight) * at_rest + weight * whole
        inner = (slice(30, -30), slice(30, -30))
        assert np.abs(between - expected)[inner].mean() < 1.0, offsets  # JPEG's error
        assert np.abs(between - at_rest)[inner].mean() > 0.1  # it did move
    assert scene.render(0.03, 0, 0) == scene.render(0, 0, 0)  # sixteenths: 0.03 rounds to 0
    assert scene.render(0.05, 0, 0) == scene.render(0.0625, 0, 0)
    assert scene.render(0.0625, 0, 0) != scene.render(0, 0, 0)


def test_a_breath_moves_the_picture_from_its_second_frame_at_10_hz():
    """A breath starts and ends slowly (eased, as the simulated chest does): a 6.3 px rise
    over 4 s moves 0.01 px in its first tenth of a second. To a quarter of a pixel, 15 of
    its 40 frames at 10 Hz repeated the one before and the first move came at the fourth
    (0.4 s in), so a reader of the picture saw each breath begin late; in sixteenths it
    comes at the second (0.2 s in)."""
    scene = SyntheticScene(seed=5)
    rise = [-6.3 * (0.5 - 0.5 * math.cos(math.pi * i / 40)) for i in range(41)]
    frames = [scene.render(dy, 0, 0) for dy in rise]
    repeated = [i for i in range(1, 41) if frames[i] == frames[i - 1]]
    assert repeated == [1, 3, 40]  # where the rise is under a sixteenth of a pixel


def test_the_scene_keeps_a_few_composed_views_and_draws_an_evicted_one_the_same():
    """All 225 of a still table's views would hold 190 MB a camera."""
    scene = SyntheticScene(seed=5)
    pose = (-8 * STEPS_PER_PX + 5, 0, 0)  # between pixels, so the view is a mix
    first = scene._frame(pose)
    scene.prewarm()
    assert scene.distinct_frames == 14 * STEPS_PER_PX + 1
    assert len(scene._views) == VIEWS_KEPT and pose[0] not in scene._views
    assert np.array_equal(scene._frame(pose), first)


def test_a_pose_between_pixels_on_both_axes_is_the_bilinear_mix_of_its_four_neighbours():
    """Before JPEG: the picture 11/16 px left and 19/16 px down, against a float reference
    built from the four whole-pixel pictures around it (whose shifts the tests above
    check), rounded half up. Its weights are 143, 65, 33 and 15 of 256, all different, so
    any two swapped show."""
    scene = SyntheticScene(seed=5, max_view_px=3)
    n = STEPS_PER_PX
    person_q, x, y, fx, fy = 2, -1, 1, 5, 3
    between = scene._frame((person_q, n * x + fx, n * y + fy))
    corner = {
        (down, right): scene._frame((person_q, n * (x + right), n * (y + down))).astype(float)
        for down in (0, 1)
        for right in (0, 1)
    }
    mix = (
        (n - fx) * (n - fy) * corner[0, 0]
        + fx * (n - fy) * corner[0, 1]
        + (n - fx) * fy * corner[1, 0]
        + fx * fy * corner[1, 1]
    )
    assert np.array_equal(between, np.floor(mix / n**2 + 0.5).astype(np.uint8))
    assert not np.array_equal(between, corner[0, 0].astype(np.uint8))


def test_camera_stamps_sensor_time_and_drops_only_past_its_buffer():
    clock = ManualClock()
    scene = SyntheticScene(seed=6)
    cam = FakeCamera(clock, scene, lambda _t: (0.0, 0.0, 0.0), buffer_count=6)
    cam.open()
    frames = [cam.read(STOP) for _ in range(30)]
    offset = clock.realtime_ns() - clock.monotonic_ns()
    for s in frames:
        assert s.taken_ns == s.value.sensor_timestamp_ns + offset
        decode(s.value.jpeg)
    period = NS_PER_S / 30
    steps = np.diff([s.value.sensor_timestamp_ns for s in frames]) / period
    assert np.allclose(steps, 1, atol=0.01)
    clock.advance(1.0)  # the reader stalls for 30 frame periods; 6 are buffered
    late = cam.read(STOP)
    skipped = (late.value.sensor_timestamp_ns - frames[-1].value.sensor_timestamp_ns) / period
    assert round(skipped) == 30 - 6 + 1


def test_ticker_waits_on_the_clock_and_stops_on_request():
    clock = ScaledClock(speed=100)
    ticker = Ticker(clock, rate_hz=20)
    ticks = [ticker.wait(STOP) for _ in range(21)]
    assert clock.monotonic_ns() >= ticks[0].monotonic_ns + NS_PER_S  # a clock second passed
    stop = threading.Event()
    stop.set()
    assert ticker.wait(stop) is None


@pytest.mark.parametrize("target", [30_000, 40_000, 60_000])
def test_real_weight_frames_never_repeat_and_weigh_near_their_target(target):
    from devices.simulation.real_weight import RealWeightScene

    scene = RealWeightScene(seed=7, max_view_px=3, frame_bytes=target)
    frames = [scene.render(k % 5 - 2, 0, 0) for k in range(120)]  # the light scene: 5 pictures
    assert len(set(frames)) == 120
    sizes = np.array([len(f) for f in frames])
    assert np.all(np.abs(sizes / target - 1) < 0.2), (sizes.min(), sizes.max())
    assert decode(frames[0]).shape == (360, 640)
    again = RealWeightScene(seed=7, max_view_px=3, frame_bytes=target)
    assert [again.render(k % 5 - 2, 0, 0) for k in range(3)] == frames[:3]  # seeded


def test_a_real_weight_rig_records_distinct_heavy_frames(tmp_path):
    from mcap.reader import make_reader

    from tests.conftest import record_fake

    profile = tmp_path / "heavy.toml"
    profile.write_text('[fake]\nscene = "real-weight"\nframe_kb = 40\n')
    data = tmp_path / "data"
    record_fake(data, "101", "breathing-lap", "4444", "--duration", "4", "--rig", str(profile))
    with (data / "raw" / "101" / "101_breathing-lap_4444.mcap").open("rb") as f:
        frames = [m.data for _, _, m in make_reader(f).iter_messages(topics=["/camera/image"])]
    assert len(frames) > 200 and len(set(frames)) == len(frames)
    assert 32_000 < np.mean([len(f) for f in frames]) < 48_000  # protobuf around the JPEG
