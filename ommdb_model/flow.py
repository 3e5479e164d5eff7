"""Dense Farneback optical flow between consecutive 10 Hz frames (paper 4.2), the camera's
input to the model. Frames are decoded at a quarter size (160 x 90) and the flow is averaged
over 10 x 10 blocks (16 x 9 cells). That keeps the upper body's breathing motion and makes
the CNN cheap on a CPU: 5 x 5 blocks trained 4x slower per epoch (docs/reference-model.md)."""

from __future__ import annotations

import hashlib
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import cv2
import numpy as np

from ommdb_model.errors import ModelInputError
from ommdb_model.release_data import Release

BLOCK = 10  # pixels of the quarter-size frame per flow cell
FARNEBACK = dict(
    pyr_scale=0.5, levels=3, winsize=9, iterations=3, poly_n=5, poly_sigma=1.1, flags=0
)

DECODE = cv2.IMREAD_REDUCED_GRAYSCALE_4
# cached flow is reused only for the same settings and OpenCV
SETTINGS_TAG = hashlib.sha256(
    repr((BLOCK, DECODE, sorted(FARNEBACK.items()), cv2.__version__)).encode()
).hexdigest()[:8]


def gray_quarter(jpeg: bytes) -> np.ndarray:
    image = cv2.imdecode(np.frombuffer(jpeg, np.uint8), DECODE)
    if image is None:
        raise ModelInputError("a frame is not a JPEG OpenCV can decode; run `label verify`")
    return image


def pooled(flow: np.ndarray) -> np.ndarray:
    """(h, w, 2) -> (2, h // BLOCK, w // BLOCK), the mean of each block."""
    h, w = (flow.shape[0] // BLOCK) * BLOCK, (flow.shape[1] // BLOCK) * BLOCK
    blocks = flow[:h, :w].reshape(h // BLOCK, BLOCK, w // BLOCK, BLOCK, 2)
    return blocks.mean(axis=(1, 3)).transpose(2, 0, 1)


def session_flow(frames: list[bytes]) -> np.ndarray:
    """(n, 2, H, W) float32: row i is the motion from frame i-1 to frame i; row 0 is still."""
    grays = [gray_quarter(f) for f in frames]
    first = pooled(np.zeros((*grays[0].shape, 2), np.float32))
    out = np.empty((len(grays), *first.shape), np.float32)
    out[0] = first
    for i in range(1, len(grays)):
        flow = cv2.calcOpticalFlowFarneback(grays[i - 1], grays[i], None, **FARNEBACK)
        out[i] = pooled(flow)
    return out


def _flow_file(args: tuple[Path, Path, dict]) -> Path:
    folder, cache, session = args
    release = Release(folder, [])
    video = release.video_path(session)
    digest = hashlib.sha256(video.read_bytes()).hexdigest()
    path = cache / f"{digest}-{SETTINGS_TAG}.npy"
    if not path.exists():
        try:
            flow = session_flow(release.frames(session))
        except ModelInputError as e:
            raise ModelInputError(f"{video}: {e}") from None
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
