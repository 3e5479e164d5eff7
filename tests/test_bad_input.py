"""The bad-input matrix: every command against bad input gives one line on stderr naming the
input, the documented exit code (1 the work failed, 2 usage), no traceback, and leaves every
file under the data folder as it was (DESIGN.md 9, 10)."""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import sys
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from tests import cli_process
from tests.conftest import record_fake

SESSION = "101_breathing-table_323"
TOML = """title = "t"
version_note = "n"
authors = ["A"]
license = "CC-BY-4.0"
ethics_approval = "IRB 1"
citation = "cite"
contact = "c@example.org"
"""


@dataclass(frozen=True)
class Case:
    name: str
    tool: str  # collect or label
    args: tuple[str, ...]  # {data}, {log}, {tmp} are filled in
    code: int
    says: str  # the one line contains this
    prepare: Callable[[Path, Path], None] = lambda _data, _tmp: None
    env: dict[str, str] = field(default_factory=dict)
    hides: str = ""  # nowhere in the output


def _log(data: Path) -> Path:
    return data / "raw" / "101" / f"{SESSION}.mcap"


def truncated_at(share: float) -> Callable[[Path, Path], None]:
    def cut(data: Path, tmp: Path) -> None:
        whole = _log(data).read_bytes()
        (tmp / "cut.mcap").write_bytes(whole[: int(len(whole) * share)])

    return cut


def write(rel: str, text: str) -> Callable[[Path, Path], None]:
    def make(data: Path, tmp: Path) -> None:
        path = (tmp / rel[4:]) if rel.startswith("tmp/") else data / rel
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(text)

    return make


def write_bytes(rel: str, blob: bytes) -> Callable[[Path, Path], None]:
    def make(data: Path, tmp: Path) -> None:
        (data / rel).write_bytes(blob)

    return make


def fifo(name: str) -> Callable[[Path, Path], None]:
    return lambda _data, tmp: os.mkfifo(tmp / name)


def people(row: str) -> Callable[[Path, Path], None]:
    return write("participants.tsv", f"participant\tage\tgender\tvideo_consent\n{row}\n")


def export_of(result: list, session: str = SESSION) -> Callable[[Path, Path], None]:
    task = {
        "id": 1,
        "data": {"session": session},
        "annotations": [{"completed_by": 1, "result": result}],
    }
    return write("tmp/x.json", json.dumps([task]))


def region(start: object, end: object) -> dict:
    value = {"start": start, "end": end, "timeserieslabels": ["Inhale"]}
    return {"id": "r1", "type": "timeserieslabels", "value": value}


def flipped(data: Path, tmp: Path) -> None:
    blob = bytearray(_log(data).read_bytes())
    blob[len(blob) // 3] ^= 0xFF
    (tmp / "flipped.mcap").write_bytes(bytes(blob))


RUN = ("run", "--rig", "fake", "--yes", "--data", "{data}")
GOOD_RUN = ("--condition", "breathing-lap", "--cadence", "4444", "--participant", "101")
KEY = {"OMMDB_PSEUDONYM_KEY": "k" * 40}
BUILD = ("build", "--data", "{data}", "--out", "{tmp}/out", "--version", "1.0.0")

CASES = [
    # collect run: options
    Case(
        "run bad condition",
        "collect",
        (*RUN, "--condition", "nap", "--cadence", "4444", "--participant", "101"),
        2,
        "unknown condition 'nap'",
    ),
    Case(
        "run bad cadence",
        "collect",
        (*RUN, "--condition", "breathing-lap", "--cadence", "999", "--participant", "101"),
        2,
        "unknown cadence '999'",
    ),
    Case(
        "run bad participant",
        "collect",
        (*RUN, "--condition", "breathing-lap", "--cadence", "4444", "--participant", "a_b"),
        2,
        "malformed participant id 'a_b'",
    ),
    Case("run zero duration", "collect", (*RUN, *GOOD_RUN, "--duration", "0"), 2, "--duration"),
    Case("run nan duration", "collect", (*RUN, *GOOD_RUN, "--duration", "nan"), 2, "--duration"),
    Case("run huge duration", "collect", (*RUN, *GOOD_RUN, "--duration", "1e9"), 2, "--duration"),
    Case("run negative speed", "collect", (*RUN, *GOOD_RUN, "--speed", "-1"), 2, "--speed"),
    Case(
        "run zero brief hold", "collect", (*RUN, *GOOD_RUN, "--brief-hold", "0"), 2, "--brief-hold"
    ),
    Case(
        "run zero offset bound",
        "collect",
        (*RUN, *GOOD_RUN, "--max-offset-ms", "0"),
        2,
        "--max-offset-ms",
    ),
    Case(
        "run missing rig profile",
        "collect",
        ("run", "--rig", "{tmp}/none.toml", "--yes", "--data", "{data}", *GOOD_RUN),
        2,
        "none.toml: cannot read the rig profile",
    ),
    Case(
        "run malformed rig profile",
        "collect",
        ("run", "--rig", "{tmp}/bad.toml", "--yes", "--data", "{data}", *GOOD_RUN),
        2,
        "bad.toml: not valid TOML",
        write("tmp/bad.toml", "[imu\n"),
    ),
    Case(
        "run rig profile bad value",
        "collect",
        ("run", "--rig", "{tmp}/bad.toml", "--yes", "--data", "{data}", *GOOD_RUN),
        2,
        "[motor] baud = 'fast'",
        write("tmp/bad.toml", "[motor]\nbaud = 'fast'\n"),
    ),
    Case(
        "run fake profile bad stall",
        "collect",
        ("run", "--rig", "{tmp}/bad.toml", "--yes", "--data", "{data}", *GOOD_RUN),
        2,
        "camera_stall_s = [3]",
        write("tmp/bad.toml", "[fake]\ncamera_stall_s = [3]\n"),
    ),
    Case(
        "run fake profile follows_cue out of range",
        "collect",
        ("run", "--rig", "{tmp}/bad.toml", "--yes", "--data", "{data}", *GOOD_RUN),
        2,
        "[fake] follows_cue = 1.5: want a number from 0 to 1",
        write("tmp/bad.toml", "[fake]\nfollows_cue = 1.5\n"),
    ),
    Case(
        "run fake profile unknown off-cue style",
        "collect",
        ("run", "--rig", "{tmp}/bad.toml", "--yes", "--data", "{data}", *GOOD_RUN),
        2,
        "[fake] off_cue_styles = ['sneezing']: want a list of own-pace, drift, skipped-holds",
        write("tmp/bad.toml", "[fake]\noff_cue_styles = ['sneezing']\n"),
    ),
    Case(
        "run data is a file",
        "collect",
        ("run", "--rig", "fake", "--yes", "--speed", "sim", "--data", "{tmp}/file", *GOOD_RUN),
        1,
        "file",
        write("tmp/file", "x"),
    ),
    Case(
        "run unknown rig",
        "collect",
        ("run", "--rig", "robot9", "--yes", "--data", "{data}", *GOOD_RUN),
        2,
        "unknown rig 'robot9'",
    ),
    # collect record
    Case(
        "record bad session id",
        "collect",
        (
            "record",
            "--rig",
            "fake",
            "--session-id",
            "101-lap",
            "--duration",
            "1",
            "--data",
            "{data}",
        ),
        2,
        "malformed session id",
    ),
    Case(
        "record negative duration",
        "collect",
        (
            "record",
            "--rig",
            "fake",
            "--session-id",
            SESSION,
            "--duration",
            "-5",
            "--data",
            "{data}",
        ),
        2,
        "--duration",
    ),
    Case(
        "record bad host",
        "collect",
        (
            "record",
            "--rig",
            "fake",
            "--session-id",
            SESSION,
            "--duration",
            "1",
            "--host",
            "my host",
            "--data",
            "{data}",
        ),
        2,
        "malformed host name 'my host'",
    ),
    Case(
        "record speed on a real rig",
        "collect",
        (
            "record",
            "--rig",
            "{tmp}/real.toml",
            "--session-id",
            SESSION,
            "--duration",
            "1",
            "--speed",
            "5",
            "--data",
            "{data}",
        ),
        2,
        "--speed works only with a fake rig",
        write("tmp/real.toml", "[belt]\n"),
    ),
    # collect check
    Case("check zero seconds", "collect", ("check", "--seconds", "0"), 2, "--seconds"),
    Case(
        "check missing profile",
        "collect",
        ("check", "--rig", "{tmp}/none.toml"),
        2,
        "cannot read the rig profile",
    ),
    # collect inspect and recover
    Case("inspect missing", "collect", ("inspect", "{tmp}/none.mcap"), 1, "none.mcap"),
    Case(
        "inspect zero bytes",
        "collect",
        ("inspect", "{tmp}/empty.mcap"),
        1,
        "empty.mcap",
        write("tmp/empty.mcap", ""),
    ),
    Case(
        "inspect not mcap",
        "collect",
        ("inspect", "{tmp}/junk.mcap"),
        1,
        "junk.mcap",
        write("tmp/junk.mcap", "not an mcap file"),
    ),
    *[
        Case(
            f"inspect cut at {share:.0%}",
            "collect",
            ("inspect", "{tmp}/cut.mcap"),
            1,
            "cut.mcap",
            truncated_at(share),
        )
        for share in (0.01, 0.1, 0.2, 0.3, 0.45, 0.5, 0.62, 0.75, 0.9, 0.999)
    ],
    Case(
        "inspect flipped byte",
        "collect",
        ("inspect", "{tmp}/flipped.mcap"),
        1,
        "flipped.mcap",
        flipped,
    ),
    Case("recover missing", "collect", ("recover", "{tmp}/none.mcap"), 1, "none.mcap"),
    Case(
        "recover zero bytes",
        "collect",
        ("recover", "{tmp}/empty.mcap"),
        1,
        "nothing recoverable",
        write("tmp/empty.mcap", ""),
    ),
    Case(
        "recover not mcap",
        "collect",
        ("recover", "{tmp}/junk.mcap"),
        1,
        "junk.mcap",
        write("tmp/junk.mcap", "not an mcap file"),
    ),
    Case(
        "recover onto an existing copy",
        "collect",
        ("recover", "{log}"),
        1,
        "exists; nothing is overwritten",
        write(f"raw/101/{SESSION}.recovered.mcap", "a copy already"),
    ),
    # label export
    Case(
        "export missing data",
        "label",
        ("export", "--data", "{tmp}/none", "--to-dir", "{tmp}/ls"),
        1,
        "no completed session",
    ),
    Case(
        "export empty data",
        "label",
        ("export", "--data", "{tmp}/empty", "--to-dir", "{tmp}/ls"),
        1,
        "no completed session",
        write("tmp/empty/.keep", ""),
    ),
    Case(
        "export overlap out of range",
        "label",
        ("export", "--data", "{data}", "--overlap", "2"),
        2,
        "--overlap",
    ),
    Case(
        "export unreachable server",
        "label",
        ("export", "--data", "{data}", "--url", "http://127.0.0.1:9"),
        1,
        "cannot reach Label Studio",
        env={"LABEL_STUDIO_API_KEY": "x" * 40},
    ),
    Case(
        "export no key",
        "label",
        ("export", "--data", "{data}", "--url", "http://127.0.0.1:9"),
        1,
        "LABEL_STUDIO_API_KEY",
        env={"LABEL_STUDIO_API_KEY": ""},
    ),
    Case(
        "export onto existing files",
        "label",
        ("export", "--data", "{data}", "--to-dir", "{tmp}/ls"),
        1,
        "exists; nothing is overwritten",
        write("tmp/ls/tasks.json", "[]"),
    ),
    # label import
    Case(
        "import missing export",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/none.json"),
        1,
        "none.json",
    ),
    Case(
        "import truncated export",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "not a Label Studio JSON export",
        write("tmp/x.json", '[{"id": 1, "data": {"session": '),
    ),
    Case(
        "import wrong types",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "annotations are not a list",
        write(
            "tmp/x.json",
            json.dumps([{"id": 1, "data": {"session": SESSION}, "annotations": "none"}]),
        ),
    ),
    Case(
        "import missing fields",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "not a Label Studio JSON export",
        write("tmp/x.json", json.dumps([{"id": 1}])),
    ),
    Case(
        "import bad session",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "no valid session id",
        write("tmp/x.json", json.dumps([{"id": 1, "data": {"session": "../x"}}])),
    ),
    # label agreement
    Case(
        "agreement missing data",
        "label",
        ("agreement", "--data", "{tmp}/none"),
        1,
        "no session has labels from two annotators",
    ),
    Case(
        "agreement stray label file",
        "label",
        ("agreement", "--data", "{data}"),
        1,
        "notes.json",
        write(f"labels/{SESSION}/notes.json", "[1, 2]"),
    ),
    # label build
    Case(
        "build bad version",
        "label",
        ("build", "--data", "{data}", "--out", "{tmp}/out", "--version", "1.0"),
        2,
        "--version '1.0'",
        env=KEY,
    ),
    Case("build zero jobs", "label", (*BUILD, "--jobs", "0"), 2, "--jobs", env=KEY),
    Case(
        "build bad scheduler",
        "label",
        (*BUILD, "--scheduler", "localhost"),
        2,
        "--scheduler 'localhost': use tcp://HOST:PORT",
        env=KEY,
    ),
    Case("build no key", "label", BUILD, 1, "OMMDB_PSEUDONYM_KEY", env={"OMMDB_PSEUDONYM_KEY": ""}),
    Case(
        "build participants missing columns",
        "label",
        BUILD,
        1,
        "want tab-separated columns",
        write("participants.tsv", "participant\tage\n101\t22\n"),
        env=KEY,
    ),
    Case(
        "build participants short row",
        "label",
        BUILD,
        1,
        "want 4 tab-separated values",
        write("participants.tsv", "participant\tage\tgender\tvideo_consent\n101\t22\n"),
        env=KEY,
    ),
    Case(
        "build participants duplicate ids",
        "label",
        BUILD,
        1,
        "'101' is listed twice",
        write(
            "participants.tsv",
            "participant\tage\tgender\tvideo_consent\n101\t22\tf\tyes\n101\t23\tf\tno\n",
        ),
        env=KEY,
    ),
    Case(
        "build release.toml wrong type",
        "label",
        BUILD,
        1,
        "authors = 'A'; want a list",
        write("release.toml", TOML.replace('authors = ["A"]', 'authors = "A"')),
        env=KEY,
    ),
    Case(
        "build release.toml number title",
        "label",
        BUILD,
        1,
        "title = 5",
        write("release.toml", TOML.replace('title = "t"', "title = 5")),
        env=KEY,
    ),
    Case(
        "build release.toml unknown key",
        "label",
        BUILD,
        1,
        "release.toml: unknown key 'titel'; valid: title, version_note,",
        write("release.toml", TOML + 'titel = "a typo"\n'),
        env=KEY,
    ),
    Case(
        "build release.toml date",
        "label",
        BUILD,
        1,
        "date_published = datetime.date(2026, 1, 1); want a non-empty string",
        write("release.toml", TOML + "date_published = 2026-01-01\n"),
        env=KEY,
    ),
    Case(
        "build release.toml funding table",
        "label",
        BUILD,
        1,
        "funding = {'agency': 'x'}; want a non-empty string",
        write("release.toml", TOML + '[funding]\nagency = "x"\n'),
        env=KEY,
    ),
    Case(
        "build release.toml malformed",
        "label",
        BUILD,
        1,
        "not valid TOML",
        write("release.toml", "title = \n"),
        env=KEY,
    ),
    Case(
        "build no labels",
        "label",
        ("build", "--data", "{tmp}/bare", "--out", "{tmp}/out", "--version", "1.0.0"),
        1,
        "no session can be released",
        lambda d, t: (
            shutil.copytree(d / "raw", t / "bare" / "raw"),
            shutil.copy(d / "participants.tsv", t / "bare"),
            shutil.copy(d / "release.toml", t / "bare"),
        ),
        env=KEY,
    ),
    # collect plan, label preview, label simulate-annotators
    Case(
        "plan bad participant",
        "collect",
        ("plan", "--participant", "../x", "--data", "{data}"),
        2,
        "malformed participant id '../x'",
    ),
    Case(
        "plan damaged saved plan",
        "collect",
        ("plan", "--participant", "101", "--data", "{data}"),
        1,
        "101.all.json: not a saved plan",
        write("plans/101.all.json", '{"row": 0, "sessions": ["nap"]}'),
    ),
    Case(
        "preview bad session id",
        "label",
        ("preview", "nap", "--plot", "{tmp}/p.png", "--data", "{data}"),
        2,
        "malformed session id 'nap'",
    ),
    Case(
        "preview damaged label file",
        "label",
        ("preview", SESSION, "--plot", "{tmp}/p.png", "--data", "{data}"),
        1,
        "x.json: not a label file of `label import`",
        write(f"labels/{SESSION}/x.json", "{"),
    ),
    Case(
        "simulate-annotators no server",
        "label",
        ("simulate-annotators", "--data", "{data}"),
        1,
        "no Label Studio URL; pass --url or set LABEL_STUDIO_URL",
        env={"LABEL_STUDIO_URL": ""},
    ),
    # hostile input (docs/reliability.md)
    Case(
        "check rig /dev/zero",
        "collect",
        ("check", "--rig", "/dev/zero"),
        2,
        "/dev/zero: cannot read the rig profile (not a regular file)",
    ),
    Case(
        "check rig FIFO",
        "collect",
        ("check", "--rig", "{tmp}/rig.toml"),
        2,
        "cannot read the rig profile (not a regular file)",
        fifo("rig.toml"),
    ),
    Case(
        "inspect FIFO",
        "collect",
        ("inspect", "{tmp}/pipe.mcap"),
        1,
        "pipe.mcap: cannot open (not a regular file)",
        fifo("pipe.mcap"),
    ),
    Case(
        "status bad plan",
        "collect",
        ("status", "--data", "{data}"),
        1,
        "101.all.json: not a saved plan (JSONDecodeError",
        write("plans/101.all.json", "{not json"),
    ),
    Case(
        "status participants not UTF-8",
        "collect",
        ("status", "--data", "{data}"),
        1,
        "participants.tsv: not UTF-8 text (byte 45); save it as UTF-8",
        write_bytes(
            "participants.tsv", b"participant\tage\tgender\tvideo_consent\n101\t22\tf\xe9m\tyes\n"
        ),
    ),
    Case(
        "build age under 18",
        "label",
        BUILD,
        1,
        "participants.tsv:2: age '10'; want whole years from 18 to 120",
        people("101\t10\tfemale\tyes"),
        env=KEY,
    ),
    Case(
        "build age superscript two",
        "label",
        BUILD,
        1,
        "participants.tsv:2: age '²'; want whole years",
        people("101\t²\tfemale\tyes"),
        env=KEY,
    ),
    Case(
        "build age 10^21",
        "label",
        BUILD,
        1,
        "participants.tsv:2: age '10000000000000000000'; want whole years",
        people("101\t1000000000000000000000\tfemale\tyes"),
        env=KEY,
    ),
    Case(
        "build gender an e-mail",
        "label",
        BUILD,
        1,
        "gender 'jane.doe@example.org' is not in the vocabulary; use one of female, male,",
        people("101\t22\tjane.doe@example.org\tyes"),
        env=KEY,
    ),
    Case(
        "build gender a name",
        "label",
        BUILD,
        1,
        "gender 'Jane Doe' is not in the vocabulary",
        people("101\t22\tJane Doe\tyes"),
        env=KEY,
    ),
    Case(
        "build a row with a value too many",
        "label",
        BUILD,
        1,
        "participants.tsv:2: want 4 tab-separated values in each row",
        people("101\t22\tfemale\tyes\textra"),
        env=KEY,
    ),
    Case(
        "build --out a file",
        "label",
        ("build", "--data", "{data}", "--out", "{tmp}/file", "--version", "1.0.0"),
        1,
        "file is a file; pass the folder",
        write("tmp/file", "x"),
        env=KEY,
    ),
    Case(
        "build --out inside the data folder",
        "label",
        ("build", "--data", "{data}", "--out", "{data}/public", "--version", "1.0.0"),
        1,
        "is inside the data folder",
        env=KEY,
    ),
    Case(
        "import nested 100k deep",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "nested too deep",
        write("tmp/x.json", "[" * 100_000 + "]" * 100_000),
    ),
    Case(
        "import end Infinity",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "region r1 has end inf; times must be finite; nothing was imported",
        export_of([region(1.0, float("inf"))]),
    ),
    Case(
        "import start past the end",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "region r1 has start 500.000 s, outside the session (0 to 2",
        export_of([region(500.0, 501.0)]),
    ),
    Case(
        "import unknown session",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "session 999_breathing-lap_4444 has no readable log",
        export_of([region(1.0, 2.0)], session="999_breathing-lap_4444"),
    ),
    Case(
        "import completed_by a list",
        "label",
        ("import", "--data", "{data}", "--from-file", "{tmp}/x.json"),
        1,
        "completed_by is not a user id or a user",
        write(
            "tmp/x.json",
            json.dumps(
                [{"id": 1, "data": {"session": SESSION}, "annotations": [{"completed_by": [1]}]}]
            ),
        ),
    ),
    Case(
        "export a password in the URL",
        "label",
        ("export", "--data", "{data}", "--url", "http://alice:hunter2@127.0.0.1:9"),
        1,
        "http://127.0.0.1:9: cannot reach Label Studio",
        env={"LABEL_STUDIO_API_KEY": "k"},
        hides="hunter2",
    ),
    Case(
        "verify SHA256SUMS a folder",
        "label",
        ("verify", "{tmp}/rel"),
        1,
        "rel: 1 problem",
        lambda _d, t: (t / "rel" / "SHA256SUMS").mkdir(parents=True),
    ),
    # label verify
    Case("verify missing folder", "label", ("verify", "{tmp}/none"), 2, "not a release folder"),
    Case(
        "verify empty folder",
        "label",
        ("verify", "{tmp}/empty"),
        2,
        "not a release folder",
        write("tmp/empty/.keep", ""),
    ),
    Case(
        "verify broken release",
        "label",
        ("verify", "{tmp}/rel"),
        1,
        "rel: 1 problem",  # a line that is not a sha256: nothing else is read
        write("tmp/rel/SHA256SUMS", "00  README.md\n"),
    ),
]


@pytest.fixture(scope="module")
def pristine(tmp_path_factory) -> Path:
    """A data folder with one short session, its labels, participants.tsv and release.toml."""
    from ommdb_collect.log.layout import SessionId
    from ommdb_collect.log.session import load_session
    from ommdb_label.cleaning import Cleaned
    from ommdb_label.label_store import write_labels
    from ommdb_label.phases import DEVIANCE
    from ommdb_label.truth import true_regions

    data = tmp_path_factory.mktemp("matrix") / "data"
    record_fake(data, "101", "breathing-table", "323", "--duration", "15")
    truth = true_regions(load_session(data, SessionId.parse(SESSION)))
    write_labels(data, SESSION, "a@lab", 1, Cleaned([r for r in truth if r.label != DEVIANCE]))
    (data / "participants.tsv").write_text(
        "participant\tage\tgender\tvideo_consent\n101\t22\tfemale\tyes\n"
    )
    (data / "release.toml").write_text(TOML)
    return data


def digests(folder: Path) -> dict[str, str]:
    return {
        str(p.relative_to(folder)): hashlib.sha256(p.read_bytes()).hexdigest()
        for p in sorted(folder.rglob("*"))
        if p.is_file()
    }


@pytest.mark.parametrize("case", CASES, ids=[c.name for c in CASES])
def test_bad_input_is_one_line_its_exit_code_and_no_change(case, pristine, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(pristine, data)
    work = tmp_path / "work"
    work.mkdir()
    case.prepare(data, work)
    before = digests(data)
    args = [a.format(data=data, tmp=work, log=_log(data)) for a in case.args]
    env = {**os.environ, "PATH": f"{Path(sys.executable).parent}:/usr/bin:/bin", **case.env}
    done = cli_process.run(case.tool, *args, timeout=120, env=env)
    errors = [line for line in done.stderr.splitlines() if line.startswith("error: ")]
    assert "Traceback" not in done.stderr, done.stderr
    assert done.returncode == case.code, done.stderr
    assert len(errors) == 1 and case.says in errors[0], done.stderr
    assert not case.hides or case.hides not in done.stdout + done.stderr
    assert digests(data) == before  # nothing under the data folder changed
