"""A release as the model sees it, read through the documented Parquet files only
(docs/dataset-format.md, "Loading"): the sessions table, the folds, and per session its
10 Hz rows and, row for row, its camera frames."""

from __future__ import annotations

import csv
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pyarrow.parquet as pq

from ommdb_model.errors import ModelInputError

IMU_COLUMNS = ("acc_x", "acc_y", "acc_z", "gyro_x", "gyro_y", "gyro_z")


@dataclass(frozen=True)
class SessionRows:
    session: str
    participant: str
    condition: str
    t: np.ndarray  # s
    imu: np.ndarray  # (n, 6): acceleration then angular velocity
    motor_mm: np.ndarray
    phase3: np.ndarray  # 0 inhale, 1 hold, 2 exhale; -2 deviance, -1 unlabeled
    cue_phase: np.ndarray  # 0 inhale, 1 top hold, 2 exhale, 3 bottom hold; -1 no cue
    belt_force_n: np.ndarray  # shown in the figure, never an input


@dataclass(frozen=True)
class Release:
    folder: Path
    sessions: list[dict]  # rows of sessions.parquet that have video, in session order

    @classmethod
    def open(cls, folder: Path) -> Release:
        table = folder / "sessions.parquet"
        if not table.is_file():
            raise ModelInputError(
                f"{folder}: no sessions.parquet; give a release folder built by `label build`"
            )
        rows = sorted(pq.read_table(table).to_pylist(), key=lambda r: r["session"])
        with_video = [r for r in rows if r["video"]]
        if not with_video:
            raise ModelInputError(
                f"{folder}: no session has video; the model learns from the camera, so build "
                "the release from participants whose video_consent is yes"
            )
        return cls(folder, with_video)

    def folds(self, scheme: str) -> dict[str, str | int]:
        """participant -> fold (0..4) for `participant`, session -> split for `condition`."""
        name = {"participant": "participant_folds.tsv", "condition": "condition_folds.tsv"}
        path = self.folder / "splits" / name[scheme]
        if not path.is_file():
            raise ModelInputError(f"{path}: missing; rebuild the release with `label build`")
        with path.open(newline="") as f:
            rows = list(csv.DictReader(f, delimiter="\t"))
        if scheme == "participant":
            return {r["participant"]: int(r["fold"]) for r in rows}
        return {r["session"]: r["split"] for r in rows}

    def rows(self, session: dict) -> SessionRows:
        path = self.folder / "data" / f"{session['session']}.parquet"
        if not path.is_file():
            raise ModelInputError(f"{path}: missing; run `label verify` on the release")
        table = pq.read_table(path)
        column = {n: table.column(n).to_numpy() for n in table.column_names}
        missing = [
            c
            for c in (*IMU_COLUMNS, "t", "motor_mm", "phase3", "cue_phase", "belt_force_n")
            if c not in column
        ]
        if missing:
            raise ModelInputError(
                f"{path}: no column {missing[0]}; rebuild the release with `label build`"
            )
        return SessionRows(
            session=session["session"],
            participant=session["participant"],
            condition=session["condition"],
            t=column["t"],
            imu=np.stack([column[c] for c in IMU_COLUMNS], axis=1).astype(np.float32),
            motor_mm=column["motor_mm"].astype(np.float32),
            phase3=column["phase3"].astype(np.int64),
            cue_phase=column["cue_phase"].astype(np.int64),
            belt_force_n=column["belt_force_n"],
        )

    def video_path(self, session: dict) -> Path:
        return self.folder / "video" / f"{session['session']}.parquet"

    def frames(self, session: dict) -> list[bytes]:
        """The JPEG at each row; a release's video file is row for row with its data file."""
        if not self.video_path(session).is_file():
            raise ModelInputError(f"{self.video_path(session)}: missing; run `label verify`")
        table = pq.read_table(self.video_path(session), columns=["frame"])
        return [f["bytes"] for f in table.column("frame").to_pylist()]
