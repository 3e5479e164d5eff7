"""Recorded sessions: open the rig, record every stream while the protocol runs (`collect
run`) or for a set time (`collect record`, an extra host), and finish the log whatever
happens (DESIGN.md 4-6)."""

from __future__ import annotations

import json
import math
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import BinaryIO

from devices.base import DeviceError
from devices.clock import Clock, seconds_to_ns
from ommdb_collect import __version__
from ommdb_collect.clock_sync import check_tracking, read_chrony
from ommdb_collect.disk_space import SpaceWatch, check_before
from ommdb_collect.errors import ClockError, SessionError
from ommdb_collect.estimator_process import EstimatorProcess
from ommdb_collect.live_estimate import LiveEstimate
from ommdb_collect.log.layout import SessionId
from ommdb_collect.log.metadata import TRUTH_RECORD, SessionMetadata
from ommdb_collect.log.session import session_so_far
from ommdb_collect.log.writer import SessionLogWriter
from ommdb_collect.log_files import create_host_log, create_log, host_name
from ommdb_collect.recorder import Recorder
from ommdb_collect.rig import Rig
from ommdb_collect.verdict import Verdict, judge
from protocols.chimes import default_chimes
from protocols.companion import CompanionBody, CompanionSettings
from protocols.runner import ProtocolRunner, ProtocolSettings


@dataclass
class RunResult:
    session: SessionId
    path: Path
    completed: bool
    end_reason: str
    recorder: Recorder
    warnings: list[str] = field(default_factory=list)
    gets_verdict: bool = False  # a protocol session ends with a verdict
    verdict: Verdict | None = None
    live: LiveEstimate | None = None  # with --estimator


@dataclass(frozen=True)
class SessionInputs:
    """What every recorded session runs with, whatever it records: the clock and rig it
    records on, where the log goes, and how it is asked to stop."""

    clock: Clock
    rig: Rig
    data_dir: Path
    stop: threading.Event
    stop_reason: Callable[[], str]
    synchronised: bool
    speed: float | str = 1.0  # a factor on the host's clock, or "sim"


@dataclass(frozen=True)
class SessionPlan:
    """What a log says about its session before a single sample is recorded."""

    participant: str
    condition: str
    cadence: str
    planned_duration_s: float
    protocol: dict
    synchronised: bool
    host: str
    speed: float | str = 1.0


VERDICT_FRAMES = 1000  # frames the verdict decodes at most: 100 s at 10 Hz, sparser beyond
TAIL_S = 5.0  # opening and closing the devices, on top of the recorded time, for the disk check
Activity = Callable[[Recorder, RunResult], bool]  # True when it ran to its end


def prepare_rig(rig: Rig, allow_unsynced: bool, max_offset_s: float) -> bool:
    """Check the clock before a session (`collect run` and `collect record` alike): returns
    whether it is synchronised and adds its warnings to the rig's, which the caller shows
    and the log records; raises SessionError when the session must not start."""
    synced, warnings = check_clock(rig, allow_unsynced, max_offset_s)
    rig.warnings.extend(warnings)
    return synced


def check_clock(rig: Rig, allow_unsynced: bool, max_offset_s: float) -> tuple[bool, list[str]]:
    """(synchronised, warnings); raises SessionError when the session must not start."""
    bound = math.inf if rig.serves_time else max_offset_s
    try:
        tracking = rig.simulated_chrony.sample() if rig.simulated_chrony else read_chrony()
        problem = check_tracking(tracking, bound)
    except ClockError as e:
        if not rig.requires_sync:
            return False, []  # a rig that needs no sync records, marked unsynchronised
        problem = str(e)
    if problem is None:
        return True, []
    if allow_unsynced:
        return False, [f"{problem}; recording anyway (--allow-unsynced)"]
    raise SessionError(f"{problem}; wait for chrony to synchronise or pass --allow-unsynced")


def run_session(
    inputs: SessionInputs,
    settings: ProtocolSettings,
    participant: str,
    on_start: Callable[[RunResult, ProtocolRunner], None] | None = None,
    estimator: EstimatorProcess | None = None,
) -> RunResult:
    """The protocol for one session, recorded to the next free take of its log; with a
    started `estimator`, the live estimate is logged too (and the companion body follows it)."""
    clock, rig, stop = inputs.clock, inputs.rig, inputs.stop
    if rig.speaker is None:
        raise SessionError(f"rig {rig.name!r} has no [speaker]; the protocol needs one for chimes")
    if settings.condition.robot_breathing and rig.body is None:
        raise SessionError(f"rig {rig.name!r} has no [motor]; {settings.condition.name} needs it")
    if settings.condition.follows_person and estimator is None:
        raise SessionError(
            f"{settings.condition.name}: the body follows the live estimate; give --estimator "
            "MODEL.onnx (python -m ommdb_model export)"
        )
    chimes = default_chimes()  # synthesised now, not between recording start and countdown
    plan = SessionPlan(
        participant,
        settings.condition.name,
        settings.cadence.name,
        settings.duration_s,
        settings.as_dict(),
        inputs.synchronised,
        host_name(),
        inputs.speed,
    )

    def protocol(recorder: Recorder, result: RunResult) -> bool:
        starts, ends = [rig.start_cadence], []
        if settings.condition.follows_person and result.live is not None:
            companion = _companion(settings, rig, recorder, result.live)
            starts.append(companion.start)
            ends.append(companion.stop)
        runner = ProtocolRunner(
            clock,
            settings,
            rig.speaker,
            rig.body,
            recorder,
            stop,
            chimes,
            on_cadence_start=lambda t0_ns, schedule: [f(t0_ns, schedule) for f in starts],
            on_cadence_end=lambda: [f() for f in ends],
        )
        if on_start is not None:
            on_start(result, runner)
        if not runner.run().completed:
            return False
        # keep recording while the body returns to rest
        clock.sleep_until(clock.monotonic_ns() + seconds_to_ns(settings.rest_move_s), stop)
        return True

    def open_log() -> tuple[SessionId, Path, BinaryIO]:
        return create_log(
            inputs.data_dir, participant, settings.condition.name, settings.cadence.name
        )

    seconds = settings.duration_s + settings.countdown_beats * settings.beat_s
    check_before(inputs.data_dir, rig.sensors, seconds + settings.rest_move_s + TAIL_S)
    return _session(inputs, plan, open_log, protocol, estimator)


def _companion(
    settings: ProtocolSettings, rig: Rig, recorder: Recorder, live: LiveEstimate
) -> CompanionBody:
    def position_mm() -> float | None:
        reading = recorder.latest("motor")
        return reading.position_mm if reading is not None else None

    companion = CompanionBody(
        rig.body,
        CompanionSettings(settings.cadence.inhale_s, settings.travel_mm),
        position_mm,
        recorder,
    )
    live.listen(lambda estimate: companion.follow(estimate.probabilities))
    return companion


def record_session(
    inputs: SessionInputs, session: SessionId, duration_s: float, host: str | None = None
) -> RunResult:
    """Record a rig for `duration_s` with no protocol: a second host's share of a session."""
    clock, host = inputs.clock, host or host_name()
    plan = SessionPlan(
        session.participant,
        session.condition,
        session.cadence,
        duration_s,
        {},
        inputs.synchronised,
        host,
        inputs.speed,
    )

    def wait(_recorder: Recorder, _result: RunResult) -> bool:
        return clock.sleep_until(clock.monotonic_ns() + seconds_to_ns(duration_s), inputs.stop)

    check_before(inputs.data_dir, inputs.rig.sensors, duration_s + TAIL_S)
    return _session(inputs, plan, lambda: create_host_log(inputs.data_dir, session, host), wait)


def _session(
    inputs: SessionInputs,
    plan: SessionPlan,
    open_log: Callable[[], tuple[SessionId, Path, BinaryIO]],
    activity: Activity,
    estimator: EstimatorProcess | None = None,
) -> RunResult:
    clock, rig, stop = inputs.clock, inputs.rig, inputs.stop
    with rig:  # closed however this ends; _finish closes it before the verdict
        if stop.is_set():
            raise SessionError(
                f"{inputs.stop_reason()} before recording started; nothing was written"
            )
        session, path, stream = _open_log(open_log)
        meta = _metadata(clock, rig, plan, session)
        if estimator is not None:
            meta.estimator = {"model": estimator.model.name, **estimator.metadata}
        try:
            log = SessionLogWriter(stream)
            log.write_metadata(meta)
        except OSError as e:  # a disk that filled between the check and the first write
            _close(stream, path, quietly=True)
            raise SessionError(
                f"{path}: cannot write the log ({e.strerror or e}); free disk space"
            ) from e
        boards = [(rig.speaker.name, rig.speaker.notices)] if rig.speaker else []
        recorder = Recorder(
            clock,
            log,
            rig.sensors,
            session_stop=stop,
            other_notices=boards,
            space_check=SpaceWatch(inputs.data_dir),
        )
        result = RunResult(
            session, path, False, "recording", recorder, list(rig.warnings), bool(plan.protocol)
        )
        if estimator is not None:
            result.live = LiveEstimate(clock, recorder, estimator)
        try:
            for w in rig.warnings:
                recorder.event("warning", w)
            recorder.start()
            if result.live is not None:
                result.live.start()
            ran_to_end = activity(recorder, result)
            result.completed = ran_to_end and not stop.is_set() and recorder.failure is None
            result.end_reason = (
                "completed" if result.completed else (recorder.failure or inputs.stop_reason())
            )
        except BaseException as e:
            result.end_reason = f"error: {type(e).__name__}: {e}"
            raise
        finally:
            try:
                _finish(clock, rig, recorder, log, meta, result)
            finally:
                _close(stream, path)
    return result


def _open_log(
    open_log: Callable[[], tuple[SessionId, Path, BinaryIO]],
) -> tuple[SessionId, Path, BinaryIO]:
    """The next free take's log, created; never one that exists."""
    try:
        return open_log()
    except FileExistsError as e:
        raise SessionError(f"{e.filename} exists; nothing is overwritten, use a new take") from e
    except OSError as e:
        raise SessionError(
            f"{e.filename or 'the data folder'}: cannot create the session log ({e.strerror}); "
            "choose a writable --data folder"
        ) from e


def _metadata(clock: Clock, rig: Rig, plan: SessionPlan, session: SessionId) -> SessionMetadata:
    return SessionMetadata(
        session_id=str(session),
        participant=plan.participant,
        condition=plan.condition,
        cadence=plan.cadence,
        planned_duration_s=plan.planned_duration_s,
        protocol=plan.protocol,
        rig=rig.name,
        rig_profile=rig.description,
        devices={
            n: {"model": i.model, "serial": i.serial, **i.details} for n, i in rig.devices.items()
        },
        host=plan.host,
        software_version=__version__,
        started_ns=clock.realtime_ns(),
        speed=1.0 if plan.speed == "sim" else float(plan.speed),
        simulated_time=plan.speed == "sim",
        clock_synchronised=plan.synchronised,
    )


def _close(stream: BinaryIO, path: Path, quietly: bool = False) -> None:
    """Close the log file; on a full disk that is one more line, never a traceback."""
    try:
        stream.close()
    except OSError as e:
        if not quietly:
            raise SessionError(
                f"{path}: cannot finish the log ({e.strerror or e}); what was flushed (all but "
                f"about the last second) is on disk: free space, then `collect recover {path}`"
            ) from e


def _verdict(recorder: Recorder, result: RunResult, meta: SessionMetadata) -> Verdict:
    """Judge the session from what its log holds so far (flushed when the recorder
    stopped). The verdict only advises: if it cannot be made, the log is still finished."""
    try:
        frames = recorder.stats["camera"].received if "camera" in recorder.stats else 0
        # a multiple of 3: the verdict's motion signal takes every 3rd frame of those kept
        every = 3 * max(1, math.ceil(frames / (3 * VERDICT_FRAMES)))
        session = session_so_far(result.path, meta, frames_every=every)
        nominal = {name: s.nominal_rate_hz for name, s in recorder.stats.items()}
        window = (recorder.started_ns, recorder.stopped_ns)  # not the devices' closing
        verdict = judge(session, nominal, window, meta.clock_synchronised)
    except Exception as e:  # the log must be finished whatever the analysis meets
        return Verdict(False, [f"no verdict ({type(e).__name__}: {e}); check the log by eye"])
    if not result.completed:
        verdict.usable = False
        verdict.reasons.insert(0, f"incomplete ({result.end_reason})")
    return verdict


def _finish(
    clock: Clock,
    rig: Rig,
    recorder: Recorder,
    log: SessionLogWriter,
    meta: SessionMetadata,
    result: RunResult,
) -> None:
    """Stop everything and close the log whatever happened; the rig is closed even if the
    disk failed, and a log that cannot be finished is one line, not a traceback."""
    close_error = None
    try:
        try:
            if result.live is not None:  # its last estimates go into the log
                result.live.stop()
                meta.estimator |= result.live.stats.as_dict()
        finally:  # the writer must stop before the log is finished, whatever stop() met
            recorder.event("session-end", result.end_reason)
            recorder.stop()
    finally:
        try:
            rig.close()
        except DeviceError as e:  # an unpowered servo, a vanished belt: still finish the log
            close_error = e
    meta.ended_ns = clock.realtime_ns()
    if result.gets_verdict:
        result.verdict = _verdict(recorder, result, meta)
        meta.verdict = result.verdict.as_dict()
    meta.completed = result.completed
    meta.end_reason = result.end_reason
    meta.drops = {name: s.dropped for name, s in recorder.stats.items()}
    meta.stalls = {
        name: {"count": s.stalls, "longest_s": round(s.longest_stall_s, 3)}
        for name, s in recorder.stats.items()
        if s.stalls
    }
    truth = rig.truth()
    try:
        if truth is not None:
            log.write_record(TRUTH_RECORD, {"phases": json.dumps(truth)})
        log.write_metadata(meta)
        log.finish()
    except OSError as e:
        raise SessionError(
            f"{result.path}: cannot finish the log ({e.strerror or e}); what was flushed (all "
            f"but about the last second) is on disk: free space, then "
            f"`collect recover {result.path}`"
        ) from e
    if close_error is not None:
        raise SessionError(f"{close_error}; the log {result.path} is complete")
