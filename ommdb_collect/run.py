"""One recorded session: open the rig, check the clock, record every stream while the
protocol runs, and finish the log whatever happens (DESIGN.md 4-6)."""

from __future__ import annotations

import socket
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

from devices.clock import Clock, seconds_to_ns
from ommdb_collect import __version__
from ommdb_collect.clock_sync import ClockError, check_tracking, read_chrony
from ommdb_collect.log.metadata import SessionMetadata
from ommdb_collect.log.writer import SessionLogWriter
from ommdb_collect.recorder import Recorder
from ommdb_collect.rig import Rig
from ommdb_collect.session import SessionId, create_log
from protocols.runner import ProtocolRunner, ProtocolSettings


class SessionError(Exception):
    """The session cannot run; one line naming the cause and the fix."""


@dataclass
class RunResult:
    session: SessionId
    path: Path
    completed: bool
    end_reason: str
    recorder: Recorder
    warnings: list[str] = field(default_factory=list)


def check_clock(rig: Rig, allow_unsynced: bool, max_offset_s: float) -> tuple[bool, list[str]]:
    """(synchronised, warnings); raises SessionError when the session must not start."""
    try:
        problem = check_tracking(read_chrony(), max_offset_s)
    except ClockError as e:
        if not rig.requires_sync:
            return False, []  # the fake rig warned already and simulates tracking
        problem = str(e)
    if problem is None:
        return True, []
    if allow_unsynced:
        return False, [f"{problem}; recording anyway (--allow-unsynced)"]
    raise SessionError(f"{problem}; wait for chrony to synchronise or pass --allow-unsynced")


def run_session(
    clock: Clock,
    rig: Rig,
    settings: ProtocolSettings,
    participant: str,
    data_dir: Path,
    stop: threading.Event,
    stop_reason: Callable[[], str],
    synchronised: bool,
    speed: float = 1.0,
    on_start: Callable[[RunResult, ProtocolRunner], None] | None = None,
) -> RunResult:
    devices = rig.open()
    if stop.is_set():
        rig.close()
        raise SessionError(f"{stop_reason()} before recording started; nothing was written")
    try:
        session, path, stream = create_log(
            data_dir, participant, settings.condition.name, settings.cadence.name
        )
    except OSError as e:
        rig.close()
        raise SessionError(
            f"{data_dir}: cannot create the session log ({e.strerror}); "
            "choose a writable --data folder"
        ) from None
    meta = SessionMetadata(
        session_id=str(session),
        participant=participant,
        condition=settings.condition.name,
        cadence=settings.cadence.name,
        planned_duration_s=settings.duration_s,
        protocol=settings.as_dict(),
        rig=rig.name,
        rig_profile=rig.description,
        devices={
            name: {"model": i.model, "serial": i.serial, **i.details} for name, i in devices.items()
        },
        host=socket.gethostname(),
        software_version=__version__,
        started_ns=clock.realtime_ns(),
        speed=speed,
        clock_synchronised=synchronised,
    )
    with stream:
        log = SessionLogWriter(stream)
        log.write_metadata(meta)
        recorder = Recorder(clock, log, rig.sensors, session_stop=stop)
        result = RunResult(session, path, False, "recording", recorder, list(rig.warnings))
        try:
            _record(clock, rig, settings, stop, recorder, result, on_start)
            result.completed = result.completed and recorder.failure is None
            if not result.completed:
                result.end_reason = recorder.failure or stop_reason()
        except BaseException as e:
            result.end_reason = f"error: {type(e).__name__}: {e}"
            raise
        finally:
            _finish(clock, rig, recorder, log, meta, result)
    return result


def _record(
    clock: Clock,
    rig: Rig,
    settings: ProtocolSettings,
    stop: threading.Event,
    recorder: Recorder,
    result: RunResult,
    on_start: Callable[[RunResult, ProtocolRunner], None] | None,
) -> None:
    runner = ProtocolRunner(
        clock,
        settings,
        rig.speaker,
        rig.body,
        recorder,
        stop,
        on_cadence_start=lambda t0: rig.start_cadence(t0, runner.schedule),
    )
    for w in rig.warnings:
        recorder.event("warning", w)
    recorder.start()
    if on_start is not None:
        on_start(result, runner)
    outcome = runner.run()
    if outcome.completed:  # keep recording while the body returns to rest
        clock.sleep_until(clock.monotonic_ns() + seconds_to_ns(settings.rest_move_s), stop)
    result.completed = outcome.completed and not stop.is_set()
    result.end_reason = "completed" if result.completed else "stopped"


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
    try:
        recorder.event("session-end", result.end_reason)
        recorder.stop()
    finally:
        rig.close()
    meta.ended_ns = clock.realtime_ns()
    meta.completed = result.completed
    meta.end_reason = result.end_reason
    meta.drops = {name: s.dropped for name, s in recorder.stats.items()}
    try:
        log.write_metadata(meta)
        log.finish()
    except OSError as e:
        raise SessionError(
            f"{result.path}: cannot finish the log ({e.strerror or e}); free disk space and "
            f"run `collect recover {result.path}`"
        ) from None
