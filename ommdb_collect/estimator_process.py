"""The live estimator's own process (`collect run --estimator`). Its work, 4-5 ms of decode,
flow and network a frame (bench/bench_estimator.py), and any way it can fail, from a bad
frame to a crash or a kill, stay out of the recorder's process: the recorder's threads never
wait for it, and the recording goes on without it.

The parent sends one frame at a time and waits for its answer, so at most one frame is in
flight; the frames waiting are `live_estimate`'s bounded queue. On simulated time the wait
takes no simulated time, which keeps a seeded session the same every run. The child is
started with `spawn`, never `fork`: the recorder's threads hold locks a forked copy would
inherit held.
"""

from __future__ import annotations

import contextlib
import hashlib
import multiprocessing
import os
import signal
import time
from dataclasses import dataclass
from multiprocessing.connection import Connection
from pathlib import Path

from ommdb_collect.errors import SessionError, UsageError
from ommdb_collect.log.vocabulary import PHASES3

READY_TIMEOUT_S = 120.0  # importing onnxruntime and OpenCV on a Pi 4, and loading the model
ANSWER_TIMEOUT_S = 2.0  # an estimator this late on one frame has hung: it is stopped
CLOSE_TIMEOUT_S = 2.0
NICE = 10  # the estimator's priority below the recorder's: the recording comes first
KEPT_METADATA = ("release", "fold", "flow_settings_tag")  # of the model's; and its sha256


class EstimatorGone(Exception):
    """The estimator's process ended or stopped answering; the message says how."""


@dataclass(frozen=True)
class FrameInput:
    stamp_ns: int  # the frame's stamp (realtime ns)
    jpeg: bytes
    imu: tuple[float, ...]  # linear acceleration xyz (m/s^2), angular velocity xyz (rad/s)
    motor_mm: float
    after_gap: bool = False  # frames were lost or dropped since the one before


@dataclass(frozen=True)
class Answer:
    stamp_ns: int
    phase: str | None  # None: the frame was skipped (`skipped` says why)
    probabilities: dict[str, float]
    compute_ms: float
    skipped: str = ""


def serve(conn: Connection, model: str, threads: int) -> None:
    """The child: load the model, then answer frames until told to stop (None) or the
    parent is gone. Every way it can fail is one line to the parent, never a traceback over
    the live view."""
    os.setpgrp()  # the terminal's and systemd's signals to the group are the parent's to handle
    os.nice(NICE)  # a reader that wakes finds a core before the estimate does
    estimator = _load(conn, Path(model), threads)
    if estimator is None:
        return
    while True:
        try:
            frame = conn.recv()
        except EOFError:
            return
        if frame is None:
            return
        try:
            conn.send(_answer(estimator, frame))
        except Exception as e:  # a frame the model cannot take (another camera's size, say)
            conn.send(("failed", f"{type(e).__name__}: {str(e).splitlines()[0][:200]}"))
            return


def _load(conn: Connection, model: Path, threads: int):
    """The estimator, or None once the parent has been told why not."""
    extra = "pip install 'ommdb-toolkit[estimate]'"
    try:
        import cv2

        from ommdb_estimate.step import ModelFileError, PhaseEstimator

        cv2.setNumThreads(threads)  # its flow on the estimator's cores, not the recorder's
        estimator = PhaseEstimator(model, threads)
    except ImportError as e:  # onnxruntime is imported by PhaseEstimator itself
        conn.send(("error", f"the live estimate needs {e.name}: {extra}"))
        return None
    except (ModelFileError, OSError) as e:
        conn.send(("refused", str(e)))
        return None
    except Exception as e:  # metadata the exporter did not write (no classes, no state)
        conn.send(("refused", f"{model}: not a model export wrote ({type(e).__name__}: {e})"))
        return None
    if sorted(estimator.classes) != sorted(PHASES3):
        conn.send(("refused", f"{model}: classes {list(estimator.classes)}, not {list(PHASES3)}"))
        return None
    conn.send(("ready", {k: estimator.metadata.get(k, "") for k in KEPT_METADATA}))
    return estimator


def _answer(estimator, frame: FrameInput) -> Answer:
    from ommdb_estimate.features import FrameError

    began = time.perf_counter()
    if frame.after_gap:  # motion across a gap is motion no frame pair of training had
        estimator.restart_motion()
    try:
        e = estimator.estimate(frame.jpeg, frame.imu, frame.motor_mm)
    except FrameError as err:
        return Answer(frame.stamp_ns, None, {}, 0.0, str(err))
    spent_ms = (time.perf_counter() - began) * 1e3
    probabilities = dict(zip(e.classes, e.probabilities, strict=True))
    return Answer(frame.stamp_ns, e.phase, probabilities, spent_ms)


class EstimatorProcess:
    """The parent's handle: start it (the model checked before anything is recorded), ask
    it frame by frame, close it."""

    def __init__(self, model: Path, threads: int = 1) -> None:
        self.model = model
        self.threads = threads
        self.metadata: dict[str, str] = {}
        self._conn: Connection | None = None
        self._process: multiprocessing.process.BaseProcess | None = None

    @property
    def pid(self) -> int | None:
        return self._process.pid if self._process is not None else None

    def start(self) -> None:
        """Raises UsageError (a file that is not a model this estimator can run) or
        SessionError (the estimate extra missing, a process that will not start), one line."""
        if not self.model.is_file():
            raise UsageError(
                f"--estimator {self.model}: no such file; give the model `python -m ommdb_model "
                "export` wrote"
            )
        try:
            kind, detail = self._spawn()
        except BaseException:  # a Ctrl+C while the model loads: no child is left behind
            self.close()
            raise
        if kind != "ready":
            self.close()
            raise (UsageError if kind == "refused" else SessionError)(f"--estimator: {detail}")
        self.metadata = {**detail, "sha256": _sha256(self.model)}

    def _spawn(self) -> tuple[str, object]:
        context = multiprocessing.get_context("spawn")
        self._conn, child = context.Pipe()
        self._process = context.Process(
            target=serve,
            args=(child, str(self.model), self.threads),
            name="ommdb-estimator",
            daemon=True,
        )
        self._process.start()
        child.close()
        if not self._conn.poll(READY_TIMEOUT_S):
            return "error", f"{self.model}: not ready in {READY_TIMEOUT_S:g} s"
        try:
            return self._conn.recv()
        except EOFError:
            return "error", f"the estimator's process ended ({self.exit_description()})"

    def ask(self, frame: FrameInput) -> Answer:
        """The frame's estimate; raises EstimatorGone when the process cannot give it."""
        if self._conn is None:
            raise EstimatorGone("the estimator was never started")
        try:
            self._conn.send(frame)
            if not self._conn.poll(ANSWER_TIMEOUT_S):
                self._kill()
                raise EstimatorGone(f"no answer within {ANSWER_TIMEOUT_S:g} s; stopped it")
            answer = self._conn.recv()
        except (EOFError, OSError):
            raise EstimatorGone(f"its process ended ({self.exit_description()})") from None
        if isinstance(answer, tuple):  # ("failed", why): it stopped on this frame
            raise EstimatorGone(f"it failed on a frame ({answer[1]})")
        return answer

    def exit_description(self) -> str:
        process = self._process
        if process is None:
            return "never started"
        process.join(0.5)
        code = process.exitcode
        if code is None:
            return "still running"
        if code < 0:
            return f"killed by {signal.Signals(-code).name}"
        return f"exit status {code}"

    def _kill(self) -> None:
        if self._process is not None and self._process.is_alive():
            self._process.kill()
            self._process.join(CLOSE_TIMEOUT_S)

    def close(self) -> None:
        """Ask it to stop; kill it if it does not. A second call does nothing."""
        if self._conn is not None:
            with contextlib.suppress(OSError):  # a process that is gone reads nothing
                self._conn.send(None)
        if self._process is not None:
            self._process.join(CLOSE_TIMEOUT_S)
            self._kill()
        if self._conn is not None:
            self._conn.close()
        self._conn = None


def _sha256(path: Path) -> str:
    """Which export ran: two files named model.onnx are told apart in the log."""
    return hashlib.sha256(path.read_bytes()).hexdigest()
