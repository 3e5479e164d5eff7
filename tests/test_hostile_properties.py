"""Property-based hostile input (Hypothesis): random and mutated Label Studio exports for
`label import`, participants.tsv and release.toml for `label build`, byte-mutated MCAP logs
for `collect inspect`, `recover` and `status`. Every command runs in this process through
the same handler as its console script, so an exception that escapes it is the traceback a
user would see. Each property has a fixed, seeded budget (`derandomize`), the same cases on
every run; the numbers of cases are in docs/reliability.md.

What each asserts: the command returns an exit code (0, 1 or 2) and raises nothing else; when
it fails, nothing under the data folder changed; when it succeeds, what it wrote reads back."""

from __future__ import annotations

import io
import json
import os
import shutil
from pathlib import Path

import mlcroissant  # noqa: F401  (imported here: verify's Croissant check runs in this process)
from hypothesis import HealthCheck, event, given, settings
from hypothesis import strategies as st
from mcap.reader import make_reader
from rich.console import Console

from ommdb_collect import cli as collect_cli
from ommdb_collect.console import EXPECTED_ERRORS, run_app
from ommdb_label import cli as label_cli
from ommdb_label.errors import LabelError
from ommdb_label.label_store import session_labels
from tests.test_bad_input import KEY, SESSION, TOML, digests, pristine  # noqa: F401

BUDGET = {"import": 300, "participants": 80, "release_toml": 80, "mcap": 150}


def budget(name: str):
    return settings(
        max_examples=BUDGET[name],
        derandomize=True,  # the same cases on every run: a fixed budget, not a lottery
        database=None,
        deadline=None,
        suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
    )


def run(tool: str, *args: str) -> int:
    """The command as its console script runs it; any exception it lets out fails the test."""
    app, expected = (
        (label_cli.app, (LabelError,)) if tool == "label" else (collect_cli.app, EXPECTED_ERRORS)
    )
    code = run_app(app, Console(file=io.StringIO()), expected, args=list(args))
    assert code in (0, 1, 2)
    return code


def fresh(pristine: Path, tmp: Path, name: str) -> Path:  # noqa: F811
    data = tmp / name
    if data.exists():
        shutil.rmtree(data)
    shutil.copytree(pristine, data)
    return data


# --- label import ---------------------------------------------------------------------------

JSON = st.recursive(
    st.none()
    | st.booleans()
    | st.integers(min_value=-(10**30), max_value=10**30)
    | st.floats(allow_nan=True, allow_infinity=True)
    | st.text(max_size=30),
    lambda inner: (
        st.lists(inner, max_size=4) | st.dictionaries(st.text(max_size=10), inner, max_size=4)
    ),
    max_leaves=10,
)


def region(i: int, start: float, label: str = "Inhale") -> dict:
    value = {"start": start, "end": start + 2.0, "instant": False, "timeserieslabels": [label]}
    return {"id": f"r{i}", "type": "timeserieslabels", "from_name": "phase", "value": value}


def good_export() -> list:
    labels = ["Inhale", "Top hold", "Exhale", "Bottom hold"]
    return [
        {
            "id": t,
            "data": {"session": SESSION},
            "annotations": [
                {
                    "completed_by": {"id": t, "email": f"a{t}@lab"},
                    "result": [region(i, 1.0 + 2 * i, labels[i % 4]) for i in range(5)],
                }
            ],
        }
        for t in (1, 2)
    ]


def slots(node, found=None) -> list[tuple]:
    """Every (container, key) in a JSON document: the places a mutation can change."""
    found = [] if found is None else found
    items = node.items() if isinstance(node, dict) else enumerate(node)
    for key, child in list(items):
        found.append((node, key))
        if isinstance(child, dict | list):
            slots(child, found)
    return found


@st.composite
def mutated_exports(draw) -> bytes:
    doc = good_export()
    for _ in range(draw(st.integers(1, 3))):
        places = slots(doc)
        container, key = places[draw(st.integers(0, len(places) - 1))]
        if draw(st.integers(0, 4)) == 0 and isinstance(container, dict):
            del container[key]
        else:
            container[key] = draw(JSON)
    text = json.dumps(doc, allow_nan=True).encode()
    if draw(st.integers(0, 9)) == 0:  # now and then the bytes themselves
        at = draw(st.integers(0, len(text) - 1))
        text = text[:at] + draw(st.binary(max_size=4)) + text[at + 1 :]
    return text


@budget("import")
@given(export=mutated_exports())
def test_import_of_a_mutated_export(pristine, tmp_path, export):  # noqa: F811
    data = fresh(pristine, tmp_path, "data")
    shutil.rmtree(data / "labels")
    (tmp_path / "x.json").write_bytes(export)
    before = digests(data)
    code = run("label", "import", "--data", str(data), "--from-file", str(tmp_path / "x.json"))
    event(f"exit {code}")
    if code != 0:
        assert digests(data) == before  # all or nothing: nothing
        return
    for labels in session_labels(data).values():  # what it wrote reads back, times finite
        for a in labels:
            assert all(0 <= r.start_s <= r.end_s < 1e6 for r in [*a.regions, *a.deviance])


# --- label build: participants.tsv and release.toml -----------------------------------------

CELL = st.one_of(
    st.text(max_size=12),
    st.sampled_from(["female", "m", "Non-Binary", "", "prefer not to say", "jane@x.org"]),
    st.integers(-5, 200).map(str),
    st.sampled_from(["²", "1e3", "10" * 12, " 22 ", "٢٢"]),
)


VALID_ROW = st.tuples(
    st.sampled_from(["101"]),
    st.one_of(st.integers(18, 120).map(str), st.just(""), st.just(" 30 ")),
    st.sampled_from(
        ["female", "F", " male ", "Non-Binary", "nb", "", "prefer not to say", "other"]
    ),
    st.sampled_from(["yes", "no", "TRUE", "false "]),
).map(list)


@st.composite
def participants_tables(draw) -> bytes:
    if draw(st.integers(0, 3)) == 0:  # a table the build accepts: the whole way, verify too
        header = ["participant", "age", "gender", "video_consent"]
        return ("\n".join("\t".join(r) for r in [header, draw(VALID_ROW)]) + "\n").encode()
    header = ["participant", "age", "gender", "video_consent"]
    if draw(st.integers(0, 5)) == 0:
        header = draw(st.lists(st.sampled_from([*header, "extra", ""]), max_size=5))
    rows = [["101", "22", "female", "yes"]]
    for _ in range(draw(st.integers(0, 2))):
        rows.append([draw(CELL) for _ in range(draw(st.integers(2, 5)))])
    if draw(st.booleans()):
        rows[0][draw(st.integers(0, 3))] = draw(CELL)
    text = "\n".join("\t".join(r) for r in [header, *rows]) + "\n"
    blob = text.encode()
    if draw(st.integers(0, 7)) == 0:
        blob += draw(st.binary(min_size=1, max_size=4))
    return blob


def build(data: Path, out: Path) -> int:
    os.environ["OMMDB_PSEUDONYM_KEY"] = KEY["OMMDB_PSEUDONYM_KEY"]
    args = ("build", "--data", str(data), "--out", str(out), "--version", "1.0.0", "--jobs", "1")
    return run("label", *args)


def build_with(pristine: Path, tmp: Path, name: str, content: bytes) -> Path | None:  # noqa: F811
    """`label build` with DATA/`name` replaced by `content`: the release's folder when it
    built, else None. A build changes nothing in the data folder but its cache of built
    sessions, and a failed one leaves no half-built staging folder behind."""
    data = fresh(pristine, tmp, "data")
    (data / name).write_bytes(content)
    before = digests(data)
    out = tmp / "out"
    shutil.rmtree(out, ignore_errors=True)
    code = build(data, out)
    event(f"exit {code}")
    assert {k: v for k, v in digests(data).items() if not k.startswith("cache/")} == before
    if out.exists():
        assert [p.name for p in out.iterdir() if p.name.startswith(".ommdb-")] == []
    return out / "ommdb-1.0.0" if code == 0 else None


@budget("participants")
@given(table=participants_tables())
def test_build_with_a_mutated_participants_tsv(pristine, tmp_path, table):  # noqa: F811
    root = build_with(pristine, tmp_path, "participants.tsv", table)
    if root is not None:
        published = (root / "participants.tsv").read_text()
        assert "@" not in published and "²" not in published


TOML_VALUE = st.one_of(
    st.text(max_size=20).map(json.dumps),
    st.integers().map(str),
    st.sampled_from(["true", "1979-05-27", "1979-05-27T07:32:00Z", "3.5", "inf", "nan"]),
    st.lists(st.text(max_size=8).map(json.dumps), max_size=3).map(lambda v: f"[{', '.join(v)}]"),
    st.just('{ a = "b" }'),
)
KEYS = [line.split(" = ")[0] for line in TOML.splitlines()]


OPTIONAL_TEXT = st.sampled_from(["purpose", "funding", "url", "description", "license_link"])


@st.composite
def release_tomls(draw) -> bytes:
    lines = TOML.splitlines()
    if draw(st.integers(0, 3)) == 0:  # a file the build accepts: the whole way, verify too
        text = draw(st.text(st.characters(codec="utf-8"), min_size=1, max_size=40))
        return (TOML + f"{draw(OPTIONAL_TEXT)} = {json.dumps(text)}\n").encode()
    for _ in range(draw(st.integers(1, 3))):
        i = draw(st.integers(0, len(lines)))
        key = draw(st.sampled_from([*KEYS, "funding", "url", "titel", "date_published"]))
        change = draw(st.integers(0, 2))
        if change == 0 and i < len(lines):
            del lines[i]
        elif change == 1:
            lines.insert(i, f"{key} = {draw(TOML_VALUE)}")
        else:
            lines.append(f"[{key}]\nx = {draw(TOML_VALUE)}")
    blob = ("\n".join(lines) + "\n").encode()
    if draw(st.integers(0, 7)) == 0:
        blob = blob[: draw(st.integers(0, len(blob)))]
    return blob


@budget("release_toml")
@given(toml=release_tomls())
def test_build_with_a_mutated_release_toml(pristine, tmp_path, toml):  # noqa: F811
    build_with(pristine, tmp_path, "release.toml", toml)


# --- collect inspect, recover and status on byte-mutated logs -------------------------------


@st.composite
def mutated_logs(draw, whole: bytes) -> bytes:
    blob = bytearray(whole)
    kind = draw(st.sampled_from(["flip", "zero", "cut", "splice"]))
    at = draw(st.integers(0, len(blob) - 1))
    if kind == "flip":
        for _ in range(draw(st.integers(1, 8))):
            blob[draw(st.integers(0, len(blob) - 1))] ^= draw(st.integers(1, 255))
    elif kind == "zero":
        end = min(len(blob), at + draw(st.integers(1, 4096)))
        blob[at:end] = bytes(end - at)
    elif kind == "cut":
        del blob[at:]
    else:
        blob[at:at] = draw(st.binary(min_size=1, max_size=64))
    return bytes(blob)


@budget("mcap")
@given(data=st.data())
def test_inspect_recover_and_status_on_a_mutated_log(pristine, tmp_path, data):  # noqa: F811
    folder = fresh(pristine, tmp_path, "data")
    log = folder / "raw" / "101" / f"{SESSION}.mcap"
    damaged = data.draw(mutated_logs(log.read_bytes()))
    log.write_bytes(damaged)
    before = digests(folder)
    event(f"inspect exit {run('collect', 'inspect', str(log))}")
    event(f"status exit {run('collect', 'status', '--data', str(folder))}")
    assert digests(folder) == before
    copy = log.with_name(f"{SESSION}.recovered.mcap")
    recovered = run("collect", "recover", str(log))
    event(f"recover exit {recovered}")
    if recovered == 0:
        with copy.open("rb") as f:  # a valid MCAP file, read whole by the plain reader
            sum(1 for _ in make_reader(f).iter_messages())
    else:
        assert not copy.exists()
    assert log.read_bytes() == damaged  # the original is never changed
