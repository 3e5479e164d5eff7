"""`label verify`: re-check a release from its files alone (DESIGN.md 8), and, given the data
folder it came from, scan it for anything that names a participant or the lab's machines.

A release folder is a stranger's input: nothing in it is read until `checksums` has found
its bytes to be the ones SHA256SUMS lists, and a file that cannot be read is one line."""

from __future__ import annotations

import getpass
import itertools
import json
import multiprocessing
import re
import socket
import tempfile
from concurrent.futures import Executor, Future, ProcessPoolExecutor
from concurrent.futures.process import BrokenProcessPool
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from ommdb_collect.log.alignment import BOUND_MS, PAIRS
from ommdb_collect.log.participants import read_participants
from ommdb_label.phases import DEVIANT, PHASES3, PHASES4, UNLABELED
from ommdb_label.release.checksums import Checked, check_release, safe_name
from ommdb_label.release.leaks import contact_emails, leaks, participants_problems

PSEUDONYM = re.compile(r"P[0-9a-f]{8}")
ABSOLUTE_PATH = re.compile(r"(?<![\w.])/(?:home|Users|root|tmp|work|mnt|media|var)/[\w.-]+")
PHASE4 = {DEVIANT, UNLABELED, *range(len(PHASES4))}
PHASE3 = {DEVIANT, UNLABELED, *range(len(PHASES3))}


@dataclass(frozen=True)
class Vouched:
    """What `label build` vouches for in the release it has just written, so that its own
    verify does not read again what it read or made (docs/decisions.md, round 23):
    `digests` of the bytes it wrote, hashed as written, and of the video files it linked from
    its cache, unchanged in size and time and still read-only; and those linked files by
    name whose cache entries a build's verify has passed with (their `verified` mark), so
    their frames were walked then. `label verify` vouches for nothing."""

    digests: dict[str, str] = field(default_factory=dict)
    cached_video: frozenset[str] = frozenset()


@dataclass
class Files:
    """The release's trusted files, read on demand; a file that does not parse is a problem."""

    root: Path
    checked: Checked
    vouched: Vouched = field(default_factory=Vouched)
    problems: list[str] = field(default_factory=list)

    def names(self, folder: str, suffix: str, trusted: bool = True) -> dict[str, str]:
        """stem: name, of the (trusted) files directly in `folder` ending in `suffix`."""
        return {
            rel[len(folder) + 1 : -len(suffix)]: rel
            for rel in sorted(self.checked.trusted if trusted else self.checked.present)
            if rel.startswith(f"{folder}/") and rel.endswith(suffix) and rel.count("/") == 1
        }

    def table(self, rel: str, columns: list[str] | None = None) -> pa.Table | None:
        if rel not in self.checked.trusted:
            return None
        try:
            return pq.read_table(self.root / rel, columns=columns)
        except (pa.ArrowException, OSError, ValueError) as e:
            self.problems.append(f"{rel}: not a readable Parquet file ({type(e).__name__})")
            return None

    def text(self, rel: str) -> str | None:
        if rel not in self.checked.trusted:
            return None
        try:
            return (self.root / rel).read_bytes().decode("utf-8")
        except OSError as e:
            self.problems.append(f"{rel}: cannot read ({e.strerror})")
        except UnicodeDecodeError:
            self.problems.append(f"{rel}: not UTF-8 text")
        return None

    def schema(self, rel: str) -> pa.Schema | None:
        if rel not in self.checked.trusted:
            return None
        try:
            return pq.read_schema(self.root / rel)
        except (pa.ArrowException, OSError, ValueError) as e:
            self.problems.append(f"{rel}: not a readable Parquet file ({type(e).__name__})")
            return None


def verify_release(
    root: Path,
    data_dir: Path | None = None,
    recording_hosts: set[str] | None = None,
    fresh_process: bool = False,
    vouched: Vouched | None = None,
) -> list[str]:
    """Every problem found, as lines naming the file; empty when the release is sound.
    `recording_hosts` (the builder knows them) saves reading every log's metadata again.
    `fresh_process` (the command line's): mlcroissant is not imported yet, so its check runs
    in a process of its own beside the rest (`_beside`). `vouched`: the build's own."""
    vouched = vouched or Vouched()
    checked = check_release(root, vouched.digests)
    if not checked.sound:
        return checked.problems
    with _beside(fresh_process and checked.whole) as beside:
        return _content(Files(root, checked, vouched), data_dir, recording_hosts, beside)


def _content(
    files: Files, data_dir: Path | None, hosts: set[str] | None, beside: Executor
) -> list[str]:
    """The checks of the files' content, once the folder is trusted."""
    problems = list(files.checked.problems)
    sessions = _sessions(files)
    for row in sessions:
        problems += _guarded(f"data/{row['session']}.parquet", _session_file, files, row)
    if set(files.names("data", ".parquet", trusted=False)) != {r["session"] for r in sessions}:
        problems.append("sessions.parquet: does not list exactly the files in data/")
    problems += _guarded(
        "splits/participant_folds.tsv", _folds, files, {r["participant"] for r in sessions}
    )
    problems += _card_counts(files, sessions)
    problems += _alignment(sessions)
    problems += _guarded("video/", _video, files, sessions)
    if data_dir is not None:
        problems += _consent(sessions, data_dir)
    names = _croissant_names(files) + _card_names(files)
    problems += names
    if files.checked.whole and not files.problems and not names:  # these read the folder whole
        rows = sum(r["n_rows"] for r in sessions)
        croissant = beside.submit(_croissant, files.root, rows, len(sessions))
        video_rows = sum(r["n_rows"] for r in sessions if r.get("video"))
        problems += _hugging_face(files.root, rows, video_rows)
        problems += _result(croissant, "croissant.json")
    problems += _privacy(files, data_dir, hosts)
    return problems + files.problems


# What a trusted file of the wrong shape raises from numpy and pyarrow: a line, not a crash
CONTENT_ERRORS = (TypeError, ValueError, KeyError, IndexError, AttributeError, pa.ArrowException)


def _guarded(rel: str, check, *args) -> list[str]:
    """A content check whose file holds values of a shape the release never has (a string
    time, a list of phases): one line naming the file, where numpy would raise."""
    try:
        return check(*args)
    except CONTENT_ERRORS as e:
        return [f"{rel}: values of an unexpected type ({type(e).__name__})"]


SESSION_COLUMNS = {"session": str, "participant": str, "n_rows": int}


def _sessions(files: Files) -> list[dict]:
    """sessions.parquet's rows; none when it is missing, untrusted or a column has values of
    another type than the build writes."""
    table = files.table("sessions.parquet")
    if table is None:
        return []
    rows = table.to_pylist()
    for column, kind in SESSION_COLUMNS.items():
        if column not in table.column_names or not all(_is(r[column], kind) for r in rows):
            files.problems.append(f"sessions.parquet: no {kind.__name__} column {column}")
            return []
    for column in table.column_names:
        kind = float if column.startswith(("lag_", "r_", "kappa")) else None
        kind = bool if column == "video" else kind
        if kind and not all(r[column] is None or _is(r[column], kind) for r in rows):
            files.problems.append(f"sessions.parquet: column {column} is not {kind.__name__}")
            return []
    return rows


def _is(value: object, kind: type) -> bool:
    """`value` is of `kind`; an int counts as a float, a bool as neither."""
    if kind is bool:
        return isinstance(value, bool)
    kinds = (int, float) if kind is float else (kind,)
    return isinstance(value, kinds) and not isinstance(value, bool)


def _result(future: Future, rel: str) -> list[str]:
    """A check's lines from its process; a process that died is one line too."""
    try:
        return future.result()
    except BrokenProcessPool as e:
        return [f"{rel}: its check's process died ({type(e).__name__}); run verify again"]


class _Here(Executor):
    """Runs what is submitted at once, in this process."""

    def submit(self, fn, /, *args, **kwargs) -> Future:
        done: Future = Future()
        done.set_result(fn(*args, **kwargs))
        return done


def _import_mlcroissant() -> None:
    import mlcroissant  # noqa: F401


@contextmanager
def _beside(in_a_process: bool):
    """Where the Croissant check runs. In a process of its own when `in_a_process`: a fresh
    `label verify` pays over a second to import mlcroissant and another to import `datasets`,
    so the process is started, and imports mlcroissant, while this one checks the rest. A
    long-lived caller (a test, a notebook) has imported it already, or will again: there it
    runs here."""
    if not in_a_process:
        yield _Here()
        return
    context = multiprocessing.get_context("spawn")  # no fork of a process with threads
    with ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
        pool.submit(_import_mlcroissant)
        yield pool


NAME_KEYS = ("contentUrl", "includes", "excludes")  # Croissant's file names and patterns


def _croissant_names(files: Files) -> list[str]:
    """Every file croissant.json names is a plain relative name inside the release, so
    mlcroissant, which opens them, opens nothing else (and fetches no URL)."""
    text = files.text("croissant.json")
    if text is None:
        return []
    try:
        distribution = json.loads(text).get("distribution", [])
        names = [d[k] for d in distribution for k in NAME_KEYS if k in d]
    except (ValueError, AttributeError, TypeError):
        return ["croissant.json: not a JSON-LD document with a distribution list"]
    return _unsafe("croissant.json", names)


def _card_names(files: Files) -> list[str]:
    """Every `data_files` pattern of the card's configs is a plain relative name inside the
    release, so `datasets`, which opens them, opens nothing else."""
    import yaml

    text = files.text("README.md")
    if text is None:
        return []
    try:
        header = yaml.safe_load(text.split("---")[1]) if text.startswith("---") else {}
        configs = (header or {}).get("configs", [])
        names = [n for c in configs for n in _strings(c.get("data_files"))]
    except (yaml.YAMLError, AttributeError, TypeError, IndexError):
        return []  # the card's YAML is checked by `_hugging_face`, which reports it
    return _unsafe("README.md", names)


def _strings(value: object) -> list[object]:
    """The file patterns in a `data_files` value: a string, a list, or dicts with `path`."""
    if isinstance(value, list):
        return [s for v in value for s in _strings(v)]
    if isinstance(value, dict):
        return _strings(value.get("path"))
    return [value]


def _unsafe(rel: str, names: list[object]) -> list[str]:
    return [
        f"{rel}: {str(n)[:100]!r} is not a plain relative name inside the release"
        for n in names
        if not isinstance(n, str) or not safe_name(n)
    ]


# mlcroissant yields about 2,000 sample records a second (a pandas row apply per record), so
# a 280-session release (266,000 rows) would take over 2 minutes to count, and a 3-session
# one 1.3 s of a verify that should take a few. Up to 1,000 rows every record is loaded and
# counted; past it the first 300 are loaded (their fields and types checked by loading), and
# the row counts come from the Parquet files (`_session_file`).
CROISSANT_FULL_ROWS = 1_000
CROISSANT_SAMPLED = 300


def _croissant(root: Path, rows: int, sessions: int) -> list[str]:
    """Croissant must validate *and* load: validation alone misses wrong hashes and columns."""
    import mlcroissant as mlc

    path = root / "croissant.json"
    if not path.exists():
        return ["croissant.json: missing"]
    full = rows <= CROISSANT_FULL_ROWS
    try:
        dataset = mlc.Dataset(jsonld=str(path))
        loaded = {
            "sessions": sum(1 for _ in dataset.records(record_set="sessions")),
            "samples": sum(
                1
                for _ in itertools.islice(
                    dataset.records(record_set="samples"), None if full else CROISSANT_SAMPLED
                )
            ),
        }
    except Exception as e:  # mlcroissant raises its own and pandas' errors alike
        return [f"croissant.json: does not validate or load ({type(e).__name__}: {str(e)[:300]})"]
    problems = []
    if loaded["sessions"] != sessions:
        problems.append(
            f"croissant.json: sessions loads {loaded['sessions']} records, want {sessions}"
        )
    want = rows if full else min(rows, CROISSANT_SAMPLED)
    if loaded["samples"] != want:
        problems.append(f"croissant.json: samples loads {loaded['samples']} records, want {want}")
    return problems


# Up to this many video rows the `video` config is loaded whole (at 40 KB a frame, 200 MB to
# copy into the check's cache, 0.2 s for a 3-session release); past it, streamed for its first
# frame, which costs 1.5 s of set-up in a fresh process but copies nothing.
VIDEO_FULL_ROWS = 5_000


def _hugging_face(root: Path, rows: int, video_rows: int) -> list[str]:
    """Every config in the card's YAML loads offline with `datasets` (cache in a temp dir):
    `samples` whole, with its row count; `video` whole with its row count when small, else
    streamed; either way its first frame decoded to a picture (its rows are checked against
    the data files by `_video`)."""
    import os

    os.environ["HF_DATASETS_OFFLINE"] = "1"
    os.environ["HF_HUB_OFFLINE"] = "1"
    os.environ.setdefault("USE_TORCH", "0")  # streaming imports torch (2 s, 177 MB) otherwise
    import datasets

    datasets.disable_progress_bars()  # verify's own output stays its own
    datasets.logging.set_verbosity_error()

    try:
        configs = datasets.get_dataset_config_names(str(root))
    except Exception as e:  # datasets raises its own errors for a folder it cannot read
        return [f"README.md: the card's configs cannot be read ({type(e).__name__}: {e})"]
    want = {"samples": rows, "video": video_rows}
    problems = []
    with tempfile.TemporaryDirectory() as cache:
        for config in configs:
            streamed = config == "video" and video_rows > VIDEO_FULL_ROWS
            try:
                loaded = datasets.load_dataset(
                    str(root), config, split="train", cache_dir=cache, streaming=streamed
                )
                first = next(iter(loaded), None) if config == "video" else None
            except Exception as e:
                problems.append(
                    f"README.md: config {config} does not load ({type(e).__name__}: {e})"
                )
                continue
            if config == "video" and video_rows and not hasattr((first or {}).get("frame"), "size"):
                problems.append("README.md: config video does not decode frames to images")
            if not streamed and loaded.num_rows != want.get(config, rows):
                problems.append(
                    f"README.md: config {config} loads {loaded.num_rows} rows, "
                    f"want {want.get(config, rows)}"
                )
    return problems


def _session_file(files: Files, row: dict) -> list[str]:
    rel = f"data/{row['session']}.parquet"
    problems = []
    if not PSEUDONYM.fullmatch(row["participant"]):
        problems.append(f"sessions.parquet: participant {row['participant']!r} is not a pseudonym")
    if not safe_name(rel) or rel not in files.checked.trusted:
        if rel not in files.checked.present:
            problems.append(f"{rel[5:][:100]}: listed in sessions.parquet but missing")
        return problems
    table = files.table(rel)
    if table is None:
        return problems
    for column, numeric in (("t", pa.types.is_floating), ("phase4", pa.types.is_integer)):
        if column not in table.column_names or not numeric(table.schema.field(column).type):
            return [*problems, f"{rel}: no column {column} of the release's type"]
    if "phase3" not in table.column_names or not pa.types.is_integer(
        table.schema.field("phase3").type
    ):
        return [*problems, f"{rel}: no column phase3 of the release's type"]
    t = table.column("t").to_numpy()
    if table.num_rows != row["n_rows"]:
        problems.append(f"{rel[5:]}: {table.num_rows} rows, sessions.parquet says {row['n_rows']}")
    if len(t) > 1 and not np.allclose(np.diff(t), 0.1, atol=1e-3):
        problems.append(f"{rel[5:]}: time is not a monotonic 10 Hz grid")
    if not set(table.column("phase4").to_numpy()) <= PHASE4:
        problems.append(f"{rel[5:]}: phase4 values outside {sorted(PHASE4)}")
    if not set(table.column("phase3").to_numpy()) <= PHASE3:
        problems.append(f"{rel[5:]}: phase3 values outside {sorted(PHASE3)}")
    return problems


def _alignment(sessions: list[dict], bound_ms: float = BOUND_MS) -> list[str]:
    """A release whose streams are misaligned as a rule, not in a session or two: the median
    of the measurable lags of a pair beyond the bound. Sessions without a clear peak do not
    count either way."""
    problems = []
    for pair in PAIRS:
        column = f"lag_{pair.replace('-', '_')}_ms"
        lags = [r[column] for r in sessions if r.get(column) is not None]
        if lags and abs(float(np.median(lags))) > bound_ms:
            problems.append(
                f"sessions.parquet: the median {pair} lag is {np.median(lags):+.0f} ms over "
                f"{len(lags)} sessions, beyond {bound_ms:g} ms: a stream's timestamps are off"
            )
    return problems


def _card_counts(files: Files, sessions: list[dict]) -> list[str]:
    card = files.text("README.md") or ""
    m = re.search(r"(\d+) sessions? of (\d+) participants?, (\d+) rows", card)
    want = (
        len(sessions),
        len({s["participant"] for s in sessions}),
        sum(s["n_rows"] for s in sessions),
    )
    if m is None or tuple(int(g) for g in m.groups()) != want:
        return [
            f"README.md: the card's counts do not match the files ({want[0]} sessions, "
            f"{want[1]} participants, {want[2]} rows)"
        ]
    return []


def _video(files: Files, sessions: list[dict]) -> list[str]:
    """One video/<session>.parquet for each session flagged `video`, row for row with its
    data file, every frame a JPEG with no metadata segment left (but the frames of the files
    the build vouches for, `Vouched.cached_video`)."""
    problems = []
    flagged = {r["session"]: r for r in sessions if r.get("video")}
    videos = files.names("video", ".parquet")
    for name in sorted(set(videos) - set(flagged)):
        problems.append(f"video/{name}.parquet: video of a session without consent or not listed")
    for name in sorted(set(flagged) - set(videos)):
        if f"video/{name}.parquet" not in files.checked.present:
            problems.append(f"video/{name}.parquet: missing for a session flagged video")
    for name in sorted(set(videos) & set(flagged)):
        walk = videos[name] not in files.vouched.cached_video
        table = files.table(videos[name], columns=None if walk else ["t"])
        data = files.table(f"data/{name}.parquet", columns=["t"])
        wanted = {"t", "frame"} if walk else {"t"}
        if table is None or data is None or not wanted <= set(table.column_names):
            continue
        if table.num_rows != flagged[name]["n_rows"] or not table.column("t").equals(data["t"]):
            problems.append(f"video/{name}.parquet: rows do not match data/{name}.parquet")
        dirty = _first_dirty_frame(table.column("frame")) if walk else None
        if dirty is not None:
            problems.append(f"video/{name}.parquet: frame {dirty} carries metadata (EXIF, a path)")
    return problems


def _first_dirty_frame(column: pa.ChunkedArray) -> int | None:
    """The first frame that is not a JPEG free of metadata with an empty path, or None. The
    frames are read in place from Arrow's buffers, chunk by chunk; one header is walked per
    distinct header (`clean_header`), so 190,800 frames cost a comparison each, not a walk
    and a copy each."""
    seen, known = 0, None
    for chunk in column.chunks:
        found, known = _dirty_in_chunk(chunk, known)
        if found is not None:
            return seen + found
        seen += len(chunk)
    return None


def _dirty_in_chunk(frames: pa.Array, known: bytes | None) -> tuple[int | None, bytes | None]:
    from ommdb_label.errors import JpegError
    from ommdb_label.release.video import clean_header

    if not pa.types.is_struct(frames.type) or {"bytes", "path"} - {f.name for f in frames.type}:
        return 0, known
    fields = dict(zip([f.name for f in frames.type], frames.flatten(), strict=True))
    jpegs, paths = fields["bytes"], fields["path"]  # flatten: the struct's offset and nulls
    wide = pa.types.is_large_binary(jpegs.type)
    text = pa.types.is_string(paths.type) or pa.types.is_large_string(paths.type)
    if not (wide or pa.types.is_binary(jpegs.type)) or not (text or pa.types.is_null(paths.type)):
        return 0, known
    if jpegs.null_count:
        return int(pc.index(jpegs.is_null(), True).as_py()), known
    if text:
        named = pc.fill_null(pc.not_equal(paths, ""), False)
        if pc.any(named).as_py():
            return int(pc.index(named, True).as_py()), known
    count = len(jpegs)
    kind = np.dtype(np.int64 if wide else np.int32)
    offsets = np.frombuffer(jpegs.buffers()[1], kind, count + 1, jpegs.offset * kind.itemsize)
    data = memoryview(jpegs.buffers()[2] or b"").cast("B")  # Arrow's buffers view as signed
    for i in range(count):
        jpeg = data[offsets[i] : offsets[i + 1]]
        if known is not None and jpeg[: len(known)] == known:
            continue
        try:
            known = clean_header(bytes(jpeg))
        except JpegError:
            known = None
        if known is None:
            return i, None
    return None, known


def _consent(sessions: list[dict], data_dir: Path) -> list[str]:
    """With the data folder and the pseudonym key: video only for participants who consented."""
    import os

    from ommdb_label.release.inputs import KEY_ENV
    from ommdb_label.release.pseudonyms import pseudonym

    people = data_dir / "participants.tsv"
    key = os.environ.get(KEY_ENV, "")
    if not people.exists() or not key:
        return []
    consent = {
        pseudonym(p, key.encode()): v.video_consent for p, v in read_participants(people).items()
    }
    return [
        f"video/{r['session']}.parquet: participant {r['participant']} gave no video consent"
        for r in sessions
        if r.get("video") and not consent.get(r["participant"], False)
    ]


def _folds(files: Files, participants: set[str]) -> list[str]:
    rel = "splits/participant_folds.tsv"
    if rel not in files.checked.present:
        return [f"{rel}: missing"]
    text = files.text(rel)
    if text is None:
        return []
    people = [line.split("\t")[0] for line in text.splitlines()[1:]]
    problems = []
    if len(people) != len(set(people)):
        problems.append("splits/participant_folds.tsv: a participant is in more than one fold")
    if set(people) != participants:
        problems.append("splits/participant_folds.tsv: folds do not cover exactly the participants")
    return problems


VOCABULARY_COLUMNS = {"condition", "cadence", "alignment"}  # values the toolkit itself writes


def _texts(files: Files, rel: str) -> tuple[list[str], list[str]]:
    """What a person could read in a file: (free text, the toolkit's own words). For a Parquet
    file, string values and key-value metadata are free text; column names and the values of
    the vocabulary columns are the toolkit's own. Any other file is free text."""
    if not rel.endswith(".parquet"):
        try:
            return [(files.root / rel).read_bytes().decode("utf-8", errors="replace")], []
        except OSError:
            return [], []  # named by the check that read it first
    schema = files.schema(rel)  # frames are pixels: `_video` checks them for metadata
    strings = [f.name for f in schema or () if pa.types.is_string(f.type)]
    table = files.table(rel, columns=strings) if schema is not None else None
    if table is None:
        return [], []
    free, own = [], list(schema.names)
    for name in strings:
        values = [v for v in table.column(name).to_pylist() if v]
        (own if name in VOCABULARY_COLUMNS else free).extend(values)
    meta = schema.metadata or {}
    free += [b.decode("utf-8", errors="replace") for kv in meta.items() for b in kv]
    return free, own


def _recording_hosts(data_dir: Path) -> set[str]:
    """The host names the logs under DATA/raw were recorded on (their metadata only)."""
    from ommdb_collect.log.errors import LogError
    from ommdb_collect.log.reader import SessionLog

    hosts = set()
    for path in (data_dir / "raw").glob("*/*.mcap"):
        try:
            with SessionLog(path) as log:
                meta = log.metadata
        except LogError:
            continue
        if meta is not None:
            hosts.add(meta.host)
    return hosts


def _reads_as_word(participant_id: str) -> bool:
    """A number, or one or two letters: an id that ordinary text holds as a count or word."""
    return participant_id.isdigit() or (len(participant_id) <= 2 and participant_id.isalpha())


def _needle(needle: str, is_id: bool = True) -> re.Pattern[str]:
    """A whole-word match. A numeric id (most participant ids) also reads as a count in the
    card ("502 rows"), and a one- or two-character id as a word ("A", "7"), so such an id is
    matched only where it reads as one: a whole value, before `_` (a session id), or after
    "participant"."""
    word = re.escape(needle)
    if not is_id or not _reads_as_word(needle):
        return re.compile(rf"(?<![A-Za-z0-9]){word}(?![A-Za-z0-9])")
    return re.compile(
        rf"^{word}$|(?<![A-Za-z0-9]){word}_|participant\W{{0,3}}{word}(?![A-Za-z0-9])",
        re.IGNORECASE,
    )


def _privacy(files: Files, data_dir: Path | None, hosts: set[str] | None) -> list[str]:
    """No original participant id, host name, user name, absolute path, e-mail address (but
    the card's contact) or phone number, anywhere; participants.tsv holds only its vocabulary."""
    patterns, short = _needles(data_dir, hosts)
    allowed = contact_emails(files.text("README.md") or "")
    problems = participants_problems(files.text("participants.tsv") or "")
    for rel in sorted(files.checked.trusted):
        free, own = _texts(files, rel)
        texts = [rel, *free]
        for what, pattern in patterns.items():
            searched = texts if what in short else [*texts, *own]
            if any(pattern.search(t) for t in searched):
                problems.append(f"{rel}: contains {what}")
        if any(ABSOLUTE_PATH.search(t) for t in texts):
            problems.append(f"{rel}: contains an absolute path")
        found = {what for t in texts for what in leaks(t, allowed)}
        problems += [f"{rel}: contains {what}" for what in sorted(found)]
    return problems


def _needles(
    data_dir: Path | None, hosts: set[str] | None
) -> tuple[dict[str, re.Pattern[str]], set[str]]:
    """What to search for (what it is: its pattern), and which of them are short ids that the
    toolkit's own words may hold ("7", "ok", "r"), so are searched for in free text only."""
    needles = {socket.gethostname(): "the host name", getpass.getuser(): "the user name"}
    if data_dir is not None and (data_dir / "participants.tsv").exists():
        for pid in read_participants(data_dir / "participants.tsv"):
            needles[pid] = f"the original participant id {pid}"
    if hosts is None and data_dir is not None:  # the recording hosts, from the logs themselves
        hosts = _recording_hosts(data_dir)
    for host in hosts or ():
        needles.setdefault(host, f"the recording host name {host}")
    ids = {n for n, what in needles.items() if what.startswith("the original participant id")}
    # a one-letter host or user name would match every "a"; an id is matched only as an id
    patterns = {what: _needle(n, n in ids) for n, what in needles.items() if n in ids or len(n) > 1}
    short = {what for n, what in needles.items() if n in ids and _reads_as_word(n)}
    return patterns, short
