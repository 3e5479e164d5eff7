"""A release's optical flow, the camera's input to the model, computed by the live
estimator's own code (`ommdb_estimate.features`) and cached by each video file's hash."""

from __future__ import annotations

import hashlib
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import numpy as np

from ommdb_estimate.features import SETTINGS_TAG, FrameError, session_flow
from ommdb_model.errors import ModelInputError
from ommdb_model.release_data import Release


def _flow_file(args: tuple[Path, Path, dict]) -> Path:
    folder, cache, session = args
    release = Release(folder, [])
    video = release.video_path(session)
    digest = hashlib.sha256(video.read_bytes()).hexdigest()
    path = cache / f"{digest}-{SETTINGS_TAG}.npy"
    if not path.exists():
        try:
            flow = session_flow(release.frames(session))
        except FrameError as e:
            raise ModelInputError(f"{video}: {e}; run `label verify`") from None
        partial = path.with_suffix(f".{os.getpid()}.part")
        with partial.open("wb") as f:
            np.save(f, flow)
        partial.replace(path)
    return path


def release_flows(release: Release, cache: Path, jobs: int) -> dict[str, np.ndarray]:
    """Every session's flow, from the cache (keyed by the video file's own SHA-256 and the
    flow settings) or computed in `jobs` processes."""
    cache.mkdir(parents=True, exist_ok=True)
    work = [(release.folder, cache, s) for s in release.sessions]
    with ProcessPoolExecutor(max_workers=max(1, jobs)) as pool:
        paths = list(pool.map(_flow_file, work))
    return {s["session"]: np.load(p) for s, p in zip(release.sessions, paths, strict=True)}
