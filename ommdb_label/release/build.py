"""`label build`: the public release from the logs, the labels and the operator's inputs.

Sessions without labels, incomplete sessions, sessions whose hosts' clocks were not
synchronised and participants missing from participants.tsv are left out, each with its
reason in the build report. The same inputs give the same bytes: files are written in a
fixed order with fixed settings and carry no time of building."""

from __future__ import annotations

import hashlib
import io
import json
import os
import shutil
import tempfile
from concurrent.futures import Executor, ProcessPoolExecutor
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
from threadpoolctl import threadpool_limits

from ommdb_collect.log.alignment import (
    BOUND_MS,
    MIN_PEAK_R,
    PAIRS,
    Lag,
    places_camera,
    session_lags,
)
from ommdb_collect.log.errors import LogError, MissingStreamError, UnsynchronisedClockError
from ommdb_collect.log.layout import SessionId, list_sessions
from ommdb_collect.log.participants import read_participants
from ommdb_collect.log.private_files import READ_ONLY_MODE, create_private, private_tree
from ommdb_collect.log.session import load_session
from ommdb_collect.log.vocabulary import EXTENSION_CONDITIONS
from ommdb_label.agreement import session_agreement
from ommdb_label.errors import InputError, JpegError
from ommdb_label.label_store import AnnotatorLabels, session_labels
from ommdb_label.release import session_cache
from ommdb_label.release.card import BlindInput, card, datasheet, person_blind, statistics
from ommdb_label.release.croissant import croissant
from ommdb_label.release.inputs import ReleaseInfo, read_release_toml
from ommdb_label.release.pseudonyms import age_band, pseudonym
from ommdb_label.release.session_cache import ARRAYS, LINKED, SessionInputs, session_key
from ommdb_label.release.session_table import build_table, grid, phase_codes, video_frames
from ommdb_label.release.splits import SessionRow, condition_folds, participant_folds
from ommdb_label.release.verify import Vouched, verify_release

MIN_ROWS = 100  # 10 s at 10 Hz
STALL_REPORT_S = 1.0  # a stream silent this long is named in the build report
# in each cache key: a session built with other settings or alignment pairs is built again
SETTINGS = {"min_rows": MIN_ROWS, "stall_report_s": STALL_REPORT_S, "alignment": MIN_PEAK_R}


@dataclass
class BuildReport:
    root: Path
    included: list[str] = field(default_factory=list)
    reused: int = 0  # of the included, copied from the cache
    excluded: list[tuple[str, str]] = field(default_factory=list)
    without_video: list[str] = field(default_factory=list)
    stalls: list[str] = field(default_factory=list)  # "session: device 2.3 s", kept in
    misaligned: list[str] = field(default_factory=list)  # "session: camera-belt +102 ms", kept in
    camera_placed: int = 0  # of the included, sessions whose camera a measured pair places
    problems: list[str] = field(default_factory=list)  # what verifying the output found


@dataclass
class _Built:
    """What the main process needs of a session whose files a worker has written."""

    name: str
    participant: str
    condition: str
    cadence: str
    n_rows: int
    annotators: int
    kappa: float | None
    video: bool  # False without consent
    phase3: np.ndarray  # for the card's class shares
    phase4: np.ndarray  # ... and its guesses that read no person: on the cue, cue + lag
    cue_phase: np.ndarray
    motor_mm: np.ndarray  # ... motor slope
    hosts: list[str]  # the recording hosts, for the privacy scan
    stalls: list[str]  # streams silent for over STALL_REPORT_S, "device 2.3 s"
    lags: list[Lag]  # alignment measured from the content
    hashes: dict[str, str]  # the files written, relative to the release root: sha256
    reused: bool = False  # taken from the cache, not built
    entry: str | None = None  # its key in the cache
    verified: bool = False  # taken from an entry that a build's verify has passed

    def kept(self) -> tuple[dict, dict[str, np.ndarray]]:
        """The record and the arrays the session cache keeps."""
        record = {k: v for k, v in self.__dict__.items() if k not in ARRAYS and k not in NOT_KEPT}
        return record, {name: getattr(self, name) for name in ARRAYS}


NOT_KEPT = ("reused", "entry", "verified")  # of this build, not of the session


def _build_or_reuse(
    cache: Path | None,
    data_dir: Path,
    session: SessionId,
    labels: list[AnnotatorLabels],
    key: bytes,
    people: dict,
    staging: Path,
) -> _Built | str:
    """The session from the cache when its inputs are unchanged, else built (and kept)."""
    args = (data_dir, session, labels, key, people, staging)
    if cache is None or not labels or session.participant not in people:
        return _build_session(*args)  # no cache, or left out before reading its logs
    inputs = SessionInputs(data_dir, session, labels, key, people[session.participant], SETTINGS)
    try:
        entry = session_key(cache, inputs)
    except OSError:  # a log it cannot read (a FIFO, no permission): the build says why
        return _build_session(*args)
    hit = session_cache.load(cache, entry, staging)
    if hit is not None:
        return _Built(**hit.record, **hit.arrays, reused=True, entry=entry, verified=hit.verified)
    built = _build_session(*args)
    if isinstance(built, _Built):
        session_cache.store(cache, entry, *built.kept(), staging)
        built.entry = entry
    return built


def parquet_bytes(table: pa.Table) -> bytes:
    """zstd, but for JPEG frames, which it does not shrink (docs/benchmarks.md): compressing
    them cost the build and every reader of the video tier CPU for 2% of its size."""
    leaves = table.flatten().column_names  # Parquet's names for a struct's fields: frame.bytes
    codecs = {name: "none" if name == "frame.bytes" else "zstd" for name in leaves}
    sink = io.BytesIO()
    pq.write_table(table, sink, compression=codecs, use_dictionary=False, write_statistics=False)
    return sink.getvalue()


def write_files(root: Path, files: dict[str, bytes]) -> dict[str, str]:
    """Write each file under `root`; their sha256, hashed from the bytes written."""
    hashes = {}
    for rel, content in sorted(files.items()):
        path = root / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_bytes(content)
        hashes[rel] = hashlib.sha256(content).hexdigest()
    return hashes


def primary_first(labels: list[AnnotatorLabels], preferred: list[str]) -> list[AnnotatorLabels]:
    """The session's annotators with the primary first: the first of release.toml's
    `primary_annotators` who labeled it, else the first by name (docs/dataset-format.md)."""
    rank = {name: i for i, name in enumerate(preferred)}
    return sorted(labels, key=lambda a: (rank.get(a.annotator, len(rank)), a.annotator))


def _build_session(
    data_dir: Path,
    session: SessionId,
    labels: list[AnnotatorLabels],
    key: bytes,
    people: dict,
    staging: Path,
) -> _Built | str:
    """A session's release files, written under `staging` by the worker that built them (so
    no table or frame crosses processes or waits in memory), or the reason it is left out."""
    if session.condition in EXTENSION_CONDITIONS:
        return f"an extension condition ({session.condition}), not one of the study's"
    if not labels:
        return "no labels"
    if session.participant not in people:
        return "participant not in participants.tsv"
    consent = people[session.participant].video_consent
    try:
        loaded = load_session(data_dir, session, frames=True)  # frames for alignment, too
        if not loaded.metadata.completed:
            return f"incomplete ({loaded.metadata.end_reason})"
        grid_ns = grid(loaded)
        if len(grid_ns) == 0:
            return "no overlap between the streams"
        primary = labels[0]  # see primary_first
        table = build_table(loaded, grid_ns, primary.regions, primary.deviance)
        video = video_frames(loaded, grid_ns) if consent else []
    except UnsynchronisedClockError:
        return "clock unsynchronised"
    except MissingStreamError as e:
        return f"missing stream ({e})"
    except LogError as e:
        return f"unreadable log ({e})"
    except JpegError as e:
        return f"unreadable camera frame ({e})"
    lags = session_lags(loaded)  # a frame it cannot decode: the camera's lags not measurable
    if table.num_rows < MIN_ROWS:
        return f"too short ({table.num_rows} rows at 10 Hz)"
    kappa, double = None, None
    if len(labels) > 1:
        kappa = session_agreement(loaded, labels).kappa4
        double = pa.table(
            {
                "t": table.column("t"),
                **{
                    f"annotator_{k + 1}_phase4": pa.array(
                        phase_codes(loaded, grid_ns, [*a.regions, *a.deviance]), type=pa.int8()
                    )
                    for k, a in enumerate(labels[:2])
                },
            }
        )
    pseudo = pseudonym(session.participant, key)
    name = f"{pseudo}_{session.condition}_{session.cadence}" + (
        f"_r{session.take}" if session.take > 1 else ""
    )
    files = {f"data/{name}.parquet": parquet_bytes(table)}
    if double is not None:  # both annotators, by number only: their names stay in the lab
        files[f"labels/{name}.parquet"] = parquet_bytes(double)
    if video:  # the gated tier: one file per session, row i is the data's row i
        files[f"video/{name}.parquet"] = parquet_bytes(video_table(table, video))
    return _Built(
        name,
        pseudo,
        session.condition,
        session.cadence,
        table.num_rows,
        len(labels),
        kappa,
        bool(video),
        table.column("phase3").to_numpy().astype(np.int8),
        table.column("phase4").to_numpy().astype(np.int8),
        table.column("cue_phase").to_numpy().astype(np.int8),
        table.column("motor_mm").to_numpy(),
        loaded.hosts_seen,
        [
            f"{e.event.fields.get('device')} {e.event.fields['duration_s']:.1f} s"
            for e in loaded.events
            if e.event.kind == "stall" and e.event.fields.get("duration_s", 0) > STALL_REPORT_S
        ],
        lags,
        write_files(staging, files),
    )


def build_release(
    data_dir: Path,
    out_dir: Path,
    version: str,
    key: bytes,
    jobs: int = 1,
    fresh_process: bool = False,
    executor: Executor | None = None,
    cache: Path | None = None,
) -> BuildReport:
    """The release, built and verified. Sessions are built in `jobs` worker processes here, or
    by `executor` (a Dask cluster's, say: its workers must see the data and out folders at
    the same paths). A session whose inputs are unchanged since a build with the same `cache`
    is copied from it (`session_cache`). `fresh_process` as `verify_release` takes it."""
    root = out_dir / f"ommdb-{version}"
    _check_out(out_dir, data_dir)
    if root.exists() or report_path(root).exists():
        raise InputError(f"{root} exists; nothing is overwritten, choose a new --version")
    people = read_participants(data_dir / "participants.tsv")
    info = read_release_toml(data_dir / "release.toml")
    labels = session_labels(data_dir)
    preferred = list(info.primary_annotators)
    sessions = list_sessions(data_dir)
    report = BuildReport(root)
    try:
        out_dir.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise InputError(f"--out {out_dir}: cannot make the folder ({e.strerror})") from e
    staging = Path(tempfile.mkdtemp(prefix=f".{root.name}-", dir=out_dir))  # renamed when done
    try:
        work = Work(data_dir, labels, preferred, key, people, staging, jobs, executor, cache)
        built = _sessions(work, sessions, report)
        hashes = {rel: h for b in built for rel, h in b.hashes.items()}
        shared = _shared_files(built, people, key, info, version, report.camera_placed)
        hashes |= write_files(staging, shared)
        hashes |= write_files(staging, {"croissant.json": croissant(info, version, hashes)})
        sums = "".join(f"{hashes[rel]}  {rel}\n" for rel in sorted(hashes))
        (staging / "SHA256SUMS").write_text(sums)
        if (staging / "video").is_dir():  # the gated tier (faces): private until uploaded,
            private_tree(staging / "video", READ_ONLY_MODE)  # and shared with the cache
        staging.chmod(0o777 & ~_umask())  # mkdtemp's 0700, as a plain mkdir would have made it
        staging.rename(root)
    except BaseException:
        shutil.rmtree(staging, ignore_errors=True)
        raise
    # for the maintainer, beside the release: it names sessions by their original ids
    left_out = "".join(f"- {s}: {why}\n" for s, why in report.excluded) or "- none\n"
    no_video = "".join(f"- {s}\n" for s in report.without_video) or "- none\n"
    stalls = "".join(f"- {s}\n" for s in report.stalls) or "- none\n"
    misaligned = "".join(f"- {s}\n" for s in report.misaligned) or "- none\n"
    with create_private(report_path(root)) as f:  # it names sessions by their original ids
        f.write(
            f"# Build report of {root.name}\n\nIncluded: {len(built)} sessions.\n\n"
            f"Left out:\n{left_out}\nVideo left out (no consent):\n{no_video}\n"
            f"Included, with a stream silent for over {STALL_REPORT_S:g} s "
            f"(check them):\n{stalls}\n"
            f"Included, with streams misaligned by over {BOUND_MS:g} ms as their content shows "
            f"(check them):\n{misaligned}\n{camera_placed_line(report)}\n"
        )
    hosts = {host for b in built for host in b.hosts}
    linked = [rel for b in built if b.verified for rel in b.hashes if rel.startswith(LINKED)]
    vouched = Vouched(hashes, frozenset(linked))
    report.problems = verify_release(root, data_dir, hosts, fresh_process, vouched)
    if cache is not None and not report.problems:  # entries whose frames verify has now read
        session_cache.mark_verified(cache, [b.entry for b in built if b.entry and not b.verified])
    return report


@dataclass(frozen=True)
class Work:
    """What every session's build shares, and where it runs."""

    data_dir: Path
    labels: dict
    preferred: list[str]
    key: bytes
    people: dict
    staging: Path
    jobs: int
    executor: Executor | None
    cache: Path | None


def _sessions(work: Work, sessions: list[SessionId], report: BuildReport) -> list[_Built]:
    """Each session built, in this process, in `jobs` workers or by the executor; the report
    told why any is left out."""
    args = [
        (
            work.cache,
            work.data_dir,
            s,
            primary_first(work.labels.get(str(s), []), work.preferred),
            work.key,
            work.people,
            work.staging,
        )
        for s in sessions
    ]
    results = _run(work, args)
    if not any(isinstance(r, _Built) for r in results):
        raise InputError(
            f"{work.data_dir}: no session can be released ({len(sessions)} recorded); record, "
            "label (`label import`) and list participants in participants.tsv first"
        )
    built = []
    for session, result in zip(sessions, results, strict=True):
        if isinstance(result, str):
            report.excluded.append((str(session), result))
        else:
            built.append(result)
            report.included.append(str(session))
            report.reused += result.reused
            if not result.video:
                report.without_video.append(str(session))
            report.stalls += [f"{session}: {s}" for s in result.stalls]
            report.camera_placed += places_camera(result.lags)
            report.misaligned += [
                f"{session}: {g.pair} {g.lag_ms:+.0f} ms (r {g.peak_r:.2f})"
                for g in result.lags
                if g.state() == "flagged"
            ]
    return built


def camera_placed_line(report: BuildReport) -> str:
    included = len(report.included)
    share = report.camera_placed / included if included else 0.0
    return (
        f"The camera's stamps placed by a measured pair: {report.camera_placed} of {included} "
        f"sessions ({share:.0%})."
    )


def _run(work: Work, args: list[tuple]) -> list[_Built | str]:
    """`_build_or_reuse` over `args`: a pure map, each worker writing its session's files."""
    if work.executor is not None and args:
        return list(work.executor.map(_build_or_reuse, *zip(*args, strict=True)))
    if work.jobs <= 1 or len(args) < 2:  # in this process: what a test can watch
        return [_build_or_reuse(*a) for a in args]
    # sessions in worker processes: decoding is CPU work that threads would serialise
    with ProcessPoolExecutor(max_workers=work.jobs, initializer=_single_threaded_blas) as pool:
        return list(pool.map(_build_or_reuse, *zip(*args, strict=True)))


def _check_out(out_dir: Path, data_dir: Path) -> None:
    """The release is public: a folder of its own, outside the private data folder."""
    if out_dir.exists() and not out_dir.is_dir():
        raise InputError(f"--out {out_dir} is a file; pass the folder to write ommdb-<version>/ in")
    out, data = out_dir.resolve(), data_dir.resolve()
    if out == data or data in out.parents:
        raise InputError(
            f"--out {out_dir} is inside the data folder {data_dir}, which is private; build the "
            "public release outside it"
        )


def _single_threaded_blas() -> None:
    """A worker per core: numpy's BLAS threads spin against the other workers (with them,
    --jobs 2 took 10% longer, docs/benchmarks.md)."""
    threadpool_limits(1)


def _umask() -> int:
    mask = os.umask(0)
    os.umask(mask)
    return mask


def report_path(root: Path) -> Path:
    return root.with_name(f"{root.name}.build-report.md")


def _shared_files(
    built: list[_Built],
    people: dict,
    key: bytes,
    info: ReleaseInfo,
    version: str,
    camera_placed: int,
) -> dict[str, bytes]:
    """The release's files beside the sessions' own, all but croissant.json; `camera_placed`
    is the build report's count of sessions whose camera a measured pair places."""
    files: dict[str, bytes] = {}
    files["sessions.parquet"] = parquet_bytes(
        pa.table(
            {
                "session": [b.name for b in built],
                "participant": [b.participant for b in built],
                "condition": [b.condition for b in built],
                "cadence": [b.cadence for b in built],
                "n_rows": pa.array([b.n_rows for b in built], type=pa.int32()),
                "annotators": pa.array([b.annotators for b in built], type=pa.int8()),
                "kappa": pa.array([b.kappa for b in built], type=pa.float64()),
                "video": pa.array([b.video for b in built], type=pa.bool_()),
                **_alignment_columns(built),
            }
        )
    )
    used = sorted({b.participant for b in built})
    by_pseudo = {pseudonym(p.participant, key): p for p in people.values()}
    lines = ["participant\tage_band\tgender"] + [
        f"{p}\t{age_band(by_pseudo[p].age)}\t{by_pseudo[p].gender}" for p in used
    ]
    files["participants.tsv"] = ("\n".join(lines) + "\n").encode()
    rows = [SessionRow(b.name, b.participant, b.condition) for b in built]
    folds = participant_folds(rows, k=min(5, max(1, len(used))))
    files["splits/participant_folds.tsv"] = (
        "participant\tfold\n" + "".join(f"{p}\t{folds[p]}\n" for p in sorted(folds))
    ).encode()
    split = condition_folds(rows)
    files["splits/condition_folds.tsv"] = (
        "session\tcondition\tsplit\n"
        + "".join(
            f"{r.session}\t{r.condition}\t{split[r.session]}\n"
            for r in sorted(rows, key=lambda r: r.session)
        )
    ).encode()
    phase3 = np.concatenate([b.phase3 for b in built] or [[]])
    session_rows = [
        {
            "participant": b.participant,
            "condition": b.condition,
            "cadence": b.cadence,
            "n_rows": b.n_rows,
        }
        for b in built
    ]
    stats = statistics(session_rows, phase3.astype(int))
    stats["person_blind"] = person_blind(
        [BlindInput(b.phase4, b.phase3, b.cue_phase, b.motor_mm, b.condition) for b in built],
        [str(folds[b.participant]) for b in built],
    )
    stats["video_sessions"] = sum(1 for b in built if b.video)
    stats["camera_placed"] = camera_placed
    files["README.md"] = card(info, version, stats).encode()
    files["DATASHEET.md"] = datasheet(info, version, stats).encode()
    files["LICENSE"] = (info.license_text or f"{info.license}\n").encode()
    files["CITATION.cff"] = _citation(info, version).encode()
    files["CHANGES"] = f"{version}: {info.version_note}\n".encode()
    return files


def _alignment_columns(built: list[_Built]) -> dict[str, pa.Array]:
    """Per pair: the lag (ms, positive when the first stream's stamps are late) and the peak r,
    null where the pair does not apply or shows no clear peak; and each session's state."""
    columns: dict[str, pa.Array] = {}
    for pair in PAIRS:
        found = [{g.pair: g for g in b.lags}.get(pair) for b in built]
        key = pair.replace("-", "_")
        columns[f"lag_{key}_ms"] = pa.array(
            [None if g is None or g.lag_ms is None else round(g.lag_ms, 1) for g in found],
            type=pa.float64(),
        )
        columns[f"r_{key}"] = pa.array(
            [None if g is None else round(g.peak_r, 3) for g in found], type=pa.float64()
        )
    states = [{g.state() for g in b.lags} for b in built]
    columns["alignment"] = pa.array(
        ["flagged" if "flagged" in s else "ok" if "ok" in s else "not measurable" for s in states]
    )
    return columns


def video_table(table: pa.Table, frames: list[bytes]) -> pa.Table:
    """`t` and `frame` in the `datasets` Image form ({bytes, path}), which `datasets` and the
    Hugging Face viewer decode to pictures; path stays empty (no file names leave the lab)."""
    frame = pa.array(
        [{"bytes": jpeg, "path": None} for jpeg in frames],
        type=pa.struct([("bytes", pa.binary()), ("path", pa.string())]),
    )
    features = {
        "t": {"dtype": "float64", "_type": "Value"},
        "frame": {"_type": "Image"},
    }
    schema = pa.schema(
        [pa.field("t", pa.float64()), pa.field("frame", frame.type)],
        metadata={"huggingface": json.dumps({"info": {"features": features}})},
    )
    return pa.Table.from_arrays([table.column("t"), frame], schema=schema)


def _citation(info: ReleaseInfo, version: str) -> str:
    authors = "".join(f'  - name: "{a}"\n' for a in info.authors)
    return (
        f'cff-version: 1.2.0\nmessage: "{info.citation}"\ntitle: "{info.title}"\n'
        f'version: "{version}"\nauthors:\n{authors}'
    )
