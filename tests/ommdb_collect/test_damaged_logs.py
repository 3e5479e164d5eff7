"""A log damaged where its metadata does not show: `collect status` reads the chunks, and
`collect recover` reaches past a damaged start through the index (docs/reliability.md)."""

from __future__ import annotations

import json
import shutil

import pytest
from mcap.reader import make_reader

from tests.conftest import collect, record_fake
from tests.log_surgery import zeroed_middle_chunk

SESSION = "101_breathing-table_323"


@pytest.fixture(scope="module")
def recorded(tmp_path_factory):
    data = tmp_path_factory.mktemp("damaged") / "data"
    record_fake(data, "101", "breathing-table", "323", "--duration", "15")
    return data


def log_of(data):
    return data / "raw" / "101" / f"{SESSION}.mcap"


def status(data) -> dict:
    done = collect("status", "--data", str(data), "--json")
    assert done.returncode == 0, done.stderr
    return json.loads(done.stdout)


def test_status_does_not_count_a_crc_corrupt_log_as_usable(recorded, tmp_path):
    data = tmp_path / "data"
    shutil.copytree(recorded, data)
    [row] = status(data)["participants"]
    assert (row["recorded"], row["usable"]) == (1, 1)
    log_of(data).write_bytes(zeroed_middle_chunk(log_of(data).read_bytes()))
    report = status(data)
    [row] = report["participants"]
    assert (row["recorded"], row["usable"], row["incomplete"]) == (0, 0, 1)
    [line] = [m for m in report["missing_from_release"] if "damaged log" in m]
    assert line.startswith(f"{SESSION}: damaged log (") and "collect recover" in line


def test_recover_reads_through_the_index_when_the_start_is_damaged(recorded, tmp_path):
    log = tmp_path / f"{SESSION}.mcap"
    whole = log_of(recorded).read_bytes()
    log.write_bytes(whole[:8] + bytes(16) + whole[24:])  # the header record after the magic
    with open(log_of(recorded), "rb") as f:
        want = sum(1 for _ in make_reader(f).iter_messages())
    done = collect("recover", str(log))
    assert done.returncode == 0, done.stderr
    copy = tmp_path / f"{SESSION}.recovered.mcap"
    with open(copy, "rb") as f:
        got = sum(1 for _ in make_reader(f).iter_messages())
    assert got == want
    assert f"{want} messages recovered (damaged at " in done.stdout
    assert "read through the index instead)" in done.stdout
