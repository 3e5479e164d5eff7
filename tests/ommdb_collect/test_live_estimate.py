"""`collect run --estimator`: the live estimate runs in its own process, takes the camera's
frames at 10 Hz, logs each estimate on `/estimate/phase` at the frame's stamp, and a kill -9
of its process leaves the recording going and the outage named. Sessions are on simulated
time, so every count is exact; the estimator is the exported model of tests/fixtures."""

from __future__ import annotations

import hashlib
import json
import os
import signal
import threading
from functools import partial
from pathlib import Path

import numpy as np
import pytest

from devices.base import Sample
from devices.camera import Frame
from devices.clock import ManualClock
from ommdb_collect.estimator_process import EstimatorProcess
from ommdb_collect.live_estimate import PERIOD_NS, LiveEstimate
from ommdb_collect.log.writer import SessionLogWriter
from ommdb_collect.recorder import Recorder
from ommdb_collect.rig_choice import choose_clock, choose_rig
from ommdb_collect.run import SessionInputs, run_session
from protocols.cadence import parse_cadence
from protocols.conditions import parse_condition
from protocols.runner import ProtocolSettings
from tests.cli_process import spawned
from tests.conftest import collect, record_fake
from tests.ommdb_collect.mcap_read import json_payloads, ns, read_raw

MS = 1_000_000


def idle_estimate(tmp_path: Path, queue_size: int = 8) -> LiveEstimate:
    """A live estimate whose feeder is never started: what `offer` keeps stays queued."""
    clock = ManualClock()
    recorder = Recorder(clock, SessionLogWriter((tmp_path / "log.mcap").open("wb")), [])
    return LiveEstimate(clock, recorder, EstimatorProcess(tmp_path / "none.onnx"), queue_size)


def frame(stamp_ns: int) -> Sample:
    return Sample(stamp_ns, Frame(b"jpeg %d" % stamp_ns, 640, 360, stamp_ns))


def test_frames_are_taken_at_10_hz_from_30_hz_and_again_after_a_gap(tmp_path):
    live = idle_estimate(tmp_path, queue_size=1000)
    rng = np.random.default_rng(1)
    stamps = [round(i * 1e9 / 30 + rng.uniform(-3, 3) * MS) for i in range(90)]
    stamps += [stamps[-1] + 550 * MS + round(i * 1e9 / 30) for i in range(30)]  # 0.55 s gap
    for t in stamps:
        live.offer(frame(t))
    taken = [f.stamp_ns for f in live._queue]
    gaps = np.diff(taken) / MS
    assert len(taken) == live.stats.offered == 30 + 10
    assert gaps.min() >= 93 and np.sort(gaps)[-2] <= 107  # every third frame, its jitter (3 ms)
    assert stamps[90] in taken  # the first frame after the gap starts the steps again


def test_a_full_queue_drops_the_oldest_frame_and_counts_it(tmp_path):
    live = idle_estimate(tmp_path, queue_size=3)
    for k in range(5):
        live.offer(frame(k * PERIOD_NS))
    assert (live.stats.offered, live.stats.dropped) == (5, 2)
    assert [f.stamp_ns for f in live._queue] == [2 * PERIOD_NS, 3 * PERIOD_NS, 4 * PERIOD_NS]


def test_a_frame_gets_the_imu_and_motor_readings_taken_last_before_its_stamp(tmp_path):
    from devices.imu import Calibration, ImuReading
    from devices.motor import MotorReading
    from ommdb_collect.recorder import DeviceStats

    live = idle_estimate(tmp_path)
    assert live._readings(0) == ((0.0,) * 6, 0.0)  # before the first readings: still, at rest
    imu, motor = DeviceStats("imu", 24), DeviceStats("motor", 21)
    for stats in (imu, motor):
        stats.keep_history(20)
    live.recorder.stats |= {"imu": imu, "motor": motor}
    calibration = Calibration(3, 3, 3, 3)
    for k, t in enumerate((40, 80, 120)):  # ms; the frame is stamped at 100
        imu.history.append((t * MS, ImuReading((k, 0, 0), (0, 0, k), calibration)))
        motor.history.append((t * MS, MotorReading(k, float(k), 0, 0.0)))
    assert live._readings(100 * MS) == ((1, 0, 0, 0, 0, 1), 1.0)  # not the one taken at 120


@pytest.fixture(scope="module")
def session_log(model_file, tmp_path_factory):
    data = tmp_path_factory.mktemp("live")
    record_fake(data, "301", "breathing-lap", "4444", "--duration", "30", "--estimator", model_file)
    return data / "raw" / "301" / "301_breathing-lap_4444.mcap"


def test_every_10_hz_frame_gets_an_estimate_at_its_stamp(session_log, model_file):
    topics, metadata, summary = read_raw(session_log)
    estimates, camera = topics["/estimate/phase"], topics["/camera/image"]
    assert abs(len(estimates) - len(camera) / 3) <= 1
    assert [r[0] for r in estimates] == list(range(len(estimates)))  # sequence from 0, no gap
    stamps = np.array([r[2] for r in estimates])
    assert set(stamps) <= {r[2] for r in camera}  # publish time: the frame's own stamp
    assert np.median(np.diff(stamps)) == pytest.approx(100 * MS, abs=5 * MS)
    for payload, row in zip(json_payloads(estimates), estimates, strict=True):
        assert ns(payload["timestamp"]) == row[2]
        p = payload["probabilities"]
        assert set(p) == {"inhale", "hold", "exhale"} and sum(p.values()) == pytest.approx(1, 1e-5)
        assert payload["phase"] == max(p, key=p.get)
        assert payload["compute_ms"] > 0 and payload["latency_ms"] >= 0
    estimator = json.loads(metadata[-1]["estimator"])
    assert estimator["estimates"] == estimator["offered"] == len(estimates)
    assert (estimator["dropped"], estimator["skipped"], estimator["outage"]) == (0, 0, None)
    assert estimator["gaps"] == 0  # so the replay below restarts no flow either
    assert estimator["fold"] and estimator["flow_settings_tag"]
    assert estimator["sha256"] == hashlib.sha256(Path(model_file).read_bytes()).hexdigest()
    schema = next(s for s in summary.schemas.values() if s.name == "ommdb.PhaseEstimate")
    assert json.loads(schema.data)["properties"]["probabilities"]["properties"]["hold"] == {
        "type": "number"
    }


def replay(log: Path, model: Path) -> tuple[float, int, int]:
    """The estimator run here on what the log holds: each estimate's frame, the IMU and motor
    readings taken last at or before its stamp, the flow restarted after a gap. (largest
    probability difference, classes the same, estimates)."""
    step = pytest.importorskip("ommdb_estimate.step", reason="the estimate extra")
    from ommdb_collect.live_estimate import GAP_NS
    from ommdb_collect.log.records import CameraFrameRecord

    topics, _, _ = read_raw(log)
    frames = {r[2]: CameraFrameRecord.decode_jpeg(r[3]) for r in topics["/camera/image"]}
    imu = [(r[2], p) for r, p in zip(topics["/imu"], json_payloads(topics["/imu"]), strict=True)]
    motor = topics["/motor/body"]
    motor = [(r[2], p) for r, p in zip(motor, json_payloads(motor), strict=True)]
    estimator = step.PhaseEstimator(model)
    worst, same, last = 0.0, 0, None
    logged = json_payloads(topics["/estimate/phase"])
    for row, payload in zip(topics["/estimate/phase"], logged, strict=True):
        stamp = row[2]
        if last is not None and stamp - last > GAP_NS:
            estimator.restart_motion()
        last = stamp
        a = next((p for t, p in reversed(imu) if t <= stamp), None)
        m = next((p for t, p in reversed(motor) if t <= stamp), None)
        vector = [0.0] * 6
        if a is not None:
            vector = [
                a[part][k] for part in ("linear_acceleration", "angular_velocity") for k in "xyz"
            ]
        got = estimator.estimate(frames[stamp], np.array(vector), m["position_mm"] if m else 0.0)
        expected = np.array([payload["probabilities"][c] for c in got.classes])
        worst = max(worst, float(np.abs(np.array(got.probabilities) - expected).max()))
        same += got.phase == payload["phase"]
    return worst, same, len(logged)


def test_the_logged_estimates_are_the_model_fed_those_frames_and_readings(session_log, model_file):
    worst, same, estimates = replay(session_log, Path(model_file))
    assert worst < 1e-5 and same == estimates


def test_after_a_camera_stall_the_flow_and_the_motor_velocity_start_again(model_file, tmp_path):
    """Frames lost for a second: the estimate goes on after them with the flow and the motor's
    velocity restarted, as a replay that restarts them there gives (one that does not
    differs, planted)."""
    rig = tmp_path / "stall.toml"
    rig.write_text("[fake]\ncamera_stall_s = [8.0, 9.0]\n")
    record_fake(
        tmp_path / "d",
        "306",
        "breathing-lap",
        "4444",
        *("--duration", "15", "--rig", str(rig)),
        *("--estimator", model_file),
    )
    log = tmp_path / "d" / "raw" / "306" / "306_breathing-lap_4444.mcap"
    _, metadata, _ = read_raw(log)
    assert json.loads(metadata[-1]["estimator"])["gaps"] == 1
    worst, same, estimates = replay(log, Path(model_file))
    assert worst < 1e-5 and same == estimates


def sim_session(data: Path, model: Path, condition: str, on_estimate=None):
    """One 30 s session recorded in this process on simulated time."""
    participant, cadence = "302", "4444"
    session_id = f"{participant}_{condition}_{cadence}"
    clock = choose_clock("fake", "sim", session_id)
    stop = threading.Event()
    rig = choose_rig("fake", clock, parse_condition(condition), participant, session_id, stop)
    inputs = SessionInputs(clock, rig, data, stop, lambda: "stopped", True, "sim")
    settings = ProtocolSettings(parse_condition(condition), parse_cadence(cadence), 30.0)
    process = EstimatorProcess(model)
    process.start()

    def on_start(result, _runner):
        if on_estimate is not None:
            result.live.listen(lambda e: on_estimate(result, process, e))

    try:
        return run_session(inputs, settings, participant, on_start, process)
    finally:
        process.close()
        assert process._process.exitcode is not None  # no estimator left running


def kill_after(count: int):
    def listener(result, process, _estimate):
        if result.live.stats.estimates == count:
            os.kill(process.pid, signal.SIGKILL)

    return listener


def test_a_kill_9_of_the_estimator_leaves_the_recording_going_and_names_the_outage(
    model_file, tmp_path
):
    run = sim_session(tmp_path, Path(model_file), "breathing-lap", kill_after(100))
    assert run.completed and run.end_reason == "completed"
    assert run.live.stats.estimates == 100 and "killed by SIGKILL" in run.live.stats.outage
    assert any("estimator" in o and "SIGKILL" in o for o in run.verdict.outages)
    assert run.verdict.usable  # the recording is whole: the estimate is an extra
    topics, metadata, summary = read_raw(run.path)
    assert summary is not None and metadata[-1]["completed"] == "true"  # the log is finished
    assert len(topics["/estimate/phase"]) == 100
    last_estimate = topics["/estimate/phase"][-1][2]
    camera_after = [r for r in topics["/camera/image"] if r[2] > last_estimate + 10**9]
    assert len(camera_after) > 30 * 15  # the camera went on for the rest of the session
    assert "SIGKILL" in json.loads(metadata[-1]["estimator"])["outage"]


def test_a_companion_whose_estimator_dies_is_a_retake(model_file, tmp_path):
    run = sim_session(tmp_path, Path(model_file), "companion-lap", kill_after(100))
    assert run.completed and not run.verdict.usable
    assert any("stopped following the person" in r for r in run.verdict.reasons)


def test_a_file_that_is_no_model_is_one_line_and_exit_2_before_anything_is_written(tmp_path):
    not_a_model = tmp_path / "notes.onnx"
    not_a_model.write_text("not a model")
    for model, says in ((tmp_path / "missing.onnx", "no such file"), (not_a_model, "not an ONNX")):
        done = collect(
            *("run", "--rig", "fake", "--speed", "sim", "--yes", "--participant", "303"),
            *("--condition", "breathing-lap", "--cadence", "4444", "--data", str(tmp_path / "d")),
            *("--estimator", str(model)),
        )
        assert done.returncode == 2 and says in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1 and "Traceback" not in done.stderr
        assert not (tmp_path / "d").exists()


def test_a_companion_condition_without_an_estimator_is_refused(tmp_path):
    done = collect(
        *("run", "--rig", "fake", "--speed", "sim", "--yes", "--participant", "303"),
        *("--condition", "companion-lap", "--cadence", "4444", "--data", str(tmp_path / "d")),
    )
    assert done.returncode == 2 and "needs --estimator" in done.stderr
    assert not (tmp_path / "d").exists()


def test_the_verdict_measures_the_estimate_against_what_the_belt_shows(session_log):
    """The belt's phase, which the verdict holds the estimate to, is the person's: checked
    against the simulated truth; and the stored measure is that agreement."""
    from ommdb_collect.log.session import read_session
    from ommdb_collect.verdict import belt_phases
    from ommdb_label.truth import true_phases3

    session = read_session([session_log])
    estimate = session.stream("estimate")
    shown = belt_phases(session, estimate.times_ns)
    true = true_phases3(session, estimate.times_ns)
    assert (shown == true)[true >= 0].mean() > 0.8
    agreement = (shown == estimate.column("class")).mean()
    measures = session.metadata.verdict["measures"]
    assert measures["estimate_belt_agreement"] == pytest.approx(agreement, abs=5e-4)


def test_a_log_with_the_estimate_opens_whole_in_foxglove(session_log):
    from tests.test_foxglove_reader import foxglove_read

    code, report = foxglove_read(session_log)
    assert report["problems"] == [] and code == 0
    estimate = report["channels"]["/estimate/phase"]
    assert estimate["schema"] == "ommdb.PhaseEstimate" and estimate["messages"] > 290


def estimator_child(parent: int) -> int | None:
    """The estimator's process among `parent`'s children (spawn's, not its resource tracker)."""
    children = Path(f"/proc/{parent}/task/{parent}/children").read_text().split()
    for pid in children:
        cmdline = Path(f"/proc/{pid}/cmdline").read_bytes()
        if b"spawn_main" in cmdline:
            return int(pid)
    return None


@pytest.mark.slow
@pytest.mark.realtime
def test_kill_9_from_outside_at_real_speed(model_file, tmp_path):
    """As an operator or the kernel's OOM killer would: the recording at 2x goes on, the
    verdict names the outage, and the log is finished."""
    import time

    from tests.conftest import collect_popen

    job = collect_popen(
        *("run", "--rig", "fake", "--speed", "2", "--yes", "--participant", "304"),
        *("--condition", "breathing-lap", "--cadence", "4444", "--duration", "30"),
        *("--data", str(tmp_path), "--estimator", model_file),
    )
    child = None
    deadline = time.monotonic() + 60
    while child is None and time.monotonic() < deadline:
        time.sleep(0.2)
        child = estimator_child(job.pid)
    assert child is not None, "the estimator's process never started"
    time.sleep(8)  # the model loaded, the countdown over, a few seconds of estimates
    os.kill(child, signal.SIGKILL)
    out, err = job.communicate(timeout=120)
    assert job.returncode == 0, err
    verdict = out.strip().splitlines()[-1]
    assert verdict.startswith("verdict: usable") and "killed by SIGKILL" in verdict
    log = tmp_path / "raw" / "304" / "304_breathing-lap_4444.mcap"
    topics, metadata, summary = read_raw(log)
    assert summary is not None and metadata[-1]["completed"] == "true"
    last_estimate = topics["/estimate/phase"][-1][2]
    assert 10 < len(topics["/estimate/phase"]) < 300
    assert sum(r[2] > last_estimate + 5 * 10**9 for r in topics["/camera/image"]) > 30 * 10


def test_the_companion_body_follows_the_estimate_within_the_robots_limits(model_file, tmp_path):
    """companion-lap on simulated time: the body moves only during the cadence, only between
    rest and full travel, never faster than the study's fastest move, and shows the phase
    the estimate gave."""
    from devices.motor import ACCELERATION_SHARE
    from ommdb_collect.log.session import read_session
    from ommdb_label.truth import body_phases3
    from protocols.companion import FASTEST_MOVE_S
    from protocols.runner import BODY_TRAVEL_MM

    run = sim_session(tmp_path, Path(model_file), "companion-lap")
    assert run.completed and run.session.condition == "companion-lap"
    assert str(run.session) == "302_companion-lap_4444"
    session = read_session([run.path])
    motor = session.stream("motor")
    goal, position = motor.column("goal_mm"), motor.column("position_mm")
    assert goal.min() >= 0.0 and goal.max() <= BODY_TRAVEL_MM and position.max() > 10
    last = session.cues[-1]
    cadence = motor.times_ns[1:] < last.actual_start_ns + last.planned_duration_s * 1e9
    speed = (np.abs(np.diff(position)) / (np.diff(motor.times_ns) / 1e9))[cadence]
    # a cued move's peak: a quarter of it accelerating, a quarter braking (devices/motor.py)
    peak = BODY_TRAVEL_MM / FASTEST_MOVE_S / (1 - ACCELERATION_SHARE)
    assert speed.max() <= peak * 1.1  # 10%: speeds from positions read at 21 Hz
    first_cue = session.cues[0].actual_start_ns
    assert np.all(goal[motor.times_ns < first_cue] == 0.0)  # still until the cadence
    estimate = session.stream("estimate")
    during = estimate.times_ns > first_cue + 2 * 10**9
    shown = body_phases3(session, estimate.times_ns[during] + 500 * MS)  # the body's lag
    assert (shown == estimate.column("class")[during]).mean() > 0.5
    assert session.metadata.estimator["estimates"] == len(estimate)


def run_with(model: Path, data: Path, launch=collect, env: dict | None = None):
    return launch(
        *("run", "--rig", "fake", "--speed", "sim", "--yes", "--participant", "305"),
        *("--condition", "breathing-lap", "--cadence", "4444", "--duration", "10"),
        *("--data", str(data), "--estimator", str(model)),
        env=env,
    )


def test_no_onnxruntime_names_the_extra_in_one_line(model_file, tmp_path):
    hidden = tmp_path / "hide"
    (hidden / "onnxruntime").mkdir(parents=True)
    (hidden / "onnxruntime" / "__init__.py").write_text(
        "raise ImportError('No module named onnxruntime', name='onnxruntime')\n"
    )
    env = {**os.environ, "PYTHONPATH": f"{hidden}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    # a new interpreter: PYTHONPATH is read at start
    done = run_with(Path(model_file), tmp_path / "d", partial(spawned, "collect"), env)
    assert done.returncode == 1 and "Traceback" not in done.stderr
    assert done.stderr.strip().splitlines() == [
        "error: --estimator: the live estimate needs onnxruntime: pip install "
        "'ommdb-toolkit[estimate]'"
    ]
    assert not (tmp_path / "d").exists()


def test_an_export_without_its_classes_is_refused_in_one_line(model_file, tmp_path):
    onnx = pytest.importorskip("onnx")
    model = onnx.load(model_file)
    kept = [p for p in model.metadata_props if p.key != "ommdb.classes"]
    del model.metadata_props[:]
    model.metadata_props.extend(kept)
    broken = tmp_path / "no-classes.onnx"
    onnx.save(model, broken)
    done = run_with(broken, tmp_path / "d")
    assert done.returncode == 2 and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1 and "KeyError" in done.stderr
    assert not (tmp_path / "d").exists()


def test_a_model_for_another_frame_size_is_an_outage_that_says_why(tmp_path):
    """A model whose flow is another camera's size fails on the first frame: the session
    records on, and the outage names onnxruntime's complaint."""
    pytest.importorskip("torch", reason="the model extra")
    from ommdb_estimate.features import Scaling
    from ommdb_model.export import export_onnx
    from ommdb_model.model_file import SavedModel
    from ommdb_model.network import BreathingPhaseNet

    scaling = Scaling(0.0, 1.0, np.zeros(6), np.ones(6), 0.0, 17.0)
    other = tmp_path / "other-camera.onnx"
    export_onnx(SavedModel(BreathingPhaseNet((5, 8)), scaling, "r", "f", []), other)
    run = sim_session(tmp_path / "d", other, "breathing-lap")
    assert run.completed and run.live.stats.estimates == 0
    assert "it failed on a frame (" in run.live.stats.outage
    assert any("failed on a frame" in o for o in run.verdict.outages)
