"""Chunk compression at real frame weight: the writer's CPU and the log's size with zstd, lz4
and none, over the messages of a session recorded with the real-weight fake scene
(rigs/fake-real-weight.toml) beside the light one, in the same run.

JPEG does not shrink under zstd, so compressing the camera's chunks may cost CPU for nothing.
The mcap writer compresses a chunk whole, and a chunk holds every channel's messages of its
second. So "camera apart" is measured as two writers, the camera's messages through one and
the rest through the other, as a log whose camera chunks were left uncompressed would be.
Each figure is the best of `--repeat` runs of process CPU time, chunks closed every second
of log time as the recorder closes them.

.venv/bin/python bench/bench_compression.py [--seconds 20] [--repeat 3]
"""

from __future__ import annotations

import argparse
import io
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from mcap.reader import make_reader
from mcap.writer import CompressionType, Writer

from ommdb_collect.log.writer import CHUNK_SIZE

CAMERA = "/camera/image"
RIGS = {"light": "fake", "real-weight": "rigs/fake-real-weight.toml"}


def record(rig: str, seconds: float, data: Path) -> Path:
    subprocess.run(
        [sys.executable, "-m", "ommdb_collect", "run", "--rig", rig, "--speed", "sim", "--yes",
         "--condition", "breathing-lap", "--cadence", "4444", "--participant", "900",
         "--data", str(data), "--duration", str(seconds)],
        check=True, capture_output=True,
    )  # fmt: skip
    return data / "raw" / "900" / "900_breathing-lap_4444.mcap"


def messages(path: Path) -> list[tuple[str, int, int, int, bytes]]:
    with path.open("rb") as f:
        return [
            (c.topic, m.log_time, m.publish_time, m.sequence, m.data)
            for _, c, m in make_reader(f).iter_messages(log_time_order=True)
        ]


def write(msgs, compression: CompressionType) -> tuple[float, int]:
    """CPU seconds and bytes of a log of `msgs`, a chunk closed every second of log time."""
    sink = io.BytesIO()
    start = time.process_time()
    writer = Writer(sink, chunk_size=CHUNK_SIZE, compression=compression)
    writer.start(profile="ommdb", library="bench")
    channels: dict[str, int] = {}
    second = None
    for topic, log_ns, publish_ns, sequence, data in msgs:
        if topic not in channels:
            channels[topic] = writer.register_channel(topic, "protobuf", 0)
        if second is not None and log_ns // 1_000_000_000 != second:
            writer.flush()
        second = log_ns // 1_000_000_000
        writer.add_message(channels[topic], log_ns, data, publish_ns, sequence)
    writer.finish()
    return time.process_time() - start, len(sink.getvalue())


def best(msgs, compression, repeat: int) -> tuple[float, int]:
    runs = [write(msgs, compression) for _ in range(repeat)]
    return min(r[0] for r in runs), runs[0][1]


def table(name: str, msgs: list, seconds: float, repeat: int) -> None:
    camera = [m for m in msgs if m[0] == CAMERA]
    rest = [m for m in msgs if m[0] != CAMERA]
    frames = sum(len(m[4]) for m in camera)
    print(f"\n{name}: {len(camera)} frames, {frames / len(camera) / 1000:.1f} KB on average, "
          f"{sum(len(m[4]) for m in rest) / 1000:.0f} KB of other messages")  # fmt: skip
    base_cpu, base_size = best(msgs, CompressionType.NONE, repeat)
    rows = {"none": (base_cpu, base_size)}
    for label, kind in (("zstd", CompressionType.ZSTD), ("lz4", CompressionType.LZ4)):
        rows[label] = best(msgs, kind, repeat)
    cam_cpu, cam_size = best(camera, CompressionType.NONE, repeat)
    rest_cpu, rest_size = best(rest, CompressionType.ZSTD, repeat)
    rows["camera none, rest zstd"] = (cam_cpu + rest_cpu, cam_size + rest_size)
    print(f"{'chunks':<24} {'CPU ms/s':>9} {'% core':>7} {'MB':>8} {'size vs none':>13}")
    for label, (cpu, size) in rows.items():
        per_s = cpu / seconds
        print(f"{label:<24} {per_s * 1e3:9.1f} {per_s:7.1%} {size / 1e6:8.2f} "
              f"{size / base_size:13.3f}")  # fmt: skip


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--seconds", type=float, default=20)
    parser.add_argument("--repeat", type=int, default=3)
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for name, rig in RIGS.items():
            log = record(rig, args.seconds, Path(tmp) / name)
            msgs = messages(log)
            span = (msgs[-1][1] - msgs[0][1]) / 1e9
            table(name, msgs, span, args.repeat)


if __name__ == "__main__":
    main()
